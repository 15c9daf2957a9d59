"""The per-step simulation pipeline of the node, without ROS: stage -> model -> loadcell, outputs, commands.

One implementation serves the live node (``fingertip_sim.ros.node``, which adds the wall clock, ROS
messages and the recorder) and ``fingertip-sim resimulate`` (which feeds a recorded command log into
a fresh pipeline), so that a re-simulation with the recorded parameters reproduces the recorded
outputs bit for bit.

A step, in this order:

1. commands, resets, tares and configuration changes that are due are applied by the caller at the
   step boundary (``command``, ``reset``, ``tare``, ``apply_configs``), stamped with the simulated time
   ``sim_ns`` *before* the step;
2. the stage moves by ``dt`` (force control feeds back the model's true normal force of the previous
   step), the model steps, and its state is checked: a non-finite or failing step marks a fault, and the
   model is reset (no contact) so the session goes on; force control that reaches the depth limit short
   of its set-point sets ``notice`` (once, as it gets there) and holds the stage at the limit, as does the held
   plate of load mode reaching a travel or speed limit of the planar axes;
3. on every ``decimation``-th step (``rate / wrench_rate``) the loadcell is sampled (seeded noise and
   bias drift over ``dt * decimation``): ``signals_due`` and ``reading`` are set;
4. ``cloud_due`` is set every ``1 / cloud_rate`` of simulated time (the node builds the contact-node
   cloud then, if anyone takes it).

Simulated time is integer nanoseconds: ``sim_ns = k * period_ns`` after ``k`` steps, never reset (a
reset returns model, stage and loadcell to their initial state, not the clock).
"""

from __future__ import annotations

import math
from array import array
from collections.abc import Callable, Mapping
from time import perf_counter_ns
from typing import Any, Protocol

import numpy as np

from fingertip_sim.model.config import FingertipConfig
from fingertip_sim.model.params import ConfigError
from fingertip_sim.model.state import ContactState, StageInput, no_contact_state
from fingertip_sim.sim.loadcell import Loadcell, Reading
from fingertip_sim.sim.plate import plate_refusal
from fingertip_sim.sim.stage import PlanarMode, Stage, StageConfig

CLOUD_FIELDS = ("x", "y", "z", "fn", "ft_x", "ft_y", "u_x", "u_y", "stick")

# names in the command log besides the stage command kinds (fingertip_sim.sim.stage.COMMAND_KINDS)
RESET, TARE, PARAMETERS = "reset", "tare", "parameters"


class ContactModel(Protocol):
    """What the pipeline needs from the contact model facade (``fingertip_sim.model.fingertip.Fingertip``)."""

    def step(self, stage: StageInput, dt: float) -> ContactState: ...

    def reset(self) -> None: ...

    def max_stable_dt(self) -> float | None: ...

    @property
    def max_depth(self) -> float: ...

    @property
    def max_orientation(self) -> float: ...



ModelFactory = Callable[[FingertipConfig], ContactModel]


def default_model_factory(config: FingertipConfig) -> ContactModel:
    from fingertip_sim.model.fingertip import Fingertip

    model: ContactModel = Fingertip(config)
    return model


def finite_summary(state: ContactState) -> bool:
    """The per-step health check: the wrench and the scalar signals are finite (per-node arrays are
    checked when a cloud is built, not every step)."""
    vals = (*state.force.tolist(), *state.moment.tolist(), state.stick_ratio, state.contact_area)
    return all(map(math.isfinite, vals))


def cloud_points(state: ContactState) -> np.ndarray[Any, np.dtype[np.float32]]:
    """The contact nodes as an (n, 9) float32 array in ``CLOUD_FIELDS`` order (n = 0 without nodes)."""
    nodes = state.nodes
    n = 0 if nodes is None else len(nodes.normal_force)
    pts = np.empty((n, len(CLOUD_FIELDS)), dtype=np.float32)
    if nodes is not None and n:
        pts[:, 0:3] = nodes.position
        pts[:, 3] = nodes.normal_force
        pts[:, 4:6] = nodes.friction_force
        pts[:, 6:8] = nodes.displacement
        pts[:, 8] = nodes.stick
    return pts


def period_ns(rate: int) -> int:
    return round(1e9 / rate)


