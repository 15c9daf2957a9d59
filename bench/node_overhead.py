"""Benchmark: the node's per-step time by phase, the model step beside everything else, per tier, in one run each.

Not a unit test; run it by hand and commit its output (``bench/NODE_OVERHEAD.md``)::

    . scripts/env.sh && python bench/node_overhead.py --json bench/node_overhead.json --out bench/NODE_OVERHEAD.md

For each tier it starts ``fingertip_node`` (default hemisphere, 1 kHz physics and outputs, resolved as ``ros2 run``
resolves it) and drives it as bench/node_rate.py does: pressed 1 mm, slid back and forth at 5 mm/s, ``~/wrench``
and ``~/contact/nodes`` (100 Hz) subscribed from this process, no recording. The figures are the node's own: its
physics thread marks every phase boundary with ``time.perf_counter_ns`` (fingertip_sim/ros/step_profile.py) and
reports each phase's mean and median per diagnostics window (1 s) in ``/diagnostics`` (``profile_*`` keys).
Over the measurement window this reports the mean (over every step) and the median of the windows' medians.

``--before OLD.json`` puts an earlier run's figures (``--json`` of that run) beside this one's. ``--before-tree DIR``
measures an older version in the same run instead, each tier's before and after back to back (the machine is
shared: its load changes within minutes); DIR holds that version's package, e.g.
``git archive REV fingertip_sim | tar -x -C DIR``, which the node then imports first (its kernels cached in
DIR/.numba, compiled at the start if need be)::

    python bench/node_overhead.py --before-tree /tmp/before --before-label REV --out bench/NODE_OVERHEAD.md
"""

# rclpy's public API is only partly annotated.
# mypy: disable-error-code="no-untyped-call"
from __future__ import annotations

import argparse
import json
import os
import platform
import signal
import statistics
import subprocess
import sys
import time
import timeit
from array import array
from pathlib import Path
from typing import Any

import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from std_msgs.msg import Float64

sys.path.insert(0, str(Path(__file__).resolve().parent))
from node_rate import (  # the node-rate bench's own probe
    HEMISPHERE,
    NS,
    Probe,
    slide_back_and_forth,
    spin_for,
    start_node,
    stop_node,
    tree_env,
    wait_until_driven,
)

from fingertip_sim.ros.step_profile import PHASES, WIDTH, StepProfile

ROOT = Path(__file__).resolve().parents[1]
# reported in this order; "overhead" = total - model
ORDER = ("commands", "stage", "model", "health", "loadcell", "bookkeeping", "clock", "fill", "cloud", "publish",
         "tf", "diagnostics", "total", "overhead")
LABEL = {
    "commands": "command take (6 topics) and apply",
    "stage": "stage step",
    "model": "**model step**",
    "health": "finite check of the state",
    "loadcell": "loadcell sample",
    "bookkeeping": "bookkeeping (fault checks, step time)",
    "clock": "/clock (off at 1:1)",
    "fill": "message fill (wrench, ratio, phase)",
    "publish": "publish: the step's messages in one burst (wrench, ratio, phase; nodes at 100 Hz)",
    "tf": "/tf and ~/joint_states (100 Hz) and their checks",
    "cloud": "~/contact/nodes (100 Hz): its check and fill",
    "diagnostics": "/diagnostics (1 Hz) and its check",
    "total": "**step, all phases**",
    "overhead": "**outside the model step**",
}
assert set(ORDER) == {*PHASES, "overhead"}


def thread_cpu_ticks(pid: int) -> dict[int, int]:
    """utime + stime [clock ticks] of every thread of ``pid`` (Linux /proc)."""
    out = {}
    for task in Path(f"/proc/{pid}/task").iterdir():
        try:
            fields = (task / "stat").read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        out[int(task.name)] = int(fields[11]) + int(fields[12])  # fields 14 and 15 of stat(5)
    return out


class ProfileProbe(Probe):
    """node_rate's probe, also keeping every diagnostics status of the node while recording."""

    def __init__(self) -> None:
        super().__init__(("depth", "velocity"))
        self.windows: list[dict[str, str]] = []

    def _on_diag(self, msg: DiagnosticArray) -> None:
        super()._on_diag(msg)
        if self.recording:
            self.windows.extend({kv.key: kv.value for kv in s.values} for s in msg.status if s.name.startswith(NS))


