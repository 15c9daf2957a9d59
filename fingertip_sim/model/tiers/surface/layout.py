"""The surface tier's state layout: the rows of its packed buffers and the kernels' records over them."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import numpy.typing as npt
from numba import njit

from fingertip_sim.model.state import BoolArray, FloatArray

IntArray = npt.NDArray[np.int64]
# The neighbour columns of the system's rows and of the coarse levels' blocks: unsigned, so that numba indexes with
# them without the wraparound test it gives a signed index (four instructions per neighbour in a sweep)
NodeIndex = npt.NDArray[np.uint32]

WIDTH = 8  # neighbours per row of the membrane's block pattern (a lattice's Delaunay mesh has at most 8)
# Fast path buffers: rows of the packed node data, of the work array, columns of the outputs, totals.
N_X, N_Y, N_GAP, N_AREA, N_KN, N_KT, N_MASS, N_L0 = range(8)
W_FN, W_FS, W_FK, W_LIMIT, W_VISC, W_KC, W_GX, W_GY, W_SPEED, W_TANGENT, W_ROWS = range(11)
# rows of the (S_ROWS, N, 2) state
S_P, S_V, S_VOLD, S_ANCHOR, S_RPREV, S_ROOT, S_E0, S_FRIC, S_DROOT, S_OFFV, S_RHO, S_ROWS = range(12)
O_POS, O_FN, O_FRICTION, O_DISP = 0, 3, 4, 6
T_FORCE, T_MOMENT, T_STICK_AREA, T_CONTACT_AREA, T_N_STICK, T_INERTIA, T_KINETIC = 0, 3, 6, 7, 8, 9, 12
T_SPIN = 13  # the moment of the nodes' m a about the yaw axis


# The kernels' records (mjModel / mjData in spirit): the packed buffers above grouped by what they hold, so a kernel
# takes a handful of named records, not dozens of arrays. NamedTuples: numba passes them as plain structs (no boxing
# per field beyond the arrays it already unboxes), and each record keeps its packed buffers so that the Python call
# unboxes no more arrays than the flat argument list did.
class Settings(NamedTuple):
    """Model: the step kernel's constants for one system (validated by ``SurfaceSolver``)."""

    dt: float  # [s]
    surface_tolerance: float  # of the force scale (FingertipConfig.surface_tolerance)
    surface_max_sweeps: int
    tissue_exponent: float  # q of the tissue law; 0: the linear column
    rubber: bool  # friction_law = rubber
    damped: bool  # the membrane is viscous (C != 0)
    origin_z: float  # [m] the moment origin's height above the first-touch plane at zero depth
    k_scale: float  # [1/s^2] 1 / (dt beta + dt^2) when C = beta K, else 0 (``off_diagonal_scale``)
    coarse: bool  # whether the Gauss-Seidel solve uses the coarse correction


class ContactSystem(NamedTuple):
    """Model: the contact set's node constants and blocks (``build_system``), in the rows of ``layout``."""

    nodes: FloatArray  # (N_L0 + 1, size) packed node rows (N_*)
    friction: FloatArray  # the friction law's parameters (``FrictionParams.packed``, P_*)
    ncol: NodeIndex  # (size, WIDTH) the neighbour columns of each row, padded with the row itself
    off_diagonal: FloatArray  # (3, size, WIDTH, 4) A's, K's and C's off-diagonal blocks
    diagonal: FloatArray  # (3, size, 4) their diagonal blocks
    eig: FloatArray  # (size, 6) A's diagonal block (+ dt c I) decomposed: e, d1, d2, 1 / d1, isotropic
    cmap: IntArray  # (2, size, WIDTH) each block's level-1 coarse block, and the slot of its transpose


