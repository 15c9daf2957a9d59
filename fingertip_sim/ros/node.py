# rclpy's public API is only partly annotated; its untyped calls are fine here.
# mypy: disable-error-code="no-untyped-call"
"""The ROS 2 node ``fingertip_node``: the contact model in a fixed-rate loop behind the docs/design.md §6 interface.

Threads. A dedicated physics thread steps stage -> model -> loadcell on a fixed ``dt = 1/rate`` against
absolute deadlines (``fingertip_sim.sim.pacing.Pacer``: ``time.monotonic_ns`` plus ``time.sleep``, which is
``clock_nanosleep`` on Linux), never ``Rate.sleep`` in an executor. Simulated time advances exactly ``dt``
per step; every message is stamped ``t0 + k dt`` (``t0`` = wall-clock time at the loop's start), so stamps
are evenly spaced whatever the scheduling jitter. ``real_time_factor`` sets how simulated time is paced:
step ``k`` is due ``k dt / factor`` of wall time after the start (1: real time), or as soon as the last one
is done (0); off 1 (or with ``publish_clock``) the node publishes ``/clock`` with the same ``t0 + k dt`` its
stamps carry, once per step that publishes anything, before its messages. A step that ends after its
deadline is an overrun: the loop then runs the next steps without sleeping to catch up (more than 0.1 s
behind, it gives up and re-anchors), and both are counted in ``/diagnostics`` with the achieved real-time
factor. Off 1 a recording is never lossy: the loop waits for the recorder's backlog instead of letting it
drop messages, since no wall-clock deadline is at stake. A MultiThreadedExecutor serves
services and parameters; they hand work to the physics thread through a deque (atomic append/popleft,
no lock held by the loop), so the loop applies every change between steps. The command topics are not
served by the executor: the physics thread takes what has arrived on them at the start of every step
from the topics that have a publisher (looked up every 10 ms at 1:1; ``fingertip_sim.sim.command_intake``:
every command counted and validated, the newest valid set-point of each topic applied at that step
boundary), so a controller at the physics rate is never queued behind the executor.

The step itself (stage -> model -> loadcell, output decimation, reset, tare) is
``fingertip_sim.sim.pipeline.Pipeline``, the same code ``fingertip-sim resimulate`` runs on a recorded
command log; this module adds the clock, the ROS messages and the recorder. While recording, every
change applied at a step boundary is logged with the simulated time it took effect: stage commands,
``reset``, ``tare`` and parameter changes (``parameters``, the changed values as JSON), and the bag is
told the stamp origin ``t0`` and the simulated time recording started.

Outputs are built only when needed: ``~/contact/nodes`` (a PointCloud2) at ``cloud_rate`` and only
with a subscriber or while recording; nothing non-finite is ever published (a non-finite model state
marks the model unhealthy, is reported and the model is reset; in CI mode the node exits non-zero).

CI mode: ``scenario`` and ``duration`` parameters; after ``duration`` simulated seconds the node
exits with status 0, 1 if the model became unhealthy, 4 if the recording ``record_on_start`` asked for
failed; 2 is a bad parameter, scene or command line, 3 a crash of the physics thread. SIGINT/SIGTERM
shut it down cleanly (status 0).

A hand (``fingertip_sim.ros.hand``) hosts several of these nodes in one process: its one thread runs each
node's ``step_once`` in turn under one shared pacer (``attach_loop``), instead of each node's own thread.

Where the rest lives: the recording control (``~/record``, the recorder's start, stop and failure) is the
base ``fingertip_sim.ros.recording_control.RecordingControl``, the ``/diagnostics`` status the base
``fingertip_sim.ros.diagnostics.DiagnosticsReport``, the process entry (``main``) ``fingertip_sim.ros.entry``.
"""

from __future__ import annotations

import collections
import contextlib
import ctypes
import gc
import math
import sys
import threading
import time
from collections.abc import Callable
from typing import Any, cast

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import Twist, Wrench, WrenchStamped
from rcl_interfaces.msg import SetParametersResult
from rclpy.callback_groups import CallbackGroup, MutuallyExclusiveCallbackGroup
from rclpy.parameter import Parameter
from rclpy.qos import HistoryPolicy, QoSProfile, qos_profile_sensor_data
from rclpy.task import Future
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import PointCloud2, PointField
from std_msgs.msg import Float32, Float64, UInt8
from std_srvs.srv import SetBool, Trigger

