"""The ``bundle`` tier: independent cantilevers, each a spring to its root with a friction slider.

Every contacting node carries its normal force k_n (d - g) and a tangential spring (the cantilever,
in series with the contact's elastic slip for rubber friction) from its root, which moves with the
stage, to an anchor on the plate. One step is an exact return mapping per node (trial force
k (anchor - root), projected onto the friction disc with the static-to-kinetic switch and the
implicit viscous part, ``friction.disc_scale``), so the tier is rate-independent without viscous
friction and stable at any dt. Nodes do not interact: this is the Jenkins-on-Winkler model whose
exact discrete and continuum solutions the tests check.

Stored elastic energy: the normal springs 1/2 k_n (d - g)^2 plus the tangential springs
1/2 |f|^2 / k_eff, where 1 / k_eff = 1 / k_t (the cantilever) + gamma_crit / f_lim (rubber's elastic
slip in series; zero for Coulomb friction, which sticks rigidly). With ``tissue_shear = densifying``
the cantilever's shear stiffness follows the tissue law's secant, k_t (1 - c/l0)^-q, so a squeezed
column is as much stiffer in shear as in compression (a node then slips after mu (E/G) c of travel, as
for the linear column); its spring energy is then taken at the step's stiffness.

Planar motion: the roots move rigidly with the stage, translation (x, y) and yaw psi about the plate normal
through the axis, root i at (x, y) + R(psi) r_i (``bundle_run``). Torsion and any combined slide and twist then
come out of each node's own return mapping: no lumped torsion law. The moment origin lies on the yaw axis, so
``moment[2]`` is the torque about it.

Friction: the Coulomb limits are computed in the return-mapping pass; the rubber and adhesive ones
(``friction.friction_limits``: K sigma^(2/3)-weighted, or tau A per node) in a pass before it. Adhesive
friction sticks rigidly, like Coulomb. Shear-induced area reduction (``shear_area_reduction`` beta): the
reported contact area is sum a_i max(0, 1 - beta (|u_i| / l0_i)^2), u_i the column's tangential
displacement, so for equal columns it falls as A0 - alpha F_t^2 (Sahli et al. 2018, cited by the thesis);
it changes no force (the friction limits keep the nodes' own areas) and not the stick ratio.

State lives only for the contacting nodes, in the bundle's gap order: the contact set at depth d is a
prefix of that order, so nodes enter and leave at its end. A node entering contact starts stuck at
its current position (zero tangential force); a node leaving forgets its anchor. Off the plate the
step returns ``no_contact_state()`` without touching any per-node array. Per-node outputs are in the
same gap order, so row j is the same cantilever for as long as it stays in contact. They are views
of the solver's buffers, valid until the next step (copy them to keep them).

The fingerpad (``shape = fingerpad``) takes a Python path around the same kernel (``fingerpad_path``: live
theta, torsional roll, bulk compliance): this solver is its ``OrientedKernel``, one working buffer filled from
an orientation's per-column values on a switch, each node's anchor and stick flag carried across by lattice
cell.

One numba kernel (``bundle_run``) advances K steps; ``step`` calls it with K = 1 and per-node
outputs, ``run`` with the whole batch and totals only, so the two paths give identical results.
The per-node data, state and outputs are rows of one packed buffer because numba's dispatch costs
about 0.2 us per argument. A step is two passes over the contact: the return mapping, then the sums
(a single pass keeps too many accumulators live and runs about twice as slowly).
"""

from __future__ import annotations

import dataclasses
import math
from typing import NamedTuple

import numpy as np
import numpy.typing as npt
from numba import njit

