"""The membrane the surface and seed tiers share: the contact surface, its prefix assembly, the step input checks."""

from __future__ import annotations

import collections
import dataclasses
import math

import numpy as np
import numpy.typing as npt
import scipy.sparse as sp
from numba import njit

from fingertip_sim.model.cantilevers import Bundle
from fingertip_sim.model.config import FingertipConfig
from fingertip_sim.model.friction import FrictionParams, friction_limits
from fingertip_sim.model.mesh import ContactMesh, IntArray, SurfaceMesh, plane_stress_lame
from fingertip_sim.model.state import BoolArray, ContactState, FloatArray, NodeArrays, StageInput
from fingertip_sim.model.tiers import classify_phase, moment_origin
from fingertip_sim.model.tissue import column_energy, column_forces


def check_dt(dt: float) -> float:
    """dt as a float, or ValueError naming it."""
    if isinstance(dt, bool) or not isinstance(dt, (int, float)) or not math.isfinite(dt) or dt <= 0.0:
        raise ValueError(f"dt = {dt!r} s must be finite and > 0")
    return float(dt)


def check_finite(stage: StageInput) -> None:
    """ValueError naming a non-finite stage value."""
    for name in ("depth", "x", "y", "vx", "vy", "theta", "psi", "omega"):
        value = getattr(stage, name)
        if not math.isfinite(value):
            raise ValueError(f"stage.{name} = {value!r} is not finite")


def check_stage(stage: StageInput, bundle: Bundle) -> None:
    """ValueError naming a non-finite stage value or a depth beyond the fingertip."""
    check_finite(stage)
    if stage.depth >= bundle.shape.base_height:
        raise ValueError(
            f"stage.depth = {stage.depth!r} m is beyond the fingertip: it must be < {bundle.shape.base_height:g} m"
        )


def yaw_frame(stage: StageInput) -> tuple[StageInput, float, float]:
    """``stage`` in the frame co-rotating with its yaw psi (the base's translation and speed turned by -psi, no yaw),
    and cos psi, sin psi: where the membrane's rest lattice is the unturned one (docs/model.md, planar motion)."""
    c, s = math.cos(stage.psi), math.sin(stage.psi)
    return (
        StageInput(stage.depth, c * stage.x + s * stage.y, c * stage.y - s * stage.x, c * stage.vx + s * stage.vy,
                   c * stage.vy - s * stage.vx, stage.theta),
        c,
        s,
    )


def turn(a: FloatArray, c: float, s: float) -> FloatArray:
    """The (n, 2) vectors ``a`` rotated by the angle whose cosine and sine are c, s (a new array)."""
    return np.stack([c * a[:, 0] - s * a[:, 1], s * a[:, 0] + c * a[:, 1]], axis=1)


def turn_state(state: ContactState, c: float, s: float) -> ContactState:
    """``state``'s planar vectors (force, moment, inertial force, per-node positions, forces, displacements) rotated
    by (c, s): a state computed in a yaw's co-rotating frame, back in the plate frame. In place; returns it."""
    for v in (state.force, state.moment, state.inertial_force):
        if v is not None:
            v[0], v[1] = c * v[0] - s * v[1], s * v[0] + c * v[1]
    nodes = state.nodes
    if nodes is not None:
        nodes.position[:, :2] = turn(nodes.position[:, :2], c, s)
        nodes.friction_force = turn(nodes.friction_force, c, s)
        nodes.displacement = turn(nodes.displacement, c, s)
    return state


@dataclasses.dataclass(frozen=True)
class ContactMatrices:
    """The mechanical system of one contact set (local node order = bundle gap order prefix)."""

    mesh: ContactMesh
    stiffness: sp.csr_matrix  # K = K_e + diag(k_t), (2n, 2n) [N/m]
    damping: sp.csr_matrix  # C, (2n, 2n) [N s/m]
    mass: FloatArray  # (2n,) lumped [kg]
    k_t: FloatArray  # (n,) cantilever tangential stiffness [N/m]
    area: FloatArray  # (n,) [m^2]


