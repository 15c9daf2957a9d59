"""Benchmark: the node's ~/wrench rate and jitter seen from another process, and its start-up time.

Not a unit test; run it by hand and commit its output (``bench/NODE_RATE.md``)::

    . scripts/env.sh && python bench/node_rate.py --seconds 60 --out bench/NODE_RATE.md

For each physics/wrench rate (1 kHz and 2.5 kHz by default) it starts ``fingertip_node`` (default
hemisphere and tier, resolved as ``ros2 run`` resolves it), presses to 1 mm and slides back and forth
at 5 mm/s (so the contact keeps changing between stick and slip); then the calibrated fingerpad
(``--params-file config/human_index.yaml``) at 1 kHz through the thesis's protocol (30 deg, 1 N by force
control, 20 mm/s back and forth: the finger keeps rolling, so its contact keeps re-sorting). It
subscribes to ``~/wrench`` and to ``~/contact/nodes`` (so the node cloud is built at its 100 Hz) from
this process, and over the
measurement window reports the achieved rate at the subscriber vs nominal, the 99th-percentile
inter-arrival interval, messages lost, and the node's own diagnostics (real-time factor, overruns).
Start-up: process start to first wrench here, cold (empty NUMBA_CACHE_DIR) and warm (same cache).
"""

# rclpy's public API is only partly annotated.
# mypy: disable-error-code="no-untyped-call"
from __future__ import annotations

import argparse
import math
import os
import platform
import random
import signal
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import WrenchStamped
from rclpy.node import Node
from rclpy.qos import QoSProfile, qos_profile_sensor_data
from sensor_msgs.msg import PointCloud2
from std_msgs.msg import Float64

from fingertip_sim.model.config import FingertipConfig
from fingertip_sim.ros.demo import node_executable

NS = "/fingertip_node"
ROOT = Path(__file__).resolve().parents[1]


@dataclass
class RateResult:
    tier: str
    rate: int
    seconds: float
    received: int
    expected: int
    achieved_hz: float
    p50_ms: float
    p99_ms: float
    max_ms: float
    clouds: int
    rtf: str
    overruns: str
    steps: str
    n_contact: str
    step_mean_us: str
    step_max_us: str
    gc_pause_ms: float  # the longest garbage-collection pause the node reported over the window
    gc_generation: int
    gc_collections: str  # counts per generation at the end, "g0/g1/g2"
    priority: str = "?"  # thread_priority in effect (/diagnostics)


class Probe(Node):
    def __init__(self, commands: tuple[str, ...] = ("depth", "velocity")) -> None:
        super().__init__("fingertip_bench")
        self.arrivals: list[int] = []
        self.stamps: list[int] = []
        self.clouds = 0
        self.diag: dict[str, str] = {}
        self.recording = False
        self.gc_watch = False  # from the measurement's start to the diagnostics message after its end
        self.gc_pause_ms = 0.0  # the node's longest GC pause over those diagnostics windows
        self.gc_generation = -1
        # best effort as the publisher offers; a deep queue so that a late take here does not drop samples
        qos = QoSProfile(depth=1000, reliability=qos_profile_sensor_data.reliability)
        self.create_subscription(WrenchStamped, f"{NS}/wrench", self._on_wrench, qos)
        self.create_subscription(PointCloud2, f"{NS}/contact/nodes", self._on_cloud, QoSProfile(depth=10))
        self.create_subscription(DiagnosticArray, "/diagnostics", self._on_diag, QoSProfile(depth=10))
        # only the command topics a run uses: each publisher's QoS events join the wait set, and two more made
        # this single-threaded subscriber lose 6 % of the wrenches at 2.5 kHz
        self.cmd = {kind: self.create_publisher(Float64, f"{NS}/cmd/{kind}", QoSProfile(depth=10)) for kind in commands}

    def _on_wrench(self, msg: WrenchStamped) -> None:
        if self.recording:
            self.arrivals.append(time.monotonic_ns())
            self.stamps.append(msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec)
        elif not self.arrivals:
            self.arrivals.append(time.monotonic_ns())  # first wrench: start-up is over

    def _on_cloud(self, _msg: PointCloud2) -> None:
        if self.recording:
            self.clouds += 1

    def _on_diag(self, msg: DiagnosticArray) -> None:
        for s in msg.status:
            if s.name.startswith(NS):
                self.diag = {kv.key: kv.value for kv in s.values}
                pause = float(self.diag.get("gc_pause_max_ms", "0"))
                if self.gc_watch and pause > self.gc_pause_ms:
                    self.gc_pause_ms = pause
                    self.gc_generation = int(self.diag.get("gc_pause_max_generation", "-1"))


