# A rising load on a held object, the grasp controller's test: 1 N grip, then the plate pulled along +x by a
# load rising 0.5 N/s from 0 to 1.5 N. Without a controller the load passes mu N = 0.8 N at t = 2.8 s and the
# plate slides away; `ros2 run fingertip_sim grasp_controller` raises the grip in time and the plate stops.
name: rising_load
description: "hold 1 N, then a load along x rising 0.5 N/s to 1.5 N (a grasp controller's test)"
duration: 6.0          # s (simulated)
timeline:
  - {t: 0.0, depth: 1.0e-3}                   # m
  - {t: 0.5, normal_force: 1.0}               # N
  - {t: 1.2, load: {x: 1.5}, ramp: 3.0}       # N, reached at t = 4.2 s