def measure(tier: str, seconds: float, rate: int, env: dict[str, str] | None = None) -> dict[str, Any]:
    load = os.getloadavg()[0]
    probe = ProfileProbe()
    params: dict[str, object] = {"rate": rate, "wrench_rate": rate, "cloud_rate": 100, "start_wait": 10.0,
                                 "model.tier": tier}
    proc = start_node(params, env or dict(os.environ))
    try:
        wait_until_driven(probe, proc)
        kind, value = HEMISPHERE.press
        probe.cmd[kind].publish(Float64(data=value))
        spin_for(probe, 1.0)
        probe.cmd["velocity"].publish(Float64(data=HEMISPHERE.speed))
        spin_for(probe, 1.0)  # warm-up: first slip
        probe.recording = True
        probe.clouds = 0
        cpu0, wall0 = thread_cpu_ticks(proc.pid), time.monotonic()
        slide_back_and_forth(probe, lambda v: probe.cmd["velocity"].publish(Float64(data=v)), HEMISPHERE.speed,
                             HEMISPHERE.stroke, seconds)
        probe.recording = False
        cpu1, wall1 = thread_cpu_ticks(proc.pid), time.monotonic()
    finally:
        stop_node(proc)
        probe.destroy_node()
    windows = probe.windows[1:]  # the first one began before the measurement
    if not windows:
        raise SystemExit(f"{tier}: no diagnostics window within the measurement")
    steps = [int(w["profile_steps"]) for w in windows]
    phases = {}
    for name in ORDER:
        means = [float(w[f"profile_{name}_mean_us"]) for w in windows]
        medians = [float(w[f"profile_{name}_median_us"]) for w in windows]
        phases[name] = {
            "mean_us": sum(m * n for m, n in zip(means, steps, strict=True)) / sum(steps),
            "median_us": statistics.median(medians),
        }
    last = windows[-1]
    # the physics thread: the node's busiest thread over the window (CPU time, whatever the descheduling)
    busiest = max(cpu1, key=lambda t: cpu1[t] - cpu0.get(t, 0))
    tick_s = 1.0 / os.sysconf("SC_CLK_TCK")
    cpu_us = (cpu1[busiest] - cpu0.get(busiest, 0)) * tick_s / ((wall1 - wall0) * rate) * 1e6
    process_us = (sum(cpu1.values()) - sum(cpu0.get(t, 0) for t in cpu1)) * tick_s / ((wall1 - wall0) * rate) * 1e6
    return {
        "tier": tier, "rate": rate, "windows": len(windows), "steps": sum(steps), "phases": phases,
        "n_contact": last.get("n_contact", "?"), "overruns": last.get("overruns", "?"),
        "node_steps": last.get("steps", "?"), "clouds": probe.clouds, "thread_cpu_us": cpu_us,
        "process_cpu_us": process_us, "load": load,
    }


def mark_cost_ns() -> tuple[float, float]:
    """What the profile costs a step in this interpreter: (one mark, end_step) [ns]."""
    marks, pipe = array("q", bytes(8 * WIDTH)), array("q", bytes(24))
    profile = StepProfile()
    clock_ns = time.perf_counter_ns
    n = 200_000
    one = min(timeit.repeat("marks[3] = clock_ns()", globals=locals(), number=n, repeat=5)) / n * 1e9
    empty = min(timeit.repeat("pass", number=n, repeat=5)) / n * 1e9
    end = min(timeit.repeat("profile.end_step(pipe)", globals=locals(), number=n, repeat=5)) / n * 1e9
    return one - empty, end - empty


