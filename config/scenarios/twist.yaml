# Torsion: twist the pressed fingertip about the plate normal through its axis, then back: the stick
# region shrinks from the rim inward until the whole contact slips; reversing shows the hysteresis.
# Every tier models yaw on the hemisphere; the cylinder and the fingerpad refuse it (docs/model.md).
name: twist
description: "hold 1 N, twist 0.1 rad at 0.1 rad/s, then back 0.2 rad"
duration: 5.0          # s (simulated)
timeline:
  - {t: 0.0, depth: 1.0e-3}                 # m
  - {t: 0.5, normal_force: 1.0}             # N
  - {t: 0.6, twist: {yaw: 0.1}}             # rad/s
  - {t: 1.6, twist: {yaw: -0.1}}            # rad/s
  - {t: 3.6, twist: {yaw: 0.0}}             # rad/s
