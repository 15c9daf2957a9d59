# Speed-accuracy preset 'accurate' (fingertip_sim/model/presets.py, chosen from bench/RESULTS.md): the default mesh: friction curve within 0.07 % of the reference, ~10x real time.
#   ros2 run fingertip_sim fingertip_node --ros-args --params-file config/presets/accurate.yaml
fingertip_node:
  ros__parameters:
    rate: 1000                 # Hz, physics step (dt = 0.001 s)
    model:
      tier: surface
      node_spacing: 0.00025    # m