class ContactSurface:
    """What the surface and seed tiers share: the membrane, the contact set bookkeeping and the outputs."""

    def __init__(self, config: FingertipConfig, bundle: Bundle, *, alternating: bool = False) -> None:
        """``alternating``: mesh the bundle's lattice with alternating diagonals (``mesh.lattice_triangles``),
        else by Delaunay."""
        config.validated()
        self.config = config
        self.alternating = alternating
        self.bundle = bundle
        self.friction = FrictionParams.from_config(config)
        self.fparams = self.friction.as_array()
        h = config.surface_thickness
        lam_e, mu_e = plane_stress_lame(config.youngs_modulus, config.poisson_ratio)
        nu = config.poisson_ratio
        mu_v = config.viscosity
        lam_v = 2.0 * nu / (1.0 - nu) * mu_v
        scale = config.surface_stiffness
        self.lame = (scale * lam_e, scale * mu_e, scale * lam_v, scale * mu_v)
        self.node_mass = config.density * h * bundle.area
        self._mesh: SurfaceMesh | None = None
        self._matrices: collections.OrderedDict[int, ContactMatrices] = collections.OrderedDict()

    @property
    def mesh(self) -> SurfaceMesh:
        # Built on first contact: nothing at all is computed while the fingertip is off the plate.
        if self._mesh is None:
            b = self.bundle
            lattice = b.lattice_index() if self.alternating else None
            self._mesh = SurfaceMesh(np.c_[b.x, b.y], self.config.surface_thickness, b.shape.strip_length, lattice)
        return self._mesh

    def matrices(self, n: int) -> ContactMatrices:
        """System matrices of the first ``n`` nodes of the gap order (cached, LRU)."""
        got = self._matrices.get(n)
        if got is not None:
            self._matrices.move_to_end(n)
            return got
        nodes = self.bundle.order[:n]
        cm = self.mesh.contact_mesh(nodes)
        lam_e, mu_e, lam_v, mu_v = self.lame
        k_t = self.bundle.k_tangential[nodes]
        stiffness = (lam_e * cm.j_lambda + mu_e * cm.j_mu + sp.diags(np.repeat(k_t, 2))).tocsr()
        damping = (lam_v * cm.j_lambda + mu_v * cm.j_mu).tocsr()
        got = ContactMatrices(
            mesh=cm,
            stiffness=stiffness,
            damping=damping,
            mass=np.repeat(self.node_mass[nodes], 2),
            k_t=np.ascontiguousarray(k_t),
            area=np.ascontiguousarray(self.bundle.area[nodes]),
        )
        self._matrices[n] = got
        while len(self._matrices) > 8:
            self._matrices.popitem(last=False)
        return got

    def roots(self, nodes: IntArray, stage: StageInput) -> FloatArray:
        """Cantilever roots (n, 2) in the plate plane: base grid rotated by theta about the axis, then shifted."""
        b = self.bundle
        x0, y0 = b.x[nodes], b.y[nodes]
        if stage.theta != 0.0:
            c, s = math.cos(stage.theta), math.sin(stage.theta)
            x0, y0 = c * x0 - s * y0, s * x0 + c * y0
        return np.stack([x0 + stage.x, y0 + stage.y], axis=1)

    def normal_forces(self, nodes: IntArray, depth: float) -> FloatArray:
        """The touching columns' normal forces: linear, or the tissue law for tissue_exponent > 0 (tissue.py)."""
        b = self.bundle
        out = np.empty(nodes.size)
        column_forces(depth, b.gap[nodes], b.k_normal[nodes], b.length[nodes], self.config.tissue_exponent, out,
                      np.empty(nodes.size))
        return out

    def normal_energy(self, nodes: IntArray, depth: float) -> float:
        """The touching columns' stored normal energy (the integral of their force over the compression)."""
        b = self.bundle
        q = self.config.tissue_exponent
        return float(sum(column_energy(depth - g, k, l0, q)
                         for g, k, l0 in zip(b.gap[nodes].tolist(), b.k_normal[nodes].tolist(),
                                             b.length[nodes].tolist(), strict=True)))

    def limits(self, fn: FloatArray, area: FloatArray) -> tuple[FloatArray, FloatArray]:
        out_s = np.empty_like(fn)
        out_k = np.empty_like(fn)
        friction_limits(self.fparams, fn, area, out_s, out_k)
        return out_s, out_k

    def output(
        self,
        stage: StageInput,
        position: FloatArray,
        root: FloatArray,
        fn: FloatArray,
        friction: FloatArray,
        stick: BoolArray,
        area: FloatArray,
    ) -> ContactState:
        """The ContactState of the contact nodes (positions in the plane, z = 0 on the plate)."""
        n = fn.shape[0]
        pos3 = np.zeros((n, 3))
        pos3[:, :2] = position
        f3 = np.empty((n, 3))
        f3[:, :2] = friction
        f3[:, 2] = fn
        force = f3.sum(axis=0)
        origin = moment_origin(self.bundle, self.config, stage)
        moment = np.cross(pos3 - origin, f3).sum(axis=0)
        total_area = float(area.sum())
        stick_area = float(area[stick].sum())
        return ContactState(
            force=force,
            moment=moment,
            contact_area=total_area,
            stick_ratio=stick_area / total_area if total_area > 0.0 else 1.0,
            phase=classify_phase(n, int(np.count_nonzero(stick))),
            n_contact=n,
            nodes=NodeArrays(
                position=pos3,
                normal_force=fn.copy(),
                friction_force=friction.copy(),
                displacement=position - root,
                stick=stick.copy(),
                area=area.copy(),
            ),
        )


