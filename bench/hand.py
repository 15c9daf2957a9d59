"""Benchmark: a hand of fingertips on one machine, each in its own namespace: a process each, or one process.

Not a unit test; run it by hand and commit its output (``bench/HAND.md``)::

    . scripts/env.sh && python bench/hand.py --seconds 60 --out bench/HAND.md

For each tier (bundle, then the default surface) and layout it starts ``--fingers`` (5) fingertips at 1 kHz
physics and wrench rate, namespaced ``/hand/f0`` .. ``/hand/f4``: ``processes``, one ``fingertip_node`` each
(``-r __ns:=...``, the way ``launch/hand.launch.xml`` separates them), or ``one process``, a ``fingertip_hand``
hosting them all (fingertip_sim/ros/hand.py), and the same with its thread under SCHED_FIFO
(``thread_priority``); it presses each to 1 mm and slides it back and forth at 5 mm/s.
One subscriber process (this one, single-threaded rclpy) takes every ``~/wrench``; each message's
middleware receive time (``MessageInfo['received_timestamp']``, not this executor's wake-up) gives the
intervals. Per finger over the window: wrenches received vs due (from the first and last stamp seen), the
p99 and max receive interval, and the node's own overruns and step time from ``/diagnostics``.
"""

# rclpy's public API is only partly annotated.
# mypy: disable-error-code="no-untyped-call"
from __future__ import annotations

import argparse
import os
import platform
import sys
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import WrenchStamped
from node_rate import (  # bench/: the same node start-up and motion as the rate benchmark
    HEMISPHERE,
    add_domain_argument,
    slide_back_and_forth,
    spin_for,
    start_node,
    stop_node,
    tree_env,
    use_own_domain,
    write_report,
)
from rclpy.node import Node
from rclpy.qos import QoSProfile, qos_profile_sensor_data
from std_msgs.msg import Float64

from fingertip_sim.ros.demo import node_executable

RATE = 1000
PERIOD_NS = 1_000_000_000 // RATE


@dataclass
class Finger:
    ns: str  # the process's namespace

    @property
    def node(self) -> str:
        """The node's fully qualified name: its topics are ``<node>/wrench``, ``<node>/cmd/*``."""
        return f"{self.ns}/fingertip_node"
    receive_ns: list[int] = field(default_factory=list)
    stamps: list[int] = field(default_factory=list)
    diag: dict[str, str] = field(default_factory=dict)
    first_seen: bool = False


class Hand(Node):
    """Subscribes to every finger's wrench and diagnostics, publishes their depth and velocity commands."""

    def __init__(self, fingers: list[Finger]) -> None:
        super().__init__("hand_bench")
        self.fingers = fingers
        self.recording = False
        qos = QoSProfile(depth=2000, reliability=qos_profile_sensor_data.reliability)
        self.cmd: dict[str, dict[str, Any]] = {}
        for f in fingers:
            self.create_subscription(WrenchStamped, f"{f.node}/wrench", self._on_wrench(f), qos)
            self.cmd[f.ns] = {k: self.create_publisher(Float64, f"{f.node}/cmd/{k}", QoSProfile(depth=10))
                              for k in ("depth", "velocity")}
        self.create_subscription(DiagnosticArray, "/diagnostics", self._on_diag, QoSProfile(depth=50))

    def _on_wrench(self, finger: Finger) -> Any:
        def on(msg: WrenchStamped, info: Any) -> None:
            finger.first_seen = True
            if self.recording:
                finger.receive_ns.append(int(info["received_timestamp"]))
                finger.stamps.append(msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec)
        return on

    def _on_diag(self, msg: DiagnosticArray) -> None:
        for s in msg.status:
            for f in self.fingers:
                if s.name.startswith(f.node):
                    f.diag = {kv.key: kv.value for kv in s.values}

    def command(self, kind: str, value: float) -> None:
        for pubs in self.cmd.values():
            pubs[kind].publish(Float64(data=value))


PRIORITY = 50  # thread_priority of the third layout
LAYOUTS = ("processes", "one process", f"one process, thread_priority {PRIORITY}")


