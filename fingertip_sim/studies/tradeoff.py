"""The speed-accuracy trade: every tier across node spacings and time steps, against a converged reference.

For each scene (hemisphere and cylinder: press, slide past gross slip, reverse) and configuration
(tier, node spacing, dt) it measures the cost (wall seconds per simulated second on one core, median
of repeats, and the per-step time) and the error against the finest ``surface`` run: relative L2 of the
friction-force curve and of the stick-ratio curve, and the relative error of the stage displacement at
gross slip. The Pareto front of error against cost is what the named presets are chosen from.

Cost is that of the path offline users get: ``simulate`` on the prescribed motion as a (K, 6) array,
which is the tier's batch kernel (``Fingertip.run``) where it has one; building the motion is not
timed. ``per_step_costs`` also times the same run stepped from Python (``Fingertip.step`` in a loop,
what the ROS node and a MuJoCo user's ``mj_step`` loop do).
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable, Iterable, Sequence

import numpy as np

from fingertip_sim.model.config import FingertipConfig
from fingertip_sim.model.fingertip import Fingertip
from fingertip_sim.model.state import FloatArray, Phase, StageInput
from fingertip_sim.model.timeseries import TimeSeries, press_slide_profile, simulate, stage_array


@dataclasses.dataclass(frozen=True)
class Scene:
    """A press-slide-reverse scene; distances are multiples of the lumped tier's gross-slip displacement."""

    name: str
    shape: str
    depth: float = 1.0e-3  # [m]
    speed: float = 5.0e-3  # [m/s], Ho & Hirai's validation speed
    press_time: float = 0.05  # [s]
    slide_factor: float = 1.5  # slide distance / gross-slip displacement
    reverse_factor: float = 0.5  # reverse distance / gross-slip displacement

    def config(self, **changes: object) -> FingertipConfig:
        return dataclasses.replace(FingertipConfig(shape=self.shape), **changes)  # type: ignore[arg-type]


SCENES: tuple[Scene, ...] = (Scene("hemisphere", "hemisphere"), Scene("cylinder", "cylinder"))


@dataclasses.dataclass(frozen=True)
class Variant:
    tier: str
    node_spacing: float  # [m]
    dt: float  # [s]
    tolerance: float | None = None  # the surface tier's surface_tolerance (None: its default)

    @property
    def label(self) -> str:
        tol = "" if self.tolerance is None else f" tol={self.tolerance:g}"
        return f"{self.tier} h={self.node_spacing * 1e3:.3g}mm dt={self.dt:g}s{tol}"

    @property
    def settings(self) -> dict[str, object]:
        """The config fields this variant sets."""
        out: dict[str, object] = {"tier": self.tier, "node_spacing": self.node_spacing}
        if self.tolerance is not None:
            out["surface_tolerance"] = self.tolerance
        return out


@dataclasses.dataclass
class Measurement:
    scene: str
    variant: Variant
    n_contact: int  # contact nodes at full depth
    steps: int
    wall_per_sim_s: float  # median over repeats [s/s]
    step_us: float  # median per-step time [us]
    friction_error: float  # relative L2 vs reference
    stick_error: float  # relative L2 vs reference
    gross_slip_error: float  # relative error of the displacement at gross slip (nan if never reached)
    gross_slip_x: float  # [m]

    @classmethod
    def cost_only(cls, scene: str, variant: Variant, n_contact: int, steps: int, step_us: float) -> Measurement:
        """A configuration whose cost was sampled over a few steps; its accuracy is not measured."""
        nan = math.nan
        return cls(scene, variant, n_contact, steps, step_us * 1e-6 / variant.dt, step_us, nan, nan, nan, nan)


def gross_slip_displacement(ts: TimeSeries) -> float:
    """Stage displacement at the first step in gross slip (nan if the run never got there)."""
    idx = np.flatnonzero(ts.phase == int(Phase.GROSS_SLIP))
    return float(ts.stage[idx[0], 1]) if idx.size else math.nan


