"""The virtual stage that carries the fingertip: depth, planar slide and yaw, roll, and the held plate.

Pure Python (no ROS), shared by the node and the offline simulator. It owns the motion of the
fingertip base: commands are *targets* that the stage reaches within its speed, acceleration and
travel limits, never teleports.

Axes (plate frame of ``fingertip_sim.model.state``):
- depth ``z``: how far the base is lowered since first touch [m], > 0 presses. Two modes:
  position control (``command("depth", d)``: a time-optimal approach at ``max_speed_z`` /
  ``max_accel_z``) and normal-force control (``command("normal_force", f)``: a PID on the normal-force
  error whose output is the depth velocity, as the thesis's rig held the normal force while sliding).
- planar axes ``x``, ``y`` and yaw ``psi`` about the plate normal through the fingertip's axis, driven in one
  of two modes (``PlanarMode``):

  - velocity mode (the papers' rig): the stage moves the fingertip over the clamped plate at the commanded
    velocities ``velocity`` (x) [m/s], ``velocity_y`` [m/s] and ``yaw_rate`` [rad/s], reached at the axis's
    acceleration limit and braked so that each axis stops at its travel limit (``travel_x``, ``travel_y``,
    ``yaw_travel``);
  - load mode (a held object): the stage's planar axes brake to rest and hold, and the plate is free, an
    object of ``plate_mass`` and ``plate_yaw_inertia`` pushed by the commanded load ``load_x``, ``load_y`` [N]
    (world frame) and ``load_torque`` [N m] and held by the contact's friction (``fingertip_sim.sim.plate``).
    The same travel and speed limits bound the fingertip's motion relative to the plate: at a travel limit
    the plate stops dead against it, beyond a speed limit it is held to it (``planar_limit`` says which).

  A velocity command switches to velocity mode (clamping the plate where it is, the other velocity targets
  zero until commanded), a load command to load mode (the other load components zero until commanded).
  The model sees the fingertip's pose relative to the plate, in the plate's frame (``input``).
- orientation ``theta``: the finger's roll about its own axial axis [rad], position control.

The default limits are those of the Thorlabs LTS150 stages of the thesis's rig (150 mm travel, 50 mm/s):
``travel_x = 75 mm`` either side of the start, ``max_speed_x = 50 mm/s``.

Commands are checked before they are accepted: NaN, inf and values beyond a limit raise
``CommandError`` whose message names the value and the limit; a rejected command leaves the stage
on its previous target. The depth limit is the fingertip's own (``Fingertip.max_depth``, strictly inside
where every tier is valid) when it is below ``depth_max``: a depth command beyond it is refused, and force
control saturates there (``force_saturated``) instead of pressing on.
"""

from __future__ import annotations

import dataclasses
import enum
import math
from typing import Literal

from fingertip_sim.model.params import spec, validate
from fingertip_sim.model.state import StageInput
from fingertip_sim.sim.plate import Plate, world_to_plate

CommandKind = Literal[
    "depth", "normal_force", "velocity", "orientation", "velocity_y", "yaw_rate", "load_x", "load_y", "load_torque"
]
COMMAND_KINDS: tuple[CommandKind, ...] = (
    "depth", "normal_force", "velocity", "orientation", "velocity_y", "yaw_rate", "load_x", "load_y", "load_torque"
)
COMMAND_UNITS: dict[str, str] = {
    "depth": "m", "normal_force": "N", "velocity": "m/s", "orientation": "rad", "velocity_y": "m/s",
    "yaw_rate": "rad/s", "load_x": "N", "load_y": "N", "load_torque": "N m",
}
VELOCITY_KINDS = ("velocity", "velocity_y", "yaw_rate")  # x, y, yaw
LOAD_KINDS = ("load_x", "load_y", "load_torque")


class CommandError(ValueError):
    """A stage command is not finite or beyond a limit; the message names the value and the limit."""


class DepthMode(enum.IntEnum):
    """How the depth axis is driven."""

    POSITION = 0
    FORCE = 1


class PlanarMode(enum.IntEnum):
    """How the planar axes (x, y, yaw) are driven: the stage moves over a clamped plate, or a load moves the plate."""

    VELOCITY = 0
    LOAD = 1


