# rclpy's public API is only partly annotated; its untyped calls are fine here.
# mypy: disable-error-code="no-untyped-call"
"""``~/joint_states``: the stage's axes and the held plate as a robot's joints (``sensor_msgs/JointState``).

One joint per axis, named ``JOINT_NAMES``: the stage's depth, x, y and yaw (about the plate normal), the
finger's roll (the orientation command), and the plate's x, y and yaw in the world (rig) frame, which move
only in load mode. Position [m or rad], velocity [m/s or rad/s] and effort: on the stage's axes the force or
torque the contact puts on that axis (plate on fingertip, ``ContactState``: Fz, Fx, Fy, Tz about the
fingertip's axis, and the moment about the loadcell origin's y axis for the roll), on the plate's the
commanded load. Published on wrench steps, at most every ``1 / joint_state_rate`` of simulated time and
stamped like the wrench, while it has a subscriber (as serialised bytes, ``fingertip_sim.ros.wire``) or a
recording runs (written to it).
"""

from __future__ import annotations

from typing import Any

from rclpy.node import Node
from rclpy.qos import QoSProfile
from sensor_msgs.msg import JointState

from fingertip_sim.model.state import ContactState
from fingertip_sim.ros.wire import JointStateWire
from fingertip_sim.sim.pipeline import in_loadcell_axes
from fingertip_sim.sim.stage import StageState

TOPIC = "~/joint_states"
JOINT_NAMES = ("stage_depth", "stage_x", "stage_y", "stage_yaw", "finger_roll", "plate_x", "plate_y", "plate_yaw")


def joint_values(stage: StageState, contact: ContactState) -> tuple[list[float], list[float], list[float]]:
    """(position, velocity, effort) in ``JOINT_NAMES`` order; the efforts on the stage's x and y axes in the world
    (rig) frame, the roll's about the loadcell's own y (the model reports them in the moving plate's axes)."""
    f, m = contact.force, contact.moment
    if stage.plate_yaw != 0.0:
        f = in_loadcell_axes(f, -stage.plate_yaw)  # plate axes -> world
    if stage.yaw != stage.plate_yaw:
        m = in_loadcell_axes(m, stage.yaw - stage.plate_yaw)
    position = [stage.depth, stage.x, stage.y, stage.yaw, stage.theta, stage.plate_x, stage.plate_y, stage.plate_yaw]
    velocity = [stage.vz, stage.vx, stage.vy, stage.yaw_rate, stage.omega, stage.plate_vx, stage.plate_vy,
                stage.plate_yaw_rate]
    effort = [float(f[2]), float(f[0]), float(f[1]), float(m[2]), float(m[1]), *stage.load]
    return position, velocity, effort


class JointStatePublisher:
    """Publishes ``~/joint_states`` from the physics thread (see the module docstring)."""

    def __init__(self, node: Node) -> None:
        self.publisher = node.create_publisher(JointState, TOPIC, QoSProfile(depth=10))
        self._topic = node.resolve_topic_name(TOPIC)
        self._next_ns = 0
        self._wire = JointStateWire(JOINT_NAMES)

    def due(self, sim_ns: int, rate: int, recording: bool) -> bool:
        """Whether joint states are due at this wrench step (``publish`` then sends them). Unrecorded and unheard
        they are skipped, its period too: the topic keeps no sample for a later subscriber, and building one for
        no one costs ~20 us (the stage's state, the message)."""
        if sim_ns < self._next_ns:
            return False
        if not recording and self.publisher.get_subscription_count() == 0:
            self._schedule(sim_ns, round(1e9 / rate))
            return False
        return True

    def publish(self, sim_ns: int, stamp_ns: int, rate: int, stage: StageState, contact: ContactState,
                recorder: Any) -> None:
        """Publish (and record) the joint states of this due step and schedule the next."""
        self._schedule(sim_ns, round(1e9 / rate))
        if recorder is None:  # bytes: rclpy's conversion checks every element of a message's arrays as it is set
            self.publisher.publish(self._wire.pack(*divmod(stamp_ns, 1_000_000_000), *joint_values(stage, contact)))
            return
        msg = JointState(name=list(JOINT_NAMES))
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(stamp_ns, 1_000_000_000)
        msg.position, msg.velocity, msg.effort = joint_values(stage, contact)
        self.publisher.publish(msg)
        recorder.write(self._topic, msg, stamp_ns)

    def _schedule(self, sim_ns: int, period_ns: int) -> None:
        self._next_ns += period_ns
        if self._next_ns <= sim_ns:  # a rate change or a long gap: the next one a period from now, no burst
            self._next_ns = sim_ns + period_ns

    def reset(self) -> None:
        self._next_ns = 0