def resize(a: FloatArray, n: int, fill: FloatArray | float) -> FloatArray:
    """Keep the first rows of ``a`` and append rows from ``fill`` up to ``n`` (contact sets are prefixes)."""
    if a.shape[0] >= n:
        return np.array(a[:n])
    out = np.empty((n, *a.shape[1:]))
    out[: a.shape[0]] = a
    if isinstance(fill, float):
        out[a.shape[0] :] = fill
    else:
        out[a.shape[0] :] = fill[a.shape[0] : n]
    return out


class MeshPattern:
    """A mesh's 2x2-block pattern and element matrices in its own node numbering: what ``PrefixMembrane`` relabels
    for a node order (the fingerpad needs one order per orientation of one mesh)."""

    def __init__(self, mesh: SurfaceMesh, lame: tuple[float, float, float, float]) -> None:
        n = mesh.points.shape[0]
        el = mesh.elements
        k = el.shape[1]
        a = np.repeat(el, k, axis=1).ravel()
        b = np.tile(el, (1, k)).ravel()
        diag = np.arange(n, dtype=np.int64) * (n + 1)
        keys = np.unique(np.concatenate([a * n + b, diag]))  # every node pair sharing an element, every diagonal
        self.rows = keys // n
        self.cols = keys % n
        self.entry = np.searchsorted(keys, a * n + b).reshape(el.shape[0], k, k)  # each element entry's block
        self.transpose = np.searchsorted(keys, self.cols * n + self.rows)
        self.diagonal = np.searchsorted(keys, diag)  # each node's diagonal block
        self.elements = el
        jl, jm = mesh.element_matrices
        lam_e, mu_e, lam_v, mu_v = lame
        self.k_local = lam_e * jl + mu_e * jm
        self.c_local = lam_v * jl + mu_v * jm


