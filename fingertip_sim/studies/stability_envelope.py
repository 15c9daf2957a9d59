"""The stability envelope: every tier at the extremes of its parameter and input ranges.

Each cell changes one thing from a base scene (hemisphere, 1 mm depth, sliding) to an extreme:
stiffness, friction, viscosity, depth, stage speed, a reversal every step, the time step, one
contact node or ten thousand; and the yaw axis: twists about the plate normal (alone, reversing
every step, with a slide, at a long step, with rubber friction). A cell passes for a tier when
every step is finite, the tangential force never exceeds the friction limit, and the contact never
creates energy: from the end of the press on, the stage's work (trapezoidal, exact for the elastic
branches; the torque's about the yaw axis included) is at least the change in the stored elastic
energy, within round-off. A tier may instead refuse a cell with an error that says why (an explicit
tier naming its largest stable dt): that is a clear answer, not garbage.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
from collections.abc import Callable, Sequence

import numpy as np

from fingertip_sim.model.config import FingertipConfig
from fingertip_sim.model.fingertip import Fingertip
from fingertip_sim.model.params import ConfigError
from fingertip_sim.model.state import ContactState, FloatArray, StageInput
from fingertip_sim.model.tiers.seed import UnstableStepError, too_many_substeps
from fingertip_sim.model.timeseries import TimeSeries, simulate
from fingertip_sim.sim.plate import stable_mass
from fingertip_sim.sim.stage import LOAD_KINDS, Stage, StageConfig

# Relative round-off allowance of the energy balance and of the friction limit.
ENERGY_RTOL = 1e-7
LIMIT_RTOL = 1e-9


@dataclasses.dataclass(frozen=True)
class Cell:
    """One extreme: configuration changes and the base motion to drive."""

    name: str
    changes: dict[str, object] = dataclasses.field(default_factory=dict)
    depth: float | None = None  # None: 1 mm, or the radius fraction given by depth_fraction
    depth_fraction: float | None = None  # depth as a fraction of the shape's max depth
    speed: float = 5e-3  # [m/s]
    dt: float = 1e-3  # [s]
    reverse_every_step: bool = False
    twist: float = 0.0  # [rad/s] the base's yaw rate about the plate normal through its axis
    press_steps: int = 20
    steps: int = 200  # motion steps after the press
    # load mode (a held plate) when ``load`` is set: the load's force as a multiple of mu_s N at the press
    # (``load_newtons``: in newtons instead), its torque as a multiple of mu_s N times the contact radius
    load: float | None = None
    load_newtons: float | None = None
    load_torque: float = 0.0
    plate_mass_factor: float | None = None  # the plate's mass (and inertia) as a multiple of the lightest stable one
    plate_damping: float | None = None  # [N s/m] (and the yaw's, scaled) instead of the default


@dataclasses.dataclass
class Outcome:
    cell: str
    tier: str
    status: str  # "ok", "refused", "FAIL"
    detail: str
    limit_ratio: float = math.nan  # max |F_t| / friction limit
    energy_margin: float = math.nan  # min (W_stage - dE) / scale (>= -ENERGY_RTOL passes)


# Tiers too slow for the whole matrix at the base scene: (coarsest node spacing [m], most motion steps,
# most sub-steps per step). The explicit seed tier sub-steps at ~1e-7 s, so its cells run on a coarse mesh
# and a short motion, and a step that would need more sub-steps is refused with its largest stable dt.
BUDGET: dict[str, tuple[float, int, int]] = {"seed": (2.0e-3, 40, 40_000)}


# The convergence window of a budgeted tier [s]: the 20 ms press and 60 ms of slide.
BUDGET_WINDOW = 0.08


def parse_tier(spec: str) -> tuple[str, dict[str, float]]:
    """``"surface[surface_tolerance=1e-6]"`` -> ("surface", {"surface_tolerance": 1e-6}): a tier with settings."""
    if "[" not in spec:
        return spec, {}
    tier, _, rest = spec.partition("[")
    changes = {}
    for item in rest.rstrip("]").split(","):
        key, _, value = item.partition("=")
        changes[key.strip()] = float(value)
    return tier, changes


def base_config(tier_spec: str, node_spacing: float) -> FingertipConfig:
    tier, changes = parse_tier(tier_spec)
    config = FingertipConfig(tier=tier, node_spacing=node_spacing)
    if tier in BUDGET:
        spacing, _, substeps = BUDGET[tier]
        config = dataclasses.replace(config, node_spacing=max(node_spacing, spacing), seed_max_substeps=substeps)
    return dataclasses.replace(config, **changes)  # type: ignore[arg-type]


def cells(full: bool, steps: int | None = None) -> list[Cell]:
    """The matrix: `full` is the envelope of `fingertip-sim stability`, else the small set the tests run;
    ``steps`` overrides the motion steps per cell."""
    steps = steps or (2000 if full else 150)
    c = [
        Cell("E = 1e3 Pa", {"youngs_modulus": 1e3}, steps=steps),
        Cell("E = 1e9 Pa", {"youngs_modulus": 1e9}, steps=steps),
        Cell("mu = 0", {"mu_static": 0.0, "mu_kinetic": 0.0}, steps=steps),
        Cell("mu = 10", {"mu_static": 10.0, "mu_kinetic": 10.0}, steps=steps),
        Cell("viscosity = 0", {"viscosity": 0.0}, steps=steps),
        Cell("viscosity = 1e6 Pa s", {"viscosity": 1e6}, steps=steps),
        Cell("depth = 0", depth=0.0, steps=steps),
        Cell("depth = 1e-9 m", depth=1e-9, steps=steps),
        Cell("depth = max/2", depth_fraction=0.5, steps=steps),
        Cell("depth = max (0.99 R)", depth_fraction=1.0, steps=steps),  # Fingertip.max_depth, the stage limit
        Cell("speed = 0", speed=0.0, steps=steps),
        Cell("speed = 1e-9 m/s", speed=1e-9, steps=steps),
        Cell("speed = 1 m/s", speed=1.0, steps=steps),
        Cell("reversal every step", reverse_every_step=True, steps=steps),
        Cell("dt = 1e-6 s", dt=1e-6, steps=steps),
        Cell("dt = 1e-2 s", dt=1e-2, steps=steps),
        Cell("rubber friction", {"friction_law": "rubber"}, steps=steps),
        # the yaw axis: 5 rad/s passes gross slip (~0.7 mu rad at 1 mm) within the 300 steps of the bench
        Cell("twist 5 rad/s", speed=0.0, twist=5.0, steps=steps),
        Cell("twist, reversal every step", speed=0.0, twist=5.0, reverse_every_step=True, steps=steps),
        Cell("slide + twist 1 rad/s", twist=1.0, steps=steps),
        Cell("twist, dt = 1e-2 s", speed=0.0, twist=5.0, dt=1e-2, steps=steps),
        Cell("twist, rubber friction", {"friction_law": "rubber"}, speed=0.0, twist=5.0, steps=steps),
        # load mode: the plate held below the friction limit, pushed past it, shaken, twisted, light, undamped
        Cell("load 0.6 mu N, held plate", load=0.6, steps=steps),
        Cell("load 1.5 mu N, plate slides", load=1.5, steps=steps),
        Cell("load reversed every step", load=0.9, reverse_every_step=True, steps=steps),
        Cell("load + torque", load=0.4, load_torque=0.4, steps=steps),
        Cell("lightest stable plate", load=0.9, plate_mass_factor=1.0, steps=steps),
        Cell("undamped plate", load=0.9, plate_damping=0.0, steps=steps),
        Cell("load 50 N (stage.max_load)", load=0.0, load_newtons=50.0, steps=steps),
    ]
    if full:
        c.append(Cell("one contact node", depth=1e-9, steps=steps))
        c.append(Cell("10,000 contact nodes", {"node_spacing": 0.079e-3}, steps=200))
        c.append(Cell("E = 1e9 Pa, dt = 1e-2 s", {"youngs_modulus": 1e9}, dt=1e-2, steps=steps))
    return c


def motion(cell: Cell, depth: float) -> list[StageInput]:
    """Press in ``press_steps`` steps, then move at ``cell.speed`` and twist at ``cell.twist`` (reversing every step
    if asked)."""
    out = [StageInput(depth=depth * (i + 1) / cell.press_steps) for i in range(cell.press_steps)]
    x = psi = 0.0
    for k in range(cell.steps):
        sign = -1.0 if cell.reverse_every_step and k % 2 else 1.0
        v = cell.speed * sign
        x += v * cell.dt
        if cell.twist == 0.0:
            out.append(StageInput(depth=depth, x=x, vx=v))
            continue
        w = cell.twist * sign
        psi += w * cell.dt
        out.append(StageInput(depth=depth, x=x, vx=v, psi=psi, omega=w))
    return out


def friction_limit(config: FingertipConfig, normal: np.ndarray) -> np.ndarray:
    """An upper bound of the total tangential force for the configured law (viscous part excluded)."""
    if config.friction_law == "rubber":
        # sum_i K sigma_i^(2/3) A_i / A^(1/3) <= K N^(2/3) by Jensen (the 2/3 power is concave)
        return np.asarray(config.rubber_k * np.maximum(normal, 0.0) ** (2.0 / 3.0))
    return np.asarray(config.mu_static * np.maximum(normal, 0.0))


def energy_margin(
    ts: TimeSeries,
    energy: np.ndarray,
    start: int,
    inertia: np.ndarray | None = None,
    stage_work: np.ndarray | None = None,
    spin: np.ndarray | None = None,
) -> float:
    """min over steps of (stage work - stored energy change) / scale, from step ``start`` on.

    ``inertia`` (K, 3): the sum of m a of a tier's moving masses, which the stage's force includes
    (``ContactState.inertial_force``); ``energy`` then counts their kinetic energy too. ``stage_work`` (K,):
    the stage's cumulative work as the tier integrates it between steps (an explicit tier's sub-steps, see
    ``_Checked``); without it the work is the trapezoidal rule on the base's force at the steps, and on its torque
    about the yaw axis times ``_chord`` of the yaw step. ``spin`` (K,): the moment of the masses' m a about that axis
    (``ContactState.inertial_torque``), which the base's torque includes.
    """
    if stage_work is not None:
        work = stage_work[start:] - stage_work[start]
    else:
        f = -ts.force  # the stage pushes the base with minus the plate's force (plus the masses' inertia)
        if inertia is not None:
            f = f + inertia
        dx = np.diff(ts.stage[start:, 1:3], axis=0)
        f_mid = 0.5 * (f[start:-1, :2] + f[start + 1 :, :2])
        steps = np.einsum("ij,ij->i", f_mid, dx)
        dpsi = np.diff(ts.stage[start:, 6])
        if np.any(dpsi != 0.0):  # the base twists against minus the plate's torque about the yaw axis
            t = -ts.moment[:, 2] if spin is None else spin - ts.moment[:, 2]
            steps = steps + 0.5 * (t[start:-1] + t[start + 1 :]) * dpsi * _chord(dpsi)
        work = np.concatenate([[0.0], np.cumsum(steps)])
    de = energy[start:] - energy[start]
    scale = max(float(np.max(np.abs(energy[start:]))), float(np.max(np.abs(work))), 1e-300)
    return float(np.min(work - de) / scale)


def _chord(h: FloatArray) -> FloatArray:
    """tan(h/2) / (h/2): what makes the trapezoidal rule over a yaw step h exact for the elastic branch, where every
    stuck spring's torque about the axis (root turned rigidly, anchor fixed) is a sinusoid of psi, as is their sum."""
    half = 0.5 * h
    safe = np.where(half != 0.0, half, 1.0)
    return np.asarray(np.where(half != 0.0, np.tan(safe) / safe, 1.0))


