# rclpy's public API is only partly annotated; its untyped calls are fine here.
# mypy: disable-error-code="no-untyped-call"
"""The node's frames on TF: ``/tf`` (plate -> loadcell -> fingertip) and ``/tf_static`` (world -> plate).

The geometry is ``fingertip_sim.sim.frames`` (no ROS); this module turns it into ``tf2_msgs/msg/TFMessage``
on the physics thread. ``/tf`` goes out on wrench steps, at most every ``1 / tf_rate`` of simulated time,
stamped with that step's wrench stamp, while it has a subscriber or a recording runs (as serialised bytes
unless recording, ``fingertip_sim.ros.wire``); ``/tf_static`` (transient local, so late subscribers get it) is
published at the first step and again when a frame id changes. Both are written to a running recording;
each new recording gets the static transform at its first ``/tf`` step, so every bag holds it.

``tf2_msgs`` has no wheel on PyPI: scripts/env.sh builds the vendored one-message package
(``interfaces/tf2_msgs``) unless a ROS installation provides it. Without either the node runs without TF
and says so once.
"""

from __future__ import annotations

import weakref
from typing import Any

from builtin_interfaces.msg import Time
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile

from fingertip_sim.ros.wire import TFMessageWire
from fingertip_sim.sim.frames import Transform, loadcell_to_fingertip, plate_to_loadcell
from fingertip_sim.sim.stage import StageState

TF_TOPIC, TF_STATIC_TOPIC = "/tf", "/tf_static"
# tf2_ros's broadcaster profiles: /tf reliable keep-last 100, /tf_static reliable transient-local depth 1
TF_QOS = QoSProfile(depth=100)
TF_STATIC_QOS = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)


def stamp_of(ns: int) -> Time:
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


class FramePublisher:
    """Publishes the node's transforms from the physics thread (see the module docstring)."""

    def __init__(self, node: Node) -> None:
        try:
            from geometry_msgs.msg import TransformStamped
            from tf2_msgs.msg import TFMessage
        except ImportError as e:
            node.get_logger().warning(
                f"tf2_msgs is not installed ({e}): no /tf or /tf_static; source scripts/env.sh, which builds it"
            )
            self.publishers: tuple[Any, ...] = ()
            return
        self._msg_type, self._tf_type = TFMessage, TransformStamped
        self._tf_pub = node.create_publisher(TFMessage, TF_TOPIC, TF_QOS)
        self._static_pub = node.create_publisher(TFMessage, TF_STATIC_TOPIC, TF_STATIC_QOS)
        self.publishers = (self._tf_pub, self._static_pub)
        self._next_ns = 0
        self._static: Any = None  # the last /tf_static message, re-sent when its frame ids change
        self._static_in: weakref.ref[Any] | None = None  # the recorder that has it
        self._wire: TFMessageWire | None = None  # /tf serialised here while nothing records (rebuilt on new frame ids)

    def due(self, sim_ns: int) -> bool:
        """Whether ``on_wrench_step`` at ``sim_ns`` publishes: the caller builds the stage state only then."""
        return bool(self.publishers) and sim_ns >= self._next_ns

    def on_wrench_step(self, sim_ns: int, stamp_ns: int, stage: StageState, configs: Any, recorder: Any) -> None:
        """Publish (and record) the transforms if one is due at this wrench step."""
        if not self.publishers or sim_ns < self._next_ns:
            return
        node_cfg, model_cfg = configs[""], configs["model."]
        period = round(1e9 / node_cfg.tf_rate)
        self._next_ns += period
        if self._next_ns <= sim_ns:  # a rate change or a long gap: the next one a period from now, no burst
            self._next_ns = sim_ns + period
        self._publish_static(node_cfg.world_frame_id, node_cfg.plate_frame_id, stamp_ns, recorder)
        if recorder is None and self._tf_pub.get_subscription_count() == 0:
            return  # /tf keeps no sample for a later subscriber: a publish to no one is ~10 us for nothing
        loadcell = plate_to_loadcell(model_cfg, stage.depth, stage.x, stage.theta, stage.y, stage.yaw)
        tip = loadcell_to_fingertip(model_cfg, stage.theta)
        if recorder is None:  # bytes, as fingertip_sim/ros/wire.py writes them: rclpy's conversion costs more
            frames = ((node_cfg.plate_frame_id, node_cfg.frame_id), (node_cfg.frame_id, node_cfg.fingertip_frame_id))
            wire = self._wire
            if wire is None or wire.frames != frames:
                wire = self._wire = TFMessageWire(frames)
            sec, nanosec = divmod(stamp_ns, 1_000_000_000)
            self._tf_pub.publish(wire.pack(sec, nanosec, [(*loadcell.translation, *loadcell.rotation),
                                                          (*tip.translation, *tip.rotation)]))
            return
        msg = self._msg_type(transforms=[
            self._transform(node_cfg.plate_frame_id, node_cfg.frame_id, stamp_ns, loadcell),
            self._transform(node_cfg.frame_id, node_cfg.fingertip_frame_id, stamp_ns, tip),
        ])
        self._tf_pub.publish(msg)
        recorder.write(TF_TOPIC, msg, stamp_ns)

    def _publish_static(self, world: str, plate: str, stamp_ns: int, recorder: Any) -> None:
        static = self._static
        if not world:
            # none from now on, in bags either; a sample already latched stays with its subscribers (docs/node.md)
            static = self._static = None
        elif (static is None or static.transforms[0].header.frame_id != world
              or static.transforms[0].child_frame_id != plate):
            static = self._msg_type(transforms=[self._transform(world, plate, stamp_ns, Transform((0.0, 0.0, 0.0)))])
            self._static, self._static_in = static, None
            self._static_pub.publish(static)
        has_it = self._static_in is not None and self._static_in() is recorder
        if static is not None and recorder is not None and not has_it:
            recorder.write(TF_STATIC_TOPIC, static, stamp_ns)  # at the bag's first /tf: its own copy of the static
            self._static_in = weakref.ref(recorder)

    def _transform(self, parent: str, child: str, stamp_ns: int, tr: Transform) -> Any:
        msg = self._tf_type()
        msg.header.stamp = stamp_of(stamp_ns)
        msg.header.frame_id, msg.child_frame_id = parent, child
        t, q = msg.transform.translation, msg.transform.rotation
        t.x, t.y, t.z = tr.translation
        q.x, q.y, q.z, q.w = tr.rotation
        return msg