def add_domain_argument(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--domain", type=int, default=None, help="ROS_DOMAIN_ID (default: a random one in 210-232)")


def use_own_domain(domain: int | None) -> None:
    """A DDS domain of the benchmark's own on loopback, so that no other node on this machine is measured by
    mistake; before ``rclpy.init`` and before any node is started."""
    os.environ["ROS_DOMAIN_ID"] = str(domain if domain is not None else random.randint(210, 232))
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"


def slide_back_and_forth(node: Node, velocity: Callable[[float], None], speed: float, stroke: float,
                         seconds: float) -> None:
    """Spin ``node`` for ``seconds`` while commanding ``velocity(+-speed)``, reversed every ``stroke`` seconds, the
    first reversal half a stroke in (the slide already runs at +speed): strokes centred on the start."""
    direction = 1.0
    end = time.monotonic() + seconds
    next_flip = time.monotonic() + stroke / 2.0
    while time.monotonic() < end:
        rclpy.spin_once(node, timeout_sec=0.01)
        if time.monotonic() >= next_flip:
            direction = -direction
            velocity(direction * speed)
            next_flip += stroke


def write_report(text: str, out: str | Path | None) -> None:
    """A benchmark's Markdown report: printed, and written to ``out`` if given."""
    print(text)
    if out:
        Path(out).write_text(text)


def wait_until_driven(probe: Probe, proc: subprocess.Popen[bytes]) -> None:
    """Until the node's first wrench has arrived here and every command publisher of ``probe`` has the node as
    its subscriber; SystemExit if the node exits first."""
    while not probe.arrivals:
        rclpy.spin_once(probe, timeout_sec=0.01)
        if proc.poll() is not None:
            raise SystemExit(f"node exited with {proc.returncode}")
    while any(pub.get_subscription_count() == 0 for pub in probe.cmd.values()):
        rclpy.spin_once(probe, timeout_sec=0.01)


def spin_for(node: Node, seconds: float) -> None:
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        rclpy.spin_once(node, timeout_sec=0.01)


def tree_env(tree: str | Path) -> dict[str, str]:
    """The environment that runs an older version of the package instead of this checkout's, for a before/after in
    one run: ``tree`` holds it (``git archive REV fingertip_sim | tar -x -C DIR``), first on PYTHONPATH, its kernels
    cached in DIR/.numba (compiled here, before anything is timed)."""
    root = str(Path(tree).resolve())
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(p for p in (root, os.environ.get("PYTHONPATH")) if p),
               NUMBA_CACHE_DIR=os.path.join(root, ".numba"))
    subprocess.run([sys.executable, "-m", "fingertip_sim.model.warmup"], env=env, check=True)
    return env


def start_node(params: dict[str, object], env: dict[str, str], params_file: Path | None = None,
               ros_args: list[str] | None = None, command: list[str] | None = None) -> subprocess.Popen[bytes]:
    """``command`` (default: the node's executable) with ``--ros-args``, ``ros_args``, ``params_file``, ``params``."""
    args = [*(command or [node_executable()]), "--ros-args", *(ros_args or [])]
    if params_file is not None:
        args += ["--params-file", str(params_file)]
    for k, v in params.items():
        args += ["-p", f"{k}:={v}"]
    return subprocess.Popen(args, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)


def stop_node(proc: subprocess.Popen[bytes]) -> None:
    proc.send_signal(signal.SIGINT)
    try:
        proc.wait(timeout=10)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait()