class Data(NamedTuple):
    """Data: the state carried between steps, the work space and the outputs."""

    state: FloatArray  # (S_ROWS, size, 2) packed node state (S_*)
    stuck: BoolArray  # (size,)
    work: FloatArray  # (W_ROWS, size) packed per-node work (W_*)
    ku: FloatArray  # (2 size,) K (p - r) after the last step
    b: FloatArray  # (2 size,) the step's right-hand side
    hist: FloatArray  # Anderson history: residuals, then iterates
    nodes_out: FloatArray  # (size, 8) per-node outputs of the last step (O_*)
    totals_out: FloatArray  # (14,) totals of the last step (T_*)


class NodeRows(NamedTuple):
    """Model: the packed node rows (``ContactSystem.nodes``) by name, views built by ``node_rows``."""

    x: FloatArray  # (size,) the cantilever's in-plane position [m]
    y: FloatArray
    gap: FloatArray  # (size,) the depth at which the node touches down [m]
    area: FloatArray  # (size,) the node's tile [m^2]
    kn: FloatArray  # (size,) normal stiffness [N/m]
    kt: FloatArray  # (size,) the cantilever's tangential stiffness [N/m]
    mass: FloatArray  # (size,) [kg]
    l0: FloatArray  # (size,) the cantilever's length [m]


class StateRows(NamedTuple):
    """Data in/out: the packed node state (``Data.state``) by name, views built by ``state_rows``."""

    p: FloatArray  # (size, 2) free ends [m]
    v: FloatArray  # (size, 2) velocities [m/s]
    v_old: FloatArray  # (size, 2) the last step's velocities
    anchor: FloatArray  # (size, 2) rubber contact springs' anchors on the plate [m]
    root_prev: FloatArray  # (size, 2) the last step's roots [m]
    root: FloatArray  # (size, 2) this step's roots [m]
    e0: FloatArray  # (size, 2) rubber: the contact springs' extension at the step's start [m]
    friction: FloatArray  # (size, 2) [N]
    d_root: FloatArray  # (size, 2) the roots' motion over the step [m]
    offv: FloatArray  # (size, 2) the solve's sum_j A_ij v_j (``Iterate``)
    rho: FloatArray  # (size, 2) the residual its last sweep leaves


class WorkRows(NamedTuple):
    """Data: the step's per-node work (``Data.work``) by name, views built by ``work_rows``; the rows from ``W_GX``
    on are the coarse correction's (``Levels.grad``)."""

    fn: FloatArray  # (size,) normal forces [N]
    fs: FloatArray  # (size,) static friction limits [N]
    fk: FloatArray  # (size,) kinetic friction limits [N]
    limit: FloatArray  # (size,) each node's limit this step: static while it sticks, else kinetic [N]
    visc: FloatArray  # (size,) viscous friction c A [N s/m]
    k_c: FloatArray  # (size,) rubber contact springs [N/m]


# One place that names the packed rows (the kernels used to slice them each on their own); a handful of views per
# call, no copy
@njit(cache=True, nogil=True)
def node_rows(nodes: FloatArray) -> NodeRows:
    """Views of the (N_L0 + 1, size) packed node rows."""
    return NodeRows(nodes[N_X], nodes[N_Y], nodes[N_GAP], nodes[N_AREA], nodes[N_KN], nodes[N_KT], nodes[N_MASS],
                    nodes[N_L0])  # fmt: skip


@njit(cache=True, nogil=True)
def state_rows(state: FloatArray) -> StateRows:
    """Views of the (S_ROWS, size, 2) packed node state."""
    return StateRows(state[S_P], state[S_V], state[S_VOLD], state[S_ANCHOR], state[S_RPREV], state[S_ROOT],
                     state[S_E0], state[S_FRIC], state[S_DROOT], state[S_OFFV], state[S_RHO])  # fmt: skip


@njit(cache=True, nogil=True)
def work_rows(work: FloatArray) -> WorkRows:
    """Views of the (W_ROWS, size) packed work's first rows."""
    return WorkRows(work[W_FN], work[W_FS], work[W_FK], work[W_LIMIT], work[W_VISC], work[W_KC])


