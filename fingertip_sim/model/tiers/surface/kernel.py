"""The step kernel: roots, right-hand side and warm start, the solve and the outputs, for a batch of steps."""

from __future__ import annotations

import math
from typing import NamedTuple

from numba import njit

from fingertip_sim.model.friction import P_GAMMA, P_LAW, P_VISCOUS, RUBBER, friction_limits
from fingertip_sim.model.state import (
    B_AREA,
    B_ENERGY,
    B_FORCE,
    B_MOMENT,
    B_NCONTACT,
    B_PHASE,
    B_STICK,
    FloatArray,
)
from fingertip_sim.model.tiers.surface.layout import (
    O_DISP,
    O_FN,
    O_FRICTION,
    O_POS,
    T_CONTACT_AREA,
    T_FORCE,
    T_INERTIA,
    T_KINETIC,
    T_MOMENT,
    T_N_STICK,
    T_SPIN,
    T_STICK_AREA,
    WIDTH,
    ContactSystem,
    Data,
    Iterate,
    Levels,
    NodeIndex,
    Problem,
    RecordArray,
    Settings,
    node_rows,
    state_rows,
    work_rows,
)
from fingertip_sim.model.tiers.surface.nonsmooth_gs import (
    COARSE_EVERY_NODES,
    COARSE_MIN,
    GHOST_ENERGY,
    Options,
    gauss_seidel,
)
from fingertip_sim.model.tiers.surface.off_product import off_product, scatter_change
from fingertip_sim.model.tissue import energy_integral

_MIN_CAPACITY = 0.01  # the tolerance's force scale is at least this fraction of the normal load


class Pose(NamedTuple):
    """In: the base of one step: depth and the in-plane translation and rotation of the roots (in the step's frame,
    co-rotating with the yaw: ``advance``)."""

    depth: float  # [m]
    x: float  # [m]
    y: float  # [m]
    cos_theta: float
    sin_theta: float


