"""The surface tier: implicit Voigt membrane + cantilevers + node mass with a per-node friction solve.

Most runs use a 1 mm grid (about 60 contact nodes at 1 mm depth) so the suite stays fast; the
properties tested do not depend on the resolution.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import scipy.sparse as sp

from fingertip_sim.model.config import FingertipConfig
from fingertip_sim.model.fingertip import Fingertip
from fingertip_sim.model.membrane import PrefixMembrane
from fingertip_sim.model.state import ContactState, NodeArrays, Phase, StageInput
from fingertip_sim.model.tiers.surface import SurfaceSolver
from fingertip_sim.model.tiers.surface.nonsmooth_gs import COARSE_EVERY_NODES
from fingertip_sim.model.timeseries import press_slide_profile, stage_array
from fingertip_sim.studies.stability_envelope import ENERGY_RTOL, cells, run_cell
from fingertip_sim.studies.tradeoff import SCENES, lumped_gross_slip

D = 1e-3
V = 5e-3
COARSE = 1e-3


def make(**kw: object) -> Fingertip:
    kw.setdefault("node_spacing", COARSE)
    return Fingertip(FingertipConfig(tier="surface", **kw))  # type: ignore[arg-type]


def press(ft: Fingertip, dt: float = 1e-3, steps: int = 10, depth: float = D) -> None:
    for k in range(1, steps + 1):
        ft.step(StageInput(depth=depth * k / steps), dt)


def keep(st: ContactState) -> ContactState:
    """The state with copies of its per-node arrays (the solver's views are valid until its next step)."""
    if st.nodes is None:
        return st
    nodes = NodeArrays(**{f.name: np.copy(getattr(st.nodes, f.name)) for f in dataclasses.fields(NodeArrays)})
    return dataclasses.replace(st, nodes=nodes)


def run(ft: Fingertip, xs: np.ndarray, dt: float, depth: float = D) -> list[ContactState]:
    out = []
    prev = xs[0]
    for x in xs:
        out.append(keep(ft.step(StageInput(depth=depth, x=float(x), vx=float((x - prev) / dt)), dt)))
        prev = x
    return out


def check_friction_limit(ft: Fingertip, st: ContactState) -> None:
    """No node, and so not the whole contact, carries more than its static limit."""
    assert st.nodes is not None
    f = np.hypot(st.nodes.friction_force[:, 0], st.nodes.friction_force[:, 1])
    limit = ft.config.mu_static * st.nodes.normal_force
    assert np.all(f <= limit * (1 + 1e-9) + 1e-15)
    assert np.hypot(*st.force[:2]) <= ft.config.mu_static * st.normal_force * (1 + 1e-9)


Run = tuple[Fingertip, np.ndarray, list[ContactState]]


@pytest.fixture(scope="module")
def monotonic() -> Run:
    ft = make()
    press(ft)
    dt = 1e-3
    xs = np.arange(1, 501) * V * dt  # 2.5 mm, well past gross slip (about 1.5 mm here)
    return ft, xs, run(ft, xs, dt)


def test_steady_sliding_is_mu_k_times_the_normal_force(monotonic: Run) -> None:
    ft, _, states = monotonic
    st = states[-1]
    assert st.phase == Phase.GROSS_SLIP and st.stick_ratio == 0.0
    assert -st.force[0] == pytest.approx(ft.config.mu_kinetic * st.normal_force, rel=5e-3)
    assert abs(st.force[1]) < 1e-3 * st.normal_force
    # Smooth rise and plateau, no jump: steps of the friction force stay small.
    fx = np.array([-s.force[0] for s in states])
    assert np.max(np.abs(np.diff(fx))) < 0.02 * ft.config.mu_kinetic * st.normal_force


def test_never_above_the_friction_limit(monotonic: Run) -> None:
    ft, _, states = monotonic
    for st in states:
        check_friction_limit(ft, st)


def test_slip_starts_at_the_periphery_and_the_stick_region_shrinks(
    monotonic: Run,
) -> None:
    _, _, states = monotonic
    first = next(s for s in states if s.nodes is not None and not s.nodes.stick.all())
    assert first.nodes is not None
    # Radius from the contact's centre (the free ends have moved with the base by then).
    pos = first.nodes.position[:, :2] - first.nodes.displacement
    r = np.hypot(pos[:, 0] - pos[:, 0].mean(), pos[:, 1])
    assert np.all(r[~first.nodes.stick] >= 0.8 * r.max())
    # Monotonic loading: each step's stuck set lies inside the previous one, and the centre goes last.
    prev = np.ones(first.n_contact, dtype=bool)
    ratios = []
    for st in states:
        assert st.nodes is not None
        assert not np.any(st.nodes.stick & ~prev)
        prev = st.nodes.stick
        ratios.append(st.stick_ratio)
    assert np.all(np.diff(ratios) <= 0.0)
    last = next(s for s in reversed(states) if s.nodes is not None and s.nodes.stick.any())
    assert last.nodes is not None
    assert last.nodes.stick[int(np.argmin(r))]


@pytest.mark.parametrize("dt", [1e-6, 1e-2])
def test_finite_and_within_the_limit_at_extreme_steps(dt: float) -> None:
    ft = make()
    press(ft, dt=dt, steps=5)
    n = 300 if dt < 1e-4 else 60
    v = 0.05 if dt < 1e-4 else V  # enough travel at the tiny step to start slipping
    # Slide, reverse, lift off halfway through and press again: nodes leave and re-enter contact.
    xs = np.concatenate([np.arange(1, n + 1), np.arange(n - 1, -n, -1)]) * v * dt
    depths = np.where(np.arange(xs.size) % 97 < 80, D, 0.5 * D)
    prev = 0.0
    for x, d in zip(xs, depths, strict=True):
        st = ft.step(StageInput(depth=float(d), x=float(x), vx=float((x - prev) / dt)), dt)
        prev = x
        assert st.is_finite()
        check_friction_limit(ft, st)
    ft.step(StageInput(depth=-1e-3), dt)
    st = ft.step(StageInput(depth=D), dt)
    assert st.is_finite() and st.phase == Phase.STICK


def test_reversal_before_gross_slip_closes_a_hysteresis_loop() -> None:
    ft = make()
    press(ft)
    dt = 1e-3
    amp = 0.8e-3  # partial slip: gross slip is near 1.5 mm
    k = round(amp / (V * dt))
    up = np.arange(1, k + 1) * V * dt
    down = up[::-1][1:]
    xs = np.concatenate([up, down, -up, -down, up])
    states = run(ft, xs, dt)
    fx = np.array([-s.force[0] for s in states])
    i_peak, i_end = k - 1, xs.size - 1
    assert 0.0 < states[i_peak].stick_ratio < 1.0
    # Open in the middle: at the same displacement the unloading branch lies below the first loading,
    # the reloading branch above the unloading one ...
    half = k // 2 - 1
    assert xs[half] == pytest.approx(xs[2 * k - 2 - half])
    assert fx[2 * k - 2 - half] < fx[half] - 0.02 * fx[i_peak]
    assert fx[4 * k - 2 + half] > fx[2 * k - 2 - half] + 0.02 * fx[i_peak]
    # ... so a cycle dissipates energy,
    work = float(np.sum(0.5 * (fx[k:] + fx[k - 1 : -1]) * np.diff(xs[k - 1 :])))
    assert work > 0.02 * fx[i_peak] * amp
    # ... and it closes where it started: back at +amp after the cycle, the force is the peak force,
    assert fx[i_end] == pytest.approx(fx[i_peak], rel=0.01)
    # with the negative peak mirroring the positive one.
    assert -fx[3 * k - 2] == pytest.approx(fx[i_peak], rel=0.01)


def test_faster_sliding_gives_a_larger_force_with_viscosity() -> None:
    def force_at(speed: float, viscosity: float) -> float:
        # A light skin (density 1 kg/m^3) so that inertia does not blur the rate effect of the viscosity.
        ft = make(viscosity=viscosity, density=1.0)
        press(ft)
        steps = 100
        dt = 0.5e-3 / (speed * steps)  # the same 0.5 mm of travel in the same number of steps
        states = run(ft, np.arange(1, steps + 1) * speed * dt, dt)
        return float(-states[-1].force[0])

    slow, fast = force_at(5e-3, 100.0), force_at(200e-3, 100.0)
    assert fast > slow * 1.005
    # It is the membrane's viscosity: without it the two speeds agree.
    assert force_at(200e-3, 0.0) == pytest.approx(force_at(5e-3, 0.0), rel=1e-4)


def test_converges_to_the_bundle_tier_as_the_surface_stiffness_goes_to_zero() -> None:
    """mu_s = mu_k here: with a static-kinetic drop a whole ring of equal-gap nodes breaks in one step,
    and any coupling at all can move that event by a step (a discrete jump, not a modelling error)."""
    dt = 1e-3
    xs = np.arange(1, 401) * V * dt

    def curve(tier: str, scale: float) -> np.ndarray:
        ft = Fingertip(
            FingertipConfig(tier=tier, node_spacing=COARSE, surface_stiffness=scale, mu_static=0.8, mu_kinetic=0.8)
        )
        press(ft)
        return np.array([-s.force[0] for s in run(ft, xs, dt)])

    ref = curve("bundle", 1.0)
    top = float(ref.max())
    errors = [float(np.max(np.abs(curve("surface", s) - ref))) / top for s in (1.0, 1e-2, 1e-4, 0.0)]
    assert errors[0] > 0.05  # the membrane matters at full stiffness ...
    assert errors[0] > errors[1] > errors[2]  # ... less and less as it is scaled away,
    assert errors[2] < 1e-3
    assert errors[3] < 1e-9  # and without it (and with this tiny node mass) the nodes are the bundle's


def test_rubber_friction_slides_at_k_n_to_the_two_thirds() -> None:
    ft = make(friction_law="rubber")
    press(ft)
    states = run(ft, np.arange(1, 601) * V * 1e-3, 1e-3)
    st = states[-1]
    assert st.phase == Phase.GROSS_SLIP
    assert -st.force[0] == pytest.approx(ft.config.rubber_k * st.normal_force ** (2 / 3), rel=5e-3)


def test_cylinder_strip_slides_at_mu_k() -> None:
    ft = make(shape="cylinder", node_spacing=0.5e-3)
    press(ft)
    states = run(ft, np.arange(1, 601) * V * 1e-3, 1e-3)
    st = states[-1]
    assert st.phase == Phase.GROSS_SLIP
    assert -st.force[0] == pytest.approx(ft.config.mu_kinetic * st.normal_force, rel=5e-3)
    assert any(0.0 < s.stick_ratio < 1.0 for s in states)


def test_bad_step_input_is_rejected() -> None:
    ft = make()
    with pytest.raises(ValueError, match="dt"):
        ft.solver.step(StageInput(depth=D), float("nan"))
    with pytest.raises(ValueError, match="depth"):
        ft.solver.step(StageInput(depth=float("inf")), 1e-3)
    assert ft.solver.max_stable_dt() is None


def test_without_the_membrane_it_reports_what_the_bundle_reports() -> None:
    """Same wrench (moment included), positions and stick map as the bundle on an oblique slide."""
    states = {}
    for tier in ("bundle", "surface"):
        ft = Fingertip(FingertipConfig(tier=tier, node_spacing=COARSE, surface_stiffness=0.0, mu_static=0.8))
        press(ft)
        for k in range(1, 201):
            st = ft.step(StageInput(depth=D, x=k * 5e-6, y=k * 1e-6, vx=5e-3, vy=1e-3), 1e-3)
        states[tier] = keep(st)
    a, b = states["bundle"], states["surface"]
    assert 0.0 < a.stick_ratio < 1.0 and b.stick_ratio == pytest.approx(a.stick_ratio, abs=1e-12)
    np.testing.assert_allclose(b.force, a.force, rtol=1e-8, atol=1e-12)
    np.testing.assert_allclose(b.moment, a.moment, rtol=1e-7, atol=1e-12)
    assert a.nodes is not None and b.nodes is not None
    np.testing.assert_allclose(b.nodes.position, a.nodes.position, atol=1e-9)
    np.testing.assert_array_equal(b.nodes.stick, a.nodes.stick)


@pytest.mark.parametrize("law", ["coulomb", "rubber"])
@pytest.mark.parametrize("tolerance", [1e-4, None])
def test_gauss_seidel_agrees_with_the_active_set_reference(law: str, tolerance: float | None) -> None:
    """The default solver against the exact active-set one: same friction curve and stick ratio through stick,
    partial slip (mu_s > mu_k, so nodes also drop from static to kinetic) and gross slip. Measured at tolerance
    1e-4: RMS 1.7e-5 and 1.6e-5 (coulomb, rubber) of the peak force, largest 8e-5, the stick ratios equal; at the
    default 1e-3: RMS 3.2e-4 and 1.2e-4, largest 3.6e-3 and 5.3e-4, and a ring's two nodes drop from static to
    kinetic one step early (2/61 of the stick ratio in that step)."""
    xs = np.arange(1, 601 if law == "rubber" else 401) * V * 1e-3

    settings = {} if tolerance is None else {"surface_tolerance": tolerance}

    def curve(solver: str) -> np.ndarray:
        ft = make(friction_law=law, surface_solver=solver, **settings)
        press(ft)
        return np.array([[-s.force[0], s.stick_ratio] for s in run(ft, xs, 1e-3)])

    fast, ref = curve("gauss_seidel"), curve("active_set")
    assert np.any((ref[:, 1] > 0.0) & (ref[:, 1] < 1.0)) and ref[-1, 1] == 0.0
    top = float(ref[:, 0].max())
    err = np.abs(fast[:, 0] - ref[:, 0]) / top
    tight = tolerance is not None
    assert np.sqrt(np.mean(err**2)) < (5e-5 if tight else 5e-4)
    assert np.max(err) < (5e-4 if tight else 5e-3)
    assert np.max(np.abs(fast[:, 1] - ref[:, 1])) <= (0.5 if tight else 2.5) / 61  # nodes' area
    assert np.mean(np.abs(fast[:, 1] - ref[:, 1])) < (1e-5 if tight else 1e-3)


def test_sweep_cap_is_counted_and_the_law_still_holds() -> None:
    ft = make(surface_max_sweeps=2)
    press(ft)
    states = run(ft, np.arange(1, 301) * V * 1e-3, 1e-3)
    solver = ft.solver
    assert isinstance(solver, SurfaceSolver)
    assert solver.capped_steps > 0
    for st in states:
        assert st.is_finite()
        check_friction_limit(ft, st)
    fresh = make().solver
    assert isinstance(fresh, SurfaceSolver) and fresh.capped_steps == 0


def test_elastic_energy_is_the_springs_and_membrane_energy() -> None:
    """Pressed only: the normal springs' energy. Then while everything sticks, the stage's work (trapezoidal,
    exact for linear springs) is the stored energy's change, and the kinetic energy stays zero."""
    ft = make()
    press(ft)
    st = ft.step(StageInput(depth=D), 1e-3)
    b = ft.bundle
    idx = b.contact_prefix(D)
    assert st.elastic_energy == pytest.approx(0.5 * float(np.sum(b.k_normal[idx] * (D - b.gap[idx]) ** 2)), rel=1e-12)
    energies, forces, xs = [st.elastic_energy], [st.force[0]], [0.0]
    for k in range(1, 100):
        st = ft.step(StageInput(depth=D, x=k * 5e-6, vx=V), 1e-3)
        if st.phase != Phase.STICK:  # the rim has started to slip
            break
        assert st.kinetic_energy == 0.0
        energies.append(st.elastic_energy)
        forces.append(st.force[0])
        xs.append(k * 5e-6)
    assert len(energies) > 5
    f = -np.array(forces)
    work = np.concatenate([[0.0], np.cumsum(0.5 * (f[1:] + f[:-1]) * np.diff(xs))])
    np.testing.assert_allclose(np.array(energies) - energies[0], work, rtol=1e-9, atol=1e-12 * energies[0])


def test_prefix_membrane_is_the_masked_assembly_of_every_contact_set() -> None:
    """The incrementally assembled blocks of the fast path equal the masked mesh's K_e and C_e, growing and
    shrinking (lift-off), for the hemisphere's triangles and the cylinder's links."""
    for shape in ("hemisphere", "cylinder"):
        ft = make(shape=shape)
        solver = ft.solver
        assert isinstance(solver, SurfaceSolver)
        s = solver.surface
        mem = PrefixMembrane(s.mesh, s.bundle.order, s.lame)
        total = ft.bundle.n_in_contact(2 * D)
        for n in (1, 7, total // 2, total, total // 3, total):
            mem.assemble(n)
            mats = s.matrices(n)
            for blocks, ref in ((mem.kb, mats.stiffness - sp.diags(np.repeat(mats.k_t, 2))), (mem.cb, mats.damping)):
                dense = np.zeros((2 * n, 2 * n))
                for i in range(n):
                    for j in range(mem.ptr[i], mem.ptr[i + 1]):
                        c = mem.idx[j]
                        if c < n:
                            dense[2 * i : 2 * i + 2, 2 * c : 2 * c + 2] = blocks[j].reshape(2, 2)
                expect = ref.toarray()
                np.testing.assert_allclose(dense, expect, rtol=0, atol=1e-12 * np.abs(expect).max())


@pytest.mark.parametrize("name", ["mu = 0", "depth = 1e-9 m", "reversal every step"])
def test_stage_work_covers_the_stored_energy_with_the_node_masses(name: str) -> None:
    """Frictionless or single-node contacts move their masses: the stage's force is the plate's plus their
    inertia (``inertial_force``) and the stored energy includes their ``kinetic_energy``; then the stage's
    work covers its change (without the inertia these cells showed energy 'created', up to 7 %)."""
    cell = next(c for c in cells(False) if c.name == name)
    out = run_cell(cell, "surface", COARSE)
    assert out.status == "ok", out.detail
    assert out.energy_margin >= -ENERGY_RTOL


def test_the_bench_scene_at_a_long_step_converges_in_every_step() -> None:
    """The bench's hemisphere (949 nodes) at dt = 1e-2: every step reaches the tolerance, none the sweep cap (a
    solve that cycled there once cost 3.5 ms per step and quadrupled the friction error)."""
    sc = SCENES[0]
    s_star = lumped_gross_slip(sc)
    dt = 1e-2
    profile = press_slide_profile(
        depth=sc.depth, dt=dt, press_time=sc.press_time, speed=sc.speed, slide_distance=sc.slide_factor * s_star,
        reverse_distance=sc.reverse_factor * s_star,
    )  # fmt: skip
    ft = Fingertip(sc.config(tier="surface"))
    solver = ft.solver
    assert isinstance(solver, SurfaceSolver)
    worst = 0
    for stage in profile:
        ft.step(stage, dt)
        worst = max(worst, solver.iterations)
    assert ft.bundle.n_in_contact(sc.depth) >= 900
    assert solver.capped_steps == 0
    assert worst < 100


def test_a_frictionless_contact_converges_without_the_sweep_cap() -> None:
    """mu = 0: no dissipation and no stage work through the friction, so the stopping test's energy part rests
    on its round-off allowance; without one every sliding step ran to the 2000-sweep cap (105 ms per step)."""
    ft = make(mu_static=0.0, mu_kinetic=0.0, node_spacing=0.5e-3)
    solver = ft.solver
    assert isinstance(solver, SurfaceSolver)
    stages = stage_array(press_slide_profile(depth=D, dt=1e-3, press_time=0.02, speed=V, slide_distance=0.5e-3))
    out = ft.run(stages, 1e-3)
    assert solver.capped_steps == 0
    assert solver.sweeps_total < 5 * len(stages)
    assert np.all(np.abs(out.force[:, :2]) < 1e-9)  # and no friction force at all


@pytest.mark.parametrize("spacing", [0.5e-3, 0.25e-3])
def test_a_viscosity_dominated_membrane_converges_without_the_sweep_cap(spacing: float) -> None:
    """viscosity 1e6 Pa s (an A dominated by the viscous membrane): every step within the cap. Anderson depth 2,
    or dropping Anderson after 50 sweeps, left 20-30 of these 320 steps at the 2000-sweep cap (0.5 mm); at 0.25 mm
    3 sliding steps sat at 1.0-1.2 tolerances to the cap while the coarse correction waited for 3 tolerances."""
    ft = make(viscosity=1e6, node_spacing=spacing)
    solver = ft.solver
    assert isinstance(solver, SurfaceSolver)
    stages = stage_array(press_slide_profile(depth=D, dt=1e-3, press_time=0.02, speed=V, slide_distance=1.5e-3))
    ft.run(stages, 1e-3)
    assert solver.capped_steps == 0


def test_sliding_along_x_and_along_y_give_the_same_contact() -> None:
    """The hemisphere is symmetric under a quarter turn and so is the alternating-diagonal mesh: a slide along +y is
    the slide along +x turned (measured 4e-16 of the force). With Delaunay's one-way diagonals the membrane was
    stiffer along one diagonal: 5.6e-4 of the force and 0.017 of the stick ratio apart."""
    stages = stage_array(press_slide_profile(depth=D, dt=1e-3, press_time=0.01, speed=V, slide_distance=1.5e-3))
    turned = stages.copy()
    turned[:, [1, 2, 3, 4]] = stages[:, [2, 1, 4, 3]]
    along_x = make(node_spacing=0.5e-3).run(stages, 1e-3)
    along_y = make(node_spacing=0.5e-3).run(turned, 1e-3)
    scale = float(np.abs(along_x.force[:, 0]).max())
    np.testing.assert_allclose(along_y.force[:, 1], along_x.force[:, 0], rtol=0.0, atol=1e-9 * scale)
    np.testing.assert_allclose(along_y.force[:, 0], along_x.force[:, 1], rtol=0.0, atol=1e-9 * scale)
    np.testing.assert_array_equal(along_y.stick_ratio, along_x.stick_ratio)


def test_a_fine_mesh_solve_with_a_correction_every_sweep_matches_a_tight_solve() -> None:
    """Above COARSE_EVERY_NODES contact nodes every sweep that does not converge is followed by a coarse correction
    (and Anderson's history restarts when the map changes): the result at the default tolerance is a converged one,
    as a 1e-6 solve of the same mesh gives it, within the tolerance's error (friction curve and stick ratio)."""
    stages = stage_array(press_slide_profile(depth=D, dt=1e-3, press_time=0.01, speed=V, slide_distance=0.6e-3))
    runs = []
    for tol in (1e-3, 1e-6):
        ft = make(node_spacing=0.079e-3, surface_tolerance=tol)
        solver = ft.solver
        assert isinstance(solver, SurfaceSolver)
        out = ft.run(stages, 1e-3)
        assert int(out.n_contact[-1]) >= COARSE_EVERY_NODES
        assert solver.capped_steps == 0
        runs.append((out, solver.coarse_total))
    (fast, corrections), (tight, _) = runs
    assert corrections > 0
    peak = np.abs(tight.force[:, 0]).max()
    assert np.abs(fast.force[:, 0] - tight.force[:, 0]).max() < 2e-3 * peak
    assert np.abs(fast.stick_ratio - tight.stick_ratio).max() < 0.02
