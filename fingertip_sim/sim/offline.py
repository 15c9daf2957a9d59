"""Running scenes offline, without ROS: scene timeline -> virtual stage -> contact model -> TimeSeries.

The same ``Scene``, ``ScenePlayer`` and ``Stage`` the node plays in CI mode, stepped on simulated time
with the model's normal force fed back to the stage (force control). An *experiment* file bundles
one or more runs (a scene plus model overrides each) with the figures to draw from them; a plain
scene file is an experiment of one run. Experiments live in ``config/experiments/``.

Experiment YAML::

    name: seed000_fig6a
    description: friction vs displacement at three speeds
    dt: 1.0e-3                     # s, physics step
    model: {tier: surface}         # FingertipConfig overrides for every run
    snapshot_every: 10             # keep per-node arrays every n steps (stick maps, trajectories)
    figures: [friction_displacement]
    runs:
      - {label: "1 mm/s", scene: slide_1mm_s}            # a scene name, path, or an inline scene mapping
      - {label: "20 mm/s", scene: slide_20mm_s, model: {viscosity: 100.0}}
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Iterator, Mapping
from pathlib import Path
from typing import Any

from fingertip_sim.model.config import FingertipConfig
from fingertip_sim.model.fingertip import Fingertip
from fingertip_sim.model.params import ConfigError, replace_validated
from fingertip_sim.model.state import ContactState, StageInput
from fingertip_sim.model.timeseries import TimeSeries, simulate
from fingertip_sim.sim.plate import plate_refusal
from fingertip_sim.sim.safe_yaml import YamlFileError, load_yaml_file
from fingertip_sim.sim.scene import Scene, SceneError, ScenePlayer, load_scene, parse_scene
from fingertip_sim.sim.stage import Stage, StageConfig

FIGURES = ("friction_displacement", "hysteresis", "stick_map", "node_trajectories", "timeline")
EXPERIMENT_KEYS = {"name", "description", "dt", "model", "snapshot_every", "figures", "runs"}


@dataclasses.dataclass(frozen=True)
class Run:
    label: str
    scene: Scene
    config: FingertipConfig


@dataclasses.dataclass(frozen=True)
class Experiment:
    name: str
    description: str
    dt: float
    snapshot_every: int | None
    figures: tuple[str, ...]
    runs: tuple[Run, ...]


class _Fed:
    """The model, remembering its last wrench for the stage's force control and the held plate of load mode."""

    def __init__(self, model: Fingertip) -> None:
        self.model = model
        self.normal_force = 0.0
        self.planar = (0.0, 0.0, 0.0)

    def step(self, stage: StageInput, dt: float) -> ContactState:
        s = self.model.step(stage, dt)
        self.normal_force = s.normal_force
        self.planar = (float(s.force[0]), float(s.force[1]), s.torque_z)
        return s


def _stage_inputs(scene: Scene, stage: Stage, fed: _Fed, dt: float, n_steps: int) -> Iterator[StageInput]:
    player = ScenePlayer(scene)
    for k in range(n_steps):
        player.apply(stage, k * dt)
        yield stage.step(dt, fed.normal_force, fed.planar)


def run_scene(
    config: FingertipConfig,
    scene: Scene,
    *,
    dt: float,
    stage_config: StageConfig | None = None,
    snapshot_every: int | None = None,
    progress: Callable[[int], None] | None = None,
) -> TimeSeries:
    """Play ``scene`` on a fresh model of ``config``; one row per physics step of ``dt`` seconds."""
    if not (math.isfinite(dt) and dt > 0):
        raise ValueError(f"dt = {dt!r} s must be finite and > 0")
    model = Fingertip(config)
    stage = Stage(stage_config, max_depth=model.max_depth, max_orientation=model.max_orientation,
                  yaw_refusal=model.yaw_refusal)
    c = stage.config
    k_xy, k_yaw = model.stuck_stiffness()
    yaw = model.yaw_refusal is None  # else the plate's yaw is held: only its slide couples
    stage.plate_refusal = plate_refusal(c.plate_mass, c.plate_yaw_inertia, (k_xy, k_yaw if yaw else 0.0), dt,
                                        math.hypot(c.travel_x, c.travel_y) if yaw else 0.0)
    scene.check(stage)
    fed = _Fed(model)
    n_steps = max(1, round(scene.duration / dt))
    return simulate(
        fed,
        _stage_inputs(scene, stage, fed, dt, n_steps),
        dt,
        n_steps=n_steps,
        snapshot_every=snapshot_every,
        progress=progress,
    )


def _overrides(base: FingertipConfig, changes: Any, where: str) -> FingertipConfig:
    if changes is None:
        return base
    if not isinstance(changes, Mapping):
        raise ConfigError(f"{where}: model must be a mapping of FingertipConfig fields")
    return replace_validated(base, prefix="model.", **dict(changes))  # type: ignore[no-any-return]


def _scene_of(spec: Any, where: str) -> Scene:
    if isinstance(spec, str):
        return load_scene(spec)
    if isinstance(spec, Mapping):
        return parse_scene(spec, where)
    raise SceneError(f"{where}: scene must be a scene name, a path or an inline scene mapping")


def load_experiment(path: str | Path, base: FingertipConfig | None = None) -> Experiment:
    """An experiment from a YAML file; a plain scene file becomes an experiment of one run."""
    p = Path(path)
    try:
        data = load_yaml_file(p, "experiment file")  # bounded: size, UTF-8, alias expansion, depth
    except YamlFileError as e:
        raise SceneError(str(e)) from None
    base = base or FingertipConfig()
    if isinstance(data, Mapping) and "runs" not in data:
        scene = parse_scene(data, p.stem)
        return Experiment(scene.name, scene.description, 1e-3, 10, FIGURES, (Run(scene.name, scene, base),))
    if not isinstance(data, Mapping):
        raise SceneError(f"experiment file {p}: must be a mapping")
    unknown = set(data) - EXPERIMENT_KEYS
    if unknown:
        raise SceneError(f"experiment file {p}: unknown keys {sorted(unknown)}")
    name = str(data.get("name", p.stem))
    common = _overrides(base, data.get("model"), f"{p}: model")
    figures = tuple(data.get("figures", FIGURES))
    for f in figures:
        if f not in FIGURES:
            raise SceneError(f"{p}: figure {f!r} is not one of {', '.join(FIGURES)}")
    runs = []
    for i, r in enumerate(data.get("runs") or []):
        where = f"{p}: runs[{i}]"
        if not isinstance(r, Mapping) or "scene" not in r:
            raise SceneError(f"{where}: each run needs a scene")
        runs.append(
            Run(str(r.get("label", i)), _scene_of(r["scene"], where), _overrides(common, r.get("model"), where))
        )
    if not runs:
        raise SceneError(f"{p}: runs is empty")
    dt = float(data.get("dt", 1e-3))
    if not (math.isfinite(dt) and 0 < dt <= 0.1):
        raise SceneError(f"{p}: dt = {dt!r} s must be in (0, 0.1]")
    every = data.get("snapshot_every", 10)
    return Experiment(name, str(data.get("description", "")), dt, int(every) if every else None, figures, tuple(runs))
