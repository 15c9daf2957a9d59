"""The frames' transform math (fingertip_sim.sim.frames), numerically, without ROS."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from fingertip_sim.model.config import FingertipConfig
from fingertip_sim.model.fingertip import Fingertip
from fingertip_sim.model.shapes import fingerpad_of
from fingertip_sim.model.state import StageInput
from fingertip_sim.sim.frames import (
    Transform,
    base_height,
    loadcell_to_fingertip,
    plate_to_loadcell,
    section_rotation,
)

ORIGIN = (0.0, 0.0, 0.0)


def test_loadcell_origin_in_plate_coordinates_round_tip() -> None:
    cfg = FingertipConfig()  # hemisphere, R = 10 mm, sensor_height = 5 mm
    tr = plate_to_loadcell(cfg, depth=1.0e-3, x=2.0e-3, theta=0.7)
    # base at R - depth = 9 mm above the plate, the sensor origin 5 mm above it: 14 mm, at the stage's x
    assert tr.apply(ORIGIN) == pytest.approx((2.0e-3, 0.0, 14.0e-3), abs=1e-15)
    assert tr.rotation == (0.0, 0.0, 0.0, 1.0)  # the loadcell does not turn with the orientation
    # a point 1 mm along the loadcell's +x is 1 mm along the plate's +x
    assert tr.apply((1.0e-3, 0.0, 0.0)) == pytest.approx((3.0e-3, 0.0, 14.0e-3), abs=1e-15)


def test_depth_lowers_and_slide_moves_the_loadcell() -> None:
    cfg = FingertipConfig()
    a = plate_to_loadcell(cfg, depth=0.0, x=0.0, theta=0.0).translation
    b = plate_to_loadcell(cfg, depth=2.0e-3, x=-3.0e-3, theta=0.0).translation
    assert b[2] - a[2] == pytest.approx(-2.0e-3)  # depth > 0 presses: the sensor comes down
    assert b[0] - a[0] == pytest.approx(-3.0e-3)


def test_fingerpad_base_is_its_axis_height_at_the_orientation() -> None:
    cfg = dataclasses.replace(FingertipConfig(), shape="fingerpad")
    theta = 0.6
    h = fingerpad_of(cfg, theta).axis_height
    assert base_height(cfg, theta) == h
    assert base_height(cfg, 0.0) == pytest.approx(cfg.fingerpad_minor)  # palm down: the semi-axis b
    tr = plate_to_loadcell(cfg, depth=1.0e-3, x=0.0, theta=theta)
    assert tr.apply(ORIGIN)[2] == pytest.approx(h - 1.0e-3 + cfg.sensor_height)


def test_fingertip_frame_rolls_by_the_section_angle() -> None:
    cfg = dataclasses.replace(FingertipConfig(), shape="fingerpad")
    theta = 0.6
    phi = math.atan2(cfg.fingerpad_minor * math.sin(theta), cfg.fingerpad_major * math.cos(theta))
    assert section_rotation(cfg, theta) == pytest.approx(phi)
    assert section_rotation(FingertipConfig(), theta) == theta  # round tips: phi = theta
    tip = loadcell_to_fingertip(cfg, theta)
    assert tip.apply(ORIGIN) == pytest.approx((0.0, 0.0, -cfg.sensor_height))
    q = np.array(tip.rotation)
    assert np.linalg.norm(q) == pytest.approx(1.0)
    # the section's u axis, u = cos(phi) X - sin(phi) Z (fingerpad.py), as the frame's x axis
    ux, _, uz = Transform(ORIGIN, tip.rotation).apply((1.0, 0.0, 0.0))
    assert (ux, uz) == pytest.approx((math.cos(phi), -math.sin(phi)))
    vx, _, vz = Transform(ORIGIN, tip.rotation).apply((0.0, 0.0, 1.0))
    assert (vx, vz) == pytest.approx((math.sin(phi), math.cos(phi)))


def test_chain_puts_the_fingertip_base_at_h_minus_depth() -> None:
    cfg = FingertipConfig()
    chain = plate_to_loadcell(cfg, depth=1.5e-3, x=4.0e-3, theta=0.3).then(loadcell_to_fingertip(cfg, 0.3))
    assert chain.apply(ORIGIN) == pytest.approx((4.0e-3, 0.0, cfg.radius - 1.5e-3), abs=1e-15)
    assert chain.rotation == pytest.approx(loadcell_to_fingertip(cfg, 0.3).rotation)


def test_model_moment_is_about_the_loadcell_origin() -> None:
    """The bundle tier's moment equals the nodes' forces' moment about the frame's loadcell origin."""
    cfg = dataclasses.replace(FingertipConfig(), tier="bundle", node_spacing=0.5e-3)
    model = Fingertip(cfg)
    x, v, dt, depth = 0.0, 5.0e-3, 1.0e-3, 1.0e-3
    for _ in range(200):  # slide: tangential forces, whose moment depends on the origin's height
        x += v * dt
        state = model.step(StageInput(depth=depth, x=x, y=0.0, vx=v, vy=0.0, theta=0.0), dt)
    nodes = state.nodes
    assert nodes is not None and len(nodes.normal_force) > 0
    origin = np.array(plate_to_loadcell(cfg, depth, x, 0.0).apply(ORIGIN))
    forces = np.column_stack([nodes.friction_force, nodes.normal_force])
    moment = np.cross(nodes.position - origin, forces).sum(axis=0)
    assert abs(state.force[0]) > 0.1  # the test is not trivial: friction acts below the origin
    np.testing.assert_allclose(state.moment, moment, rtol=1e-9, atol=1e-12)


def test_the_loadcell_turns_with_the_yaw_and_moves_with_y() -> None:
    cfg = FingertipConfig()
    tr = plate_to_loadcell(cfg, depth=1.0e-3, x=1.0e-3, theta=0.0, y=2.0e-3, yaw=math.pi / 2)
    assert tr.translation[:2] == (1.0e-3, 2.0e-3)
    # a point on the loadcell's x axis lies along the plate's y after a quarter turn
    px, py, _ = tr.apply((1.0, 0.0, 0.0))
    assert (px - 1.0e-3, py - 2.0e-3) == pytest.approx((0.0, 1.0), abs=1e-12)