class _Checked:
    """The model, stopping at the first non-finite output and keeping the stored energy of each step.

    A tier that integrates the stage's work itself (``work``, the seed tier's RK6 quadrature of the base's
    power over its sub-steps) has it recorded too: its nodes oscillate at the sub-step's rate (the undamped
    cantilever mode), which the force sampled once per dt aliases, so a trapezoidal rule on those samples
    does not measure its work (measured: 96 % off with mu = 0, while both agree to 2e-7 when the contact is
    damped, test/model/test_seed_energy.py).
    """

    def __init__(self, model: Fingertip) -> None:
        self.model = model
        self.energies: list[float] = []
        self.inertia: list[FloatArray] = []
        self.spin: list[float] = []
        self.work: list[float] = []

    def step(self, stage: StageInput, dt: float) -> ContactState:
        s = self.model.step(stage, dt)
        if not s.is_finite():
            raise FloatingPointError(f"non-finite output at {stage}")
        self.energies.append(s.elastic_energy + s.kinetic_energy)
        self.inertia.append(np.zeros(3) if s.inertial_force is None else s.inertial_force)
        self.spin.append(s.inertial_torque)
        work = getattr(self.model.solver, "work", None)
        if isinstance(work, float):
            self.work.append(work)
        return s

    def stage_work(self) -> np.ndarray | None:
        """The tier's own cumulative stage work per step, if it reports one at every step."""
        return np.asarray(self.work) if self.work and len(self.work) == len(self.energies) else None