class Pipeline:
    """Stage, model and loadcell stepped on a fixed ``dt``; see the module docstring for one step.

    ``configs`` maps the parameter prefixes to their configurations as ``fingertip_sim.ros.parameters``
    builds them: ``""`` (node settings: ``rate``, ``wrench_rate``, ``cloud_rate``), ``"model."``,
    ``"stage."`` and ``"loadcell."``. Not thread-safe: one thread steps it and applies changes
    between steps (``build_model`` alone may run on another thread).
    """

    def __init__(self, configs: Mapping[str, Any], model_factory: ModelFactory | None = None) -> None:
        self.factory = model_factory or default_model_factory
        node = configs[""]
        self.period_ns = period_ns(int(node.rate))
        self.dt = self.period_ns * 1e-9
        self.decimation = int(node.rate) // int(node.wrench_rate)
        self.rate = int(node.rate)
        self.configs = dict(configs)
        self.model = self.build_model(configs["model."])
        self.stage = Stage(
            configs["stage."], max_depth=float(self.model.max_depth), max_orientation=float(self.model.max_orientation),
            yaw_refusal=_yaw_refusal(self.model),
        )
        self.stage.plate_refusal = self._plate_refusal(configs["stage."], self.model)
        self._config_notice = ""  # said at the next step: what a configuration change did to the motion
        self.loadcell = Loadcell(configs["loadcell."])
        self.cloud_period_ns = period_ns(int(node.cloud_rate))
        self.k = 0
        self.sim_ns = 0
        self.state: ContactState = no_contact_state()
        self.reading: Reading | None = None
        self.signals_due = False
        self.cloud_due = False
        self.fault = ""  # why the last step was unhealthy ("" if it was fine)
        self.notice = ""  # a warning for the user from the last step ("" if none)
        self.health_faults = 0
        self.saturation_count = 0
        self._next_cloud_ns = 0
        # perf_counter_ns after the stage, the model and its health check: the node's step profile reads them
        self.marks = array("q", bytes(24))

    # ------------------------------------------------------------------ model
    def build_model(self, config: FingertipConfig) -> ContactModel:
        """A new, warmed-up model; ConfigError if ``dt`` is beyond its tier's stability limit.

        Touches no pipeline state, so the node builds models on its executor threads.
        """
        model = self.factory(config)
        _warm_up(model, self.dt)
        limit = model.max_stable_dt()
        if limit is not None and self.dt > limit:
            raise ConfigError(
                f"rate = {self.rate} Hz gives dt = {self.dt:g} s, above the stable limit "
                f"{limit:g} s of tier {config.tier!r}: raise rate to >= {math.ceil(1.0 / limit)} Hz or change tier"
            )
        return model

    def _plate_refusal(self, stage: StageConfig, model: ContactModel) -> str:
        """Why load mode is refused for this plate on ``model`` at this ``dt`` ("" if it is not, or the model does
        not say how stiff it is): the plate's explicit coupling needs a heavy enough plate."""
        stiffness = getattr(model, "stuck_stiffness", None)
        if stiffness is None:
            return ""
        k_xy, k_yaw = stiffness()
        if _yaw_refusal(model) is not None:  # the plate's yaw is held: only its slide couples
            return plate_refusal(stage.plate_mass, stage.plate_yaw_inertia, (k_xy, 0.0), self.dt, 0.0)
        arm = math.hypot(stage.travel_x, stage.travel_y)  # the farthest the axis gets from the plate's reference
        return plate_refusal(stage.plate_mass, stage.plate_yaw_inertia, (k_xy, k_yaw), self.dt, arm)

    # ------------------------------------------------------------------ changes at a step boundary
    def command(self, kind: str, value: float) -> None:
        """A stage command (CommandError if it is not admissible; nothing changes then)."""
        self.stage.command(kind, value)

    def reset(self) -> None:
        """Model, stage and loadcell back to their initial state (depth 0, at rest, no tare, seeded noise)."""
        self.model.reset()
        self.stage.reset()
        self.loadcell.reset()
        self.state = no_contact_state()

    def tare(self) -> np.ndarray[Any, np.dtype[np.float64]]:
        """Zero the loadcell at its current reading; returns the offset (Fx..Tz)."""
        self.loadcell.tare()
        return self.loadcell.offset

    def apply_configs(self, new: Mapping[str, Any], model: ContactModel | None = None) -> None:
        """New configurations; ``model`` is the one built for ``new["model."]`` (None: the model is kept).

        Rate settings that only take effect at start-up (``rate``, ``wrench_rate``) are not changed.
        """
        if model is None and new["model."] != self.configs["model."]:
            model = self.build_model(new["model."])
        if model is not None:
            self.model = model
            self.state = no_contact_state()
        self.stage.reconfigure(
            new["stage."], max_depth=float(self.model.max_depth), max_orientation=float(self.model.max_orientation),
            yaw_refusal=_yaw_refusal(self.model),
        )
        stage = self.stage
        stage.plate_refusal = refusal = self._plate_refusal(new["stage."], self.model)
        if refusal and stage.planar_mode == PlanarMode.LOAD:  # the rig clamps the plate rather than let it go unstable
            stage.command("velocity", 0.0)
            self._config_notice = f"load mode ended, the plate is clamped where it is: {refusal}"
        if stage.yaw_zeroed:
            stage.yaw_zeroed = False
            self._config_notice = f"yaw set back to 0: {stage.limits('yaw_rate')[2]}"
        self.loadcell.reconfigure(new["loadcell."])
        self.cloud_period_ns = period_ns(int(new[""].cloud_rate))
        self.configs = dict(new)

    def start_at(self, sim_ns: int) -> None:
        """Set the clock to ``sim_ns`` (a whole number of steps) without stepping: a re-simulation that
        begins at a reset later in a session. The next contact-node cloud is due at the next step."""
        if sim_ns < 0 or sim_ns % self.period_ns:
            raise ValueError(f"sim_ns = {sim_ns} is not a whole number of {self.period_ns} ns steps")
        self.k = sim_ns // self.period_ns
        self.sim_ns = sim_ns
        self._next_cloud_ns = sim_ns

    # ------------------------------------------------------------------ the step
    def step(self) -> ContactState:
        """One physics step (module docstring); returns the new state (no contact after a fault)."""
        dt = self.dt
        marks = self.marks
        stage = self.stage
        was_saturated, was_held = stage.force_saturated, stage.planar_limit
        force = self.state.force
        if stage.planar_mode == PlanarMode.LOAD:  # the held plate moves with the last step's contact force
            stage_in = stage.step(dt, float(force[2]), (float(force[0]), float(force[1]), self.state.torque_z))
        else:
            stage_in = stage.step(dt, float(force[2]))
        self.notice = "" if was_saturated or not stage.force_saturated else self._saturation_notice()
        if stage.planar_limit and stage.planar_limit != was_held:  # once per change of what holds it
            self.notice = f"the held plate reached a limit of the planar axes: {stage.planar_limit}"
        if self._config_notice:
            self.notice, self._config_notice = self._config_notice, ""
        t_after = (self.sim_ns + self.period_ns) * 1e-9
        marks[0] = perf_counter_ns()
        try:
            state = self.model.step(stage_in, dt)
            marks[1] = perf_counter_ns()
            self.fault = "" if finite_summary(state) else f"non-finite model state at t = {t_after:.6f} s"
        except Exception as e:  # a failing model step is a fault of the session, not of the caller
            marks[1] = perf_counter_ns()
            self.fault = f"model step failed at t = {t_after:.6f} s: {e}"
        self.k += 1
        self.sim_ns = sim_ns = self.k * self.period_ns
        if self.fault:
            self.health_faults += 1
            self.model.reset()
            state = no_contact_state()
        self.state = state
        marks[2] = perf_counter_ns()
        self.signals_due = self.k % self.decimation == 0
        if self.signals_due:
            force, moment = state.force, state.moment
            if stage_in.psi != 0.0:  # the loadcell turns with the stage's yaw: the model's plate axes into its own
                force, moment = in_loadcell_axes(force, stage_in.psi), in_loadcell_axes(moment, stage_in.psi)
            reading = self.loadcell.sample(force, moment, dt * self.decimation)
            self.reading = reading
            if reading.any_saturated:
                self.saturation_count += 1
        self.cloud_due = sim_ns >= self._next_cloud_ns
        if self.cloud_due:
            self._next_cloud_ns += self.cloud_period_ns
        return state

    def _saturation_notice(self) -> str:
        """The warning as force control gets to the depth limit short of its set-point: both values named."""
        st = self.stage.state
        _, limit, what = self.stage.limits("depth")
        return (f"normal_force = {st.force_target:g} N not reached: the depth axis holds at its limit {limit:g} m "
                f"({what}) with {float(self.state.force[2]):g} N")


def in_loadcell_axes(v: np.ndarray[Any, np.dtype[np.float64]], psi: float) -> np.ndarray[Any, np.dtype[np.float64]]:
    """A vector in the (moving) plate's axes in the loadcell's, which are turned by the relative yaw ``psi``."""
    c, s = math.cos(psi), math.sin(psi)
    return np.array([c * v[0] + s * v[1], -s * v[0] + c * v[1], v[2]])


def _yaw_refusal(model: ContactModel) -> str | None:
    """Why ``model`` does not model yaw (None if it does); a custom model that does not say is taken as yaw-free."""
    refusal = getattr(model, "yaw_refusal", "the model does not say that it models yaw")
    return None if refusal is None else str(refusal)


def _warm_up(model: ContactModel, dt: float) -> None:
    """A few throw-away steps in contact and sliding, then reset: numba compiles (or loads its cache)
    now, before the clock starts, instead of stalling the loop at the first touch."""
    depth = min(0.5e-3, 0.5 * float(model.max_depth))
    for i in range(3):
        model.step(StageInput(depth=depth, x=1e-4 * i, vx=0.1), dt)
    model.reset()
