"""The nonsmooth block Gauss-Seidel solve of one step: exact 2x2 node updates, sweeps, Anderson acceleration."""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit

from fingertip_sim.model.state import FloatArray
from fingertip_sim.model.tiers.surface.coarse import coarse_correct
from fingertip_sim.model.tiers.surface.layout import WIDTH, Iterate, Levels, Problem
from fingertip_sim.model.tiers.surface.off_product import scatter_change

# A sweep that moved the nodes by less than this many tolerances is followed by a plain sweep, not a coarse
# correction: a correction there costs more than it saves (sweeps over the bench scene: 1x 3520, 3x 3479, 6x 4085).
COARSE_MIN = 3.0
# ... except on a fine mesh (this many contact nodes and more): there every sweep that does not converge is followed
# by a correction, as the smooth modes are most of the error (node-count scene, sweeps and corrections per step at
# 3809 nodes 4.45 / 0.62 -> 3.26 / 1.83, no faster; at 9577 7.45 / 1.34 -> 4.28 / 2.49, 1.2-1.5x faster)
COARSE_EVERY_NODES = 6000
# ... except in a long solve: there the error left is the smooth modes that only the correction reduces (viscosity
# 1e6 Pa s at 0.25 mm, all nodes sliding: the change sat at 1.0-1.2 tolerances for 2000 plain sweeps).
_COARSE_ALWAYS_AFTER = 20
# A step's residual may do at most this fraction of the stage's work beside half the dissipation: the energy
# balance's round-off (stability.ENERGY_RTOL is 1e-7 of the whole run's work), for steps that dissipate nothing.
_GHOST_WORK = 1e-8
# ... and at most this fraction of the normal springs' energy: round-off (a frictionless contact has neither
# dissipation nor stage work through its friction, and asking for less than this ran it to the sweep cap).
GHOST_ENERGY = 1e-11
# Anderson mixing depth of the Gauss-Seidel solve: 8 halves the worst step's sweeps against 5. Measured: depth 2
# (3534 sweeps on the bench scene, as 8), or dropping Anderson after 50 sweeps of a step, leaves viscosity 1e6 Pa s
# (an A dominated by the viscous membrane) 20-30 steps of 320 at the 2000-sweep cap; depth 8 throughout none.
ANDERSON = 8


class Options(NamedTuple):
    """Model: one solve's settings."""

    dt: float  # [s]
    rubber: bool
    tol: float  # the stopping test's change [N s]
    max_sweeps: int
    allowance: float  # the residual's work allowed beside the dissipation [J] (``_dissipates``)
    coarse: bool  # whether to use the coarse correction
    coarse_min: float  # a change of at most this many tolerances is followed by a plain sweep


@njit(cache=True, nogil=True)
def _slide(eig: FloatArray, i: int, rx: float, ry: float, w: float, guess: float) -> tuple[float, float, float]:
    """The y != 0 solving (D + w / |y| I) y = r for an SPD 2x2 block D and |r| > w: a sliding node's update,
    returned with its length |y|.

    D = d1 e e^T + d2 e_perp e_perp^T (``eig[i]``: e, d1, d2, 1 / d1 and whether d1 = d2). In that basis |y| = s solves
    F(s) = sum_k r_k^2 / (d_k s + w)^2 - 1 = 0, F convex and decreasing; (|r| - w) / d1 is below the root,
    and Newton from any point at or above that bound (``guess``, the node's last speed, when larger)
    lands below the root in one step and then rises monotonically to it.
    """
    ex = eig[i, 0]
    ey = eig[i, 1]
    d1 = eig[i, 2]
    d2 = eig[i, 3]
    r1 = ex * rx + ey * ry
    r2 = ex * ry - ey * rx
    q1 = r1 * r1
    q2 = r2 * r2
    rn = math.sqrt(q1 + q2)
    low = max(rn - w, 0.0) * eig[i, 4]
    if eig[i, 5] != 0.0:  # isotropic block: the bound is the root
        f = low / max(rn, 1e-300)
        return rx * f, ry * f, low
    s = max(low, guess)
    for _ in range(60):
        # Newton on F with one division: step = -F / F' multiplied through by (a1 a2)^3
        a1 = d1 * s + w
        a2 = d2 * s + w
        a1s = a1 * a1
        a2s = a2 * a2
        pp = a1 * a2
        step = pp * (q1 * a2s + q2 * a1s - pp * pp) / (2.0 * (q1 * d1 * a2s * a2 + q2 * d2 * a1s * a1))
        s = max(s + step, low)
        # quadratic convergence: the error left after a step of relative size e is ~e^2. Solved to round-off:
        # stopped at a step of 1e-4 (error ~1e-8), hard steps cycled (Anderson extrapolates an inexact map)
        if abs(step) <= 1e-7 * s:
            break
    a1 = d1 * s + w
    a2 = d2 * s + w
    inv = s / (a1 * a2)
    y1 = r1 * a2 * inv
    y2 = r2 * a1 * inv
    return ex * y1 - ey * y2, ey * y1 + ex * y2, s


