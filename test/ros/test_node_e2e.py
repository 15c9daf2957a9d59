"""End-to-end: drive ``fingertip_node`` over ROS from another process and check the physics it reports."""

# rclpy's public API is only partly annotated.
# mypy: disable-error-code="no-untyped-call"
from __future__ import annotations

import itertools
import math
import signal
import subprocess
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import Twist, Vector3, Wrench, WrenchStamped
from rcl_interfaces.msg import Log
from rcl_interfaces.msg import Parameter as ParameterMsg
from rcl_interfaces.srv import GetParameters, SetParameters
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile, qos_profile_sensor_data
from sensor_msgs.msg import PointCloud2
from std_msgs.msg import Float32, Float64, UInt8
from std_srvs.srv import SetBool, Trigger

from fingertip_sim.model.config import FingertipConfig
from fingertip_sim.model.fingertip import Fingertip
from fingertip_sim.model.state import StageInput
from fingertip_sim.ros.node import CLOUD_FIELDS

pytestmark = pytest.mark.ros
NS = "/fingertip_node"
E2E_TIER = "bundle"  # as conftest.E2E_TIER
Ros = Any  # conftest.Ros
NodeProcess = Any  # conftest.NodeProcess


class Driver:
    """Publishers for the stage commands and collectors for the outputs of the module's node."""

    def __init__(self, ros: Ros) -> None:
        self.ros = ros
        # best effort as the node publishes it, but a deep queue: with the sensor-data depth of 5 a fresh-clone CI
        # run received 39 of the ~75 wrenches of 0.3 s while this process's executor fell behind
        self.wrench = ros.collect(WrenchStamped, f"{NS}/wrench",
                                  QoSProfile(depth=5000, reliability=qos_profile_sensor_data.reliability))
        self.ratio = ros.collect(Float32, f"{NS}/contact/stick_ratio")
        self.phase = ros.collect(UInt8, f"{NS}/contact/phase")
        self.diag = ros.collect(DiagnosticArray, "/diagnostics")
        self._pubs = {
            k: ros.node.create_publisher(Float64, f"{NS}/cmd/{k}", QoSProfile(depth=10))
            for k in ("depth", "normal_force", "velocity", "orientation")
        }
        end = time.monotonic() + 10.0
        while any(p.get_subscription_count() == 0 for p in self._pubs.values()) and time.monotonic() < end:
            time.sleep(0.02)
        self.wrench.wait_for(bool, timeout=10.0)
        self.ratio.wait_for(bool, timeout=10.0)

    def command(self, kind: str, value: float) -> None:
        self._pubs[kind].publish(Float64(data=value))

    def reset(self) -> None:
        resp = self.ros.call(Trigger, f"{NS}/reset", Trigger.Request())
        assert resp.success, resp.message

    def sim_now(self) -> float:
        """Simulated time of the latest wrench [s] (stamps advance exactly dt per step)."""
        m = self.wrench.wait_for(bool, timeout=10.0)[-1]
        return float(m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec)

    def wait_sim(self, seconds: float) -> list[Any]:
        """Wait until ``seconds`` of simulated time have passed; the wrenches stamped meanwhile."""
        start = self.sim_now()

        def stamp(m: Any) -> float:
            return float(m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec)

        msgs = self.wrench.wait_for(lambda ms: stamp(ms[-1]) >= start + seconds, timeout=10.0 + 10.0 * seconds)
        return [m for m in msgs if stamp(m) > start]

    def forces(self, seconds: float) -> np.ndarray:
        """Fx Fy Fz of the wrenches stamped over the next ``seconds`` of simulated time."""
        msgs = self.wait_sim(seconds)
        assert msgs, "no wrench received"
        return np.array([(m.wrench.force.x, m.wrench.force.y, m.wrench.force.z) for m in msgs])

    def diagnostics(self, since: float, until: Callable[[dict[str, str]], bool] | None = None) -> dict[str, str]:
        """The node's latest /diagnostics values received after ``since`` (monotonic), waiting (30 s at most) for
        values that satisfy ``until``: under load this process's executor can hand over a message published before
        the commands it is meant to reflect (a fresh-clone CI run of 6ee2364 read rejected_commands 0 there)."""

        def values(msg: Any) -> dict[str, str]:
            status = next(s for s in msg.status if s.name.startswith(NS))
            return {kv.key: kv.value for kv in status.values}

        msgs = self.diag.wait_for(lambda ms: bool(ms) and (until is None or until(values(ms[-1]))), timeout=30.0,
                                  since=since)
        return values(msgs[-1])


