"""The exact reference solve (``surface_solver = "active_set"``): an active-set fixed point on cached sparse LUs."""

from __future__ import annotations

import collections
import dataclasses
import math
from typing import NamedTuple

import numpy as np
import numpy.typing as npt
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from numba import njit

from fingertip_sim.model.membrane import ContactMatrices, ContactSurface, resize, turn, turn_state, yaw_frame
from fingertip_sim.model.state import BoolArray, ContactState, FloatArray, StageInput

_MAX_ACTIVE_SET_ITERATIONS = 100
_FORCE_TOL = 1e-6
_PARALLEL = 0.01
_ANGLES = 64
_LEVEL_SLACK = 1
_FACTOR_CACHE = 24


@dataclasses.dataclass(frozen=True)
class System:
    """A = M + dt C + dt^2 K of one contact set and dt, with its 2x2 diagonal blocks."""

    a: sp.csr_matrix
    d_xx: FloatArray
    d_xy: FloatArray
    d_yy: FloatArray
    a_ref: float  # mean diagonal entry: the unit of the proximal weights


# The local kernels' records (as the Gauss-Seidel solve's, ``layout``): built once per step by ``_solve``.
class Rows(NamedTuple):
    """Model: ``System``'s A in CSR rows, its 2x2 diagonal blocks and their scale."""

    ptr: npt.NDArray[np.int32]  # (2 n + 1,) CSR row pointers
    idx: npt.NDArray[np.int32]  # CSR columns
    val: FloatArray  # CSR values
    d_xx: FloatArray  # (n,) the diagonal blocks' entries
    d_xy: FloatArray
    d_yy: FloatArray
    a_ref: float  # mean diagonal entry: the unit of the proximal weights


class Step(NamedTuple):
    """Model: one step's problem: its right-hand side, the kinetic limits and the rubber contact springs."""

    b: FloatArray  # (2 n,) the right-hand side [N s]
    f_kinetic: FloatArray  # (n,) kinetic limits [N]
    k_c: FloatArray  # (n,) rubber contact springs [N/m]
    p0: FloatArray  # (n, 2) positions at the step's start [m]
    anchor: FloatArray  # (n, 2) the contact springs' anchors [m]
    dt: float  # [s]
    rubber: bool  # friction_law = rubber


class Split(NamedTuple):
    """Data in/out: the stick/slip split of the last solve and its proximal terms (``_proximal_rhs``)."""

    stuck: BoolArray  # (n,)
    direction: FloatArray  # (n, 2) unit d of each sliding node: its sliding force is -f_k d
    limit: FloatArray  # (n,) each node's friction limit: static until it breaks free, then kinetic [N]
    level: npt.NDArray[np.int8]  # (n,) proximal weight a_ref 2^level of a sliding node; -128: stuck
    angle: npt.NDArray[np.int8]  # (n,) its rounded direction, in steps of 2 pi / _ANGLES
    weights: FloatArray  # (n, 3) W's xx, xy, yy of the last solve


class Trial(NamedTuple):
    """Data out: each node's local trial (``_trial``): its holding force and its new split and direction."""

    hold: FloatArray  # (n, 2) [N]
    stuck: BoolArray  # (n,)
    direction: FloatArray  # (n, 2)


