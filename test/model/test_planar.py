"""Planar motion of the contact: slides in any direction and twists about the plate normal (lumped, bundle, surface,
seed), refusals."""

from __future__ import annotations

import dataclasses
import itertools
import math

import numpy as np
import pytest

from fingertip_sim.model.config import FingertipConfig
from fingertip_sim.model.fingertip import Fingertip
from fingertip_sim.model.state import ContactState, StageInput
from fingertip_sim.model.tiers.lumped_planar import full_slip_coefficient, gross_slip_wrench, twist_virgin
from fingertip_sim.model.tiers.seed import SeedSolver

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


@pytest.mark.parametrize("tier", ["bundle", "lumped", "surface"])
def test_twist_never_creates_energy(tier: str) -> None:
    """Twist, reverse, twist: the stage's trapezoidal work (torque about the axis) covers the energy change in every
    step. The surface tier massless (its nodes' inertial torque is not the plate's), without the membrane's viscosity
    (backward Euler's viscous force flips at a reversal, which the trapezoid averages: 3e-4 of that step's work) and
    solved to 1e-10 (at the default 1e-3 its stopping test leaves up to 1.6e-4 of a step's work): its co-rotating
    elastic membrane and cantilevers then store what the stage puts in, less the friction's dissipation. At the
    defaults the stability study's cumulative check, with the inertial torque, holds (test_stability_envelope.py)."""
    kw = {"density": 0.0, "viscosity": 0.0, "surface_tolerance": 1e-10} if tier == "surface" else {}
    ft = pressed(tier, 0.1e-3, **kw)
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


# ---- the per-node tiers with yaw: bundle, surface (FEM membrane, implicit), seed (membrane, explicit RK6) ----


@dataclasses.dataclass(frozen=True)
class Scene:
    """A press of a per-node tier for the yaw tests. The seed tier (explicit, sub-steps of ~1e-7 s) runs a coarser,
    deeper contact with its light settings of test_seed_energy.py."""

    tier: str
    depth: float
    dt: float
    spacing: float
    extra: tuple[tuple[str, object], ...] = ()

    def tip(self, **kw: object) -> Fingertip:
        config = FingertipConfig(tier=self.tier, node_spacing=self.spacing, mu_static=MU, mu_kinetic=MU,  # type: ignore[arg-type]
                                 **{**dict(self.extra), **kw})
        ft = Fingertip(config)
        for k in range(1, 11):
            ft.step(StageInput(depth=self.depth * k / 10), self.dt)
        return ft

    @property
    def slip_distance(self) -> float:
        """The slide of gross slip of the Winkler disc, mu (E / G) d."""
        return MU * (E / G) * self.depth

    @property
    def slip_twist(self) -> float:
        """The twist at which the rim of the Winkler disc slips at the centre's load: mu (E / G) d / a."""
        return self.slip_distance / math.sqrt(2.0 * R * self.depth - self.depth**2)


SCENES = {
    "bundle": Scene("bundle", D, DT, 0.1e-3),
    "surface": Scene("surface", D, DT, 0.1e-3),
    "seed": Scene("seed", 1e-3, 1e-3, 0.7e-3, (("viscosity", 10.0), ("density", 3000.0))),
}
PER_NODE = list(SCENES)


def twist(ft: Fingertip, scene: Scene, psis: np.ndarray) -> list[ContactState]:
    """Step through the yaws ``psis`` (from the last one, 0 at first) at the scene's depth; states with nodes copied."""
    out = []
    last = 0.0
    for psi in psis.tolist():
        s = ft.step(StageInput(depth=scene.depth, psi=psi, omega=(psi - last) / scene.dt), scene.dt)
        assert s.nodes is not None
        s.nodes = dataclasses.replace(s.nodes, **{f.name: np.array(getattr(s.nodes, f.name))
                                                  for f in dataclasses.fields(s.nodes)})
        out.append(s)
        last = psi
    return out


def winkler_torsion_coefficient(depth: float) -> float:
    """c of the full-slip torque T = c mu N a of the tiers' own pressure: the hemisphere's columns, p = E (d - g) / l0
    with g = R - sqrt(R^2 - r^2), l0 = sqrt(R^2 - r^2), integrated over the contact disc (-> 8/15 as d / R -> 0)."""
    a = math.sqrt(2.0 * R * depth - depth**2)
    r = np.linspace(0.0, a, 200001)
    l0 = np.sqrt(R * R - r * r)
    p = np.maximum(depth - (R - l0), 0.0) / l0
    return float(np.trapezoid(p * r * r, r) / (np.trapezoid(p * r, r) * a))