@pytest.fixture(scope="module")
def drive(ros: Ros, fingertip: NodeProcess) -> Driver:
    return Driver(ros)


def expected_normal_force(depth: float) -> float:
    model = Fingertip(FingertipConfig(tier=E2E_TIER))
    s = None
    for _ in range(100):
        s = model.step(StageInput(depth=depth), 1e-3)
    assert s is not None
    return float(s.force[2])


def test_normal_force_follows_depth(drive: Driver) -> None:
    drive.reset()
    measured = []
    for depth in (0.5e-3, 1.0e-3, 1.5e-3):
        drive.command("depth", depth)
        drive.wait_sim(0.3)  # the stage needs < 0.1 s to get there
        fz = drive.forces(0.2)[:, 2].mean()
        want = expected_normal_force(depth)
        assert fz == pytest.approx(want, abs=0.03 + 0.03 * want), f"depth {depth} m"
        measured.append(fz)
    assert measured[0] > 0.05 and measured[0] < measured[1] < measured[2]


@pytest.fixture(scope="module")
def slide(drive: Driver) -> dict[str, Any]:
    """Press 1 mm, then slide at 5 mm/s for 2 s; what the node reported meanwhile."""
    drive.reset()
    drive.command("depth", 1.0e-3)
    drive.wait_sim(0.3)
    t0 = time.monotonic()
    drive.phase.wait_for(lambda ms: bool(ms) and ms[-1].data == 1, timeout=5.0, since=t0)  # caught up: pressed
    t0 = time.monotonic()
    drive.command("velocity", 5.0e-3)
    wrench = drive.wait_sim(2.0)
    ratio = [m.data for m in drive.ratio.since(t0)]
    phase = [m.data for m in drive.phase.since(t0)]
    drive.command("velocity", 0.0)
    return {
        "f": np.array([(m.wrench.force.x, m.wrench.force.y, m.wrench.force.z) for m in wrench]),
        "ratio": np.array(ratio),
        "phase": phase,
    }


