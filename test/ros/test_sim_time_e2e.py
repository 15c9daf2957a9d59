"""Simulated time end to end (issue 17): ``real_time_factor``, ``/clock``, CI mode as fast as the model allows.

Each node runs as its own process (conftest). Only counts, equality, ordering and exit statuses are asserted,
never a wall time or a rate: how fast a factor-0 run goes is bench/SIM_TIME.md.
"""

# rclpy's public API is only partly annotated.
# mypy: disable-error-code="no-untyped-call"
from __future__ import annotations

import itertools
import math
import signal
import subprocess
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from geometry_msgs.msg import WrenchStamped
from mcap.reader import make_reader
from rclpy.qos import qos_profile_sensor_data
from rosgraph_msgs.msg import Clock
from std_msgs.msg import Float64
from std_srvs.srv import Trigger

from fingertip_sim.commands.resimulate import resimulate
from fingertip_sim.recording import BagReader
from fingertip_sim.ros.demo import node_executable

pytestmark = pytest.mark.ros
Ros = Any  # conftest.Ros
E2E_TIER = "bundle"  # as conftest.E2E_TIER
CAP = 180.0  # s: a cap on every wait (a cold numba cache compiles first); a condition, not a timing check
FLUSH_NS = 500_000_000  # the recorder's flush interval (of wall time and of log time)


def stamp_ns(stamp: Any) -> int:
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def wait_exit(proc: Any) -> int:
    try:
        return int(proc.proc.wait(timeout=CAP))
    except subprocess.TimeoutExpired:
        raise AssertionError(f"{proc.name} did not exit within {CAP} s:\n{proc.log()}") from None


def bag_wrench_times(bag: Path, topic: str) -> list[int]:
    reader = BagReader(bag)
    return [m.log_time_ns for m in reader.messages([topic])]


def test_ci_mode_at_factor_zero_records_every_wrench_and_resimulates_identically(
    start_node: Any, tmp_path: Path
) -> None:
    seconds, rate = 3, 1000
    bag = tmp_path / "fast"
    node = start_node({
        "model.tier": E2E_TIER, "scenario": "press_slide", "duration": float(seconds), "wrench_rate": rate,
        "real_time_factor": 0.0, "record_on_start": True, "record.path": str(bag),
    }, name="fingertip_fast")
    assert wait_exit(node) == 0, node.log()
    reader = BagReader(bag)
    wrench = [m.log_time_ns for m in reader.messages(["/fingertip_fast/wrench"])]
    assert len(wrench) == seconds * rate  # from the first step to the last: none dropped at any speed
    t0 = int(reader.session["stamp_origin_ns"])
    assert wrench == [t0 + k * 1_000_000 for k in range(1, seconds * rate + 1)]  # log time = stamp = t0 + k dt
    report = resimulate(bag)
    assert report.identical, report
    assert [s.count for s in report.signals] == [seconds * rate] * len(report.signals)
    # the command log is on the same clock as the rest (log time = t0 + effect), in the order it was applied
    commands = reader.commands()
    assert [c.name for c in commands] == ["depth", "normal_force", "velocity", "velocity"]
    assert [c.effect_sim_ns for c in commands] == [0, 500_000_000, 600_000_000, 2_600_000_000]
    # faster than real time a chunk still spans at most the flush interval of log time (plus the step that ends it)
    with open(next(bag.glob("*.mcap")), "rb") as fh:
        summary = make_reader(fh).get_summary()
    assert summary is not None and len(summary.chunk_indexes) >= seconds * 1e9 / FLUSH_NS
    spans = [c.message_end_time - c.message_start_time for c in summary.chunk_indexes]
    assert max(spans) <= FLUSH_NS + 1_000_000, spans


def test_clock_is_monotonic_and_equals_the_wrench_stamps(ros: Ros, start_node: Any, tmp_path: Path) -> None:
    # 2x real time with 100 Hz outputs: a Python subscriber keeps up with every message
    name = "fingertip_clock"
    clock = ros.collect(Clock, "/clock")
    wrench = ros.collect(WrenchStamped, f"/{name}/wrench", qos_profile_sensor_data)
    try:
        node = start_node({
            "model.tier": E2E_TIER, "scenario": "press_slide", "duration": 3.0, "wrench_rate": 100,
            "real_time_factor": 2.0, "start_wait": 60.0,
        }, name=name)
        assert wait_exit(node) == 0, node.log()
        time.sleep(0.5)  # let the last messages in flight arrive (what is asserted does not depend on it)
        clocks = [stamp_ns(m.clock) for m in clock.since(0.0)]
        stamps = [stamp_ns(m.header.stamp) for m in wrench.since(0.0)]
    finally:
        clock.close()
        wrench.close()
    assert len(clocks) > 10 and len(stamps) > 10
    assert all(b > a for a, b in itertools.pairwise(clocks))  # strictly monotonic
    assert set(np.diff(clocks)) <= {10_000_000 * k for k in range(1, 300)}  # on the 100 Hz output steps
    # every wrench is stamped with the /clock of its step (published just before it)
    in_range = [s for s in stamps if clocks[0] <= s <= clocks[-1]]
    assert in_range and set(in_range) <= set(clocks)