def run_cell(cell: Cell, tier: str, node_spacing: float) -> Outcome:
    """Run one cell on one tier (a tier name, or a spec with settings, see ``parse_tier``) and judge it."""
    budget = BUDGET.get(parse_tier(tier)[0])
    asked = cell.changes.get("node_spacing")
    if budget is not None and isinstance(asked, float) and asked < budget[0]:
        return _beyond_spacing(cell, tier, node_spacing, budget[0])
    if budget is not None:
        cell = dataclasses.replace(cell, steps=min(cell.steps, budget[1]))
    try:
        config = dataclasses.replace(base_config(tier, node_spacing), **cell.changes)  # type: ignore[arg-type]
        model = Fingertip(config)
    except ConfigError as exc:
        return Outcome(cell.name, tier, "refused", f"configuration: {exc}")
    if cell.load is not None:
        try:
            return _run_load_cell(cell, tier, config, model)
        except UnstableStepError as exc:
            return _unstable(cell, tier, exc)
        except (ConfigError, ValueError, RuntimeError) as exc:
            return Outcome(cell.name, tier, "refused", str(exc))
    depth = cell_depth(cell, model)
    checked = _Checked(model)
    try:
        ts = simulate(checked, motion(cell, depth), cell.dt)
    except FloatingPointError as exc:
        return Outcome(cell.name, tier, "FAIL", str(exc))
    except UnstableStepError as exc:
        return _unstable(cell, tier, exc)
    except (ValueError, RuntimeError) as exc:
        return Outcome(cell.name, tier, "refused", str(exc))
    limit = friction_limit(config, ts.normal)
    tangential = ts.friction
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = np.where(limit > 0, tangential / limit, np.where(tangential > 0, np.inf, 0.0))
    limit_ratio = float(np.max(ratio)) if ratio.size else 0.0
    energy = np.asarray(checked.energies)
    inertia = np.asarray(checked.inertia)
    ok = np.all(np.isfinite(energy))
    spin = np.asarray(checked.spin)
    margin = energy_margin(ts, energy, cell.press_steps - 1, inertia, checked.stage_work(), spin) if ok else math.nan
    return _verdict(cell, tier, limit_ratio, margin)