def test_sliding_gives_friction_near_mu_fn(slide: dict[str, Any]) -> None:
    f = slide["f"]
    tail = f[-len(f) // 5 :]  # the last 0.4 s: gross slip
    mu = FingertipConfig().mu_kinetic
    assert np.mean(tail[:, 0]) < 0  # friction opposes the +x slide
    assert -np.mean(tail[:, 0]) / np.mean(tail[:, 2]) == pytest.approx(mu, rel=0.1)


def test_stick_ratio_falls_as_slip_spreads(slide: dict[str, Any]) -> None:
    r = slide["ratio"]
    assert r[0] > 0.95
    assert r[-1] < 0.1
    quarters = [np.mean(q) for q in np.array_split(r, 8)]
    assert all(a >= b - 0.02 for a, b in itertools.pairwise(quarters)), quarters
    seen = list(dict.fromkeys(slide["phase"]))
    assert seen[:3] == [1, 2, 3], seen  # stick -> partial slip -> gross slip


def test_point_cloud_fields_and_contents(ros: Ros, drive: Driver) -> None:
    drive.reset()
    drive.command("depth", 1.0e-3)
    drive.wait_sim(0.3)
    cloud = ros.collect(PointCloud2, f"{NS}/contact/nodes")
    try:
        msgs = cloud.wait_for(lambda ms: any(m.width > 0 for m in ms), timeout=5.0)
    finally:
        cloud.close()
    msg = next(m for m in msgs if m.width > 0)
    assert [f.name for f in msg.fields] == list(CLOUD_FIELDS)
    assert all(f.datatype == 7 and f.count == 1 for f in msg.fields)  # FLOAT32
    assert msg.point_step == 36 and msg.row_step == 36 * msg.width and msg.height == 1
    pts = np.frombuffer(bytes(msg.data), dtype=np.float32).reshape(msg.width, 9)
    assert np.all(np.isfinite(pts))
    assert set(np.unique(pts[:, 8])) <= {0.0, 1.0}
    assert np.all(pts[:, 3] >= 0)
    assert float(pts[:, 3].sum()) == pytest.approx(expected_normal_force(1.0e-3), rel=0.02)


def test_bad_command_is_refused_and_node_keeps_publishing(ros: Ros, drive: Driver) -> None:
    drive.reset()
    rosout = ros.collect(Log, "/rosout", QoSProfile(depth=100))
    t0 = time.monotonic()
    try:
        # the node's log reaches this process once /rosout has matched its publisher
        end = time.monotonic() + 30.0
        while not any(
            i.node_name == NS.strip("/") for i in ros.node.get_publishers_info_by_topic("/rosout")
        ) and time.monotonic() < end:
            time.sleep(0.02)
        before = int(drive.diagnostics(since=time.monotonic())["rejected_commands"])
        for kind, value in (("depth", math.nan), ("depth", math.inf), ("depth", 1.0)):
            drive.command(kind, value)
        # different topics have no mutual order: the depth commands are counted before the last one goes
        drive.diagnostics(since=0.0, until=lambda d: int(d["rejected_commands"]) >= before + 3)
        drive.command("velocity", 100.0)
        logs = rosout.wait_for(lambda ms: any("rejected" in m.msg for m in ms), timeout=5.0)
    finally:
        rosout.close()
    first = next(m.msg for m in logs if "rejected" in m.msg)
    assert "depth = nan" in first and "[" in first  # names the value and the admissible range
    f = drive.forces(0.3)
    assert len(f) > 50 and np.all(np.isfinite(f))
    assert np.all(np.abs(f[:, 2]) < 0.1)  # the stage did not move
    diag = drive.diagnostics(since=t0 + 1.2, until=lambda d: int(d["rejected_commands"]) >= 4)
    assert int(diag["rejected_commands"]) >= 4
    assert "velocity = 100" in diag["last_rejection"] and "stage.max_speed_x" in diag["last_rejection"]
    # the garbage collector's pauses beside the step times: counts per generation, the window's longest
    counts = [int(c) for c in diag["gc_collections"].split("/")]
    assert len(counts) == 3 and counts[0] > 0  # a node allocating messages at 1 kHz collects generation 0
    assert float(diag["gc_pause_max_ms"]) >= 0.0 and int(diag["gc_pause_max_generation"]) in (-1, 0, 1, 2)
    assert float(diag["gc_pause_total_ms"]) > 0.0
    assert float(diag["gc_start_collect_ms"]) > 0.0  # the full collection before the clock started


def test_bad_twist_and_load_are_refused_whole(ros: Ros, drive: Driver) -> None:
    """A twist or load with one bad component is one refused command; the node goes on and the stage did not move."""
    drive.reset()
    twist = ros.node.create_publisher(Twist, f"{NS}/cmd/twist", 10)
    load = ros.node.create_publisher(Wrench, f"{NS}/cmd/load", 10)
    try:
        before = drive.diagnostics(since=time.monotonic())
        twist.publish(Twist(linear=Vector3(x=1e-3, y=math.nan)))
        refused = int(before["rejected_commands"])
        drive.diagnostics(since=0.0, until=lambda d: int(d["rejected_commands"]) >= refused + 1)
        load.publish(Wrench(force=Vector3(x=0.1, y=500.0)))
        diag = drive.diagnostics(since=0.0, until=lambda d: int(d["rejected_commands"]) >= refused + 2)
    finally:
        ros.node.destroy_publisher(twist)
        ros.node.destroy_publisher(load)
    assert "load_y = 500" in diag["last_rejection"] and "stage.max_load" in diag["last_rejection"]
    received = int(diag["commands_received"]) - int(before["commands_received"])
    assert received == 2  # one each, not one per component
    f = drive.forces(0.2)
    assert len(f) > 20 and np.all(np.isfinite(f)) and np.all(np.abs(f) < 0.1)  # loadcell noise only


def _set(ros: Ros, name: str, value: object) -> Any:
    req = SetParameters.Request(parameters=[Parameter(name, value=value).to_parameter_msg()])
    return ros.call(SetParameters, f"{NS}/set_parameters", req).results[0]


def _get(ros: Ros, name: str) -> Any:
    resp = ros.call(GetParameters, f"{NS}/get_parameters", GetParameters.Request(names=[name]))
    return Parameter.from_parameter_msg(ParameterMsg(name=name, value=resp.values[0])).value


def test_parameter_changes_are_validated(ros: Ros, drive: Driver) -> None:
    r = _set(ros, "model.radius", -1.0)
    assert not r.successful and "model.radius" in r.reason and "Min: 0.0" in r.reason
    r = _set(ros, "model.mu_kinetic", 2.0)
    assert not r.successful and "mu_kinetic" in r.reason and "mu_static" in r.reason
    r = _set(ros, "rate", 2000)
    assert not r.successful and "read-only" in r.reason
    assert _get(ros, "model.mu_kinetic") == pytest.approx(0.8)
    r = _set(ros, "model.mu_kinetic", 0.5)  # accepted: the model is rebuilt between steps
    assert r.successful, r.reason
    assert _get(ros, "model.mu_kinetic") == pytest.approx(0.5)
    assert _set(ros, "model.mu_kinetic", 0.8).successful
    f = drive.forces(0.3)
    assert len(f) > 50 and np.all(np.isfinite(f))


def _at_depth(depth: float) -> Callable[[dict[str, str]], bool]:
    return lambda v: abs(float(v["stage_depth_m"]) - depth) < 1e-9


def test_tare_and_reset(ros: Ros, drive: Driver) -> None:
    drive.reset()
    drive.command("depth", 1.0e-3)
    # the stage there before the tare, however late this process hears the wrenches (a loaded run tared mid-press)
    drive.diagnostics(time.monotonic(), until=_at_depth(1.0e-3))
    drive.wait_sim(0.3)
    pressed = drive.forces(0.2)[:, 2].mean()
    resp = ros.call(Trigger, f"{NS}/tare", Trigger.Request())
    assert resp.success and "offset" in resp.message
    assert abs(drive.forces(0.2)[:, 2].mean()) < 0.05
    drive.reset()  # back to depth 0, tare cleared
    assert abs(drive.forces(0.2)[:, 2].mean()) < 0.05
    drive.command("depth", 1.0e-3)
    drive.diagnostics(time.monotonic(), until=_at_depth(1.0e-3))
    drive.wait_sim(0.3)
    assert drive.forces(0.2)[:, 2].mean() == pytest.approx(pressed, abs=0.05)
    drive.reset()


def test_record_service_writes_a_bag(ros: Ros, drive: Driver, fingertip: NodeProcess) -> None:
    resp = ros.call(SetBool, f"{NS}/record", SetBool.Request(data=True))
    assert resp.success, resp.message
    drive.command("depth", 0.5e-3)
    drive.wait_sim(0.3)
    resp = ros.call(SetBool, f"{NS}/record", SetBool.Request(data=False))
    assert resp.success, resp.message
    bag = Path(resp.message.split()[-1])
    assert (bag / "metadata.yaml").is_file() and list(bag.glob("*.mcap"))
    drive.reset()


def test_scenario_with_duration_exits_zero(start_node: Callable[..., Any], tmp_path: Path) -> None:
    params = {"scenario": "press_slide", "duration": 0.5, "model.tier": E2E_TIER}
    proc = start_node(params, tmp_path, name="fingertip_ci")
    try:
        code = proc.proc.wait(timeout=60)
    except subprocess.TimeoutExpired:
        proc.stop(signal.SIGKILL)
        raise
    assert code == 0, proc.log()
    bad = start_node({"scenario": "no_such_scene", "model.tier": E2E_TIER}, tmp_path, name="fingertip_bad")
    assert bad.proc.wait(timeout=60) == 2
    assert "no scene named 'no_such_scene'" in bad.log()


def test_ci_mode_fails_when_its_recording_fails(start_node: Callable[..., Any], tmp_path: Path) -> None:
    """A CI run that asked for a recording it could not make exits 4 naming why; record.path alone warns."""
    (tmp_path / "a_file").write_text("not a directory")
    ci = {"scenario": "press_slide", "duration": 0.3, "model.tier": E2E_TIER}
    bad = start_node({**ci, "record_on_start": "true", "record.path": str(tmp_path / "a_file" / "bag")}, tmp_path,
                     name="fingertip_norec")
    assert bad.proc.wait(timeout=180) == 4, bad.log()
    assert "cannot record to" in bad.log() and "a_file" in bad.log()
    quiet = start_node({**ci, "record.path": str(tmp_path / "bag")}, tmp_path, name="fingertip_pathonly")
    assert quiet.proc.wait(timeout=180) == 0, quiet.log()
    assert "record_on_start is false: nothing is recorded" in quiet.log()
    assert not (tmp_path / "bag").exists()


def test_depth_limit_refuses_a_deeper_scene_and_holds_force_control(start_node: Callable[..., Any],
                                                                   tmp_path: Path) -> None:
    """Issue 15 item 2 on the default surface tier: depth = R was accepted and then failed every step (exit 1);
    now the scene is refused at start-up naming the limit (exit 2), and a 1 N set-point on a tip too soft to
    carry it holds the stage at the limit with a warning and no fault (exit 0)."""
    deep, soft = tmp_path / "deep.yaml", tmp_path / "soft.yaml"
    deep.write_text("duration: 0.2\ntimeline:\n  - {t: 0.0, depth: 1.0e-2}\n")
    soft.write_text("duration: 0.8\ntimeline:\n  - {t: 0.0, normal_force: 1.0}\n")
    model = {"model.tier": "surface", "model.node_spacing": 0.5e-3}  # 0.5 mm: cheap at full depth
    bad = start_node({"scenario": str(deep), **model}, tmp_path, name="fingertip_deep")
    assert bad.proc.wait(timeout=180) == 2, bad.log()  # a cold numba cache compiles the surface kernels first
    assert "depth = 0.01 m is beyond the limit: must be in [-0.005, 0.0099] m (fingertip max depth)" in bad.log()
    held = start_node({"scenario": str(soft), "duration": 0.8, "model.youngs_modulus": 1000.0, **model}, tmp_path,
                      name="fingertip_soft")
    try:
        code = held.proc.wait(timeout=180)
    except subprocess.TimeoutExpired:
        held.stop(signal.SIGKILL)
        raise
    assert code == 0, held.log()
    assert "normal_force = 1 N not reached: the depth axis holds at its limit 0.0099 m" in held.log()
    assert "model unhealthy" not in held.log()


def test_sigterm_shuts_down_cleanly(ros: Ros, start_node: Callable[..., Any], tmp_path: Path) -> None:
    proc = start_node({"model.tier": E2E_TIER}, tmp_path, name="fingertip_term")
    proc.wait_for_first_wrench(ros)
    assert proc.stop(signal.SIGTERM) == 0, proc.log()
