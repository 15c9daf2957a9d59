"""The node's per-step messages as the bytes the middleware sends (``~/wrench``, ``~/contact/stick_ratio``, phase).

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