class ActiveSetReference:
    """``SurfaceSolver``'s steps with the exact active-set solve; the solver holds the state these methods use."""

    surface: ContactSurface
    rubber: bool
    factorisations: int
    iterations: int
    p: FloatArray
    v: FloatArray
    stuck: BoolArray
    anchor: FloatArray
    root_prev: FloatArray
    level: npt.NDArray[np.int8]
    angle: npt.NDArray[np.int8]
    _system: collections.OrderedDict[tuple[int, float], System]
    _factors: collections.OrderedDict[tuple[int, float, bytes], object]

    def _system_matrix(self, n: int, dt: float, mats: ContactMatrices) -> System:
        key = (n, dt)
        got = self._system.get(key)
        if got is None:
            a = (sp.diags(mats.mass) + dt * mats.damping + (dt * dt) * mats.stiffness).tocsr()
            a.sort_indices()
            diag = a.diagonal()
            d_xy = np.asarray(a[np.arange(0, 2 * n, 2), np.arange(1, 2 * n, 2)]).ravel()
            d_xx, d_yy = np.ascontiguousarray(diag[0::2]), np.ascontiguousarray(diag[1::2])
            got = System(a, d_xx, d_xy, d_yy, float(diag.mean()))
            self._system[key] = got
            while len(self._system) > 8:
                self._system.popitem(last=False)
        else:
            self._system.move_to_end(key)
        return got

    def _factor(self, key: tuple[int, float, bytes], build: object) -> object:
        got = self._factors.get(key)
        if got is None:
            assert callable(build)
            got = build()
            self.factorisations += 1
            self._factors[key] = got
            while len(self._factors) > _FACTOR_CACHE:
                self._factors.popitem(last=False)
        else:
            self._factors.move_to_end(key)
        return got

    def _step_reference(self, stage: StageInput, dt: float, n: int) -> ContactState:
        """One step with the exact active-set solve (``surface_solver = "active_set"``), the reference.

        A yawed step is solved in the frame co-rotating with its psi (``membrane.yaw_frame``, as the fast kernel):
        the state, kept in the plate frame, is turned in and the results back out.
        """
        if stage.psi != 0.0:
            inside, cp, sn = yaw_frame(stage)
            self.p, self.v = turn(self.p, cp, -sn), turn(self.v, cp, -sn)
            self.anchor, self.root_prev = turn(self.anchor, cp, -sn), turn(self.root_prev, cp, -sn)
            state = self._step_reference(inside, dt, n)
            self.p, self.v = turn(self.p, cp, sn), turn(self.v, cp, sn)
            self.anchor, self.root_prev = turn(self.anchor, cp, sn), turn(self.root_prev, cp, sn)
            return turn_state(state, cp, sn)
        s = self.surface
        nodes = s.bundle.order[:n]
        root = s.roots(nodes, stage)
        # Nodes entering contact touch down unstrained at their roots and stick where they land.
        n_old = self.p.shape[0]
        self.p = resize(self.p, n, root)
        self.anchor = resize(self.anchor, n, root)
        self.root_prev = resize(self.root_prev, n, root)
        self.v = resize(self.v, n, 0.0)
        stuck_prev = np.ones(n, dtype=bool)
        stuck_prev[: min(n, n_old)] = self.stuck[: min(n, n_old)]
        # Proximal weight levels and rounded directions persist (hysteresis in _trial); -128 = stuck.
        level = np.full(n, -128, dtype=np.int8)
        angle = np.zeros(n, dtype=np.int8)
        level[: min(n, n_old)] = self.level[: min(n, n_old)]
        angle[: min(n, n_old)] = self.angle[: min(n, n_old)]
        self.level, self.angle = level, angle

        mats = s.matrices(n)
        fn = s.normal_forces(nodes, stage.depth)
        f_static, f_kinetic = s.limits(fn, mats.area)
        system = self._system_matrix(n, dt, mats)
        root_rate = (root - self.root_prev) / dt
        b = mats.mass * self.v.ravel() - dt * (mats.stiffness @ (self.p - root).ravel())
        if s.lame[2] != 0.0 or s.lame[3] != 0.0:
            b += dt * (mats.damping @ root_rate.ravel())
        visc = s.friction.viscous * mats.area  # sliding: c A v
        # Rubber: the contact spring of the elastic slip, reaching the limit at gamma_crit.
        k_c = f_static / s.friction.elastic_slip if self.rubber else np.zeros(n)

        # a node sliding against its root's motion (the stage reversed) starts the iteration at rest, as in the fast
        # solve's warm start: from its old velocity the split did not converge (100 passes) on a reversal
        against = np.einsum("ij,ij->i", self.v, root - self.root_prev) < 0.0
        v, friction, stuck = self._solve(
            n, dt, system, b, stuck_prev, f_static, f_kinetic, visc, k_c, self.p, self.anchor, against
        )
        m = mats.mass[0::2]
        inertia = np.zeros(3)
        inertia[:2] = m @ (v - self.v) / dt
        accel = m[:, None] * (v - self.v) / dt
        self.v = v
        self.p = self.p + dt * v
        if self.rubber:
            # A sliding node's anchor trails it so the contact spring carries exactly the sliding force.
            slip = ~stuck
            self.anchor[slip] = self.p[slip] + friction[slip] / np.maximum(k_c[slip], 1e-300)[:, None]
        else:
            self.anchor = self.p.copy()
        self.stuck = stuck
        self.root_prev = root
        state = s.output(stage, self.p, root, fn, friction, stuck, mats.area)
        u = (self.p - root).ravel()
        energy = s.normal_energy(nodes, stage.depth) + 0.5 * float(u @ (mats.stiffness @ u))
        if self.rubber:
            e = self.p - self.anchor
            energy += 0.5 * float(np.sum(k_c * np.einsum("ij,ij->i", e, e)))
        state.elastic_energy = energy
        state.kinetic_energy = 0.5 * float(m @ np.einsum("ij,ij->i", v, v))
        state.inertial_force = inertia
        arm = self.p - (stage.x, stage.y)
        state.inertial_torque = float(np.sum(arm[:, 0] * accel[:, 1] - arm[:, 1] * accel[:, 0]))
        return state

    def _solve(
        self,
        n: int,
        dt: float,
        system: System,
        b: FloatArray,
        stuck_prev: BoolArray,
        f_static: FloatArray,
        f_kinetic: FloatArray,
        visc: FloatArray,
        k_c: FloatArray,
        p0: FloatArray,
        anchor: FloatArray,
        at_rest: BoolArray | None = None,
    ) -> tuple[FloatArray, FloatArray, BoolArray]:
        """Active-set fixed point of the per-node friction complementarity problem for one step.

        Each pass solves the coupled system for the current stick/slip split, then re-decides every node
        by its local trial (``_trial``): hold the node (v_i = 0, or on its contact spring for rubber)
        with its neighbours' new velocities, and compare the holding force with the disc. A node that
        breaks free keeps the kinetic limit for the rest of the step, so the split cannot cycle between
        the static and kinetic limits. A node that starts to slip moves against its trial force (the
        projection onto the disc); one that keeps slipping is opposed along its velocity. The solves are
        proximal (``_solve_split``), which is what makes the directions converge.
        """
        limit = np.where(stuck_prev, f_static, f_kinetic)
        stuck = stuck_prev.copy()
        a_full = system.a
        speed = np.hypot(self.v[:, 0], self.v[:, 1])
        direction = np.zeros((n, 2))
        moving = speed > 0.0
        direction[moving] = self.v[moving] / speed[moving, None]
        direction[~moving, 0] = 1.0
        v = self.v.copy()
        if not self.rubber:
            v[stuck] = 0.0
        if at_rest is not None:
            v[at_rest] = 0.0
        capacity = max(float(np.sum(f_static)), 1e-300)
        rows = Rows(a_full.indptr, a_full.indices, a_full.data, system.d_xx, system.d_xy, system.d_yy, system.a_ref)
        step = Step(b, f_kinetic, k_c, p0, anchor, dt, self.rubber)
        split = Split(stuck, direction, limit, self.level, self.angle, np.zeros((n, 3)))
        trial = Trial(np.empty((n, 2)), np.empty(n, dtype=bool), np.empty((n, 2)))
        rhs = np.empty(2 * n)
        v_prev = v
        self.iterations = 0
        tol = _FORCE_TOL * capacity
        for it in range(_MAX_ACTIVE_SET_ITERATIONS):
            self.iterations = it + 1
            change = _pass(rows, step, v, v_prev, split, trial, rhs, tol if it > 0 else -math.inf)
            if it > 0 and change <= tol:
                break
            v_prev = v
            v = self._solve_split(n, dt, a_full, rhs, stuck, visc, k_c, split.level, split.angle, split.weights)
        slip = ~stuck
        friction = np.zeros((n, 2))
        friction[stuck] = trial.hold[stuck]
        friction[slip] = -(f_kinetic[slip, None] * direction[slip] + visc[slip, None] * v[slip])
        # Within the disc by construction; if the loop ran out of passes, the projection still keeps the law.
        hm = np.hypot(friction[:, 0], friction[:, 1])
        over = stuck & (hm > limit)
        if over.any():
            friction[over] *= (limit[over] / hm[over])[:, None]
        if not self.rubber:
            v[stuck] = 0.0
        return v, friction, stuck

    def _solve_split(
        self,
        n: int,
        dt: float,
        a_full: sp.csr_matrix,
        rhs: FloatArray,
        stuck: BoolArray,
        visc: FloatArray,
        k_c: FloatArray,
        level: npt.NDArray[np.int8],
        angle: npt.NDArray[np.int8],
        weights: FloatArray,
    ) -> FloatArray:
        """One proximal solve for a given split (``_proximal_rhs``): a cached sparse LU solve."""
        free_nodes = np.arange(n) if self.rubber else np.flatnonzero(~stuck)
        v = np.zeros((n, 2))
        if free_nodes.size == 0:
            return v
        dofs = np.stack([2 * free_nodes, 2 * free_nodes + 1], axis=1).ravel()
        # rubber: the stuck nodes' contact springs dt^2 k_c enter the matrix, and k_c follows the normal forces
        # (the depth), which change within one contact set: they are part of the key
        key = (n, dt, level.tobytes() + angle.tobytes() + (k_c.tobytes() if self.rubber else b""))

        def build() -> object:
            extra = np.where(stuck, dt * dt * k_c, dt * visc)
            d0 = np.stack([extra + weights[:, 0], extra + weights[:, 2]], axis=1)[free_nodes].ravel()
            d1 = np.zeros(d0.size - 1)
            d1[0::2] = weights[free_nodes, 1]
            sub = a_full[dofs][:, dofs] + sp.diags([d1, d0, d1], [-1, 0, 1])
            return spla.splu(sub.tocsc(), permc_spec="MMD_AT_PLUS_A")

        lu = self._factor(key, build)
        v.ravel()[dofs] = lu.solve(rhs[dofs])  # type: ignore[attr-defined]
        return v