@njit(cache=True, nogil=True)
def _prepare(
    # In:
    n: int,
    n_prev: int,
    pose: Pose,
    damped: bool,
    translated: bool,
    same_load: bool,
    keep_off: bool,
    # Model:
    settings: Settings,
    system: ContactSystem,
    # Data in/out:
    data: Data,
    carry: RecordArray,
) -> tuple[float, float]:
    """Roots, normal forces, limits, the step's right-hand side and the warm start; returns the force scale of
    the stopping test (the sum of the static limits, at least ``_MIN_CAPACITY`` times the normal load) and the
    normal springs' energy: sum_i 1/2 f_n,i c_i for the linear column (c_i = depth - g_i), the integral of the
    tissue law f = k_n c / (1 - c/l0)^q (``tissue.py``) for q > 0.

    Nodes n_prev..n-1 have just touched down: unstrained at their roots, at rest, stuck (as the reference).
    b = M v^n - dt K (p^n - r^{n+1}) + dt C r', with r' = (r^{n+1} - r^n) / dt (C r' only if ``damped``).
    ``translated``: same contact set and the roots only translated by dr since the last step, so that
    K (p^n - r^{n+1}) = ``ku`` - k_t dr (the membrane's K annihilates translations). Leaves
    K (p^n - r^{n+1}) in ``ku``. ``same_load``: same contact set and depth as the last step, so its normal
    forces and limits (in ``work``), ``carry``'s capacity and normal energy still hold (a slide at constant depth
    recomputes none of them; the rubber law's are a power per node). ``keep_off``: the carried ``offv`` is A_off v
    of the last step's velocities (same system), and is kept so through the warm start's changes.
    """
    depth = pose.depth
    sx = pose.x
    sy = pose.y
    cth = pose.cos_theta
    sth = pose.sin_theta
    dt = settings.dt
    q = settings.tissue_exponent
    capacity = carry[0].capacity
    normal_energy = carry[0].normal_energy
    node = node_rows(system.nodes)
    state = state_rows(data.state)
    fparams = system.friction
    work = work_rows(data.work)
    stuck = data.stuck
    ku = data.ku
    b = data.b
    ncol = system.ncol
    oaf = system.off_diagonal[0].reshape(system.off_diagonal.shape[1] * WIDTH * 4)
    offf = state.offv.reshape(2 * state.offv.shape[0])
    rubber = fparams[P_LAW] == RUBBER
    if not same_load:
        normal_energy = 0.0
        for i in range(n):
            c = depth - node.gap[i]
            if q == 0.0:
                work.fn[i] = node.kn[i] * c
                normal_energy += 0.5 * work.fn[i] * c  # f_n = k_n c, without the division
            else:  # the stage keeps depth < the base height, so c < l0 = H - g (check_stage)
                eps = c / node.l0[i]
                secant = (1.0 - eps) ** -q
                work.fn[i] = node.kn[i] * c * secant
                normal_energy += node.kn[i] * node.l0[i] * node.l0[i] * energy_integral(eps, secant, q)
        friction_limits(fparams, work.fn[:n], node.area[:n], work.fs[:n], work.fk[:n])
        gamma = fparams[P_GAMMA]
        viscous = fparams[P_VISCOUS]
        capacity = 0.0
        load = 0.0
        for i in range(n):
            capacity += work.fs[i]
            load += work.fn[i]
            work.visc[i] = viscous * node.area[i]
            work.k_c[i] = work.fs[i] / gamma if rubber else 0.0
        # the solve's force scale: at least a percent of the normal load, so that a (nearly) frictionless
        # contact, whose capacity vanishes, still has a tolerance the sweeps can reach
        capacity = max(capacity, _MIN_CAPACITY * load)
    for i in range(n):
        rx = cth * node.x[i] - sth * node.y[i] + sx
        ry = sth * node.x[i] + cth * node.y[i] + sy
        state.root[i, 0] = rx
        state.root[i, 1] = ry
        if i >= n_prev:
            state.p[i, 0] = rx
            state.p[i, 1] = ry
            state.anchor[i, 0] = rx
            state.anchor[i, 1] = ry
            state.root_prev[i, 0] = rx
            state.root_prev[i, 1] = ry
            state.v[i, 0] = 0.0
            state.v[i, 1] = 0.0
            stuck[i] = True
        drx = rx - state.root_prev[i, 0]
        dry = ry - state.root_prev[i, 1]
        state.d_root[i, 0] = drx
        state.d_root[i, 1] = dry
        work.limit[i] = work.fs[i] if stuck[i] else work.fk[i]
        if rubber:
            state.e0[i, 0] = state.p[i, 0] - state.anchor[i, 0]
            state.e0[i, 1] = state.p[i, 1] - state.anchor[i, 1]
        elif stuck[i]:
            if keep_off and (state.v[i, 0] != 0.0 or state.v[i, 1] != 0.0):
                scatter_change(i, -state.v[i, 0], -state.v[i, 1], ncol, oaf, offf)
            state.v[i, 0] = 0.0
            state.v[i, 1] = 0.0
        vx = state.v[i, 0]
        vy = state.v[i, 1]
        state.v_old[i, 0] = vx
        state.v_old[i, 1] = vy
        if vx * drx + vy * dry < 0.0:
            # the warm start of a node sliding against its root's motion (the stage reversed) is rest: it
            # sticks before it slides back (from its old velocity a reversal step of the bench scene took
            # ~100 sweeps)
            if keep_off:
                scatter_change(i, -vx, -vy, ncol, oaf, offf)
            state.v[i, 0] = 0.0
            state.v[i, 1] = 0.0
        if translated:
            ax = ku[2 * i] - node.kt[i] * drx
            ay = ku[2 * i + 1] - node.kt[i] * dry
            ku[2 * i] = ax
            ku[2 * i + 1] = ay
            b[2 * i] = node.mass[i] * vx - dt * ax
            b[2 * i + 1] = node.mass[i] * vy - dt * ay
    if not translated:
        _full_rhs(n, dt, damped, system, data)
    return capacity, normal_energy


