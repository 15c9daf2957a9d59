# Speed-accuracy preset 'balanced' (fingertip_sim/model/presets.py, chosen from bench/RESULTS.md): the full model at ~40x real time, friction curve within 0.7 % of the reference.
#   ros2 run fingertip_sim fingertip_node --ros-args --params-file config/presets/balanced.yaml
fingertip_node:
  ros__parameters:
    rate: 1000                 # Hz, physics step (dt = 0.001 s)
    model:
      tier: surface
      node_spacing: 0.0005    # m