@dataclasses.dataclass(frozen=True)
class StageConfig:
    """Limits and force-control gains of the virtual stage (SI units); ROS parameters ``stage.*``."""

    max_speed_z: float = spec(0.02, unit="m/s", description="depth axis speed limit", low=0.0, high=1.0, low_open=True)
    max_accel_z: float = spec(
        0.5, unit="m/s^2", description="depth axis acceleration limit", low=0.0, high=100.0, low_open=True
    )
    depth_min: float = spec(
        -0.005, unit="m", description="highest stage position (negative: above first touch)", low=-0.1, high=0.0
    )
    depth_max: float = spec(
        0.02, unit="m", description="depth travel limit (the fingertip's own max depth also applies)",
        low=0.0, high=0.1, low_open=True,
    )
    max_speed_x: float = spec(
        0.05, unit="m/s", description="slide axis speed limit (LTS150: 50 mm/s)", low=0.0, high=1.0, low_open=True
    )
    max_accel_x: float = spec(
        0.5, unit="m/s^2", description="slide axis acceleration limit", low=0.0, high=100.0, low_open=True
    )
    travel_x: float = spec(
        0.075, unit="m", description="slide travel either side of the start (LTS150: 150 mm)", low=0.0, high=1.0,
        low_open=True,
    )
    max_speed_y: float = spec(
        0.05, unit="m/s", description="lateral axis speed limit", low=0.0, high=1.0, low_open=True
    )
    max_accel_y: float = spec(
        0.5, unit="m/s^2", description="lateral axis acceleration limit", low=0.0, high=100.0, low_open=True
    )
    travel_y: float = spec(
        0.075, unit="m", description="lateral travel either side of the start", low=0.0, high=1.0, low_open=True
    )
    max_yaw_rate: float = spec(
        2.0, unit="rad/s", description="yaw (about the plate normal) speed limit", low=0.0, high=100.0, low_open=True
    )
    max_yaw_accel: float = spec(
        20.0, unit="rad/s^2", description="yaw acceleration limit", low=0.0, high=1.0e4, low_open=True
    )
    yaw_travel: float = spec(
        math.pi, unit="rad", description="yaw travel either side of the start", low=0.0, high=2.0 * math.pi,
        low_open=True,
    )
    max_angular_speed: float = spec(
        2.0, unit="rad/s", description="roll (orientation) speed limit", low=0.0, high=100.0, low_open=True
    )
    max_angular_accel: float = spec(
        20.0, unit="rad/s^2", description="roll acceleration limit", low=0.0, high=1.0e4, low_open=True
    )
    theta_max: float = spec(
        math.pi, unit="rad", description="roll travel either side of zero", low=0.0, high=2.0 * math.pi
    )
    max_load: float = spec(
        50.0, unit="N", description="largest load force component accepted (load mode)", low=0.0, high=1.0e4,
        low_open=True,
    )
    max_load_torque: float = spec(
        1.0, unit="N m", description="largest load torque accepted (load mode)", low=0.0, high=100.0, low_open=True
    )
    plate_mass: float = spec(
        0.2, unit="kg", description="mass of the held plate (load mode)", low=1.0e-3, high=1.0e3
    )
    plate_yaw_inertia: float = spec(
        2.0e-4, unit="kg m^2", description="yaw inertia of the held plate about its reference point (load mode)",
        low=1.0e-7, high=100.0,
    )
    plate_damping: float = spec(
        2.0, unit="N s/m", description="viscous damping of the plate's slide (load mode)", low=0.0, high=1.0e4
    )
    plate_yaw_damping: float = spec(
        5.0e-4, unit="N m s/rad", description="viscous damping of the plate's yaw (load mode)", low=0.0, high=100.0
    )
    max_normal_force: float = spec(
        20.0, unit="N", description="largest normal-force set-point accepted", low=0.0, high=1000.0, low_open=True
    )
    force_kp: float = spec(
        0.02, unit="m/(N s)", description="force control: depth velocity per newton of error", low=0.0, high=10.0
    )
    force_ki: float = spec(
        0.1, unit="m/(N s^2)", description="force control: integral gain", low=0.0, high=1000.0
    )
    force_kd: float = spec(
        0.0, unit="m/N", description="force control: derivative gain (on the measured force)", low=0.0, high=1.0
    )

    def validated(self) -> StageConfig:
        validate(self, "stage.")
        return self


