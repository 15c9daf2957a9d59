"""Benchmark: latency from a controller's publish to the step boundary that applies it, per tier and rate.

Not a unit test; run it by hand and commit its output (``bench/COMMANDS.md``)::

    . scripts/env.sh && python bench/command_latency.py --seconds 20 --out bench/COMMANDS.md

For each tier (``bundle``, ``surface``) and publishing rate (200 Hz, 1 kHz) it starts ``fingertip_node``
(default hemisphere, 1 kHz physics, recording from its start) and, from this process, acts as a grasp
controller: depth set-points (a 1 Hz sine around 0.8 mm, so the contact keeps changing) and slide
velocity set-points (a 0.5 Hz sine, +-5 mm/s) on ``~/cmd/depth`` and ``~/cmd/velocity``, each at the
rate, paced on absolute deadlines, with a controller's usual QoS (reliable, depth 10). Every value is
distinct, so each command in the node's command log (``~/command_log`` in the bag) is matched to its
publish time here (wall clock, taken just before ``publish``). Per applied command:

- publish -> applied: the wall time the physics thread applied it (the log's arrival time plus its
  arrival-to-applied wait) minus the publish time here;
- arrival -> applied: the part spent waiting for the next step boundary (logged by the node);

and the node's own counts from ``/diagnostics`` (received, applied, superseded by a newer set-point of
the same topic before a step ran, rejected) against what was published.
"""

# rclpy's public API is only partly annotated.
# mypy: disable-error-code="no-untyped-call"
from __future__ import annotations

import argparse
import math
import os
import platform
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
from node_rate import add_domain_argument, use_own_domain, write_report  # bench/: own DDS domain, report
from rclpy.node import Node
from rclpy.qos import QoSProfile
from rclpy.utilities import try_shutdown
from std_msgs.msg import Float64

from fingertip_sim.recording import BagReader
from fingertip_sim.ros.demo import node_executable

NS = "/fingertip_node"
KINDS = ("depth", "velocity")


@dataclass
class Run:
    tier: str
    rate: int
    published: int
    received: int
    applied: int
    superseded: int
    rejected: int
    logged: int
    total_ms: np.ndarray  # publish -> applied, per applied command
    wait_ms: np.ndarray  # arrival -> applied
    within_one_step: float  # share of applied commands whose arrival -> applied wait is <= one period
    overruns: str
    steps: str


class Controller(Node):
    def __init__(self) -> None:
        super().__init__("fingertip_command_bench")
        self.diag: dict[str, str] = {}
        self.pubs = {k: self.create_publisher(Float64, f"{NS}/cmd/{k}", QoSProfile(depth=10)) for k in KINDS}
        self.create_subscription(DiagnosticArray, "/diagnostics", self._on_diag, QoSProfile(depth=10))

    def _on_diag(self, msg: DiagnosticArray) -> None:
        for s in msg.status:
            if s.name.startswith(NS):
                self.diag = {kv.key: kv.value for kv in s.values}


def spin_for(node: Controller, seconds: float) -> None:
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        rclpy.spin_once(node, timeout_sec=0.01)


def spin_until(node: Controller, done: Callable[[], bool], timeout: float) -> None:
    end = time.monotonic() + timeout
    while not done():
        if time.monotonic() > end:
            raise SystemExit(f"timed out after {timeout} s")
        rclpy.spin_once(node, timeout_sec=0.01)


def set_point(kind: str, i: int, rate: int) -> float:
    """The i-th set-point of ``kind``: a sine, plus i * 1e-12 so that no two are equal."""
    t = i / rate
    if kind == "depth":
        return 0.8e-3 + 0.2e-3 * math.sin(2.0 * math.pi * t) + i * 1e-12
    return 5.0e-3 * math.sin(math.pi * t) + i * 1e-12


