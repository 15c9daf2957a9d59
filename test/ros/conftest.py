"""Fixtures for tests that drive the node over ROS from this process.

The node runs as a separate process, resolved as ``ros2 run fingertip_sim fingertip_node`` resolves it
(ament index prefix + ``lib/fingertip_sim/fingertip_node``), with DDS on loopback
(``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``) and this run's ``ROS_DOMAIN_ID`` (``scripts/test`` picks
one per run; a random one is chosen if it is unset), so parallel runs do not hear each other.
"""

# rclpy's public API is only partly annotated.
# mypy: disable-error-code="no-untyped-call"
from __future__ import annotations

import os
import random
import signal
import subprocess
import threading
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import pytest

os.environ.setdefault("ROS_DOMAIN_ID", str(random.randint(10, 200)))
os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"

import rclpy
from geometry_msgs.msg import WrenchStamped
from rclpy.exceptions import InvalidHandle
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import QoSProfile, qos_profile_sensor_data

from fingertip_sim.ros.demo import node_executable

START_TIMEOUT = 180.0  # s, a cap: a cold numba cache compiles every kernel first, slower on a loaded machine
# The per-node tier the end-to-end tests drive: fast enough for real time on a shared 2-core machine.
E2E_TIER = "bundle"


class Ros:
    """An rclpy node in this process, spun by a background executor, with helpers for tests."""

    def __init__(self) -> None:
        rclpy.init()
        self.node: Node = rclpy.create_node(f"fingertip_test_{os.getpid()}")
        self._executor = SingleThreadedExecutor()
        self._executor.add_node(self.node)
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._stop = False
        self._thread.start()

    def _spin(self) -> None:
        while not self._stop and rclpy.ok():
            try:
                self._executor.spin_once(timeout_sec=0.05)
            except InvalidHandle:
                # a test closed a subscription or client while the wait set was being built (seen in CI: the
                # spin thread died and later tests in the module heard nothing); the next wait set omits it
                continue

    def close(self) -> None:
        self._stop = True
        self._thread.join(timeout=2.0)
        self.node.destroy_node()
        rclpy.try_shutdown()

    def collect(self, msg_type: Any, topic: str, qos: Any = None) -> Collector:
        return Collector(self.node, msg_type, topic, qos if qos is not None else QoSProfile(depth=1000))

    def call(self, srv_type: Any, name: str, request: Any, timeout: float = 10.0) -> Any:
        client = self.node.create_client(srv_type, name)
        try:
            assert client.wait_for_service(timeout_sec=timeout), f"service {name} not available"
            future = client.call_async(request)
            end = time.monotonic() + timeout
            while not future.done() and time.monotonic() < end:
                time.sleep(0.01)
            assert future.done(), f"service {name} did not answer within {timeout} s"
            return future.result()
        finally:
            self.node.destroy_client(client)


class Collector:
    """Every message received on a topic, with its arrival time (monotonic, s)."""

    def __init__(self, node: Node, msg_type: Any, topic: str, qos: Any) -> None:
        self._node = node
        self._lock = threading.Lock()
        self.items: list[tuple[float, Any]] = []
        self._sub = node.create_subscription(msg_type, topic, self._on_msg, qos)

    def _on_msg(self, msg: Any) -> None:
        with self._lock:
            self.items.append((time.monotonic(), msg))

    def since(self, t: float) -> list[Any]:
        with self._lock:
            return [m for (ta, m) in self.items if ta >= t]

    def clear(self) -> None:
        with self._lock:
            self.items.clear()

    def wait_for(self, predicate: Callable[[list[Any]], bool], timeout: float, since: float = 0.0) -> list[Any]:
        end = time.monotonic() + timeout
        while True:
            msgs = self.since(since)
            if predicate(msgs):
                return msgs
            if time.monotonic() > end:
                raise AssertionError(f"timed out after {timeout} s waiting on {self._sub.topic_name}")
            time.sleep(0.02)

    def close(self) -> None:
        self._node.destroy_subscription(self._sub)


