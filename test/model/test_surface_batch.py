"""The surface tier's fast path: the batch kernel (``run``) against ``step``, and the coarse correction's pieces.

``run`` and ``step`` go through the same kernel, so their outputs must agree to the last bit, across
touch-down, lift-off, rotation and both friction laws. The coarse correction (``CoarseLevels``,
``coarse_correct``) is checked against a dense Galerkin restriction built here with scipy.
"""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp

from fingertip_sim.model.config import FingertipConfig
from fingertip_sim.model.fingertip import Fingertip
from fingertip_sim.model.state import Phase, StageInput, pack_state
from fingertip_sim.model.tiers import surface as sf
from fingertip_sim.model.tiers.surface import SurfaceSolver, nonsmooth_gs
from fingertip_sim.model.tiers.surface.off_product import off_product
from fingertip_sim.model.timeseries import press_slide_profile, stage_array

D = 1e-3


def make(**kw: object) -> Fingertip:
    kw.setdefault("node_spacing", 1e-3)
    return Fingertip(FingertipConfig(tier="surface", **kw))  # type: ignore[arg-type]


def scene(dt: float = 1e-3) -> np.ndarray:
    """Press, slide, reverse, lift off for a few steps, press again and twist."""
    arr = stage_array(
        press_slide_profile(depth=D, dt=dt, press_time=0.01, speed=5e-2, slide_distance=3e-3, reverse_distance=1e-3)
    )
    lift = arr[-1:].repeat(3, axis=0)
    lift[:, 0] = -1e-4
    again = arr[:40].copy()
    again[:, 5] = np.linspace(0.0, 0.05, again.shape[0])
    return np.concatenate([arr, lift, again])


@pytest.mark.parametrize("law", ["coulomb", "rubber"])
def test_run_is_step_to_the_last_bit(law: str) -> None:
    stages = scene()
    a, b = make(friction_law=law), make(friction_law=law)
    batch = a.run(stages, 1e-3)
    rows = np.empty((stages.shape[0], 11))
    sweeps_a = a.solver
    assert isinstance(sweeps_a, SurfaceSolver)
    for k, r in enumerate(stages):
        pack_state(b.step(StageInput(*r.tolist()), 1e-3), rows[k])
    np.testing.assert_array_equal(np.c_[batch.force, batch.moment], rows[:, :6])
    np.testing.assert_array_equal(batch.stick_ratio, rows[:, 6])
    np.testing.assert_array_equal(batch.elastic_energy, rows[:, 10])
    np.testing.assert_array_equal(batch.n_contact, rows[:, 9].astype(np.int64))
    assert (batch.n_contact == 0).sum() == 3 and batch.phase.max() == 3
    sb = b.solver
    assert isinstance(sb, SurfaceSolver)
    assert sweeps_a.sweeps_total == sb.sweeps_total > 0


def test_run_and_step_mix() -> None:
    """The state carries across: half the run by ``run``, the rest by ``step``, equals ``run`` throughout."""
    stages = scene()
    whole = make().run(stages, 1e-3)
    ft = make()
    half = stages.shape[0] // 2
    first = ft.run(stages[:half], 1e-3)
    rest = [ft.step(StageInput(*r.tolist()), 1e-3).force for r in stages[half:]]
    np.testing.assert_array_equal(np.r_[first.force, np.array(rest)], whole.force)


def test_run_rejects_a_depth_beyond_the_fingertip() -> None:
    ft = make()
    solver = ft.solver
    assert isinstance(solver, SurfaceSolver)
    stages = scene()[:5].copy()
    stages[3, 0] = ft.bundle.shape.base_height
    with pytest.raises(ValueError, match=r"stage\.depth"):
        solver.run(stages, 1e-3)