def _verdict(cell: Cell, tier: str, limit_ratio: float, margin: float) -> Outcome:
    """ok, or FAIL naming what broke: the friction limit exceeded, or energy created (or not reported)."""
    problems = []
    if limit_ratio > 1.0 + LIMIT_RTOL:
        problems.append(f"friction limit exceeded (|F_t|/limit = {limit_ratio:.6g})")
    if math.isnan(margin):
        problems.append("elastic energy not reported")
    elif margin < -ENERGY_RTOL:
        problems.append(f"energy created (margin {margin:.3g})")
    return Outcome(cell.name, tier, "FAIL" if problems else "ok", "; ".join(problems), limit_ratio, margin)


def _run_load_cell(cell: Cell, tier: str, config: FingertipConfig, model: Fingertip) -> Outcome:
    """A load cell (see ``Cell.load``): finite, within the friction limit, and the load's work on the plate at
    least the plate's kinetic plus the fingertip's stored (elastic and kinetic) energy, from the press's end on."""
    yaw = model.yaw_refusal is None
    base = StageConfig(max_speed_z=1.0, max_accel_z=100.0)
    if cell.plate_mass_factor is not None:
        k_xy, k_yaw = model.stuck_stiffness()
        k_yaw += k_xy * math.hypot(base.travel_x, base.travel_y) ** 2  # about the plate's reference point
        base = dataclasses.replace(base, plate_mass=max(stable_mass(k_xy, cell.dt) * cell.plate_mass_factor, 1e-3),
                                   plate_yaw_inertia=max(stable_mass(k_yaw, cell.dt) * cell.plate_mass_factor, 1e-7))
    if cell.plate_damping is not None:
        base = dataclasses.replace(base, plate_damping=cell.plate_damping, plate_yaw_damping=cell.plate_damping * 1e-4)
    stage = Stage(base, max_depth=model.max_depth, max_orientation=model.max_orientation, yaw_refusal=model.yaw_refusal)
    checked = _Checked(model)
    stage.command("depth", cell_depth(cell, model))
    state = checked.step(stage.step(cell.dt), cell.dt)
    for _ in range(10_000):  # until the press has arrived and rests
        if stage.state.depth == stage.state.depth_target and stage.state.vz == 0.0:
            break
        state = checked.step(stage.step(cell.dt, state.normal_force), cell.dt)
    force = (cell.load_newtons if cell.load_newtons is not None
             else (cell.load or 0.0) * config.mu_static * state.normal_force)
    radius = math.sqrt(max(state.contact_area, 0.0) / math.pi)
    torque = cell.load_torque * config.mu_static * state.normal_force * radius if yaw else 0.0
    start = len(checked.energies) - 1
    plate = stage.plate
    work, last = [0.0], (plate.x, plate.y, plate.yaw)
    kinetic, normals, tangential = [plate.kinetic_energy], [state.normal_force], [float(np.hypot(*state.force[:2]))]
    try:
        for k in range(cell.steps):
            sign = -1.0 if cell.reverse_every_step and k % 2 else 1.0
            load = (sign * force * 0.8, sign * force * 0.6, sign * torque)  # an oblique load
            for kind, value in zip(LOAD_KINDS, load, strict=True):
                stage.command(kind, value)
            planar = (float(state.force[0]), float(state.force[1]), state.torque_z)
            state = checked.step(stage.step(cell.dt, state.normal_force, planar), cell.dt)
            pose = (plate.x, plate.y, plate.yaw)
            work.append(work[-1] + sum(f * (b - a) for f, a, b in zip(load, last, pose, strict=True)))
            last = pose
            kinetic.append(plate.kinetic_energy)
            normals.append(state.normal_force)
            tangential.append(float(np.hypot(*state.force[:2])))
    except FloatingPointError as exc:
        return Outcome(cell.name, tier, "FAIL", str(exc))
    energy = np.asarray(checked.energies[start:]) + np.asarray(kinetic)
    limit = friction_limit(config, np.asarray(normals))
    t = np.asarray(tangential)
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = np.where(limit > 0, t / limit, np.where(t > 0, np.inf, 0.0))
    limit_ratio = float(np.max(ratio))
    w = np.asarray(work)
    scale = max(float(np.max(np.abs(energy - energy[0]))), float(np.max(np.abs(w))), 1e-300)
    margin = float(np.min(w - (energy - energy[0])) / scale) if np.all(np.isfinite(energy)) else math.nan
    return _verdict(cell, tier, limit_ratio, margin)


