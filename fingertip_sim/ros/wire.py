"""The node's messages as the bytes the middleware sends (``~/wrench``, the slip signals, TF, joints, the cloud).

``Publisher.publish`` of a message object converts it field by field into a C struct and serialises it, most of
a WrenchStamped's publish (bench/NODE_OVERHEAD.md); ``Publisher.publish`` of ``bytes`` sends a serialised
message as it is. These encoders write the same CDR (little endian, XCDR1 encapsulation, as the ROS
2 middlewares exchange it) with one ``struct.pack``; test/ros/test_wire.py checks each against
``rclpy.serialization`` (equal fields, equal length; padding bytes are zero here, whatever the middleware's
serialiser leaves in them).
"""

from __future__ import annotations

import struct

ENCAPSULATION = b"\x00\x01\x00\x00"  # CDR little endian, no options
_FLOAT32 = struct.Struct("<4sf")
_UINT8 = struct.Struct("<4sB3x")  # the payload padded to a multiple of 4, as the middleware sends it


class WrenchStampedWire:
    """geometry_msgs/WrenchStamped for one ``frame_id``: ``pack(sec, nanosec, fx, fy, fz, tx, ty, tz)``."""

    def __init__(self, frame_id: str) -> None:
        self.frame_id = frame_id
        text = frame_id.encode() + b"\x00"
        # the doubles align to 8 in the payload (after the 4-byte encapsulation): stamp 8, length 4, the string
        pad = -(12 + len(text)) % 8
        self._struct = struct.Struct(f"<4siII{len(text)}s{pad}x6d")
        self._text = text
        self._length = len(text)

    def pack(self, sec: int, nanosec: int, fx: float, fy: float, fz: float, tx: float, ty: float, tz: float) -> bytes:
        return self._struct.pack(ENCAPSULATION, sec, nanosec, self._length, self._text, fx, fy, fz, tx, ty, tz)


def float32_wire(value: float) -> bytes:
    """std_msgs/Float32."""
    return _FLOAT32.pack(ENCAPSULATION, value)


def uint8_wire(value: int) -> bytes:
    """std_msgs/UInt8."""
    return _UINT8.pack(ENCAPSULATION, value)


class TFMessageWire:
    """tf2_msgs/TFMessage of fixed (parent, child) frame pairs, one stamp: ``pack(sec, nanosec, poses)`` with
    ``poses`` one (tx, ty, tz, qx, qy, qz, qw) per pair."""

    def __init__(self, frames: tuple[tuple[str, str], ...]) -> None:
        self.frames = frames
        fmt, pos = ["<4sI"], 4  # pos: the offset in the payload, where CDR alignment counts from
        self._texts: list[bytes] = []
        for parent, child in frames:
            pad = -pos % 4
            fmt.append(f"{pad}xiI")
            pos += pad + 8
            for name in (parent, child):
                text = name.encode() + b"\x00"
                pad = -pos % 4
                fmt.append(f"{pad}xI{len(text)}s")
                pos += pad + 4 + len(text)
                self._texts.append(text)
            pad = -pos % 8
            fmt.append(f"{pad}x7d")
            pos += pad + 56
        self._struct = struct.Struct("".join(fmt))

    def pack(self, sec: int, nanosec: int, poses: list[tuple[float, ...]]) -> bytes:
        args: list[object] = [ENCAPSULATION, len(self.frames)]
        texts = self._texts
        for i, pose in enumerate(poses):
            parent, child = texts[2 * i], texts[2 * i + 1]
            args += [sec, nanosec, len(parent), parent, len(child), child, *pose]
        return self._struct.pack(*args)


class _Layout:
    """A CDR layout under construction: struct format pieces, aligned from the payload's start."""

    def __init__(self, pos: int = 0) -> None:
        self.fmt: list[str] = []
        self.pos = pos

    def add(self, code: str, size: int, count: int = 1) -> None:
        pad = -self.pos % min(size, 8)
        if count == 0:  # an empty array: aligned as the serialiser aligns it, no element
            self.fmt.append(f"{pad}x")
            self.pos += pad
            return
        self.fmt.append(f"{pad}x{count}{code}" if count > 1 else f"{pad}x{code}")
        self.pos += pad + size * count

    def text(self, value: str) -> bytes:
        raw = value.encode() + b"\x00"
        self.add("I", 4)
        self.fmt.append(f"{len(raw)}s")
        self.pos += len(raw)
        return raw


class JointStateWire:
    """sensor_msgs/JointState of fixed joint ``names``, no frame id: ``pack(sec, nanosec, position, velocity,
    effort)`` with one value per joint in each."""

    def __init__(self, names: tuple[str, ...]) -> None:
        self.names = names
        layout = _Layout()
        layout.add("i", 4)  # stamp
        layout.add("I", 4)
        frame = layout.text("")
        layout.add("I", 4)  # the names' count
        texts = [layout.text(name) for name in names]
        n = len(names)
        for _ in range(3):  # position, velocity, effort
            layout.add("I", 4)
            layout.add("d", 8, n)
        self._struct = struct.Struct("<4s" + "".join(layout.fmt))
        self._head: list[object] = [len(frame), frame, n]
        for text in texts:
            self._head += [len(text), text]
        self._n = n

    def pack(self, sec: int, nanosec: int, position: list[float], velocity: list[float],
             effort: list[float]) -> bytes:
        n = self._n
        return self._struct.pack(ENCAPSULATION, sec, nanosec, *self._head, n, *position, n, *velocity, n, *effort)


class PointCloud2Wire:
    """sensor_msgs/PointCloud2 of one row of float32 points, named ``fields`` (4 bytes each, in order), in one
    ``frame_id``: ``pack(sec, nanosec, n, data)`` with ``data`` the ``n`` points' bytes (little endian)."""

    def __init__(self, frame_id: str, fields: tuple[str, ...], float32: int = 7) -> None:
        self.frame_id = frame_id
        head = _Layout()
        head.add("i", 4)  # stamp
        head.add("I", 4)
        self._frame = head.text(frame_id)
        head.add("I", 4)  # height
        head.add("I", 4)  # width
        static = _Layout(head.pos)
        values: list[object] = [len(fields)]
        static.add("I", 4)
        for i, name in enumerate(fields):
            raw = static.text(name)
            values += [len(raw), raw, 4 * i, float32, 1]
            static.add("I", 4)  # offset
            static.add("B", 1)  # datatype
            static.add("I", 4)  # count
        static.add("B", 1)  # is_bigendian (false)
        values.append(0)
        self._fields = struct.pack("<" + "".join(static.fmt), *values)
        tail = _Layout(static.pos)
        tail.add("I", 4)  # point_step
        tail.add("I", 4)  # row_step
        tail.add("I", 4)  # the data's length
        self._head = struct.Struct("<4s" + "".join(head.fmt) + f"{len(self._fields)}s" + "".join(tail.fmt))
        self._point = 4 * len(fields)

    def pack(self, sec: int, nanosec: int, n: int, data: bytes) -> bytes:
        size = n * self._point
        head = self._head.pack(ENCAPSULATION, sec, nanosec, len(self._frame), self._frame, 1, n, self._fields,
                               self._point, size, size)
        return b"".join((head, data, b"\x01"))  # is_dense
