"""ROS parameters from the spec'd configuration dataclasses: declaration, descriptors, runtime checks.

Every ``params.spec`` field of ``FingertipConfig`` / ``StageConfig`` / ``LoadcellConfig`` becomes one
declared parameter ``model.<field>`` / ``stage.<field>`` / ``loadcell.<field>``, and the node-level
settings (``NodeConfig``) are declared without a prefix. Each descriptor carries the description with
its unit and limits, and a ``FloatingPointRange`` / ``IntegerRange`` for numbers, so
``ros2 param describe`` shows what docs/node.md documents, and rclpy itself rejects a value outside the
range. ``apply_changes`` re-validates a requested change (the open bounds and cross-field rules a
range cannot express) and returns the new configurations, or raises ``ConfigError`` with a reason
naming the limit; the node's on-set-parameters callback turns that into a refusal.
"""

from __future__ import annotations

import dataclasses
import sys
from collections.abc import Iterable, Mapping
from typing import Any

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor, ParameterType
from rclpy.node import Node
from rclpy.parameter import Parameter

from fingertip_sim.model.config import FingertipConfig
from fingertip_sim.model.params import ConfigError, FieldInfo, fields_of, replace_validated, spec, validate
from fingertip_sim.sim.loadcell import LoadcellConfig
from fingertip_sim.sim.pacing import MAX_FACTOR
from fingertip_sim.sim.stage import StageConfig


@dataclasses.dataclass(frozen=True)
class NodeConfig:
    """Node-level settings (no prefix; ``record_path`` is declared as ``record.path``)."""

    rate: int = spec(1000, unit="Hz", description="physics step rate (dt = 1/rate)", low=10, high=5000)
    wrench_rate: int = spec(
        1000, unit="Hz", description="~/wrench, ~/contact/stick_ratio and ~/contact/phase rate; divides rate",
        low=1, high=5000,
    )
    cloud_rate: int = spec(
        100, unit="Hz", description="~/contact/nodes rate (built only with a subscriber or while recording)",
        low=1, high=1000,
    )
    diagnostics_rate: float = spec(1.0, unit="Hz", description="/diagnostics rate", low=0.0, high=100.0, low_open=True)
    scenario: str = spec(
        "", unit="", description="scene to play: a name in config/scenarios/ or a path; empty: obey command topics only"
    )
    duration: float = spec(
        0.0, unit="s", description="CI mode: exit after this much simulated time (0: run until shut down)",
        low=0.0, high=1.0e6,
    )
    start_wait: float = spec(
        0.0, unit="s", description="wait up to this long for a ~/wrench subscriber before the first step",
        low=0.0, high=600.0,
    )
    real_time_factor: float = spec(
        1.0, unit="", description="simulated time per wall time: 1 real time, 0.5 half speed, 0 as fast as the model "
        "allows; off 1 the node publishes /clock", low=0.0, high=MAX_FACTOR,
    )
    thread_priority: int = spec(
        0, unit="", description="SCHED_FIFO priority of the physics thread (Linux; needs CAP_SYS_NICE or an rtprio "
        "limit, refused with a warning otherwise; not at real_time_factor 0); 0: the normal scheduler",
        low=0, high=99,
    )
    publish_clock: bool = spec(
        False, unit="", description="publish /clock (simulated time) at real_time_factor 1 too (always published "
        "at any other factor)",
    )
    frame_id: str = spec("fingertip_loadcell", unit="", description="frame of ~/wrench (the loadcell frame)")
    plate_frame_id: str = spec("fingertip_plate", unit="", description="frame of ~/contact/nodes (the plate frame)")
    fingertip_frame_id: str = spec(
        "fingertip_base", unit="", description="frame of the fingertip base, rolled by the orientation (on /tf)"
    )
    world_frame_id: str = spec(
        "world", unit="", description="parent of the plate frame on /tf_static, identity (empty: not published)"
    )
    tf_rate: int = spec(
        100, unit="Hz", description="/tf rate (plate -> loadcell -> fingertip), on wrench steps: at most wrench_rate",
        low=1, high=5000,
    )
    joint_state_rate: int = spec(
        100, unit="Hz", description="~/joint_states rate (the stage's axes and the plate), on wrench steps: at most "
        "wrench_rate", low=1, high=5000,
    )
    record_path: str = spec(
        "", unit="", description="bag directory ~/record writes (empty: recordings/fingertip_<time> in the cwd)"
    )
    record_on_start: bool = spec(False, unit="", description="start recording as soon as the node runs")

    def check(self) -> None:
        """Cross-field rules that a single range cannot express."""
        if self.wrench_rate > self.rate or self.rate % self.wrench_rate != 0:
            raise ConfigError(f"wrench_rate = {self.wrench_rate} Hz must divide rate = {self.rate} Hz")
        if self.cloud_rate > self.rate:
            raise ConfigError(f"cloud_rate = {self.cloud_rate} Hz must be <= rate = {self.rate} Hz")


# parameters that only take effect at start-up
READ_ONLY = frozenset(
    {"rate", "wrench_rate", "scenario", "duration", "start_wait", "real_time_factor", "publish_clock",
     "thread_priority"}
)
RENAMED = {"record_path": "record.path"}

PREFIXES: dict[str, type] = {
    "": NodeConfig, "model.": FingertipConfig, "stage.": StageConfig, "loadcell.": LoadcellConfig,
}


