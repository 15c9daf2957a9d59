"""Coarse levels of the lattice and the Gauss-Seidel solve's coarse correction (a V-cycle on aggregates)."""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt
from numba import njit

from fingertip_sim.model.state import FloatArray
from fingertip_sim.model.tiers.surface.layout import WIDTH, IntArray, Iterate, Levels, Problem
from fingertip_sim.model.tiers.surface.off_product import scatter_change


class CoarseLevels:
    """An aggregation hierarchy of the bundle's lattice, for the Gauss-Seidel solve's coarse correction.

    Level l >= 1 groups the cantilevers into 2^l x 2^l squares of the base lattice. Its aggregates are
    numbered by their first member in the gap order, so those touching a contact set (the first n nodes)
    are a prefix of each level, as the nodes are. All levels share one numbering (``off[l]`` is level l's
    first). The block pattern of each level is that of the whole mesh coarsened, in a block-CSR without the
    diagonal (``ptr``, ``col``); ``fine_map`` sends each block of the membrane's pattern to its level-1
    block (>= 0) or aggregate diagonal (-(a + 1)), ``up_map`` each level-l block likewise to level l + 1,
    ``parent`` each aggregate to its level-(l + 1) aggregate.
    """

    def __init__(self, lattice: IntArray, ptr: npt.NDArray[np.int32], idx: npt.NDArray[np.int32]) -> None:
        size = lattice.shape[0]
        rows = np.repeat(np.arange(size), np.diff(ptr))
        ij = lattice - lattice.min(axis=0)
        span = int(ij.max()) + 2
        aggs: list[IntArray] = []  # per level: the aggregate (local id) of every fine node
        firsts: list[IntArray] = []
        while True:
            sh = len(aggs) + 1
            key = (ij[:, 0] >> sh) * span + (ij[:, 1] >> sh)
            _, first, inv = np.unique(key, return_index=True, return_inverse=True)
            rank = np.empty(first.size, dtype=np.int64)
            rank[np.argsort(first, kind="stable")] = np.arange(first.size)
            aggs.append(rank[inv.ravel()])
            firsts.append(np.sort(first))
            if first.size <= 4 or len(aggs) == 12:
                break
        sizes = [int(f.size) for f in firsts]
        self.levels = len(sizes)
        self.off = np.zeros(self.levels + 2, dtype=np.int64)  # level l starts at off[l] (l = 1..levels)
        self.off[2:] = np.cumsum(sizes)
        self.first = np.concatenate(firsts)  # first fine member of each aggregate, ascending per level
        total = int(self.off[-1])
        self.parent = np.full(total, -1, dtype=np.int64)
        for lv in range(1, self.levels):
            a = np.arange(sizes[lv - 1])
            self.parent[self.off[lv] + a] = self.off[lv + 1] + aggs[lv][firsts[lv - 1]]
        self.agg = np.ascontiguousarray(aggs[0])  # fine node -> level-1 aggregate (global id = local: off[1] = 0)
        # Block patterns: fine blocks coarsened level by level.
        src_r = rows
        src_c = np.asarray(idx, dtype=np.int64)
        map_r = self.agg
        ptr_parts = []
        col_parts = []
        up_parts: list[IntArray] = []
        self.fine_map = np.empty(0, dtype=np.int64)
        nb_off = 0
        prev_keys: IntArray | None = None
        for lv in range(1, self.levels + 1):
            n_l = sizes[lv - 1]
            a = map_r[src_r]
            b = map_r[src_c]
            key = a * n_l + b
            off_diag = a != b
            keys = np.unique(key[off_diag])
            pos = np.searchsorted(keys, key)
            target = np.where(off_diag, nb_off + pos, -(a + self.off[lv]) - 1)
            if lv == 1:
                self.fine_map = np.ascontiguousarray(target)
            else:
                up_parts.append(target)
            r_l = keys // n_l
            c_l = keys % n_l
            cnt = np.bincount(r_l, minlength=n_l)
            ptr_parts.append(nb_off + np.concatenate([[0], np.cumsum(cnt)[:-1]]))
            col_parts.append(self.off[lv] + c_l)
            prev_keys = keys
            nb_off += keys.size
            # the next level coarsens this level's blocks
            src_r, src_c = r_l, c_l
            if lv < self.levels:
                map_r = aggs[lv][firsts[lv - 1]]
        assert prev_keys is not None
        self.ptr = np.ascontiguousarray(np.concatenate([*ptr_parts, [nb_off]]), dtype=np.int64)
        self.col = np.ascontiguousarray(np.concatenate(col_parts), dtype=np.uint32)
        self.up_map = np.full(nb_off, 0, dtype=np.int64)
        lvl_blocks = [p.size for p in col_parts]
        bo = np.concatenate([[0], np.cumsum(lvl_blocks)])
        for lv in range(1, self.levels):
            self.up_map[bo[lv - 1] : bo[lv]] = up_parts[lv - 1]
        self.blocks = nb_off
        self.total = total
        # row n: how many aggregates of each level touch the first n nodes (column 0 unused), for every n
        counts = np.arange(size + 1)
        self._active = np.zeros((size + 1, self.levels + 1), dtype=np.int64)
        for lv in range(1, self.levels + 1):
            self._active[:, lv] = np.searchsorted(self.first[self.off[lv] : self.off[lv + 1]], counts)

    def active(self, n: int, out: npt.NDArray[np.int64]) -> None:
        """out[l] = how many level-l aggregates touch the first n nodes (l = 1..levels)."""
        out[:] = self._active[n]