class PrefixMembrane:
    """The membrane's K_e and C_e for every prefix contact set, in one block pattern, assembled incrementally.

    Nodes are numbered in the bundle's gap order, so a contact set is the first n nodes and its elements
    (those whose nodes all touch) are a prefix of the elements sorted by their largest node number. The
    block-CSR pattern (2x2 blocks: every node pair sharing an element, and every diagonal) is that of the
    whole mesh; a contact set's matrices are its first n block rows with the blocks of columns >= n
    left out (they are zero: no element of the set reaches those nodes). Growing the set adds the new
    elements' blocks; shrinking it re-adds from zero, so the sums are always taken in the same order.
    """

    def __init__(self, mesh: SurfaceMesh, order: IntArray, lame: tuple[float, float, float, float],
                 pattern: MeshPattern | None = None) -> None:
        """``pattern``: the mesh's ``MeshPattern`` (for these ``lame``), when many orders of one mesh are needed."""
        p = pattern if pattern is not None else MeshPattern(mesh, lame)
        n_all = order.size
        loc = np.empty(n_all, dtype=np.int64)
        loc[order] = np.arange(n_all)
        el = loc[p.elements]
        top = el.max(axis=1)
        perm = np.argsort(top, kind="stable")
        el = np.ascontiguousarray(el[perm])
        self.top = np.ascontiguousarray(top[perm])
        # the element matrices stay in the mesh's order (shared by every order of it): element e is p's perm[e]
        self.element_of = np.ascontiguousarray(perm)
        self.k_local = p.k_local
        self.c_local = p.c_local
        # the pattern's blocks relabelled and sorted by (row, column) in this order
        rows = loc[p.rows]
        cols = loc[p.cols]
        by_key = np.argsort(rows * n_all + cols)
        rank = np.empty(by_key.size, dtype=np.int64)
        rank[by_key] = np.arange(by_key.size)
        rows = rows[by_key]
        cols = cols[by_key]
        self.ptr = np.zeros(n_all + 1, dtype=np.int32)
        np.cumsum(np.bincount(rows, minlength=n_all), out=self.ptr[1:])
        self.idx = np.ascontiguousarray(cols, dtype=np.int32)
        # each off-diagonal block's transpose (c, r) as a slot of row c without its diagonal: the same in every
        # contact set holding both (the columns of a row are sorted, and those below r < n are all kept)
        self.tslot = np.ascontiguousarray(rank[p.transpose[by_key]] - self.ptr[cols] - (cols < rows), dtype=np.int32)
        self.pos = np.ascontiguousarray(rank[p.entry[perm]])
        self.dpos = np.ascontiguousarray(rank[p.diagonal[order]])
        self.elements = el
        self.kb = np.zeros((by_key.size, 4))  # K_e blocks (xx, xy, yx, yy) of the assembled elements
        self.cb = np.zeros((by_key.size, 4))
        self.count = 0  # elements assembled
        self._unchanged = np.zeros(0, dtype=np.int64)

    def assemble(self, n: int) -> IntArray:
        """Make kb, cb the membrane of the first n nodes; returns the nodes whose block rows changed (those of
        the elements added or removed: every other row holds the same sums, taken in the same order)."""
        e = int(np.searchsorted(self.top, n))  # elements whose largest node is < n
        if e == self.count:
            return self._unchanged
        lo, hi = min(e, self.count), max(e, self.count)
        changed = np.unique(self.elements[lo:hi])
        if e < self.count:
            self.kb[:] = 0.0
            self.cb[:] = 0.0
            self.count = 0
        if e > self.count:
            _add_elements(self.count, e, self.elements, self.element_of, self.k_local, self.c_local, self.pos, self.kb,
                          self.cb)
            self.count = e
        return changed


@njit(cache=True, nogil=True)
def _add_elements(
    e0: int,
    e1: int,
    elements: npt.NDArray[np.int64],
    element_of: npt.NDArray[np.int64],
    k_local: FloatArray,
    c_local: FloatArray,
    pos: npt.NDArray[np.int64],
    kb: FloatArray,
    cb: FloatArray,
) -> None:
    k = elements.shape[1]
    for e in range(e0, e1):
        m = element_of[e]
        for a in range(k):
            for b in range(k):
                blk = pos[e, a, b]
                for q in range(2):
                    for r in range(2):
                        kb[blk, 2 * q + r] += k_local[m, 2 * a + q, 2 * b + r]
                        cb[blk, 2 * q + r] += c_local[m, 2 * a + q, 2 * b + r]


