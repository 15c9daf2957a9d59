"""``SurfaceSolver``: the surface tier's buffers and contact sets, its two solves and the fingerpad's orientations."""

from __future__ import annotations

import collections
import dataclasses
import math

import numpy as np

from fingertip_sim.model.cantilevers import Bundle
from fingertip_sim.model.config import FingertipConfig
from fingertip_sim.model.friction import RUBBER
from fingertip_sim.model.membrane import ContactSurface, PrefixMembrane, check_dt, check_finite, check_stage
from fingertip_sim.model.params import ConfigError
from fingertip_sim.model.state import (
    B_AREA,
    B_ENERGY,
    B_PHASE,
    B_STICK,
    BATCH_COLUMNS,
    BatchOutputs,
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
from fingertip_sim.model.tiers.surface.active_set import ActiveSetReference, System
from fingertip_sim.model.tiers.surface.assembly import (
    FingerpadMesh,
    MembraneBlocks,
    build_system,
    check_width,
    off_diagonal_scale,
)
from fingertip_sim.model.tiers.surface.coarse import CoarseLevels, clear_coarse_cache
from fingertip_sim.model.tiers.surface.kernel import advance
from fingertip_sim.model.tiers.surface.layout import (
    CARRY,
    N_AREA,
    N_GAP,
    N_KT,
    N_L0,
    N_X,
    N_Y,
    O_DISP,
    O_FN,
    O_FRICTION,
    O_POS,
    S_ANCHOR,
    S_P,
    S_ROOT,
    S_ROWS,
    S_RPREV,
    SOLVER_STATS,
    T_FORCE,
    T_INERTIA,
    T_KINETIC,
    T_MOMENT,
    T_SPIN,
    W_GX,
    W_ROWS,
    W_TANGENT,
    WIDTH,
    ContactSystem,
    Data,
    Levels,
    Settings,
)
from fingertip_sim.model.tiers.surface.nonsmooth_gs import ANDERSON

_PHASES = tuple(Phase(k) for k in range(4))  # by value


@register("surface")
class SurfaceSolver(ActiveSetReference):
    """Implicit (backward Euler) surface model with a per-node friction complementarity solve."""

    def __init__(self, config: FingertipConfig, bundle: Bundle) -> None:
        # Alternating diagonals: every interior node's block of A is isotropic, so a sliding node's update is
        # closed-form (no Newton), and the membrane is as stiff along x as along y.
        self.surface = ContactSurface(config, bundle, alternating=True)
        self.rubber = self.surface.friction.law == RUBBER
        self._system: collections.OrderedDict[tuple[int, float], System] = collections.OrderedDict()
        self._factors: collections.OrderedDict[tuple[int, float, bytes], object] = collections.OrderedDict()
        self.factorisations = 0  # sparse LU factorisations so far (diagnostics, benchmarks)
        self._ref_iterations = 0
        self.reference = config.surface_solver == "active_set"
        self.tolerance = config.surface_tolerance
        self.max_sweeps = config.surface_max_sweeps
        # Fast path: node data, state and outputs in the bundle's gap order, for every cantilever, so a contact
        # set is a prefix and a step allocates nothing per node. The fingerpad: in its current orientation's gap
        # order, for every cell of its lattice (``FingerpadMesh``; installed by ``start``).
        if bundle.shape.name == "fingerpad" and self.reference:
            raise ConfigError("surface_solver = 'active_set' does not implement shape = 'fingerpad' (its "
                              "orientations): use surface_solver = 'gauss_seidel'")
        pad_mesh = FingerpadMesh(config, self.surface.lame) if bundle.shape.name == "fingerpad" else None
        b = bundle
        o = b.order
        size = pad_mesh.size if pad_mesh is not None else b.size
        self._size = size
        self._nodes = np.ascontiguousarray(
            np.stack([b.x[o], b.y[o], b.gap[o], b.area[o], b.k_normal[o], b.k_tangential[o], self.surface.node_mass[o],
                      b.length[o]])
        )
        lame = self.surface.lame
        # p, v, v_old, anchor, root_prev, root, e0, friction, root step, the last sweep's A_off v and residual
        self._state = np.zeros((S_ROWS, size, 2))
        self._stuck = np.ones(size, dtype=np.bool_)
        self._work = np.zeros((W_ROWS, size))
        self._b = np.zeros(2 * size)
        self._ku = np.zeros(2 * size)  # K (p - r) after the last step, updated (recomputed every 1024 steps)
        self._hist = np.empty(2 * (ANDERSON + 1) * 2 * size)  # Anderson history (residuals, iterates)
        self._out = np.zeros((size, 8))
        self._totals = np.zeros(14)
        self._damped = lame[2] != 0.0 or lame[3] != 0.0
        self._origin_z = bundle.shape.base_height + config.sensor_height
        self.tissue_exponent = config.tissue_exponent
        self._carry = np.zeros(1, dtype=CARRY)  # the kernel's scalars between calls (``advance``)
        self._stats = np.zeros(1, dtype=SOLVER_STATS)
        self._row = np.zeros((1, 8))  # step(): the stage as a one-row batch
        self._batch_row = np.zeros((1, len(BATCH_COLUMNS)))
        self._no_contact = np.zeros(len(BATCH_COLUMNS))
        pack_state(no_contact_state(), self._no_contact)
        self._views: tuple[int, NodeArrays] | None = None
        # The fast path meshes the whole bundle here, not at first contact: a one-time cost that would otherwise
        # land in one step of a real-time loop.
        self._membrane: PrefixMembrane | None = None
        self._levels: CoarseLevels | None = None
        if not self.reference and pad_mesh is None:
            self._membrane = PrefixMembrane(self.surface.mesh, bundle.order, lame)
            self._levels = CoarseLevels(bundle.lattice_index()[o], self._membrane.ptr, self._membrane.idx)
        if self._membrane is not None:
            check_width(self._membrane)
        self._coarse = not self.rubber and (self._levels is not None or pad_mesh is not None)
        self._coarse_buffers()
        # The system of the current contact set and dt (``build_system``): A, K, C off-diagonal blocks in
        # fixed-width rows of the first n nodes, their diagonal blocks, and A's (+ dt c I) eigen-decomposition.
        self._sys_key: tuple[int, float] | None = None
        self._ncol = np.zeros((size, WIDTH), dtype=np.uint32)
        self._ofd = np.zeros((3, size, WIDTH, 4))
        self._dg = np.zeros((3, size, 4))
        self._eig = np.zeros((size, 6))  # per node: e, d1, d2 of A's block (+ dt c I), 1 / d1, isotropic
        self._kargs: tuple[Settings, ContactSystem, Data, Levels] | None = None  # ``advance``'s records
        self._shrink = config.shear_area_reduction
        # tissue_shear = densifying: each cantilever's k_t follows the normal law's secant, k_t0 (1 - c/l0)^-q, as in
        # the bundle tier; k_t is on A's diagonal, so a new depth rebuilds the system (``_densify_shear``)
        self._densify = config.tissue_shear == "densifying" and config.tissue_exponent > 0.0
        if self._densify and self.reference:
            raise ConfigError("surface_solver = 'active_set' does not implement tissue_shear = 'densifying' (its "
                              "factorisations are per contact set): use surface_solver = 'gauss_seidel'")
        self._kt0 = self._nodes[N_KT].copy()
        self._kt_depth = math.nan  # the depth the k_t row was densified for
        self._pad: FingerpadPath | None = None
        if pad_mesh is not None:
            self._pad_mesh = pad_mesh
            self._pad = FingerpadPath(config, bundle, self)
        self.reset()

    def _coarse_buffers(self) -> None:
        """The coarse correction's buffers (``coarse_correct``): every level's Galerkin blocks of A for the nodes
        that were free at the last correction (``_cfree``), off-diagonal in hv, diagonal in the second half of hd
        (its first half: those plus the friction's Hessian)."""
        lv = self._levels
        blocks = lv.blocks if lv else 0
        total = lv.total if lv else 0
        self._cmap = np.zeros((2, self._size, WIDTH), dtype=np.int64)
        self._nact = np.zeros((lv.levels if lv else 0) + 1, dtype=np.int64)
        self._hv = np.zeros((blocks, 4))
        self._hd = np.zeros((2 * total, 4))
        self._hr = np.zeros((total, 2))
        self._hx = np.zeros((total, 2))
        self._cfree = np.zeros(self._size, dtype=np.bool_)

    @property
    def iterations(self) -> int:
        """Active-set iterations or Gauss-Seidel sweeps of the last step (diagnostics, benchmarks)."""
        return self._ref_iterations if self.reference else int(self._stats["iterations"][0])

    @iterations.setter
    def iterations(self, value: int) -> None:
        self._ref_iterations = value

    @property
    def sweeps_total(self) -> int:
        """Gauss-Seidel sweeps over all steps."""
        return int(self._stats["sweeps_total"][0])

    @property
    def coarse_total(self) -> int:
        """Coarse corrections of the Gauss-Seidel solve over all steps (diagnostics, benchmarks)."""
        return int(self._stats["coarse_total"][0])

    @property
    def capped_steps(self) -> int:
        """Steps whose Gauss-Seidel stopped at surface_max_sweeps, not at the tolerance."""
        return int(self._stats["capped_steps"][0])

    @property
    def bundle(self) -> Bundle:
        """The cantilevers the kernel steps: for the fingerpad, those of its current orientation."""
        return self.surface.bundle if self._pad is None else self._pad.bundle()

    @property
    def orientation_rebuilds(self) -> int | None:
        """Fingerpad: the orientations built so far (``FingerpadPath``); None for the other shapes."""
        return None if self._pad is None else self._pad.rebuilds

    def max_stage_depth(self) -> float:
        """Deepest admissible stage depth [m]: the shape's, or the fingerpad path's (bulk yield included)."""
        return self.surface.bundle.shape.max_depth if self._pad is None else self._pad.max_stage_depth()

    # The fingerpad's OrientedKernel (fingerpad_path): one mesh of the whole lattice, a membrane, coarse levels
    # and packed node rows per orientation (cached), the state carried by lattice cell.
    def start(self, first: Oriented) -> None:
        self._install(first)

    def _install(self, o: Oriented) -> None:
        nodes, membrane, levels = self._pad_mesh.orientation(o)
        self._nodes = nodes.copy()  # the cached rows stay as built: k_t may be densified here
        self._kt0 = nodes[N_KT].copy()
        self._kt_depth = math.nan
        self._membrane = membrane
        self._levels = levels
        check_width(membrane)
        self._coarse_buffers()
        self._sys_key = None
        self._views = None
        # the next step recomputes K (p - r), the normal forces and the limits: other nodes, other rows
        self._carry["theta"] = math.nan
        self._carry["depth"] = math.nan

    def switch(self, new: Oriented, old: Oriented, touching: int, sx: float, sy: float) -> None:
        n_old = int(self._carry["n_state"][0])
        st = self._state
        kept, rows = carried_rows(new, old, n_old, touching)
        carried = st[:, :n_old][:, kept].copy()
        stuck = self._stuck[:n_old][kept].copy()
        self._install(new)
        fresh = np.ones(touching, dtype=np.bool_)
        fresh[rows] = False
        at = np.flatnonzero(fresh)
        st[:, at] = 0.0  # at rest, unstrained, no friction, no spring to an anchor
        for r in (S_P, S_ANCHOR, S_RPREV, S_ROOT):
            st[r, at, 0] = self._nodes[N_X, at] + sx
            st[r, at, 1] = self._nodes[N_Y, at] + sy
        self._stuck[at] = True
        st[:, rows] = carried
        self._stuck[rows] = stuck
        self._carry["n_state"] = touching

    def kernel_step(self, stage: StageInput, dt: float) -> ContactState:
        """One step at the pad depth ``stage.depth`` of the current orientation (its theta is in the gaps: the base
        is not turned in the plane)."""
        n = int(np.searchsorted(self._nodes[N_GAP], stage.depth))  # contact is gap < depth
        if n == 0:
            self._carry["n_state"] = 0
            return no_contact_state()
        self._densify_shear(n, stage.depth)
        state = self._step_fast(StageInput(stage.depth, stage.x, stage.y, stage.vx, stage.vy, 0.0), dt, n)
        return self._shear_reduced(state, self._nodes[N_L0, :n])

    def _densify_shear(self, n: int, depth: float) -> None:
        """tissue_shear = densifying: the first n nodes' k_t at this depth, and a new system if it changed."""
        if not self._densify or depth == self._kt_depth:
            return
        nodes = self._nodes
        c = depth - nodes[N_GAP, :n]
        nodes[N_KT, :n] = self._kt0[:n] * (1.0 - c / nodes[N_L0, :n]) ** -self.tissue_exponent
        self._kt_depth = depth
        self._sys_key = None  # A's diagonal blocks hold dt^2 k_t
        self._carry["theta"] = math.nan  # K (p - r) holds k_t (p - r): recomputed, not carried

    def _shear_reduced(self, state: ContactState, l0: FloatArray) -> ContactState:
        """``state`` with the apparent contact area sum a max(0, 1 - beta (|u| / l0)^2) (``shear_area_reduction``,
        as the bundle tier's; the forces and the stick ratio keep the nodes' own areas)."""
        if self._shrink == 0.0 or state.nodes is None:
            return state
        u = state.nodes.displacement
        ratio = (u[:, 0] ** 2 + u[:, 1] ** 2) / (l0 * l0)
        state.contact_area = float(np.dot(state.nodes.area, np.maximum(0.0, 1.0 - self._shrink * ratio)))
        return state

    def reset(self) -> None:
        if self._pad is not None:
            self._pad.reset()
        self.p = np.zeros((0, 2))  # free ends in the plate plane
        self.v = np.zeros((0, 2))
        self.stuck = np.zeros(0, dtype=bool)
        self.anchor = np.zeros((0, 2))  # rubber: where the elastic contact spring is fixed on the plate
        self.root_prev = np.zeros((0, 2))
        self.level = np.zeros(0, dtype=np.int8)
        self.angle = np.zeros(0, dtype=np.int8)
        self._carry["n_state"] = 0

    def max_stable_dt(self) -> float | None:
        return None

    def step(self, stage: StageInput, dt: float) -> ContactState:
        if type(dt) is not float or not 0.0 < dt < math.inf:
            dt = check_dt(dt)
        if self._pad is not None:  # its depth limit is the path's (fully compressed columns), not the base plane
            check_finite(stage)
            return self._pad.step(stage, dt)
        s = self.surface
        depth = stage.depth
        try:
            ok = math.isfinite(depth + stage.x + stage.y + stage.vx + stage.vy + stage.theta)
        except TypeError:
            ok = False
        if not ok or depth >= s.bundle.shape.base_height:
            check_stage(stage, s.bundle)
        n = s.bundle.n_in_contact(depth)
        if n == 0:
            self.reset()
            return no_contact_state()
        if self.reference:
            return self._shear_reduced(self._step_reference(stage, dt, n), s.bundle.length[s.bundle.order[:n]])
        self._densify_shear(n, depth)
        return self._shear_reduced(self._step_fast(stage, dt, n), self._nodes[N_L0, :n])

    def run(self, stages: FloatArray, dt: float) -> BatchOutputs:
        """K steps (rows of depth, x, y, vx, vy, theta, psi, omega) in one kernel call per contact set: the same
        results as K calls of ``step``."""
        dt = check_dt(dt)
        arr = np.ascontiguousarray(stages, dtype=np.float64)
        count = arr.shape[0]
        out = np.empty((count, len(BATCH_COLUMNS)))
        bundle = self.surface.bundle
        # the reference; the fingerpad (theta, roll and bulk compliance between steps); the shear-reduced area; k_t
        # densifying with the depth
        if self.reference or self._pad is not None or self._shrink != 0.0 or self._densify:
            for k, r in enumerate(arr.tolist()):
                pack_state(self.step(StageInput(*r), dt), out[k])
            return BatchOutputs.from_columns(out)
        if count and not float(arr[:, 0].max()) < bundle.shape.base_height:
            k = int(np.argmax(~(arr[:, 0] < bundle.shape.base_height)))
            check_stage(StageInput(*arr[k].tolist()), bundle)
        k = 0
        while k < count:
            n = bundle.n_in_contact(float(arr[k, 0]))
            if n == 0:
                self.reset()
                out[k] = self._no_contact
                k += 1
                continue
            k = self._advance(arr, k, n, dt, out)
        return BatchOutputs.from_columns(out)

    def _advance(self, stages: FloatArray, k: int, n: int, dt: float, out: FloatArray) -> int:
        """Steps from row k while the contact set stays the first n nodes; returns the next row to do."""
        if self._sys_key != (n, dt):
            s = self.surface
            if self._membrane is None:
                self._membrane = PrefixMembrane(s.mesh, s.bundle.order, s.lame)
                check_width(self._membrane)
            mem = self._membrane
            if self._levels is None:
                self._levels = CoarseLevels(s.bundle.lattice_index()[s.bundle.order], mem.ptr, mem.idx)
                self._coarse_buffers()
            lvs = self._levels
            changed = mem.assemble(n)
            if self._sys_key is None or self._sys_key[1] != dt:
                rows = np.arange(n)
            else:  # the rows of the last set that kept their blocks are still in place
                n_old = self._sys_key[0]
                rows = np.concatenate([changed[changed < min(n, n_old)], np.arange(n_old, n)])
            system = ContactSystem(self._nodes, s.fparams, self._ncol, self._ofd, self._dg, self._eig, self._cmap)
            blocks = MembraneBlocks(mem.ptr, mem.idx, mem.tslot, mem.kb, mem.cb)
            build_system(n, rows, dt, s.friction.viscous, blocks, lvs.fine_map, system)
            lvs.active(n, self._nact)
            levels = Levels(lvs.agg, lvs.off, self._nact, lvs.ptr, lvs.col, lvs.up_map, lvs.parent, self._hv,
                            self._hd, self._hr, self._hx, self._work[W_GX : W_TANGENT + 1], self._cfree)  # fmt: skip
            # the cached level-1 blocks were summed from the last system's blocks: start again from no free node
            clear_coarse_cache(n, levels)
            self._sys_key = (n, dt)
            # the carried K (p - r) and A_off v (``kernel.advance``) are recomputed from the new blocks
            self._carry["theta"] = math.nan
            settings = Settings(
                dt=dt, surface_tolerance=float(self.tolerance), surface_max_sweeps=int(self.max_sweeps),
                tissue_exponent=float(self.tissue_exponent), rubber=bool(self.rubber), damped=bool(self._damped),
                origin_z=float(self._origin_z), k_scale=off_diagonal_scale(s.lame, dt), coarse=bool(self._coarse),
            )  # fmt: skip
            data = Data(self._state, self._stuck, self._work, self._ku, self._b, self._hist, self._out, self._totals)
            # every record the kernel takes, gathered once per system (their buffers are only replaced above)
            self._kargs = (settings, system, data, levels)
        assert self._kargs is not None  # built with the first system
        settings, system, data, levels = self._kargs
        return int(advance(stages, k, n, settings, system, data, levels, self._carry, self._stats, out))

    def _step_fast(self, stage: StageInput, dt: float, n: int) -> ContactState:
        """One step with the Gauss-Seidel solve: the batch kernel on a one-row batch, outputs in reused buffers."""
        row = self._row[0]
        row[0] = stage.depth
        row[1] = stage.x
        row[2] = stage.y
        row[3] = stage.vx
        row[4] = stage.vy
        row[5] = stage.theta
        row[6] = stage.psi
        row[7] = stage.omega
        self._advance(self._row, 0, n, dt, self._batch_row)
        tot = self._totals.copy()  # one copy, viewed by the state's vectors (T_INERTIA + 2 stays 0)
        br = self._batch_row[0].tolist()
        views = self._views
        return ContactState(
            force=tot[T_FORCE : T_FORCE + 3],
            moment=tot[T_MOMENT : T_MOMENT + 3],
            contact_area=br[B_AREA],
            stick_ratio=br[B_STICK],
            phase=_PHASES[int(br[B_PHASE])],
            n_contact=n,
            nodes=views[1] if views is not None and views[0] == n else self._node_views(n),
            elastic_energy=br[B_ENERGY],
            kinetic_energy=float(tot[T_KINETIC]),
            inertial_force=tot[T_INERTIA : T_INERTIA + 3],
            inertial_torque=float(tot[T_SPIN]),
        )

    def _node_views(self, n: int) -> NodeArrays:
        # Views of the solver's buffers (valid until the next step), built once per contact size.
        if self._views is None or self._views[0] != n:
            out = self._out
            views = NodeArrays(
                position=out[:n, O_POS : O_POS + 3],
                normal_force=out[:n, O_FN],
                friction_force=out[:n, O_FRICTION : O_FRICTION + 2],
                displacement=out[:n, O_DISP : O_DISP + 2],
                stick=self._stuck[:n],
                area=self._nodes[N_AREA, :n],
            )
            for f in dataclasses.fields(NodeArrays):
                getattr(views, f.name).flags.writeable = False
            self._views = (n, views)
        return self._views[1]