@njit(cache=True, nogil=True)
def _full_rhs(n: int, dt: float, damped: bool, system: ContactSystem, data: Data) -> None:
    """``_prepare``'s K (p^n - r^{n+1}) into ``ku`` and the right-hand side b from the blocks (a new contact set,
    a rotated base, or the periodic refresh of the carried ``ku``)."""
    node = node_rows(system.nodes)
    state = state_rows(data.state)
    ncol = system.ncol
    ofd = system.off_diagonal
    dg = system.diagonal
    ku = data.ku
    b = data.b
    for i in range(n):
        ax, ay = _row_product(i, ncol, dg[1], ofd[1], state.p, state.root,
                              node.kt[i] * (state.p[i, 0] - state.root[i, 0]),
                              node.kt[i] * (state.p[i, 1] - state.root[i, 1]))  # fmt: skip
        ku[2 * i] = ax
        ku[2 * i + 1] = ay
        bx = node.mass[i] * state.v_old[i, 0] - dt * ax
        by = node.mass[i] * state.v_old[i, 1] - dt * ay
        if damped:  # + dt C (r^{n+1} - r^n) / dt
            bx, by = _row_product(i, ncol, dg[2], ofd[2], state.root, state.root_prev, bx, by)
        b[2 * i] = bx
        b[2 * i + 1] = by


# inlined: as a call per row it made the whole step ~2 % slower
@njit(cache=True, nogil=True, inline="always")
def _row_product(
    i: int, ncol: NodeIndex, diag: FloatArray, off: FloatArray, a: FloatArray, z: FloatArray, sx: float, sy: float
) -> tuple[float, float]:
    """(sx, sy) + row i of the block matrix (``diag``, ``off`` in the rows of ``ncol``) times a - z."""
    ux = a[i, 0] - z[i, 0]
    uy = a[i, 1] - z[i, 1]
    sx += diag[i, 0] * ux + diag[i, 1] * uy
    sy += diag[i, 2] * ux + diag[i, 3] * uy
    for j in range(WIDTH):
        c = ncol[i, j]
        ux = a[c, 0] - z[c, 0]
        uy = a[c, 1] - z[c, 1]
        sx += off[i, j, 0] * ux + off[i, j, 1] * uy
        sy += off[i, j, 2] * ux + off[i, j, 3] * uy
    return sx, sy


