"""The main job (``scripts/run``): the node on its default scene, watched from another process.

Starts ``fingertip_node`` as a separate process, resolved exactly as ``ros2 run fingertip_sim
fingertip_node`` resolves it (``get_package_prefix('fingertip_sim')/lib/fingertip_sim/fingertip_node``),
in CI mode on a scene (default: press, then slide) for the scene's duration; subscribes to its
``~/wrench``, ``~/contact/stick_ratio`` and ``~/contact/phase`` from this process; prints a live trace
and, once the node has exited, a summary: how many wrenches the node published (its bag holds every
output) against how many arrived here, peak normal force, steady friction and CoF during gross slip,
how the stick ratio fell, and the phases seen. The node records the run (``--out``, default
``out/run/<scene>``), and the demo ends by plotting it (``fingertip-sim plot``: force, stick ratio,
phase, stick/slip maps) and saying where. Exits with the node's status.

Usage: ``python -m fingertip_sim.ros.demo [--scenario NAME|PATH] [--duration S] [--tier TIER]
[--trace-period S] [--out DIR] [-- NODE_ROS_ARGS...]``; the arguments after ``--`` go to the node as
``--ros-args`` (e.g. ``-- -p model.mu_kinetic:=0.5``).
"""

from __future__ import annotations

# rclpy's public API is only partly annotated; its untyped calls are fine here.
# mypy: disable-error-code="no-untyped-call"
import argparse
import dataclasses
import os
import shutil
import subprocess
import sys
import time
from collections.abc import Sequence
from pathlib import Path

import rclpy
from ament_index_python.packages import PackageNotFoundError, get_package_prefix
from geometry_msgs.msg import WrenchStamped
from rclpy.node import Node
from rclpy.qos import QoSProfile, qos_profile_sensor_data
from rclpy.utilities import try_shutdown
from std_msgs.msg import Float32, UInt8

from fingertip_sim.model.state import Phase
from fingertip_sim.sim.scene import DEFAULT_SCENE, load_scene

PACKAGE, EXECUTABLE, NODE_NAME = "fingertip_sim", "fingertip_node", "fingertip_node"
# The main job runs the node's default tier, the full model (FEM surface): it holds 1 kHz on this 2-core
# machine (bench/NODE_RATE.md); `--tier bundle` is the lighter per-node tier.
DEMO_TIER = "surface"


def node_executable(name: str = EXECUTABLE) -> str:
    """The package's executable ``name`` (the node's by default) as ``ros2 run`` finds it (ament index prefix +
    lib/PACKAGE/EXE)."""
    if sys.prefix not in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep):
        # the ROS wheels live under the venv prefix, which they do not put on the index themselves
        old = os.environ.get("AMENT_PREFIX_PATH")
        os.environ["AMENT_PREFIX_PATH"] = os.pathsep.join(p for p in (old, sys.prefix) if p)
    try:
        prefix = get_package_prefix(PACKAGE)
    except PackageNotFoundError as e:
        raise SystemExit(
            f"{PACKAGE} is not on the ament index ({e}); build it first: `. scripts/env.sh` runs colcon build"
        ) from e
    exe = os.path.join(prefix, "lib", PACKAGE, name)
    if not os.access(exe, os.X_OK):
        raise SystemExit(f"{exe} is missing or not executable; rebuild with `. scripts/env.sh`")
    return exe


@dataclasses.dataclass
class Sample:
    t: float  # simulated time since the first sample [s]
    fx: float
    fy: float
    fz: float
    stick_ratio: float
    phase: int


class Watcher(Node):
    """Collects the node's outputs; the latest stick ratio and phase are attached to each wrench."""

    def __init__(self, target: str) -> None:
        super().__init__("fingertip_demo")
        self.samples: list[Sample] = []
        self.stick_ratio = 1.0
        self.phase = int(Phase.NO_CONTACT)
        self._t0: int | None = None
        self.create_subscription(WrenchStamped, f"{target}/wrench", self._on_wrench, qos_profile_sensor_data)
        self.create_subscription(Float32, f"{target}/contact/stick_ratio", self._on_ratio, QoSProfile(depth=50))
        self.create_subscription(UInt8, f"{target}/contact/phase", self._on_phase, QoSProfile(depth=50))

    def _on_ratio(self, msg: Float32) -> None:
        self.stick_ratio = float(msg.data)

    def _on_phase(self, msg: UInt8) -> None:
        self.phase = int(msg.data)

    def _on_wrench(self, msg: WrenchStamped) -> None:
        ns = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
        if self._t0 is None:
            self._t0 = ns
        f = msg.wrench.force
        self.samples.append(Sample((ns - self._t0) * 1e-9, f.x, f.y, f.z, self.stick_ratio, self.phase))


def _phase_name(p: int) -> str:
    try:
        return Phase(p).name.lower()
    except ValueError:
        return f"phase {p}"


def print_trace_line(s: Sample) -> None:
    ft = (s.fx**2 + s.fy**2) ** 0.5
    ratio = ft / s.fz if s.fz > 0.05 else float("nan")
    print(
        f"  t = {s.t:6.3f} s   Fz = {s.fz:7.3f} N   Fx = {s.fx:7.3f} N   |Ft|/Fz = {ratio:5.2f}"
        f"   stick ratio = {s.stick_ratio:4.2f}   {_phase_name(s.phase)}",
        flush=True,
    )


