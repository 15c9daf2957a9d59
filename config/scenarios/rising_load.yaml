# A rising load on a held object, the grasp controller's test: 1 N grip, the plate pulled along +x with
# a load rising 0.05 N every 0.1 s from 0.2 N to 1.5 N. Without a controller the load passes mu N = 0.8 N
# at t = 2.4 s and the plate slides away; `ros2 run fingertip_sim grasp_controller` raises the grip in time.
name: rising_load
description: "hold 1 N, then a load along x rising 0.5 N/s from 0.2 N to 1.5 N (a grasp controller's test)"
duration: 6.0          # s (simulated)
timeline:
  - {t: 0.0, depth: 1.0e-3}                 # m
  - {t: 0.5, normal_force: 1.0}             # N
  - {t: 1.2, load: {x: 0.20}}             # N
  - {t: 1.3, load: {x: 0.25}}
  - {t: 1.4, load: {x: 0.30}}
  - {t: 1.5, load: {x: 0.35}}
  - {t: 1.6, load: {x: 0.40}}
  - {t: 1.7, load: {x: 0.45}}
  - {t: 1.8, load: {x: 0.50}}
  - {t: 1.9, load: {x: 0.55}}
  - {t: 2.0, load: {x: 0.60}}
  - {t: 2.1, load: {x: 0.65}}
  - {t: 2.2, load: {x: 0.70}}
  - {t: 2.3, load: {x: 0.75}}
  - {t: 2.4, load: {x: 0.80}}
  - {t: 2.5, load: {x: 0.85}}
  - {t: 2.6, load: {x: 0.90}}
  - {t: 2.7, load: {x: 0.95}}
  - {t: 2.8, load: {x: 1.00}}
  - {t: 2.9, load: {x: 1.05}}
  - {t: 3.0, load: {x: 1.10}}
  - {t: 3.1, load: {x: 1.15}}
  - {t: 3.2, load: {x: 1.20}}
  - {t: 3.3, load: {x: 1.25}}
  - {t: 3.4, load: {x: 1.30}}
  - {t: 3.5, load: {x: 1.35}}
  - {t: 3.6, load: {x: 1.40}}
  - {t: 3.7, load: {x: 1.45}}
  - {t: 3.8, load: {x: 1.50}}
