"""End-to-end recording: what the node writes is what subscribers saw live, replays with its timing,
re-simulates bit for bit, survives SIGKILL, and an unwritable path does not stop the simulation.

Two node processes: ``fingertip_rec`` plays the default scene in CI mode while recording from its
start (with a tare, a parameter change and a reset in the middle) and exits by itself, which
finalises the bag the first tests use; ``fingertip_kill`` is told to record to an unwritable path,
then to a good one in mid-session, and is SIGKILLed together with its writer process.
"""

# rclpy's public API is only partly annotated.
# mypy: disable-error-code="no-untyped-call"
from __future__ import annotations

import contextlib
import functools
import os
import resource
import signal
import subprocess
import sys
import threading
import time
from collections import defaultdict
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import Twist, Vector3, Wrench, WrenchStamped
from mcap.reader import make_reader
from rcl_interfaces.srv import SetParameters
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
from rosbags.highlevel import AnyReader
from rosbags.typesys import Stores, get_typestore
from sensor_msgs.msg import PointCloud2
from std_msgs.msg import Float32, Float64, UInt8
from std_srvs.srv import SetBool, Trigger

from fingertip_sim.commands.resimulate import resimulate
from fingertip_sim.recording import BagReader
from fingertip_sim.ros.demo import node_executable
from fingertip_sim.ros.joints import JOINT_NAMES
from fingertip_sim.studies.session_plots import plot_session

pytestmark = pytest.mark.ros
Ros = Any  # conftest.Ros
E2E_TIER = "bundle"  # as conftest.E2E_TIER
REC = "/fingertip_rec"
SECONDS = 2.5  # simulated length of the recorded scene


def stamp_ns(msg: Any) -> int:
    return int(msg.header.stamp.sec) * 1_000_000_000 + int(msg.header.stamp.nanosec)


def set_parameter(ros: Ros, node: str, name: str, value: object) -> None:
    req = SetParameters.Request(parameters=[Parameter(name, value=value).to_parameter_msg()])
    result = ros.call(SetParameters, f"{node}/set_parameters", req).results[0]
    assert result.successful, result.reason


class Live:
    """What a subscriber here receives from a node's outputs."""

    def __init__(self, ros: Ros, ns: str) -> None:
        # best effort as the node offers it, with a deep queue: with the sensor-data depth of 5 a fresh-clone CI run
        # of d3e931a received 66 of the 125 wrenches of 0.5 s while this process's executor fell behind
        self.wrench = ros.collect(WrenchStamped, f"{ns}/wrench",
                                  QoSProfile(depth=5000, reliability=qos_profile_sensor_data.reliability))
        self.ratio = ros.collect(Float32, f"{ns}/contact/stick_ratio", QoSProfile(depth=5000))
        self.phase = ros.collect(UInt8, f"{ns}/contact/phase", QoSProfile(depth=5000))
        self.cloud = ros.collect(PointCloud2, f"{ns}/contact/nodes", QoSProfile(depth=1000))
        self.diag = ros.collect(DiagnosticArray, "/diagnostics", QoSProfile(depth=100))

    def sim_s(self) -> float:
        """Simulated time of the latest wrench [s] (the stamps start at the node's wall-clock t0)."""
        items = self.wrench.since(0.0)
        if len(items) < 2:
            return 0.0
        return (stamp_ns(items[-1]) - stamp_ns(items[0])) * 1e-9

    def wait_sim(self, t: float, timeout: float = 180.0) -> None:  # a cap: the first start compiles the kernels
        end = time.monotonic() + timeout
        while self.sim_s() < t:
            assert time.monotonic() < end, f"simulated time did not reach {t} s"
            time.sleep(0.01)

    def close(self) -> None:
        for c in (self.wrench, self.ratio, self.phase, self.cloud, self.diag):
            c.close()