from fingertip_sim.model.cantilevers import Bundle
from fingertip_sim.model.config import FingertipConfig
from fingertip_sim.model.friction import (
    ADHESIVE,
    COULOMB,
    N_PARAMS,
    P_GAMMA,
    P_LAW,
    P_MU_K,
    P_MU_S,
    P_VISCOUS,
    RUBBER,
    FrictionParams,
    friction_limits,
    series_stiffness,
)
from fingertip_sim.model.state import (
    B_AREA,
    B_ENERGY,
    B_FORCE,
    B_MOMENT,
    B_NCONTACT,
    B_PHASE,
    B_STICK,
    BATCH_COLUMNS,
    BatchOutputs,
    BoolArray,
    ContactState,
    FloatArray,
    NodeArrays,
    Phase,
    StageInput,
    no_contact_state,
    pack_state,
)
from fingertip_sim.model.tiers import register
from fingertip_sim.model.tiers.fingerpad_path import FingerpadPath, Oriented, carried_rows
from fingertip_sim.model.tissue import column_force, energy_integral

# Rows of the packed per-node buffer: constants, the anchors (state), per-node outputs, rubber limits.
R_X, R_Y, R_GAP, R_AREA, R_KN, R_KT, R_INV_KT = range(7)
R_AX, R_AY = 7, 8
R_PX, R_PY, R_PZ, R_FN, R_FX, R_FY, R_UX, R_UY = range(9, 17)
R_LS, R_LK = 17, 18
R_L0 = 19  # natural length, for the tissue law f = k_n c / (1 - c / l0)^q (tissue.py)
R_IKT = 20  # this step's 1 / k_t of each cantilever when the shear column densifies with the tissue
R_XR, R_YR = 21, 22  # the roots' offsets from the axis rotated by this step's yaw psi (written only when psi != 0)
N_ROWS = 23
# Slots after the friction parameters in the kernel's parameter array.
C_NSTATE, C_BASE, C_SENSOR, C_Q, C_DT, C_WRITE, C_SHEAR, C_SHRINK = range(N_PARAMS, N_PARAMS + 8)
PHASES = tuple(Phase)


class Step(NamedTuple):
    """In: one step of the kernel: the contact prefix and the base's pose (``bundle_run``)."""

    k: int  # nodes in contact: the first k in gap order
    n_prev: int  # nodes n_prev..k-1 have just entered contact
    depth: float  # [m]
    sx: float  # [m] the stage's translation, carried rigidly by every root
    sy: float  # [m]
    origin_z: float  # [m] the moment origin's height above the plate (on the yaw axis)
    yawed: bool  # the roots' offsets from the axis are the rotated rows R_XR, R_YR, else R_X, R_Y


class Settings(NamedTuple):
    """Model: the kernel's constants for one ``bundle_run`` call, read once from ``params`` (P_*, C_* slots)."""

    dt: float  # [s]
    law: float  # friction.COULOMB, RUBBER or ADHESIVE
    rubber: bool  # friction_law = rubber
    gamma: float  # rubber: the elastic slip gamma_crit
    tissue_exponent: float  # q of the tissue law; 0: the linear column
    densify: bool  # the shear column stiffens with the tissue's secant (tissue_shear = densifying, q != 0)
    shear_area_reduction: float  # beta of the reported contact area (0: the nodes' own areas)
    write_nodes: bool  # the per-node outputs into ``buf`` (the step path), else only the totals (the batch path)


