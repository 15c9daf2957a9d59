"""A contact set's system (A, K, C in fixed-width rows of its nodes) and the fingerpad's systems per orientation."""

from __future__ import annotations

import collections
import math
from typing import NamedTuple

import numpy as np
import numpy.typing as npt
from numba import njit

from fingertip_sim.model.cantilevers import FingerpadLattice
from fingertip_sim.model.config import FingertipConfig
from fingertip_sim.model.membrane import MeshPattern, PrefixMembrane
from fingertip_sim.model.mesh import SurfaceMesh
from fingertip_sim.model.state import FloatArray
from fingertip_sim.model.tiers.fingerpad_path import Oriented
from fingertip_sim.model.tiers.surface.coarse import CoarseLevels
from fingertip_sim.model.tiers.surface.layout import (
    N_AREA,
    N_GAP,
    N_KN,
    N_KT,
    N_L0,
    N_MASS,
    N_X,
    N_Y,
    WIDTH,
    ContactSystem,
    IntArray,
    node_rows,
)


class MembraneBlocks(NamedTuple):
    """Model: the prefix membrane's block-CSR of a contact set (``PrefixMembrane.assemble``)."""

    ptr: npt.NDArray[np.int32]  # row starts
    idx: npt.NDArray[np.int32]  # columns, sorted per row
    tslot: npt.NDArray[np.int32]  # the slot of block (c, i) in row c
    kb: FloatArray  # K_e's blocks [N/m]
    cb: FloatArray  # C_e's blocks [N s/m]


def check_width(membrane: PrefixMembrane) -> None:
    """ValueError if a node of the membrane's mesh has more neighbours than the solver's rows hold (``WIDTH``)."""
    most = int(np.diff(membrane.ptr).max(initial=1)) - 1  # each row holds its diagonal block too
    if most > WIDTH:
        raise ValueError(
            f"the surface mesh has a node with {most} neighbours; the surface tier handles at most {WIDTH}"
        )


def off_diagonal_scale(lame: tuple[float, float, float, float], dt: float) -> float:
    """1 / (dt beta + dt^2) when the membrane's C = beta K (``_finish`` then reads K_off v off the solve's A_off v),
    else 0. The viscous Lame pair is the elastic one times beta = mu_v / mu_e (``ContactSurface``)."""
    lam_e, mu_e, lam_v, mu_v = lame
    if not mu_e > 0.0 or not math.isclose(lam_v * mu_e, lam_e * mu_v, rel_tol=1e-12, abs_tol=0.0):
        return 0.0
    return 1.0 / (dt * (mu_v / mu_e) + dt * dt)


_ORIENTATION_SYSTEMS = 64  # fingerpad: orientations whose membrane and coarse levels stay built (LRU)


class FingerpadMesh:
    """The surface tier's fingerpad: one mesh of the whole lattice (every cell, also those no orientation keeps),
    and per orientation its packed node rows, membrane and coarse levels in that orientation's gap order.

    A fingerpad's contact at any theta is a prefix of that theta's gap order, which the prefix membrane needs; the
    cells an orientation does not keep follow its nodes with an infinite gap (they never touch). Building an
    orientation (the membrane relabelled from the mesh's ``MeshPattern``, the coarse levels) costs milliseconds, so
    the last ``_ORIENTATION_SYSTEMS`` stay built; ``FingerpadPath`` re-sorts only when the quantised theta changes.
    """

    def __init__(self, config: FingertipConfig, lame: tuple[float, float, float, float]) -> None:
        lattice = FingerpadLattice(config)
        self.xy, self.ij = lattice.grid()
        self.size = lattice.size
        self.mesh = SurfaceMesh(self.xy, config.surface_thickness, None, self.ij)
        self.lame = lame
        self.pattern = MeshPattern(self.mesh, lame)
        self.areal_mass = config.density * config.surface_thickness  # the node mass per area [kg/m^2]
        self._cache: collections.OrderedDict[float, tuple[FloatArray, PrefixMembrane, CoarseLevels]] = (
            collections.OrderedDict()
        )

    def orientation(self, o: Oriented) -> tuple[FloatArray, PrefixMembrane, CoarseLevels]:
        """(packed node rows, membrane, coarse levels) of orientation ``o``, in its gap order (cached)."""
        got = self._cache.get(o.theta)
        if got is not None:
            self._cache.move_to_end(o.theta)
            return got
        s = o.nodes
        n = s.size
        kept = np.zeros(self.size, dtype=np.bool_)
        kept[s.cells] = True
        order = np.concatenate([s.cells, np.flatnonzero(~kept)]).astype(np.int64)
        nodes = np.empty((N_L0 + 1, self.size))
        nodes[N_X] = self.xy[order, 0]
        nodes[N_Y] = self.xy[order, 1]
        nodes[N_AREA] = s.tile
        nodes[N_MASS] = self.areal_mass * s.tile
        # the cells this orientation does not keep never touch: an infinite gap, inert finite constants
        for row, values, rest in ((N_GAP, s.gap, math.inf), (N_KN, s.k_normal, 0.0), (N_KT, s.k_tangential, 1.0),
                                  (N_L0, s.length, 1.0)):
            nodes[row, :n] = values
            nodes[row, n:] = rest
        membrane = PrefixMembrane(self.mesh, order, self.lame, self.pattern)
        levels = CoarseLevels(self.ij[order], membrane.ptr, membrane.idx)
        got = (np.ascontiguousarray(nodes), membrane, levels)
        self._cache[o.theta] = got
        while len(self._cache) > _ORIENTATION_SYSTEMS:
            self._cache.popitem(last=False)
        return got