def measure(tier: str, rate: int, seconds: float, bag_dir: Path) -> Run:
    bag = bag_dir / f"{tier}_{rate}"
    params = {"model.tier": tier, "record_on_start": "true", "record.path": str(bag)}
    args = [node_executable(), "--ros-args"] + [a for k, v in params.items() for a in ("-p", f"{k}:={v}")]
    proc = subprocess.Popen(args, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    ctl = Controller()
    published: dict[tuple[str, float], int] = {}
    try:
        # the loop runs once diagnostics come (its first at the first step); the publishers match the node
        spin_until(ctl, lambda: bool(ctl.diag) and all(p.get_subscription_count() for p in ctl.pubs.values()), 300)
        for kind in KINDS:  # settle at the sines' start first
            ctl.pubs[kind].publish(Float64(data=set_point(kind, 0, rate)))
        spin_for(ctl, 1.0)
        n = round(seconds * rate)
        start = time.monotonic_ns() + 10_000_000
        period = round(1e9 / rate)
        for i in range(1, n + 1):
            deadline = start + i * period
            while (now := time.monotonic_ns()) < deadline:
                time.sleep(min(deadline - now, 2_000_000) * 1e-9)
            for kind in KINDS:
                value = set_point(kind, i, rate)
                published[(kind, value)] = time.time_ns()
                ctl.pubs[kind].publish(Float64(data=value))
            if i % 50 == 0:
                rclpy.spin_once(ctl, timeout_sec=0.0)  # keep the diagnostics subscription drained
        sent = len(published)
        # the node has taken all that were sent (and the 2 settling ones) once its counter says so
        spin_until(ctl, lambda: int(ctl.diag.get("commands_received", "0")) >= sent + 2, 30)
        d = dict(ctl.diag)
    finally:
        proc.send_signal(signal.SIGINT)
        try:
            proc.wait(timeout=30)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
        ctl.destroy_node()
    total, wait = [], []
    for c in BagReader(bag).commands():
        sent_ns = published.get((c.name, c.value))
        if sent_ns is None:
            continue  # the two settling commands
        applied_ns = c.arrival_wall_ns + round(c.wait_s * 1e9)
        total.append((applied_ns - sent_ns) * 1e-6)
        wait.append(c.wait_s * 1e3)
    wait_ms = np.array(wait)
    return Run(
        tier=tier, rate=rate, published=sent, received=int(d["commands_received"]) - 2,
        applied=int(d["commands_applied"]) - 2, superseded=int(d["commands_superseded"]),
        rejected=int(d["rejected_commands"]), logged=len(total), total_ms=np.array(total), wait_ms=wait_ms,
        within_one_step=float(np.mean(wait_ms <= 1.0)), overruns=d.get("overruns", "?"), steps=d.get("steps", "?"),
    )


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=20.0, help="publishing time per run [s]")
    parser.add_argument("--rates", type=int, nargs="*", default=[200, 1000], help="publishing rates [Hz]")
    parser.add_argument("--tiers", nargs="*", default=["bundle", "surface"])
    parser.add_argument("--out", default=None, help="write the Markdown report here")
    add_domain_argument(parser)
    args = parser.parse_args()
    use_own_domain(args.domain)
    rclpy.init()
    load = os.getloadavg()
    lines = [
        "# Command latency (bench/command_latency.py)",
        "",
        f"Measured {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())} on {platform.machine()}, "
        f"{os.cpu_count()} cores, Python {platform.python_version()}; shared machine, load average "
        f"{load[0]:.1f} at the start (other jobs ran).",
        f"Node: default hemisphere, physics at 1 kHz (one step = 1 ms), recording from its start. Controller: "
        f"this process, depth and velocity set-points on `~/cmd/depth` and `~/cmd/velocity`, each at the "
        f"rate, reliable depth 10, {args.seconds:g} s per run. Latest wins per topic: a set-point that a newer "
        "one of the same topic replaced before a step ran is superseded (counted, not applied).",
        "",
        "| tier | rate per topic | published | received | applied | superseded | rejected "
        "| publish -> applied p50 / p99 / max | of which publish -> arrival p50 / p99 "
        "| arrival -> applied p50 / p99 / max | applied within one step of arrival | node overruns / steps |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    with tempfile.TemporaryDirectory(prefix="command-latency-") as tmp:
        for tier in args.tiers:
            for rate in args.rates:
                r = measure(tier, rate, args.seconds, Path(tmp))
                t, w = r.total_ms, r.wait_ms
                print(f"{tier} {rate} Hz: p50 {np.median(t):.3f} ms p99 {np.percentile(t, 99):.3f} ms", flush=True)
                lines.append(
                    f"| `{tier}` | {rate} Hz | {r.published} | {r.received} | {r.applied} ({r.logged} logged) "
                    f"| {r.superseded} | {r.rejected} "
                    f"| {np.median(t):.3f} / {np.percentile(t, 99):.3f} / {t.max():.2f} ms "
                    f"| {np.median(t - w):.3f} / {np.percentile(t - w, 99):.3f} ms "
                    f"| {np.median(w):.3f} / {np.percentile(w, 99):.3f} / {w.max():.2f} ms "
                    f"| {100 * r.within_one_step:.2f} % | {r.overruns} / {r.steps} |"
                )
    end_load = os.getloadavg()[0]
    lines += [
        "",
        f"Load average {end_load:.1f} at the end. publish -> applied = publish -> arrival (DDS, this process to the "
        "node) + arrival -> applied (waiting in the node's queue for the next step boundary, where the physics thread "
        "takes it: at most one step, 1 ms, while the loop keeps its schedule). A step that starts late (an overrun: "
        "the node's physics thread descheduled or behind) delays the commands that wait for it; the overruns column "
        "says how often that happened in each run. Superseded: set-points that a newer one of the same topic replaced "
        "before a step boundary (two or more arrived within one step), counted and not applied, by design.",
        "",
    ]
    try_shutdown()
    write_report("\n".join(lines), args.out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