@njit(cache=True, nogil=True, error_model="numpy")  # IEEE division: no zero check in the loop
def _bundle_step(
    # In:
    step: Step,
    # Model:
    settings: Settings,
    params: FloatArray,
    # Data in/out:
    buf: FloatArray,
    stuck: BoolArray,
    # Data out:
    row: FloatArray,
) -> None:
    """One step of the first ``step.k`` nodes (gap order): the return mapping, then ``_sums``; ``params`` for
    the friction law's parameters."""
    k, n_prev, depth, sx, sy, _, yawed = step
    dt, law, rubber, gamma, q, densify, _, _ = settings
    x = buf[R_XR] if yawed else buf[R_X]
    y = buf[R_YR] if yawed else buf[R_Y]
    gap = buf[R_GAP]
    area = buf[R_AREA]
    kn = buf[R_KN]
    kt = buf[R_KT]
    ax = buf[R_AX]
    ay = buf[R_AY]
    fn = buf[R_FN]
    fxr = buf[R_FX]
    fyr = buf[R_FY]
    ls = buf[R_LS]
    lk = buf[R_LK]
    for i in range(n_prev, k):
        ax[i] = x[i] + sx
        ay[i] = y[i] + sy
        stuck[i] = True
    viscous = params[P_VISCOUS] / dt
    tabled = law == RUBBER or law == ADHESIVE  # limits from friction_limits (they need the contact's totals)
    mu_s = params[P_MU_S]
    mu_k = params[P_MU_K]
    l0 = buf[R_L0]
    ikt = buf[R_IKT]
    if tabled:  # the rubber limits need the contact's totals first; the adhesive ones the node areas
        for i in range(k):
            fn[i] = kn[i] * (depth - gap[i]) if q == 0.0 else column_force(depth - gap[i], kn[i], l0[i], q)
        friction_limits(params, fn[:k], area[:k], ls[:k], lk[:k])
    # pass 1: the return mapping of every node
    if law == COULOMB and q == 0.0 and viscous == 0.0:
        # The default law (linear Coulomb, no viscous part) on its own: about 20 % faster than the
        # general loop below, whose formulas give the same numbers with damping = 0.
        for i in range(k):
            rx = x[i] + sx
            ry = y[i] + sy
            f_n = kn[i] * (depth - gap[i])
            lim_k = mu_k * f_n
            keff = kt[i]
            ox = ax[i] - rx
            oy = ay[i] - ry
            m = keff * math.sqrt(ox * ox + oy * oy)
            st = m <= (mu_s * f_n if stuck[i] else lim_k)
            scale = 1.0 if st else (keff * lim_k) / (keff * m)
            ax[i] = ax[i] if st else rx + ox * scale
            ay[i] = ay[i] if st else ry + oy * scale
            stuck[i] = st
            fn[i] = f_n
            fxr[i] = keff * ox * scale
            fyr[i] = keff * oy * scale
    else:
        for i in range(k):
            rx = x[i] + sx
            ry = y[i] + sy
            if not tabled:  # coulomb, fused into this pass (same formulas as friction.friction_limits)
                fn[i] = kn[i] * (depth - gap[i]) if q == 0.0 else column_force(depth - gap[i], kn[i], l0[i], q)
            f_n = fn[i]
            # the shear column stiffens with the tissue's secant, f_n / (k_n c) = (1 - c / l0)^-q
            k_col = kt[i]
            if densify:
                k_col *= f_n / (kn[i] * (depth - gap[i]))
                ikt[i] = 1.0 / k_col
            if tabled:
                lim_s = ls[i]
                lim_k = lk[i]
                keff = series_stiffness(k_col, lim_s, gamma) if rubber else k_col  # adhesive: rigid stick
            else:
                lim_s = mu_s * f_n
                lim_k = mu_k * f_n
                keff = k_col
            ox = ax[i] - rx
            oy = ay[i] - ry
            # friction.disc_scale written without branches (about twice as fast in this loop): the trial
            # force keff * offset has the magnitude keff * |offset| (keff >= 0)
            m = keff * math.sqrt(ox * ox + oy * oy)
            st = m <= (lim_s if stuck[i] else lim_k)
            damping = viscous * area[i]
            scale = 1.0 if st else (damping * m + keff * lim_k) / ((keff + damping) * m)
            ax[i] = ax[i] if st else rx + ox * scale
            ay[i] = ay[i] if st else ry + oy * scale
            stuck[i] = st
            fn[i] = f_n
            fxr[i] = keff * ox * scale
            fyr[i] = keff * oy * scale
    # pass 2: outputs and sums
    _sums(step, settings, buf, stuck, row)


