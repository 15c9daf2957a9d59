# rclpy's public API is only partly annotated; its untyped calls are fine here.
# mypy: disable-error-code="no-untyped-call"
"""A slip-reactive grasp controller: raises the grip force when the stick ratio falls. A starting point.

``ros2 run fingertip_sim grasp_controller`` holds an object against a load with the fingertip node's
``~/cmd/normal_force``: while the stick ratio (``~/contact/stick_ratio``) is below ``target_stick_ratio``,
the normal-force set-point rises at ``gain`` newtons per second per unit of stick-ratio shortfall, from
``initial_force`` up to ``max_force``; it never lowers it (a held object stays held). Time is the node's
simulated time, from the ``~/wrench`` stamps, so the law is the same at any ``real_time_factor`` and on any
machine. Set-points go out at most every ``command_period`` of that time and only when the law has raised
them: the initial grip is the user's (or the scene's).

Why the stick ratio: in partial slip the stuck part of the contact shrinks from the rim inward as the
tangential load approaches mu N (Cattaneo-Mindlin), long before the whole contact slides, so keeping it
above a margin keeps the load a safe fraction of the friction limit without knowing mu.

Parameters: ``fingertip`` (the node's namespace and name, default ``/fingertip_node``), ``target_stick_ratio``
(0..1, default 0.6), ``gain`` [N/s], ``initial_force`` [N], ``max_force`` [N], ``command_period`` [s],
``enabled`` (false: listen but never command, the open-loop reference). A raised grip is re-sent every
second of simulated time, so a node that was reset or restarted gets it again. Copy this module for your own
law.
"""

from __future__ import annotations

import math
import sys
from typing import Any

import rclpy
from geometry_msgs.msg import WrenchStamped
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.qos import QoSProfile, qos_profile_sensor_data
from rclpy.utilities import try_shutdown
from std_msgs.msg import Float32, Float64

PARAMETERS: dict[str, tuple[Any, str]] = {
    "fingertip": ("/fingertip_node", "namespace and name of the fingertip node to drive"),
    "target_stick_ratio": (0.6, "raise the grip while the stick ratio is below this (0..1)"),
    "gain": (50.0, "N/s of set-point rise per unit of stick-ratio shortfall"),
    "initial_force": (1.0, "N, the grip set-point at start"),
    "max_force": (10.0, "N, the grip never goes above this"),
    "command_period": (0.01, "s of simulated time between set-points, at most"),
    "enabled": (True, "false: listen, never command (the open-loop reference)"),
}


RESEND_PERIOD = 1.0  # s of simulated time


class GraspLaw:
    """The control law without ROS: feed it stick ratios and simulated times, read the set-point."""

    def __init__(self, target_stick_ratio: float, gain: float, initial_force: float, max_force: float) -> None:
        for name, value, lo, hi in (("target_stick_ratio", target_stick_ratio, 0.0, 1.0), ("gain", gain, 0.0, 1e4),
                                    ("initial_force", initial_force, 0.0, max_force),
                                    ("max_force", max_force, 0.0, 1e3)):
            if not (math.isfinite(value) and lo <= value <= hi):
                raise ValueError(f"{name} = {value!r} must be in [{lo:g}, {hi:g}]")
        self.target, self.gain, self.max_force = target_stick_ratio, gain, max_force
        self.force = initial_force
        self._t: float | None = None

    def update(self, t: float, stick_ratio: float) -> float:
        """The set-point [N] after the sample (``t`` [s], ``stick_ratio``); a non-finite ratio changes nothing."""
        dt = 0.0 if self._t is None else max(t - self._t, 0.0)
        self._t = t
        if math.isfinite(stick_ratio) and stick_ratio < self.target:
            self.force = min(self.force + self.gain * (self.target - stick_ratio) * dt, self.max_force)
        return self.force


class GraspController(Node):
    """The ROS side of ``GraspLaw``: see the module docstring."""

    def __init__(self) -> None:
        super().__init__("grasp_controller")
        for name, (default, description) in PARAMETERS.items():
            # dynamic typing: `-p gain:=50` (an integer) is as good as 50.0; the values are checked below
            self.declare_parameter(name, default, ParameterDescriptor(description=description, dynamic_typing=True))
        p = {name: self.get_parameter(name).value for name in PARAMETERS}
        numbers = {}
        for name in ("target_stick_ratio", "gain", "initial_force", "max_force", "command_period"):
            value = p[name]
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise ValueError(f"{name} = {value!r} must be a number")
            numbers[name] = float(value)
        if not isinstance(p["enabled"], bool) or not isinstance(p["fingertip"], str):
            raise ValueError(f"enabled = {p['enabled']!r} must be a bool and fingertip = {p['fingertip']!r} a name")
        period = numbers["command_period"]
        if not (math.isfinite(period) and 0.0 < period <= 10.0):
            raise ValueError(f"command_period = {period!r} s must be in (0, 10]")
        self.law = GraspLaw(numbers["target_stick_ratio"], numbers["gain"], numbers["initial_force"],
                            numbers["max_force"])
        self._enabled = p["enabled"]
        self._period = period
        base = str(p["fingertip"]).rstrip("/")
        self._ratio = math.nan
        self._next_command = -math.inf
        self._sent = self._initial = self.law.force  # the scene or user sets the initial grip; this only raises it
        self._last_sent = -math.inf
        self._pub = self.create_publisher(Float64, f"{base}/cmd/normal_force", QoSProfile(depth=10))
        self.create_subscription(Float32, f"{base}/contact/stick_ratio", self._on_ratio, QoSProfile(depth=10))
        self.create_subscription(WrenchStamped, f"{base}/wrench", self._on_wrench, qos_profile_sensor_data)
        self.get_logger().info(
            f"grasp_controller on {base}: keep the stick ratio above {self.law.target:g}, grip from "
            f"{self.law.force:g} N up to {self.law.max_force:g} N" + ("" if self._enabled else " (disabled)")
        )

    def _on_ratio(self, msg: Float32) -> None:
        self._ratio = float(msg.data)

    def _on_wrench(self, msg: WrenchStamped) -> None:
        t = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
        force = self.law.update(t, self._ratio)
        # a raised grip is re-sent every RESEND_PERIOD too: a node reset or restart forgets the set-point
        resend = force > self._initial and t >= self._last_sent + RESEND_PERIOD
        if self._enabled and t >= self._next_command and (force != self._sent or resend):
            self._next_command = t + self._period
            self._sent, self._last_sent = force, t
            self._pub.publish(Float64(data=force))


def main(args: list[str] | None = None) -> int:
    rclpy.init(args=args if args is not None else sys.argv)
    try:
        node = GraspController()
    except ValueError as e:
        print(f"grasp_controller: {e}", file=sys.stderr)
        try_shutdown()
        return 2
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
