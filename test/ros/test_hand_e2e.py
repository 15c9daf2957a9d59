"""``fingertip_hand``: several fingertips in one process, each behind a single node's interface in its namespace.

The hand runs as a separate process (``lib/fingertip_sim/fingertip_hand``, as ``ros2 run`` finds it), talked
to over ROS from this one.
"""

# rclpy's public API is only partly annotated.
# mypy: disable-error-code="no-untyped-call"
from __future__ import annotations

import subprocess
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import WrenchStamped
from rclpy.qos import qos_profile_sensor_data
from std_msgs.msg import Float64
from std_srvs.srv import SetBool, Trigger

from fingertip_sim.recording import BagReader
from fingertip_sim.ros.demo import node_executable

E2E_TIER = "bundle"  # as conftest.E2E_TIER
START_TIMEOUT = 180.0  # s, as conftest's: a cold numba cache compiles every kernel first
Ros = Any  # conftest.Ros
NodeProcess = Any  # conftest.NodeProcess

FINGERS = ("/hand/a", "/hand/b")
PARAMS = """\
/**:
  ros__parameters:
    wrench_rate: 250
/hand/a/fingertip_node:
  ros__parameters: {frame_id: a_loadcell}
/hand/b/fingertip_node:
  ros__parameters: {frame_id: b_loadcell}
"""


def _stamp(msg: WrenchStamped) -> int:
    return msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec


@pytest.fixture(scope="module")
def hand(ros: Ros, tmp_path_factory: pytest.TempPathFactory, start_module_node: Callable[..., Any]) -> NodeProcess:
    log_dir = tmp_path_factory.mktemp("hand")
    params_file = log_dir / "hand.yaml"
    params_file.write_text(PARAMS)
    # name: the first finger's, whose /<name>/wrench wait_for_first_wrench reads
    proc = start_module_node({"model.tier": E2E_TIER}, log_dir, name="hand/a/fingertip_node", params_file=params_file,
                             command=[node_executable("fingertip_hand"), *FINGERS])
    proc.wait_for_first_wrench(ros)
    return proc


def test_each_finger_has_its_own_topics_frames_and_one_clock(hand: NodeProcess, ros: Ros) -> None:
    wrenches = {ns: ros.collect(WrenchStamped, f"{ns}/fingertip_node/wrench", qos_profile_sensor_data)
                for ns in FINGERS}
    try:
        for c in wrenches.values():
            c.wait_for(lambda m: len(m) >= 20, timeout=30.0)
        got = {ns: [m for _, m in c.items] for ns, c in wrenches.items()}
        assert {m.header.frame_id for m in got["/hand/a"]} == {"a_loadcell"}  # its own section of the file
        assert {m.header.frame_id for m in got["/hand/b"]} == {"b_loadcell"}
        # one thread, one stamp origin: the stamps both fingers published coincide
        common = {_stamp(m) for m in got["/hand/a"]} & {_stamp(m) for m in got["/hand/b"]}
        assert len(common) >= 10  # stamps t0 + k dt: with two origins none would coincide
    finally:
        for c in wrenches.values():
            c.close()


def test_a_command_and_a_service_reach_one_finger_only(hand: NodeProcess, ros: Ros) -> None:
    depth = ros.node.create_publisher(Float64, "/hand/b/fingertip_node/cmd/depth", 10)
    wrenches = {ns: ros.collect(WrenchStamped, f"{ns}/fingertip_node/wrench", qos_profile_sensor_data)
                for ns in FINGERS}
    try:
        end = time.monotonic() + 30.0
        while depth.get_subscription_count() == 0:  # discovered, so the command is not published to no one
            assert time.monotonic() < end, "finger b never subscribed to its depth command"
            time.sleep(0.02)
        depth.publish(Float64(data=1.0e-3))
        pressed = wrenches["/hand/b"].wait_for(lambda m: bool(m) and m[-1].wrench.force.z > 0.1, timeout=30.0)
        assert pressed[-1].wrench.force.z > 0.1  # Fz > 0 while pressed
        untouched = [m.wrench.force.z for _, m in wrenches["/hand/a"].items]
        assert len(untouched) > 10 and abs(sum(untouched) / len(untouched)) < 0.05  # a: loadcell noise (0.02 N) only
        reply = ros.call(Trigger, "/hand/b/fingertip_node/reset", Trigger.Request())
        assert reply.success, reply.message
        wrenches["/hand/b"].wait_for(lambda m: bool(m) and abs(m[-1].wrench.force.z) < 0.05, timeout=30.0)
    finally:
        ros.node.destroy_publisher(depth)
        for c in wrenches.values():
            c.close()


def test_a_signal_ends_the_hand_with_status_0(hand: NodeProcess) -> None:
    """After the tests above (file order): they ran against the running hand."""
    assert hand.stop() == 0, hand.log()
    assert hand.log().count("fingertip_hand: SIGINT, shutting down") == 1


def _run(args: list[str], tmp_path: Path, timeout: float = START_TIMEOUT) -> subprocess.CompletedProcess[str]:
    return subprocess.run([node_executable("fingertip_hand"), *args], capture_output=True, text=True,
                          timeout=timeout, cwd=tmp_path)


