"""Where the loadcell and the fingertip are relative to the plate, from the stage's state (no ROS).

Frames (docs/node.md "Frames and signs"), SI units, right-handed, z up:

- plate: origin on the plate surface where the fingertip's axis met it at the stage's start (x = y = 0;
  the first-touch point of the round tips), z out of the plate, x along the slide axis, y lateral.
- loadcell: origin at the sensor origin, the model's moment origin: ``sensor_height`` above the fingertip
  base on its axis. The fingertip base (the round tips' base plane, the fingerpad's axis) is
  ``H(theta) - depth`` above the plate, H its height above the first-touch point (the radius of the round
  tips, the fingerpad's axis height at the stage's orientation). The sensor rides the stage's depth and
  planar axes and turns with their yaw psi about the plate normal, not with the roll: plate -> loadcell is the
  translation (x, y, H(theta) - depth + sensor_height) and the rotation psi about z. These are the stage's
  own axes: in load mode the held plate moves under the fingertip, and its pose in this (the rig's) plate
  frame is on ``~/joint_states`` (``plate_x``, ``plate_y``, ``plate_yaw``).
- fingertip: origin at the fingertip base (``sensor_height`` below the loadcell origin), turned about
  the y axis (the finger's axial direction in the model, about which the orientation rolls its section)
  by the section's geometric rotation phi: theta on the round tips, atan2(b sin theta, a cos theta) on the
  fingerpad (``fingerpad.section_angle``), so that its x axis is the section's u (radial) axis.

A transform parent -> child is (t, q): the child's origin in parent coordinates and the rotation that
takes child coordinates to parent ones, p_parent = R(q) p_child + t (the ROS TF convention).
"""

from __future__ import annotations

import dataclasses
import math

from fingertip_sim.model.config import FingertipConfig
from fingertip_sim.model.fingerpad import section_angle
from fingertip_sim.model.shapes import fingerpad_of

Vector = tuple[float, float, float]
Quaternion = tuple[float, float, float, float]  # (x, y, z, w), as geometry_msgs/Quaternion
IDENTITY: Quaternion = (0.0, 0.0, 0.0, 1.0)


@dataclasses.dataclass(frozen=True)
class Transform:
    """A rigid transform parent -> child: child origin ``translation`` [m] and ``rotation`` in the parent."""

    translation: Vector
    rotation: Quaternion = IDENTITY

    def apply(self, point: Vector) -> Vector:
        """``point`` given in the child frame, in parent coordinates: R p + t."""
        rx, ry, rz = _rotate(self.rotation, point)
        tx, ty, tz = self.translation
        return (rx + tx, ry + ty, rz + tz)

    def then(self, child: Transform) -> Transform:
        """parent -> grandchild, ``child`` being this frame's child -> grandchild transform."""
        return Transform(self.apply(child.translation), _multiply(self.rotation, child.rotation))


def base_height(config: FingertipConfig, theta: float) -> float:
    """H: height of the fingertip base above its first-touch point at orientation ``theta`` [m]."""
    if config.shape == "fingerpad":
        return fingerpad_of(config, theta).axis_height
    return float(config.radius)  # hemisphere and cylinder: the base plane through the centre


def section_rotation(config: FingertipConfig, theta: float) -> float:
    """phi: the geometric rotation of the fingertip's section at orientation ``theta`` [rad]."""
    if config.shape == "fingerpad":
        return section_angle(theta, config.fingerpad_major, config.fingerpad_minor)
    return float(theta)  # a round section: parametric and geometric angle agree


def plate_to_loadcell(
    config: FingertipConfig, depth: float, x: float, theta: float, y: float = 0.0, yaw: float = 0.0
) -> Transform:
    """The loadcell frame in the plate frame for the stage at ``depth``, ``x``, ``y`` [m], roll ``theta`` and
    ``yaw`` about the plate normal [rad] (the loadcell turns with the yaw, not with the roll)."""
    z = base_height(config, theta) - float(depth) + float(config.sensor_height)
    if yaw == 0.0:
        return Transform((float(x), float(y), z))
    return Transform((float(x), float(y), z), (0.0, 0.0, math.sin(0.5 * yaw), math.cos(0.5 * yaw)))


def loadcell_to_fingertip(config: FingertipConfig, theta: float) -> Transform:
    """The fingertip frame (base, rolled by phi about y) in the loadcell frame."""
    half = 0.5 * section_rotation(config, theta)
    return Transform((0.0, 0.0, -float(config.sensor_height)), (0.0, math.sin(half), 0.0, math.cos(half)))


def _multiply(a: Quaternion, b: Quaternion) -> Quaternion:
    ax, ay, az, aw = a
    bx, by, bz, bw = b
    return (
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
        aw * bw - ax * bx - ay * by - az * bz,
    )


def _rotate(q: Quaternion, v: Vector) -> Vector:
    x, y, z, _w = _multiply(_multiply(q, (v[0], v[1], v[2], 0.0)), (-q[0], -q[1], -q[2], q[3]))
    return (x, y, z)
