# A held object under a load above the friction limit: it slides and accelerates (gross slip) until the
# axis's speed limit holds it. Press to 1 N, then load the plate with 1.2 N along x (mu N = 0.8 N).
name: slip_load
description: "hold 1 N, load the plate with 1.2 N along x (above mu N): it slides away"
duration: 3.0          # s (simulated)
timeline:
  - {t: 0.0, depth: 1.0e-3}                        # m
  - {t: 0.5, normal_force: 1.0}                    # N
  - {t: 1.2, load: {x: 1.2}}                       # N