@pytest.fixture(scope="module")
def session(ros: Ros, start_module_node: Any, tmp_path_factory: pytest.TempPathFactory) -> Iterator[dict[str, Any]]:
    """The scene recorded from the node's start, with a tare, a parameter change and a reset."""
    tmp = tmp_path_factory.mktemp("rec")
    live = Live(ros, REC)
    time.sleep(0.5)  # let the subscriptions be discovered before the node starts publishing
    params = {
        "scenario": "press_slide", "duration": SECONDS, "model.tier": E2E_TIER, "wrench_rate": 250,
        "record_on_start": "true", "record.path": str(tmp / "bag"), "start_wait": 20.0,
    }
    proc = start_module_node(params, tmp, name=REC.strip("/"))
    live.wait_sim(0.8)
    assert ros.call(Trigger, f"{REC}/tare", Trigger.Request()).success
    twist = ros.node.create_publisher(Twist, f"{REC}/cmd/twist", 10)
    load = ros.node.create_publisher(Wrench, f"{REC}/cmd/load", 10)
    # an oblique slide, then a load on the freed plate: the planar commands go through the bag and resimulate too
    twist.publish(Twist(linear=Vector3(x=3e-3, y=2e-3)))
    live.wait_sim(0.95)
    load.publish(Wrench(force=Vector3(x=0.3, y=0.1)))
    live.wait_sim(1.1)
    set_parameter(ros, REC, "loadcell.noise_fz", 0.05)
    live.wait_sim(1.5)
    assert ros.call(Trigger, f"{REC}/reset", Trigger.Request()).success  # the scene starts over
    assert proc.proc.wait(timeout=60) == 0, proc.log()
    # the last messages in flight: the reliable topics are all in, or nothing more is coming
    n_out = round(SECONDS * 250)
    for collector in (live.ratio, live.phase):
        with contextlib.suppress(AssertionError):
            collector.wait_for(lambda ms: len(ms) >= n_out, timeout=10.0)
    live.close()  # no more subscribers here on these topics (the replay test has its own)
    yield {"bag": tmp / "bag", "live": live, "log": proc.log()}


def rosbags_messages(bag: Path) -> tuple[dict[str, int], dict[str, list[tuple[int, Any]]]]:
    """Counts and (timestamp, message) per topic, with an empty type store: definitions from the bag."""
    got: dict[str, list[tuple[int, Any]]] = defaultdict(list)
    with AnyReader([bag], default_typestore=get_typestore(Stores.EMPTY)) as reader:
        counts = {c.topic: c.msgcount for c in reader.connections}
        for connection, timestamp, raw in reader.messages():
            got[connection.topic].append((timestamp, reader.deserialize(raw, connection.msgtype)))
    return counts, got


def aligned(live: list[Any], recorded: list[Any]) -> int:
    """Offset at which the live values are a contiguous run of the recorded ones (-1 if nowhere)."""
    for offset in range(0, len(recorded) - len(live) + 1):
        if recorded[offset : offset + len(live)] == live:
            return offset
    return -1


def test_bag_matches_what_subscribers_received(session: dict[str, Any]) -> None:
    bag, live = session["bag"], session["live"]
    counts, got = rosbags_messages(bag)
    with open(next(bag.glob("*.mcap")), "rb") as fh:
        mcap_times: dict[str, list[int]] = defaultdict(list)
        for _, channel, message in make_reader(fh, validate_crcs=True).iter_messages(log_time_order=True):
            mcap_times[channel.topic].append(message.log_time)
    for topic, items in got.items():
        assert counts[topic] == len(items) == len(mcap_times[topic]), topic
        assert [t for t, _ in items] == mcap_times[topic], topic

    n_out = round(SECONDS * 250)
    wrench = got[f"{REC}/wrench"]
    assert len(wrench) == n_out  # every output of the session, from its first step to its last
    assert all(t == stamp_ns(m) for t, m in wrench)  # log time = header stamp
    assert np.all(np.diff([t for t, _ in wrench]) == 4_000_000)  # 250 Hz on the simulated clock
    by_stamp = {t: m for t, m in wrench}
    live_wrench = live.wrench.since(0.0)
    # best effort: a subscriber may miss some (7 % seen with the suite beside a benchmark on 2 cores); the
    # point is that each one it got is the recorded one
    assert len(live_wrench) >= 0.8 * n_out
    for m in live_wrench:
        r = by_stamp[stamp_ns(m)]
        f, g = m.wrench, r.wrench
        assert (f.force.x, f.force.y, f.force.z, f.torque.x, f.torque.y, f.torque.z) == (
            g.force.x, g.force.y, g.force.z, g.torque.x, g.torque.y, g.torque.z
        )

    clouds = got[f"{REC}/contact/nodes"]
    live_clouds = live.cloud.since(0.0)
    assert len(clouds) == round(SECONDS * 100) + 1  # after the first step, then every 10 ms to the last
    recorded_clouds = {t: bytes(m.data) for t, m in clouds}
    stamps = [stamp_ns(m) for m in live_clouds]
    # best effort too: a 21 kB cloud goes out in UDP fragments, and the writer keeps 10 (0.1 s) for resends,
    # so a subscriber starved for longer loses a run (13 in a row once in CI); the bag has them all (above)
    assert stamps == sorted(stamps) and len(live_clouds) >= 0.8 * len(clouds)
    assert all(recorded_clouds[stamp_ns(m)] == bytes(m.data) for m in live_clouds)

    # unstamped topics: the live values are one contiguous run of the recorded ones, missing at most
    # what was published before the subscription matched and what was in flight at exit
    for name, collector in (("contact/stick_ratio", live.ratio), ("contact/phase", live.phase)):
        recorded = [m.data for _, m in got[f"{REC}/{name}"]]
        received = [m.data for m in collector.since(0.0)]
        assert len(recorded) == n_out
        # reliable, so one contiguous run of the recorded values: how much is missing before it (published
        # before this subscription matched) and after it (in flight when the node exited) is the machine's load
        assert len(received) >= n_out // 2, f"{name}: {len(received)} of {n_out}"
        assert aligned(received, recorded) >= 0, name
    commands = [(m.name[0], m.header.stamp.sec * 10**9 + m.header.stamp.nanosec) for _, m in got[f"{REC}/command_log"]]
    names = [n for n, _ in commands]
    assert names[:3] == ["depth", "normal_force", "velocity"] and {"tare", "parameters", "reset"} <= set(names)
    # each message's components together and in order; the two topics in either order (DDS orders per topic only:
    # under load a fresh-clone CI run applied the later-published load first)
    planar = {"velocity", "velocity_y", "yaw_rate", "load_x", "load_y", "load_torque"}
    after_tare = [n for n in names[names.index("tare") + 1:] if n in planar][:6]
    runs = [after_tare[:3], after_tare[3:]]
    assert sorted(runs) == [["load_x", "load_y", "load_torque"], ["velocity", "velocity_y", "yaw_rate"]], after_tare
    joints = got[f"{REC}/joint_states"]
    assert abs(len(joints) - SECONDS * 100) <= 1 and list(joints[0][1].name) == list(JOINT_NAMES)  # 100 Hz
    plate_y = JOINT_NAMES.index("plate_y")
    assert max(m.position[plate_y] for _, m in joints) > 0.0  # the load moved the plate