from fingertip_sim.model.params import ConfigError
from fingertip_sim.model.state import ContactState
from fingertip_sim.model.warmup import kernels_cached
from fingertip_sim.ros import lifecycle
from fingertip_sim.ros.diagnostics import DiagnosticsReport
from fingertip_sim.ros.frames import FramePublisher, stamp_of
from fingertip_sim.ros.gc_monitor import GcPauses
from fingertip_sim.ros.joints import JointStatePublisher
from fingertip_sim.ros.parameters import NodeConfig, apply_changes, declare_all
from fingertip_sim.ros.recording_control import COMMAND_LOG_TOPIC as COMMAND_LOG_TOPIC  # re-exported
from fingertip_sim.ros.recording_control import RecordingControl
from fingertip_sim.ros.step_profile import PUBLISH_END, StepProfile
from fingertip_sim.ros.wire import PointCloud2Wire, WrenchStampedWire, float32_wire, uint8_wire
from fingertip_sim.sim.command_intake import TOPIC_KINDS, CommandIntake
from fingertip_sim.sim.pacing import Pacer, normal_thread_priority, raise_thread_priority
from fingertip_sim.sim.pipeline import (
    CLOUD_FIELDS,
    PARAMETERS,
    RESET,
    TARE,
    ModelFactory,
    Pipeline,
    cloud_points,
    default_model_factory,
)
from fingertip_sim.sim.pipeline import ContactModel as ContactModel  # re-exported: it used to live here
from fingertip_sim.sim.scene import Scene, ScenePlayer, load_scene
from fingertip_sim.sim.stage import CommandError

EXIT_OK, EXIT_UNHEALTHY, EXIT_CONFIG, EXIT_CRASH, EXIT_RECORDING = 0, 1, 2, 3, 4
# off real time, who listens (and who commands) is looked up this often (wall time) instead of publishing to nobody
# and taking from no one every step: that costs ~40 us a step, more than a bundle step (bench/SIM_TIME.md)
GRAPH_CHECK_INTERVAL_NS = 50_000_000
# at 1:1, which command topics have a publisher is looked up this often: a take from each of the six topics every
# step costs ~10 us, more than the lumped model; a new publisher's first commands wait at most this long
COMMAND_CHECK_INTERVAL_NS = 10_000_000
_PR_SET_TIMERSLACK = 29
# most commands taken per topic and step: a flood beyond it waits for the next step instead of stalling this one
COMMAND_TAKE_LIMIT = 1000
# the command topics that are not std_msgs/Float64, and how their messages map to TOPIC_KINDS' components
_COMMAND_TYPES: dict[str, Any] = {"twist": Twist, "load": Wrench}
_COMMAND_PARTS: dict[str, Callable[[Any], tuple[float, ...]]] = {
    "twist": lambda m: (m.linear.x, m.linear.y, m.angular.z),
    "load": lambda m: (m.force.x, m.force.y, m.torque.z),
}
_WARN_INTERVAL_NS = 1_000_000_000  # refused-command warnings at most once a second (a flood must not log each)


def _cloud_fields() -> list[PointField]:
    return [PointField(name=n, offset=4 * i, datatype=PointField.FLOAT32, count=1) for i, n in enumerate(CLOUD_FIELDS)]


def tighten_timer_slack() -> None:
    """Ask Linux for 1 us timer slack on this thread (default 50 us) so sleeps end nearer their deadline."""
    if sys.platform.startswith("linux"):
        with contextlib.suppress(OSError, AttributeError):
            ctypes.CDLL(None).prctl(_PR_SET_TIMERSLACK, 1000, 0, 0, 0)


class PolledCallbackGroup(CallbackGroup):
    """Entities no executor waits on or runs: their owner takes from them itself (the physics thread)."""

    def can_execute(self, entity: Any) -> bool:
        return False

    def beginning_execution(self, entity: Any) -> bool:
        return False

    def ending_execution(self, entity: Any) -> None:
        pass


