"""The planar axes of the stage (issue 16): twist in velocity mode, a free plate under a load in load mode.

Load mode on the default hemisphere (1 N grip, mu N = 0.8 N): below the friction limit the plate creeps and
stops with part of the contact stuck; above it the plate slides faster and faster; the load's work always
covers the plate's kinetic and the fingertip's elastic energy. Bad input is refused naming value and limit.
"""

from __future__ import annotations

import dataclasses
import math
from types import SimpleNamespace
from typing import Any

import numpy as np
import pytest

from fingertip_sim.model.config import FingertipConfig
from fingertip_sim.model.params import ConfigError
from fingertip_sim.model.state import ContactState, Phase
from fingertip_sim.sim.command_intake import CommandIntake
from fingertip_sim.sim.loadcell import LoadcellConfig
from fingertip_sim.sim.pipeline import Pipeline
from fingertip_sim.sim.scene import RAMP_STEP, SceneError, parse_scene
from fingertip_sim.sim.stage import CommandError, PlanarMode, Stage, StageConfig

SPACING = 0.5e-3  # a coarse bundle: the stage's behaviour, not the mesh, is under test


def pipeline(stage: StageConfig | None = None, tier: str = "bundle", **model: Any) -> Pipeline:
    return Pipeline({
        "": SimpleNamespace(rate=1000, wrench_rate=1000, cloud_rate=100),
        "model.": FingertipConfig(tier=tier, node_spacing=SPACING, **model).validated(),
        "stage.": stage or StageConfig(),
        "loadcell.": LoadcellConfig(),
    })


def grip(pipe: Pipeline, force: float = 1.0) -> ContactState:
    pipe.command("normal_force", force)
    for _ in range(1500):
        state = pipe.step()
    assert state.force[2] == pytest.approx(force, rel=1e-3)
    return state


def run(pipe: Pipeline, seconds: float) -> list[tuple[ContactState, Any]]:
    out = []
    for _ in range(round(seconds / pipe.dt)):
        state = pipe.step()
        assert not pipe.fault, pipe.fault
        out.append((state, pipe.stage.state))
    return out


def ramp_load(pipe: Pipeline, kind: str, value: float, seconds: float) -> list[tuple[ContactState, Any]]:
    out = []
    n = round(seconds / 0.01)
    for j in range(1, n + 1):
        pipe.command(kind, value * j / n)
        out += run(pipe, 0.01)
    return out


@pytest.mark.parametrize(("kind", "axis"), [("load_x", 0), ("load_y", 1)])
def test_a_load_below_the_limit_creeps_and_stops(kind: str, axis: int) -> None:
    pipe = pipeline()
    grip(pipe)
    ramp_load(pipe, kind, 0.5, 0.5)
    assert pipe.stage.planar_mode == PlanarMode.LOAD
    settled = run(pipe, 2.5)
    state, stage = settled[-1]
    plate = (stage.plate_x, stage.plate_y)
    speed = math.hypot(stage.plate_vx, stage.plate_vy)
    assert speed < 1e-5, f"the plate still moves at {speed:g} m/s"
    assert 0.0 < plate[axis] < 5e-3 and abs(plate[1 - axis]) < 1e-9, plate
    assert state.force[axis] == pytest.approx(0.5, rel=1e-3)  # the contact holds the load
    assert state.stick_ratio > 0.0 and state.phase != Phase.GROSS_SLIP
    assert not pipe.stage.planar_limit


