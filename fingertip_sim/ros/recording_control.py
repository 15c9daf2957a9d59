# rclpy's public API is only partly annotated; its untyped calls are fine here.
# mypy: disable-error-code="no-untyped-call"
"""The node's recording control: ``~/record``, the recorder's start, stop and failure, and what is written to it.

``RecordingControl`` is a base of ``FingertipNode`` (``fingertip_sim.ros.node``), so the physics loop reads
``_recorder`` and calls ``_record_to`` and ``_log_command`` as its own attributes: no indirection per step. A
recorder (``fingertip_sim.recording.writer.BagRecorder``) is made on the service's thread and installed by the
physics thread between two steps (``_install_recorder``); the loop then tells it the stamp origin and the
simulated time recording started (``BagRecorder.annotate``). Every applied change is logged on
``COMMAND_LOG_TOPIC`` with the simulated time it took effect. A recorder that fails (disk full, file removed)
is dropped and its error reported, and the simulation goes on; off real time the loop waits for its backlog
instead of letting it drop messages. In CI mode ``failed_ci_recording`` answers for the recording
``record_on_start`` asked for.
"""

from __future__ import annotations

import collections
import threading
import time
from pathlib import Path
from typing import TYPE_CHECKING, Any, cast

from rclpy.node import Node
from rclpy.publisher import Publisher
from std_srvs.srv import SetBool

from fingertip_sim import __version__
from fingertip_sim.ros.frames import FramePublisher
from fingertip_sim.ros.joints import JointStatePublisher
from fingertip_sim.sim.pacing import normal_thread_priority

if TYPE_CHECKING:
    from fingertip_sim.ros.parameters import NodeConfig

COMMAND_LOG_TOPIC = "~/command_log"  # recorded only: every stage command with arrival and effect times
# off real time the loop waits while the recorder holds more than this many messages (its queue holds 20 000)
RECORD_BACKLOG_LIMIT = 5000