def summarise(samples: Sequence[Sample], published: int | None = None) -> list[str]:
    """The summary lines for a run (see module docstring); ``published``: the wrenches in the node's bag."""
    sent = "" if published is None else f"{published} published by the node (its bag holds every one), "
    if not samples:
        return [f"wrench: {sent}none received here"]
    lines = [
        f"wrench: {sent}{len(samples)} received here over {samples[-1].t:.3f} s simulated (best effort: a "
        f"subscriber that falls behind skips some, the bag does not)"
    ]
    lines.append(f"peak normal force: {max(s.fz for s in samples):.3f} N")
    gross = [s for s in samples if s.phase == Phase.GROSS_SLIP]
    window = gross[len(gross) // 2 :]  # the settled half of gross slip
    if window:
        ft = sum((s.fx**2 + s.fy**2) ** 0.5 for s in window) / len(window)
        fn = sum(s.fz for s in window) / len(window)
        lines.append(f"steady friction (gross slip): {ft:.3f} N at Fz = {fn:.3f} N -> CoF = {ft / fn:.3f}")
    else:
        lines.append("steady friction: no gross slip seen")
    contact = [s for s in samples if s.phase != Phase.NO_CONTACT]
    if contact:
        top = max(contact, key=lambda s: s.stick_ratio)
        after = [s for s in contact if s.t >= top.t]
        low = min(after, key=lambda s: s.stick_ratio)
        lines.append(
            f"stick ratio fell from {top.stick_ratio:.2f} (t = {top.t:.3f} s) to {low.stick_ratio:.2f} "
            f"(t = {low.t:.3f} s)"
        )
    seen: list[str] = []
    for s in samples:
        name = _phase_name(s.phase)
        if not seen or seen[-1] != name:
            seen.append(name)
    lines.append("phases seen: " + " -> ".join(seen))
    return lines


def main(argv: Sequence[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    node_args: list[str] = []
    if "--" in argv:
        i = argv.index("--")
        argv, node_args = argv[:i], argv[i + 1 :]
    parser = argparse.ArgumentParser(prog="python -m fingertip_sim.ros.demo", description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default=DEFAULT_SCENE, help="scene name in config/scenarios/ or a path")
    parser.add_argument("--duration", type=float, default=None, help="simulated seconds (default: the scene's)")
    parser.add_argument(
        "--tier", default=DEMO_TIER,
        help=f"model.tier for the node (default {DEMO_TIER}, the node's own default)",
    )
    parser.add_argument("--trace-period", type=float, default=0.1, help="simulated seconds between trace lines")
    parser.add_argument("--out", type=Path, default=None,
                        help="directory for the run's bag and plots (default out/run/<scene>; replaced)")
    args = parser.parse_args(argv)
    scene = load_scene(args.scenario)
    duration = args.duration if args.duration is not None else scene.duration
    out = args.out if args.out is not None else Path("out") / "run" / scene.name
    bag = out / scene.name  # the bag directory: its name titles the plots
    if bag.exists():
        shutil.rmtree(bag)  # the previous run of this scene; a bag directory must not exist yet
    out.mkdir(parents=True, exist_ok=True)

    exe = node_executable()
    cmd = [
        exe, "--ros-args", "-p", f"scenario:={args.scenario}", "-p", f"duration:={float(duration)}",
        "-p", "start_wait:=10.0", "-p", f"model.tier:={args.tier}",
        "-p", "record_on_start:=true", "-p", f"record.path:={bag.resolve()}", *node_args,
    ]
    print(f"scene {scene.name!r}: {scene.description} ({duration:g} s simulated)")
    print("starting: " + " ".join(cmd), flush=True)
    rclpy.init()
    watcher = Watcher(f"/{NODE_NAME}")
    started = time.monotonic()
    proc = subprocess.Popen(cmd)
    printed = 0
    next_trace = 0.0
    try:
        while proc.poll() is None:
            rclpy.spin_once(watcher, timeout_sec=0.05)
            while printed < len(watcher.samples):
                s = watcher.samples[printed]
                printed += 1
                if s.t + 1e-9 >= next_trace:
                    print_trace_line(s)
                    next_trace += args.trace_period
        # what was still in flight when the node exited
        end = time.monotonic() + 0.3
        while time.monotonic() < end:
            rclpy.spin_once(watcher, timeout_sec=0.05)
    except KeyboardInterrupt:
        proc.terminate()
        proc.wait(timeout=10)
    finally:
        watcher.destroy_node()
        try_shutdown()
    code = proc.returncode
    published, plots = _plot(bag, out)
    print(f"\nsummary ({time.monotonic() - started:.1f} s wall, node exit status {code}):")
    for line in summarise(watcher.samples, published):
        print("  " + line)
    for path in plots:
        print(f"  plot: {path}")
    return int(code or 0)


def _plot(bag: Path, out: Path) -> tuple[int | None, list[Path]]:
    """The wrenches the node recorded and the plots of its bag (none if it wrote no bag)."""
    from fingertip_sim.recording import BagError, BagReader
    from fingertip_sim.studies.session_plots import plot_session

    try:
        reader = BagReader(bag)
        wrenches = sum(1 for _ in reader.messages([f"/{NODE_NAME}/wrench"]))
        return wrenches, plot_session(bag, out)
    except BagError as err:
        print(f"no plot: {err}", file=sys.stderr)
        return None, []


if __name__ == "__main__":
    sys.exit(main())