@dataclasses.dataclass(frozen=True)
class StageState:
    """A snapshot of the stage: where it is, how fast it moves, and what it is heading for.

    ``x``, ``y``, ``yaw`` (and their rates) are the stage's own planar axes in the world (rig) frame;
    ``plate_*`` the plate's pose and velocity there (zero until load mode moves it). The model sees their
    difference, in the plate's frame (``Stage.input``). ``omega`` is the roll rate (of ``theta``).
    """

    mode: DepthMode
    depth: float
    vz: float
    x: float
    vx: float
    theta: float
    omega: float
    depth_target: float
    force_target: float
    velocity_target: float
    theta_target: float
    planar_mode: PlanarMode = PlanarMode.VELOCITY
    y: float = 0.0
    vy: float = 0.0
    yaw: float = 0.0
    yaw_rate: float = 0.0
    velocity_y_target: float = 0.0
    yaw_rate_target: float = 0.0
    load: tuple[float, float, float] = (0.0, 0.0, 0.0)
    plate_x: float = 0.0
    plate_y: float = 0.0
    plate_yaw: float = 0.0
    plate_vx: float = 0.0
    plate_vy: float = 0.0
    plate_yaw_rate: float = 0.0


def _approach(pos: float, vel: float, target: float, v_max: float, a_max: float, dt: float) -> tuple[float, float]:
    """One step of a time-optimal move to ``target``: brake in time, never overshoot, end at rest."""
    err = target - pos
    if abs(err) <= a_max * dt * dt and abs(vel) <= a_max * dt:
        return target, 0.0
    v_des = math.copysign(min(v_max, _stopping_speed(abs(err), a_max, dt)), err)
    return _track(pos, vel, v_des, a_max, dt)


def _stopping_speed(room: float, a_max: float, dt: float) -> float:
    """The largest speed for this step from which braking at a_max in steps of dt stops within ``room``.

    Moving n steps at speeds n, n-1, ..., 1 times a_max dt covers a_max dt^2 n (n + 1) / 2, so the
    discrete braking curve is (sqrt(a^2 dt^2 + 8 a room) - a dt) / 2, not the continuous sqrt(2 a room),
    which would leave the last steps short of the room they need; room / dt caps the final step.
    """
    adt = a_max * dt
    return min((math.sqrt(adt * adt + 8.0 * a_max * room) - adt) / 2.0, room / dt)


def _track(pos: float, vel: float, v_des: float, a_max: float, dt: float) -> tuple[float, float]:
    dv = min(max(v_des - vel, -a_max * dt), a_max * dt)
    vel += dv
    return pos + vel * dt, vel


def _brake_at_limits(pos: float, v_des: float, lo: float, hi: float, a_max: float, dt: float) -> float:
    """Clip a desired velocity so the axis can still stop inside [lo, hi]."""
    if v_des > 0.0:
        room = max(hi - pos, 0.0)
        v_des = min(v_des, _stopping_speed(room, a_max, dt))
    elif v_des < 0.0:
        room = max(pos - lo, 0.0)
        v_des = max(v_des, -_stopping_speed(room, a_max, dt))
    return v_des


def _hard_stop(pos: float, vel: float, lo: float, hi: float) -> tuple[float, float]:
    """Keep an axis inside its travel; a real overshoot (not round-off) stops it dead."""
    if lo <= pos <= hi:
        return pos, vel
    clipped = min(max(pos, lo), hi)
    return clipped, (vel if abs(pos - clipped) < 1e-12 else 0.0)