def floors() -> list[tuple[str, float]]:
    """Hot costs [us] of the calls a step is made of, in this process (timeit, the minimum of 7 repeats)."""
    import numpy as np
    from geometry_msgs.msg import WrenchStamped
    from rclpy.qos import QoSProfile, qos_profile_sensor_data

    from fingertip_sim.ros.wire import WrenchStampedWire
    from fingertip_sim.sim.loadcell import Loadcell
    from fingertip_sim.sim.stage import Stage, StageConfig

    node = rclpy.create_node("fingertip_bench_floor")
    try:
        pub = node.create_publisher(WrenchStamped, "~/wrench", qos_profile_sensor_data)
        sub = node.create_subscription(Float64, "~/idle", lambda _m: None, QoSProfile(depth=10))
        msg, wire = WrenchStamped(), WrenchStampedWire("fingertip_loadcell")
        data = wire.pack(1, 2, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6)
        handle = sub.handle
        cell, force, moment = Loadcell(), np.array([-0.8, 0.1, 1.0]), np.array([0.001, -0.002, 0.0])
        stage = Stage(StageConfig(), max_depth=2e-3, max_orientation=1.0)

        def take_in_use() -> None:
            with handle:
                handle.take_message(Float64, False)

        calls: list[tuple[str, Any]] = [
            ("`Publisher.publish(WrenchStamped)`, no subscriber", lambda: pub.publish(msg)),
            ("`Publisher.publish(bytes)` of the same, no subscriber", lambda: pub.publish(data)),
            ("`WrenchStampedWire.pack` (the bytes)", lambda: wire.pack(1, 2, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6)),
            ("`Publisher.get_subscription_count`", pub.get_subscription_count),
            ("a take from an empty command topic (`handle.take_message`, as the node takes)",
             lambda: handle.take_message(Float64, False)),
            ("the same inside `with handle:` (the handle's use count; the node takes without it)", take_in_use),
            ("`Loadcell.sample`", lambda: cell.sample(force, moment, 1e-3)),
            ("`Stage.step` (sim/stage.py)", lambda: stage.step(1e-3, 0.0)),
            ("`time.perf_counter_ns()` (a profile mark's clock)", time.perf_counter_ns),
        ]
        n = 5000
        return [(label, min(timeit.repeat(fn, number=n, repeat=7)) / n * 1e6) for label, fn in calls]
    finally:
        node.destroy_node()


REMOTE_SUBSCRIBER = """
import sys, rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.qos import QoSProfile, qos_profile_sensor_data
from geometry_msgs.msg import WrenchStamped
rclpy.init()
node = rclpy.create_node("fingertip_bench_remote")
qos = QoSProfile(depth=1000, reliability=qos_profile_sensor_data.reliability)
for i in range(int(sys.argv[1])):
    node.create_subscription(WrenchStamped, f"/fingertip_bench_floor/remote{i}", lambda _m: None, qos)
try:
    rclpy.spin(node)
except (KeyboardInterrupt, ExternalShutdownException):
    pass
"""


def remote_floors(topics: int = 5, blocks: int = 8, per_block: int = 250) -> list[tuple[str, float]]:
    """What a publish costs with its subscriber in another process (median [us] over ``blocks`` interleaved blocks
    of each case): the middleware's send and the wake-up of the receiving process's thread, which is what makes a
    publish after a pause dearer than one right behind another."""
    from geometry_msgs.msg import WrenchStamped
    from rclpy.qos import qos_profile_sensor_data

    from fingertip_sim.ros.wire import WrenchStampedWire

    node = rclpy.create_node("fingertip_bench_floor")
    sub = subprocess.Popen([sys.executable, "-c", REMOTE_SUBSCRIBER, str(topics)])
    try:
        pubs = [node.create_publisher(WrenchStamped, f"~/remote{i}", qos_profile_sensor_data) for i in range(topics)]
        end = time.monotonic() + 30.0
        while any(p.get_subscription_count() == 0 for p in pubs):
            if time.monotonic() > end or sub.poll() is not None:
                raise SystemExit("the remote subscriber never matched")
            time.sleep(0.05)
        time.sleep(1.0)
        data = WrenchStampedWire("fingertip_loadcell").pack(1, 2, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6)
        clock, pub = time.perf_counter_ns, pubs[0]

        def spin_until(t_ns: int) -> None:
            while clock() < t_ns:
                pass

        def after_sleep(pause_s: float) -> float:
            time.sleep(pause_s)
            start = clock()
            pub.publish(data)
            return clock() - start

        def back_to_back() -> float:
            start = clock()
            pub.publish(data)
            return clock() - start

        def second_of_two() -> float:
            time.sleep(1e-3)
            pub.publish(data)
            start = clock()
            pubs[1].publish(data)
            return clock() - start

        def spread() -> float:  # one topic every 100 us of other work
            time.sleep(1e-3)
            spent = 0
            for p in pubs:
                spin_until(clock() + 100_000)
                start = clock()
                p.publish(data)
                spent += clock() - start
            return spent

        def burst() -> float:
            time.sleep(1e-3)
            start = clock()
            for p in pubs:
                p.publish(data)
            spent = clock() - start
            spin_until(clock() + 100_000 * topics)
            return spent

        cases: list[tuple[str, Any]] = [
            ("`publish(bytes)`, back to back in a loop", back_to_back),
            ("the same, each after a 1 ms sleep (a 1 kHz node's wrench)", lambda: after_sleep(1e-3)),
            ("the same, each after a 10 ms sleep (a 100 Hz topic on its own)", lambda: after_sleep(1e-2)),
            ("a second topic's publish right behind the first, every 1 ms", second_of_two),
            (f"{topics} topics every 1 ms, 100 us of work before each (sum of the {topics})", spread),
            (f"{topics} topics every 1 ms in one burst (sum of the {topics})", burst),
        ]
        samples: dict[str, list[float]] = {label: [] for label, _ in cases}
        for _ in range(blocks):
            for label, fn in cases:
                n = per_block if "10 ms" not in label else per_block // 5
                samples[label] += [fn() for _ in range(n)]
        return [(label, statistics.median(v) * 1e-3) for label, v in samples.items()]
    finally:
        sub.send_signal(signal.SIGINT)
        sub.wait(timeout=10)
        node.destroy_node()


