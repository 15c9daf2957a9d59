<!-- A held object under a rising load, and the example grasp controller holding it:
       ros2 launch fingertip_sim grasp.launch.xml
       ros2 launch fingertip_sim grasp.launch.xml controller:=false    # the same load, no controller: it slides
     The controller raises ~/cmd/normal_force while the stick ratio is below target_stick_ratio. -->
<launch>
  <arg name="scenario" default="rising_load" description="scene with a load on the held plate"/>
  <arg name="tier" default="surface" description="model.tier of the fingertip"/>
  <arg name="controller" default="true" description="false: the controller listens but never commands"/>
  <arg name="target_stick_ratio" default="0.6" description="raise the grip while the stick ratio is below this"/>
  <node pkg="fingertip_sim" exec="fingertip_node" name="fingertip_node" output="screen">
    <param name="scenario" value="$(var scenario)"/>
    <param name="model.tier" value="$(var tier)"/>
  </node>
  <node pkg="fingertip_sim" exec="grasp_controller" name="grasp_controller" output="screen">
    <param name="fingertip" value="/fingertip_node"/>
    <param name="enabled" value="$(var controller)"/>
    <param name="target_stick_ratio" value="$(var target_stick_ratio)"/>
  </node>
</launch>