@njit(cache=True, nogil=True, fastmath={"reassoc"})
def _sums(
    # In:
    step: Step,
    # Model:
    settings: Settings,
    # Data in/out (the per-node output rows):
    buf: FloatArray,
    stuck: BoolArray,
    # Data out:
    row: FloatArray,
) -> None:
    """Per-node outputs and the contact's totals from the forces of pass 1 (reassociated: vectorised sums).

    The reported contact area is the shear-reduced one, sum a_i max(0, 1 - shrink (|u_i| / l0_i)^2); the
    stick ratio stays the share of the nodes' own areas that stick. Positions and moments use the roots'
    offsets rotated by the yaw when ``yawed`` (the moment origin is on the yaw axis). The per-node outputs are
    written only on the step path (``settings.write_nodes``).
    """
    k, _, depth, sx, sy, origin_z, yawed = step
    _, _, rubber, gamma, q, densify, shrink, write_nodes = settings
    x = buf[R_XR] if yawed else buf[R_X]
    y = buf[R_YR] if yawed else buf[R_Y]
    gap = buf[R_GAP]
    area = buf[R_AREA]
    inv_kt = buf[R_IKT] if densify else buf[R_INV_KT]
    fn = buf[R_FN]
    fxr = buf[R_FX]
    fyr = buf[R_FY]
    ls = buf[R_LS]
    if write_nodes:
        px = buf[R_PX]
        py = buf[R_PY]
        uxr = buf[R_UX]
        uyr = buf[R_UY]
        for i in range(k):
            ux = fxr[i] * inv_kt[i]
            uy = fyr[i] * inv_kt[i]
            px[i] = x[i] + sx + ux  # buf[R_PZ] stays 0: the free ends lie on the plate
            py[i] = y[i] + sy + uy
            uxr[i] = ux
            uyr[i] = uy
    f_x = f_y = f_z = m_x = m_y = m_z = 0.0
    stick_area = contact_area = energy = slip_energy = 0.0
    n_stick = 0
    for i in range(k):
        f_n = fn[i]
        fx = fxr[i]
        fy = fyr[i]
        ux = fx * inv_kt[i]
        uy = fy * inv_kt[i]
        # twice the stored energy (halved below): f c for the linear column, 2 int f dc for the tissue law, whose
        # power (1 - eps)^-q is the force's f_n / (k_n c) (c > 0 in the contact prefix)
        c_n = depth - gap[i]
        if q == 0.0:
            w_n = f_n * c_n
        else:
            kn_i = buf[R_KN, i]
            l0_i = buf[R_L0, i]
            w_n = 2.0 * kn_i * l0_i * l0_i * energy_integral(c_n / l0_i, f_n / (kn_i * c_n), q)
        energy += w_n + fx * ux + fy * uy
        contact_area += area[i]
        st = stuck[i]
        stick_area += area[i] if st else 0.0
        n_stick += 1 if st else 0
        f_x += fx
        f_y += fy
        f_z += f_n
        # (p - o) x f with p = (x + sx + ux, y + sy + uy, 0) and o = (sx, sy, origin_z); u is parallel to f
        m_x += (y[i] + uy) * f_n
        m_y += (x[i] + ux) * f_n
        m_z += x[i] * fy - y[i] * fx
    if rubber:  # the elastic slip's compliance gamma / f_lim, in series with the cantilever
        for i in range(k):
            if ls[i] > 0.0:
                slip_energy += (fxr[i] * fxr[i] + fyr[i] * fyr[i]) / ls[i]
    row[B_FORCE] = f_x
    row[B_FORCE + 1] = f_y
    row[B_FORCE + 2] = f_z
    row[B_MOMENT] = m_x + origin_z * f_y
    row[B_MOMENT + 1] = -(origin_z * f_x + m_y)
    row[B_MOMENT + 2] = m_z
    row[B_STICK] = stick_area / contact_area
    # its own kernel: inlined here, even unexecuted, its loop slows the default's sums by ~20 %
    row[B_AREA] = _sheared_area(k, buf, inv_kt, shrink) if shrink != 0.0 else contact_area
    if n_stick == k:
        row[B_PHASE] = 1.0  # Phase.STICK
    elif n_stick == 0:
        row[B_PHASE] = 3.0  # Phase.GROSS_SLIP
    else:
        row[B_PHASE] = 2.0  # Phase.PARTIAL_SLIP
    row[B_NCONTACT] = k
    row[B_ENERGY] = 0.5 * (energy + gamma * slip_energy)