def git_commit() -> str:
    try:
        return subprocess.run(["git", "-C", str(ROOT), "rev-parse", "--short", "HEAD"], capture_output=True,
                              text=True, check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "?"


def cell(run: dict[str, Any] | None, name: str) -> str:
    if run is None:
        return "-"
    p = run["phases"][name]
    return f"{p['mean_us']:.1f} / {p['median_us']:.1f}"


def report(runs: list[dict[str, Any]], before: list[dict[str, Any]] | None, meta: dict[str, Any]) -> str:
    tiers = [r["tier"] for r in runs]
    old = {r["tier"]: r for r in before or []}
    lines = [
        "# Node overhead: the step by phase, per tier (bench/node_overhead.py)",
        "",
        f"Measured {meta['when']} on {platform.machine()}, {os.cpu_count()} cores, Python "
        f"{platform.python_version()}, commit {meta['commit']}; shared machine, load average {meta['load_start']} "
        f"at the start and {meta['load_end']} at the end (other jobs ran). Node: default hemisphere (949 contact "
        f"nodes), {runs[0]['rate']} Hz physics and outputs, pressed 1 mm and slid back and forth at 5 mm/s; "
        "`~/wrench` and `~/contact/nodes` (100 Hz) subscribed from the benchmark's process, no recording; "
        f"{meta['seconds']:g} s measured per tier. Figures are the node's own (`profile_*` keys of `/diagnostics`, "
        "fingertip_sim/ros/step_profile.py): per step, mean over every step / median of the 1 s windows' medians, "
        "in us. The pacer's sleep is not in any phase.",
        "",
    ]
    head = "| phase | " + " | ".join(
        (f"`{t}` before | `{t}` after" if before else f"`{t}`") for t in tiers) + " |"
    lines += [head, "|---|" + "---|" * (len(tiers) * (2 if before else 1))]
    for name in ORDER:
        cells = []
        for r in runs:
            if before:
                cells.append(cell(old.get(r["tier"]), name))
            cells.append(cell(r, name))
        lines.append(f"| {LABEL[name]} | " + " | ".join(cells) + " |")
    lines += [
        "",
        "| run | " + " | ".join(f"`{r['tier']}`" for r in runs) + " |",
        "|---|" + "---|" * len(runs),
        "| load average (1 min) at the run's start | " + " | ".join(
            f"{r.get('load', 0):.1f}" + (f" (before {old[r['tier']]['load']:.1f})"
                                        if r["tier"] in old and "load" in old[r["tier"]] else "") for r in runs) + " |",
        "| steps measured (windows) | " + " | ".join(f"{r['steps']} ({r['windows']})" for r in runs) + " |",
        "| node overruns / steps at the end | " + " | ".join(f"{r['overruns']} / {r['node_steps']}" for r in runs)
        + " |",
        "| physics thread CPU time per step (/proc, whole window) | " + " | ".join(
            f"{r['thread_cpu_us']:.1f} us" + (f" (before {old[r['tier']]['thread_cpu_us']:.1f})"
                                              if r["tier"] in old and "thread_cpu_us" in old[r["tier"]] else "")
            for r in runs) + " |",
        "| node process CPU time per step, all threads | " + " | ".join(
            f"{r['process_cpu_us']:.1f} us" + (f" (before {old[r['tier']]['process_cpu_us']:.1f})"
                                               if r["tier"] in old and "process_cpu_us" in old[r["tier"]] else "")
            for r in runs) + " |",
        "| clouds received | " + " | ".join(str(r["clouds"]) for r in runs) + " |",
        "| outside the model, share of the step (mean) | " + " | ".join(
            f"{100 * r['phases']['overhead']['mean_us'] / r['phases']['total']['mean_us']:.0f} %" for r in runs)
        + " |",
        "",
        f"The profile itself: one mark {meta['mark_ns']:.0f} ns, filing a step's row {meta['end_step_ns']:.0f} ns "
        f"(this interpreter, timeit); 14 marks a step, so ~{(14 * meta['mark_ns'] + meta['end_step_ns']) * 1e-3:.1f} "
        "us of every step's figures above are the measurement.",
        "",
    ]
    lines += [
        "## Hot floors: the calls a step is made of, in the benchmark's process",
        "",
        "timeit, minimum of 7 repeats (hot caches, nothing else between calls); in the node each runs once per "
        "millisecond among other processes, with cold caches, and costs 2-3x these. What the node cannot go below "
        "in Python: a publish is the middleware's send (with a subscriber in another process, the wake-up of its "
        "receiving thread: next section) plus rclpy's conversion of a message object, which the node avoids by "
        "publishing bytes; a take is one "
        "`take_message` per command topic with a publisher; the stage step is sim/stage.py's Python.",
        "",
        "| call | hot cost |",
        "|---|---|",
        *[f"| {label} | {us:.2f} us |" for label, us in meta["floors"]],
        "",
    ]
    if meta.get("remote_floors"):
        lines += [
            "## The send to a subscriber in another process",
            "",
            "The same `~/wrench` bytes, best effort, to a subscriber process (rclpy, spinning) on this machine: "
            "the median of 8 interleaved blocks per case. A publish after a pause wakes the receiving process's "
            "middleware thread (on this 2-core VM a cross-CPU wake-up), and that wake-up, not the copy, is most of "
            "its cost; a publish right behind another finds that thread awake. So the node builds a step's messages "
            "first and sends them in one burst (the `publish` phase above), and one wake-up per step and subscriber "
            "process is the floor of the node's publish phase.",
            "",
            "| case | median |",
            "|---|---|",
            *[f"| {label} | {us:.1f} us |" for label, us in meta["remote_floors"]],
            "",
        ]
    if before:
        b = before[0].get("meta", {})
        if b.get("interleaved"):
            lines += [f"Before: commit {b.get('commit', '?')} (its package exported beside, `--before-tree`), measured "
                      "in this same run, each tier's before right before its after: same scene, same machine state.",
                      ""]
        else:
            lines += [f"Before: commit {b.get('commit', '?')}, measured {b.get('when', '?')}, load average "
                      f"{b.get('load_start', '?')} at the start and {b.get('load_end', '?')} at the end.", ""]
    return "\n".join(lines)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=30.0, help="measurement window per tier [s]")
    parser.add_argument("--rate", type=int, default=1000)
    parser.add_argument("--tiers", nargs="*", default=["lumped", "bundle", "surface"])
    parser.add_argument("--out", default=None, help="write the Markdown report here")
    parser.add_argument("--json", default=None, help="write the figures here (for a later --before)")
    parser.add_argument("--before", default=None, help="an earlier --json: its figures beside this run's")
    parser.add_argument("--before-tree", default=None,
                        help="a directory with an older fingertip_sim package: measured before each tier's run")
    parser.add_argument("--before-label", default="?", help="what --before-tree holds (a commit)")
    parser.add_argument("--domain", type=int, default=64, help="ROS_DOMAIN_ID")
    args = parser.parse_args()
    os.environ["ROS_DOMAIN_ID"] = str(args.domain)
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    before = json.loads(Path(args.before).read_text()) if args.before else None
    mark_ns, end_step_ns = mark_cost_ns()
    meta: dict[str, Any] = {
        "when": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()), "commit": git_commit(),
        "load_start": f"{os.getloadavg()[0]:.1f}", "seconds": args.seconds, "mark_ns": mark_ns,
        "end_step_ns": end_step_ns,
    }
    old_env = None
    if args.before_tree:
        old_env = tree_env(args.before_tree)
        before = []
    rclpy.init()
    meta["floors"] = floors()
    meta["remote_floors"] = remote_floors()
    runs = []
    for tier in args.tiers:
        if old_env is not None and before is not None:
            b = measure(tier, args.seconds, args.rate, old_env)
            print(json.dumps(b), flush=True)
            before.append({**b, "meta": {"commit": args.before_label, "interleaved": True}})
        r = measure(tier, args.seconds, args.rate)
        print(json.dumps(r), flush=True)
        runs.append(r)
    rclpy.try_shutdown()
    meta["load_end"] = f"{os.getloadavg()[0]:.1f}"
    text = report(runs, before, meta)
    print(text)
    if args.out:
        Path(args.out).write_text(text)
    if args.json:
        Path(args.json).write_text(json.dumps([{**r, "meta": meta} for r in runs], indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
