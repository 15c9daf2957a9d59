<!-- Five fingertips in one process, stepped by one physics thread (fingertip_hand):
       ros2 launch fingertip_sim hand_one_process.launch.xml tier:=bundle
     Topics, services, parameters and frames are those of hand.launch.xml's five processes, e.g.
     /index/fingertip_node/wrench; config/hand.yaml gives each finger its frames. -->
<launch>
  <arg name="tier" default="bundle" description="model.tier of every fingertip"/>
  <arg name="rate" default="1000" description="physics and wrench rate [Hz], one for every fingertip"/>
  <node pkg="fingertip_sim" exec="fingertip_hand" args="thumb index middle ring little" output="screen">
    <param from="$(find-pkg-share fingertip_sim)/config/hand.yaml"/>
    <param name="model.tier" value="$(var tier)"/>
    <param name="rate" value="$(var rate)"/>
    <param name="wrench_rate" value="$(var rate)"/>
  </node>
</launch>
