"""Scripted scenes: a timeline of stage commands at simulated times, and a duration.

Pure Python (no ROS): the node plays a scene in CI mode, and the offline simulator reuses the same
``Scene`` + ``ScenePlayer`` + ``fingertip_sim.sim.stage.Stage`` to run it without ROS.

A scene file is YAML::

    name: press_slide
    description: press to 1 mm, hold 1 N by force control, slide 10 mm at 5 mm/s
    duration: 3.0                      # simulated seconds
    timeline:                          # in time order; each entry sets one or more stage commands
      - {t: 0.0, depth: 1.0e-3}        # m   (position control)
      - {t: 0.5, normal_force: 1.0}    # N   (force control)
      - {t: 0.6, velocity: 5.0e-3}     # m/s (slide, sign = direction)
      - {t: 2.6, velocity: 0.0, orientation: 0.0}   # rad

The keys are the stage command kinds (``fingertip_sim.sim.stage.COMMAND_KINDS``) and the two planar
commands of the node's topics ``~/cmd/twist`` and ``~/cmd/load``, each a small mapping whose missing
fields are zero, as in their messages::

      - {t: 1.0, twist: {x: 3.0e-3, y: 3.0e-3, yaw: 0.0}}   # m/s, m/s, rad/s: velocity mode
      - {t: 1.0, load: {x: 0.4, y: 0.0, torque: 0.0}}      # N (world frame), N, N m: load mode (a held plate)

An entry with ``ramp: T`` [s] ramps its commands linearly from the values in force at t (zero at first) to
the given ones over T seconds, in steps of ``RAMP_STEP``, the last at t + T: a load that rises instead of
jumping (a later command of the same kind cuts a running ramp short)::

      - {t: 1.2, load: {x: 1.5}, ramp: 2.6}             # 0 -> 1.5 N over 2.6 s

Commands are targets for the stage, which reaches them within its limits. Several commands at the same
time are applied in file order (a mapping's fields in the order x, y, yaw / torque).

Scenes are found by name in ``config/scenarios/NAME.yaml``: in the source checkout, then under
``share/fingertip_sim/config/scenarios`` of every prefix on ``AMENT_PREFIX_PATH`` (colcon install) and of
``sys.prefix`` (pip install), where ``setup.py`` installs them as package data. A path to a YAML file
works too. ``DEFAULT_SCENE`` (press, then slide) is the scene of the README's main job.
"""

from __future__ import annotations

import dataclasses
import math
import os
import sys
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from fingertip_sim.sim.safe_yaml import YamlFileError, load_yaml_file
from fingertip_sim.sim.stage import COMMAND_KINDS, COMMAND_UNITS, LOAD_KINDS, VELOCITY_KINDS, Stage

# the planar commands of a scene: key -> (field, stage command kind) in the order they are applied
PLANAR_KEYS: dict[str, tuple[tuple[str, str], ...]] = {
    "twist": tuple(zip(("x", "y", "yaw"), VELOCITY_KINDS, strict=True)),
    "load": tuple(zip(("x", "y", "torque"), LOAD_KINDS, strict=True)),
}
SCENE_KEYS = (*COMMAND_KINDS, *PLANAR_KEYS)
RAMP_STEP = 0.01  # s between the commands of a ramp

DEFAULT_SCENE = "press_slide"
_PACKAGE = "fingertip_sim"


class SceneError(ValueError):
    """A scene file is malformed or a command in it is not admissible; the message says where."""


@dataclasses.dataclass(frozen=True)
class SceneEvent:
    """One stage command at a simulated time ``t`` [s]."""

    t: float
    kind: str
    value: float


@dataclasses.dataclass(frozen=True)
class Scene:
    """A named timeline of stage commands, in time order, lasting ``duration`` simulated seconds."""

    name: str
    description: str
    duration: float
    events: tuple[SceneEvent, ...]

    def check(self, stage: Stage) -> None:
        """Raise SceneError if a command is not admissible for ``stage``'s limits (value and limit named)."""
        for i, ev in enumerate(self.events):
            try:
                stage.check(ev.kind, ev.value)
            except ValueError as e:
                raise SceneError(f"scene {self.name!r}, event {i} at t = {ev.t:g} s: {e}") from e