def ros_name(prefix: str, field: str) -> str:
    return prefix + RENAMED.get(field, field)


def _field_name(prefix: str, name: str) -> str | None:
    """The dataclass field behind a parameter name of this prefix, or None if it is not one."""
    if not name.startswith(prefix):
        return None
    rest = name[len(prefix) :]
    if prefix == "":
        inverse = {v: k for k, v in RENAMED.items()}
        if "." in rest and rest not in inverse:
            return None
        rest = inverse.get(rest, rest)
    return rest


def descriptor(prefix: str, info: FieldInfo) -> ParameterDescriptor:
    """The ROS descriptor of a spec'd field: type, description with unit and limits, range."""
    name = ros_name(prefix, info.name)
    unit = f" [{info.unit}]" if info.unit else ""
    d = ParameterDescriptor(
        name=name,
        description=f"{info.description}{unit}",
        additional_constraints=_limits(info),
        read_only=prefix == "" and info.name in READ_ONLY,
    )
    if isinstance(info.default, bool):
        d.type = ParameterType.PARAMETER_BOOL
    elif isinstance(info.default, str):
        d.type = ParameterType.PARAMETER_STRING
    elif isinstance(info.default, int):
        d.type = ParameterType.PARAMETER_INTEGER
        lo = int(info.low) if info.low is not None else -(2**63)
        hi = int(info.high) if info.high is not None else 2**63 - 1
        d.integer_range = [IntegerRange(from_value=lo, to_value=hi, step=1)]
    else:
        d.type = ParameterType.PARAMETER_DOUBLE
        lo_f = float(info.low) if info.low is not None else -sys.float_info.max
        hi_f = float(info.high) if info.high is not None else sys.float_info.max
        d.floating_point_range = [FloatingPointRange(from_value=lo_f, to_value=hi_f, step=0.0)]
    return d


def _checked(config: Any, prefix: str) -> Any:
    validate(config, prefix)
    post = getattr(config, "check", None)
    if callable(post):
        post()
    return config


def declare_all(node: Node) -> dict[str, Any]:
    """Declare every parameter on ``node``; returns the start-up configurations keyed by prefix.

    Values come from the defaults, overridden by ``--ros-args -p`` / ``--params-file``. Raises
    ConfigError (naming the parameter and limit) if the start-up values are not admissible together.
    """
    configs: dict[str, Any] = {}
    for prefix, config_type in PREFIXES.items():
        values: dict[str, Any] = {}
        for info in fields_of(config_type):
            name = ros_name(prefix, info.name)
            param = node.declare_parameter(name, info.default, descriptor(prefix, info))
            values[info.name] = param.value
        configs[prefix] = _checked(config_type(**values), prefix)
    return configs


def apply_changes(configs: Mapping[str, Any], parameters: Iterable[Parameter]) -> dict[str, Any]:
    """The configurations after ``parameters`` are applied; ConfigError if any change is not admissible.

    Parameters outside the four groups are ignored (rclpy handles its own, e.g. ``use_sim_time``).
    """
    changes: dict[str, dict[str, Any]] = {prefix: {} for prefix in PREFIXES}
    for p in parameters:
        for prefix in sorted(PREFIXES, key=len, reverse=True):
            field = _field_name(prefix, p.name)
            if field is None:
                continue
            if field not in {f.name for f in fields_of(PREFIXES[prefix])}:
                if prefix == "":
                    break
                raise ConfigError(f"unknown parameter {p.name}")
            value = p.value
            if isinstance(value, int) and not isinstance(value, bool) and isinstance(
                getattr(configs[prefix], field), float
            ):
                value = float(value)
            changes[prefix][field] = value
            break
    out = dict(configs)
    for prefix, ch in changes.items():
        if ch:
            out[prefix] = replace_validated(configs[prefix], prefix, **ch)
    return out


def _limits(info: FieldInfo) -> str:
    if info.choices is None and isinstance(info.default, bool):
        return "true or false"
    if info.choices is None and isinstance(info.default, str):
        return "any string"
    return info.limit_text()


def _default_text(value: object) -> str:
    if isinstance(value, bool):
        return str(value).lower()
    if isinstance(value, str):
        return f"`{value!r}`" if value else "`''`"
    return f"{value:g}" if isinstance(value, (int, float)) else str(value)


TITLES = {
    "": "Node", "model.": "Model (`model.*`)", "stage.": "Stage (`stage.*`)", "loadcell.": "Loadcell (`loadcell.*`)",
}


def markdown_tables() -> str:
    """docs/node.md's parameter tables, from the specs the node declares.

    Printed by ``python -m fingertip_sim.ros.parameters``."""
    out: list[str] = []
    for prefix, config_type in PREFIXES.items():
        out += [f"#### {TITLES[prefix]}", "", "| parameter | default | unit | range | description |"]
        out.append("|---|---|---|---|---|")
        for info in fields_of(config_type):
            ro = " (read-only at run time)" if prefix == "" and info.name in READ_ONLY else ""
            out.append(
                f"| `{ros_name(prefix, info.name)}` | {_default_text(info.default)} | {info.unit or '-'} "
                f"| {_limits(info)} | {info.description}{ro} |"
            )
        out.append("")
    return "\n".join(out)


if __name__ == "__main__":
    print(markdown_tables())