class NodeProcess:
    """``fingertip_node`` in its own process, with a log file of its output."""

    def __init__(
        self,
        params: dict[str, object],
        log_dir: Path,
        name: str = "fingertip_node",
        preexec_fn: Callable[[], None] | None = None,
        params_file: Path | None = None,
        command: list[str] | None = None,
    ) -> None:
        """``command``: run it (e.g. ``fingertip_hand`` and its namespaces) instead of the node renamed ``name``."""
        self.name = name
        args = [*command, "--ros-args"] if command else [node_executable(), "--ros-args", "-r", f"__node:={name}"]
        if params_file is not None:  # keyed by node name: the file's `fingertip_node:` needs name fingertip_node
            args += ["--params-file", str(params_file)]
        for k, v in params.items():
            args += ["-p", f"{k}:={v}"]
        self.log_path = log_dir / f"{name.replace('/', '_')}.log"
        self._log = self.log_path.open("w")
        self.started = time.monotonic()
        self.proc = subprocess.Popen(args, stdout=self._log, stderr=subprocess.STDOUT, preexec_fn=preexec_fn)

    def log(self) -> str:
        if not self._log.closed:  # stop() closes it; an assertion's message reads the log after that
            self._log.flush()
        return self.log_path.read_text()

    def wait_for_first_wrench(self, ros: Ros, timeout: float = START_TIMEOUT) -> float:
        """Seconds from process start to the first ~/wrench seen here."""
        wrench = ros.collect(WrenchStamped, f"/{self.name}/wrench", qos_profile_sensor_data)
        try:
            end = time.monotonic() + timeout
            while not wrench.items:
                if self.proc.poll() is not None:
                    raise AssertionError(f"node exited with {self.proc.returncode} before publishing:\n{self.log()}")
                if time.monotonic() > end:
                    raise AssertionError(f"no wrench within {timeout} s:\n{self.log()}")
                time.sleep(0.02)
            return wrench.items[0][0] - self.started
        finally:
            wrench.close()

    def stop(self, sig: int = signal.SIGINT, timeout: float = 10.0) -> int:
        """Signal the node and wait; kills it if it does not exit in time. Returns the exit status."""
        if self.proc.poll() is None:
            self.proc.send_signal(sig)
            try:
                self.proc.wait(timeout=timeout)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        self._log.close()
        return self.proc.returncode


@pytest.fixture(scope="session")
def ros() -> Iterator[Ros]:
    r = Ros()
    yield r
    r.close()


@pytest.fixture(scope="module")
def fingertip(ros: Ros, tmp_path_factory: pytest.TempPathFactory) -> Iterator[NodeProcess]:
    """One node process for a test module (default parameters), up and publishing."""
    log_dir = tmp_path_factory.mktemp("node")
    # 250 Hz outputs (physics at 1 kHz) keep this Python subscriber from lagging behind the node
    params = {"record.path": str(log_dir / "bag"), "model.tier": E2E_TIER, "wrench_rate": 250}
    proc = NodeProcess(params, log_dir)
    try:
        proc.wait_for_first_wrench(ros)
        yield proc
    finally:
        proc.stop()


@pytest.fixture(scope="module")
def start_module_node() -> Iterator[Callable[..., NodeProcess]]:
    """Like ``start_node``, for module-scoped fixtures (``start_module_node(params, log_dir, name=...)``)."""
    started: list[NodeProcess] = []

    def start(params: dict[str, object], log_dir: Path, name: str = "fingertip_extra", **kwargs: Any) -> NodeProcess:
        proc = NodeProcess(params, log_dir, name=name, **kwargs)
        started.append(proc)
        return proc

    yield start
    for proc in started:
        proc.stop(signal.SIGKILL if proc.proc.poll() is None else signal.SIGINT)


@pytest.fixture
def start_node(tmp_path: Path) -> Iterator[Callable[..., NodeProcess]]:
    """Start extra node processes (``start_node(params, tmp_path, name=...)``); all are stopped afterwards."""
    started: list[NodeProcess] = []

    def start(
        params: dict[str, object], log_dir: Path | None = None, name: str = "fingertip_extra", **kwargs: Any
    ) -> NodeProcess:
        proc = NodeProcess(params, log_dir or tmp_path, name=name, **kwargs)
        started.append(proc)
        return proc

    yield start
    for proc in started:
        proc.stop(signal.SIGKILL if proc.proc.poll() is None else signal.SIGINT)