def startup_time(cache_dir: str) -> float:
    """Seconds from process start to the first ~/wrench received here."""
    env = dict(os.environ, NUMBA_CACHE_DIR=cache_dir)
    probe = Probe()
    try:
        t0 = time.monotonic_ns()
        proc = start_node({}, env)
        try:
            while not probe.arrivals:
                rclpy.spin_once(probe, timeout_sec=0.01)
                if proc.poll() is not None:
                    raise SystemExit(f"node exited with {proc.returncode} before its first wrench")
                if time.monotonic_ns() - t0 > 300e9:
                    raise SystemExit("no wrench within 300 s")
            return (probe.arrivals[0] - t0) * 1e-9
        finally:
            stop_node(proc)
    finally:
        probe.destroy_node()


@dataclass(frozen=True)
class Motion:
    """What the benchmark commands: a press (depth or force control), then a slide reversed every stroke."""

    label: str
    params_file: Path | None
    press: tuple[str, float]  # ~/cmd/<kind>, value
    speed: float  # m/s
    stroke: float  # s between reversals
    orientation: float = 0.0  # rad


HEMISPHERE = Motion("hemisphere", None, ("depth", 1.0e-3), 5.0e-3, 5.0)  # +-12.5 mm, well inside the travel
# the thesis's protocol on the calibrated finger (config/human_index.yaml): 30 deg, 1 N by force control, 20 mm/s
# over +-6 mm, so the finger keeps rolling and its contact re-sorting (the fingerpad's costly steps)
FINGERPAD = Motion("fingerpad (human_index.yaml)", ROOT / "config" / "human_index.yaml", ("normal_force", 1.0),
                   20.0e-3, 0.6, math.radians(30.0))