def measure(tier: str, n: int, seconds: float, layout: str, env: dict[str, str]) -> list[dict[str, Any]]:
    """``layout``: one ``fingertip_node`` process per finger, or all fingers in one ``fingertip_hand``; ``env`` runs
    this checkout's package or an older one (``tree_env``)."""
    fingers = [Finger(f"/hand/f{i}") for i in range(n)]
    hand = Hand(fingers)
    procs = []
    params = {"model.tier": tier, "rate": RATE, "wrench_rate": RATE, "start_wait": 30.0}
    if layout.endswith(f"thread_priority {PRIORITY}"):
        params["thread_priority"] = PRIORITY
    try:
        if layout.startswith("one process"):
            command = [node_executable("fingertip_hand"), *(f.ns for f in fingers)]
            procs.append(start_node(params, env, command=command))
        for f in fingers if layout == "processes" else []:
            procs.append(start_node(params, env, ros_args=["-r", f"__ns:={f.ns}"]))
        end = time.monotonic() + 300.0
        while not all(f.first_seen for f in fingers):
            rclpy.spin_once(hand, timeout_sec=0.01)
            if any(p.poll() is not None for p in procs) or time.monotonic() > end:
                raise SystemExit("a fingertip node exited or never published")
        while any(p.get_subscription_count() == 0 for pubs in hand.cmd.values() for p in pubs.values()):
            rclpy.spin_once(hand, timeout_sec=0.01)
        hand.command("depth", 1.0e-3)
        spin_for(hand, 1.0)
        hand.command("velocity", HEMISPHERE.speed)
        spin_for(hand, 1.0)
        hand.recording = True
        slide_back_and_forth(hand, lambda v: hand.command("velocity", v), HEMISPHERE.speed, HEMISPHERE.stroke, seconds)
        hand.recording = False
        spin_for(hand, 1.5)  # the diagnostics of the window's end
    finally:
        for p in procs:
            stop_node(p)
        hand.destroy_node()
    rows = []
    for f in fingers:
        rx = np.array(f.receive_ns, dtype=np.int64)
        stamps = np.array(f.stamps, dtype=np.int64)
        gaps_ms = np.diff(np.sort(rx)) * 1e-6
        due = int((stamps.max() - stamps.min()) // PERIOD_NS) + 1
        rows.append({
            "ns": f.ns, "received": len(rx), "due": due, "share": len(np.unique(stamps)) / due,
            "p50": float(np.percentile(gaps_ms, 50)), "p99": float(np.percentile(gaps_ms, 99)),
            "max": float(gaps_ms.max()), "overruns": f.diag.get("overruns", "?"), "steps": f.diag.get("steps", "?"),
            "step_us": f.diag.get("step_time_mean_us", "?"), "rtf": f.diag.get("achieved_rtf", "?"),
            "priority": f.diag.get("thread_priority", "?"), "gc": f.diag.get("gc_collections", "?"),
            "gc_ms": f.diag.get("gc_pause_total_ms", "?"),
        })
    return rows


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=60.0, help="measurement window per tier [s]")
    parser.add_argument("--fingers", type=int, default=5)
    parser.add_argument("--tiers", nargs="*", default=["bundle", "surface"])
    parser.add_argument("--layouts", nargs="*", default=list(LAYOUTS), choices=LAYOUTS)
    parser.add_argument("--out", default=None, help="write the Markdown report here")
    parser.add_argument("--before-tree", default=None,
                        help="also measure an older package exported in this directory, each layout's before right "
                             "before its after (git archive REV fingertip_sim | tar -x -C DIR)")
    parser.add_argument("--before-label", default="?", help="what --before-tree holds (a commit)")
    parser.add_argument("--before-tiers", nargs="*", default=None,
                        help="the tiers whose before --before-tree measures (default: every tier)")
    add_domain_argument(parser)
    args = parser.parse_args()
    use_own_domain(args.domain)
    codes = [("this tree", dict(os.environ))]
    if args.before_tree:
        codes.insert(0, (f"before ({args.before_label})", tree_env(args.before_tree)))
    rclpy.init()
    load = os.getloadavg()
    lines = [
        "# A hand of fingertips (bench/hand.py)",
        "",
        f"Measured {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())} on {platform.machine()}, "
        f"{os.cpu_count()} cores, Python {platform.python_version()}; load average before the run "
        f"{load[0]:.2f} / {load[1]:.2f} / {load[2]:.2f} (1 / 5 / 15 min). {args.fingers} fingertips, either "
        "`fingertip_node` processes (`processes`) or one `fingertip_hand` process stepping every finger on one "
        "thread (`one process`; with `thread_priority` that thread under SCHED_FIFO), default hemisphere, "
        f"{RATE} Hz physics and wrench, each in its own namespace, "
        "pressed 1 mm and "
        "slid back and forth at 5 mm/s; one subscriber process (this benchmark) takes every wrench, intervals from "
        "the middleware's receive times. Goal (issue 18): each finger >= 99.9 % of its wrenches, p99 interval "
        "within 0.5 ms of the 1 ms period.",
        "",
        "| tier | layout | code | finger | received | due (from stamps) | delivered | p50 interval | p99 interval "
        "| max interval | node overruns / steps | node step mean | node RTF | thread priority in effect "
        "| GC collections g0/g1/g2 (all pauses) |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for tier in args.tiers:
        for layout in args.layouts:
            for code, env in codes:
                if code != codes[-1][0] and args.before_tiers is not None and tier not in args.before_tiers:
                    continue  # a before only for the tiers asked for
                for r in measure(tier, args.fingers, args.seconds, layout, env):
                    print(tier, layout, code, r, flush=True)
                    lines.append(
                        f"| `{tier}` | {layout} | {code} | `{r['ns']}` | {r['received']} | {r['due']} "
                        f"| {100 * r['share']:.2f} % "
                        f"| {r['p50']:.3f} ms | {r['p99']:.3f} ms | {r['max']:.2f} ms | {r['overruns']} / {r['steps']} "
                        f"| {r['step_us']} us | {r['rtf']} | {r['priority']} | {r['gc']} ({r['gc_ms']} ms) |"
                    )
    rclpy.try_shutdown()
    if args.before_tree:
        lines += ["", f"before ({args.before_label}): that commit's package exported beside (`--before-tree`), "
                  "each layout's before measured right before its after in this run: the same machine state."]
    write_report("\n".join(lines) + "\n", args.out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