def test_a_ci_run_of_a_hand_ends_when_every_finger_has_ended_each_recorded(tmp_path: Path) -> None:
    params = tmp_path / "p.yaml"
    params.write_text(f"/x/fingertip_node:\n  ros__parameters: {{duration: 0.3, record.path: {tmp_path / 'x'}}}\n"
                      f"/y/fingertip_node:\n  ros__parameters: {{duration: 0.6, record.path: {tmp_path / 'y'}}}\n"
                      "/**:\n  ros__parameters: {record_on_start: true, scenario: press_slide}\n")
    done = _run(["x", "y", "--ros-args", "--params-file", str(params), "-p", "start_wait:=0.0",
                 "-p", f"model.tier:={E2E_TIER}", "-p", "real_time_factor:=0.0", "-p", "thread_priority:=3"], tmp_path)
    assert done.returncode == 0, done.stderr + done.stdout
    out = done.stdout + done.stderr
    assert "done: 300 steps" in out and "done: 600 steps" in out
    # a loop that never waits keeps normal priority, and says so once for the hand's one thread
    assert out.count("thread_priority = 3 is not applied at real_time_factor 0") == 1
    for name, seconds in (("x", 0.3), ("y", 0.6)):  # each finger's own bag, its own topics, its own length
        bag = BagReader(tmp_path / name)
        assert bag.finalized
        wrenches = [m for _, m in bag.read_messages([f"/{name}/fingertip_node/wrench"])]
        assert len(wrenches) == round(seconds * 1000) and max(m.wrench.force.z for m in wrenches) > 0.1


@pytest.mark.parametrize(
    ("args", "reason"),
    [
        ([], "no finger namespaces given"),
        (["a", "a"], "finger namespace '/a' is given twice"),
        (["a", "9b"], "finger namespace '9b' is not a valid ROS namespace"),
        (["a", "b", "--ros-args", "-r", "__ns:=/x"], "finger '/a' runs as '/x/fingertip_node'"),
        (["a", "b", "--ros-args", "-r", "__node:=y"], "finger '/a' runs as '/a/y'"),
    ],
    ids=["none", "twice", "invalid", "ns-remap", "node-remap"],
)
def test_a_bad_hand_exits_2_naming_it(tmp_path: Path, args: list[str], reason: str) -> None:
    done = _run(args, tmp_path)
    assert done.returncode == 2, done.stderr
    assert reason in done.stderr


@pytest.mark.parametrize(
    ("own", "reason"),
    [
        ("{rate: 500, wrench_rate: 500}", "rate must be equal: /a/fingertip_node 500 Hz, /b/fingertip_node 1000 Hz"),
        ("{thread_priority: 5}", "thread_priority must be equal: /a/fingertip_node 5, /b/fingertip_node 0"),
        ("{duration: 1.0}", "duration is set for /a/fingertip_node only"),
    ],
    ids=["rate", "thread-priority", "ci-mode"],
)
def test_fingers_that_cannot_share_the_loop_are_refused_naming_them(tmp_path: Path, own: str, reason: str) -> None:
    params = tmp_path / "p.yaml"
    params.write_text(f"/a/fingertip_node:\n  ros__parameters: {own}\n")
    done = _run(["a", "b", "--ros-args", "--params-file", str(params)], tmp_path)
    assert done.returncode == 2, done.stderr
    assert reason in done.stderr


def test_every_finger_answers_record_before_the_first_step_and_reports_its_priority(
        ros: Ros, tmp_path: Path, start_module_node: Callable[..., Any]) -> None:
    """The loop waits for a ~/wrench subscriber of every finger (start_wait); meanwhile each finger's ~/record
    answers, not only the first's. Once it runs, /diagnostics reports the SCHED_FIFO priority in effect."""
    fingers = ("/wait/a", "/wait/b")
    params = {"model.tier": E2E_TIER, "start_wait": 60.0, "thread_priority": 7,
              "record.path": str(tmp_path / "bag")}
    proc = start_module_node(params, tmp_path, name="wait/b/fingertip_node",
                             command=[node_executable("fingertip_hand"), *fingers])
    reply = ros.call(SetBool, "/wait/b/fingertip_node/record", SetBool.Request(data=True), timeout=START_TIMEOUT)
    assert reply.success, reply.message + proc.log()
    diag = ros.collect(DiagnosticArray, "/diagnostics")
    try:
        wrenches = [ros.collect(WrenchStamped, f"{ns}/fingertip_node/wrench", qos_profile_sensor_data)
                    for ns in fingers]
        msgs = diag.wait_for(lambda ms: any(s.name.startswith("/wait/b") for m in ms for s in m.status),
                             timeout=30.0)
        status = next(s for m in msgs for s in m.status if s.name.startswith("/wait/b"))
        priority = {kv.key: kv.value for kv in status.values}["thread_priority"]
        # 7 where this machine lets a process use SCHED_FIFO, else 0 and the warning that says why
        if "physics thread under SCHED_FIFO at priority 7" in proc.log():
            assert priority == "7"
        else:
            assert priority == "0" and "thread_priority = 7: not permitted" in proc.log()
        for c in wrenches:
            c.close()
    finally:
        diag.close()
        assert proc.stop() == 0, proc.log()
