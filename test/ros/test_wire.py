"""The node's hand-serialised messages decode to the messages they stand for, byte for byte but the padding."""

from __future__ import annotations

import math

import pytest
from geometry_msgs.msg import WrenchStamped
from rclpy.serialization import deserialize_message, serialize_message
from std_msgs.msg import Float32, UInt8

from fingertip_sim.ros.wire import WrenchStampedWire, float32_wire, uint8_wire

VALUES = (0.0, -0.0, 1.5, -2.25e-3, 1e300, -7.0 / 3.0, math.inf, math.nan)


@pytest.mark.parametrize("frame_id", ["", "a", "abc", "abcd", "fingertip_loadcell", "ns/ünïcode_frame", "x" * 40])
def test_wrench_stamped(frame_id: str) -> None:
    wire = WrenchStampedWire(frame_id)
    for i, v in enumerate(VALUES):
        forces = (v, VALUES[i - 1], VALUES[i - 2], VALUES[i - 3], VALUES[i - 4], VALUES[i - 5])
        msg = WrenchStamped()
        msg.header.frame_id = frame_id
        msg.header.stamp.sec, msg.header.stamp.nanosec = 1_766_000_000 + i, 999_999_999 - i
        w = msg.wrench
        w.force.x, w.force.y, w.force.z, w.torque.x, w.torque.y, w.torque.z = forces
        ours = wire.pack(msg.header.stamp.sec, msg.header.stamp.nanosec, *forces)
        theirs = serialize_message(msg)
        assert len(ours) == len(theirs)
        text_end = 4 + 12 + len(frame_id.encode()) + 1
        doubles = len(theirs) - 48
        assert ours[:text_end] == theirs[:text_end] and ours[doubles:] == theirs[doubles:]
        got = deserialize_message(ours, WrenchStamped)
        assert got.header == msg.header
        back = (got.wrench.force.x, got.wrench.force.y, got.wrench.force.z,
                got.wrench.torque.x, got.wrench.torque.y, got.wrench.torque.z)
        assert [math.copysign(1, a) for a in back] == [math.copysign(1, a) for a in forces]
        assert [a == b or (math.isnan(a) and math.isnan(b)) for a, b in zip(back, forces, strict=True)] == [True] * 6


def test_float32_and_uint8() -> None:
    for v in (0.0, 1.0, 0.1, 1.0 / 3.0, 0.999999999, 5e-39):
        ours, theirs = float32_wire(v), serialize_message(Float32(data=v))
        assert ours == theirs
        assert deserialize_message(ours, Float32).data == deserialize_message(theirs, Float32).data
    for p in (0, 1, 2, 3, 255):
        ours, theirs = uint8_wire(p), serialize_message(UInt8(data=p))
        assert len(ours) == len(theirs) and ours[:5] == theirs[:5]
        assert deserialize_message(ours, UInt8).data == p


@pytest.mark.parametrize("names", [("world", "fingertip_plate", "fingertip_loadcell"), ("", "a", "abcdefg"),
                                   ("p", "fingertip_loadcell", "x" * 13)])
def test_tf_message(names: tuple[str, str, str]) -> None:
    TFMessage = pytest.importorskip("tf2_msgs.msg").TFMessage
    from geometry_msgs.msg import TransformStamped

    from fingertip_sim.ros.wire import TFMessageWire

    frames = ((names[0], names[1]), (names[1], names[2]))
    poses = [(0.001, -2.5, 0.0125, 0.0, 0.0, 0.0, 1.0), (0.0, 0.0, -0.02, 0.0, 0.2588, 0.0, 0.9659)]
    msg = TFMessage()
    for (parent, child), pose in zip(frames, poses, strict=True):
        t = TransformStamped()
        t.header.frame_id, t.child_frame_id = parent, child
        t.header.stamp.sec, t.header.stamp.nanosec = 1_766_000_123, 456_789
        tr, q = t.transform.translation, t.transform.rotation
        tr.x, tr.y, tr.z, q.x, q.y, q.z, q.w = pose
        msg.transforms.append(t)
    ours = TFMessageWire(frames).pack(1_766_000_123, 456_789, poses)
    assert len(ours) == len(serialize_message(msg))
    assert deserialize_message(ours, TFMessage) == msg


@pytest.mark.parametrize(("frame_id", "n"), [("fingertip_plate", 949), ("", 0), ("ab", 3), ("abcdefgh", 1)])
def test_point_cloud2(frame_id: str, n: int) -> None:
    import numpy as np
    from sensor_msgs.msg import PointCloud2, PointField

    from fingertip_sim.ros.wire import PointCloud2Wire
    from fingertip_sim.sim.pipeline import CLOUD_FIELDS

    pts = np.random.default_rng(n).normal(size=(n, len(CLOUD_FIELDS))).astype(np.float32)
    msg = PointCloud2()
    msg.header.stamp.sec, msg.header.stamp.nanosec = 1_766_000_001, 5_000_000
    msg.header.frame_id = frame_id
    msg.height, msg.width = 1, n
    msg.fields = [PointField(name=f, offset=4 * i, datatype=PointField.FLOAT32, count=1)
                  for i, f in enumerate(CLOUD_FIELDS)]
    msg.is_bigendian, msg.point_step, msg.row_step, msg.is_dense = False, 36, 36 * n, True
    msg.data = pts.tobytes()
    ours = PointCloud2Wire(frame_id, CLOUD_FIELDS).pack(1_766_000_001, 5_000_000, n, pts.tobytes())
    assert len(ours) == len(serialize_message(msg))
    assert deserialize_message(ours, PointCloud2) == msg


@pytest.mark.parametrize("names", [("stage_depth", "stage_x", "plate_yaw"), ("a",), ("", "ab", "abc", "abcd"), ()])
def test_joint_state(names: tuple[str, ...]) -> None:
    from sensor_msgs.msg import JointState

    from fingertip_sim.ros.wire import JointStateWire

    n = len(names)
    position, velocity, effort = list(VALUES[:n]), list(VALUES[1:n + 1]), list(VALUES[2:n + 2])
    msg = JointState(name=list(names), position=position, velocity=velocity, effort=effort)
    msg.header.stamp.sec, msg.header.stamp.nanosec = 1_766_000_001, 123
    ours = JointStateWire(names).pack(1_766_000_001, 123, position, velocity, effort)
    assert len(ours) == len(serialize_message(msg))
    got = deserialize_message(ours, JointState)
    assert got.header == msg.header and list(got.name) == list(names)
    for a, b in ((got.position, position), (got.velocity, velocity), (got.effort, effort)):
        assert [x == y or (math.isnan(x) and math.isnan(y)) for x, y in zip(a, b, strict=True)] == [True] * n
