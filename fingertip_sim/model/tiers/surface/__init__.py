"""The ``surface`` tier: the full seed model (bundle + Voigt FEM surface + node mass), stepped implicitly.

Per contact node i (free end p_i in the plate plane, root r_i moving with the stage, s_i = p_i - r_i):

    m_i a_i = -k_t,i s_i - [K_e s + C (v - r')]_i + f_i,    K_e = lam_e J_lam + mu_e J_mu,  C likewise,

with the membrane of ``model/mesh.py`` (plane stress of a skin layer ``surface_thickness`` thick; viscous
Lame constants mu_v = viscosity, lam_v = 2 nu / (1 - nu) mu_v, the elastic ratio), m_i = rho h A_i and
f_i the plate's friction. Backward Euler in the velocities v = v^{n+1}:

    A v = b + dt f,   A = M + dt C + dt^2 K,   b = M v^n - dt K (p^n - r^{n+1}) + dt C r',

and the friction is solved per node: a sticking node has v_i = 0 (Coulomb: rigid stick; rubber: an
elastic spring f_lim / gamma_crit to its anchor on the plate, the FE study's elastic slip) and its friction
is whatever holds it, within the friction disc; a slipping node carries the kinetic force (plus c A v
with viscous friction) opposing its velocity. The step is the minimiser of a strictly convex potential
(docs/model.md), found by one of two solvers (``config.surface_solver``):

- ``gauss_seidel`` (default, ``gauss_seidel()``): nonsmooth block Gauss-Seidel with an exact 2x2 update
  per node, a coarse correction for the smooth modes a sweep leaves (``coarse_correct``: a V-cycle on
  2^l x 2^l aggregates of the lattice, ``CoarseLevels``, for the sliding nodes' linearised potential, kept
  only if the potential decreases) and Anderson acceleration, warm-started from the last step, to
  ``surface_tolerance`` and a residual whose work cannot create energy (``_dissipates``). The membrane of
  every contact set comes from one incrementally assembled block pattern (``PrefixMembrane``, built with
  the solver), copied into fixed-width rows of the set's own nodes when the set changes
  (``build_system``); state, work space and outputs live in buffers in the bundle's gap order. One numba
  kernel (``kernel.advance``) runs steps while the contact set stays: ``run`` hands it a whole batch, ``step``
  a one-row batch, so both give the same results; no scipy work and no per-node allocation per step.
- ``active_set`` (the exact reference): an active-set loop iterates the stick/slip split and the slip
  directions to a fixed point on proximal solves whose sparse LU factorisations (``splu``) are cached
  per split (an LRU); it refactorises whenever the split moves.

Either way the sliding force is always the disc's radius, so no node exceeds its limit even if a solve
stops early, and being implicit in every force, the step is stable for any dt. The contact set is a
prefix of the bundle's gap order, so node state is kept in that order and nodes enter or leave at the end.

Normal forces: the linear column or the tissue law (``tissue.py``, ``tissue_exponent > 0``); with
``tissue_shear = densifying`` each cantilever's k_t follows the law's secant, rebuilt with the depth (it is on
A's diagonal). The fingerpad runs through ``fingerpad_path.FingerpadPath`` (live theta, roll, bulk compliance)
with this solver as its kernel: one mesh of the whole lattice, and per orientation its gap order's node rows,
prefix membrane and coarse levels (``FingerpadMesh``, cached); a switch carries the node state by lattice cell.
The apparent area with ``shear_area_reduction`` is the bundle tier's a (1 - beta (u/l0)^2), u = p - r.
Yaw (psi about the plate normal, hemisphere): each step is solved in the frame co-rotating with the base, where the
membrane's rest lattice is the unturned one, so K and C act on the deflection turned into it (``kernel.advance``).

The package, one module per stage:

- ``layout``: the rows and columns of the packed node data, state, work and outputs, and the kernels' records;
- ``assembly``: the system of a contact set from the prefix membrane (``model/membrane.py``), the fingerpad's
  per-orientation systems;
- ``coarse``: the lattice's coarse levels and the coarse correction;
- ``nonsmooth_gs``: the nonsmooth block Gauss-Seidel solve (``gauss_seidel``);
- ``off_product``: the solve's running product A_off v, carried through its sweeps and from step to step;
- ``active_set``: the exact reference solve;
- ``kernel``: the step kernel (``advance``) around the solve;
- ``solver``: ``SurfaceSolver``, registered as the ``surface`` tier.
"""