def cell_depth(cell: Cell, model: Fingertip) -> float:
    if cell.depth is not None:
        return cell.depth
    if cell.depth_fraction is not None:
        return cell.depth_fraction * model.max_depth
    return 1e-3


def _unstable(cell: Cell, tier: str, exc: UnstableStepError) -> Outcome:
    """An explicit tier's refusal, as what a user gets: with the default ``seed_max_substeps`` a step the bench
    budget refuses may run (sub-stepped, not verified here), or the user gets the same error."""
    default = FingertipConfig().seed_max_substeps
    if exc.substeps == 0:  # sub-stepping off: the error is what anyone gets
        return Outcome(cell.name, tier, "refused", str(exc))
    if exc.substeps <= default:
        return Outcome(
            cell.name,
            tier,
            "not run",
            f"beyond the bench budget: a step needs {exc.substeps} sub-steps (the largest stable dt is "
            f"{exc.max_dt:.3g} s, set by {exc.cause}), above the {BUDGET[parse_tier(tier)[0]][2]} the bench "
            f"allows; with the default seed_max_substeps = {default} a user gets it sub-stepped (unverified)",
        )
    err = too_many_substeps(exc.dt, exc.max_dt, exc.substeps, default, exc.cause)
    return Outcome(cell.name, tier, "refused", f"{err} (with the default seed_max_substeps)")