class FingertipNode(DiagnosticsReport, RecordingControl):
    """The simulated fingertip sensor; see the module docstring and docs/node.md for the interface."""

    def __init__(self, *, model_factory: ModelFactory | None = None, **kwargs: Any) -> None:
        super().__init__(kwargs.pop("node_name", "fingertip_node"), **kwargs)
        self._configs = declare_all(self)
        cfg = self.node_config
        if not kernels_cached():
            self.get_logger().info("compiling the model's kernels (first start after a change of the model, about "
                                   "25 s; `python -m fingertip_sim.model.warmup` does it ahead)")
        # the one step implementation, shared with `fingertip-sim resimulate`
        self._pipe = Pipeline(self._configs, model_factory or default_model_factory)
        self._period_ns = self._pipe.period_ns
        self._scene: Scene | None = None
        self._player: ScenePlayer | None = None
        if cfg.scenario:
            self._scene = load_scene(cfg.scenario)
            self._scene.check(self._pipe.stage)
            self._player = ScenePlayer(self._scene)

        self._queue: collections.deque[tuple[Any, ...]] = collections.deque()
        self._stop = threading.Event()
        self.finished: Future = Future()
        self._thread = threading.Thread(target=self._run, name="fingertip-physics", daemon=True)
        self._own_loop = True  # False in a hand: its thread steps this node (attach_loop)
        self._ended = False  # the loop steps this node no more: nothing queued for it would be done
        self.thread_priority = 0  # the physics thread's SCHED_FIFO priority once it runs (raise_priority)

        # state shared with diagnostics (written by the physics thread only)
        self._steps = 0
        self._sim_ns = 0
        self._pacer = Pacer(self._period_ns, cfg.real_time_factor)
        self._record_wait_ns = 0  # wall time the loop waited for the recorder's backlog (off real time only)
        self._cloud_faults = 0
        self._unhealthy_reason = ""
        # commands: taken, validated and counted by the physics thread (see _take_commands)
        self._intake = CommandIntake(self._pipe.stage.check)
        self._next_warn_ns = 0
        self._recorder: Any = None
        self._record_error = ""
        self._record_dir = ""
        self._startup_recorder: Any = None  # the record_on_start recording, which CI mode answers for
        self._announce_recording = False  # tell the new recorder the clock origin at the next step
        self._t0_wall_ns = time.time_ns()
        self._busy_ns = 0  # compute time per diagnostics window (sum and max over its steps)
        self._busy_max_ns = 0
        self._last_busy_ns = 0
        self._gc = GcPauses()  # timed from the physics thread's start (``start``) to its end (``stop``)
        self._profile = StepProfile()  # each step's time by phase (fingertip_sim/ros/step_profile.py)
        self._start_collect_ms = 0.0
        # the loop's own state (begin)
        self._cfg = cfg
        self._duration_ns = 0
        self._diag_window = (0, 0, 0)
        self._diag_on_wall = True
        self._next_diag = 0
        self._check_outputs = False

        reliable = QoSProfile(depth=10)
        self._wrench_wire = WrenchStampedWire(cfg.frame_id)  # ~/wrench serialised here (_fill_signals)
        self._outbox: list[tuple[Any, Any]] = []  # (publisher, bytes or message): one step's, sent together
        self._defer_sends = False  # a hand's fingers leave the sending to the hand (attach_loop, send_deferred)
        self._wrench_pub = self.create_publisher(WrenchStamped, "~/wrench", qos_profile_sensor_data)
        self._cloud_pub = self.create_publisher(PointCloud2, "~/contact/nodes", reliable)
        self._ratio_pub = self.create_publisher(Float32, "~/contact/stick_ratio", reliable)
        self._phase_pub = self.create_publisher(UInt8, "~/contact/phase", reliable)
        self._diag_pub = self.create_publisher(DiagnosticArray, "/diagnostics", reliable)
        self._frames = FramePublisher(self)  # /tf and /tf_static (fingertip_sim/ros/frames.py)
        self._joints = JointStatePublisher(self)  # ~/joint_states (fingertip_sim/ros/joints.py)
        # only when asked or off real time: at 1:1 a stray /clock would fight a graph's real clock source
        self._clock_pub = (
            self.create_publisher(Clock, "/clock", reliable)
            if cfg.publish_clock or not self._pacer.real_time else None
        )
        self._clock_msg = Clock()
        self._clock_ns = -1  # the simulated time last published on /clock
        # which outputs have a subscriber (off 1:1; always all at 1:1) and which command topics a publisher (see
        # _check_graph)
        self._listened = {"wrench": True, "ratio": True, "phase": True, "clock": True, "tf": True}
        self._next_graph_ns = 0
        srv_group = MutuallyExclusiveCallbackGroup()
        # keep-all: a full queue holds a reliable publisher back instead of dropping its oldest command (DDS HISTORY),
        # so every command gets counted however long the physics thread is descheduled
        polled, cmd_qos = PolledCallbackGroup(), QoSProfile(history=HistoryPolicy.KEEP_ALL)
        self._cmd_subs = [
            (topic, self.create_subscription(
                _COMMAND_TYPES.get(topic, Float64), f"~/cmd/{topic}", _never_called, cmd_qos, callback_group=polled))
            for topic in TOPIC_KINDS
        ]
        self._cmd_live = list(self._cmd_subs)  # the command topics taken from each step
        self.create_service(Trigger, "~/reset", self._on_reset, callback_group=srv_group)
        self.create_service(Trigger, "~/tare", self._on_tare, callback_group=srv_group)
        self.create_service(SetBool, "~/record", self._on_record, callback_group=srv_group)
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self._cloud_fields = _cloud_fields()
        self._cloud_wire = PointCloud2Wire(cfg.plate_frame_id, CLOUD_FIELDS)  # ~/contact/nodes unless recording
        self.get_logger().info(
            f"fingertip_node: {self._configs['model.'].shape}, tier {self._configs['model.'].tier}, "
            f"{cfg.rate} Hz physics, wrench at {cfg.wrench_rate} Hz, "
            + (f"scene {self._scene.name!r}" if self._scene else "no scene (obeying ~/cmd/*)")
            + (f", exits after {cfg.duration:g} s" if cfg.duration > 0 else "")
            + ("" if self._pacer.real_time else
               ", as fast as the model allows" if not self._pacer.paced else f", {cfg.real_time_factor:g} x real time")
            + (", publishing /clock" if self._clock_pub is not None else "")
        )

    @property
    def _health_faults(self) -> int:
        return self._pipe.health_faults + self._cloud_faults

    # ------------------------------------------------------------------ life cycle
    @property
    def node_config(self) -> NodeConfig:
        cfg: NodeConfig = self._configs[""]
        return cfg

    def start(self) -> None:
        cfg = self.node_config
        if cfg.record_on_start:
            ok, message = self._start_recording()
            if ok:
                self._startup_recorder = self._recorder
                self.get_logger().info(message)
            else:
                self.get_logger().error(message)
                if cfg.duration > 0:  # CI mode: a run without the recording it asked for is a failed run
                    self._finish(EXIT_RECORDING)
                    return
        elif cfg.record_path:
            self.get_logger().warning(
                f"record.path = {cfg.record_path!r} is set but record_on_start is false: nothing is recorded "
                f"until ~/record is called with data: true"
            )
        # One full collection now, before the clock starts: start-up (model, mesh, numba, rclpy) leaves ~260 000
        # long-lived objects pending, and the collector's own first full pass over them otherwise lands in the
        # loop as a 40-140 ms stall (bench/NODE_RATE.md, GC columns). Timed; not counted in the loop's pauses.
        # What survives it is frozen: no later pass scans it again (a hand holds five fingers' worth of it).
        started = time.perf_counter_ns()
        gc.collect()
        gc.freeze()
        self._start_collect_ms = (time.perf_counter_ns() - started) * 1e-6
        self._gc.install()
        if self._own_loop:
            self._thread.start()

    @property
    def period_ns(self) -> int:
        """The physics step [ns] (1 / ``rate``)."""
        return self._period_ns

    @property
    def ros_nodes(self) -> list[FingertipNode]:
        """The ROS nodes of this host, for the executor (fingertip_sim.ros.entry; a hand has several)."""
        return [self]

    @property
    def stopping(self) -> threading.Event:
        """Set once the node is asked to stop (``request_stop``, ``stop``, a signal)."""
        return self._stop

    def request_stop(self) -> None:
        """Step no more (the loop ends at its next step); ``stop`` also joins the loop and closes a recording."""
        self._stop.set()

    def stop(self, join_timeout: float = 2.0, close_timeout: float | None = None) -> None:
        """Stop stepping and finalise a recording; the timeouts [s] bound the join and the bag's close."""
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(timeout=join_timeout)
        self._gc.remove()
        rec, self._recorder = self._recorder, None
        if rec is not None:
            rec.close(timeout_s=close_timeout)  # timed out: the writer process still finalises once we are gone
            if rec.error:
                self._record_error = str(rec.error)

    def _finish(self, code: int) -> None:
        if not self.finished.done():
            self.finished.set_result(code)

    # ------------------------------------------------------------------ callbacks (executor threads)
    def _call_physics(self, *item: Any, timeout: float = 2.0) -> Any:
        """Queue work for the physics thread and wait until it has been done between two steps."""
        done = threading.Event()
        box: list[Any] = [None]
        entry = (*item, done, box)
        self._queue.append(entry)
        if not self._thread.is_alive() or self._ended or self._stop.is_set() or not done.wait(timeout):
            # the caller reports a failure, so the work must not happen later behind its back
            with contextlib.suppress(ValueError):
                self._queue.remove(entry)
            return None if not done.is_set() else box[0]
        return box[0]

    def _on_reset(self, _req: Trigger.Request, resp: Trigger.Response) -> Trigger.Response:
        t = self._call_physics("reset")
        resp.success = t is not None
        resp.message = (
            f"model, stage and loadcell reset at t = {t:.6f} s (depth 0, at rest, no tare)"
            if t is not None else "physics thread did not respond"
        )
        return resp

    def _on_tare(self, _req: Trigger.Request, resp: Trigger.Response) -> Trigger.Response:
        offset = self._call_physics("tare")
        resp.success = offset is not None
        resp.message = (
            "tared: offset Fx Fy Fz [N] = " + " ".join(f"{v:.4f}" for v in offset[:3])
            + ", Tx Ty Tz [N m] = " + " ".join(f"{v:.5f}" for v in offset[3:])
            if offset is not None else "physics thread did not respond"
        )
        return resp

    def _on_set_parameters(self, params: list[Parameter]) -> SetParametersResult:
        try:
            new = apply_changes(self._configs, params)
            model = None
            if new["model."] != self._configs["model."]:
                # logged: a swap may take a while (the seed tier warms up for ~20 s); a signal abandons it
                self.get_logger().info(f"parameter change: building a new model (tier {new['model.'].tier})")
                model = self._pipe.build_model(new["model."])
                self.get_logger().info(f"parameter change: new model built (tier {new['model.'].tier})")
                depth = self._pipe.stage.state.depth_target
                if depth > model.max_depth:
                    raise ConfigError(
                        f"the new model's max depth {model.max_depth:g} m is below the stage's depth target "
                        f"{depth:g} m; lift the stage first"
                    )
        except (ConfigError, ValueError) as e:
            self.get_logger().warning(f"parameter change rejected: {e}")
            return SetParametersResult(successful=False, reason=str(e))
        self._configs = new
        # what changed, for the command log (a re-simulation applies the same changes at the same step)
        changes = {p.name: p.value for p in params}
        self._queue.append(("configs", new, model, changes))
        return SetParametersResult(successful=True)

    # ------------------------------------------------------------------ physics thread
    def _take_commands(self, topics: list[tuple[str, Any]] | None = None) -> None:
        """Take every command that has arrived since the last step (at most COMMAND_TAKE_LIMIT per topic), from
        ``topics`` (default: the live ones)."""
        intake = self._intake
        for kind, sub in self._cmd_live if topics is None else topics:
            msg_type, parts = sub.msg_type, _COMMAND_PARTS.get(kind)
            # without `with sub.handle` (its use count costs 3x the take): only this thread takes from these
            # subscriptions, and a take after a destroy raises (rclpy resets the handle) instead of reading freed memory
            take = sub.handle.take_message
            for _ in range(COMMAND_TAKE_LIMIT):
                taken = take(msg_type, False)
                if taken is None:
                    break
                msg, info = taken
                # the middleware's receive and the publisher's send time (system clock; 0 if not provided)
                arrival = int(info.get("received_timestamp") or 0) or time.time_ns()
                publish = int(info.get("source_timestamp") or 0) or arrival
                if parts is None:
                    error = intake.offer(kind, msg.data, arrival, publish)
                else:
                    error = intake.offer_parts(kind, parts(msg), arrival, publish)
                if error is not None:
                    self._warn_rejected(kind, error)

    def _apply_commands(self, sim_ns: int) -> None:
        applied_wall_ns = time.time_ns()
        for c in self._intake.take():
            try:
                for kind, value in c.commands:
                    self._pipe.stage.check(kind, value)
                for kind, value in c.commands:
                    self._pipe.command(kind, value)
            except CommandError as e:  # only if a parameter change moved a limit since it was checked
                self._intake.reject_applied(e)
                self._warn_rejected(c.kind, e)
                continue
            for kind, value in c.commands:
                self._log_command(kind, value, c.arrival_wall_ns, sim_ns, publish_wall_ns=c.publish_wall_ns,
                                  applied_wall_ns=applied_wall_ns)

    def _warn_rejected(self, kind: str, error: CommandError) -> None:
        # throttled here, not by rclpy: its throttle check costs more than taking a command
        now = time.monotonic_ns()
        if now >= self._next_warn_ns:
            self._next_warn_ns = now + _WARN_INTERVAL_NS
            self.get_logger().warning(f"rejected ~/cmd/{kind}: {error} ({self._intake.rejected} refused so far)")

    def _drain(self, sim_ns: int) -> None:
        pipe = self._pipe
        while self._queue:
            item = self._queue.popleft()
            what = item[0]
            if what == "configs":
                _, new, model, changes = item
                pipe.apply_configs(new, model)
                self._log_command(PARAMETERS, 0.0, time.time_ns(), sim_ns, text=changes)
                continue
            done, box = item[-2], item[-1]
            if what == "reset":
                self._reset_simulation()
                self._log_command(RESET, 0.0, time.time_ns(), sim_ns)
                box[0] = sim_ns * 1e-9
            elif what == "tare":
                box[0] = pipe.tare()
                self._log_command(TARE, 0.0, time.time_ns(), sim_ns)
            elif what == "record":
                self._install_recorder(item[1], box)
            done.set()

    def _reset_simulation(self) -> None:
        self._pipe.reset()
        if self._player is not None:
            self._player.reset()

    def _run(self) -> None:
        try:
            tighten_timer_slack()
            self.raise_priority()
            until = time.monotonic_ns() + round(self.node_config.start_wait * 1e9)
            if not wait_for_listeners([self], until, self._stop):
                return
            self._pacer.start()
            self.begin(time.time_ns())
            pacer = self._pacer
            while self.step_once():
                pacer.wait()
                if self.thread_priority and pacer.reanchors:
                    self.lower_priority()
        except Exception as e:  # the node must not hang silently when the loop dies
            self.crashed(e)
        finally:
            self._ended = True

    # --------------------------------------------------- the loop's parts, also run by a hand (fingertip_sim.ros.hand)
    def raise_priority(self) -> int:
        """Put the calling (physics) thread under SCHED_FIFO at ``thread_priority`` if it is set and the loop is
        paced; the priority it runs at (0: the normal scheduler), also in ``/diagnostics``."""
        wanted = self.node_config.thread_priority
        if wanted and not self._pacer.paced:
            self.get_logger().warning(
                f"thread_priority = {wanted} is not applied at real_time_factor 0: a loop that never waits would "
                f"hold a core from every other process"
            )
            wanted = 0
        if why := raise_thread_priority(wanted):
            self.get_logger().warning(f"thread_priority = {wanted}: {why}; the physics thread keeps normal priority")
            wanted = 0
        elif wanted:
            self.get_logger().info(f"physics thread under SCHED_FIFO at priority {wanted}")
        self.thread_priority = wanted
        return wanted

    def crashed(self, error: Exception) -> None:
        """The physics loop died with ``error``: say so and end with EXIT_CRASH (unless rclpy is shutting down)."""
        if not self.context.ok():
            return  # SIGINT/SIGTERM shut the context down under a publish: a normal end
        self.get_logger().fatal(f"physics thread crashed: {type(error).__name__}: {error}")
        self._finish(EXIT_CRASH)

    def lower_priority(self) -> None:
        """The loop fell more than the pacer's catch-up limit behind under SCHED_FIFO, where it would run without
        sleeping and hold a core: back to the normal scheduler, said once."""
        self.get_logger().warning(
            f"the physics thread fell behind real time under SCHED_FIFO (thread_priority = {self.thread_priority}): "
            f"back to the normal scheduler, so that it cannot hold a core"
        )
        normal_thread_priority()
        self.thread_priority = 0

    def attach_loop(self, thread: threading.Thread, pacer: Pacer) -> None:
        """Let ``thread`` (a hand's, started by its owner) step this node, paced by ``pacer``, instead of the
        node's own thread: services wait on it and ``stop`` joins it. Call before ``start``."""
        self._thread = thread
        self._pacer = pacer
        self._own_loop = False
        self._defer_sends = True  # the hand sends every finger's messages of a step together: send_deferred

    def send_deferred(self) -> None:
        """A hand's loop, after stepping all its fingers: send this finger's messages of its last step, their time
        counted in that step's publish phase and step time as if sent in the step."""
        outbox = self._outbox
        if not outbox:
            return
        start = time.perf_counter_ns()
        self._send_outbox(outbox)
        spent = time.perf_counter_ns() - start
        self._profile.extend_last(PUBLISH_END, spent)
        self._busy_ns += spent
        self._busy_max_ns = max(self._busy_max_ns, self._last_busy_ns + spent)

    def has_listener(self) -> bool:
        """Whether ``~/wrench`` has a subscriber (the loop's first step waits for one, up to ``start_wait``)."""
        return bool(self._wrench_pub.get_subscription_count() > 0)

    def serve_before_start(self) -> None:
        """While the loop waits for its first step: answer ``~/record`` (resets and tares wait for t = 0)."""
        for entry in [e for e in self._queue if e[0] == "record"]:
            self._queue.remove(entry)
            self._install_recorder(entry[1], entry[-1])
            entry[-2].set()

    def begin(self, t0_wall_ns: int, slot: float = 0.0) -> None:
        """Anchor the stamps at ``t0_wall_ns`` (wall clock) just after the pacer started: step 0 comes next.

        ``slot`` in [0, 1): at 1:1, how far into their periods this node's diagnostics and graph checks fall, so the
        fingers of a hand spread them over different steps instead of paying them all in one.
        """
        cfg = self._cfg = self.node_config
        pacer = self._pacer
        self._t0_wall_ns = t0_wall_ns
        self._duration_ns = round(cfg.duration * 1e9)
        self._diag_window = (pacer.started_ns, 0, 0)
        # at 1:1 diagnostics keep wall-clock time (a monitor of a real-time loop wants them even when it lags);
        # off 1:1 they follow simulated time, what a use_sim_time graph sees, and a bag holds the same number
        self._diag_on_wall = pacer.real_time
        # off 1:1 on the multiples of the diagnostics period, so they fall on output steps (and /clock ticks)
        self._next_diag = (pacer.started_ns + round(slot * 1e9 / cfg.diagnostics_rate) if self._diag_on_wall
                           else round(1e9 / cfg.diagnostics_rate))
        self._check_outputs = not pacer.real_time  # at 1:1 every output is published (a subscriber may come any step)
        if pacer.real_time:
            self._next_graph_ns = time.monotonic_ns() + round(slot * COMMAND_CHECK_INTERVAL_NS)

    def step_once(self) -> bool:
        """One step: commands, stage -> model -> loadcell, outputs, diagnostics. False once the node is done
        (stopped, or its CI run ended); the caller then steps it no more. The pacer's wait is the caller's."""
        if self._stop.is_set():
            self._ended = True
            return False
        cfg = self._cfg  # refreshed where queued changes are applied: a change takes effect at its logged step
        pipe = self._pipe
        profile = self._profile
        marks, pipe_marks, clock_ns = profile.marks, pipe.marks, time.perf_counter_ns
        marks[0] = clock_ns()
        if (now := time.monotonic_ns()) >= self._next_graph_ns:
            self._check_graph(now, outputs=self._check_outputs)
        sim_ns = pipe.sim_ns
        # topic commands before queued requests: a command that arrived before a reset must not outlive it
        self._take_commands()
        self._apply_commands(sim_ns)
        if self._queue:
            self._drain(sim_ns)
            cfg = self._cfg = self.node_config
        if self._announce_recording:
            self._announce_recording = False
            rec = self._recorder
            if rec is not None:
                rec.annotate(stamp_origin_ns=self._t0_wall_ns, record_start_sim_ns=sim_ns, period_ns=self._period_ns)
        if self._player is not None:
            for ev in self._player.due(sim_ns * 1e-9):
                try:
                    pipe.command(ev.kind, ev.value)
                    self._log_command(ev.kind, ev.value, time.time_ns(), sim_ns)
                except CommandError as e:
                    self.get_logger().error(f"scene command refused: {e}")

        marks[1] = clock_ns()
        state = pipe.step()
        marks[5] = clock_ns()
        sim_ns = pipe.sim_ns
        self._steps, self._sim_ns = pipe.k, sim_ns
        stamp_ns = self._t0_wall_ns + sim_ns
        if pipe.fault:
            self._unhealthy_reason = pipe.fault
            self.get_logger().error(f"model unhealthy: {pipe.fault}; resetting the model", throttle_duration_sec=1.0)
            if self._duration_ns > 0:
                self._publish_diagnostics(self._diag_window)
                self._finish(EXIT_UNHEALTHY)
                self._ended = True
                return False
        if pipe.notice:  # force control held at the depth limit short of its set-point
            self.get_logger().warning(pipe.notice, throttle_duration_sec=1.0)

        marks[6] = clock_ns()
        # This step's messages are built first and sent in one burst (_send_outbox): the first send wakes a
        # subscriber's middleware thread, and those right behind it find it awake (bench/NODE_OVERHEAD.md).
        outbox = self._outbox
        if pipe.signals_due:
            self._publish_clock(stamp_ns)
            marks[7] = clock_ns()
            self._fill_signals(cfg.frame_id, state, stamp_ns, sim_ns)
        else:
            marks[7] = marks[6]
        marks[8] = clock_ns()
        if pipe.cloud_due and (self._recorder is not None or self._cloud_pub.get_subscription_count() > 0):
            self._publish_clock(stamp_ns)
            self._fill_cloud(state, stamp_ns, sim_ns, cfg.plate_frame_id)
        marks[9] = clock_ns()
        if outbox and not self._defer_sends:
            self._send_outbox(outbox)
        marks[10] = clock_ns()
        if pipe.signals_due:
            rec = self._recorder
            tf_due = (self._listened["tf"] or rec is not None) and self._frames.due(sim_ns)
            joints_due = self._joints.due(sim_ns, cfg.joint_state_rate, rec is not None)  # it asks who listens
            if tf_due or joints_due:  # the stage's state only when one of them is due
                stage_state = pipe.stage.state
                if tf_due:
                    self._frames.on_wrench_step(sim_ns, stamp_ns, stage_state, pipe.configs, rec)
                if joints_due:
                    self._joints.publish(sim_ns, stamp_ns, cfg.joint_state_rate, stage_state, state, rec)
        marks[11] = clock_ns()

        now = time.monotonic_ns()
        if (now if self._diag_on_wall else sim_ns) >= self._next_diag:
            self._check_recorder()
            self._diag_window = self._publish_diagnostics(self._diag_window)
            self._next_diag = now + round(1e9 / cfg.diagnostics_rate) if self._diag_on_wall else (
                self._next_diag + round(1e9 / cfg.diagnostics_rate))
        marks[12] = clock_ns()
        if self._duration_ns > 0 and sim_ns >= self._duration_ns:
            if self._diag_window[1] != sim_ns:  # the last status, unless the periodic one was just published
                self._publish_diagnostics(self._diag_window)
            self.get_logger().info(
                f"done: {pipe.k} steps, {sim_ns * 1e-9:.6f} s simulated in {self._pacer.elapsed_ns() * 1e-9:.6f} s "
                f"of wall time (loop alone)"
            )
            self._finish(EXIT_UNHEALTHY if self._health_faults else EXIT_OK)
            self._ended = True
            return False

        marks[13] = now = clock_ns()
        busy = self._last_busy_ns = now - marks[1]  # from the pipeline's step on (perf = monotonic on Linux)
        self._busy_ns += busy
        self._busy_max_ns = max(self._busy_max_ns, busy)
        profile.end_step(pipe_marks)
        if not self._pacer.real_time and self._recorder is not None and self._wait_for_recorder(self._recorder):
            self._pacer.resume()
        return True

    def _check_graph(self, now_ns: int, outputs: bool = True) -> None:
        """Which command topics have a publisher and, with ``outputs`` (off real time), which outputs a subscriber:
        every GRAPH_CHECK_INTERVAL_NS off real time, every COMMAND_CHECK_INTERVAL_NS at 1:1 (commands only).

        A subscriber or commander that appears is served from the next check on (discovery itself takes longer);
        a command sent meanwhile waits in the keep-all queue, it is not lost.
        """
        if now_ns < self._next_graph_ns:
            return
        self._next_graph_ns = now_ns + (GRAPH_CHECK_INTERVAL_NS if outputs else COMMAND_CHECK_INTERVAL_NS)
        if outputs:
            listened = self._listened
            listened["wrench"] = self._wrench_pub.get_subscription_count() > 0
            listened["ratio"] = self._ratio_pub.get_subscription_count() > 0
            listened["phase"] = self._phase_pub.get_subscription_count() > 0
            listened["clock"] = self._clock_pub is not None and self._clock_pub.get_subscription_count() > 0
            listened["tf"] = any(p.get_subscription_count() > 0 for p in self._frames.publishers)
        # the handle's own count, without `with sub.handle` (4x the call), as in _take_commands
        live = [(kind, sub) for kind, sub in self._cmd_subs if sub.handle.get_publisher_count() > 0]
        # a publisher that sent and left since the last check: its commands are queued still, take them now
        self._take_commands([t for t in self._cmd_live if t not in live])
        self._cmd_live = live

    def _publish_clock(self, stamp_ns: int) -> None:
        """``/clock`` = the stamps of this step's messages; published before them so none is ahead of it."""
        if self._clock_pub is not None and stamp_ns != self._clock_ns:
            self._clock_ns = stamp_ns
            clock = self._clock_msg.clock
            clock.sec, clock.nanosec = divmod(stamp_ns, 1_000_000_000)
            if self._listened["clock"]:
                cast(Any, self._clock_pub).publish(self._clock_msg)

    def _fill_signals(self, frame_id: str, state: ContactState, stamp_ns: int, sim_ns: int) -> None:
        """``~/wrench``, ``~/contact/stick_ratio``, ``~/contact/phase`` into the outbox for those listened to; while
        recording, into the recording too."""
        reading = self._pipe.reading
        assert reading is not None  # sampled by the pipeline on every output step
        values = reading.values
        # Published as serialised bytes (fingertip_sim/ros/wire.py): rclpy's conversion of a message object costs
        # more than the middleware's send. While recording, message objects for the recorder too (it serialises
        # them later on its own thread). The recorder is read once, so a recording that starts during this call
        # gets all of this step's messages or none.
        rec = self._recorder
        listened = self._listened
        if rec is None and not (listened["wrench"] or listened["ratio"] or listened["phase"]):
            return  # off real time with nobody listening and nothing recording: nothing to build
        sec, nanosec = divmod(stamp_ns, 1_000_000_000)
        wire = self._wrench_wire
        if wire.frame_id != frame_id:  # frame_id is a parameter: changed at run time
            wire = self._wrench_wire = WrenchStampedWire(frame_id)
        wrench = wire.pack(sec, nanosec, *values) if all(map(math.isfinite, values)) else None
        ratio_value, phase_value = float(state.stick_ratio), int(state.phase)
        outbox = self._outbox
        if wrench is not None and listened["wrench"]:
            outbox.append((self._wrench_pub, wrench))
        if listened["ratio"]:
            outbox.append((self._ratio_pub, float32_wire(ratio_value)))
        if listened["phase"]:
            outbox.append((self._phase_pub, uint8_wire(phase_value)))
        if rec is not None:
            if wrench is not None:
                self._record_to(rec, "~/wrench", _wrench_message(frame_id, sec, nanosec, values), sim_ns)
            self._record_to(rec, "~/contact/stick_ratio", Float32(data=ratio_value), sim_ns)
            self._record_to(rec, "~/contact/phase", UInt8(data=phase_value), sim_ns)

    def _fill_cloud(self, state: ContactState, stamp_ns: int, sim_ns: int, frame_id: str) -> None:
        """``~/contact/nodes`` into the outbox (and the recording, while recording), unless its data are not
        finite: then the node is unhealthy and the cloud is not sent."""
        pts = cloud_points(state)
        n = len(pts)
        if n and not np.isfinite(pts).all():
            self._cloud_faults += 1
            self._unhealthy_reason = f"non-finite contact node data at t = {sim_ns * 1e-9:.6f} s"
            return
        if self._recorder is None:  # bytes (fingertip_sim/ros/wire.py): rclpy's conversion of 9 fields costs more
            wire = self._cloud_wire
            if wire.frame_id != frame_id:
                wire = self._cloud_wire = PointCloud2Wire(frame_id, CLOUD_FIELDS)
            self._outbox.append((self._cloud_pub, wire.pack(*divmod(stamp_ns, 1_000_000_000), n, pts.tobytes())))
            return
        msg = PointCloud2()
        msg.header.stamp = stamp_of(stamp_ns)
        msg.header.frame_id = frame_id
        msg.height, msg.width = 1, n
        msg.fields = self._cloud_fields
        msg.is_bigendian = False
        msg.point_step = 4 * len(CLOUD_FIELDS)
        msg.row_step = msg.point_step * n
        msg.is_dense = True
        msg.data = pts.tobytes()
        self._outbox.append((self._cloud_pub, msg))
        self._record("~/contact/nodes", msg, sim_ns)

    @staticmethod
    def _send_outbox(outbox: list[tuple[Any, Any]]) -> None:
        """Publish the step's messages back to back and empty the outbox."""
        for pub, data in outbox:
            pub.publish(data)
        outbox.clear()


def wait_for_listeners(nodes: list[FingertipNode], until_ns: int, stop: threading.Event) -> bool:
    """Before the first step: wait until every node's ``~/wrench`` has a subscriber or ``until_ns`` (monotonic),
    every node's ``~/record`` answering meanwhile. False if ``stop`` was set: then no step is to come."""
    while not all(node.has_listener() for node in nodes) and time.monotonic_ns() < until_ns:
        for node in nodes:
            node.serve_before_start()
        if stop.wait(0.01):
            return False
    return not stop.is_set()


def _wrench_message(frame_id: str, sec: int, nanosec: int, values: tuple[float, ...]) -> WrenchStamped:
    msg = WrenchStamped()
    msg.header.frame_id = frame_id
    msg.header.stamp.sec, msg.header.stamp.nanosec = sec, nanosec
    w = msg.wrench
    w.force.x, w.force.y, w.force.z, w.torque.x, w.torque.y, w.torque.z = values
    return msg


def _never_called(_msg: Float64) -> None:
    """The command subscriptions' callback: PolledCallbackGroup keeps every executor from calling it."""


if __name__ == "__main__":
    lifecycle.run_node()