class Stage:
    """The stage's state and its fixed-step motion; see the module docstring for axes and modes."""

    _depth_target: float
    _force_target: float
    _velocity_target: float
    _velocity_y_target: float
    _yaw_rate_target: float
    _theta_target: float
    _load: tuple[float, float, float]
    _yaw: float
    _yaw_rate: float

    def __init__(
        self, config: StageConfig | None = None, max_depth: float = math.inf, max_orientation: float = math.inf,
        yaw_refusal: str | None = None,
    ) -> None:
        self._config = (config or StageConfig()).validated()
        self._model_max_depth = max_depth
        self._model_max_orientation = max_orientation
        self._yaw_refusal = yaw_refusal
        self.plate_refusal = ""  # why load mode is refused (a plate too light for the step), set by the pipeline
        self.yaw_zeroed = False  # reconfigure turned the yaw back to 0 for a model without it (the pipeline says so)
        c = self._config
        self.plate = Plate(c.plate_mass, c.plate_yaw_inertia, c.plate_damping, c.plate_yaw_damping)
        self.reset()

    # ------------------------------------------------------------------ configuration
    @property
    def config(self) -> StageConfig:
        return self._config

    @property
    def depth_limit(self) -> float:
        """Deepest admissible depth: the stage travel or the fingertip's own limit, whichever is less."""
        return min(self._config.depth_max, self._model_max_depth)

    @property
    def orientation_limit(self) -> float:
        """Largest admissible |theta| [rad]: the stage's rotation travel or the fingertip's own, whichever is less."""
        return min(self._config.theta_max, self._model_max_orientation)

    def reconfigure(
        self,
        config: StageConfig | None = None,
        max_depth: float | None = None,
        max_orientation: float | None = None,
        yaw_refusal: str | None = "",
    ) -> None:
        """New limits or gains (and/or a new fingertip depth limit); the motion state is kept.

        Targets that the new limits no longer admit are pulled inside them, so the stage moves back
        within its travel at its (new) speed limits rather than jumping. ``yaw_refusal`` "" keeps it.
        """
        if config is not None:
            self._config = config.validated()
        if max_depth is not None:
            self._model_max_depth = max_depth
        if max_orientation is not None:
            self._model_max_orientation = max_orientation
        if yaw_refusal != "":
            self._yaw_refusal = yaw_refusal
        if self._yaw_refusal and (self._yaw or self._yaw_rate or self.plate.yaw or self.plate.wz):
            # a model without yaw cannot take a turned base: back to 0 (a jump, said by the pipeline)
            self._yaw = self._yaw_rate = self.plate.yaw = self.plate.wz = 0.0
            self.yaw_zeroed = True
        self.plate_refusal = ""  # why load mode is refused (a plate too light for the step), set by the pipeline
        self.yaw_zeroed = False  # reconfigure turned the yaw back to 0 for a model without it (the pipeline says so)
        c = self._config
        self._depth_target = min(max(self._depth_target, c.depth_min), self.depth_limit)
        self._force_target = min(self._force_target, c.max_normal_force)
        self._velocity_target = min(max(self._velocity_target, -c.max_speed_x), c.max_speed_x)
        self._velocity_y_target = min(max(self._velocity_y_target, -c.max_speed_y), c.max_speed_y)
        yaw_rate_max = 0.0 if self._yaw_refusal else c.max_yaw_rate
        self._yaw_rate_target = min(max(self._yaw_rate_target, -yaw_rate_max), yaw_rate_max)
        self._theta_target = min(max(self._theta_target, -self.orientation_limit), self.orientation_limit)
        lx, ly, lt = self._load
        t_max = 0.0 if self._yaw_refusal else c.max_load_torque
        self._load = (_clip(lx, c.max_load), _clip(ly, c.max_load), _clip(lt, t_max))
        plate = self.plate
        plate.mass, plate.yaw_inertia = c.plate_mass, c.plate_yaw_inertia
        plate.damping, plate.yaw_damping = c.plate_damping, c.plate_yaw_damping

    def reset(self) -> None:
        """Back to the start: depth 0, at rest, position control, velocity mode, every target zero."""
        self._mode = DepthMode.POSITION
        self._planar_mode = PlanarMode.VELOCITY
        self._z = 0.0
        self._vz = 0.0
        self._x = 0.0
        self._vx = 0.0
        self._y = 0.0
        self._vy = 0.0
        self._yaw = 0.0
        self._yaw_rate = 0.0
        self._theta = 0.0
        self._omega = 0.0
        self._depth_target = 0.0
        self._force_target = 0.0
        self._velocity_target = 0.0
        self._velocity_y_target = 0.0
        self._yaw_rate_target = 0.0
        self._theta_target = 0.0
        self._load = (0.0, 0.0, 0.0)
        self._integral = 0.0
        self._last_force: float | None = None
        self._force_saturated = False
        self._plate_moved = False  # the plate has left the origin: the model's input needs the relative pose
        self.planar_limit = ""  # which limit held the plate in the last step ("" if none)
        self.plate.reset()

    # ------------------------------------------------------------------ commands
    def limits(self, kind: str) -> tuple[float, float, str]:
        """(low, high, what the limit is) admitted for a command kind."""
        c = self._config
        if kind == "depth":
            what = "fingertip max depth" if self._model_max_depth < c.depth_max else "stage.depth_max"
            return c.depth_min, self.depth_limit, what
        if kind == "normal_force":
            return 0.0, c.max_normal_force, "stage.max_normal_force"
        if kind == "velocity":
            return -c.max_speed_x, c.max_speed_x, "stage.max_speed_x"
        if kind == "orientation":
            what = "fingertip max orientation" if self._model_max_orientation < c.theta_max else "stage.theta_max"
            return -self.orientation_limit, self.orientation_limit, what
        if kind == "velocity_y":
            return -c.max_speed_y, c.max_speed_y, "stage.max_speed_y"
        if kind in ("load_x", "load_y"):
            return -c.max_load, c.max_load, "stage.max_load"
        if kind in ("yaw_rate", "load_torque"):
            if self._yaw_refusal:
                return 0.0, 0.0, self._yaw_refusal
            if kind == "yaw_rate":
                return -c.max_yaw_rate, c.max_yaw_rate, "stage.max_yaw_rate"
            return -c.max_load_torque, c.max_load_torque, "stage.max_load_torque"
        raise CommandError(f"unknown stage command {kind!r}: must be one of {', '.join(COMMAND_KINDS)}")

    def check(self, kind: str, value: float) -> float:
        """``value`` as a float if ``kind`` admits it, else CommandError naming the value and the limit."""
        lo, hi, what = self.limits(kind)
        unit = COMMAND_UNITS[kind]
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise CommandError(f"{kind} = {value!r} is not a number [{unit}]")
        v = float(value)
        if not math.isfinite(v):
            raise CommandError(f"{kind} = {v!r} is not finite; it must be in [{lo:g}, {hi:g}] {unit}")
        if v < lo or v > hi:
            raise CommandError(
                f"{kind} = {v:g} {unit} is beyond the limit: must be in [{lo:g}, {hi:g}] {unit} ({what})"
            )
        if self.plate_refusal and kind in LOAD_KINDS:
            raise CommandError(f"{kind} = {v:g} {unit} refused, no load mode: {self.plate_refusal}")
        return v

    def command(self, kind: str, value: float) -> None:
        """Set a new target (validated first; a rejected command changes nothing)."""
        v = self.check(kind, value)
        if kind == "depth":
            self._mode = DepthMode.POSITION
            self._depth_target = v
            self._force_saturated = False
        elif kind == "normal_force":
            if self._mode != DepthMode.FORCE:
                self._integral = 0.0
                self._last_force = None
            self._mode = DepthMode.FORCE
            self._force_target = v
        elif kind in VELOCITY_KINDS:
            if self._planar_mode == PlanarMode.LOAD:  # the rig clamps the plate where it is
                self._planar_mode = PlanarMode.VELOCITY
                self.plate.stop()
                self._load = (0.0, 0.0, 0.0)
                self.planar_limit = ""
            if kind == "velocity":
                self._velocity_target = v
            elif kind == "velocity_y":
                self._velocity_y_target = v
            else:
                self._yaw_rate_target = v
        elif kind in LOAD_KINDS:
            if self._planar_mode == PlanarMode.VELOCITY:  # the stage holds still, the plate is let go
                self._planar_mode = PlanarMode.LOAD
                self._velocity_target = self._velocity_y_target = self._yaw_rate_target = 0.0
                self._load = (0.0, 0.0, 0.0)
            i = LOAD_KINDS.index(kind)
            load = list(self._load)
            load[i] = v
            self._load = (load[0], load[1], load[2])
        else:
            self._theta_target = v

    # ------------------------------------------------------------------ motion
    def step(
        self, dt: float, normal_force: float = 0.0, contact: tuple[float, float, float] = (0.0, 0.0, 0.0)
    ) -> StageInput:
        """Advance the stage by ``dt`` [s]; ``normal_force`` [N] is the force the PID holds in force control.

        The caller passes the normal force and ``contact`` = (Fx, Fy, Tz) of the previous model step (plate on
        fingertip, plate frame, torque about the fingertip's axis): load mode moves the plate with them.
        """
        if not (dt > 0.0 and math.isfinite(dt)):
            raise CommandError(f"dt = {dt!r} s must be > 0 and finite")
        c = self._config
        lo, hi = c.depth_min, self.depth_limit
        if self._mode == DepthMode.POSITION:
            self._z, self._vz = _approach(self._z, self._vz, self._depth_target, c.max_speed_z, c.max_accel_z, dt)
        else:
            f = normal_force if math.isfinite(normal_force) else 0.0
            err = self._force_target - f
            dfdt = 0.0 if self._last_force is None else (f - self._last_force) / dt
            self._last_force = f
            v_des = c.force_kp * err + c.force_ki * self._integral - c.force_kd * dfdt
            v_lim = min(max(v_des, -c.max_speed_z), c.max_speed_z)
            v_lim = _brake_at_limits(self._z, v_lim, lo, hi, c.max_accel_z, dt)
            # conditional integration: no wind-up while the output is limited
            if v_lim == v_des or (err > 0.0) != (v_des > 0.0):
                self._integral += err * dt
            self._z, self._vz = _track(self._z, self._vz, v_lim, c.max_accel_z, dt)
        self._z, self._vz = _hard_stop(self._z, self._vz, lo, hi)
        if self._mode == DepthMode.FORCE:  # the PID asks for more depth than the limit gives
            self._force_saturated = self._z >= hi and v_des > 0.0

        v_des = _brake_at_limits(self._x, self._velocity_target, -c.travel_x, c.travel_x, c.max_accel_x, dt)
        self._x, self._vx = _track(self._x, self._vx, v_des, c.max_accel_x, dt)
        self._x, self._vx = _hard_stop(self._x, self._vx, -c.travel_x, c.travel_x)
        if self._vy or self._velocity_y_target or self._y:
            v_des = _brake_at_limits(self._y, self._velocity_y_target, -c.travel_y, c.travel_y, c.max_accel_y, dt)
            self._y, self._vy = _track(self._y, self._vy, v_des, c.max_accel_y, dt)
            self._y, self._vy = _hard_stop(self._y, self._vy, -c.travel_y, c.travel_y)
        if self._yaw_rate or self._yaw_rate_target or self._yaw:
            v_des = _brake_at_limits(self._yaw, self._yaw_rate_target, -c.yaw_travel, c.yaw_travel, c.max_yaw_accel, dt)
            self._yaw, self._yaw_rate = _track(self._yaw, self._yaw_rate, v_des, c.max_yaw_accel, dt)
            self._yaw, self._yaw_rate = _hard_stop(self._yaw, self._yaw_rate, -c.yaw_travel, c.yaw_travel)
        if self._planar_mode == PlanarMode.LOAD:
            self._move_plate(dt, contact)

        self._theta, self._omega = _approach(
            self._theta, self._omega, self._theta_target, c.max_angular_speed, c.max_angular_accel, dt
        )
        return self.input

    def _move_plate(self, dt: float, contact: tuple[float, float, float]) -> None:
        """Load mode: the free plate moves under the load and the contact, within the planar axes' limits."""
        c, plate = self._config, self.plate
        ax, ay = world_to_plate(self._x - plate.x, self._y - plate.y, plate.yaw)
        fx, fy, tz = (v if math.isfinite(v) else 0.0 for v in contact)
        yaw_free = self._yaw_refusal is None
        plate.step(dt, self._load, (fx, fy, tz if yaw_free else 0.0), (ax, ay))
        if not yaw_free:  # a tier without yaw holds the plate's yaw (no torque can act on the contact)
            plate.yaw, plate.wz = 0.0, 0.0
        self._plate_moved = True
        held: list[str] = []
        # the fingertip's travel relative to the plate and its speed over it are the axes' own limits
        plate.x, plate.vx = _bounded(plate.x, plate.vx, self._x, c.travel_x, c.max_speed_x,
                                     ("x", "max_speed_x", "travel_x"), held)
        plate.y, plate.vy = _bounded(plate.y, plate.vy, self._y, c.travel_y, c.max_speed_y,
                                     ("y", "max_speed_y", "travel_y"), held)
        plate.yaw, plate.wz = _bounded(plate.yaw, plate.wz, self._yaw, c.yaw_travel, c.max_yaw_rate,
                                       ("yaw", "max_yaw_rate", "yaw_travel"), held)
        self.planar_limit = ", ".join(held)

    @property
    def planar_mode(self) -> PlanarMode:
        return self._planar_mode

    @property
    def force_saturated(self) -> bool:
        """Force control holds the depth axis at its limit while its PID asks to press deeper: the set-point is
        beyond what the fingertip carries there."""
        return self._force_saturated

    @property
    def input(self) -> StageInput:
        """The fingertip's pose relative to the plate, in the plate's frame, as the contact model takes it."""
        if not self._plate_moved:
            return StageInput(depth=self._z, x=self._x, y=self._y, vx=self._vx, vy=self._vy, theta=self._theta,
                              psi=self._yaw, omega=self._yaw_rate)
        plate = self.plate
        x, y = world_to_plate(self._x - plate.x, self._y - plate.y, plate.yaw)
        vx, vy = world_to_plate(self._vx - plate.vx, self._vy - plate.vy, plate.yaw)
        # the plate frame turns at wz under the axis: d/dt R(-yaw) d = R(-yaw) d' - wz J R(-yaw) d
        return StageInput(depth=self._z, x=x, y=y, vx=vx + plate.wz * y, vy=vy - plate.wz * x, theta=self._theta,
                          psi=self._yaw - plate.yaw, omega=self._yaw_rate - plate.wz)

    @property
    def state(self) -> StageState:
        plate = self.plate
        return StageState(
            mode=self._mode,
            depth=self._z,
            vz=self._vz,
            x=self._x,
            vx=self._vx,
            theta=self._theta,
            omega=self._omega,
            depth_target=self._depth_target,
            force_target=self._force_target,
            velocity_target=self._velocity_target,
            theta_target=self._theta_target,
            planar_mode=self._planar_mode,
            y=self._y,
            vy=self._vy,
            yaw=self._yaw,
            yaw_rate=self._yaw_rate,
            velocity_y_target=self._velocity_y_target,
            yaw_rate_target=self._yaw_rate_target,
            load=self._load,
            plate_x=plate.x,
            plate_y=plate.y,
            plate_yaw=plate.yaw,
            plate_vx=plate.vx,
            plate_vy=plate.vy,
            plate_yaw_rate=plate.wz,
        )


def _bounded(pos: float, vel: float, stage_pos: float, travel: float, speed: float, names: tuple[str, str, str],
             held: list[str]) -> tuple[float, float]:
    """The plate's ``pos``, ``vel`` on one axis held to the axis's ``speed`` and to its ``travel`` around the
    stage's ``stage_pos``; what held it is appended to ``held``. ``names``: the axis and its two parameters."""
    axis, speed_name, travel_name = names
    if abs(vel) > speed:
        vel = math.copysign(speed, vel)
        held.append(f"{axis} speed {speed:g} (stage.{speed_name})")
    if abs(pos - stage_pos) > travel:
        pos, vel = stage_pos + math.copysign(travel, pos - stage_pos), 0.0
        held.append(f"{axis} travel {travel:g} (stage.{travel_name})")
    return pos, vel


def _clip(v: float, limit: float) -> float:
    return min(max(v, -limit), limit)