def test_coarse_levels_are_prefixes_and_nest() -> None:
    """Every level's aggregates touching the first n nodes are a prefix, and each aggregate's parent holds it."""
    ft = make(node_spacing=0.5e-3)
    solver = ft.solver
    assert isinstance(solver, SurfaceSolver)
    lv = solver._levels
    assert lv is not None and lv.levels >= 3
    lattice = ft.bundle.lattice_index()[ft.bundle.order]
    nact = np.zeros(lv.levels + 1, dtype=np.int64)
    for n in (1, 5, 60, 241, ft.bundle.size):
        lv.active(n, nact)
        used = np.unique(lv.agg[:n])
        np.testing.assert_array_equal(used, np.arange(nact[1]))
        for level in range(1, lv.levels):
            a = lv.off[level] + np.arange(nact[level])
            parents = lv.parent[a]
            assert parents.max() < lv.off[level + 1] + nact[level + 1]
    # a level-1 aggregate is a 2 x 2 square of the lattice
    ij = lattice - lattice.min(axis=0)
    for a in range(0, lv.off[2], 37):
        members = ij[lv.agg == a]
        assert np.all(members // 2 == members[0] // 2)


def slid(distance: float) -> tuple[SurfaceSolver, int]:
    """A 0.5 mm-grid solver pressed to D and slid ``distance`` at 5 mm/s, and its contact-node count."""
    ft = make(node_spacing=0.5e-3)
    solver = ft.solver
    assert isinstance(solver, SurfaceSolver)
    stages = stage_array(press_slide_profile(depth=D, dt=1e-3, press_time=0.01, speed=5e-3, slide_distance=distance))
    ft.run(stages, 1e-3)
    return solver, ft.bundle.n_in_contact(D)


def system_matrix(solver: SurfaceSolver, n: int) -> sp.csr_matrix:
    """A of the current contact set assembled from the kernel's diagonal blocks and fixed-width rows."""
    ncol, oa, diag = solver._ncol, solver._ofd[0], solver._dg[0]
    rows, cols, vals = [], [], []
    for i in range(n):
        for c, blk in [(i, diag[i])] + [(int(ncol[i, j]), oa[i, j]) for j in range(sf.WIDTH) if ncol[i, j] != i]:
            for q in range(2):
                for r in range(2):
                    rows.append(2 * i + q)
                    cols.append(2 * c + r)
                    vals.append(blk[2 * q + r])
    return sp.csr_matrix((vals, (rows, cols)), shape=(2 * n, 2 * n))


def test_coarse_correction_is_the_galerkin_restriction_and_lowers_the_potential() -> None:
    """The level-1 system assembled by the kernel equals P^T H P (P: aggregate indicators on the sliding nodes,
    H the linearised Hessian), level 2's likewise, and the corrected velocities have a lower step potential: in
    gross slip from an empty cache, then with a third of the nodes stuck and back (the cache's incremental
    updates)."""
    solver, n = slid(2e-3)
    dt = 1e-3
    v0 = solver._state[sf.S_V, :n].copy()
    assert not solver._stuck[:n].any()  # gross slip
    # perturb by a smooth field, as the slow modes a sweep leaves
    xy = solver._nodes[sf.N_X : sf.N_Y + 1, :n].T
    v_slip = v0 + 1e-4 * np.c_[np.cos(300.0 * xy[:, 1]), np.sin(200.0 * xy[:, 0])]
    ncol, oa, diag = solver._ncol, solver._ofd[0], solver._dg[0]
    b = solver._b[: 2 * n]
    limit = solver._work[sf.W_LIMIT, :n]
    visc = solver._work[sf.W_VISC, :n]
    a = system_matrix(solver, n)

    def potential(u: np.ndarray) -> float:
        f = u.ravel()
        speed = np.hypot(u[:, 0], u[:, 1])
        return float(0.5 * f @ (a @ f) - b @ f + dt * np.sum(limit * speed + 0.5 * visc * speed**2))

    lv = solver._levels
    assert lv is not None
    hv, hd = np.zeros_like(solver._hv), np.zeros_like(solver._hd)
    hr, hx = np.zeros_like(solver._hr), np.zeros_like(solver._hx)
    cfree = np.zeros(solver._cfree.shape, dtype=bool)  # empty cache: every node is added
    na = int(solver._nact[1])
    every_third = np.arange(n) % 3 == 0
    for stuck in (np.zeros(n, dtype=bool), every_third, np.zeros(n, dtype=bool)):
        v = np.where(stuck[:, None], 0.0, v_slip)
        free = ~stuck
        speed = np.where(free, np.hypot(v[:, 0], v[:, 1]), 1.0)
        d = v / speed[:, None]
        w = dt * limit / speed
        # the potential's gradient at the sliding nodes (the kernel takes it from the sweep's residual)
        grad = (a @ v.ravel() - b).reshape(n, 2) + (w + dt * visc)[:, None] * v
        u = v.copy()
        rest = np.zeros((n, 2))
        problem = sf.Problem(ncol, oa, diag, solver._eig, solver._cmap, b, limit, visc, visc, rest, rest)
        it = sf.Iterate(u, limit, rest, stuck, rest, grad)
        levels = sf.Levels(lv.agg, lv.off, solver._nact, lv.ptr, lv.col, lv.up_map, lv.parent, hv, hd, hr, hx,
                           np.zeros((4, n)), cfree)  # fmt: skip
        sf.coarse_correct(problem, dt, it, levels)
        tangent = [w[i] * (np.eye(2) - np.outer(d[i], d[i])) + dt * visc[i] * np.eye(2) for i in range(n)]
        h = a + sp.block_diag(tangent)
        keep = np.repeat(free, 2).astype(float)
        p = sp.csr_matrix((keep, (np.arange(2 * n), np.c_[2 * lv.agg[:n], 2 * lv.agg[:n] + 1].ravel())))
        p.resize((2 * n, 2 * na))
        expect = (p.T @ h @ p).toarray()
        got = np.zeros((2 * na, 2 * na))
        for k in range(na):
            got[2 * k : 2 * k + 2, 2 * k : 2 * k + 2] = hd[k].reshape(2, 2)
            for j in range(lv.ptr[k], lv.ptr[k + 1]):
                c = int(lv.col[j])
                if c < na:
                    got[2 * k : 2 * k + 2, 2 * c : 2 * c + 2] = hv[j].reshape(2, 2)
        np.testing.assert_allclose(got, expect, rtol=1e-12, atol=1e-12 * np.abs(expect).max())
        # level 2, from the cache carried up the levels: P2^T H P2 with P2 = P times the level-1 -> 2 aggregation
        lo, n2 = int(lv.off[2]), int(solver._nact[2])
        dof2 = (2 * (lv.parent[:na] - lo))[:, None] + np.array([0, 1])
        up = sp.csr_matrix((np.ones(2 * na), (np.arange(2 * na), dof2.ravel())), shape=(2 * na, 2 * n2))
        expect2 = (up.T @ p.T @ h @ p @ up).toarray()
        got2 = np.zeros((2 * n2, 2 * n2))
        for k in range(n2):
            got2[2 * k : 2 * k + 2, 2 * k : 2 * k + 2] = hd[lo + k].reshape(2, 2)
            for j in range(lv.ptr[lo + k], lv.ptr[lo + k + 1]):
                c = int(lv.col[j]) - lo
                if c < n2:
                    got2[2 * k : 2 * k + 2, 2 * c : 2 * c + 2] = hv[j].reshape(2, 2)
        np.testing.assert_allclose(got2, expect2, rtol=1e-12, atol=1e-12 * np.abs(expect2).max())
        assert np.array_equal(cfree[:n], free)
        assert potential(u) < potential(v)
        assert np.all(u[stuck] == 0.0)


@pytest.mark.parametrize(
    "shape,spacing", [("hemisphere", 0.1e-3), ("hemisphere", 0.5e-3), ("hemisphere", 3e-3), ("cylinder", 0.1e-3)]
)
def test_every_mesh_fits_the_fixed_width_rows(shape: str, spacing: float) -> None:
    """The kernels' neighbour loops have a fixed length (``WIDTH``); the lattice meshes never need more."""
    solver = Fingertip(FingertipConfig(tier="surface", shape=shape, node_spacing=spacing)).solver  # type: ignore[arg-type]
    assert isinstance(solver, SurfaceSolver)
    assert solver._membrane is not None
    sf.check_width(solver._membrane)  # raises beyond the width
    assert int(np.diff(solver._membrane.ptr).max()) - 1 <= sf.WIDTH


def test_a_mesh_wider_than_the_rows_is_refused_by_name() -> None:
    solver = make().solver
    assert isinstance(solver, SurfaceSolver) and solver._membrane is not None
    wide = solver._membrane
    saved = wide.ptr.copy()
    try:
        wide.ptr[1:] = saved[1:] + np.arange(1, saved.size) * sf.WIDTH  # every row claims 8 more blocks
        with pytest.raises(ValueError, match="neighbours; the surface tier handles at most 8"):
            sf.check_width(wide)
    finally:
        wide.ptr[:] = saved


def test_the_residual_after_a_sweep_is_the_momentum_balance_left() -> None:
    """The sweep's residual (its later neighbours' updates: A_off v less each update's view of it) equals
    A v - b - dt f in full after it, and the product A_off v it carries stays the product in full."""
    solver, n = slid(0.6e-3)
    dt = 1e-3
    st, w = solver._state, solver._work
    assert 0 < int(solver._stuck[:n].sum()) < n  # partial slip: both kinds of node
    v = st[sf.S_V, :n]
    xy = solver._nodes[sf.N_X : sf.N_Y + 1, :n].T
    v[:] = v + 1e-5 * np.c_[np.sin(400.0 * xy[:, 0]), np.cos(300.0 * xy[:, 1])] * ~solver._stuck[:n, None]
    rho = np.full((n, 2), np.nan)  # every entry written by the sweep
    problem = sf.Problem(
        solver._ncol, solver._ofd[0], solver._dg[0], solver._eig, solver._cmap, solver._b[: 2 * n], w[sf.W_FK, :n],
        w[sf.W_VISC, :n], w[sf.W_KC, :n], st[sf.S_E0, :n], st[sf.S_DROOT, :n],
    )  # fmt: skip
    offv = np.full((n, 2), np.nan)
    off_product(solver._ncol, solver._ofd[0], v, offv)  # the sweep's entry condition: A_off v
    it = sf.Iterate(v, w[sf.W_LIMIT, :n], st[sf.S_FRIC, :n], solver._stuck[:n], offv, rho)
    nonsmooth_gs._sweep(problem, dt, False, it)
    nonsmooth_gs._residual(it)
    a = system_matrix(solver, n)
    full = (a @ v.ravel() - solver._b[: 2 * n]).reshape(n, 2) - dt * st[sf.S_FRIC, :n]
    scale = float(np.abs(solver._b[: 2 * n]).max())
    np.testing.assert_allclose(rho, full, rtol=0.0, atol=1e-9 * scale)
    diag = sp.block_diag([solver._dg[0][i].reshape(2, 2) for i in range(n)], format="csr")
    np.testing.assert_allclose(offv.ravel(), (a - diag) @ v.ravel(), rtol=0.0, atol=1e-9 * scale)
    assert float(np.abs(rho).max()) > 1e-6 * scale  # the sweep did leave a residual to find


def test_k_u_carried_from_step_to_step_is_the_product_in_full() -> None:
    """``_finish`` carries K u = K (p - r) from step to step with its off-diagonal part read off the solve's A_off v
    (C = beta K): after sliding into gross slip it equals the product with K assembled from the blocks."""
    solver, n = slid(2e-3)
    ncol, ko, kd = solver._ncol, solver._ofd[1], solver._dg[1]
    st = solver._state
    u = st[sf.S_P, :n] - st[sf.S_ROOT, :n]
    kt = solver._nodes[sf.N_KT, :n]
    full = np.empty((n, 2))
    for i in range(n):
        k = kd[i].reshape(2, 2) + kt[i] * np.eye(2)
        acc = k @ u[i]
        for j in range(sf.WIDTH):
            acc = acc + ko[i, j].reshape(2, 2) @ u[int(ncol[i, j])]
        full[i] = acc
    assert float(np.abs(st[sf.S_V, :n]).max()) > 0.0  # sliding: the carried product has been updated
    scale = float(np.abs(full).max())
    np.testing.assert_allclose(solver._ku[: 2 * n].reshape(n, 2), full, rtol=0.0, atol=1e-9 * scale)


def system_arrays(solver: SurfaceSolver, n: int) -> dict[str, np.ndarray]:
    """The kernel's system of the first n nodes (``build_system``'s rows)."""
    return {
        "ncol": solver._ncol[:n].copy(), "ofd": solver._ofd[:, :n].copy(), "dg": solver._dg[:, :n].copy(),
        "eig": solver._eig[:n].copy(), "cmap": solver._cmap[:, :n].copy(),
    }  # fmt: skip


def test_a_system_rebuilt_in_its_changed_rows_is_the_full_build() -> None:
    """Pressing deeper and lifting partly off rebuilds only the rows whose membrane blocks changed and the new
    ones; each contact set's system is still, bit for bit, the one a solver builds from nothing at that depth."""
    grown = make(node_spacing=0.5e-3)
    solver = grown.solver
    assert isinstance(solver, SurfaceSolver)
    for depth in (0.2e-3, 0.5e-3, 1e-3, 0.6e-3, 0.3e-3, 0.8e-3):
        grown.run(np.array([[depth, 0.0, 0.0, 0.0, 0.0, 0.0]]), 1e-3)
        fresh = make(node_spacing=0.5e-3)
        fresh.run(np.array([[depth, 0.0, 0.0, 0.0, 0.0, 0.0]]), 1e-3)
        ref = fresh.solver
        assert isinstance(ref, SurfaceSolver)
        n = grown.bundle.n_in_contact(depth)
        assert n > 10
        got, want = system_arrays(solver, n), system_arrays(ref, n)
        for name in want:
            np.testing.assert_array_equal(got[name], want[name], err_msg=f"{name} at depth {depth}")


def test_each_block_knows_the_slot_of_its_transpose() -> None:
    """``cmap[1]`` (from ``PrefixMembrane.tslot``): block (i, c) in slot j of row i has (c, i) in slot cmap[1, i, j]
    of row c, in every contact set."""
    ft = make(node_spacing=0.5e-3)
    solver = ft.solver
    assert isinstance(solver, SurfaceSolver)
    for depth in (0.3e-3, 1e-3):
        ft.run(np.array([[depth, 0.0, 0.0, 0.0, 0.0, 0.0]]), 1e-3)
        n = ft.bundle.n_in_contact(depth)
        ncol, cmap = solver._ncol, solver._cmap
        pairs = 0
        for i in range(n):
            for j in range(sf.WIDTH):
                c = int(ncol[i, j])
                if c != i:
                    assert ncol[c, cmap[1, i, j]] == i
                    pairs += 1
        assert pairs > n


def test_a_depth_change_within_one_contact_set_updates_the_normal_forces() -> None:
    """The normal forces and limits are kept from step to step while the depth and the contact set stay; a new depth
    with the same nodes in contact recomputes them (f_z = sum k_n (d - g) at each depth)."""
    ft = make(node_spacing=0.5e-3)
    b = ft.bundle
    d1 = 1e-3
    n = b.n_in_contact(d1)
    gaps = np.sort(b.gap)
    d2 = 0.5 * (d1 + float(gaps[n - 1]))  # between the last node's gap and d1: the same n
    assert b.n_in_contact(d2) == n
    o = b.order[:n]
    for depth in (d1, d1, d2, d2, d1):
        out = ft.run(np.array([[depth, 0.0, 0.0, 0.0, 0.0, 0.0]]), 1e-3)
        expect = float(np.sum(b.k_normal[o] * (depth - b.gap[o])))
        assert out.force[0, 2] == pytest.approx(expect, rel=1e-12)


def test_a_reversal_in_gross_slip_starts_its_nodes_from_rest() -> None:
    """At a reversal every node slides against its root's new motion; started from rest (they stick first) the
    reversal step takes a few sweeps. From their old velocities it took ~100 on the bench hemisphere (949 nodes)."""
    ft = make(node_spacing=0.25e-3, surface_tolerance=1e-3)
    solver = ft.solver
    assert isinstance(solver, SurfaceSolver)
    stages = stage_array(
        press_slide_profile(depth=D, dt=1e-3, press_time=0.02, speed=5e-3, slide_distance=2.5e-3, reverse_distance=2e-4)
    )
    vx = stages[:, 3]
    turn = int(np.flatnonzero(vx < 0.0)[0])
    before = ft.run(stages[:turn], 1e-3)
    assert before.phase[-1] == int(Phase.GROSS_SLIP)
    sweeps = []
    for r in stages[turn : turn + 5]:
        ft.run(r[None, :], 1e-3)
        sweeps.append(solver.iterations)
    assert max(sweeps) <= 5, sweeps