@njit(cache=True, nogil=True)
def _pass(
    # Model:
    rows: Rows,
    step: Step,
    # Data in:
    v: FloatArray,
    v_prev: FloatArray,
    # Data in/out:
    split: Split,
    # Data out:
    trial: Trial,
    rhs: FloatArray,
    # In:
    tol: float,
) -> float:
    """One pass of ``_solve``'s fixed point: the local trial, and unless its change is within ``tol`` the new split
    and the next solve's right-hand side; returns the change. One call: a record costs numba's dispatch more than
    an array does."""
    change = _trial(rows, step, v, v_prev, split, trial)
    if change <= tol:
        return change
    stuck, direction = split.stuck, split.direction
    # element loops: numba compiles a slice assignment slowly
    for i in range(stuck.shape[0]):
        stuck[i] = trial.stuck[i]
        direction[i, 0] = trial.direction[i, 0]
        direction[i, 1] = trial.direction[i, 1]
    _proximal_rhs(rows, step, v, split, rhs)
    return change


@njit(cache=True, nogil=True)
def _trial(
    # Model:
    rows: Rows,
    step: Step,
    # Data in:
    v: FloatArray,
    v_prev: FloatArray,
    # Data in/out:
    split: Split,
    # Data out:
    trial: Trial,
) -> float:
    """Local trial of every node with its neighbours' velocities v; returns the friction change.

    Fills the holding force, the new split and directions, and for the next solve each sliding node's
    proximal weight level (a power of two times a_ref, at least the sliding force's tangent
    dt f_k / |v|) and its direction rounded to one of _ANGLES (so that the factorisation is reused while
    speeds and directions settle). ``split.limit`` drops to kinetic for nodes that break free; ``v_prev`` is
    the iterate before the last solve (its proximal term W (v - v_prev), W = ``split.weights``).
    """
    ptr, idx, val = rows.ptr, rows.idx, rows.val
    d_xx, d_xy, d_yy = rows.d_xx, rows.d_xy, rows.d_yy
    a_ref = rows.a_ref
    b, f_kinetic, k_c, p0, anchor, dt, rubber = step
    stuck, direction, limit, level, angle, weights = split
    hold, new_stuck, new_dir = trial
    n = b.shape[0] // 2
    vf = v.reshape(-1)
    change = 0.0
    for i in range(n):
        tx = b[2 * i]
        ty = b[2 * i + 1]
        for j in range(ptr[2 * i], ptr[2 * i + 1]):
            tx -= val[j] * vf[idx[j]]
        for j in range(ptr[2 * i + 1], ptr[2 * i + 2]):
            ty -= val[j] * vf[idx[j]]
        vx, vy = v[i, 0], v[i, 1]
        tx += d_xx[i] * vx + d_xy[i] * vy
        ty += d_xy[i] * vx + d_yy[i] * vy
        # Free trial impulse (node not held): estimates the speed of a node that breaks free.
        free_trial = math.hypot(tx, ty)
        if rubber:
            kc = k_c[i]
            tx -= dt * kc * (p0[i, 0] - anchor[i, 0])
            ty -= dt * kc * (p0[i, 1] - anchor[i, 1])
            hxx = d_xx[i] + dt * dt * kc
            hyy = d_yy[i] + dt * dt * kc
            det = hxx * hyy - d_xy[i] * d_xy[i]
            ux = (hyy * tx - d_xy[i] * ty) / det
            uy = (hxx * ty - d_xy[i] * tx) / det
            hx = -kc * (p0[i, 0] + dt * ux - anchor[i, 0])
            hy = -kc * (p0[i, 1] + dt * uy - anchor[i, 1])
        else:
            hx = -tx / dt
            hy = -ty / dt
        a_loc = math.sqrt(max(d_xx[i] * d_yy[i] - d_xy[i] * d_xy[i], 1e-300))
        hold[i, 0] = hx
        hold[i, 1] = hy
        mag = math.hypot(hx, hy)
        ns = mag <= limit[i]
        new_stuck[i] = ns
        speed = math.hypot(vx, vy)
        if ns:
            new_dir[i, 0] = direction[i, 0]
            new_dir[i, 1] = direction[i, 1]
        else:
            limit[i] = f_kinetic[i]
            if rubber and not stuck[i]:
                # Elastic slip: the sliding force lies along the contact spring's stretch (the slope of its
                # Huber-like energy), not along the velocity.
                sx = p0[i, 0] + dt * vx - anchor[i, 0]
                sy = p0[i, 1] + dt * vy - anchor[i, 1]
                stretch = math.hypot(sx, sy)
                if stretch > 0.0:
                    new_dir[i, 0] = sx / stretch
                    new_dir[i, 1] = sy / stretch
                    speed = stretch / dt
                else:
                    new_dir[i, 0] = -hx / mag
                    new_dir[i, 1] = -hy / mag
            elif not stuck[i] and speed > 0.0:
                # Keeps sliding: opposed along its velocity (the trial's direction differs from it where
                # the node's own stiffness block is anisotropic, as at the contact's edge).
                new_dir[i, 0] = vx / speed
                new_dir[i, 1] = vy / speed
            else:
                new_dir[i, 0] = -hx / mag
                new_dir[i, 1] = -hy / mag
        # Converged when the friction forces stop changing, measured against the contact's capacity: the
        # outermost nodes carry almost no load, and their slip direction may wander harmlessly.
        # ... and the proximal term W (v - v_prev) of the last solve, which is zero only at the fixed point.
        ex = v[i, 0] - v_prev[i, 0]
        ey = v[i, 1] - v_prev[i, 1]
        change += math.hypot(weights[i, 0] * ex + weights[i, 1] * ey, weights[i, 1] * ex + weights[i, 2] * ey) / dt
        if ns != stuck[i]:
            change += f_kinetic[i]
        elif not ns:
            change += f_kinetic[i] * math.hypot(new_dir[i, 0] - direction[i, 0], new_dir[i, 1] - direction[i, 1])
        if ns:
            level[i] = -128
            angle[i] = 0
        else:
            guess = max(free_trial - dt * f_kinetic[i], 0.0) / a_loc
            if not stuck[i] and speed > 0.0:
                guess = speed
            ratio = dt * f_kinetic[i] / max(guess, 1e-300) / a_ref
            lv = min(max(math.ceil(math.log2(max(ratio, 2.0**-30))), -30), 40)
            # Hysteresis, so the key of the cached factorisation stays put while a node settles: keep a
            # weight up to 8x above the tangent, and a rounded direction within 0.75 of a step.
            if level[i] == -128 or not (lv <= level[i] <= lv + _LEVEL_SLACK):
                level[i] = lv
            pos = math.atan2(new_dir[i, 1], new_dir[i, 0]) * (_ANGLES / (2.0 * math.pi))
            off = pos - angle[i]
            off -= _ANGLES * round(off / _ANGLES)
            if abs(off) > 0.75:
                k = round(pos)
                angle[i] = k if k < _ANGLES // 2 else k - _ANGLES
    return change


