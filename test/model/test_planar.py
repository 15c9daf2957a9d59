"""Planar motion of the contact: slides in y and twists about the plate normal (bundle, lumped), refusals."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from fingertip_sim.model.config import FingertipConfig
from fingertip_sim.model.fingertip import Fingertip
from fingertip_sim.model.state import StageInput
from fingertip_sim.model.tiers.lumped_planar import full_slip_coefficient, gross_slip_wrench, twist_virgin

R, E, NU = 10e-3, 1.5e5, 0.49
G = E / (2.0 * (1.0 + NU))
D, MU, DT = 0.1e-3, 0.2, 1e-3  # shallow and slippery: twists to gross slip stay small (linearised kinematics)
A = math.sqrt(2.0 * R * D - D * D)


def pressed(tier: str, spacing: float = 0.05e-3, **kw: object) -> Fingertip:
    ft = Fingertip(FingertipConfig(tier=tier, node_spacing=spacing, mu_static=MU, mu_kinetic=MU, **kw))  # type: ignore[arg-type]
    for k in range(1, 11):
        ft.step(StageInput(depth=D * k / 10), DT)
    return ft


def test_y_slide_is_the_x_slide_rotated() -> None:
    """Symmetric hemisphere grid: the y slide's (Fx, Fy) is the x slide's rotated by 90 deg, stick ratio equal."""
    fx, fy = pressed("bundle", 0.25e-3), pressed("bundle", 0.25e-3)
    for k in range(1, 60):
        s = 2e-5 * k
        a = fx.step(StageInput(depth=D, x=s, vx=0.02), DT)
        b = fy.step(StageInput(depth=D, y=s, vy=0.02), DT)
        assert b.force[1] == pytest.approx(a.force[0], rel=1e-12, abs=1e-18)
        assert abs(b.force[0]) <= 1e-15 * abs(a.force[0]) + 1e-18
        assert b.stick_ratio == pytest.approx(a.stick_ratio, abs=1e-12)


def test_twist_closed_form_and_bundle_continuum_limit() -> None:
    """Torque rises with psi, the stick ratio falls (slip from the rim inward), both tiers near the closed form.

    Tolerances: the bundle (h = 50 um, 2501 nodes) differs from the continuum by the lattice's ragged rim and
    the exact rotation (sin psi vs psi: 1.7e-3 at psi = 0.1): 1.5 % of the torque, 0.03 of the stick ratio; the
    lumped disc quadrature (48 x 64 points) 1 % and 0.02 (the integrand's kink at the stick radius)."""
    tips = {t: pressed(t) for t in ("bundle", "lumped")}
    p = math.pi * E * D * D
    for tier, ft in tips.items():
        last_t, last_s = 0.0, 1.0
        for psi in np.linspace(0.002, 0.1, 50):
            s = ft.step(StageInput(depth=D, psi=float(psi)), DT)
            t, stick, _ = twist_virgin(D, float(psi), R, E, G, MU, MU)
            assert -s.torque_z == pytest.approx(t, rel=0.015 if psi > 0.01 else 0.05), (tier, psi)
            assert s.stick_ratio == pytest.approx(stick, abs=0.03), (tier, psi)
            assert -s.torque_z > last_t and s.stick_ratio <= last_s
            last_t, last_s = -s.torque_z, s.stick_ratio
            assert np.all(np.abs(s.force[:2]) < 1e-12 * p)
        # saturation near the Winkler disc's full slip: c = 8/15 (parabolic pressure) to first order in d / R
        assert last_t / (MU * p * A) == pytest.approx(full_slip_coefficient("parabolic"), rel=0.04)


def test_bundle_stick_region_shrinks_from_the_rim() -> None:
    ft = pressed("bundle", 0.1e-3)
    s = ft.step(StageInput(depth=D, psi=0.02), DT)
    assert s.nodes is not None
    r = np.hypot(s.nodes.position[:, 0], s.nodes.position[:, 1])
    assert r[~s.nodes.stick].min() > r[s.nodes.stick].max() - 0.15e-3  # slipping annulus outside the stuck disc


def test_full_slip_coefficients() -> None:
    """c of T = c mu P a by quadrature of mu p r over the disc for each pressure distribution."""
    r = np.linspace(0.0, 1.0, 200001)
    for name, p in (("uniform", np.ones_like(r)), ("parabolic", 1 - r**2), ("hertz", np.sqrt(1 - r**2))):
        t = np.trapezoid(p * r * r, r)
        n = np.trapezoid(p * r, r)
        assert t / n == pytest.approx(full_slip_coefficient(name), rel=1e-6)
    assert full_slip_coefficient("hertz") == 3 * math.pi / 16


@pytest.mark.parametrize("tier", ["bundle", "lumped"])
def test_combined_slide_and_twist_at_gross_slip(tier: str) -> None:
    """Proportional slide + twist with the instantaneous centre 3 a off the axis, far past gross slip: |F| and Tz
    against the integral of mu p with the rigid motion's slip directions (1 % : finite rotation, lattice)."""
    ft = pressed(tier)
    v, w = 0.02, 0.02 / (3 * A)
    for k in range(1, 201):
        s = ft.step(StageInput(depth=D, x=v * DT * k, psi=w * DT * k, vx=v, omega=w), DT * 10)
    fx, fy, tz = gross_slip_wrench(D, v, 0.0, w, R, E, MU)
    assert math.hypot(*s.force[:2]) == pytest.approx(math.hypot(fx, fy), rel=0.01)
    assert s.torque_z == pytest.approx(tz, rel=0.02)


@pytest.mark.parametrize("tier", ["bundle", "lumped"])
def test_twist_never_creates_energy(tier: str) -> None:
    """Twist, reverse, twist: the stage's trapezoidal work (torque about the axis) covers the energy change."""
    ft = pressed(tier, 0.1e-3)
    prev = ft.step(StageInput(depth=D), DT)
    psis = np.r_[np.linspace(0, 0.06, 30), np.linspace(0.06, -0.03, 40), np.linspace(-0.03, 0.05, 40)]
    for a, b in itertools.pairwise(psis.tolist()):
        s = ft.step(StageInput(depth=D, psi=float(b)), DT)
        work = -0.5 * (prev.torque_z + s.torque_z) * (b - a)
        assert s.elastic_energy - prev.elastic_energy <= work + 1e-7 * abs(work) + 1e-15
        prev = s


@pytest.mark.parametrize(("kw", "word"), [({"tier": "bundle", "shape": "cylinder"}, "cylinder"),
                                          ({"tier": "surface", "shape": "cylinder"}, "cylinder"),
                                          ({"tier": "seed", "shape": "cylinder"}, "cylinder"),
                                          ({"tier": "surface", "shape": "fingerpad"}, "fingerpad")])
def test_shapes_without_yaw_refuse_it_by_name(kw: dict[str, str], word: str) -> None:
    ft = Fingertip(FingertipConfig(node_spacing=1e-3, **kw))  # type: ignore[arg-type]
    with pytest.raises(ValueError, match=rf"stage.psi = 0.1 rad.*{word}.*yaw"):
        ft.step(StageInput(depth=1e-4, psi=0.1), DT)
    with pytest.raises(ValueError, match=rf"stages\[1\].omega = 2.0.*{word}"):
        ft.run(np.array([[1e-4, 0, 0, 0, 0, 0, 0, 0], [1e-4, 0, 0, 0, 0, 0, 0, 2.0]]), DT)


@pytest.mark.parametrize("tier", ["bundle", "lumped", "surface"])
def test_run_with_yaw_equals_step(tier: str) -> None:
    rows = np.array([[D * min(k, 10) / 10, 1e-5 * k, 0, 0.01, 0, 0, 0.002 * k, 2.0] for k in range(1, 40)])
    a = pressed(tier, 0.1e-3).run(rows, DT)
    ft = pressed(tier, 0.1e-3)
    b = [ft.step(StageInput(*r), DT) for r in rows.tolist()]
    assert np.array_equal(a.force, np.array([s.force for s in b]))
    assert np.array_equal(a.moment, np.array([s.moment for s in b]))