class RecordingControl(Node):
    """``FingertipNode``'s recording: the ``~/record`` service, the recorder's life and the writes to it."""

    # the node's state these methods share with the physics loop (all set in FingertipNode.__init__)
    _recorder: Any  # the running BagRecorder, or None; read by the loop every step
    _record_error: str
    _record_dir: str
    _startup_recorder: Any  # the record_on_start recording, which CI mode answers for
    _announce_recording: bool  # tell the new recorder the clock origin at the next step
    _record_wait_ns: int
    _t0_wall_ns: int
    _thread: threading.Thread
    _stop: threading.Event
    _queue: collections.deque[tuple[Any, ...]]
    _wrench_pub: Publisher
    _cloud_pub: Publisher
    _ratio_pub: Publisher
    _phase_pub: Publisher
    _diag_pub: Publisher
    _joints: JointStatePublisher
    _frames: FramePublisher

    if TYPE_CHECKING:  # FingertipNode's

        @property
        def node_config(self) -> NodeConfig: ...

        def _call_physics(self, *item: Any, timeout: float = 2.0) -> Any: ...

    def _on_record(self, req: SetBool.Request, resp: SetBool.Response) -> SetBool.Response:
        if req.data:
            resp.success, resp.message = self._start_recording()
        else:
            resp.success, resp.message = self._stop_recording()
        # one call site per severity: rclpy refuses to change a call site's severity between calls
        if resp.success:
            self.get_logger().info(resp.message)
        else:
            self.get_logger().error(resp.message)
        return resp

    def _all_parameters(self) -> dict[str, object]:
        return {name: p.value for name, p in sorted(self._parameters.items())}

    def _start_recording(self) -> tuple[bool, str]:
        if self._recorder is not None:
            return True, f"already recording to {self._record_dir}"
        try:
            from fingertip_sim.recording.writer import BagRecorder
        except ImportError as e:
            return False, f"recording is not available: fingertip_sim.recording.writer cannot be imported ({e})"
        path = self.node_config.record_path or str(
            Path.cwd() / "recordings" / time.strftime("fingertip_%Y%m%d_%H%M%S")
        )
        try:
            rec = BagRecorder(path, parameters=self._all_parameters(), model_version=f"fingertip_sim {__version__}")
            for pub in (self._wrench_pub, self._cloud_pub, self._ratio_pub, self._phase_pub, self._diag_pub,
                        self._joints.publisher, *self._frames.publishers):
                rec.add_topic(pub.topic_name, cast(type, pub.msg_type), pub.qos_profile)
            rec.add_command_log(self.resolve_topic_name(COMMAND_LOG_TOPIC))
        except Exception as e:
            message = str(e) if str(e).startswith("cannot record") else f"cannot record to {path}: {e}"
            self._record_error = message
            return False, message
        if not self._thread.is_alive() and not self._stop.is_set():
            self._recorder = rec  # before start(): the physics thread is not running yet
            self._announce_recording = True
        elif self._call_physics("record", rec) is None:
            rec.close()
            return False, "physics thread did not respond"
        self._record_dir = path
        self._record_error = ""
        return True, f"recording to {path}"

    def _stop_recording(self) -> tuple[bool, str]:
        rec = self._recorder
        if rec is None:
            if self._record_error:
                return False, f"not recording: {self._record_error}"
            return True, "not recording"
        self._call_physics("record", None)
        rec.close()
        err = rec.error
        if err:
            self._record_error = str(err)
            return False, f"recording to {self._record_dir} stopped with an error: {err}"
        return True, f"recorded to {self._record_dir}"

    def _install_recorder(self, rec: Any, box: list[Any]) -> None:
        self._recorder = rec
        self._announce_recording = rec is not None
        box[0] = True

    def _log_command(
        self, kind: str, value: float, arrival_wall_ns: int, sim_ns: int, text: dict[str, Any] | None = None,
        publish_wall_ns: int | None = None, applied_wall_ns: int | None = None,
    ) -> None:
        rec = self._recorder
        if rec is not None:
            if text is not None:
                from fingertip_sim.recording.metadata import parameters_json

                rec.log_command(
                    kind, value, arrival_wall_ns=arrival_wall_ns, effect_sim_ns=sim_ns, text=parameters_json(text),
                    log_time_ns=self._t0_wall_ns + sim_ns,
                )
            else:
                # log time = the stamp epoch like every other topic (at any real_time_factor); arrival = publish time
                rec.log_command(kind, value, arrival_wall_ns=arrival_wall_ns, effect_sim_ns=sim_ns,
                                publish_wall_ns=publish_wall_ns, applied_wall_ns=applied_wall_ns,
                                log_time_ns=self._t0_wall_ns + sim_ns)

    def _record(self, topic: str, msg: Any, stamp_ns: int) -> None:
        rec = self._recorder
        if rec is not None:
            self._record_to(rec, topic, msg, stamp_ns)

    def _record_to(self, rec: Any, topic: str, msg: Any, stamp_ns: int) -> None:
        rec.write(self.resolve_topic_name(topic), msg, self._t0_wall_ns + stamp_ns)

    def _check_recorder(self) -> None:
        """Once the recorder has failed (disk full, file removed), stop recording and say why, loudly."""
        rec = self._recorder
        if rec is None or not rec.error:
            return
        self._recorder = None
        self._record_error = str(rec.error)
        self.get_logger().error(f"recording stopped: {rec.error}; the simulation goes on")
        threading.Thread(target=_close_at_normal_priority, args=(rec,), name="bag-recorder-close", daemon=True).start()

    def _wait_for_recorder(self, rec: Any) -> bool:
        """Off real time: let the recorder catch up rather than drop (nothing waits on the wall clock); True if
        it waited."""
        if rec.backlog <= RECORD_BACKLOG_LIMIT:
            return False
        started = time.monotonic_ns()
        while rec.backlog > RECORD_BACKLOG_LIMIT // 2 and not rec.error and not self._stop.is_set():
            time.sleep(0.001)
        self._record_wait_ns += time.monotonic_ns() - started
        return True

    def failed_ci_recording(self) -> str:
        """In CI mode, why the recording ``record_on_start`` asked for failed ("" if it did not, or none was asked
        for, or not in CI mode); a later ~/record call neither causes nor clears it."""
        cfg = self.node_config
        if cfg.duration <= 0 or not cfg.record_on_start:
            return ""
        if self._startup_recorder is None:
            return self._record_error or "the recording did not start"
        return str(self._startup_recorder.error or "")


def _close_at_normal_priority(rec: Any) -> None:
    """Started from the physics thread, which may run under SCHED_FIFO (``thread_priority``): a close is no
    real-time work."""
    normal_thread_priority()
    rec.close()
