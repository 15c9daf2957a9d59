# The bench slide at 45 degrees in the plate plane: friction, stick region and wrench rotate with it.
name: oblique_slide
description: "press to 1 mm, hold 1 N, slide 10 mm at 5 mm/s along 45 degrees, stop"
duration: 3.0          # s (simulated)
timeline:
  - {t: 0.0, depth: 1.0e-3}                                      # m
  - {t: 0.5, normal_force: 1.0}                                  # N
  - {t: 0.6, twist: {x: 3.5355339e-3, y: 3.5355339e-3}}          # m/s (5 mm/s at 45 deg)
  - {t: 2.6, twist: {x: 0.0, y: 0.0}}                            # m/s