class Levels(NamedTuple):
    """Model and Data: the coarse levels (``CoarseLevels``) and the coarse correction's cache and work."""

    agg: IntArray  # fine node -> level-1 aggregate
    off: IntArray  # level l's first aggregate
    nact: IntArray  # level l's aggregates touching the contact set
    ptr: IntArray  # block-CSR rows of every level
    col: NodeIndex  # block-CSR columns
    up_map: IntArray  # level-l block -> level-(l + 1) block
    parent: IntArray  # aggregate -> its level-(l + 1) aggregate
    hv: FloatArray  # (blocks, 4) cached off-diagonal Galerkin blocks
    hd: FloatArray  # (2 total, 4) diagonal blocks: with the friction's Hessian, then cached
    hr: FloatArray  # (total, 2) right-hand side
    hx: FloatArray  # (total, 2) correction
    grad: FloatArray  # (4, size) per sliding node: gradient x, y, speed, w / speed
    cfree: BoolArray  # (size,) the nodes free at the last correction


class Problem(NamedTuple):
    """Model: one step's problem over the first n nodes (views of the kernel's buffers, ``kernel.advance``)."""

    ncol: NodeIndex  # (n, WIDTH) neighbour columns, padded with the row itself
    a_off: FloatArray  # (n, WIDTH, 4) A's off-diagonal blocks (xx, xy, yx, yy)
    a_diag: FloatArray  # (n, 4) A's diagonal blocks
    eig: FloatArray  # (n, 6) A's diagonal blocks (+ dt c I) decomposed (``build_system``)
    cmap: IntArray  # (2, n, WIDTH) each block's level-1 coarse block, the slot of its transpose
    b: FloatArray  # (2 n,) the right-hand side [N s]
    f_kinetic: FloatArray  # (n,) kinetic limits [N]
    visc: FloatArray  # (n,) viscous friction c A [N s/m]
    k_c: FloatArray  # (n,) rubber contact springs [N/m]
    e0: FloatArray  # (n, 2) rubber: the contact springs' extension at the step's start [m]
    root_step: FloatArray  # (n, 2) the roots' motion over the step [m]


class Iterate(NamedTuple):
    """Data in/out: the solve's iterate, its friction and split, and what its last sweep leaves (``_sweep``)."""

    v: FloatArray  # (n, 2) velocities [m/s]
    limit: FloatArray  # (n,) each node's friction limit: static until it breaks free, then kinetic [N]
    friction: FloatArray  # (n, 2) [N]
    stuck: BoolArray  # (n,)
    offv: FloatArray  # (n, 2) sum_j A_ij v_j as each node's update saw it
    rho: FloatArray  # (n, 2) the residual the sweep leaves


# The scalars the kernel carries between calls, and its counters: one-element structured arrays, so that the kernel
# writes them in place by name.
CARRY = np.dtype(
    [
        ("theta", np.float64),  # [rad] the last step's base rotation
        ("fresh", np.int64),  # steps since ``ku`` was last recomputed from the blocks
        ("n_state", np.int64),  # the contact size the node state holds
        ("depth", np.float64),  # [m] the last step's depth
        ("capacity", np.float64),  # [N] the stopping test's force scale at that depth
        ("normal_energy", np.float64),  # [J] the normal springs' energy at that depth
        ("psi", np.float64),  # [rad] the yaw whose co-rotating frame the node state is stored in (``kernel.advance``)
    ]
)
SOLVER_STATS = np.dtype(
    [
        ("iterations", np.int64),  # Gauss-Seidel sweeps of the last step
        ("sweeps_total", np.int64),  # over all steps
        ("capped_steps", np.int64),  # steps stopped at surface_max_sweeps, not at the tolerance
        ("coarse_total", np.int64),  # coarse corrections over all steps (``coarse.coarse_correct``)
    ]
)
RecordArray = npt.NDArray[np.void]