@njit(cache=True, nogil=True)
def _sheared_area(k: int, buf: FloatArray, inv_kt: FloatArray, shrink: float) -> float:
    """sum a_i max(0, 1 - shrink (|u_i| / l0_i)^2) over the first k nodes: the shear-reduced contact area."""
    area = buf[R_AREA]
    l0 = buf[R_L0]
    total = 0.0
    for i in range(k):
        ux = buf[R_FX, i] * inv_kt[i]
        uy = buf[R_FY, i] * inv_kt[i]
        total += area[i] * max(0.0, 1.0 - shrink * (ux * ux + uy * uy) / (l0[i] * l0[i]))
    return total


@njit(cache=True, nogil=True)
def bundle_run(stages: FloatArray, buf: FloatArray, stuck: BoolArray, params: FloatArray, out: FloatArray) -> None:
    """Advance ``stages.shape[0]`` steps; row j of ``out`` (``state.BATCH_COLUMNS``) is the state after step j.

    ``buf`` (N_ROWS, N): the packed nodes in gap order; ``stuck`` (N,) their stick flags; ``params``:
    the friction parameters, then the contact size of the last step, the base height, the sensor
    height, the tissue exponent, dt, and whether to write the per-node outputs into ``buf`` (the
    step path) or only the totals (the batch path). ``stages`` (K, 8): a yaw psi != 0 (column 6) carries
    every root rigidly to (x, y) + R(psi) r_i; the rate omega is not needed (the tier is rate-independent:
    the viscous friction takes its slip rate from the return mapping's offset over dt).
    """
    gap = buf[R_GAP]
    n_state = int(params[C_NSTATE])
    base_height = params[C_BASE]
    sensor = params[C_SENSOR]
    q = params[C_Q]
    law = params[P_LAW]
    settings = Settings(params[C_DT], law, law == RUBBER, params[P_GAMMA], q, q != 0.0 and params[C_SHEAR] != 0.0,
                        params[C_SHRINK], params[C_WRITE] != 0.0)
    for j in range(stages.shape[0]):
        depth = stages[j, 0]
        k = np.searchsorted(gap, depth)  # contact is gap < depth: a prefix of the gap order
        row = out[j]
        if k == 0:
            n_state = 0
            row[:] = 0.0
            row[B_STICK] = 1.0
            continue
        n_prev = min(n_state, k)
        psi = stages[j, 6]
        yawed = psi != 0.0
        if yawed:  # rotate only the contact prefix: the rows beyond it are written when they enter
            c = math.cos(psi)
            s = math.sin(psi)
            for i in range(k):
                buf[R_XR, i] = c * buf[R_X, i] - s * buf[R_Y, i]
                buf[R_YR, i] = s * buf[R_X, i] + c * buf[R_Y, i]
        step = Step(k, n_prev, depth, stages[j, 1], stages[j, 2], base_height - depth + sensor, yawed)
        _bundle_step(step, settings, params, buf, stuck, row)
        n_state = k
    params[C_NSTATE] = n_state


