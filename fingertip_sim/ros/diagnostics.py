# rclpy's public API is only partly annotated; its untyped calls are fine here.
# mypy: disable-error-code="no-untyped-call"
"""The node's ``/diagnostics`` status: its counters, pacing, model, stage, commands and recording as key/values.

``DiagnosticsReport`` is a base of ``FingertipNode`` (``fingertip_sim.ros.node``); the physics loop calls
``_publish_diagnostics`` once per diagnostics window (and once more at a fault or the end of a CI run) with the
window's start, and gets the next one's. It reads the counters the loop keeps (steps, simulated time, step
times, the pacer's overruns, GC pauses, the step profile, the command intake) and sets the status's level:
WARN for a saturated loadcell or more than 1 % of steps overrun, ERROR for a recording error or an unhealthy
model. The keys are listed in docs/node.md.
"""

from __future__ import annotations

import time
from typing import TYPE_CHECKING, Any

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

from fingertip_sim.ros.frames import stamp_of
from fingertip_sim.ros.gc_monitor import GcPauses
from fingertip_sim.ros.recording_control import RecordingControl
from fingertip_sim.ros.step_profile import StepProfile
from fingertip_sim.sim.command_intake import CommandIntake
from fingertip_sim.sim.pacing import Pacer
from fingertip_sim.sim.pipeline import Pipeline
from fingertip_sim.sim.scene import Scene

if TYPE_CHECKING:
    pass


