"""The exact ``active_set`` reference and the Gauss-Seidel solve agree under rubber friction.

Rubber's stuck nodes sit on contact springs dt^2 k_c in the reference's matrix, with k_c following the normal
forces; its LU cache once keyed factorisations by the stick/slip split alone, so a factorisation made during the
press (smaller k_c, same contact set) was reused in the slide: the friction flipped sign while the stage moved one
way and jumped to gross slip at 55 um (95 % of the peak force off, cylinder at 1 mm spacing).
"""

from __future__ import annotations

import numpy as np

from fingertip_sim.model.config import FingertipConfig
from fingertip_sim.model.fingertip import Fingertip
from fingertip_sim.model.timeseries import press_slide_profile, simulate


def test_rubber_reference_matches_gauss_seidel_through_press_slide_reverse() -> None:
    profile = press_slide_profile(
        depth=1e-3, dt=1e-3, press_time=0.05, speed=5e-3, slide_distance=3e-3, reverse_distance=1e-3
    )
    fx = {}
    for solver in ("gauss_seidel", "active_set"):
        config = FingertipConfig(
            shape="cylinder", tier="surface", node_spacing=1e-3, friction_law="rubber", surface_solver=solver
        )
        fx[solver] = simulate(Fingertip(config), profile, 1e-3).force[:, 0]
    peak = float(np.abs(fx["active_set"]).max())
    assert peak > 0.5  # the run reaches its sliding force
    assert float(np.abs(fx["gauss_seidel"] - fx["active_set"]).max()) < 1e-3 * peak