@register("bundle")
class BundleSolver:
    """Independent Jenkins cantilevers with an exact per-node return mapping (unconditionally stable)."""

    def __init__(self, config: FingertipConfig, bundle: Bundle) -> None:
        self.config = config
        self._bundle = bundle
        self._buf = packed_nodes(bundle)
        self._stuck = np.ones(bundle.size, dtype=np.bool_)
        self._params = np.concatenate(
            [
                FrictionParams.from_config(config).as_array(),
                [0.0, bundle.shape.base_height, config.sensor_height, config.tissue_exponent, 0.0, 0.0,
                 1.0 if config.tissue_shear == "densifying" else 0.0, config.shear_area_reduction],
            ]
        )
        self._stage1 = np.zeros((1, 8))
        self._stage_row = self._stage1[0]
        self._out1 = np.zeros((1, len(BATCH_COLUMNS)))
        self._out_row = self._out1[0]
        self._views: tuple[int, NodeArrays] | None = None
        self._block = np.zeros(0)  # fingerpad: the kernel buffer of every orientation, views of its front
        self._pad = FingerpadPath(config, bundle, self) if bundle.shape.name == "fingerpad" else None
        if self._pad is None:  # the default shapes skip the fingerpad test on the hot path
            self.step = self.kernel_step  # type: ignore[method-assign]

    def reset(self) -> None:
        self._params[C_NSTATE] = 0.0
        if self._pad is not None:
            self._pad.reset()

    @property
    def bundle(self) -> Bundle:
        """The cantilevers the kernel steps: for the fingerpad, those of its current orientation."""
        return self._bundle if self._pad is None else self._pad.bundle()

    @property
    def orientation_rebuilds(self) -> int | None:
        """Fingerpad: the orientations built so far (bundle cache misses); None for the other shapes."""
        return None if self._pad is None else self._pad.rebuilds

    def max_stage_depth(self) -> float:
        """Deepest admissible stage depth [m]: the shape's, plus the bulk yield for a compliant fingerpad."""
        if self._pad is not None:
            return self._pad.max_stage_depth()
        return self._bundle.shape.max_depth

    def max_stable_dt(self) -> float | None:
        return None

    def step(self, stage: StageInput, dt: float) -> ContactState:
        if self._pad is not None:
            return self._pad.step(stage, dt)
        return self.kernel_step(stage, dt)

    def start(self, first: Oriented) -> None:
        """Fingerpad: one working block for every orientation's buffer, the first orientation's filled in."""
        self._block = np.zeros(N_ROWS * first.row_of.size)  # row_of spans the lattice: any orientation fits
        self._buf = self._working(first)

    def _working(self, o: Oriented) -> FloatArray:
        """The kernel buffer of orientation ``o``: the front of the working block, o's constant rows filled in."""
        s = o.nodes
        buf = self._block[: N_ROWS * s.size].reshape(N_ROWS, s.size)
        _fill_constants(buf, s.cells, s.col, s.gap, s.xs, s.y_of_cell, s.k_normal_col, s.k_tangential_col,
                        s.length_col, s.tile)
        return buf

    def switch(self, new: Oriented, old: Oriented, touching: int, sx: float, sy: float) -> None:
        """State of the new contact prefix: the anchors and stick flags carried by lattice cell, fresh (stuck at
        the root) otherwise."""
        n_old = int(self._params[C_NSTATE])
        # the old state out of the working block first: the new orientation's view of it has another row length
        old_ax = self._buf[R_AX, :n_old].copy()
        old_ay = self._buf[R_AY, :n_old].copy()
        old_stuck = self._stuck[:n_old]
        b = self._working(new)
        b[R_AX, :touching] = b[R_X, :touching] + sx
        b[R_AY, :touching] = b[R_Y, :touching] + sy
        stuck = np.ones(new.size, dtype=np.bool_)
        if n_old:
            kept, rows = carried_rows(new, old, n_old, touching)
            b[R_AX, rows] = old_ax[kept]
            b[R_AY, rows] = old_ay[kept]
            stuck[rows] = old_stuck[kept]
        self._buf = b
        self._stuck = stuck
        self._views = None
        self._params[C_NSTATE] = float(touching)

    def kernel_step(self, stage: StageInput, dt: float) -> ContactState:
        """One kernel step with ``stage.depth`` as the pad's own depth (no theta, roll or bulk handling)."""
        s = self._stage_row
        s[0] = stage.depth
        s[1] = stage.x
        s[2] = stage.y
        s[6] = stage.psi
        out = self._out1
        params = self._params
        params[C_DT] = dt
        params[C_WRITE] = 1.0
        bundle_run(self._stage1, self._buf, self._stuck, params, out)
        row = self._out_row
        v = row.tolist()  # one conversion to Python floats instead of one per field
        k = int(v[B_NCONTACT])
        if k == 0:
            return no_contact_state()
        return ContactState(  # positional: cheaper than keywords on this path
            row[B_FORCE : B_FORCE + 3].copy(),  # cheaper than np.array of the list's slice
            row[B_MOMENT : B_MOMENT + 3].copy(),
            v[B_AREA],
            v[B_STICK],
            PHASES[int(v[B_PHASE])],
            k,
            self._node_views(k),
            v[B_ENERGY],
        )

    def run(self, stages: FloatArray, dt: float) -> BatchOutputs:
        out = np.empty((stages.shape[0], len(BATCH_COLUMNS)))
        if self._pad is not None:  # theta, roll and bulk compliance between steps: the stepping path
            for k, r in enumerate(stages.tolist()):
                pack_state(self._pad.step(StageInput(*r), dt), out[k])
            return BatchOutputs.from_columns(out)
        params = self._params
        params[C_DT] = dt
        params[C_WRITE] = 0.0
        bundle_run(stages, self._buf, self._stuck, params, out)
        return BatchOutputs.from_columns(out)

    def _node_views(self, k: int) -> NodeArrays:
        # The same k gives the same views of the same buffers: build them once per contact size.
        if self._views is None or self._views[0] != k:
            b = self._buf
            self._views = (
                k,
                NodeArrays(
                    position=b[R_PX : R_PZ + 1, :k].T,
                    normal_force=b[R_FN, :k],
                    friction_force=b[R_FX : R_FY + 1, :k].T,
                    displacement=b[R_UX : R_UY + 1, :k].T,
                    stick=self._stuck[:k],
                    area=b[R_AREA, :k],
                ),
            )
            # they show the solver's state and buffers: read-only to callers
            for f in dataclasses.fields(NodeArrays):
                getattr(self._views[1], f.name).flags.writeable = False
        return self._views[1]


