"""The ``seed`` tier: Ho & Hirai's own formulation, as the reference reproduction of the paper.

Same mechanical system as the ``surface`` tier (cantilevers + Voigt membrane + node mass, ``mesh.py``),
but integrated the way the seed does it: explicit Runge-Kutta of 6th order (Butcher's classical
7-stage tableau) on the equations of motion (Eq. 14), with every sticking node held by the constraint
stabilisation method (Eq. 10-15): its constraint R = p_i - q_i (q_i where it stuck) obeys
R'' + 2 w R' + w^2 R = 0, so its acceleration is prescribed and its Lagrange multiplier
lambda_i = m_i a_i - F_i is the friction force that holds it. With the lumped (diagonal) mass matrix the
KKT system of Eq. 15 decouples per node, so the multipliers need no linear solve. A slipping node
carries the kinetic force (plus c A v) against its slip direction, frozen over one RK step (the seed's
per-iteration stick/slip decision, Eq. 7); after each step a stuck node whose multiplier leaves the
friction disc slips, and a slipping node whose velocity turned against its slip direction sticks.
Rubber friction's elastic slip is a spring f_lim / gamma_crit to the anchor instead of the constraint.

Explicit stability: the step h must keep h z inside the RK6 stability region for every eigenvalue z
of the linearised system. The largest |z| are bounded from the sparse matrices (Gershgorin bounds of
M^-1 C and M^-1 K give the fastest overdamped and oscillatory modes; the constraint adds -w twice;
the cantilever-only rigid mode is undamped, where the tableau's |R(i y)| only slightly exceeds 1 and
a per-step growth of 1e-9 is tolerated). ``max_stable_dt`` reports the bound for the current contact;
``config.seed_dt_policy`` chooses to sub-step a longer dt (default) or to refuse it with an error
naming the largest stable dt and the mode that sets it. The whole step, all sub-steps and stick/slip
updates, runs in one numba kernel.

Energy, consistent with these equations of motion: the state reports the elastic energy (normal springs,
cantilevers + membrane 1/2 u^T K u, rubber contact springs), the nodes' kinetic energy and their inertial
force sum m a, so that ``inertial_force - force`` is the base's push. Between steps the kernel integrates,
with the RK6 weights, the stage's power -sum (K u + C w) . r' and the dissipation (kinetic friction, the
membrane's and the friction's viscosity, the CSM multipliers' work on the stuck nodes' drift, rubber springs
released on breaking free): ``SeedSolver.balance``, ``work``, ``dissipated``. Their balance against the
stored energy's change is tested (test/model/test_seed_energy.py); the stability study uses ``work``, since
the force sampled once per step aliases the undamped sub-step oscillations.

Yaw (psi about the plate normal, hemisphere): a step runs in the frame co-rotating with the base, where the
membrane's rest lattice is the unturned one (``_step_yawed``); the turn of that frame between steps changes the
membrane's stored energy at a fixed state, which is the base's work and is counted in ``work``.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
import numpy.typing as npt
import scipy.sparse as sp
from numba import njit

from fingertip_sim.model.cantilevers import Bundle
from fingertip_sim.model.config import FingertipConfig
from fingertip_sim.model.friction import RUBBER
from fingertip_sim.model.membrane import (
    ContactMatrices,
    ContactSurface,
    check_dt,
    check_stage,
    resize,
    turn,
    turn_state,
    yaw_frame,
)
from fingertip_sim.model.state import BoolArray, ContactState, FloatArray, StageInput, no_contact_state
from fingertip_sim.model.tiers import register


class UnstableStepError(ValueError):
    """The requested dt exceeds the explicit scheme's stability bound (and sub-stepping is off or too costly).

    ``max_dt`` is the largest stable dt, ``cause`` the mode that sets it, ``substeps`` the sub-steps the dt
    would need at the step's safety factor (0 when sub-stepping is off).
    """

    def __init__(
        self,
        dt: float,
        max_dt: float,
        why: str = " (or set seed_dt_policy = 'substep')",
        *,
        cause: str = "",
        substeps: int = 0,
    ) -> None:
        set_by = f", set by {cause}" if cause else ""
        super().__init__(
            f"dt = {dt:g} s is above the seed tier's RK6 stability bound for this contact: the largest stable dt "
            f"is {max_dt:.6g} s{set_by}{why}"
        )
        self.dt = dt
        self.max_dt = max_dt
        self.cause = cause
        self.substeps = substeps


def too_many_substeps(dt: float, max_dt: float, substeps: int, limit: int, cause: str = "") -> UnstableStepError:
    """The error of a dt that would take ``substeps`` sub-steps, above ``limit`` (``seed_max_substeps``)."""
    why = f"; sub-stepping it would take {substeps} sub-steps, above seed_max_substeps = {limit}"
    return UnstableStepError(dt, max_dt, why, cause=cause, substeps=substeps)


# Butcher (1964), 6th order, 7 stages.
RK6_C = np.array([0.0, 1 / 3, 2 / 3, 1 / 3, 1 / 2, 1 / 2, 1.0])
RK6_A = np.array(
    [
        [0, 0, 0, 0, 0, 0, 0],
        [1 / 3, 0, 0, 0, 0, 0, 0],
        [0, 2 / 3, 0, 0, 0, 0, 0],
        [1 / 12, 1 / 3, -1 / 12, 0, 0, 0, 0],
        [-1 / 16, 9 / 8, -3 / 16, -3 / 8, 0, 0, 0],
        [0, 9 / 8, -3 / 8, -3 / 4, 1 / 2, 0, 0],
        [9 / 44, -9 / 11, 63 / 44, 18 / 11, 0, -16 / 11, 0],
    ],
    dtype=np.float64,
)
RK6_B = np.array([11 / 120, 0, 27 / 40, 27 / 40, -4 / 15, -4 / 15, 11 / 120])
_GROWTH_TOL = 1e-9  # tolerated |R| - 1 per step on undamped modes
_SAFETY = 0.9
_V_FLOOR_FRACTION = 0.1  # of the stage speed: slower sliders keep a frozen direction
_V_FLOOR_MIN = 1e-5  # m/s


def stability_polynomial() -> FloatArray:
    """Coefficients g_k of R(w) = sum g_k w^k = 1 + w b^T (I - w A)^-1 1 for the RK6 tableau (k = 0..7)."""
    coef = [1.0]
    vec = np.ones(7)
    for _ in range(7):
        coef.append(float(RK6_B @ vec))
        vec = RK6_A @ vec
    return np.array(coef)


_R = stability_polynomial()


def stable_step(z: complex) -> float:
    """Largest h with |R(s z)| <= 1 (+ tolerance) for every s in (0, h]: the RK6 bound along the ray of z."""
    if z == 0:
        return math.inf
    mag = abs(z)
    u = z / mag
    # |R| on the ray; scan on a fine grid of w = s u out to beyond the stability region (|w| < 6).
    s = np.linspace(0.0, 8.0, 16001)[1:]
    w = s * u
    r = np.abs(np.polyval(_R[::-1], w))
    bad = np.flatnonzero(r > 1.0 + _GROWTH_TOL)
    if bad.size == 0:
        return float(s[-1] / mag)
    first = int(bad[0])
    return float((s[first - 1] if first > 0 else 0.0) / mag)


def _row_abs_max(mat: sp.csr_matrix, scale: FloatArray) -> float:
    """max_i scale_i * sum_j |mat_ij|: the Gershgorin bound of diag(scale) mat."""
    sums: FloatArray = np.asarray(abs(mat).sum(axis=1), dtype=np.float64).ravel()
    return float(np.max(sums * scale, initial=0.0))


class Tableau(NamedTuple):
    """Model: the explicit Runge-Kutta scheme's coefficients (``RK6_A``, ``RK6_B``, ``RK6_C``)."""

    a: FloatArray  # (7, 7)
    b: FloatArray  # (7,) weights
    c: FloatArray  # (7,) nodes


