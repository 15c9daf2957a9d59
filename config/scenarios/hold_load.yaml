# A held object under a load below the friction limit: it creeps elastically and stops (partial slip).
# Press to 1 N by force control, then pull the plate along +x with 0.5 N (mu N = 0.8 N at the default mu).
name: hold_load
description: "hold 1 N, load the plate with 0.5 N along x (below mu N): it creeps and stops"
duration: 4.0          # s (simulated)
timeline:
  - {t: 0.0, depth: 1.0e-3}                        # m
  - {t: 0.5, normal_force: 1.0}                    # N
  - {t: 1.2, load: {x: 0.5}, ramp: 0.5}            # N: load mode, ramped so that it rings less