def packed_nodes(bundle: Bundle) -> FloatArray:
    """The (N_ROWS, N) kernel buffer of ``bundle``: its constant rows in gap order, state rows zero."""
    o = bundle.order
    kt = bundle.k_tangential[o]
    buf = np.zeros((N_ROWS, bundle.size))
    for r, values in ((R_X, bundle.x[o]), (R_Y, bundle.y[o]), (R_GAP, bundle.gap[o]), (R_AREA, bundle.area[o]),
                      (R_KN, bundle.k_normal[o]), (R_KT, kt), (R_INV_KT, 1.0 / kt), (R_L0, bundle.length[o])):
        buf[r] = values
    return buf


@njit(cache=True, nogil=True)
def _fill_constants(buf: FloatArray, cells: npt.NDArray[np.int32], col: npt.NDArray[np.int32], gap: FloatArray,
                    xs: FloatArray, y_of_cell: FloatArray, kn_col: FloatArray, kt_col: FloatArray,
                    l0_col: FloatArray, tile: float) -> None:
    """The constant rows of a fingerpad orientation's kernel buffer (``packed_nodes``'), from its per-column values."""
    for i in range(gap.shape[0]):
        c = col[i]
        buf[R_X, i] = xs[c]
        buf[R_Y, i] = y_of_cell[cells[i]]
        buf[R_GAP, i] = gap[i]
        buf[R_AREA, i] = tile
        buf[R_KN, i] = kn_col[c]
        buf[R_KT, i] = kt_col[c]
        buf[R_INV_KT, i] = 1.0 / kt_col[c]
        buf[R_L0, i] = l0_col[c]