def relative_l2(t: FloatArray, y: FloatArray, t_ref: FloatArray, y_ref: FloatArray) -> float:
    """||y - y_ref|| / ||y_ref|| with ``y`` interpolated onto the reference's time grid."""
    yi = np.interp(t_ref, t, y)
    den = float(np.linalg.norm(y_ref))
    return float(np.linalg.norm(yi - y_ref) / den) if den > 0 else math.nan


def lumped_gross_slip(scene: Scene) -> float:
    """The lumped tier's gross-slip displacement for the scene: the yardstick for its slide distance."""
    probe = press_slide_profile(
        depth=scene.depth, dt=1e-3, press_time=scene.press_time, speed=scene.speed, slide_distance=0.05
    )
    ts = simulate(Fingertip(scene.config(tier="lumped")), probe, 1e-3)
    s = gross_slip_displacement(ts)
    if not math.isfinite(s):
        raise RuntimeError(f"scene {scene.name}: the lumped tier never reached gross slip within 50 mm")
    return s


MIN_TIMED = 0.5  # [s] of timed runs per configuration, at least
MAX_REPEATS = 1000


def run_variant(
    scene: Scene, variant: Variant, slide: float, reverse: float, repeats: int
) -> tuple[TimeSeries, float, int]:
    """One configuration: its time series, the median wall time per run, and the contact-node count.

    With ``repeats`` > 1, a run shorter than ``MIN_TIMED`` / ``repeats`` is repeated until the runs add up to
    ``MIN_TIMED`` (at most ``MAX_REPEATS``): a lumped run of the bench scene takes ~0.2 ms, where a scheduler
    hiccup in three runs moved its median by a third (6350x real time in one bench run, 4790x in the next, the
    code unchanged)."""
    profile = press_slide_profile(
        depth=scene.depth,
        dt=variant.dt,
        press_time=scene.press_time,
        speed=scene.speed,
        slide_distance=slide,
        reverse_distance=reverse,
    )
    stages = stage_array(profile)
    config = scene.config(**variant.settings)
    walls: list[float] = []
    ts: TimeSeries | None = None
    while len(walls) < repeats or (repeats > 1 and sum(walls) < MIN_TIMED and len(walls) < MAX_REPEATS):
        model = Fingertip(config)
        t0 = time.perf_counter()
        ts = simulate(model, stages, variant.dt)
        walls.append(time.perf_counter() - t0)
    assert ts is not None
    return ts, float(np.median(walls)), int(Fingertip(config).bundle.n_in_contact(scene.depth))


def warm_up(tiers: Iterable[str]) -> None:
    """Compile every tier's kernels before anything is timed (numba caches make this cheap later)."""
    profile = press_slide_profile(
        depth=1e-3, dt=1e-3, press_time=0.01, speed=5e-3, slide_distance=1e-3, reverse_distance=5e-4
    )
    for tier in tiers:
        for shape in ("hemisphere", "cylinder"):
            model = Fingertip(FingertipConfig(shape=shape, tier=tier, node_spacing=2e-3))
            # a few steps compile every kernel; the explicit seed tier costs ~0.1 s per step even here
            simulate(model, profile[:12] if tier == "seed" else profile, 1e-3)


def measure_scene(
    scene: Scene,
    variants: Sequence[Variant],
    reference: Variant,
    *,
    repeats: int = 3,
    progress: Callable[[str], None] | None = None,
) -> list[Measurement]:
    """Measure every variant of one scene against the scene's reference variant."""
    s_star = lumped_gross_slip(scene)
    slide, reverse = scene.slide_factor * s_star, scene.reverse_factor * s_star
    ref_ts, _, _ = run_variant(scene, reference, slide, reverse, repeats=1)
    ref_slip = gross_slip_displacement(ref_ts)
    out = []
    for v in variants:
        if progress is not None:
            progress(f"{scene.name}: {v.label}")
        ts, wall, n_contact = run_variant(scene, v, slide, reverse, repeats)
        sim_time = float(ts.t[-1])
        slip = gross_slip_displacement(ts)
        out.append(
            Measurement(
                scene=scene.name,
                variant=v,
                n_contact=n_contact,
                steps=len(ts.t),
                wall_per_sim_s=wall / sim_time,
                step_us=wall / len(ts.t) * 1e6,
                friction_error=relative_l2(ts.t, ts.friction, ref_ts.t, ref_ts.friction),
                stick_error=relative_l2(ts.t, ts.stick_ratio, ref_ts.t, ref_ts.stick_ratio),
                gross_slip_error=abs(slip - ref_slip) / abs(ref_slip) if math.isfinite(slip * ref_slip) else math.nan,
                gross_slip_x=slip,
            )
        )
    return out


