# rclpy's public API is only partly annotated; its untyped calls are fine here.
# mypy: disable-error-code="no-untyped-call"
"""``fingertip_hand``: several fingertips in one process, stepped in turn by one physics thread.

``ros2 run fingertip_sim fingertip_hand NS [NS ...] [--ros-args ...]`` hosts one ``FingertipNode`` named
``fingertip_node`` in each namespace ``/NS``: every finger has the topics, services, parameters, frames and
recording a ``fingertip_node`` process started with ``-r __ns:=/NS`` has. ``-p`` on the command line sets a
parameter of every finger; a ``--params-file`` keyed by a finger's full name (``/NS/fingertip_node:``) sets
that finger's (``config/hand.yaml``).

Why one process: five node processes at 1 kHz each wake a thousand times a second on two cores, and each wake-up
queues behind the others' (bench/HAND.md); here one thread wakes once a period and steps every finger in
namespace order, so the fingers' steps cost what their models and messages cost, no more scheduling. What the
fingers share, and so must agree on: the thread (``thread_priority``) and the pacer (``rate`` and
``real_time_factor``); all three are read-only and must be equal for every finger, and ``duration`` (CI mode)
set for every finger or none, or the process refuses to start naming them. The loop starts once every finger's
``~/wrench`` has a subscriber or the longest ``start_wait`` has passed, every finger's ``~/record`` answering
meanwhile; step ``k`` carries the same stamp on every finger, and every finger's messages of step ``k`` are
sent together once all fingers have stepped (one wake-up of a subscriber for them all); each finger's
``/diagnostics`` reports the hand's overruns, its diagnostics and graph checks on steps of their own
(``begin``'s slot). One executor, a thread per finger and one more, serves the services and parameters. Each
finger keeps its own model, stage, commands, recording, CI ``duration`` and exit status: the process ends once
every finger has ended, with the first finger's non-zero status (namespace order), or 3 at once if the loop
crashed.
"""

from __future__ import annotations

import sys
import threading
import time

from rclpy.task import Future
from rclpy.utilities import remove_ros_args
from rclpy.validate_namespace import validate_namespace

from fingertip_sim.model.params import ConfigError
from fingertip_sim.ros.entry import serve
from fingertip_sim.ros.node import EXIT_CRASH, EXIT_OK, FingertipNode, tighten_timer_slack, wait_for_listeners
from fingertip_sim.sim.pacing import Pacer

USAGE = "usage: fingertip_hand NAMESPACE [NAMESPACE ...] [--ros-args ...]  (e.g. fingertip_hand thumb index)"


def finger_namespaces(argv: list[str]) -> list[str]:
    """The fingers' namespaces from the command line (ROS arguments left out), each absolute; ConfigError names a
    missing, invalid or repeated one."""
    names = remove_ros_args(args=argv)[1:]
    if not names:
        raise ConfigError(f"no finger namespaces given; {USAGE}")
    namespaces: list[str] = []
    for name in names:
        ns = name if name.startswith("/") else "/" + name
        try:
            validate_namespace(ns)
        except Exception as e:  # InvalidNamespaceException: its text says which rule the name breaks
            why = str(e).splitlines()[0]  # its next lines point at the character in question
            raise ConfigError(f"finger namespace {name!r} is not a valid ROS namespace: {why}") from None
        if ns in namespaces:
            raise ConfigError(f"finger namespace {ns!r} is given twice")
        namespaces.append(ns)
    return namespaces