class Membrane(NamedTuple):
    """Model: the contact set's stiffness K and damping C (CSR over the 2 n dofs)."""

    k_ptr: npt.NDArray[np.int32]
    k_idx: npt.NDArray[np.int32]
    k_val: FloatArray  # [N/m]
    c_ptr: npt.NDArray[np.int32]
    c_idx: npt.NDArray[np.int32]
    c_val: FloatArray  # [N s/m]


class Nodes(NamedTuple):
    """Model: the contact nodes' constants of one step."""

    mass: FloatArray  # (n,) [kg]
    f_static: FloatArray  # (n,) static limits [N]
    f_kinetic: FloatArray  # (n,) kinetic limits [N]
    visc: FloatArray  # (n,) viscous friction c A [N s/m]
    k_c: FloatArray  # (n,) rubber contact springs [N/m]
    root0: FloatArray  # (n, 2) the roots at the step's start [m]
    rate: FloatArray  # (n, 2) the roots' velocity over the step [m/s]
    omega: float  # [rad/s] the constraint stabilisation's rate: seed_csm_omega, or the stiffest sqrt(k/m) if 0
    rubber: bool  # friction_law = rubber
    v_floor: float  # [m/s] below this speed a sliding node keeps its frozen direction


class Contact(NamedTuple):
    """Data in/out: the contact nodes' stick state (updated by ``seed_steps``)."""

    stuck: BoolArray  # (n,)
    fresh: BoolArray  # (n,) broke free this step: its limit is the kinetic one
    anchor: FloatArray  # (n, 2) where a stuck node is held [m]
    direction: FloatArray  # (n, 2) a sliding node's frozen direction