@njit(cache=True, nogil=True)
def _finish(
    # In:
    n: int,
    pose: Pose,
    origin_z: float,
    write_nodes: bool,
    k_scale: float,
    normal_energy: float,
    # Model:
    settings: Settings,
    system: ContactSystem,
    # Data in/out:
    data: Data,
) -> float:
    """Advance the free ends, move sliding rubber anchors, fill the totals (and the per-node ``out`` if
    ``write_nodes``: a batch needs them after its last step only); returns the elastic energy.

    Energy: normal springs 1/2 f_n^2 / k_n (``normal_energy``, ``_prepare``'s), cantilevers and membrane
    1/2 u^T K u with u = p - r, and the rubber contact springs 1/2 k_c |p - anchor|^2. Updates ``ku`` to
    K u^{n+1} for the next step: its off-diagonal part K_off v is the solve's A_off v (``offv``)
    times ``k_scale`` = 1 / (dt beta + dt^2), A_off = dt C_off + dt^2 K_off with C = beta K (the viscous Lame
    constants are the elastic ones times beta); ``k_scale`` = 0 (the solve was capped, or C is not proportional
    to K) takes the product with K.
    """
    sx = pose.x
    sy = pose.y
    dt = settings.dt
    rubber = settings.rubber
    node = node_rows(system.nodes)
    state = state_rows(data.state)
    work = work_rows(data.work)
    stuck = data.stuck
    out = data.nodes_out
    totals = data.totals_out
    ku = data.ku
    f_x = f_y = f_z = m_x = m_y = m_z = 0.0
    stick_area = contact_area = 0.0
    n_stick = 0
    energy = normal_energy
    i_x = i_y = i_z = kinetic = 0.0
    for i in range(n):
        vx = state.v[i, 0]
        vy = state.v[i, 1]
        px = state.p[i, 0] + dt * vx
        py = state.p[i, 1] + dt * vy
        state.p[i, 0] = px
        state.p[i, 1] = py
        fx = state.friction[i, 0]
        fy = state.friction[i, 1]
        if rubber:
            if not stuck[i] and work.k_c[i] > 0.0:
                # the contact spring carries exactly the sliding force (viscous part excluded)
                state.anchor[i, 0] = px + (fx + work.visc[i] * vx) / work.k_c[i]
                state.anchor[i, 1] = py + (fy + work.visc[i] * vy) / work.k_c[i]
            ex = px - state.anchor[i, 0]
            ey = py - state.anchor[i, 1]
            energy += 0.5 * work.k_c[i] * (ex * ex + ey * ey)
        else:
            state.anchor[i, 0] = px
            state.anchor[i, 1] = py
        state.root_prev[i, 0] = state.root[i, 0]
        state.root_prev[i, 1] = state.root[i, 1]
        f_n = work.fn[i]
        if write_nodes:
            row = out[i]
            row[O_POS] = px
            row[O_POS + 1] = py
            row[O_POS + 2] = 0.0
            row[O_FN] = f_n
            row[O_FRICTION] = fx
            row[O_FRICTION + 1] = fy
            row[O_DISP] = px - state.root[i, 0]
            row[O_DISP + 1] = py - state.root[i, 1]
        a_i = node.area[i]
        contact_area += a_i
        held = stuck[i]
        stick_area += a_i if held else 0.0
        n_stick += 1 if held else 0
        f_x += fx
        f_y += fy
        f_z += f_n
        dx = px - sx
        dy = py - sy
        m_x += dy * f_n + origin_z * fy
        m_y -= origin_z * fx + dx * f_n
        m_z += dx * fy - dy * fx
        m = node.mass[i]
        ax = m * (vx - state.v_old[i, 0])
        ay = m * (vy - state.v_old[i, 1])
        i_x += ax
        i_y += ay
        i_z += dx * ay - dy * ax
        kinetic += 0.5 * m * (vx * vx + vy * vy)
    # K u^{n+1} = K (p^n - r^{n+1}) + dt K v, row by row (a contact at rest adds zeros), and the cantilevers' and
    # membrane's energy 1/2 u^T K u from it
    ncol = system.ncol
    kd = system.diagonal[1]
    ko = system.off_diagonal[1]
    off_scale = dt * k_scale
    for i in range(n):
        vx = dt * state.v[i, 0]
        vy = dt * state.v[i, 1]
        kx = ku[2 * i] + node.kt[i] * vx + kd[i, 0] * vx + kd[i, 1] * vy
        ky = ku[2 * i + 1] + node.kt[i] * vy + kd[i, 2] * vx + kd[i, 3] * vy
        if k_scale > 0.0:
            kx += off_scale * state.offv[i, 0]
            ky += off_scale * state.offv[i, 1]
        else:
            for j in range(WIDTH):
                c = ncol[i, j]
                ux = dt * state.v[c, 0]
                uy = dt * state.v[c, 1]
                kx += ko[i, j, 0] * ux + ko[i, j, 1] * uy
                ky += ko[i, j, 2] * ux + ko[i, j, 3] * uy
        ku[2 * i] = kx
        ku[2 * i + 1] = ky
        energy += 0.5 * ((state.p[i, 0] - state.root[i, 0]) * kx + (state.p[i, 1] - state.root[i, 1]) * ky)
    totals[T_FORCE] = f_x
    totals[T_FORCE + 1] = f_y
    totals[T_FORCE + 2] = f_z
    totals[T_MOMENT] = m_x
    totals[T_MOMENT + 1] = m_y
    totals[T_MOMENT + 2] = m_z
    totals[T_STICK_AREA] = stick_area
    totals[T_CONTACT_AREA] = contact_area
    totals[T_N_STICK] = n_stick
    totals[T_INERTIA] = i_x / dt
    totals[T_INERTIA + 1] = i_y / dt
    totals[T_KINETIC] = kinetic
    totals[T_SPIN] = i_z / dt
    return energy