# inlined, as _coarse_residual and _lift: called with the Levels record per aggregate or level, the calls cost a
# third of a correction (949 nodes: 54 -> 33 us per correction, the same arithmetic)
@njit(cache=True, nogil=True, inline="always")
def _coarse_smooth(lv: int, sweeps: int, levels: Levels) -> None:
    """Block Gauss-Seidel sweeps on level lv's Galerkin system hd/hv x = r (aggregates without slipping nodes,
    whose diagonal is zero, keep x = 0)."""
    off = levels.off
    nact = levels.nact
    ptr = levels.ptr
    col = levels.col
    hv = levels.hv
    hd = levels.hd
    r = levels.hr
    x = levels.hx
    xf = x.reshape(2 * x.shape[0])  # flat, as in _sweep
    for _ in range(sweeps):
        for a in range(off[lv], off[lv] + nact[lv]):
            det = hd[a, 0] * hd[a, 3] - hd[a, 1] * hd[a, 2]
            if not det > 0.0:
                continue
            tx = r[a, 0]
            ty = r[a, 1]
            for j in range(ptr[a], ptr[a + 1]):
                c = col[j]
                ux = xf[2 * c]
                uy = xf[2 * c + 1]
                tx -= hv[j, 0] * ux + hv[j, 1] * uy
                ty -= hv[j, 2] * ux + hv[j, 3] * uy
            inv = 1.0 / det
            x[a, 0] = (hd[a, 3] * tx - hd[a, 1] * ty) * inv
            x[a, 1] = (hd[a, 0] * ty - hd[a, 2] * tx) * inv


@njit(cache=True, nogil=True, inline="always")
def _coarse_residual(a: int, levels: Levels) -> tuple[float, float]:
    """Aggregate a's residual r - H x of the coarse system."""
    ptr = levels.ptr
    col = levels.col
    hv = levels.hv
    hd = levels.hd
    r = levels.hr
    x = levels.hx
    tx = r[a, 0] - hd[a, 0] * x[a, 0] - hd[a, 1] * x[a, 1]
    ty = r[a, 1] - hd[a, 2] * x[a, 0] - hd[a, 3] * x[a, 1]
    for j in range(ptr[a], ptr[a + 1]):
        c = col[j]
        ux = x[c, 0]
        uy = x[c, 1]
        tx -= hv[j, 0] * ux + hv[j, 1] * uy
        ty -= hv[j, 2] * ux + hv[j, 3] * uy
    return tx, ty


@njit(cache=True, nogil=True)
def clear_coarse_cache(n: int, levels: Levels) -> None:
    """Empty the coarse correction's cache (``SurfaceSolver._coarse_buffers``) for a contact set of n nodes: the
    blocks of every level's active rows (columns beyond them included: the smoother reads them) and their
    diagonals. Rows beyond are left as they are; a larger set clears them before it reads them."""
    nact = levels.nact
    off = levels.off
    ptr = levels.ptr
    hv = levels.hv
    hd = levels.hd
    cfree = levels.cfree
    na = hd.shape[0] // 2
    for lv in range(1, off.shape[0] - 1):
        a0 = off[lv]
        a1 = off[lv] + nact[lv]
        for j in range(ptr[a0], ptr[a1]):
            for q in range(4):
                hv[j, q] = 0.0
        for a in range(a0, a1):
            for q in range(4):
                hd[na + a, q] = 0.0
    for i in range(n):
        cfree[i] = False