@njit(cache=True, nogil=True)
def _sweep(
    # Model:
    problem: Problem,
    dt: float,
    rubber: bool,
    # Data in/out:
    it: Iterate,
) -> float:
    """One forward sweep of exact 2x2 block updates over the first n = len(v) nodes; returns
    sum_i |A_ii dv_i| (impulse units). ``oa``: A's off-diagonal blocks in the fixed-width rows of ``ncol``;
    ``diag``: its diagonal blocks (xx, xy, yx, yy). ``offv`` is A_off v on entry and kept so (each update adds
    A_ci dv_i to its neighbours' rows, A_ci = A_ic^T), so a node that stays at rest reads its neighbours' sum without
    a product. ``rho`` gets each node's sum_j A_ij v_j as its update saw it: each update is exact with its
    neighbours as they were, so the residual the sweep leaves, A v - b - dt f, is ``offv`` - ``rho``
    (``_residual``), sum_{j > i} A_ij dv_j, the later updates of its neighbours."""
    ncol = problem.ncol
    oa = problem.a_off
    diag = problem.a_diag
    eig = problem.eig
    b = problem.b
    f_kinetic = problem.f_kinetic
    visc = problem.visc
    k_c = problem.k_c
    e0 = problem.e0
    v = it.v
    limit = it.limit
    friction = it.friction
    stuck = it.stuck
    offv = it.offv
    rho = it.rho
    n = v.shape[0]
    # flat views: a neighbour's entries at constant offsets from its index (the 2-d ones multiply by a run-time
    # stride and spill the eight column offsets to the stack)
    of = offv.reshape(2 * n)
    oaf = oa.reshape(oa.shape[0] * WIDTH * 4)
    change = 0.0
    for i in range(n):
        sx = offv[i, 0]
        sy = offv[i, 1]
        rho[i, 0] = sx
        rho[i, 1] = sy
        tx = b[2 * i] - sx
        ty = b[2 * i + 1] - sy
        dxx = diag[i, 0]
        dxy = diag[i, 1]
        dyy = diag[i, 3]
        cv = dt * visc[i]
        lim = limit[i]
        ox = v[i, 0]
        oy = v[i, 1]
        if rubber:
            pxx = dxx + cv
            pyy = dyy + cv
            kc = k_c[i]
            ex0 = e0[i, 0]
            ey0 = e0[i, 1]
            rx = pxx * ex0 + dxy * ey0 + dt * tx
            ry = dxy * ex0 + pyy * ey0 + dt * ty
            hxx = pxx + dt * dt * kc
            hyy = pyy + dt * dt * kc
            det = hxx * hyy - dxy * dxy
            ex = (hyy * rx - dxy * ry) / det
            ey = (hxx * ry - dxy * rx) / det
            st = kc * math.sqrt(ex * ex + ey * ey) <= lim or math.sqrt(rx * rx + ry * ry) <= dt * dt * lim
            if st:
                fx = -kc * ex
                fy = -kc * ey
            else:
                gx = ex0 + dt * ox
                gy = ey0 + dt * oy
                ex, ey, e_len = _slide(eig, i, rx, ry, dt * dt * lim, math.sqrt(gx * gx + gy * gy))
                em = lim / max(e_len, 1e-300)
                fx = -em * ex
                fy = -em * ey
            nx = (ex - ex0) / dt
            ny = (ey - ey0) / dt
            fx -= visc[i] * nx
            fy -= visc[i] * ny
        else:
            tm = math.sqrt(tx * tx + ty * ty)
            st = tm <= dt * lim
            nx = 0.0
            ny = 0.0
            if not st and eig[i, 5] != 0.0 and tm > dt * f_kinetic[i]:
                # isotropic block (as in _slide): v = t (|t| - dt f_k) / (d |t|), the force along -t
                lim_k = f_kinetic[i]
                limit[i] = lim_k
                inv = 1.0 / tm
                sc = (tm - dt * lim_k) * eig[i, 4] * inv
                nx = tx * sc
                ny = ty * sc
                sm = lim_k * inv + visc[i] * sc
                fx = -sm * tx
                fy = -sm * ty
            elif not st:
                lim_k = f_kinetic[i]
                nx, ny, sm = _slide(eig, i, tx, ty, dt * lim_k, math.sqrt(ox * ox + oy * oy))
                if sm > 0.0:
                    limit[i] = lim_k
                    sm = lim_k / sm + visc[i]
                    fx = -sm * nx
                    fy = -sm * ny
                else:  # on the disc's edge to rounding: held
                    st = True
            if st:
                fx = -tx / dt
                fy = -ty / dt
        ddx = nx - ox
        ddy = ny - oy
        if ddx != 0.0 or ddy != 0.0:
            change += math.sqrt((dxx * ddx + dxy * ddy) ** 2 + (dxy * ddx + dyy * ddy) ** 2)
            v[i, 0] = nx
            v[i, 1] = ny
            scatter_change(i, ddx, ddy, ncol, oaf, of)
        friction[i, 0] = fx
        friction[i, 1] = fy
        stuck[i] = st
    return change