def pareto_front(points: Sequence[tuple[float, float]]) -> list[int]:
    """Indices of the points (cost, error) that no other point beats on both, sorted by cost."""
    order = sorted(range(len(points)), key=lambda i: (points[i][0], points[i][1]))
    front, best = [], math.inf
    for i in order:
        err = points[i][1]
        if err < best:
            front.append(i)
            best = err
    return front


# Cost against the node count: node spacings from ~100 to ~10,000 contact nodes at 1 mm depth, and the steps run
# before the timing (the press to 1 mm in 10 ms and the slide's first steps).
SCALING_SPACINGS = (0.79e-3, 0.5e-3, 0.35e-3, 0.25e-3, 0.18e-3, 0.125e-3, 0.079e-3)
SCALING_UNTIMED = 20


def scaling_stages(*, dt: float = 1e-3, steps: int = 400, speed: float = 5e-3) -> FloatArray:
    """The node-count scene: the hemisphere pressed to 1 mm in 10 ms, then slid at ``speed`` for ``steps`` steps."""
    return stage_array(
        press_slide_profile(depth=1e-3, dt=dt, press_time=0.01, speed=speed, slide_distance=steps * speed * dt)
    )


def scaling_study(
    tiers: Sequence[str], spacings: Sequence[float], *, dt: float = 1e-3, steps: int = 400, repeats: int = 3
) -> list[tuple[str, int, float]]:
    """Per-step cost (median, us) against the contact-node count, for the hemisphere at 1 mm depth, sliding."""
    out = []
    for tier in tiers:
        for h in spacings:
            config = FingertipConfig(tier=tier, node_spacing=h)
            stages = scaling_stages(dt=dt, steps=steps)
            walls = []
            for _ in range(repeats):
                model = Fingertip(config)
                simulate(model, stages[:SCALING_UNTIMED], dt)
                t0 = time.perf_counter()
                simulate(model, stages[SCALING_UNTIMED:], dt)
                walls.append((time.perf_counter() - t0) / (len(stages) - SCALING_UNTIMED))
            out.append((tier, int(Fingertip(config).bundle.n_in_contact(1e-3)), float(np.median(walls)) * 1e6))
    return out


def per_step_costs(
    config: FingertipConfig, profile: Sequence[StageInput], dt: float, *, repeats: int = 3
) -> tuple[float, float, int]:
    """Median per-step cost [us] of one run stepped from Python (``Fingertip.step`` in a loop) and through
    the batch path (``Fingertip.run`` on the run's array), and the contact-node count at the end."""
    stages = stage_array(profile)
    model = Fingertip(config)
    model.run(stages[:1], dt)  # kernels loaded before anything is timed
    stepped, batch = [], []
    for _ in range(repeats):
        model.reset()
        step = model.step
        t0 = time.perf_counter()
        for stage in profile:
            state = step(stage, dt)
        stepped.append((time.perf_counter() - t0) / len(profile))
        model.reset()
        t0 = time.perf_counter()
        model.run(stages, dt)
        batch.append((time.perf_counter() - t0) / len(profile))
    return float(np.median(stepped)) * 1e6, float(np.median(batch)) * 1e6, int(state.n_contact)


