"""The per-step contract between the stage and the contact model: what goes in, what comes out.

Frames and signs (SI units throughout):
- Plate frame: origin at the first-touch point of the undeformed fingertip on the plate, z up
  (out of the plate, toward the fingertip base), x along the slide axis, y lateral.
- ``StageInput.depth`` is how far the fingertip base has been lowered since first touch (> 0 presses).
- ``StageInput.x, y`` is the displacement of the fingertip base (the cantilever roots) in the plate
  plane since the last reset; ``vx, vy`` its velocity.
- ``StageInput.psi`` is the base's yaw [rad] about the plate normal through the fingertip's axis (at reset
  the normal through the first-touch point), positive counter-clockwise seen from +z; ``omega`` its rate
  [rad/s]. The roots move rigidly: a root at r_i from the axis sits at (x, y) + R(psi) r_i, velocity
  (vx - omega y_i', vy + omega x_i') with r_i' = R(psi) r_i.
- ``ContactState.force`` is the force the plate exerts on the fingertip, in the plate frame:
  ``force[2] > 0`` while pressed; friction opposes the base's motion, so sliding +x gives
  ``force[0] < 0``. ``ContactState.moment`` is the moment of those forces about the model's moment
  origin (``FingertipConfig.sensor_height`` above the fingertip base, on its axis). The origin lies on the
  yaw axis, so ``moment[2]`` (``ContactState.torque_z``) is the torque about the plate normal through the
  contact's axis, whatever the planar motion.
"""

from __future__ import annotations

import dataclasses
import enum

import numpy as np
import numpy.typing as npt

FloatArray = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]
IntArray = npt.NDArray[np.int64]

# The columns of a packed batch output row (what batch kernels write, see ``BatchOutputs.from_columns``).
BATCH_COLUMNS = (
    "force_x",
    "force_y",
    "force_z",
    "moment_x",
    "moment_y",
    "moment_z",
    "stick_ratio",
    "contact_area",
    "phase",
    "n_contact",
    "elastic_energy",
)
B_FORCE, B_MOMENT, B_STICK, B_AREA, B_PHASE, B_NCONTACT, B_ENERGY = 0, 3, 6, 7, 8, 9, 10


class Phase(enum.IntEnum):
    """Contact phase, as published on ``~/contact/phase``."""

    NO_CONTACT = 0
    STICK = 1
    PARTIAL_SLIP = 2
    GROSS_SLIP = 3


@dataclasses.dataclass(frozen=True)
class StageInput:
    """Kinematic state of the fingertip base for one step (see module docstring for frames)."""

    depth: float = 0.0
    x: float = 0.0
    y: float = 0.0
    vx: float = 0.0
    vy: float = 0.0
    theta: float = 0.0
    psi: float = 0.0  # yaw about the plate normal through the axis [rad]
    omega: float = 0.0  # its rate [rad/s]


# The columns of a batch input row (``Fingertip.run``), in StageInput's field order: psi, omega last.
STAGE_FIELDS = tuple(f.name for f in dataclasses.fields(StageInput))


@dataclasses.dataclass
class NodeArrays:
    """Per contact node outputs; every array has the contact-node count as its first dimension."""

    position: FloatArray  # (n, 3) node position in the plate frame [m]
    normal_force: FloatArray  # (n,) [N], >= 0
    friction_force: FloatArray  # (n, 2) plate on node, in-plane [N]
    displacement: FloatArray  # (n, 2) free end relative to its root, in-plane [m]
    stick: BoolArray  # (n,) True where the node sticks to the plate
    area: FloatArray  # (n,) tributary area of each node [m^2]