from __future__ import annotations

from fingertip_sim.model.membrane import (
    ContactMatrices,
    ContactSurface,
    MeshPattern,
    PrefixMembrane,
    check_dt,
    check_finite,
    check_stage,
)
from fingertip_sim.model.tiers.surface.active_set import (
    ActiveSetReference,
    System,
)
from fingertip_sim.model.tiers.surface.assembly import (
    FingerpadMesh,
    MembraneBlocks,
    build_system,
    check_width,
    off_diagonal_scale,
)
from fingertip_sim.model.tiers.surface.coarse import (
    CoarseLevels,
    clear_coarse_cache,
    coarse_correct,
)
from fingertip_sim.model.tiers.surface.kernel import (
    Pose,
    advance,
)
from fingertip_sim.model.tiers.surface.layout import (
    CARRY,
    N_AREA,
    N_GAP,
    N_KN,
    N_KT,
    N_L0,
    N_MASS,
    N_X,
    N_Y,
    O_DISP,
    O_FN,
    O_FRICTION,
    O_POS,
    S_ANCHOR,
    S_DROOT,
    S_E0,
    S_FRIC,
    S_OFFV,
    S_P,
    S_RHO,
    S_ROOT,
    S_ROWS,
    S_RPREV,
    S_V,
    S_VOLD,
    SOLVER_STATS,
    T_CONTACT_AREA,
    T_FORCE,
    T_INERTIA,
    T_KINETIC,
    T_MOMENT,
    T_N_STICK,
    T_STICK_AREA,
    W_FK,
    W_FN,
    W_FS,
    W_GX,
    W_GY,
    W_KC,
    W_LIMIT,
    W_ROWS,
    W_SPEED,
    W_TANGENT,
    W_VISC,
    WIDTH,
    ContactSystem,
    Data,
    IntArray,
    Iterate,
    Levels,
    NodeIndex,
    Problem,
    RecordArray,
    Settings,
)
from fingertip_sim.model.tiers.surface.nonsmooth_gs import (
    ANDERSON,
    COARSE_MIN,
    GHOST_ENERGY,
    Options,
    gauss_seidel,
)
from fingertip_sim.model.tiers.surface.solver import (
    SurfaceSolver,
)

# the names of the module this package replaced, and the stages' public names
__all__ = [
    "ANDERSON",
    "CARRY",
    "COARSE_MIN",
    "GHOST_ENERGY",
    "N_AREA",
    "N_GAP",
    "N_KN",
    "N_KT",
    "N_L0",
    "N_MASS",
    "N_X",
    "N_Y",
    "O_DISP",
    "O_FN",
    "O_FRICTION",
    "O_POS",
    "SOLVER_STATS",
    "S_ANCHOR",
    "S_DROOT",
    "S_E0",
    "S_FRIC",
    "S_OFFV",
    "S_P",
    "S_RHO",
    "S_ROOT",
    "S_ROWS",
    "S_RPREV",
    "S_V",
    "S_VOLD",
    "T_CONTACT_AREA",
    "T_FORCE",
    "T_INERTIA",
    "T_KINETIC",
    "T_MOMENT",
    "T_N_STICK",
    "T_STICK_AREA",
    "WIDTH",
    "W_FK",
    "W_FN",
    "W_FS",
    "W_GX",
    "W_GY",
    "W_KC",
    "W_LIMIT",
    "W_ROWS",
    "W_SPEED",
    "W_TANGENT",
    "W_VISC",
    "ActiveSetReference",
    "CoarseLevels",
    "ContactMatrices",
    "ContactSurface",
    "ContactSystem",
    "Data",
    "FingerpadMesh",
    "IntArray",
    "Iterate",
    "Levels",
    "MembraneBlocks",
    "MeshPattern",
    "NodeIndex",
    "Options",
    "Pose",
    "PrefixMembrane",
    "Problem",
    "RecordArray",
    "Settings",
    "SurfaceSolver",
    "System",
    "advance",
    "build_system",
    "check_dt",
    "check_finite",
    "check_stage",
    "check_width",
    "clear_coarse_cache",
    "coarse_correct",
    "gauss_seidel",
    "off_diagonal_scale",
]