def sample_step_cost(
    config: FingertipConfig, dt: float, *, steps: int, speed: float = 5e-3, omega: float = 0.0
) -> tuple[float, int]:
    """Median per-step cost [us] over ``steps`` sliding steps after a 5-step press to 1 mm, and the node count;
    ``omega`` [rad/s]: the slide twists too (``with_yaw``).

    For tiers too slow to run whole scenes in a bench (the explicit ``seed`` tier sub-steps at its
    stability bound): the cost is measured, the accuracy is not.
    """
    profile = press_slide_profile(depth=1e-3, dt=dt, press_time=5 * dt, speed=speed, slide_distance=steps * speed * dt)
    if omega != 0.0:
        profile = with_yaw(profile, dt, omega=omega)
    model = Fingertip(config)
    for stage in profile[:5]:
        model.step(stage, dt)
    times = []
    for stage in profile[5:]:
        t0 = time.perf_counter()
        state = model.step(stage, dt)
        times.append(time.perf_counter() - t0)
    return float(np.median(times)) * 1e6, int(state.n_contact)


def loglog_slope(n: Sequence[float], cost: Sequence[float]) -> float:
    """Least-squares slope of log(cost) against log(n): 1 means linear growth."""
    slope, _ = np.polyfit(np.log(np.asarray(n, float)), np.log(np.asarray(cost, float)), 1)
    return float(slope)


def with_yaw(profile: Sequence[StageInput], dt: float, *, psi: float = 0.0, omega: float = 0.0) -> list[StageInput]:
    """``profile`` with the base yawed: held at ``psi`` throughout, or twisting at ``omega`` [rad/s] from the first
    step that moves in the plane (the slide's start) on."""
    out = []
    turned = psi
    moving = False
    for stage in profile:
        moving = moving or stage.x != 0.0 or stage.y != 0.0
        rate = omega if moving else 0.0
        turned += rate * dt
        out.append(dataclasses.replace(stage, psi=turned, omega=rate))
    return out


# The yaw cost's motions: the bench slide as it is, with the base held turned, and twisting as it slides (the rim
# then moves at about the slide's speed: 1 rad/s x 4.5 mm)
YAW_MOTIONS = {"no yaw": {}, "held at psi = 0.1 rad": {"psi": 0.1}, "twisting at 1 rad/s": {"omega": 1.0}}


def yaw_costs(
    tiers: Sequence[str], profile: Sequence[StageInput], dt: float, *, repeats: int, sampled: dict[str, int]
) -> list[tuple[str, str, float, float, int, int | None]]:
    """Per-step cost of each tier at its default configuration for each of ``YAW_MOTIONS`` of ``profile``: rows
    (tier, motion, stepped us, batch us, contact nodes, solver sweeps of the run) from ``per_step_costs``, or for
    the tiers in ``sampled`` (tier -> steps) ``sample_step_cost``'s median over that many sliding steps (batch nan);
    sweeps: the surface tier's Gauss-Seidel sweeps over one stepped run (``sweeps_total``), else None."""
    rows: list[tuple[str, str, float, float, int, int | None]] = []
    for tier in tiers:
        config = FingertipConfig(tier=tier)
        for name, yaw in YAW_MOTIONS.items():
            if tier in sampled:
                if "psi" in yaw:  # a held yaw costs what a twist does in these tiers: the state turned every step
                    continue
                us, n = sample_step_cost(config, dt, steps=sampled[tier], omega=yaw.get("omega", 0.0))
                rows.append((tier, name, us, math.nan, n, None))
                continue
            motion = with_yaw(profile, dt, **yaw)
            stepped, batch, n = per_step_costs(config, motion, dt, repeats=repeats)
            sweeps: int | None = None
            if tier == "surface":  # where the cost goes: the solve's sweeps, deterministic
                model = Fingertip(config)
                for stage in motion:
                    model.step(stage, dt)
                sweeps = int(getattr(model.solver, "sweeps_total"))  # noqa: B009 (not on the Solver protocol)
            rows.append((tier, name, stepped, batch, n, sweeps))
    return rows