class Hand:
    """The fingertips of one process and the thread that steps them; to ``fingertip_sim.ros.entry`` one host
    like a single node (``start``, ``stop``, ``finished``)."""

    def __init__(self, namespaces: list[str]) -> None:
        self._namespaces = namespaces
        self.fingers: list[FingertipNode] = []
        try:
            for ns in namespaces:
                self.fingers.append(FingertipNode(namespace=ns))
            self._check_fingers()
        except BaseException:
            for finger in self.fingers:
                finger.destroy_node()
            raise
        first = self.fingers[0].node_config
        self._pacer = Pacer(self.fingers[0].period_ns, first.real_time_factor)
        self._start_wait_s = max(f.node_config.start_wait for f in self.fingers)
        self.finished: Future = Future()
        self._thread = threading.Thread(target=self._run, name="fingertip-hand", daemon=True)
        for finger in self.fingers:
            finger.attach_loop(self._thread, self._pacer)
            finger.finished.add_done_callback(self._on_finger_done)
        self.fingers[0].get_logger().info(
            f"fingertip_hand: {len(self.fingers)} fingers ({', '.join(self.names)}) stepped by one thread at "
            f"{first.rate} Hz"
        )

    @property
    def names(self) -> list[str]:
        return [f.get_fully_qualified_name() for f in self.fingers]

    @property
    def ros_nodes(self) -> list[FingertipNode]:
        return list(self.fingers)

    def _check_fingers(self) -> None:
        for finger, ns in zip(self.fingers, self._namespaces, strict=True):
            name = finger.get_fully_qualified_name()
            if name != f"{ns}/fingertip_node":  # a global __ns or __node remap renames every finger alike
                raise ConfigError(f"finger {ns!r} runs as {name!r}, not {ns + '/fingertip_node'!r}: leave __ns and "
                                  f"__node remaps off the command line of fingertip_hand (the namespaces name the "
                                  f"fingers, and a parameter file's sections name them so)")
        for key, unit in (("rate", "Hz"), ("real_time_factor", ""), ("thread_priority", "")):
            values = {f.get_fully_qualified_name(): getattr(f.node_config, key) for f in self.fingers}
            if len(set(values.values())) > 1:
                listed = ", ".join(f"{n} {v:g}{' ' + unit if unit else ''}" for n, v in values.items())
                raise ConfigError(f"every finger of a hand steps on one clock, so {key} must be equal: {listed}")
        in_ci = {f.get_fully_qualified_name(): f.node_config.duration > 0 for f in self.fingers}
        if len(set(in_ci.values())) > 1:  # the process would outlive the CI fingers' end, and their status
            listed = ", ".join(n for n, ci in in_ci.items() if ci)
            raise ConfigError(f"duration is set for {listed} only: a hand runs in CI mode (duration > 0) with every "
                              f"finger or with none")

    def start(self) -> None:
        for finger in self.fingers:
            finger.start()
        self._thread.start()

    def stop(self, join_timeout: float = 2.0, close_timeout: float | None = None) -> None:
        """Stop stepping and finalise every finger's recording, side by side (each within ``close_timeout``)."""
        for finger in self.fingers:
            finger.request_stop()
        if self._thread.is_alive():
            self._thread.join(timeout=join_timeout)
        closers = [threading.Thread(target=f.stop, kwargs={"join_timeout": 0.0, "close_timeout": close_timeout},
                                    name="fingertip-hand-stop", daemon=True) for f in self.fingers]
        for closer in closers:
            closer.start()
        for closer in closers:
            closer.join()

    def failed_ci_recording(self) -> str:
        for finger in self.fingers:
            if why := finger.failed_ci_recording():
                return f"{finger.get_fully_qualified_name()}: {why}"
        return ""

    def destroy_node(self) -> None:
        for finger in self.fingers:
            finger.destroy_node()

    def _on_finger_done(self, _future: Future) -> None:
        if self.finished.done() or not all(f.finished.done() for f in self.fingers):
            return
        codes = [int(f.finished.result() or 0) for f in self.fingers]
        self.finished.set_result(next((c for c in codes if c != EXIT_OK), EXIT_OK))

    def _run(self) -> None:
        try:
            self._loop()
        except Exception as e:  # outside a finger's step (the wait, the pacer): the process's crash too
            self._crash(self.fingers[0], e)
        finally:
            for finger in self.fingers:
                finger.request_stop()  # nothing queued for a finger is done once this thread is gone

    def _crash(self, finger: FingertipNode, error: Exception) -> None:
        if finger.context.ok() and not self.finished.done():
            self.finished.set_result(EXIT_CRASH)  # first: the finger's own status would complete the hand's
        finger.crashed(error)

    def _loop(self) -> None:
        tighten_timer_slack()
        priority = self.fingers[0].raise_priority()  # one thread: the fingers' common thread_priority
        for finger in self.fingers[1:]:
            finger.thread_priority = priority
        until = time.monotonic_ns() + round(self._start_wait_s * 1e9)
        live = [f for f in self.fingers if not f.finished.done()]  # a CI run can end before its first step
        # every finger is asked to stop at once (stop), so the first one's request stands for all
        if not wait_for_listeners(live, until, self.fingers[0].stopping):
            return
        self._pacer.start()
        t0 = time.time_ns()
        for i, finger in enumerate(live):
            finger.begin(t0, slot=i / len(live))
        pacer = self._pacer
        while live:
            ended = []
            for finger in live:
                try:
                    if not finger.step_once():
                        ended.append(finger)
                except Exception as e:  # one finger's crash is the process's, as a single node's is
                    self._crash(finger, e)
                    return
            # every finger's messages of this step in one burst: the first send wakes a subscriber's middleware
            # thread and the others find it awake (bench/NODE_OVERHEAD.md, the send to another process)
            for finger in live:
                finger.send_deferred()
            if ended:
                live = [f for f in live if f not in ended]
            pacer.wait()
            if priority and pacer.reanchors:
                self.fingers[0].lower_priority()
                for finger in self.fingers:
                    finger.thread_priority = priority = 0


def main(args: list[str] | None = None) -> int:
    """Entry point of ``ros2 run fingertip_sim fingertip_hand``; returns the process exit status."""
    argv = sys.argv if args is None else args
    return serve(argv, lambda: Hand(finger_namespaces(argv)), name="fingertip_hand")