@dataclasses.dataclass
class ContactState:
    """Everything the model reports after one step."""

    force: FloatArray  # (3,) plate on fingertip, plate frame [N]
    moment: FloatArray  # (3,) about the moment origin [N m]
    contact_area: float  # [m^2]
    stick_ratio: float  # area-weighted fraction of the contact that sticks, 1.0 with no contact
    phase: Phase
    n_contact: int
    nodes: NodeArrays | None = None  # None for tiers without per-node state, or no contact
    # Elastic energy stored in the fingertip (cantilevers + surface) [J]; nan where a tier does not report
    # it. The stability study checks that the stage's work never falls short of its change.
    elastic_energy: float = float("nan")
    # Tiers whose surface nodes carry mass: their kinetic energy [J] and the sum of their m a [N]. The plate's
    # force is then not the base's: the stage pushes the base with inertial_force - force (None: massless).
    kinetic_energy: float = 0.0
    inertial_force: FloatArray | None = None
    # ... and the moment of their m a about the yaw axis [N m]: the stage twists with inertial_torque - torque_z
    inertial_torque: float = 0.0

    @property
    def normal_force(self) -> float:
        return float(self.force[2])

    @property
    def tangential_force(self) -> FloatArray:
        return self.force[:2]

    @property
    def torque_z(self) -> float:
        """Torque of the plate on the fingertip about the plate normal through its axis [N m] (= moment[2])."""
        return float(self.moment[2])

    def is_finite(self) -> bool:
        ok = bool(np.all(np.isfinite(self.force)) and np.all(np.isfinite(self.moment)))
        ok = ok and np.isfinite(self.contact_area) and np.isfinite(self.stick_ratio)
        if self.nodes is not None:
            ok = ok and all(
                bool(np.all(np.isfinite(a)))
                for a in (
                    self.nodes.position,
                    self.nodes.normal_force,
                    self.nodes.friction_force,
                    self.nodes.displacement,
                )
            )
        return ok


@dataclasses.dataclass
class BatchOutputs:
    """What ``Fingertip.run`` reports for K steps: row k is the ``ContactState`` after step k, without nodes."""

    force: FloatArray  # (K, 3) plate on fingertip, plate frame [N]
    moment: FloatArray  # (K, 3) [N m]
    stick_ratio: FloatArray  # (K,)
    contact_area: FloatArray  # (K,) [m^2]
    phase: IntArray  # (K,) Phase values
    n_contact: IntArray  # (K,)
    elastic_energy: FloatArray  # (K,) [J], nan where the tier does not report it

    def __len__(self) -> int:
        return int(self.stick_ratio.shape[0])

    @classmethod
    def from_columns(cls, packed: FloatArray) -> BatchOutputs:
        """Views of a (K, len(BATCH_COLUMNS)) array (phase and contact count converted to integers)."""
        return cls(
            force=packed[:, B_FORCE : B_FORCE + 3],
            moment=packed[:, B_MOMENT : B_MOMENT + 3],
            stick_ratio=packed[:, B_STICK],
            contact_area=packed[:, B_AREA],
            phase=packed[:, B_PHASE].astype(np.int64),
            n_contact=packed[:, B_NCONTACT].astype(np.int64),
            elastic_energy=packed[:, B_ENERGY],
        )


def pack_state(state: ContactState, row: FloatArray) -> None:
    """Write ``state`` into one row of the packed batch layout (``BATCH_COLUMNS``)."""
    row[B_FORCE : B_FORCE + 3] = state.force
    row[B_MOMENT : B_MOMENT + 3] = state.moment
    row[B_STICK] = state.stick_ratio
    row[B_AREA] = state.contact_area
    row[B_PHASE] = int(state.phase)
    row[B_NCONTACT] = state.n_contact
    row[B_ENERGY] = state.elastic_energy


def no_contact_state() -> ContactState:
    """The state while the fingertip is off the plate: nothing computed per node."""
    return ContactState(
        force=np.zeros(3),
        moment=np.zeros(3),
        contact_area=0.0,
        stick_ratio=1.0,
        phase=Phase.NO_CONTACT,
        n_contact=0,
        nodes=None,
        elastic_energy=0.0,
    )