class Rates(NamedTuple):
    """Data out: ``_accelerations``' results and its work space."""

    a: FloatArray  # (n, 2) accelerations [m/s^2]
    f: FloatArray  # (n, 2) friction [N]
    power: FloatArray  # (4,) [W]
    u: FloatArray  # (2 n,) work: p - r
    w: FloatArray  # (2 n,) work: v - r'


_TABLEAU = Tableau(RK6_A, RK6_B, RK6_C)


@njit(cache=True, nogil=True)
def _accelerations(
    # In:
    t: float,
    p: FloatArray,
    v: FloatArray,
    # Model:
    membrane: Membrane,
    nodes: Nodes,
    # Data in:
    contact: Contact,
    # Data out:
    rates: Rates,
) -> None:
    """Accelerations and friction of every node at (t, p, v), and the powers the energy balance integrates:
    power[0] the stage's work rate -sum (K u + C w) . r', [1] the kinetic friction's dissipation, [2] the
    viscous one (membrane w^T C w and viscous friction c A |v|^2), [3] the CSM multipliers' -f . v."""
    k_ptr = membrane.k_ptr
    k_idx = membrane.k_idx
    k_val = membrane.k_val
    c_ptr = membrane.c_ptr
    c_idx = membrane.c_idx
    c_val = membrane.c_val
    mass = nodes.mass
    f_kinetic = nodes.f_kinetic
    visc = nodes.visc
    k_c = nodes.k_c
    root0 = nodes.root0
    rate = nodes.rate
    omega = nodes.omega
    rubber = nodes.rubber
    v_floor = nodes.v_floor
    stuck = contact.stuck
    anchor = contact.anchor
    direction = contact.direction
    out_a = rates.a
    out_f = rates.f
    power = rates.power
    u = rates.u
    w = rates.w
    n = p.shape[0]
    power[0] = 0.0
    power[1] = 0.0
    power[2] = 0.0
    power[3] = 0.0
    for i in range(n):
        for q in range(2):
            u[2 * i + q] = p[i, q] - (root0[i, q] + rate[i, q] * t)
            w[2 * i + q] = v[i, q] - rate[i, q]
    for i in range(n):
        for q in range(2):
            row = 2 * i + q
            f_el = 0.0
            for j in range(k_ptr[row], k_ptr[row + 1]):
                f_el += k_val[j] * u[k_idx[j]]
            f_visc = 0.0
            for j in range(c_ptr[row], c_ptr[row + 1]):
                f_visc += c_val[j] * w[c_idx[j]]
            acc = -f_el - f_visc  # the elastic + viscous force on this DOF
            power[0] -= (f_el + f_visc) * rate[i, q]
            power[2] += f_visc * w[row]
            if stuck[i]:
                if rubber:
                    # conservative: the contact spring's energy is part of the stored energy
                    f = -k_c[i] * (p[i, q] - anchor[i, q])
                    out_f[i, q] = f
                    out_a[i, q] = (acc + f) / mass[i]
                else:
                    a = -2.0 * omega * v[i, q] - omega * omega * (p[i, q] - anchor[i, q])
                    out_a[i, q] = a
                    f = mass[i] * a - acc
                    out_f[i, q] = f
                    power[3] -= f * v[i, q]
            else:
                # Against the stage velocity once the node slides faster than v_floor (the RK scheme then
                # integrates the friction's lateral damping f_k / (m |v|), which the stability bound
                # covers); a node that has only just broken free keeps its frozen direction.
                speed = math.hypot(v[i, 0], v[i, 1])
                d = v[i, q] / speed if speed >= v_floor else direction[i, q]
                power[1] += f_kinetic[i] * d * v[i, q]
                power[2] += visc[i] * v[i, q] * v[i, q]
                f = -f_kinetic[i] * d - visc[i] * v[i, q]
                out_f[i, q] = f
                out_a[i, q] = (acc + f) / mass[i]