@njit(cache=True, nogil=True)
def _residual(it: Iterate) -> None:
    """``rho`` as ``_sweep`` leaves it (each node's A_off v as its update saw it) into the sweep's residual,
    ``offv`` - ``rho``: only for the sweeps whose residual is read."""
    rho = it.rho
    offv = it.offv
    for i in range(rho.shape[0]):
        rho[i, 0] = offv[i, 0] - rho[i, 0]
        rho[i, 1] = offv[i, 1] - rho[i, 1]


@njit(cache=True, nogil=True)
def _dissipates(
    # Model:
    problem: Problem,
    dt: float,
    rubber: bool,
    allowance: float,
    # Data in:
    it: Iterate,
) -> bool:
    """Whether the work of the residual a sweep leaves (``_sweep``; formed in ``rho`` here, as by ``_residual``) is
    at most half the step's dissipation plus ``_GHOST_WORK`` of the stage's work through the friction and
    ``allowance`` (round-off: a fraction ``GHOST_ENERGY`` of the normal springs' energy, for a contact that neither
    dissipates nor takes work through its friction, as a frictionless one), so that a step stopped at the tolerance
    still never creates energy.

    The residual is a force the outputs do not show: it moves with the free end (v_i) and is missing from the
    force the stage feels (its root moved by ``root_step``), so its work over the step is
    rho_i . (v_i - root_step_i / dt), of either sign. The dissipation is -dt f . v of the sliding nodes (their
    force opposes the velocity; a sliding rubber node's contact spring keeps its length) plus the viscous
    part of the sticking rubber nodes (whose contact springs store energy, not dissipate it).
    """
    rho = it.rho
    offv = it.offv
    v = it.v
    friction = it.friction
    stuck = it.stuck
    visc = problem.visc
    root_step = problem.root_step
    ghost = 0.0
    loss = 0.0
    stage = 0.0  # sum_i |f_i . dr_i|: the scale of the stage's work in this step
    inv_dt = 1.0 / dt
    for i in range(v.shape[0]):
        vx = v[i, 0]
        vy = v[i, 1]
        rx = offv[i, 0] - rho[i, 0]
        ry = offv[i, 1] - rho[i, 1]
        rho[i, 0] = rx
        rho[i, 1] = ry
        ghost += (vx - root_step[i, 0] * inv_dt) * rx + (vy - root_step[i, 1] * inv_dt) * ry
        stage += abs(friction[i, 0] * root_step[i, 0] + friction[i, 1] * root_step[i, 1])
        if not stuck[i]:
            loss -= friction[i, 0] * vx + friction[i, 1] * vy
        elif rubber:
            loss += visc[i] * (vx * vx + vy * vy)
    return abs(ghost) <= 0.5 * dt * loss + _GHOST_WORK * stage + allowance