class Listener:
    """A subscriber in its own context and executor, keeping the messages of each topic in arrival order."""

    def __init__(self, topics: dict[str, tuple[type, Any]]) -> None:
        self.context = rclpy.Context()
        rclpy.init(context=self.context)
        self.node = rclpy.create_node("replay_listener", context=self.context)
        self.got: dict[str, list[Any]] = {t: [] for t in topics}
        for topic, (cls, qos) in topics.items():
            self.node.create_subscription(cls, topic, functools.partial(self._on, topic), qos)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.thread = threading.Thread(target=self.executor.spin, daemon=True)
        self.thread.start()

    def _on(self, topic: str, msg: Any) -> None:
        self.got[topic].append(msg)

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)


def positions_in(recorded: list[Any], received: list[Any]) -> list[int]:
    """Where each received message sits in the recording, matched in order; fails on one not there or reordered."""
    positions = []
    k = 0
    for msg in received:
        while k < len(recorded) and recorded[k] != msg:
            k += 1
        assert k < len(recorded), "a received message is not in the recording (or out of order)"
        positions.append(k)
        k += 1
    return positions


def replay_once(bag: Path, topics: dict[str, tuple[type, Any]], want: dict[str, int]) -> dict[str, list[Any]]:
    """Run fingertip_replay as `ros2 run` starts it; what a subscriber here received (``want``: counts to wait for)."""
    listener = Listener(topics)
    try:
        exe = str(Path(node_executable()).with_name("fingertip_replay"))
        proc = subprocess.run(
            [exe, str(bag), "--topics", *topics, "--wait-for-subscribers", "1"],
            capture_output=True, text=True, timeout=120,
        )
        assert proc.returncode == 0, proc.stderr
        end = time.monotonic() + 30  # a cap on waiting for the last deliveries, not a timing bound
        while any(len(listener.got[t]) < n for t, n in want.items()) and time.monotonic() < end:
            time.sleep(0.01)
    finally:
        listener.close()
    return listener.got


