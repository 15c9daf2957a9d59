"""The plate as a held object in load mode: a rigid body in the plane pushed by a load, held by the contact.

Pure Python (no ROS). In load mode (``fingertip_sim.sim.stage``) the plate is no longer clamped to the rig:
it is an object of mass ``m`` and yaw inertia ``I`` (about the plate normal through its reference point,
the first-touch point of the stage's start) with light viscous damping, free to move in x, y and yaw.
The commanded load acts on it, the fingertip's contact holds it:

    m dv/dt = F_load - R(psi_p) F_c - c v,        I dw/dt = T_load - (T_c + r x F_c) - c_psi w

where ``F_c`` (in the plate's own frame) and ``T_c`` are the force and the torque about the fingertip's axis
of the plate on the fingertip (``ContactState.force[:2]``, ``torque_z``), so the fingertip acts on the
plate with their opposites; ``r`` is the fingertip axis's position in the plate frame, which moves the
torque to the plate's reference point. The load's force is in the world (rig) frame, its torque about
the plate's reference point.

Integration is semi-implicit Euler on the model's step, with the contact force of the previous step (the
model has not stepped yet when the plate moves): the damping is implicit, the contact explicit. That is
stable while the contact's stiffness ``k`` over the plate's mass satisfies ``dt^2 k / m < 4`` (and the same
for yaw, about the plate's reference point). ``plate_refusal`` says why a plate is lighter than
``stable_mass`` (a quarter of that limit) of the whole contact stuck; the stage then refuses load commands.
"""

from __future__ import annotations

import math

Planar = tuple[float, float, float]  # (x [m], y [m], yaw [rad]) or their rates, or (Fx [N], Fy [N], Tz [N m])

# dt^2 k / m below this keeps the explicit contact coupling well inside its limit 4 (a safety factor of 4)
STABLE_STIFFNESS_RATIO = 1.0


def world_to_plate(x: float, y: float, yaw: float) -> tuple[float, float]:
    """A world-frame vector in the frame of a plate turned by ``yaw``: R(-yaw) (x, y)."""
    c, s = math.cos(yaw), math.sin(yaw)
    return c * x + s * y, -s * x + c * y


class Plate:
    """The free plate's pose and velocity in the world (rig) frame; see the module docstring.

    ``mass`` [kg], ``yaw_inertia`` [kg m^2], ``damping`` [N s/m], ``yaw_damping`` [N m s/rad] are checked
    by ``StageConfig`` (the ``stage.plate_*`` parameters).
    """

    def __init__(self, mass: float, yaw_inertia: float, damping: float, yaw_damping: float) -> None:
        self.mass, self.yaw_inertia = mass, yaw_inertia
        self.damping, self.yaw_damping = damping, yaw_damping
        self.reset()

    def reset(self) -> None:
        """At rest at the origin: clamped where the stage started."""
        self.x = self.y = self.yaw = 0.0
        self.vx = self.vy = self.wz = 0.0

    def stop(self) -> None:
        """Clamped where it is (leaving load mode): at rest, pose kept."""
        self.vx = self.vy = self.wz = 0.0

    def step(self, dt: float, load: Planar, contact: Planar, axis: tuple[float, float]) -> None:
        """Advance by ``dt`` under ``load`` (Fx, Fy world frame, Tz) and the previous step's ``contact``
        (Fx, Fy plate frame, Tz about the fingertip axis: plate on fingertip), the axis at ``axis`` (plate frame)."""
        fcx, fcy, tcz = contact
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        # the fingertip pushes the plate with -F_c, turned into the world frame
        fx = load[0] - (c * fcx - s * fcy)
        fy = load[1] - (s * fcx + c * fcy)
        tz = load[2] - (tcz + axis[0] * fcy - axis[1] * fcx)
        m, inertia = self.mass, self.yaw_inertia
        self.vx = (self.vx + dt * fx / m) / (1.0 + dt * self.damping / m)
        self.vy = (self.vy + dt * fy / m) / (1.0 + dt * self.damping / m)
        self.wz = (self.wz + dt * tz / inertia) / (1.0 + dt * self.yaw_damping / inertia)
        self.x += dt * self.vx
        self.y += dt * self.vy
        self.yaw += dt * self.wz

    @property
    def kinetic_energy(self) -> float:
        """[J]"""
        return 0.5 * self.mass * (self.vx * self.vx + self.vy * self.vy) + 0.5 * self.yaw_inertia * self.wz * self.wz


def stable_mass(stiffness: float, dt: float) -> float:
    """The lightest object [kg] (or yaw inertia [kg m^2] for a torsional ``stiffness`` [N m/rad]) whose explicit
    coupling to a contact of ``stiffness`` [N/m] is stable with margin at step ``dt`` [s]."""
    return dt * dt * stiffness / STABLE_STIFFNESS_RATIO


def plate_refusal(
    mass: float, yaw_inertia: float, stiffness: tuple[float, float], dt: float, arm: float
) -> str:
    """Why a plate of ``mass`` [kg] and ``yaw_inertia`` [kg m^2] is too light for its explicit coupling at ``dt``
    [s] to a contact of ``stiffness`` (k_xy, k_yaw) (``Fingertip.stuck_stiffness``) whose axis may sit up to ``arm``
    [m] from the plate's reference point (the yaw stiffness about that point is k_yaw + k_xy arm^2); "" if not."""
    k_xy, k_yaw = stiffness
    for name, value, k, unit in (("plate_mass", mass, k_xy, "kg"),
                                 ("plate_yaw_inertia", yaw_inertia, k_yaw + k_xy * arm * arm, "kg m^2")):
        lightest = stable_mass(k, dt)
        if value < lightest:
            return (f"stage.{name} = {value:g} {unit} is below {lightest:.3g} {unit}, the lightest plate the stuck "
                    f"contact's stiffness {k:.3g} holds stably at dt = {dt:g} s: raise it or the rate")
    return ""