@njit(cache=True, nogil=True)
def _turn_state(m: int, angle: float, st: FloatArray) -> None:
    """Rotate every vector row of the first m nodes' state by ``angle``: into the frame of another yaw."""
    c = math.cos(angle)
    s = math.sin(angle)
    for r in range(st.shape[0]):
        for i in range(m):
            x = st[r, i, 0]
            y = st[r, i, 1]
            st[r, i, 0] = c * x - s * y
            st[r, i, 1] = s * x + c * y


@njit(cache=True, nogil=True)
def _turn_outputs(m: int, c: float, s: float, totals: FloatArray, out: FloatArray) -> None:
    """Rotate the totals' planar vectors and the first m nodes' outputs by (cos, sin) = (c, s): frame to plate."""
    for j in (T_FORCE, T_MOMENT, T_INERTIA):
        x = totals[j]
        y = totals[j + 1]
        totals[j] = c * x - s * y
        totals[j + 1] = s * x + c * y
    for i in range(m):
        for j in (O_POS, O_FRICTION, O_DISP):
            x = out[i, j]
            y = out[i, j + 1]
            out[i, j] = c * x - s * y
            out[i, j + 1] = s * x + c * y


@njit(cache=True, nogil=True)
def advance(
    # In:
    stages: FloatArray,
    k0: int,
    n: int,
    # Model:
    settings: Settings,
    system: ContactSystem,
    # Data in/out:
    data: Data,
    levels: Levels,
    carry: RecordArray,
    stats: RecordArray,
    # Data out:
    batch_out: FloatArray,
) -> int:
    """Steps k0, k0 + 1, ... of ``stages`` while the contact set is the first n nodes (``build_system``'s);
    returns the first row not done. Row k of ``batch_out`` gets the step's outputs (``BATCH_COLUMNS``),
    ``data.nodes_out`` and ``data.totals_out`` those of the last step; ``carry`` (``layout.CARRY``) the state
    between calls (last theta, steps since ``ku`` was recomputed, contact size of the state, the depth's load, the
    yaw whose frame the state is in); ``stats`` (``layout.SOLVER_STATS``) the sweep counts.

    Yaw (column 6 of (K, 8) rows): a step is solved in the frame co-rotating with its psi, where the membrane's rest
    lattice is the unturned one (the blocks stay), the translation is R(-psi) (x, y) and the plate is at rest; the
    state is turned into it when psi changes (then K (p - r) is recomputed), and the outputs back to the plate."""
    dt = settings.dt
    rubber = settings.rubber
    damped = settings.damped
    max_sweeps = settings.surface_max_sweeps
    st = data.state
    state = state_rows(st)
    work = work_rows(data.work)
    hist = data.hist
    totals = data.totals_out
    gap = node_rows(system.nodes).gap
    size = gap.shape[0]
    depth_hi = gap[n] if n < size else math.inf  # the set stays the first n nodes for gap[n-1] < depth <= gap[n]
    depth_lo = gap[n - 1]
    two_n = 2 * n
    span = hist.shape[0] // (2 * 2 * size)  # Anderson depth + 1
    hist_f = hist[: span * two_n].reshape((span, two_n))
    hist_g = hist[span * two_n : 2 * span * two_n].reshape((span, two_n))
    yaw_columns = stages.shape[1] > 6  # (K, 6) rows carry no yaw
    cps = 1.0
    sps = 0.0
    # the solve's problem and iterate: views of the first n nodes, the same for every step of this contact set
    problem = Problem(
        system.ncol, system.off_diagonal[0], system.diagonal[0], system.eig, system.cmap, data.b[:two_n],
        work.fk[:n], work.visc[:n], work.k_c[:n], state.e0[:n], state.d_root[:n],
    )  # fmt: skip
    it = Iterate(state.v[:n], work.limit[:n], state.friction[:n], data.stuck[:n], state.offv[:n], state.rho[:n])
    c = carry[0]
    counts = stats[0]
    for k in range(k0, stages.shape[0]):
        depth = stages[k, 0]
        if not (depth_lo < depth <= depth_hi):
            return k
        sx = stages[k, 1]
        sy = stages[k, 2]
        theta = stages[k, 5]
        n_state = c.n_state
        n_prev = min(n_state, n)
        psi = stages[k, 6] if yaw_columns else 0.0
        turned = psi != c.psi
        if turned:  # the carried state into this step's co-rotating frame; K (p - r) is recomputed
            _turn_state(n_prev, c.psi - psi, st)
            c.psi = psi
        if psi != 0.0:  # the base's translation in that frame (the yaw axis stays the origin)
            cps = math.cos(psi)
            sps = math.sin(psi)
            sx, sy = cps * sx + sps * sy, cps * sy - sps * sx
        if theta != 0.0:
            cth = math.cos(theta)
            sth = math.sin(theta)
        else:
            cth = 1.0
            sth = 0.0
        pose = Pose(depth, sx, sy, cth, sth)
        # Same contact set, base translated: the membrane ignores the translation, so K (p - r) is the last
        # step's minus k_t times it, and C r' = 0 (no sparse products here).
        fresh = c.fresh + 1
        c.fresh = fresh % 1024
        same = n_prev == n and n_state == n and theta == c.theta and fresh % 1024 != 0 and not turned
        same_load = n_state == n and depth == c.depth
        capacity, normal_energy = _prepare(
            n, n_prev, pose, damped and not same, same, same_load, same, settings, system, data, carry
        )  # fmt: skip
        if not same:  # the solve's A_off v from the blocks (else carried from the last step: ``_prepare``)
            off_product(problem.ncol, problem.a_off, it.v, it.offv)
        c.depth = depth
        c.capacity = capacity
        c.normal_energy = normal_energy
        c.theta = theta
        options = Options(
            dt, rubber, settings.surface_tolerance * capacity * dt, max_sweeps, GHOST_ENERGY * normal_energy,
            settings.coarse, COARSE_MIN if n < COARSE_EVERY_NODES else 1.0,
        )  # fmt: skip
        sweeps, corrections = gauss_seidel(problem, options, it, hist_f, hist_g, levels)
        counts.coarse_total += corrections
        counts.iterations = min(sweeps, max_sweeps)
        counts.sweeps_total += min(sweeps, max_sweeps)
        if sweeps > max_sweeps:
            counts.capped_steps += 1
        origin_z = settings.origin_z - depth
        # the per-node outputs are read after the kernel returns: only the last step of this contact set writes them
        last = k + 1 == stages.shape[0] or not (depth_lo < stages[k + 1, 0] <= depth_hi)
        energy = _finish(
            n, pose, origin_z, last, settings.k_scale if sweeps <= max_sweeps else 0.0, normal_energy, settings,
            system, data,
        )  # fmt: skip
        c.n_state = n
        if psi != 0.0:  # the outputs back into the plate frame
            _turn_outputs(n if last else 0, cps, sps, totals, data.nodes_out)
        row = batch_out[k]
        for q in range(3):
            row[B_FORCE + q] = totals[T_FORCE + q]
            row[B_MOMENT + q] = totals[T_MOMENT + q]
        area = totals[T_CONTACT_AREA]
        row[B_STICK] = totals[T_STICK_AREA] / area
        row[B_AREA] = area
        n_stick = int(totals[T_N_STICK])
        row[B_PHASE] = 1.0 if n_stick == n else (3.0 if n_stick == 0 else 2.0)
        row[B_NCONTACT] = n
        row[B_ENERGY] = energy
    return int(stages.shape[0])