def _number(value: Any, where: str, unit: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise SceneError(f"{where} = {value!r} must be a number [{unit}]")
    v = float(value)
    if not math.isfinite(v):
        raise SceneError(f"{where} = {v!r} is not finite [{unit}]")
    return v


def parse_scene(data: Any, name: str = "scene") -> Scene:
    """A Scene from the YAML structure described in the module docstring."""
    if not isinstance(data, Mapping):
        raise SceneError(f"scene {name!r}: the file must be a mapping with duration and timeline")
    unknown = set(data) - {"name", "description", "duration", "timeline"}
    if unknown:
        raise SceneError(f"scene {name!r}: unknown keys {sorted(unknown)}")
    name = str(data.get("name", name))
    duration = _number(data.get("duration"), f"scene {name!r}: duration", "s")
    if duration <= 0.0:
        raise SceneError(f"scene {name!r}: duration = {duration:g} s must be > 0")
    timeline = data.get("timeline", [])
    if not isinstance(timeline, Sequence) or isinstance(timeline, str):
        raise SceneError(f"scene {name!r}: timeline must be a list of {{t: ..., <command>: ...}}")
    events: list[SceneEvent] = []
    last_t = 0.0
    for i, entry in enumerate(timeline):
        where = f"scene {name!r}, timeline[{i}]"
        if not isinstance(entry, Mapping) or "t" not in entry:
            raise SceneError(f"{where}: each entry needs a time t and at least one command")
        t = _number(entry["t"], f"{where}.t", "s")
        if t < last_t:
            raise SceneError(f"{where}: t = {t:g} s is before the previous entry's t = {last_t:g} s")
        if t > duration:
            raise SceneError(f"{where}: t = {t:g} s is after the duration {duration:g} s")
        last_t = t
        ramp = _number(entry["ramp"], f"{where}.ramp", "s") if "ramp" in entry else 0.0
        if ramp < 0.0 or t + ramp > duration:
            raise SceneError(f"{where}: ramp = {ramp:g} s must be >= 0 and end by the duration {duration:g} s")
        kinds = [k for k in entry if k not in ("t", "ramp")]
        if not kinds:
            raise SceneError(f"{where}: no command (one of {', '.join(SCENE_KEYS)})")
        entry_events: list[SceneEvent] = []
        for k in kinds:
            if k in PLANAR_KEYS:
                entry_events.extend(_planar_events(entry[k], t, k, where))
                continue
            if k not in COMMAND_KINDS:
                raise SceneError(f"{where}: unknown command {k!r}, must be one of {', '.join(SCENE_KEYS)}")
            entry_events.append(SceneEvent(t, k, _number(entry[k], f"{where}.{k}", COMMAND_UNITS[k])))
        for ev in entry_events:
            # a later command of a kind cuts its running ramp short and starts from the value in force then
            events = [e for e in events if e.kind != ev.kind or e.t <= ev.t]
            start = next((e.value for e in reversed(events) if e.kind == ev.kind), 0.0)
            events.extend(_ramped(ev, start, ramp))
    events.sort(key=lambda ev: ev.t)  # stable: a ramp's steps fall between later entries, in file order at ties
    return Scene(name=name, description=str(data.get("description", "")), duration=duration, events=tuple(events))


def _ramped(event: SceneEvent, start: float, ramp: float) -> list[SceneEvent]:
    """``event`` reached linearly from ``start`` over ``ramp`` seconds in RAMP_STEP steps (itself if no ramp)."""
    n = math.ceil(ramp / RAMP_STEP - 1e-9)
    if n <= 0 or start == event.value:
        return [event]
    return [SceneEvent(event.t + ramp * j / n, event.kind, start + (event.value - start) * j / n)
            for j in range(1, n + 1)]


def _planar_events(value: Any, t: float, key: str, where: str) -> list[SceneEvent]:
    """The stage commands of a ``twist`` or ``load`` mapping: every component, missing ones zero."""
    fields = PLANAR_KEYS[key]
    names = [f for f, _ in fields]
    if not isinstance(value, Mapping):
        raise SceneError(f"{where}.{key} = {value!r} must be a mapping with fields {', '.join(names)}")
    unknown = set(value) - set(names)
    if unknown:
        raise SceneError(f"{where}.{key}: unknown fields {sorted(unknown)}, must be among {', '.join(names)}")
    return [SceneEvent(t, kind, _number(value.get(f, 0.0), f"{where}.{key}.{f}", COMMAND_UNITS[kind]))
            for f, kind in fields]


def scene_dirs() -> list[Path]:
    """Where scene names are looked up, in order (see module docstring)."""
    dirs = [Path(__file__).resolve().parent.parent / "config" / "scenarios"]
    prefixes = [p for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p]
    for prefix in [*prefixes, sys.prefix]:
        dirs.append(Path(prefix) / "share" / _PACKAGE / "config" / "scenarios")
    return dirs


def list_scenes() -> list[str]:
    """Names of every scene found by ``scene_dirs``."""
    names: set[str] = set()
    for d in scene_dirs():
        if d.is_dir():
            names.update(p.stem for p in d.glob("*.yaml"))
    return sorted(names)


def scene_path(name_or_path: str) -> Path:
    """The file of a scene given by name (``config/scenarios/NAME.yaml``) or by path."""
    p = Path(name_or_path).expanduser()
    if p.suffix in (".yaml", ".yml") or os.sep in name_or_path:
        if not p.is_file():
            raise SceneError(f"scene file {name_or_path!r} does not exist")
        return p
    for d in scene_dirs():
        candidate = d / f"{name_or_path}.yaml"
        if candidate.is_file():
            return candidate
    raise SceneError(f"no scene named {name_or_path!r}; known scenes: {', '.join(list_scenes()) or 'none'}")


def load_scene(name_or_path: str = DEFAULT_SCENE) -> Scene:
    """Load and check a scene by name or path."""
    path = scene_path(name_or_path)
    try:
        data = load_yaml_file(path, "scene file")  # bounded: size, UTF-8, alias expansion, depth
    except YamlFileError as e:
        raise SceneError(str(e)) from None
    return parse_scene(data, path.stem)


class ScenePlayer:
    """Hands out a scene's commands as simulated time passes; one player per run."""

    def __init__(self, scene: Scene) -> None:
        self.scene = scene
        self._next = 0

    def reset(self) -> None:
        self._next = 0

    def due(self, t: float) -> list[SceneEvent]:
        """The events with time <= ``t`` [s] not handed out before, in order."""
        events = self.scene.events
        start = self._next
        while self._next < len(events) and events[self._next].t <= t + 1e-12:
            self._next += 1
        return list(events[start : self._next])

    def apply(self, stage: Stage, t: float) -> list[SceneEvent]:
        """Command ``stage`` with the events due at ``t``; returns them."""
        events = self.due(t)
        for ev in events:
            stage.command(ev.kind, ev.value)
        return events

    def finished(self, t: float) -> bool:
        """True once simulated time ``t`` has reached the scene's duration."""
        return t >= self.scene.duration - 1e-12