def test_replay_republishes_the_recording(session: dict[str, Any]) -> None:
    """A subscriber sees the recorded messages, unaltered and in order (rate 1).

    The protocol is checked here; how closely the intervals match the recorded ones on the wall clock
    depends on the machine's load and is measured by ``bench/replay_timing.py`` (bench/REPLAY.md). The
    wrench is best effort as published; the subscriber keeps a deep queue so that its own executor falling
    behind does not drop messages (with the sensor-data depth of 5 it lost 11 % once in a clean CI run)."""
    bag = session["bag"]
    deep_best_effort = QoSProfile(depth=5000, reliability=ReliabilityPolicy.BEST_EFFORT)
    topics: dict[str, tuple[type, Any]] = {
        f"{REC}/wrench": (WrenchStamped, deep_best_effort),
        f"{REC}/contact/stick_ratio": (Float32, QoSProfile(depth=5000)),
        f"{REC}/contact/phase": (UInt8, QoSProfile(depth=5000)),
    }
    reader = BagReader(bag)
    # decoded: rclpy's CDR leaves padding bytes uninitialised, so equal messages may differ in bytes
    want = {t: [msg for _, msg in reader.read_messages([t])] for t in topics}
    got = replay_once(bag, topics, {t: len(v) for t, v in want.items()})
    for topic in topics:
        recorded, received = want[topic], got[topic]
        if topic.endswith("/wrench"):  # best effort: none altered or reordered, loss on loopback the exception
            positions_in(recorded, received)
            assert len(received) >= 0.8 * len(recorded), f"{len(received)} of {len(recorded)} wrenches"
        else:  # reliable: every one of them, in order
            assert received == recorded, topic


def test_resimulate_is_bit_identical_and_sees_a_friction_change(session: dict[str, Any]) -> None:
    bag = session["bag"]
    same = resimulate(bag)
    assert same.identical, same
    assert same.start_s == 0.0 and same.end_s == pytest.approx(SECONDS)
    assert {s.name for s in same.signals} >= {"force_x", "force_z", "stick_ratio", "phase"}
    assert all(s.count == round(SECONDS * 250) and s.max_abs == 0.0 for s in same.signals)
    assert same.commands >= 7  # the scene twice (reset in between), tare, parameter change
    changed = resimulate(bag, {"model.mu_kinetic": 0.5})
    assert not changed.identical
    fx = next(s for s in changed.signals if s.name == "force_x")
    # sliding at 1 N normal force: the friction drops by about (0.8 - 0.5) * 1 N
    assert fx.max_abs > 0.15 and fx.differing > 100, fx
    assert fx.first_difference_s is not None and fx.first_difference_s > 0.6  # not before the slide starts


def test_plot_draws_the_recorded_session(session: dict[str, Any], tmp_path: Path) -> None:
    written = plot_session(session["bag"], tmp_path, snapshots=3)
    assert [p.name for p in written] == ["timeseries.png", "stick_slip_maps.png"]
    for p in written:
        assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and p.stat().st_size > 10_000


def _writer_children(pid: int) -> list[int]:
    """Processes whose parent is ``pid`` (the recorder's spawned writer)."""
    out = []
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        try:
            stat = Path(f"/proc/{entry}/stat").read_text()
        except OSError:
            continue
        if int(stat.rsplit(")", 1)[1].split()[1]) == pid:
            out.append(int(entry))
    return out


def _value(status: DiagnosticStatus, key: str) -> str:
    return next((kv.value for kv in status.values if kv.key == key), "")


def _diagnostics(live: Live, ns: str, since: float) -> DiagnosticStatus:
    msgs = live.diag.wait_for(lambda ms: any(s.name.startswith(ns) for m in ms for s in m.status), 10.0, since)
    return next(s for m in reversed(msgs) for s in m.status if s.name.startswith(ns))


