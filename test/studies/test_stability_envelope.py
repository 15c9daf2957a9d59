"""The stability envelope, small: every tier at the extremes stays finite, inside the friction limit and
creates no energy, or refuses with a clear error (the full matrix is `fingertip-sim stability`)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from fingertip_sim.model.fingertip import Fingertip
from fingertip_sim.model.timeseries import simulate
from fingertip_sim.studies import stability_envelope as stability

# surface at its default tolerance: its stopping test bounds the residual's work (rubber friction created energy
# here before it did); and at a tight one
TIERS = ("lumped", "bundle", "surface", "surface[surface_tolerance=1e-6]")
# The seed tier's cells that cost little at its bench budget (2 mm mesh, 40 steps): sliding, frictionless,
# tiny and no contact, the shortest dt, and the refusals. The rest of its column needs 10^4 sub-steps per step
# (tens of seconds each): `fingertip-sim stability`.
SEED_CELLS = (
    "E = 1e9 Pa",
    "mu = 0",
    "mu = 10",
    "viscosity = 1e6 Pa s",
    "depth = 0",
    "depth = 1e-9 m",
    "depth = max (0.99 R)",
    "speed = 0",
    "speed = 1 m/s",
    "dt = 1e-6 s",
    "twist 5 rad/s",
    "twist, reversal every step",
    "twist, rubber friction",
)


def assert_clear(o: stability.Outcome) -> None:
    """A refusal names the value and its limit; a cell beyond the budget says what a user would get."""
    if o.status == "refused":
        assert "must be" in o.detail or ("largest stable dt" in o.detail and "seed_max_substeps" in o.detail), o.detail
    if o.status == "not run":
        assert "a user gets" in o.detail or "spacing <" in o.detail, o.detail


@pytest.mark.parametrize("tier", TIERS)
def test_small_envelope_holds(tier: str) -> None:
    outcomes = stability.run_matrix([tier], full=False, node_spacing=1.0e-3, steps=40)
    assert not [(o.cell, o.detail) for o in outcomes if o.status == "FAIL"]
    assert sum(o.status == "ok" for o in outcomes) >= len(outcomes) - 2
    for o in outcomes:
        assert_clear(o)


def test_seed_small_envelope_holds_with_its_energy_check() -> None:
    cells = {c.name: dataclasses.replace(c, steps=40) for c in stability.cells(False)}
    outcomes = {name: stability.run_cell(cells[name], "seed", 1.0e-3) for name in SEED_CELLS}
    assert not [(o.cell, o.detail) for o in outcomes.values() if o.status == "FAIL"]
    for o in outcomes.values():
        assert_clear(o)
        if o.status == "ok":  # the energy check ran: the seed tier reports its stored energy and its work
            assert np.isfinite(o.energy_margin) and o.energy_margin >= -stability.ENERGY_RTOL
            assert o.limit_ratio <= 1.0 + stability.LIMIT_RTOL
    assert {n for n, o in outcomes.items() if o.status == "ok"} == {
        "mu = 0", "depth = 0", "depth = 1e-9 m", "speed = 0", "speed = 1 m/s", "dt = 1e-6 s", "twist 5 rad/s",
        "twist, reversal every step", "twist, rubber friction",
    }  # fmt: skip
    assert outcomes["speed = 1 m/s"].limit_ratio == pytest.approx(0.8, rel=1e-3)  # it slid: mu_k / mu_s
    # What a user gets: the error with the default settings, naming the value that sets the bound ...
    visc = outcomes["viscosity = 1e6 Pa s"]
    assert visc.status == "refused" and "viscosity = 1e+06 Pa s" in visc.detail
    assert "seed_max_substeps = 1000000" in visc.detail
    # ... or, beyond the bench budget only, that the default sub-steps it
    mu = outcomes["mu = 10"]
    assert mu.status == "not run" and "a user gets it sub-stepped" in mu.detail and "f_k = 0.6 N" in mu.detail


def test_seed_energy_check_uses_its_own_work_and_can_fail() -> None:
    """Frictionless, the seed's patch oscillates undamped at its sub-step rate: the force sampled once per step
    aliases it, and the trapezoidal work would claim energy was created; the tier's own work balances."""
    cell = dataclasses.replace({c.name: c for c in stability.cells(False)}["mu = 0"], steps=40)
    model = Fingertip(dataclasses.replace(stability.base_config("seed", 1e-3), **cell.changes))  # type: ignore[arg-type]
    checked = stability._Checked(model)
    ts = simulate(checked, stability.motion(cell, 1e-3), cell.dt)
    energy, inertia, work = np.asarray(checked.energies), np.asarray(checked.inertia), checked.stage_work()
    assert work is not None and work[-1] > 0.0
    start = cell.press_steps - 1
    assert stability.energy_margin(ts, energy, start, inertia, work) >= -stability.ENERGY_RTOL
    # (the scale includes the normal springs' energy, ~1e5 x the tangential one here)
    assert stability.energy_margin(ts, energy, start, inertia) < -10 * stability.ENERGY_RTOL  # the aliased trapezoid
    # a work that fell short of the stored energy is caught
    assert stability.energy_margin(ts, energy, start, inertia, 0.5 * work) < -10 * stability.ENERGY_RTOL


def test_parse_tier_spec() -> None:
    assert stability.parse_tier("surface[surface_tolerance=1e-6]") == ("surface", {"surface_tolerance": 1e-6})
    assert stability.base_config("seed", 0.5e-3).node_spacing == stability.BUDGET["seed"][0]


def test_convergence_differences_shrink_for_lumped() -> None:
    diffs = stability.convergence("lumped", 1.0e-3)
    assert diffs[0] > diffs[1] > diffs[2]