@njit(cache=True, nogil=True)
def seed_steps(
    # In:
    n_sub: int,
    h: float,
    # Model:
    tableau: Tableau,
    membrane: Membrane,
    nodes: Nodes,
    # Data in/out:
    p: FloatArray,
    v: FloatArray,
    contact: Contact,
    # Data out:
    friction_out: FloatArray,
    balance: FloatArray,
) -> None:
    """``n_sub`` RK6 steps of size h with the stick/slip update after each (state arrays updated in place).

    ``balance`` accumulates the energy balance over the steps: [0] the stage's work, [1] the kinetic friction's
    dissipation, [2] the viscous one, [3] the CSM multipliers' work on the stuck nodes' drift (their powers
    integrated with the RK6 weights, i.e. RK6 on the system extended by those integrals), [4] the rubber
    contact springs' energy released when a stuck node breaks free (its spring drops to the sliding force).
    """
    rk_a = tableau.a
    rk_b = tableau.b
    rk_c = tableau.c
    f_static = nodes.f_static
    f_kinetic = nodes.f_kinetic
    visc = nodes.visc
    k_c = nodes.k_c
    rubber = nodes.rubber
    stuck = contact.stuck
    fresh = contact.fresh
    anchor = contact.anchor
    direction = contact.direction
    out_f = friction_out
    n = p.shape[0]
    power = np.empty(4)
    power_sum = np.empty(4)
    kp = np.empty((7, n, 2))
    kv = np.empty((7, n, 2))
    ps = np.empty((n, 2))
    vs = np.empty((n, 2))
    a = np.empty((n, 2))
    f = np.empty((n, 2))
    u = np.empty(2 * n)
    w = np.empty(2 * n)
    staged = Rates(a, f, power, u, w)  # a stage's rates
    ended = Rates(a, out_f, power, u, w)  # the step's end: its friction is the output
    for step in range(n_sub):
        t0 = step * h
        power_sum[:] = 0.0
        for s in range(7):
            for i in range(n):
                for q in range(2):
                    dp = 0.0
                    dv = 0.0
                    for r in range(s):
                        dp += rk_a[s, r] * kp[r, i, q]
                        dv += rk_a[s, r] * kv[r, i, q]
                    ps[i, q] = p[i, q] + h * dp
                    vs[i, q] = v[i, q] + h * dv
            _accelerations(t0 + rk_c[s] * h, ps, vs, membrane, nodes, contact, staged)
            for r in range(4):
                power_sum[r] += rk_b[s] * power[r]
            for i in range(n):
                for q in range(2):
                    kp[s, i, q] = vs[i, q]
                    kv[s, i, q] = a[i, q]
        for i in range(n):
            for q in range(2):
                dp = 0.0
                dv = 0.0
                for s in range(7):
                    dp += rk_b[s] * kp[s, i, q]
                    dv += rk_b[s] * kv[s, i, q]
                p[i, q] += h * dp
                v[i, q] += h * dv
        for r in range(4):
            balance[r] += h * power_sum[r]
        # Friction (multipliers) at the end of the step decide stick and slip (seed Eq. 7).
        _accelerations(t0 + h, p, v, membrane, nodes, contact, ended)
        for i in range(n):
            fx = out_f[i, 0]
            fy = out_f[i, 1]
            if stuck[i]:
                mag = math.hypot(fx, fy)
                limit = f_kinetic[i] if fresh[i] else f_static[i]
                fresh[i] = False
                if mag > limit:
                    stuck[i] = False
                    if rubber and k_c[i] > 0.0:
                        # its contact spring drops from |f| to the sliding force: that energy is dissipated
                        balance[4] += 0.5 * (mag * mag - f_kinetic[i] * f_kinetic[i]) / k_c[i]
                    # Slides against the force that held it: friction projected onto the disc.
                    direction[i, 0] = -fx / mag
                    direction[i, 1] = -fy / mag
                    out_f[i, 0] = -f_kinetic[i] * direction[i, 0] - visc[i] * v[i, 0]
                    out_f[i, 1] = -f_kinetic[i] * direction[i, 1] - visc[i] * v[i, 1]
            else:
                along = v[i, 0] * direction[i, 0] + v[i, 1] * direction[i, 1]
                if along <= 0.0:
                    stuck[i] = True
                    fresh[i] = True
                    anchor[i, 0] = p[i, 0]
                    anchor[i, 1] = p[i, 1]
                    if rubber and k_c[i] > 0.0:
                        # The contact spring takes over the sliding force it carried (viscous part excluded,
                        # as in the surface tier): it pulls the node toward its anchor with -k_c (p - anchor)
                        # = that force, and stores the energy a sliding node's spring is counted with.
                        anchor[i, 0] = p[i, 0] + (out_f[i, 0] + visc[i] * v[i, 0]) / k_c[i]
                        anchor[i, 1] = p[i, 1] + (out_f[i, 1] + visc[i] * v[i, 1]) / k_c[i]
                else:
                    speed = math.hypot(v[i, 0], v[i, 1])
                    direction[i, 0] = v[i, 0] / speed
                    direction[i, 1] = v[i, 1] / speed