class DiagnosticsReport(RecordingControl):
    """``FingertipNode``'s ``/diagnostics``: one ``DiagnosticStatus`` per window, built from the loop's counters."""

    # the counters the physics loop keeps (all set in FingertipNode.__init__)
    _steps: int
    _sim_ns: int
    _busy_ns: int  # compute time per diagnostics window (sum and max over its steps); reset here
    _busy_max_ns: int
    _period_ns: int
    _start_collect_ms: float
    _unhealthy_reason: str
    _configs: dict[str, Any]
    _pipe: Pipeline
    _pacer: Pacer
    _gc: GcPauses
    _profile: StepProfile
    _intake: CommandIntake
    _scene: Scene | None
    thread_priority: int

    if TYPE_CHECKING:  # FingertipNode's

        @property
        def _health_faults(self) -> int: ...

        def _publish_clock(self, stamp_ns: int) -> None: ...

    def _durable_sim_s(self, rec: Any) -> str:
        flushed = rec.stats.flushed_log_ns if rec is not None else None
        return "" if flushed is None else f"{(flushed - self._t0_wall_ns) * 1e-9:.6f}"

    def _publish_diagnostics(self, window: tuple[int, int, int]) -> tuple[int, int, int]:
        now = time.monotonic_ns()
        wall0, sim0, steps0 = window
        wall = max(now - wall0, 1)
        rtf = (self._sim_ns - sim0) / wall
        steps = max(self._steps - steps0, 1)
        loop_rate = (self._steps - steps0) * 1e9 / wall
        busy_mean_us, busy_max_us = self._busy_ns / steps * 1e-3, self._busy_max_ns * 1e-3
        self._busy_ns = self._busy_max_ns = 0
        gc_pause_ns, gc_generation = self._gc.take_window()
        st = self._pipe.stage.state
        reading = self._pipe.reading
        sat = reading.saturated_axes() if reading is not None else []
        mcfg = self._configs["model."]
        level, message = DiagnosticStatus.OK, "running"
        pacer = self._pacer
        overrun_ratio = pacer.overruns / max(self._steps, 1)
        if sat:
            level, message = DiagnosticStatus.WARN, "loadcell saturated: " + ", ".join(sat)
        elif overrun_ratio > 0.01:
            level, message = DiagnosticStatus.WARN, f"{100 * overrun_ratio:.1f} % of steps overran"
        if self._record_error:
            level, message = DiagnosticStatus.ERROR, f"recording error: {self._record_error}"
        if self._health_faults:
            level, message = DiagnosticStatus.ERROR, f"model unhealthy: {self._unhealthy_reason}"
        rec = self._recorder
        values = {
            "sim_time_s": f"{self._sim_ns * 1e-9:.6f}",
            "steps": str(self._steps),
            "rate_hz": str(self.node_config.rate),
            "thread_priority": str(self.thread_priority),
            "loop_rate_hz": f"{loop_rate:.1f}",
            "achieved_rtf": f"{rtf:.4f}",
            "real_time_factor": f"{pacer.factor:g}",
            # wall time since the loop's first step: with sim_time_s, what a faster-than-real-time run cost
            "loop_wall_s": f"{pacer.elapsed_ns() * 1e-9:.6f}",
            "overruns": str(pacer.overruns),
            "step_time_mean_us": f"{busy_mean_us:.1f}",
            "step_time_max_us": f"{busy_max_us:.1f}",
            # Python's garbage collections stop the physics thread too: the longest in this window, and counts
            "gc_pause_max_ms": f"{gc_pause_ns * 1e-6:.2f}",
            "gc_pause_max_generation": str(gc_generation),
            "gc_collections": "/".join(str(c) for c in self._gc.counts),
            "gc_pause_total_ms": f"{self._gc.total_ns * 1e-6:.1f}",
            "gc_start_collect_ms": f"{self._start_collect_ms:.1f}",
            "period_us": f"{self._period_ns * 1e-3:.1f}",
            "reanchors": str(pacer.reanchors),
            "gil_yields": str(pacer.yields),
            "model_healthy": str(self._health_faults == 0).lower(),
            "health_faults": str(self._health_faults),
            "tier": mcfg.tier,
            "shape": mcfg.shape,
            "n_contact": str(self._pipe.state.n_contact),
            "phase": self._pipe.state.phase.name,
            "saturated": ",".join(sat) or "none",
            "saturated_samples": str(self._pipe.saturation_count),
            "stage_mode": st.mode.name.lower(),
            "stage_depth_m": f"{st.depth:.6e}",
            "stage_depth_target_m": f"{st.depth_target:.6e}",
            "stage_force_target_n": f"{st.force_target:.4f}",
            "stage_x_m": f"{st.x:.6e}",
            "stage_vx_mps": f"{st.vx:.6e}",
            "stage_velocity_target_mps": f"{st.velocity_target:.6e}",
            "stage_theta_rad": f"{st.theta:.6f}",
            "depth_limit_m": f"{self._pipe.stage.depth_limit:.6e}",
            # every command taken off ~/cmd/*: received = applied + superseded (latest wins) + rejected
            "commands_received": str(self._intake.received),
            "commands_applied": str(self._intake.applied),
            "commands_superseded": str(self._intake.superseded),
            "rejected_commands": str(self._intake.rejected),
            "last_rejection": self._intake.last_rejection,
            "scene": self._scene.name if self._scene else "",
            "recording": str(rec is not None).lower(),
            "record_path": self._record_dir if rec is not None else "",
            "record_error": str(rec.error or "") if rec is not None else self._record_error,
            # what a crash of node and writer together cannot lose: the simulated time covered by flushed chunks
            "record_durable_sim_s": self._durable_sim_s(rec),
            "record_wait_s": f"{self._record_wait_ns * 1e-9:.3f}",
        }
        # the window's steps by phase (fingertip_sim/ros/step_profile.py): mean and median of each, in us
        profiled, phases = self._profile.summary()
        values["profile_steps"] = str(profiled)
        for phase_name, (mean_us, median_us) in phases.items():
            values[f"profile_{phase_name}_mean_us"] = f"{mean_us:.2f}"
            values[f"profile_{phase_name}_median_us"] = f"{median_us:.2f}"
        status = DiagnosticStatus(
            level=level,
            name=f"{self.get_fully_qualified_name()}: fingertip sensor",
            message=message,
            hardware_id=f"fingertip_sim/{mcfg.shape}/{mcfg.tier}",
            values=[KeyValue(key=k, value=v) for k, v in values.items()],
        )
        msg = DiagnosticArray(status=[status])
        msg.header.stamp = stamp_of(self._t0_wall_ns + self._sim_ns)
        self._publish_clock(self._t0_wall_ns + self._sim_ns)
        self._diag_pub.publish(msg)
        self._record("/diagnostics", msg, self._sim_ns)
        return now, self._sim_ns, self._steps