@njit(cache=True, nogil=True)
def _eigen2(dxx: float, dxy: float, dyy: float) -> tuple[float, float, float, float]:
    """(ex, ey, d1, d2) of the SPD 2x2 block [[dxx, dxy], [dxy, dyy]], d1 >= d2, e the d1 eigenvector."""
    half = 0.5 * (dxx + dyy)
    dif = 0.5 * (dxx - dyy)
    rad = math.sqrt(dif * dif + dxy * dxy)
    if rad > 1e-12 * half:
        if dif >= 0.0:
            ex, ey = half + rad - dyy, dxy
        else:
            ex, ey = dxy, half + rad - dxx
        nrm = math.sqrt(ex * ex + ey * ey)
        ex /= nrm
        ey /= nrm
    else:
        ex, ey = 1.0, 0.0
    return ex, ey, half + rad, half - rad


@njit(cache=True, nogil=True)
def build_system(
    # In:
    n: int,
    rows: IntArray,
    # Model:
    dt: float,
    viscous: float,
    membrane: MembraneBlocks,
    fine_map: IntArray,
    # Data out:
    system: ContactSystem,
) -> None:
    """The system of the first n nodes from the membrane's blocks (``PrefixMembrane``), rebuilt in ``rows`` (all
    n, or those whose blocks changed since the last set at the same dt, and the new ones), O(their blocks).

    Off-diagonal blocks of A = M + dt C + dt^2 K, K_e and C_e (``system.off_diagonal[0..2]``, (n, WIDTH, 4):
    (xx, xy, yx, yy)) in rows of a fixed width (``ncol``: the columns < n other than the row, sorted, padded with
    the row itself and zero blocks, so that every neighbour loop has the same length and unrolls), the diagonal
    blocks likewise (``system.diagonal[0..2]``; A's includes m_i + dt^2 k_t,i), and A's diagonal blocks plus the
    viscous friction's dt c A_i I decomposed (``eig``: e, d1, d2 as ``_eigen2``, then 1 / d1 and whether the
    block is isotropic). ``cmap[0]``: each block's level-1 coarse block (``fine_map``), ``cmap[1]``: the slot of
    block (c, i) in row c
    (``PrefixMembrane.tslot``). ``viscous``: the viscous friction per area [Pa s/m].
    """
    bptr = membrane.ptr
    bidx = membrane.idx
    tslot = membrane.tslot
    kb = membrane.kb
    cb = membrane.cb
    node = node_rows(system.nodes)
    ncol = system.ncol
    ofd = system.off_diagonal
    dg = system.diagonal
    eig = system.eig
    cmap = system.cmap
    dt2 = dt * dt
    for i in rows:
        m = 0
        for j in range(bptr[i], bptr[i + 1]):
            c = bidx[j]
            if c >= n:
                break  # columns are sorted: the rest are nodes out of contact
            if c == i:
                for q in range(4):
                    dg[0, i, q] = dt * cb[j, q] + dt2 * kb[j, q]
                    dg[1, i, q] = kb[j, q]
                    dg[2, i, q] = cb[j, q]
                shift = node.mass[i] + dt2 * node.kt[i]
                dg[0, i, 0] += shift
                dg[0, i, 3] += shift
            else:
                ncol[i, m] = c
                cmap[0, i, m] = fine_map[j]
                cmap[1, i, m] = tslot[j]
                for q in range(4):
                    ofd[0, i, m, q] = dt * cb[j, q] + dt2 * kb[j, q]
                    ofd[1, i, m, q] = kb[j, q]
                    ofd[2, i, m, q] = cb[j, q]
                m += 1
        for k in range(m, WIDTH):
            ncol[i, k] = i
            cmap[0, i, k] = 0
            cmap[1, i, k] = k
            for q in range(4):
                ofd[0, i, k, q] = 0.0
                ofd[1, i, k, q] = 0.0
                ofd[2, i, k, q] = 0.0
    for i in rows:
        cv = dt * viscous * node.area[i]
        ex, ey, d1, d2 = _eigen2(dg[0, i, 0] + cv, dg[0, i, 1], dg[0, i, 3] + cv)
        eig[i, 0] = ex
        eig[i, 1] = ey
        eig[i, 2] = d1
        eig[i, 3] = d2
        eig[i, 4] = 1.0 / d1
        eig[i, 5] = 1.0 if d1 - d2 <= 1e-12 * d1 else 0.0  # isotropic (the interior of a regular mesh)