@njit(cache=True, nogil=True)
def gauss_seidel(
    # Model:
    problem: Problem,
    options: Options,
    # Data in/out:
    it: Iterate,
    hist_f: FloatArray,
    hist_g: FloatArray,
    levels: Levels,
) -> tuple[int, int]:
    """Nonsmooth block Gauss-Seidel with Anderson acceleration; returns the sweeps (max_sweeps + 1 if capped) and
    the coarse corrections.
    ``it.offv`` is A_off v on entry and on return (``_sweep``); unless capped, ``it.v`` is the last sweep's result and,
    if that sweep moved a node, ``it.rho`` the residual it leaves.

    Minimises the step's convex potential 1/2 v^T A v - b^T v + sum_i phi_i(v_i): phi_i = dt (w_i |v_i|
    + c_i / 2 |v_i|^2) for Coulomb (w_i = ``limit``: static for a node that stuck last step until it breaks
    free in some sweep, kinetic from then on, as in the reference solver); for rubber the contact
    spring's Huber energy of e_i = e0_i + dt v_i (elastic to gamma_crit, then the sliding force) plus the
    viscous part. Each node's 2x2 block problem is solved exactly with its neighbours held (stick when
    the holding impulse is inside the disc, else slide, ``_slide``), so a sweep never increases the
    potential. ``problem.a_off`` (n, WIDTH, 4) holds A's off-diagonal blocks (xx, xy, yx, yy) in the fixed-width
    rows of the contact set (``ncol``, ``build_system``), ``a_diag`` (n, 4) its diagonal blocks, ``eig`` those plus
    dt c_i I decomposed (``build_system``). Converged when a sweep moves the nodes by at most ``tol`` in
    impulse units, sum_i |A_ii dv_i|, and the residual it leaves cannot create energy (``_dissipates``). A
    sweep that does not converge is followed, for Coulomb friction and above ``coarse_min`` tolerances (any
    change from the ``_COARSE_ALWAYS_AFTER``-th sweep on), by the coarse correction (``coarse_correct``) of
    the smooth modes it leaves behind. Sweep and correction are a fixed-point map v -> G(v); Anderson mixing
    over the last m = len(hist_f) - 1 residuals G(v) - v (type II, regularised normal equations) extrapolates
    the slow, smooth modes that the membrane's coupling leaves to a plain sweep. When a sweep from an
    extrapolated point moves the nodes by more than 4x the smallest change so far, the extrapolation went
    astray: its history is dropped and the solve goes back to the last iterate that was not extrapolated, G of
    the point before (without going back, a step of the bench hemisphere at dt = 1e-2 on the alternating-diagonal
    mesh wandered to the 2000-sweep cap with Anderson restarting every few sweeps; keeping only extrapolations
    that lower the step's potential instead left a viscosity-dominated membrane at the cap).
    """
    v = it.v
    dt = options.dt
    rubber = options.rubber
    tol = options.tol
    max_sweeps = options.max_sweeps
    allowance = options.allowance
    coarse = options.coarse
    coarse_min = options.coarse_min
    m = hist_f.shape[0] - 1
    n = v.shape[0]
    ncol = problem.ncol
    oaf = problem.a_off.reshape(problem.a_off.shape[0] * WIDTH * 4)
    offf = it.offv.reshape(2 * n)
    # Anderson works on the nodes that have moved in this solve (a Coulomb node that stays stuck keeps v = 0
    # in every iterate, so its history is zero): their dofs, packed in the order they started to move.
    act = np.empty(n, dtype=np.int64)
    moved = np.zeros(n, dtype=np.bool_)
    na = 0
    for i in range(n):
        if v[i, 0] != 0.0 or v[i, 1] != 0.0:
            moved[i] = True
            act[na] = i
            na += 1
    x = np.zeros(2 * n)
    gram = np.zeros((m, m))  # dF_a . dF_b over the ring slots of the stored differences
    chol = np.zeros((m, m))
    rhs = np.zeros(m)
    gamma = np.zeros(m)
    f_prev = hist_f[m]  # the last residual and iterate, to difference against
    g_prev = hist_g[m]
    n_diff = 0
    has_prev = False
    best = np.inf
    extrapolated = False  # whether v is an Anderson extrapolation (not a sweep's or a correction's result)
    corrections = 0
    was_corrected = False
    for sweep in range(max_sweeps):
        for q in range(na):
            x[2 * q] = v[act[q], 0]
            x[2 * q + 1] = v[act[q], 1]
        change = _sweep(problem, dt, rubber, it)
        if change == 0.0:  # (no node moved: the residual is zero, unread)
            return sweep + 1, corrections
        if change <= tol and _dissipates(problem, dt, rubber, allowance, it):
            return sweep + 1, corrections
        was_extrapolated = extrapolated
        extrapolated = False
        corrected = coarse and change > tol and (change > coarse_min * tol or sweep >= _COARSE_ALWAYS_AFTER)
        if corrected:
            _residual(it)  # its gradient (change > tol: ``_dissipates`` has not formed it)
            coarse_correct(problem, dt, it, levels)
            corrections += 1
        if corrected != was_corrected and sweep > 0:
            # the map changed (a sweep alone <-> a sweep and a correction): Anderson's history is the other map's, and
            # extrapolating over both cost sweeps (a switch to corrections after the 2nd sweep: 1.83 -> 3.6 per step)
            n_diff = 0
            has_prev = False
        was_corrected = corrected
        if m == 0:
            continue
        for i in range(n):
            if not moved[i] and (v[i, 0] != 0.0 or v[i, 1] != 0.0):
                # joins with a zero history: it was at rest in every earlier iterate
                moved[i] = True
                act[na] = i
                for a in range(m + 1):
                    for c in range(2):
                        hist_f[a, 2 * na + c] = 0.0
                        hist_g[a, 2 * na + c] = 0.0
                x[2 * na] = 0.0
                x[2 * na + 1] = 0.0
                na += 1
        size = 2 * na
        if change > 4.0 * best:
            # the extrapolation went astray: restart the history, from the last result that was not extrapolated
            n_diff = 0
            has_prev = False
            if was_extrapolated:
                for i in range(n):
                    if not moved[i] and (v[i, 0] != 0.0 or v[i, 1] != 0.0):
                        scatter_change(i, -v[i, 0], -v[i, 1], ncol, oaf, offf)
                        v[i, 0] = 0.0
                        v[i, 1] = 0.0
                for q in range(na):
                    i = act[q]
                    scatter_change(i, g_prev[2 * q] - v[i, 0], g_prev[2 * q + 1] - v[i, 1], ncol, oaf, offf)
                    v[i, 0] = g_prev[2 * q]
                    v[i, 1] = g_prev[2 * q + 1]
                continue
        best = min(best, change)
        if not has_prev:
            for q in range(na):
                for c in range(2):
                    k = 2 * q + c
                    vk = v[act[q], c]
                    f_prev[k] = vk - x[k]
                    g_prev[k] = vk
            has_prev = True
            continue
        # New difference column in the ring (one new row of the Gram matrix per sweep), then the least
        # squares min |f - dF gamma| by its normal equations, Tikhonov-regularised against collinear history.
        slot = n_diff % m
        for q in range(na):
            for c in range(2):
                k = 2 * q + c
                vk = v[act[q], c]
                fk = vk - x[k]
                hist_f[slot, k] = fk - f_prev[k]
                hist_g[slot, k] = vk - g_prev[k]
                f_prev[k] = fk
                g_prev[k] = vk
        n_diff += 1
        mk = min(n_diff, m)
        for a in range(mk):  # the Gram matrix's new row and the right-hand side, in one pass over each column
            acc = 0.0
            acc_r = 0.0
            for k in range(size):
                h = hist_f[a, k]
                acc += hist_f[slot, k] * h
                acc_r += h * f_prev[k]
            gram[slot, a] = acc
            gram[a, slot] = acc
            rhs[a] = acc_r
        trace = 0.0
        for a in range(mk):
            trace += gram[a, a]
        if not trace > 0.0:
            continue
        for a in range(mk):
            for c in range(a + 1):
                acc = gram[a, c] + (1e-10 * trace if a == c else 0.0)
                for q in range(c):
                    acc -= chol[a, q] * chol[c, q]
                if a == c:
                    chol[a, a] = math.sqrt(max(acc, 1e-300))
                else:
                    chol[a, c] = acc / chol[c, c]
        for a in range(mk):
            acc = rhs[a]
            for q in range(a):
                acc -= chol[a, q] * gamma[q]
            gamma[a] = acc / chol[a, a]
        for a in range(mk - 1, -1, -1):
            acc = gamma[a]
            for q in range(a + 1, mk):
                acc -= chol[q, a] * gamma[q]
            gamma[a] = acc / chol[a, a]
        for q in range(na):
            i = act[q]
            dx = 0.0
            dy = 0.0
            for a in range(mk):
                dx -= gamma[a] * hist_g[a, 2 * q]
                dy -= gamma[a] * hist_g[a, 2 * q + 1]
            v[i, 0] += dx
            v[i, 1] += dy
            scatter_change(i, dx, dy, ncol, oaf, offf)
        extrapolated = True
    return max_sweeps + 1, corrections