def test_unwritable_path_then_sigkill_and_repair(ros: Ros, start_module_node: Any, tmp_path: Path) -> None:
    ns = "/fingertip_kill"
    live = Live(ros, ns)
    try:
        (tmp_path / "a_file").write_text("not a directory")
        params = {"model.tier": E2E_TIER, "wrench_rate": 250, "record.path": str(tmp_path / "a_file" / "bag")}
        proc = start_module_node(params, tmp_path, name=ns.strip("/"))
        live.wait_sim(0.2)

        # an unwritable path: refused with the reason, in the log and in diagnostics; the node goes on
        resp = ros.call(SetBool, f"{ns}/record", SetBool.Request(data=True))
        assert not resp.success and "cannot record to" in resp.message and "a_file" in resp.message
        t = time.monotonic()
        status = _diagnostics(live, ns, since=t + 0.1)
        values = {kv.key: kv.value for kv in status.values}
        assert status.level == DiagnosticStatus.ERROR and "recording error" in status.message
        assert "a_file" in values["record_error"] and values["recording"] == "false"
        n = len(live.wrench.since(t))
        live.wait_sim(live.sim_s() + 0.5)
        assert len(live.wrench.since(t)) > n + 50  # still publishing
        assert "cannot record to" in proc.log()

        # a good path, recording started in mid-session, then a reset to re-simulate from
        set_parameter(ros, ns, "record.path", str(tmp_path / "bag"))
        resp = ros.call(SetBool, f"{ns}/record", SetBool.Request(data=True))
        assert resp.success, resp.message
        assert ros.call(Trigger, f"{ns}/reset", Trigger.Request()).success
        pub = ros.node.create_publisher(Float64, f"{ns}/cmd/depth", 10)
        end = time.monotonic() + 5
        while pub.get_subscription_count() == 0 and time.monotonic() < end:
            time.sleep(0.02)
        pub.publish(Float64(data=1.0e-3))
        start = live.sim_s()
        live.wait_sim(start + 1.0)
        # until the node reports more than a second in flushed chunks (a condition, however loaded the machine)
        def reports(ms: list[Any]) -> list[tuple[Any, DiagnosticStatus]]:
            return [(m, s) for m in ms for s in m.status if s.name.startswith(ns) and _value(s, "record_durable_sim_s")]

        durable = live.diag.wait_for(
            lambda ms: any(float(_value(s, "record_durable_sim_s")) > start + 1.0 for _, s in reports(ms)), 60.0
        )
        last_msg, last_report = reports(durable)[-1]
        durable_sim_s = float(_value(last_report, "record_durable_sim_s"))
        origin_ns = stamp_ns(last_msg) - round(float(_value(last_report, "sim_time_s")) * 1e9)

        # SIGKILL the writer process and the node: nothing is finalised
        children = _writer_children(proc.proc.pid)
        assert children, "no writer process"
        for pid in children:
            os.kill(pid, signal.SIGKILL)
        proc.proc.send_signal(signal.SIGKILL)
        proc.proc.wait(timeout=10)
        ros.node.destroy_publisher(pub)
    finally:
        live.close()
    bag = tmp_path / "bag"
    assert not (bag / "metadata.yaml").exists()
    partial = BagReader(bag)
    assert not partial.finalized and partial.problems

    repair = subprocess.run(
        [sys.executable, "-m", "fingertip_sim.cli", "bag", "repair", str(bag)], capture_output=True, text=True,
        timeout=60,
    )
    assert repair.returncode == 0, repair.stderr
    assert "repaired" in repair.stdout
    fixed = BagReader(bag)
    assert fixed.finalized and not fixed.problems
    counts, _ = rosbags_messages(bag)  # a valid bag for the independent reader too
    # nothing the node reported durable is lost (to the microsecond the diagnostics print): the flushed chunks
    # reach the last message of any topic, which need not be a wrench (diagnostics fall between wrench steps)
    assert fixed.end_ns is not None
    kept_sim_s = (fixed.end_ns - origin_ns) * 1e-9
    assert kept_sim_s >= durable_sim_s - 2e-6, (kept_sim_s, durable_sim_s)
    assert counts[f"{ns}/wrench"] > 250  # more than a second of it was kept

    report = resimulate(bag)  # from the logged reset on, over what the repaired bag holds
    assert report.start_s > 0 and report.identical, report


def _file_size_limit() -> None:
    """In the node's process before exec: a 200 kB file-size limit (EFBIG past it), as a full disk."""
    signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
    resource.setrlimit(resource.RLIMIT_FSIZE, (200_000, 200_000))


def test_a_full_disk_stops_recording_loudly_and_the_simulation_goes_on(
    ros: Ros, start_module_node: Any, tmp_path: Path
) -> None:
    ns = "/fingertip_full"
    live = Live(ros, ns)
    try:
        params = {
            "model.tier": E2E_TIER, "wrench_rate": 250, "record_on_start": "true", "record.path": str(tmp_path / "bag"),
            "scenario": "press_slide",
        }
        proc = start_module_node(params, tmp_path, name=ns.strip("/"), preexec_fn=_file_size_limit)
        live.wait_sim(0.3)
        t = time.monotonic()
        end = t + 20.0
        while "recording stopped" not in proc.log():  # ~1 s of data fills 200 kB
            assert time.monotonic() < end and proc.proc.poll() is None, proc.log()
            time.sleep(0.05)
        assert "File too large (EFBIG)" in proc.log() and "the simulation goes on" in proc.log()
        status = _diagnostics(live, ns, since=time.monotonic() + 0.1)
        values = {kv.key: kv.value for kv in status.values}
        assert status.level == DiagnosticStatus.ERROR and "EFBIG" in values["record_error"]
        assert values["recording"] == "false"
        n = len(live.wrench.since(0.0))
        live.wait_sim(live.sim_s() + 0.5)
        assert len(live.wrench.since(0.0)) > n + 100 and proc.proc.poll() is None  # still simulating
    finally:
        live.close()