@njit(cache=True, nogil=True)
def _proximal_rhs(
    # Model:
    rows: Rows,
    step: Step,
    # Data in:
    v_prev: FloatArray,
    # Data in/out (the proximal weights out):
    split: Split,
    # Data out:
    rhs: FloatArray,
) -> None:
    """Right-hand side and proximal weights of one solve for a given split.

    A slipping node's sliding force -f_k d is taken at the last direction d, with a proximal term
    W (v - v_prev) on both sides: it vanishes at the fixed point, so the solution is exact. The lagged
    direction is unstable across itself, so W = w (I - q q^T) + eps w q q^T, q the rounded direction and
    eps covering the rounding (sin^2 of half a step < eps); with w above the tangent dt f_k / |v| the
    iteration is a majorise-minimise step of the convex friction problem (iteratively reweighted),
    which converges where the plain lagged direction 2-cycles between strongly coupled neighbours.
    """
    a_ref = rows.a_ref
    b, f_kinetic, k_c, p0, anchor, dt, rubber = step
    stuck, direction, _, level, angle, weights = split
    n = stuck.shape[0]
    for i in range(n):
        rx = b[2 * i]
        ry = b[2 * i + 1]
        if stuck[i]:
            weights[i, 0] = 0.0
            weights[i, 1] = 0.0
            weights[i, 2] = 0.0
            if rubber:
                rx -= dt * k_c[i] * (p0[i, 0] - anchor[i, 0])
                ry -= dt * k_c[i] * (p0[i, 1] - anchor[i, 1])
        else:
            rx -= dt * f_kinetic[i] * direction[i, 0]
            ry -= dt * f_kinetic[i] * direction[i, 1]
            w = a_ref * 2.0 ** level[i]
            qa = angle[i] * (2.0 * math.pi / _ANGLES)
            qx, qy = math.cos(qa), math.sin(qa)
            wxx = w * ((1.0 - qx * qx) + _PARALLEL * qx * qx)
            wyy = w * ((1.0 - qy * qy) + _PARALLEL * qy * qy)
            wxy = w * (_PARALLEL - 1.0) * qx * qy
            weights[i, 0] = wxx
            weights[i, 1] = wxy
            weights[i, 2] = wyy
            rx += wxx * v_prev[i, 0] + wxy * v_prev[i, 1]
            ry += wxy * v_prev[i, 0] + wyy * v_prev[i, 1]
        rhs[2 * i] = rx
        rhs[2 * i + 1] = ry


