"""The grasp controller example against the node (issue 16): a load rising past mu N on a held plate.

Two fingertip nodes play ``rising_load`` side by side, each with a ``grasp_controller`` process found the way
``ros2 run`` finds it; one controller is enabled, the other only listens. With the controller the plate
creeps, never reaches gross slip and stops; without it the same load makes the plate slide away. Judged
from each node's ``~/contact/phase`` and ``~/joint_states`` (the plate's joints), in simulated time.
"""

# rclpy's public API is only partly annotated.
# mypy: disable-error-code="no-untyped-call"
from __future__ import annotations

import math
import subprocess
from pathlib import Path
from typing import Any

import pytest
from sensor_msgs.msg import JointState
from std_msgs.msg import UInt8

from fingertip_sim.model.state import Phase
from fingertip_sim.ros.demo import node_executable
from fingertip_sim.ros.joints import JOINT_NAMES

Ros = NodeProcess = Any  # conftest.Ros, conftest.NodeProcess
E2E_TIER = "bundle"  # as conftest.E2E_TIER
SCENE_S = 6.0
LOAD_START_S = 1.2  # rising_load.yaml: the load starts here
PLATE_X = JOINT_NAMES.index("plate_x")  # in position and velocity alike


def _stamp(msg: Any) -> float:
    return msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9


def test_the_controller_holds_what_slides_without_it(ros: Ros, start_node: Any, tmp_path: Path) -> None:
    runs: dict[bool, tuple[NodeProcess, subprocess.Popen[bytes], Any, Any]] = {}
    for enabled in (True, False):
        name = f"grasp_{'on' if enabled else 'off'}"
        phases = ros.collect(UInt8, f"/{name}/contact/phase")
        joints = ros.collect(JointState, f"/{name}/joint_states")
        # half real time: a controller in the loop gets twice the wall time per step on a loaded machine (docs/node.md)
        node = start_node({"model.tier": E2E_TIER, "scenario": "rising_load", "duration": SCENE_S,
                           "wrench_rate": 250, "start_wait": 60.0, "real_time_factor": 0.5}, tmp_path, name=name)
        log = (tmp_path / f"{name}_controller.log").open("w")
        controller = subprocess.Popen(
            [node_executable("grasp_controller"), "--ros-args", "-r", f"__node:=controller_{name}",
             "-p", f"fingertip:=/{name}", "-p", f"enabled:={str(enabled).lower()}"],
            stdout=log, stderr=subprocess.STDOUT,
        )
        runs[enabled] = (node, controller, phases, joints)
    try:
        for enabled, (node, _, _, _) in runs.items():
            assert node.proc.wait(timeout=300) == 0, f"controller {enabled}: node failed\n{node.log()}"
        outcome = {}
        for enabled, (_, controller, phases, joints) in runs.items():
            assert controller.poll() is None, f"the controller ({enabled}) exited early: {controller.returncode}"
            states = [m for m in joints.since(0.0) if _stamp(m) > LOAD_START_S]
            assert states, "no joint states during the load"
            assert list(states[0].name) == list(JOINT_NAMES)
            seen = {int(m.data) for m in phases.since(0.0)}
            last = states[-1]
            outcome[enabled] = (seen, abs(last.position[PLATE_X]), abs(last.velocity[PLATE_X]), _stamp(last))
        held_phases, held_x, held_v, held_t = outcome[True]
        free_phases, free_x, _, _ = outcome[False]
        assert held_t > SCENE_S - 0.5, f"the joint states stop at t = {held_t:g} s"
        # with the controller: partial slip at most, and the plate comes to rest after a creep
        assert int(Phase.GROSS_SLIP) not in held_phases, f"phases seen with the controller: {held_phases}"
        assert int(Phase.PARTIAL_SLIP) in held_phases, "the load should make the contact creep"
        assert held_v < 1e-4, f"the held plate still moves at {held_v:g} m/s at the end"
        assert held_x < 0.02, f"the held plate crept {held_x:g} m"
        # without: the same load slides the plate away (to the slide's travel, far beyond any creep)
        assert int(Phase.GROSS_SLIP) in free_phases, f"phases seen without the controller: {free_phases}"
        assert free_x > 5 * held_x and free_x > 0.02, (free_x, held_x)
    finally:
        for _, controller, phases, joints in runs.values():
            controller.terminate()
            try:
                controller.wait(timeout=30)
            except subprocess.TimeoutExpired:  # never mask the test's own failure with the clean-up's
                controller.kill()
                controller.wait()
            phases.close()
            joints.close()


def test_the_controller_refuses_bad_parameters_by_name() -> None:
    """An integer gain is fine; a NaN period or a text gain exits 2 naming the value (no traceback)."""
    exe = node_executable("grasp_controller")
    for args, word in ((["-p", "command_period:=.nan"], "command_period = nan"), (["-p", "gain:=abc"], "gain = 'abc'")):
        done = subprocess.run([exe, "--ros-args", *args], capture_output=True, text=True, timeout=60)
        assert done.returncode == 2 and word in done.stderr and "Traceback" not in done.stderr, done.stderr


def test_the_law_raises_the_grip_only_below_its_target() -> None:
    from fingertip_sim.ros.grasp_controller import GraspLaw

    law = GraspLaw(0.6, 50.0, 1.0, 3.0)
    assert law.update(0.0, 0.2) == 1.0  # no time has passed
    assert law.update(0.1, 0.2) == pytest.approx(1.0 + 50.0 * 0.4 * 0.1)
    assert law.update(0.2, 0.9) == pytest.approx(3.0)  # above its target: held, never lowered
    assert law.update(10.0, 0.0) == 3.0  # capped at max_force
    assert law.update(11.0, math.nan) == 3.0
    with pytest.raises(ValueError, match="target_stick_ratio = 2"):
        GraspLaw(2.0, 50.0, 1.0, 3.0)