# Isotropy tolerances (measured: bundle 1.6e-15 of the peak force and the same stick map; surface 1.7e-4 and 0.013 of
# the stick ratio, the stuck area's centroid 3 um and radius of gyration 4 um off at h = 0.1 mm: the alternating-
# diagonal mesh is symmetric under quarter turns only; seed 3.8e-3, 0.066 (8 of 121 nodes), 47 um and 65 um at
# h = 0.7 mm: its Delaunay mesh's diagonals run one way, and its explicit stick/slip events fall on other sub-steps).
ISOTROPY = {"bundle": (1e-12, 1e-12, 1e-3, 1e-3), "surface": (1e-3, 0.03, 0.1, 0.1), "seed": (0.01, 0.1, 0.2, 0.15)}


@pytest.mark.parametrize("tier", PER_NODE)
def test_a_slide_at_any_angle_is_the_x_slide_turned(tier: str) -> None:
    """Slides at 0, 30, 45, 90 and 137 deg to 1.5 times the Winkler gross-slip distance: the same |F| curve and stick
    ratio, and at half stick the stuck area, turned back, has the x slide's centroid and radius of gyration
    (tolerances ``ISOTROPY``: of the peak force, of the stick ratio, and in node spacings)."""
    scene = SCENES[tier]
    f_tol, s_tol, c_tol, g_tol = ISOTROPY[tier]
    steps = 40
    runs = {}
    for deg in (0.0, 30.0, 45.0, 90.0, 137.0):
        c, s = math.cos(math.radians(deg)), math.sin(math.radians(deg))
        ft = scene.tip()
        v = 1.5 * scene.slip_distance / (steps * scene.dt)
        rows, shapes = [], []
        for k in range(1, steps + 1):
            x = v * scene.dt * k
            st = ft.step(StageInput(depth=scene.depth, x=c * x, y=s * x, vx=c * v, vy=s * v), scene.dt)
            assert st.nodes is not None
            p = st.nodes.position[:, :2]
            back = np.c_[c * p[:, 0] + s * p[:, 1], c * p[:, 1] - s * p[:, 0]] - [x, 0.0]  # turned to the x slide
            w = st.nodes.area * st.nodes.stick
            m = max(float(w.sum()), 1e-300)
            shapes.append((*(w @ back / m), math.sqrt(float(w @ np.sum(back**2, axis=1)) / m)))
            rows.append((math.hypot(*st.force[:2]), st.stick_ratio))
        runs[deg] = (np.array(rows), np.array(shapes))
    ref, ref_shape = runs[0.0]
    half = int(np.argmin(np.abs(ref[:, 1] - 0.5)))
    assert 0.3 < ref[half, 1] < 0.7 and ref[-1, 1] < 0.2  # partial slip there, (nearly) gross slip at the end
    for deg, (rows, shape) in runs.items():
        assert np.max(np.abs(rows[:, 0] - ref[:, 0])) <= f_tol * ref[:, 0].max(), deg
        assert np.max(np.abs(rows[:, 1] - ref[:, 1])) <= s_tol, deg
        assert math.hypot(*(shape[half, :2] - ref_shape[half, :2])) <= c_tol * scene.spacing, deg
        assert abs(shape[half, 2] - ref_shape[half, 2]) <= g_tol * scene.spacing, deg


@pytest.mark.parametrize("tier", PER_NODE)
def test_twist_at_gross_slip_is_c_mu_n_a(tier: str) -> None:
    """Twisted to 5 times the rim's slip twist: T = mu sum f_n,i |p_i| of the nodes (the per-node friction laws, all
    sliding on circles) to 1 % (measured 0.47 % for the bundle, whose sliding nodes trail their roots on a chord and
    a few inner ones still stick; 5.6e-7 surface, 6.0e-5 seed), and the continuum T = c mu N a with the c of the
    tiers' column pressure (``winkler_torsion_coefficient``: 0.5341 at d = 0.1 mm, 0.5413 at 1 mm, -> 8/15 as
    d / R -> 0) to 1.5 % at h = 0.1 mm (the lattice's ragged rim), 4 % for the seed's 121 nodes at h = 0.7 mm
    (measured 0.63 %, 0.026 %, 0.028 %: bundle, surface, seed)."""
    scene = SCENES[tier]
    ft = scene.tip()
    states = twist(ft, scene, np.linspace(0.0, 5.0 * scene.slip_twist, 101)[1:])
    s = states[-1]
    assert s.nodes is not None and s.stick_ratio < 0.05
    radius = np.hypot(s.nodes.position[:, 0], s.nodes.position[:, 1])
    assert -s.torque_z == pytest.approx(MU * float(s.nodes.normal_force @ radius), rel=1e-2)
    a = math.sqrt(2.0 * R * scene.depth - scene.depth**2)
    c = winkler_torsion_coefficient(scene.depth)
    assert -s.torque_z / (MU * s.normal_force * a) == pytest.approx(c, rel=0.015 if tier != "seed" else 0.04)
    assert np.all(np.abs(s.force[:2]) < 1e-3 * MU * s.normal_force)  # a pure twist: no net shear