@njit(cache=True, nogil=True, inline="always")
def _lift(t: int, sgn: float, block: FloatArray, na: int, depth: int, levels: Levels) -> None:
    """Add sgn ``block`` to the coarse cache at level-1 block t (>= 0; an aggregate's diagonal if -(a + 1)) and
    to every coarser block it is part of (``up_map`` and ``parent``, ``CoarseLevels``) of ``depth`` levels."""
    hv = levels.hv
    hd = levels.hd
    up_map = levels.up_map
    parent = levels.parent
    lv = 1
    while t >= 0:
        for q in range(4):
            hv[t, q] += sgn * block[q]
        if lv == depth:
            return
        t = up_map[t]
        lv += 1
    a = -t - 1
    while a >= 0:
        for q in range(4):
            hd[na + a, q] += sgn * block[q]
        a = parent[a]


@njit(cache=True, nogil=True)
def coarse_correct(
    # Model:
    problem: Problem,
    dt: float,
    # Data in/out:
    it: Iterate,
    levels: Levels,
) -> None:
    """One coarse correction of the sliding nodes' velocities (Coulomb): a V-cycle on the aggregates
    (``CoarseLevels``) for the step's potential linearised at v, then the step length that minimises that
    quadratic model along the correction.

    The sliding nodes' Hessian is A + dt (w_i / |v_i| (I - d_i d_i^T) + c_i I), the stuck nodes held; its
    Galerkin restriction to piecewise-constant aggregate velocities is summed block by block. The gradient
    A v - b + dt (w_i d_i + c_i v_i) of a node a sweep has just solved is the residual its later neighbours'
    updates left (``rho``, ``_sweep``), so it comes without a product with A here. This is the
    part a sweep leaves: the smooth modes, the near-rigid ones above all (along the sliding direction the
    membrane's coupling is balanced only by the node masses and the cantilevers).
    """
    ncol = problem.ncol
    oa = problem.a_off
    diag = problem.a_diag
    cmap = problem.cmap
    visc = problem.visc
    rho = it.rho
    v = it.v
    limit = it.limit
    stuck = it.stuck
    agg = levels.agg
    off = levels.off
    nact = levels.nact
    parent = levels.parent
    hd = levels.hd
    r = levels.hr
    x = levels.hx
    grad = levels.grad
    cfree = levels.cfree
    n = v.shape[0]
    depth = off.shape[0] - 2
    na = hd.shape[0] // 2  # hd[na + a]: the cached diagonal blocks (of A's part) of every level
    # The Galerkin blocks of A restricted to the free nodes change only where a node was freed or stuck since
    # the last correction: add or remove those nodes' blocks (both (i, c) and (c, i)) in the cache, at every level.
    # The friction's Hessian is node-diagonal, so the off-diagonal blocks ``hv`` are the cache itself.
    for i in range(n):
        free = not stuck[i]
        if free == cfree[i]:
            continue
        sgn = 1.0 if free else -1.0
        _lift(-agg[i] - 1, sgn, diag[i], na, depth, levels)
        for j in range(WIDTH):
            c = ncol[i, j]
            if c == i or not cfree[c]:
                continue
            _lift(cmap[0, i, j], sgn, oa[i, j], na, depth, levels)
            e = cmap[1, i, j]
            _lift(cmap[0, c, e], sgn, oa[c, e], na, depth, levels)
        cfree[i] = free
    for lv in range(1, depth + 1):
        for a in range(off[lv], off[lv] + nact[lv]):
            for q in range(4):
                hd[a, q] = hd[na + a, q]
            r[a, 0] = 0.0
            r[a, 1] = 0.0
            x[a, 0] = 0.0
            x[a, 1] = 0.0
    # The sliding nodes' gradients and friction Hessians, into level 1.
    for i in range(n):
        if stuck[i]:
            continue
        vx = v[i, 0]
        vy = v[i, 1]
        gx = rho[i, 0]
        gy = rho[i, 1]
        a = agg[i]
        sp = math.sqrt(vx * vx + vy * vy)
        w = dt * limit[i] / sp
        cv = dt * visc[i]
        dx = vx / sp
        dy = vy / sp
        hd[a, 0] += cv + w * (1.0 - dx * dx)
        hd[a, 1] -= w * dx * dy
        hd[a, 2] -= w * dx * dy
        hd[a, 3] += cv + w * (1.0 - dy * dy)
        r[a, 0] -= gx
        r[a, 1] -= gy
        grad[0, i] = gx
        grad[1, i] = gy
        grad[2, i] = sp
        grad[3, i] = w
    for lv in range(1, depth):  # the friction's part of each diagonal block, up the levels
        for a in range(off[lv], off[lv] + nact[lv]):
            p = parent[a]
            for q in range(4):
                hd[p, q] += hd[a, q] - hd[na + a, q]
    # V-cycle: two pre- and post-smoothing sweeps per level (with one, and the solve's history restart, 3809 nodes
    # took 5.9 sweeps per step on the node-count scene, with two 4.5), the coarsest level swept to convergence
    for lv in range(1, depth):
        _coarse_smooth(lv, 2, levels)
        for a in range(off[lv], off[lv] + nact[lv]):
            tx, ty = _coarse_residual(a, levels)
            p = parent[a]
            r[p, 0] += tx
            r[p, 1] += ty
    _coarse_smooth(depth, 20, levels)
    for lv in range(depth - 1, 0, -1):
        for a in range(off[lv], off[lv] + nact[lv]):
            p = parent[a]
            x[a, 0] += x[p, 0]
            x[a, 1] += x[p, 1]
        _coarse_smooth(lv, 2, levels)
    # Step length minimising the quadratic model along the correction (level 1 holds it exactly).
    num = 0.0
    den = 0.0
    for a in range(off[1], off[1] + nact[1]):
        tx, ty = _coarse_residual(a, levels)
        # r - H x = tx: x . H x = x . r - x . t
        xr = x[a, 0] * r[a, 0] + x[a, 1] * r[a, 1]
        num += xr
        den += xr - (x[a, 0] * tx + x[a, 1] * ty)
    if not den > 0.0 or not num > 0.0:
        return
    # The model is exact for the quadratic part only: the step is kept if the potential itself decreases,
    # Phi(v + a P x) - Phi(v) = a L + a^2 / 2 Q + sum_i dt w_i (|v_i + a dv_i| - |v_i|), else halved (a node's
    # speed crossing zero, as at a reversal, leaves the model's range). grad holds |v_i| and w_i / |v_i| too.
    alpha = min(num / den, 2.0)
    lin = 0.0
    quad = den
    fric = 0.0
    for i in range(n):
        if not stuck[i]:
            a = agg[i]
            vx = v[i, 0]
            vy = v[i, 1]
            sp = grad[2, i]
            w = grad[3, i]
            ex = x[a, 0]
            ey = x[a, 1]
            lin += (grad[0, i] - w * vx) * ex + (grad[1, i] - w * vy) * ey
            dd = (vx * ex + vy * ey) / sp
            quad -= w * (ex * ex + ey * ey - dd * dd)
            ux = vx + alpha * ex
            uy = vy + alpha * ey
            fric += w * sp * (math.sqrt(ux * ux + uy * uy) - sp)
    oaf = oa.reshape(oa.shape[0] * WIDTH * 4)
    offf = it.offv.reshape(2 * n)
    for _ in range(4):
        if alpha * lin + 0.5 * alpha * alpha * quad + fric < 0.0:
            for i in range(n):
                if not stuck[i]:
                    a = agg[i]
                    dx = alpha * x[a, 0]
                    dy = alpha * x[a, 1]
                    v[i, 0] += dx
                    v[i, 1] += dy
                    scatter_change(i, dx, dy, ncol, oaf, offf)  # A_off v stays the iterate's
            return
        alpha *= 0.5
        fric = 0.0
        for i in range(n):
            if not stuck[i]:
                a = agg[i]
                ux = v[i, 0] + alpha * x[a, 0]
                uy = v[i, 1] + alpha * x[a, 1]
                fric += grad[3, i] * grad[2, i] * (math.sqrt(ux * ux + uy * uy) - grad[2, i])