def test_a_load_above_the_limit_slides_faster_and_faster() -> None:
    pipe = pipeline(dataclasses.replace(StageConfig(), plate_mass=2.0))  # under the speed limit for 0.2 s
    grip(pipe)
    pipe.command("load_x", 1.2)
    out = run(pipe, 0.2)
    speeds = [st.plate_vx for _, st in out]
    assert out[-1][0].phase == Phase.GROSS_SLIP
    assert speeds[-1] > speeds[len(speeds) // 2] > speeds[len(speeds) // 4] > 0.0
    # friction at gross slip: the mu N of the tier, the rest accelerates the plate
    assert abs(out[-1][0].force[0]) < 1.2


def test_the_load_never_creates_energy() -> None:
    """Depth held by position: the load's work on the plate covers kinetic + elastic energy, step by step."""
    pipe = pipeline()
    pipe.command("depth", 1e-3)
    prev_state = run(pipe, 1.0)[-1][0]
    energy0 = prev_state.elastic_energy
    work = 0.0
    x_prev = 0.0
    for value in (0.3, 0.9, -0.9, 0.2):  # below, above (slides), reversed, held
        pipe.command("load_x", value)
        for state, st in run(pipe, 0.25):
            work += value * (st.plate_x - x_prev)
            x_prev = st.plate_x
            energy = 0.5 * pipe.stage.config.plate_mass * st.plate_vx**2 + state.elastic_energy - energy0
            assert energy <= work + 1e-6 * abs(work) + 1e-9, (value, energy, work)


def test_a_slide_along_any_direction_gives_the_same_friction() -> None:
    """Velocity mode: the oblique twist's friction is the x slide's, rotated (the bundle is axisymmetric)."""
    forces = {}
    for angle in (0.0, math.radians(45.0), math.radians(120.0)):
        pipe = pipeline()
        grip(pipe)
        pipe.command("velocity", 5e-3 * math.cos(angle))
        pipe.command("velocity_y", 5e-3 * math.sin(angle))
        out = run(pipe, 0.5)
        forces[angle] = np.array([s.force[:2] for s, _ in out])
    ref = forces[0.0]
    for angle, f in forces.items():
        c, s = math.cos(angle), math.sin(angle)
        along = f[:, 0] * c + f[:, 1] * s
        across = -f[:, 0] * s + f[:, 1] * c
        scale = float(np.abs(ref[:, 0]).max())
        assert np.abs(along - ref[:, 0]).max() < 2e-2 * scale, angle  # mesh anisotropy of the coarse bundle
        assert np.abs(across).max() < 2e-2 * scale, angle


def test_switching_modes_clamps_and_frees_the_plate() -> None:
    pipe = pipeline()
    grip(pipe)
    pipe.command("velocity", 2e-3)
    run(pipe, 0.2)
    pipe.command("load_y", 0.2)  # load mode: the stage brakes, the other load components are zero
    st = pipe.stage.state
    assert st.planar_mode == PlanarMode.LOAD and st.velocity_target == 0.0 and st.load == (0.0, 0.2, 0.0)
    run(pipe, 0.5)
    assert pipe.stage.state.vx == 0.0 and pipe.stage.state.plate_y > 0.0
    pipe.command("velocity", 0.0)  # velocity mode: the plate is clamped where it is
    held = pipe.stage.state.plate_y
    run(pipe, 0.2)
    st = pipe.stage.state
    assert st.planar_mode == PlanarMode.VELOCITY and st.plate_y == held and st.plate_vy == 0.0 and st.load == (0, 0, 0)
    pipe.reset()
    assert pipe.stage.state.plate_y == 0.0 and pipe.stage.planar_mode == PlanarMode.VELOCITY


def test_the_plate_stops_at_the_travel_and_says_so() -> None:
    pipe = pipeline(dataclasses.replace(StageConfig(), travel_x=2e-3))
    grip(pipe)
    pipe.command("load_x", 2.0)
    notices = []
    for _ in range(500):
        pipe.step()
        if pipe.notice:
            notices.append(pipe.notice)
    assert pipe.stage.state.plate_x == pytest.approx(2e-3) and pipe.stage.state.plate_vx == 0.0
    # said as each limit takes hold: the speed limit first, then the travel
    assert 1 <= len(notices) <= 3 and "travel_x" in notices[-1], notices


@pytest.mark.parametrize(("kind", "value", "words"), [
    ("load_x", math.nan, ["load_x", "nan", "50"]),
    ("load_y", 60.0, ["load_y = 60", "stage.max_load"]),
    ("load_torque", -2.0, ["load_torque = -2", "stage.max_load_torque"]),
    ("velocity_y", 0.1, ["velocity_y = 0.1", "stage.max_speed_y"]),
    ("yaw_rate", math.inf, ["yaw_rate", "inf"]),
])
def test_bad_planar_commands_are_refused_by_name(kind: str, value: float, words: list[str]) -> None:
    stage = Stage()
    with pytest.raises(CommandError) as e:
        stage.command(kind, value)
    for w in words:
        assert w in str(e.value)
    assert stage.planar_mode == PlanarMode.VELOCITY and stage.state.load == (0.0, 0.0, 0.0)


def test_a_tier_without_yaw_refuses_a_twist_and_a_torque_naming_why() -> None:
    stage = Stage(yaw_refusal="tier 'x' does not model yaw")
    for kind in ("yaw_rate", "load_torque"):
        with pytest.raises(CommandError, match="does not model yaw"):
            stage.command(kind, 0.1)
        stage.command(kind, 0.0)


def test_a_plate_too_light_for_the_step_refuses_load_mode_only() -> None:
    """Velocity mode runs whatever the plate; a load command on a plate too light for the explicit coupling is
    refused naming the mass and the lightest stable one (the yaw's about the plate's reference point, where the
    axis may sit up to the slide's travel away)."""
    light = pipeline(dataclasses.replace(StageConfig(), plate_mass=1e-3))
    light.command("velocity", 1e-3)  # no load: fine
    with pytest.raises(CommandError, match=r"load_x = 0.1 N refused, no load mode: stage.plate_mass = 0.001 kg is "
                                           r"below .* kg"):
        light.command("load_x", 0.1)
    k_xy, k_yaw = light.model.stuck_stiffness()  # type: ignore[attr-defined]
    arm2 = 2 * 0.075**2
    lightest = 1e-6 * (k_yaw + k_xy * arm2)
    ok = pipeline(dataclasses.replace(StageConfig(), plate_yaw_inertia=1.01 * lightest))
    ok.command("load_torque", 1e-4)
    tilted = pipeline(dataclasses.replace(StageConfig(), plate_yaw_inertia=0.99 * lightest))
    with pytest.raises(CommandError, match=r"stage\.plate_yaw_inertia"):
        tilted.command("load_torque", 1e-4)
    with pytest.raises(ConfigError, match="plate_mass"):
        StageConfig(plate_mass=-1.0).validated()
    # a shape without yaw holds the plate's yaw, so its inertia does not matter
    pipeline(dataclasses.replace(StageConfig(), plate_yaw_inertia=1e-7), shape="cylinder").command("load_x", 0.1)


def test_making_the_plate_too_light_in_load_mode_clamps_it_and_says_so() -> None:
    pipe = pipeline()
    grip(pipe)
    pipe.command("load_x", 0.2)
    run(pipe, 0.1)
    configs = dict(pipe.configs)
    configs["stage."] = dataclasses.replace(configs["stage."], plate_mass=1e-3)
    pipe.apply_configs(configs)
    pipe.step()
    assert pipe.stage.planar_mode == PlanarMode.VELOCITY and "load mode ended" in pipe.notice
    assert "plate_mass = 0.001" in pipe.notice


def test_the_stuck_stiffness_is_what_the_contact_shows() -> None:
    """``Fingertip.stuck_stiffness`` against a small shift of the stuck contact at full depth (bundle, surface)."""
    from fingertip_sim.model.fingertip import Fingertip
    from fingertip_sim.model.state import StageInput

    for tier in ("bundle", "surface"):
        model = Fingertip(FingertipConfig(tier=tier, node_spacing=SPACING))
        d, shift = model.max_depth, 1e-7
        rest = model.step(StageInput(depth=d), 1e-3)
        moved = model.step(StageInput(depth=d, x=shift, vx=shift / 1e-3), 1e-3)
        k_xy, _ = model.stuck_stiffness()
        assert abs(moved.force[0] - rest.force[0]) / shift == pytest.approx(k_xy, rel=1e-6), tier


def test_the_torque_moves_to_the_plates_reference_point() -> None:
    """The axis 3 mm off the plate's reference point (a slide in x, then load mode): a pure +y load turns the plate
    clockwise (the contact's force acts 3 mm along +x), the rotating-frame term keeps the relative velocity the
    time derivative of the relative pose."""
    pipe = pipeline()
    grip(pipe)
    pipe.command("velocity", 5e-3)
    run(pipe, 0.65)
    pipe.command("velocity", 0.0)
    run(pipe, 0.3)
    assert pipe.stage.state.x > 2e-3
    pipe.command("load_y", 0.3)
    out = run(pipe, 0.4)
    st = out[-1][1]
    assert st.plate_y > 0.0 and st.plate_yaw < 0.0, (st.plate_y, st.plate_yaw)
    # finite differences of the model's input (the relative pose) against its reported rates
    inputs = []
    for _ in range(3):
        pipe.step()
        inputs.append(pipe.stage.input)
    a, b, c = inputs
    dt = pipe.dt
    for pos, vel in (("x", "vx"), ("y", "vy"), ("psi", "omega")):
        fd = (getattr(c, pos) - getattr(a, pos)) / (2 * dt)
        assert getattr(b, vel) == pytest.approx(fd, rel=0.05, abs=1e-9), pos


def test_velocity_mode_leaves_the_model_as_a_bare_run_would() -> None:
    """The pipeline adds nothing to the model in velocity mode: press_slide through the pipeline, and the same stage
    inputs into a fresh model given the same warm-up, give bit-identical wrenches (nothing else steps the model
    before the clock starts: the surface tier's reset keeps some solver warm-start state, so any extra step would
    show here)."""
    from fingertip_sim.model.fingertip import Fingertip
    from fingertip_sim.sim.pipeline import _warm_up
    from fingertip_sim.sim.scene import ScenePlayer, load_scene

    for tier in ("bundle", "surface"):
        pipe = pipeline(tier=tier)
        player = ScenePlayer(load_scene("press_slide"))
        inputs, forces = [], []
        for _ in range(3000):
            for ev in player.due(pipe.sim_ns * 1e-9):
                pipe.command(ev.kind, ev.value)
            state = pipe.step()
            inputs.append(pipe.stage.input)
            forces.append((*state.force, *state.moment))
        bare = Fingertip(FingertipConfig(tier=tier, node_spacing=SPACING))
        _warm_up(bare, pipe.dt)
        again = [(*s.force, *s.moment) for s in (bare.step(i, pipe.dt) for i in inputs)]
        assert again == forces, tier


def test_a_twist_is_one_command_all_or_nothing() -> None:
    intake = CommandIntake(Stage().check)
    assert intake.offer_parts("twist", (1e-3, 2e-3, 0.1), 1, 1) is None
    error = intake.offer_parts("twist", (1e-3, math.nan, 0.0), 2, 2)
    assert error is not None and "velocity_y" in str(error)
    assert intake.offer_parts("load", (0.1, 0.0, 0.0), 3, 3) is None
    assert (intake.received, intake.rejected) == (3, 1)
    due = intake.take()
    assert [c.commands for c in due] == [
        (("velocity", 1e-3), ("velocity_y", 2e-3), ("yaw_rate", 0.1)),
        (("load_x", 0.1), ("load_y", 0.0), ("load_torque", 0.0)),
    ]


def test_scenes_take_twist_load_and_ramps() -> None:
    scene = parse_scene({"duration": 2.0, "timeline": [
        {"t": 0.0, "twist": {"x": 1e-3, "yaw": 0.1}},
        {"t": 0.5, "load": {"x": 1.0}, "ramp": 0.1},
        {"t": 0.55, "depth": 1e-3},
    ]})
    kinds = [(e.t, e.kind, e.value) for e in scene.events]
    assert kinds[:3] == [(0.0, "velocity", 1e-3), (0.0, "velocity_y", 0.0), (0.0, "yaw_rate", 0.1)]
    load_x = [(t, v) for t, k, v in kinds if k == "load_x"]
    assert len(load_x) == round(0.1 / RAMP_STEP) and load_x[-1] == pytest.approx((0.6, 1.0))
    assert load_x[0] == pytest.approx((0.5 + RAMP_STEP, 1.0 * RAMP_STEP / 0.1))
    assert [t for t, _, _ in kinds] == sorted(t for t, _, _ in kinds)
    assert ("depth" in [k for _, k, _ in kinds])
    with pytest.raises(SceneError, match="unknown fields"):
        parse_scene({"duration": 1.0, "timeline": [{"t": 0.0, "twist": {"z": 1.0}}]})
    with pytest.raises(SceneError, match="ramp = 2 s"):
        parse_scene({"duration": 1.0, "timeline": [{"t": 0.0, "load": {"x": 1.0}, "ramp": 2.0}]})


def test_offline_runs_hold_the_plate_like_the_node() -> None:
    """``fingertip-sim simulate`` feeds the wrench back to the held plate: hold_load holds, slip_load slides."""
    from fingertip_sim.sim.offline import run_scene
    from fingertip_sim.sim.scene import load_scene

    config = FingertipConfig(tier="bundle", node_spacing=SPACING).validated()
    held = run_scene(config, load_scene("hold_load"), dt=1e-3)
    slid = run_scene(config, load_scene("slip_load"), dt=1e-3)
    assert held.force[-1, 0] == pytest.approx(0.5, rel=1e-3) and held.phase[-1] != Phase.GROSS_SLIP
    assert int(Phase.GROSS_SLIP) in set(slid.phase.tolist())
    with pytest.raises(SceneError, match="plate_mass"):
        run_scene(config, load_scene("hold_load"), dt=1e-3, stage_config=StageConfig(plate_mass=1e-3))


def test_a_combined_shear_and_twist_below_the_limit_settles() -> None:
    """Shear and torsion on the held plate together, both well inside the friction capacity: it creeps in x and
    yaw, then stops with part of the contact stuck; raised far beyond it, the plate slides off."""
    pipe = pipeline()
    state = grip(pipe)
    radius = math.sqrt(state.contact_area / math.pi)
    ramp_load(pipe, "load_x", 0.3, 0.3)
    ramp_load(pipe, "load_torque", 0.2 * radius, 0.3)  # N m: a fifth of mu N a's order, with 0.3 N of shear
    settled = run(pipe, 5.0)
    state, st = settled[-1]
    peak = max(abs(s.plate_yaw_rate) for _, s in settled)
    # the yaw rings down (damping ratio ~0.3 at the default yaw damping and inertia): a thousandth of its peak
    assert abs(st.plate_vx) < 1e-5 and abs(st.plate_yaw_rate) < 2e-3 * peak, (st.plate_vx, st.plate_yaw_rate, peak)
    assert st.plate_x > 0.0 and st.plate_yaw > 0.0
    assert state.stick_ratio > 0.0 and state.phase != Phase.GROSS_SLIP
    assert state.torque_z == pytest.approx(0.2 * radius, rel=1e-2)
    pipe.command("load_x", 1.5)
    out = run(pipe, 0.2)
    assert out[-1][0].phase == Phase.GROSS_SLIP and out[-1][1].plate_vx > 1e3 * abs(st.plate_vx)


def test_the_wrench_is_in_the_loadcells_axes_when_the_stage_yaws() -> None:
    """/tf turns the loadcell with the stage's yaw, so the wrench must be turned too: slid along +x at a yaw of
    ~0.5 rad, the friction (plate axes: -x) reads as R(-psi) (-x) in the loadcell's axes."""
    pipe = pipeline()
    grip(pipe)
    pipe.command("yaw_rate", 1.0)
    run(pipe, 0.5)
    pipe.command("yaw_rate", 0.0)
    run(pipe, 0.5)
    pipe.command("velocity", 5e-3)
    run(pipe, 0.5)
    psi = pipe.stage.input.psi
    assert psi > 0.4
    state, reading = pipe.state, pipe.reading
    assert reading is not None and state.force[0] < -0.5
    c, s = math.cos(psi), math.sin(psi)
    expected = (c * state.force[0] + s * state.force[1], -s * state.force[0] + c * state.force[1])
    assert tuple(reading.force[:2]) == pytest.approx(expected, abs=0.05)  # the loadcell's resolution and noise
    assert reading.force[1] > 0.2  # -x friction seen from axes turned counter-clockwise


def test_a_later_command_cuts_a_running_ramp_short() -> None:
    scene = parse_scene({"duration": 5.0, "timeline": [
        {"t": 1.0, "load": {"x": 1.5}, "ramp": 3.0},
        {"t": 2.0, "load": {"x": 0.0}},
        {"t": 3.0, "load": {"x": 1.0}, "ramp": 1.0},
    ]})
    load_x = [(e.t, e.value) for e in scene.events if e.kind == "load_x"]
    before = [v for t, v in load_x if t <= 2.0]
    assert before[-1] == 0.0 and max(before) == pytest.approx(0.5)  # the ramp reached 0.5 N by t = 2 s, then 0
    assert all(t <= 2.0 or t > 3.0 for t, _ in load_x)  # nothing of the first ramp after t = 2 s
    after = [v for t, v in load_x if t > 3.0]
    assert after[0] == pytest.approx(1.0 * RAMP_STEP) and after[-1] == 1.0  # from the 0 in force at t = 3 s