def measure_rate(rate: int, seconds: float, tier: str, motion: Motion = HEMISPHERE, priority: int = 0) -> RateResult:
    """``priority``: the node's ``thread_priority`` (0: the default, normal scheduling)."""
    probe = Probe((motion.press[0], "velocity") + (("orientation",) if motion.orientation else ()))
    params: dict[str, object] = {"rate": rate, "wrench_rate": rate, "cloud_rate": 100, "start_wait": 10.0}
    params["model.tier"] = tier
    if priority:
        params["thread_priority"] = priority
    proc = start_node(params, dict(os.environ), motion.params_file)
    try:
        wait_until_driven(probe, proc)
        if motion.orientation:
            probe.cmd["orientation"].publish(Float64(data=motion.orientation))
            spin_for(probe, 1.0)
        kind, value = motion.press
        probe.cmd[kind].publish(Float64(data=value))
        spin_for(probe, 1.0)
        probe.cmd["velocity"].publish(Float64(data=motion.speed))
        spin_for(probe, min(1.0, motion.stroke / 2.0))  # warm-up: first slip
        probe.recording = probe.gc_watch = True
        probe.arrivals.clear()
        slide_back_and_forth(probe, lambda v: probe.cmd["velocity"].publish(Float64(data=v)), motion.speed,
                             motion.stroke, seconds)
        probe.recording = False
        spin_for(probe, 1.2)  # one more diagnostics message: its window is the measurement's end
        probe.gc_watch = False
    finally:
        stop_node(proc)
        probe.destroy_node()
    arr = np.array(probe.arrivals, dtype=np.int64)
    stamps = np.array(probe.stamps, dtype=np.int64)
    gaps_ms = np.diff(arr) * 1e-6
    period = round(1e9 / rate)
    span = (arr[-1] - arr[0]) * 1e-9
    d = probe.diag
    return RateResult(
        tier=tier,
        rate=rate,
        seconds=span,
        received=len(arr),
        expected=int((stamps[-1] - stamps[0]) // period) + 1,
        achieved_hz=(len(arr) - 1) / span,
        p50_ms=float(np.percentile(gaps_ms, 50)),
        p99_ms=float(np.percentile(gaps_ms, 99)),
        max_ms=float(gaps_ms.max()),
        clouds=probe.clouds,
        rtf=d.get("achieved_rtf", "?"),
        overruns=d.get("overruns", "?"),
        steps=d.get("steps", "?"),
        n_contact=d.get("n_contact", "?"),
        step_mean_us=d.get("step_time_mean_us", "?"),
        step_max_us=d.get("step_time_max_us", "?"),
        gc_pause_ms=probe.gc_pause_ms,
        gc_generation=probe.gc_generation,
        gc_collections=d.get("gc_collections", "?"),
        priority=d.get("thread_priority", "?"),
    )


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=60.0, help="measurement window per rate [s]")
    parser.add_argument("--rates", type=int, nargs="*", default=[1000, 2500])
    parser.add_argument("--tiers", nargs="*", default=["bundle", "surface"], help="model.tier values to measure")
    parser.add_argument("--fingerpad-rates", type=int, nargs="*", default=[1000],
                        help="rates for the calibrated fingerpad (bundle tier, the thesis's protocol); none to skip")
    parser.add_argument("--priority-rates", type=int, nargs="*", default=[2500],
                        help="rates at which the default tier runs again with --thread-priority; none to skip")
    parser.add_argument("--thread-priority", type=int, default=50, help="thread_priority of those runs")
    parser.add_argument("--warm-runs", type=int, default=2)
    parser.add_argument("--out", default=None, help="write the Markdown report here")
    add_domain_argument(parser)
    args = parser.parse_args()
    use_own_domain(args.domain)
    rclpy.init()
    cfg = FingertipConfig()
    lines = [
        "# Node rate and start-up (bench/node_rate.py)",
        "",
        f"Measured {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())} on {platform.machine()}, "
        f"{os.cpu_count()} cores, Python {platform.python_version()}; shared machine (other jobs may run).",
        f"Node: default {cfg.shape} (radius {cfg.radius * 1e3:g} mm, node spacing {cfg.node_spacing * 1e3:g} mm), "
        "tiers as in the table (the default is `" + cfg.tier + "`), pressed 1 mm and slid back and forth at 5 mm/s; "
        "fingerpad: `config/human_index.yaml` (its own node spacing), turned to 30 deg, pressed to 1 N by force "
        "control and slid back and forth over 12 mm at 20 mm/s (the thesis's protocol; it keeps rolling, so its "
        "contact keeps re-sorting). `~/contact/nodes` at 100 Hz with a "
        "subscriber; the subscriber is this benchmark, another process (rclpy, single-threaded executor).",
        "",
        "## ~/wrench at the subscriber",
        "",
        "| scene | tier | nominal | window | received | expected (from stamps) | achieved rate | vs nominal "
        "| p50 interval | p99 interval | max interval | clouds | node RTF | node overruns / steps "
        "| node step time, mean / max (last diagnostics window) | contact nodes "
        "| longest GC pause (generation) | GC collections g0/g1/g2 |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    runs = [(HEMISPHERE, tier, rate, 0) for tier in args.tiers for rate in args.rates]
    runs += [(HEMISPHERE, cfg.tier, rate, args.thread_priority) for rate in args.priority_rates]
    runs += [(FINGERPAD, "bundle", rate, 0) for rate in args.fingerpad_rates]
    for motion, tier, rate, priority in runs:
        r = measure_rate(rate, args.seconds, tier, motion, priority)
        print(r, flush=True)
        how = f", `thread_priority:={priority}` (in effect: {r.priority})" if priority else ""
        lines.append(
            f"| {motion.label} | `{tier}`{how} | {rate} Hz | {r.seconds:.1f} s | {r.received} | {r.expected} "
            f"| {r.achieved_hz:.1f} Hz | {100 * (r.achieved_hz / rate - 1):+.2f} % | {r.p50_ms:.3f} ms "
            f"| {r.p99_ms:.3f} ms | {r.max_ms:.2f} ms | {r.clouds} | {r.rtf} | {r.overruns} / {r.steps} "
            f"| {r.step_mean_us} / {r.step_max_us} us | {r.n_contact} | {r.gc_pause_ms:.1f} ms ({r.gc_generation}) "
            f"| {r.gc_collections} |"
        )
    with tempfile.TemporaryDirectory(prefix="numba-cold-") as cache:
        cold = startup_time(cache)
        warm = [startup_time(cache) for _ in range(args.warm_runs)]
    print(f"cold {cold:.2f} s, warm {warm}", flush=True)
    lines += [
        "",
        "## Start-up: process start to first ~/wrench here",
        "",
        "| numba cache | time |",
        "|---|---|",
        f"| cold (empty NUMBA_CACHE_DIR) | {cold:.2f} s |",
        *[f"| warm (run {i + 1}) | {w:.2f} s |" for i, w in enumerate(warm)],
        "",
    ]
    rclpy.try_shutdown()
    write_report("\n".join(lines), args.out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