def test_factor_one_publishes_no_clock_unless_asked(ros: Ros, start_node: Any, tmp_path: Path) -> None:
    quiet = start_node({"model.tier": E2E_TIER, "wrench_rate": 250}, name="fingertip_rt")
    asked = start_node({"model.tier": E2E_TIER, "wrench_rate": 250, "publish_clock": True}, name="fingertip_rtclock")
    quiet.wait_for_first_wrench(ros)
    asked.wait_for_first_wrench(ros)
    end = time.monotonic() + CAP
    publishers: list[str] = []
    while time.monotonic() < end and "fingertip_rtclock" not in publishers:
        publishers = [i.node_name for i in ros.node.get_publishers_info_by_topic("/clock")]
        time.sleep(0.05)
    assert "fingertip_rtclock" in publishers
    assert "fingertip_rt" not in publishers
    assert quiet.stop() == 0 and asked.stop() == 0


@pytest.mark.parametrize("value", ["-1.0", "nan", ".inf"])
def test_a_bad_factor_is_refused_at_start_up(value: str, tmp_path: Path) -> None:
    done = subprocess.run(
        [node_executable(), "--ros-args", "-p", f"real_time_factor:={value}", "-p", f"model.tier:={E2E_TIER}"],
        capture_output=True, text=True, timeout=CAP,
    )
    assert done.returncode == 2, done.stdout + done.stderr
    shown = {"-1.0": "-1.0", "nan": "nan", ".inf": "inf"}[value]
    assert "real_time_factor" in done.stderr and f"({shown})" in done.stderr, done.stderr
    assert "Min: 0.0, Max: 1000.0" in done.stderr, done.stderr  # the limit


def test_services_are_served_while_running_as_fast_as_possible(ros: Ros, start_node: Any, tmp_path: Path) -> None:
    bag = tmp_path / "served"
    node = start_node({
        "model.tier": E2E_TIER, "duration": 1.0e5, "real_time_factor": 0.0, "wrench_rate": 100,
        "record_on_start": True, "record.path": str(bag),
    }, name="fingertip_served")
    times = []
    for _ in range(3):
        resp = ros.call(Trigger, "/fingertip_served/reset", Trigger.Request(), timeout=CAP)
        assert resp.success, resp.message
        times.append(float(resp.message.split("t = ")[1].split(" s")[0]))
    assert times == sorted(times) and times[0] > 0.0  # applied between steps, the loop going on in between
    assert node.stop(signal.SIGINT) == 0
    resets = [c.effect_sim_ns for c in BagReader(bag).commands() if c.name == "reset"]
    assert [round(t * 1e9) for t in times] == resets


def test_a_controller_keeps_in_step_with_start_wait_below_real_time(
    ros: Ros, start_node: Any, tmp_path: Path
) -> None:
    # the recipe of docs/node.md: start_wait holds the first step until the controller listens, a factor below
    # 1 gives it twice the wall time per simulated step; it presses as soon as it hears the first wrench
    name, seconds, rate = "fingertip_ctl", 2, 100
    bag = tmp_path / "ctl"
    wrench = ros.collect(WrenchStamped, f"/{name}/wrench", qos_profile_sensor_data)
    depth = ros.node.create_publisher(Float64, f"/{name}/cmd/depth", 10)
    try:
        node = start_node({
            "model.tier": E2E_TIER, "duration": float(seconds), "wrench_rate": rate, "real_time_factor": 0.5,
            "start_wait": 60.0, "record_on_start": True, "record.path": str(bag),
        }, name=name)
        first = wrench.wait_for(lambda ms: len(ms) > 0, CAP)[0]
        depth.publish(Float64(data=1.0e-3))
        assert wait_exit(node) == 0, node.log()
    finally:
        wrench.close()
        ros.node.destroy_publisher(depth)
    reader = BagReader(bag)
    t0 = int(reader.session["stamp_origin_ns"])
    (command,) = [c for c in reader.commands() if c.name == "depth"]
    # applied at the step boundary right after the wrench it reacted to (its stamp), or later
    assert command.effect_sim_ns >= stamp_ns(first.header.stamp) - t0
    recorded = list(reader.read_messages([f"/{name}/wrench"]))
    assert len(recorded) == seconds * rate
    assert recorded[-1][1].wrench.force.z > 0.0 and math.isfinite(recorded[-1][1].wrench.force.z)  # pressed
    assert resimulate(bag).identical