@register("seed")
class SeedSolver:
    """Ho & Hirai's CSM + explicit RK6 formulation; sub-steps (or refuses) a dt above its stability bound."""

    def __init__(self, config: FingertipConfig, bundle: Bundle) -> None:
        self.surface = ContactSurface(config, bundle)
        self.rubber = self.surface.friction.law == RUBBER
        self.substep = config.seed_dt_policy == "substep"
        self.max_substeps = config.seed_max_substeps
        self.omega_config = config.seed_csm_omega
        self._bound: tuple[int, float, float, str] | None = None  # (n, omega, h_max, cause), last contact set
        self.substeps = 0  # sub-steps of the last step (diagnostics, benchmarks)
        self.reset()

    def reset(self) -> None:
        self._lift_off()
        # The energy balance since the last reset (``seed_steps``): stage work, kinetic friction, viscous and
        # CSM dissipation, rubber springs released [J]; ``work - dissipated`` is the stored energy's change.
        self.balance = np.zeros(5)

    def _lift_off(self) -> None:
        """Forget the contact (node state, stability bound); the energy balance carries on."""
        self.p = np.zeros((0, 2))
        self.v = np.zeros((0, 2))
        self.stuck = np.zeros(0, dtype=bool)
        self.fresh = np.zeros(0, dtype=bool)
        self.anchor = np.zeros((0, 2))
        self.direction = np.zeros((0, 2))
        self.root_prev = np.zeros((0, 2))
        self._last_n = 0
        self._h_max = math.inf
        self._xy = (0.0, 0.0)
        self._psi = 0.0  # the last step's yaw: the frame the previous state was computed in

    @property
    def work(self) -> float:
        """The stage's work on the tangential motion since the last reset [J] (RK6 quadrature of its power)."""
        return float(self.balance[0])

    @property
    def dissipated(self) -> float:
        """Energy dissipated since the last reset [J]: friction, viscosity, CSM drift and rubber springs."""
        return float(np.sum(self.balance[1:]))

    def _stability(self, n: int) -> tuple[float, float, str]:
        """(CSM omega, largest stable h, the mode that sets it) for the first n contact nodes; cached per set."""
        if self._bound is not None and self._bound[0] == n:
            return self._bound[1], self._bound[2], self._bound[3]
        s = self.surface
        cfg = s.config
        mats = s.matrices(n)
        inv_m = 1.0 / mats.mass
        k_max = _row_abs_max(mats.stiffness, inv_m)
        c_max = _row_abs_max(mats.damping, inv_m)
        nodes = s.bundle.order[:n]
        c_max += float(np.max(s.friction.viscous * mats.area / mats.mass[0::2], initial=0.0))
        stiffness = f"youngs_modulus = {cfg.youngs_modulus:g} Pa, density = {cfg.density:g} kg/m^3"
        if self.rubber:
            # The contact spring at the stiffest it can be (largest limit over gamma_crit), bounded at the
            # deepest contact this set allows.
            depth = float(s.bundle.sorted_gap[min(n, s.bundle.size - 1)])
            f_s, _ = s.limits(s.normal_forces(nodes, depth), mats.area)
            k_max += float(np.max(f_s / s.friction.elastic_slip / mats.mass[0::2], initial=0.0))
            stiffness += f", the rubber contact springs (elastic_slip = {cfg.elastic_slip:g} m)"
        omega = self.omega_config if self.omega_config > 0.0 else math.sqrt(k_max)
        candidates: list[tuple[complex, str]] = [
            (
                complex(-omega, 0.0),
                f"the constraint stabilisation w = {omega:.4g} rad/s of the stuck nodes ({stiffness})",
            )
        ]
        disc = c_max * c_max - 4.0 * k_max
        if disc >= 0.0:
            z = complex(-(c_max + math.sqrt(disc)) / 2.0, 0.0)
            candidates.append((z, f"the viscous rate c/m of the lightest nodes (viscosity = {cfg.viscosity:g} Pa s)"))
        else:
            z = complex(-c_max / 2.0, math.sqrt(-disc) / 2.0)
            candidates.append((z, f"the stiffest oscillation sqrt(k/m) ({stiffness})"))
        k_rigid = float(np.max(mats.k_t / mats.mass[0::2], initial=0.0))
        candidates.append((complex(0.0, math.sqrt(k_rigid)), f"the undamped cantilever mode sqrt(k_t/m) ({stiffness})"))
        h_max, cause = min((stable_step(z), why) for z, why in candidates)
        self._bound = (n, omega, h_max, cause)
        return omega, h_max, cause

    def max_stable_dt(self) -> float | None:
        if self._last_n == 0:
            return None
        return self._h_max

    def step(self, stage: StageInput, dt: float) -> ContactState:
        dt = check_dt(dt)
        s = self.surface
        check_stage(stage, s.bundle)
        n = s.bundle.n_in_contact(stage.depth)
        if n == 0:
            self._lift_off()
            self._xy = (stage.x, stage.y)  # the base's speed at touch-down comes from where it was
            self._psi = stage.psi
            return no_contact_state()
        if stage.psi != 0.0 or self._psi != 0.0:
            return self._step_yawed(stage, dt, n)
        return self._step(stage, dt, n, 0.0)

    def _step_yawed(self, stage: StageInput, dt: float, n: int) -> ContactState:
        """A step in the frame co-rotating with the base's yaw (``membrane.yaw_frame``): the state, kept in the plate
        frame, turned in and back out. The membrane's rest lattice turns with the base, so its stored energy changes
        by 1/2 (u'^T K u' - u^T K u) with u' = R(-dpsi) u at the frame's turn: work of the base, added to ``work``."""
        inside, c, sn = yaw_frame(stage)
        n_old = self.p.shape[0]  # the last step's contact set, whose energy it reported
        frame_work = 0.0
        if n_old and stage.psi != self._psi:
            u = self.p - self.root_prev
            k = self.surface.matrices(n_old).stiffness
            now = turn(u, c, -sn).ravel()
            was = turn(u, math.cos(self._psi), -math.sin(self._psi)).ravel()
            frame_work = 0.5 * float(now @ (k @ now) - was @ (k @ was))
        touching = self.surface.bundle.order[:n]
        rim = float(np.max(np.hypot(self.surface.bundle.x[touching], self.surface.bundle.y[touching]), initial=0.0))
        xy = self._xy
        self._turn_state(c, -sn)
        self._xy = (c * xy[0] + sn * xy[1], c * xy[1] - sn * xy[0])  # the base's speed comes from its change
        try:
            state = self._step(inside, dt, n, rim * max(abs(stage.omega), abs(stage.psi - self._psi) / dt))
        except BaseException:
            self._xy = xy
            raise
        finally:  # the state back in the plate frame, whether the step ran or was refused
            self._turn_state(c, sn)
        self.balance[0] += frame_work
        self._xy = (stage.x, stage.y)
        self._psi = stage.psi
        return turn_state(state, c, sn)

    def _turn_state(self, c: float, sn: float) -> None:
        """Rotate the node state's vectors by the angle of cosine c and sine sn."""
        self.p, self.v = turn(self.p, c, sn), turn(self.v, c, sn)
        self.anchor, self.root_prev = turn(self.anchor, c, sn), turn(self.root_prev, c, sn)
        self.direction = turn(self.direction, c, sn)

    def _step(self, stage: StageInput, dt: float, n: int, rim_speed: float) -> ContactState:
        """One step of the first n nodes, ``stage`` without yaw; ``rim_speed``: the twist's speed of the outermost
        root [m/s], a base speed for the sliding friction's stability bound."""
        s = self.surface
        omega, h_struct, cause = self._stability(n)
        mats = s.matrices(n)
        nodes = s.bundle.order[:n]
        fn = s.normal_forces(nodes, stage.depth)
        f_static, f_kinetic = s.limits(fn, mats.area)
        # The base's speed, from the command or, if the caller gives positions only, from their change.
        base_speed = max(math.hypot(stage.vx, stage.vy), math.hypot(stage.x - self._xy[0], stage.y - self._xy[1]) / dt)
        if rim_speed != 0.0:
            base_speed += rim_speed
        v_floor = max(_V_FLOOR_FRACTION * base_speed, _V_FLOOR_MIN)
        # Lateral damping of the sliding nodes' friction. While the base moves any node may break free
        # within the step, so all count; a resting base only slides the nodes already sliding.
        m_node = mats.mass[0::2]
        sliding = np.arange(n) if base_speed > 0.0 else np.flatnonzero(~self.stuck[: min(n, self.stuck.shape[0])])
        gamma = float(np.max(f_kinetic[sliding] / (m_node[sliding] * v_floor), initial=0.0))
        h_friction = stable_step(complex(-gamma, 0.0))
        h_max = min(h_struct, h_friction)
        if h_friction < h_struct:
            worst = int(sliding[np.argmax(f_kinetic[sliding] / m_node[sliding])])
            cause = (
                f"the sliding friction's lateral damping f_k/(m v_floor) = {gamma:.4g} 1/s (f_k = "
                f"{f_kinetic[worst]:.3g} N on a node of m = {m_node[worst]:.3g} kg; v_floor = {v_floor:g} m/s, a tenth "
                f"of the base speed and at least {_V_FLOOR_MIN:g} m/s)"
            )
        self._h_max = h_max
        n_sub = 1
        if dt > h_max:
            n_sub = math.ceil(dt / (_SAFETY * h_max))
            if not self.substep:
                raise UnstableStepError(dt, h_max, cause=cause)
            if n_sub > self.max_substeps:
                raise too_many_substeps(dt, h_max, n_sub, self.max_substeps, cause)
        self._last_n = n
        root = s.roots(nodes, stage)
        n_old = self.p.shape[0]
        self.p = resize(self.p, n, root)
        self.anchor = resize(self.anchor, n, root)
        self.root_prev = resize(self.root_prev, n, root)
        self.v = resize(self.v, n, 0.0)
        self.direction = resize(self.direction, n, 0.0)
        stuck = np.ones(n, dtype=bool)
        fresh = np.zeros(n, dtype=bool)
        keep = min(n, n_old)
        stuck[:keep] = self.stuck[:keep]
        fresh[:keep] = self.fresh[:keep]
        visc = s.friction.viscous * mats.area
        k_c = f_static / s.friction.elastic_slip if self.rubber else np.zeros(n)
        rate = (root - self.root_prev) / dt
        friction = np.zeros((n, 2))
        k, c = mats.stiffness, mats.damping
        membrane = Membrane(k.indptr, k.indices, k.data, c.indptr, c.indices, c.data)
        node_data = Nodes(
            np.ascontiguousarray(m_node), f_static, f_kinetic, visc, k_c, np.ascontiguousarray(self.root_prev),
            np.ascontiguousarray(rate), omega, self.rubber, v_floor,
        )  # fmt: skip
        contact = Contact(stuck, fresh, self.anchor, self.direction)
        seed_steps(n_sub, dt / n_sub, _TABLEAU, membrane, node_data, self.p, self.v, contact, friction, self.balance)
        self.stuck = stuck
        self.fresh = fresh
        self.root_prev = root
        self._xy = (stage.x, stage.y)
        self.substeps = n_sub
        state = s.output(stage, self.p, root, fn, friction, stuck, mats.area)
        self._energies(state, mats, nodes, root, rate, fn, f_kinetic, k_c)
        # the moment of m a = f - (K u + C w) about the yaw axis
        push = (mats.stiffness @ (self.p - root).ravel() + mats.damping @ (self.v - rate).ravel()).reshape(-1, 2)
        arm = self.p - (stage.x, stage.y)
        spin = float(np.sum(arm[:, 0] * push[:, 1] - arm[:, 1] * push[:, 0]))
        state.inertial_torque = state.torque_z - spin
        return state

    def _energies(
        self,
        state: ContactState,
        mats: ContactMatrices,
        nodes: npt.NDArray[np.int64],
        root: FloatArray,
        rate: FloatArray,
        fn: FloatArray,
        f_kinetic: FloatArray,
        k_c: FloatArray,
    ) -> None:
        """Fill the stored energies and the inertial force of ``state`` from the end-of-step state.

        Elastic: normal springs 1/2 f_n^2 / k_n, cantilevers and membrane 1/2 u^T K u (u = p - r), and for
        rubber the contact springs: 1/2 k_c |p - anchor|^2 of a stuck node, 1/2 f_k^2 / k_c of a sliding one
        (the spring it re-sticks with carries the sliding force, so that energy is stored, not created).
        Kinetic: 1/2 m |v|^2. Inertial force: sum m a = sum f - sum (K u + C (v - r')) with the friction f
        reported, so ``inertial_force - force`` is exactly the base's push -sum (K u + C (v - r')).
        """
        u = (self.p - root).ravel()
        w = (self.v - rate).ravel()
        ku = mats.stiffness @ u
        kn = self.surface.bundle.k_normal[nodes]
        normal = 0.5 * float(np.sum(np.divide(fn * fn, kn, out=np.zeros_like(fn), where=kn > 0.0)))
        energy = normal + 0.5 * float(u @ ku)
        if self.rubber:
            stuck, slides = self.stuck & (k_c > 0.0), ~self.stuck & (k_c > 0.0)
            e = self.p[stuck] - self.anchor[stuck]
            energy += 0.5 * float(np.sum(k_c[stuck] * np.einsum("ij,ij->i", e, e)))
            energy += 0.5 * float(np.sum(f_kinetic[slides] ** 2 / k_c[slides]))
        f_base = (ku + mats.damping @ w).reshape(-1, 2).sum(axis=0)
        state.elastic_energy = energy
        state.kinetic_energy = 0.5 * float(mats.mass @ (self.v.ravel() ** 2))
        state.inertial_force = np.array([state.force[0] - f_base[0], state.force[1] - f_base[1], 0.0])