@pytest.mark.parametrize("tier", PER_NODE)
def test_the_stick_region_shrinks_from_the_rim_inward(tier: str) -> None:
    """As the twist grows the stick ratio falls, every node stuck at a twist was stuck at every smaller one, and the
    slipping nodes lie outside the stuck ones (an annulus, up to one node spacing of ragged boundary)."""
    scene = SCENES[tier]
    states = twist(scene.tip(), scene, np.linspace(0.0, 2.0 * scene.slip_twist, 41)[1:])
    stuck_before = np.ones(states[0].n_contact, dtype=bool)
    partial = 0
    for s in states:
        assert s.nodes is not None
        stick = s.nodes.stick
        assert not np.any(stick & ~stuck_before)
        stuck_before = stick
        if 0.0 < s.stick_ratio < 1.0:
            partial += 1
            r = np.hypot(s.nodes.position[:, 0], s.nodes.position[:, 1])
            if np.any(stick[1:]):  # beyond the centre node
                assert r[~stick].min() > r[stick].max() - 1.5 * scene.spacing
    assert partial >= 3 and states[-1].stick_ratio < states[0].stick_ratio
    ratios = [s.stick_ratio for s in states]
    assert all(b <= a for a, b in itertools.pairwise(ratios))


@pytest.mark.parametrize("tier", PER_NODE)
def test_reversing_the_twist_closes_a_hysteresis_loop(tier: str) -> None:
    """Twist to half the rim's slip twist (partial slip), back to minus that, and forward again: the contact sticks
    again on each reversal (its first reversal step is stiffer than the last loading step), the torque at zero
    twist on the way back keeps the sign of the unloading (the slipped annulus holds it), the loop encloses a
    positive work (friction dissipates) and returns to its turning point (Masing's memory). The bundle tier, whose
    Jenkins elements obey Masing's rule, follows T(psi1) - 2 T_virgin((psi1 - psi) / 2) to 1 %."""
    scene = SCENES[tier]
    p1 = 0.5 * scene.slip_twist
    n = 20 if tier == "seed" else 40  # steps from zero to the turning point
    out = np.linspace(0.0, p1, n + 1)[1:]
    back = np.linspace(p1, -p1, 2 * n + 1)[1:]
    again = np.linspace(-p1, p1, 2 * n + 1)[1:]
    path = np.r_[out, back, again]
    torque = np.array([-s.torque_z for s in twist(scene.tip(), scene, path)])
    t_out, t_back, t_again = torque[:n], torque[n : 3 * n], torque[3 * n :]
    assert 0.0 < t_out[-1] - t_out[-2] < (t_out[-1] - t_back[0])  # unloading restarts at the elastic stiffness
    zero = n - 1  # back at psi = 0
    assert back[zero] == pytest.approx(0.0, abs=1e-15)
    assert t_back[zero] < 0.0  # the reverse-slipped annulus: the torque crosses zero before the twist does
    loop = float(np.sum(0.5 * (torque[n:-1] + torque[n + 1 :]) * np.diff(path[n:])))
    assert loop > 0.05 * t_out[-1] * p1  # the base's net work over the closed loop: dissipated
    assert t_again[-1] == pytest.approx(t_out[-1], rel=0.02)
    if tier == "bundle":
        virgin = np.r_[0.0, t_out]
        for j in range(0, 2 * n, 4):
            x = 0.5 * (p1 - back[j])  # half the travel since the turn, a multiple of dpsi / 2
            tv = np.interp(x, np.r_[0.0, out], virgin)
            assert t_back[j] == pytest.approx(t_out[-1] - 2.0 * tv, abs=0.01 * t_out[-1])