def _beyond_spacing(cell: Cell, tier: str, node_spacing: float, coarsest: float) -> Outcome:
    """A cell finer than an explicit tier's bench mesh: not run, but what its first sliding step would take is
    known before integrating anything (the tier sizes its sub-steps first), so say that."""
    config = dataclasses.replace(base_config(tier, node_spacing), **cell.changes, seed_max_substeps=1)  # type: ignore[arg-type]
    model = Fingertip(config)
    depth = cell_depth(cell, model)
    needs = f"beyond this tier's bench budget (spacing < {coarsest:g} m)"
    try:
        model.step(StageInput(depth=depth, x=cell.speed * cell.dt, vx=cell.speed), cell.dt)
    except UnstableStepError as exc:
        default = FingertipConfig().seed_max_substeps
        needs += f": a sliding step needs {exc.substeps} sub-steps (largest stable dt {exc.max_dt:.3g} s, set by "
        needs += f"{exc.cause}); "
        if exc.substeps <= default:
            needs += f"with the default seed_max_substeps = {default} a user gets it sub-stepped (unverified)"
        else:
            needs += f"a user gets {too_many_substeps(exc.dt, exc.max_dt, exc.substeps, default, exc.cause)}"
    return Outcome(cell.name, tier, "not run", needs)


def convergence(tier: str, node_spacing: float, dts: Sequence[float] = (2e-3, 1e-3, 5e-4, 2.5e-4)) -> list[float]:
    """RMS differences of the friction curve between successive halvings of dt (they should shrink).

    RMS, not max: a node's static-to-kinetic switch is an event whose time moves by up to a step, so the
    pointwise difference near it does not shrink with dt, while its share of the curve does.
    """
    curves = []
    # a budgeted (explicit) tier converges over a shorter window: past the press, into the slide
    t_end = BUDGET_WINDOW if parse_tier(tier)[0] in BUDGET else 0.4
    for dt in dts:
        cell = Cell("convergence", dt=dt, press_steps=max(1, round(0.02 / dt)), steps=round(t_end / dt))
        model = Fingertip(base_config(tier, node_spacing))
        ts = simulate(model, motion(cell, 1e-3), dt)
        curves.append((ts.t, ts.friction))
    t_fine = curves[-1][0]
    grid = t_fine[t_fine >= 0.03]  # the finest run's own steps: a coarse grid aliases the slip events
    sampled = [np.interp(grid, t, f) for t, f in curves]
    return [float(np.sqrt(np.mean((a - b) ** 2))) for a, b in itertools.pairwise(sampled)]


def run_matrix(
    tiers: Sequence[str],
    *,
    full: bool,
    node_spacing: float,
    steps: int | None = None,
    progress: Callable[[str], None] | None = None,
) -> list[Outcome]:
    out = []
    for cell in cells(full, steps):
        for tier in tiers:
            if progress is not None:
                progress(f"{cell.name} / {tier}")
            out.append(run_cell(cell, tier, node_spacing))
    return out