def test_seed_twist_balances_its_work_with_the_frame_turn() -> None:
    """The seed tier's own balance over a twist to gross slip and back (test_seed_energy.py's check): its stage work,
    which counts the membrane's energy change when its rest lattice turns with the base, is the stored energy's change
    plus the dissipation to the RK6 truncation (measured 6.5e-5 of the work; without the frame's turn 0.21), and never
    less than the stored energy's change."""
    ft = Fingertip(FingertipConfig(tier="seed", node_spacing=2e-3, viscosity=10.0, density=3000.0))
    solver = ft.solver
    assert isinstance(solver, SeedSolver)
    dt = 1e-4
    for k in range(1, 11):
        st = ft.step(StageInput(depth=1e-3 * k / 10), dt)
    rows = []
    psi = 0.0
    for k in range(1101):
        if k:
            w = 10.0 if k <= 800 else -10.0
            psi += w * dt
            st = ft.step(StageInput(depth=1e-3, psi=psi, omega=w), dt)
        rows.append((solver.work, solver.dissipated, st.elastic_energy + st.kinetic_energy, st.stick_ratio))
    a = np.array(rows)
    work, lost, gained = (a[:, j] - a[0, j] for j in range(3))
    assert a[:801, 3].min() < 0.2 and a[-1, 3] == 1.0  # slid (all but the centre node), stuck again on the way back
    assert lost[-1] > 0.5 * work[-1] > 0.0
    assert np.max(np.abs(work - gained - lost)) <= 2e-4 * work[-1]
    assert np.min(work - gained) >= -1e-12 * work[-1]


@pytest.mark.parametrize("tolerance", [1e-4, None])
def test_surface_yaw_agrees_with_the_active_set_reference(tolerance: float | None) -> None:
    """A slide and a twist together (to 1 and 2 times their Winkler slip values, through partial to gross slip) with
    the Gauss-Seidel solve and the exact active-set one, both in the co-rotating frame: measured at tolerance 1e-4 RMS
    1.4e-5 of the peak torque (largest 7.7e-5) and of the peak force (6.7e-5), at the default 1e-3 1.4e-4 (4.8e-4) and
    1.7e-4 (5.9e-4), the stick ratios equal."""
    curves = []
    scene = Scene("surface", D, DT, 0.2e-3)
    for solver in ("gauss_seidel", "active_set"):
        kw: dict[str, object] = {"surface_solver": solver}
        if tolerance is not None:
            kw["surface_tolerance"] = tolerance
        ft = scene.tip(**kw)
        rows = []
        for k in range(1, 61):
            s = ft.step(StageInput(depth=D, x=scene.slip_distance * k / 60, psi=2.0 * scene.slip_twist * k / 60), DT)
            rows.append((-s.torque_z, s.stick_ratio, s.force[0], s.force[1]))
        curves.append(np.array(rows))
    fast, ref = curves
    assert ref[0, 1] > 0.9 and ref[-1, 1] == 0.0
    tight = tolerance is not None
    err_t = np.abs(fast[:, 0] - ref[:, 0]) / np.abs(ref[:, 0]).max()
    err_f = np.hypot(*(fast[:, 2:] - ref[:, 2:]).T) / np.hypot(*ref[:, 2:].T).max()
    for err in (err_t, err_f):
        assert np.sqrt(np.mean(err**2)) < (5e-5 if tight else 5e-4)
        assert np.max(err) < (5e-4 if tight else 5e-3)
    assert np.max(np.abs(fast[:, 1] - ref[:, 1])) <= 1e-12


def test_the_active_set_reference_follows_a_reversal_from_gross_slip() -> None:
    """Slid to twice the gross-slip distance and back past the start: the reference sticks again on the reversal as the
    Gauss-Seidel solve does (it used to hit its 100-pass cap there and jump to reverse gross slip, a sliding node's
    old velocity as the first iterate; it now starts such a node at rest). Measured RMS 7.7e-6 of the peak force,
    largest 4.9e-5, the stick ratios equal."""
    scene = Scene("surface", D, DT, 0.2e-3)
    xs = np.r_[np.linspace(0.0, 2.0, 41)[1:], np.linspace(2.0, -1.0, 61)[1:]] * scene.slip_distance
    curves = []
    for solver in ("gauss_seidel", "active_set"):
        ft = scene.tip(surface_solver=solver, surface_tolerance=1e-4)
        curves.append(np.array([[s.force[0], s.stick_ratio] for s in
                                (ft.step(StageInput(depth=D, x=float(x)), DT) for x in xs)]))
    fast, ref = curves
    assert ref[39, 1] == 0.0 and ref[40, 1] > 0.9 and ref[-1, 1] == 0.0  # gross, stuck again, gross the other way
    err = np.abs(fast[:, 0] - ref[:, 0]) / np.abs(ref[:, 0]).max()
    assert np.sqrt(np.mean(err**2)) < 5e-5 and np.max(err) < 5e-4
    assert np.max(np.abs(fast[:, 1] - ref[:, 1])) <= 1e-12
