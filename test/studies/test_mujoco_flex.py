"""MuJoCo's flexcomp fingertip: the mesh, a short stable run, and the bench section it writes (needs MuJoCo)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from fingertip_sim.cli import main
from fingertip_sim.model.timeseries import press_slide_profile
from fingertip_sim.studies import mujoco_flex


def test_hemisphere_mesh_is_conforming_and_pinned_at_the_top() -> None:
    scene = mujoco_flex.FlexScene(spacing=1e-3)
    pts, tets, pinned = mujoco_flex.hemisphere_mesh(scene)
    a, b, c, d = (pts[tets[:, i]] for i in range(4))
    volumes = np.einsum("ij,ij->i", np.cross(b - a, c - a), d - a) / 6.0
    assert np.all(np.abs(volumes) > 1e-15)  # no degenerate tetrahedron
    assert np.allclose(pts[pinned, 2], scene.radius)  # the flat top, where our cantilevers' roots are
    bottom = pts[: len(pinned)]
    assert np.allclose(bottom[:, 2], scene.radius - np.sqrt(scene.radius**2 - np.sum(bottom[:, :2] ** 2, axis=1)))


def test_flexcomp_scene_builds_and_steps_stably() -> None:
    pytest.importorskip("mujoco")
    profile = press_slide_profile(depth=1e-3, dt=1e-3, press_time=0.05, speed=5e-3, slide_distance=4.5e-3)
    scene = mujoco_flex.FlexScene(spacing=1e-3, integrator="discrete", mass_scale=100.0)
    result = mujoco_flex.run(profile[:60], scene)
    assert result.stable and result.steps == 60
    assert result.contact_vertices > 50 and result.normal_force > 0.0
    assert result.friction[-1] < 0.0  # friction opposes the +x slide
    assert all(0.0 <= s <= 1.0 for s in result.stick_by_cone + result.stick_by_speed)


def test_bench_mujoco_only_writes_the_flexcomp_rows(tmp_path: Path) -> None:
    pytest.importorskip("mujoco")
    assert main(["bench", "--quick", "--tiers", "lumped", "--out", str(tmp_path)]) == 0
    before = (tmp_path / "RESULTS.md").read_text()
    assert main(["bench", "--quick", "--mujoco-only", "--out", str(tmp_path)]) == 0
    text = (tmp_path / "RESULTS.md").read_text()
    assert "### MuJoCo's deformable: a flexcomp soft hemisphere" in text
    assert "| h=1mm dt=0.001s Newton/discrete" in text and "Partial slip on the same scene" in text
    # every section but MuJoCo's is the earlier run's, unchanged
    assert text.split("## Against MuJoCo")[0] == before.split("## Against MuJoCo")[0]
    # --render reproduces it from the stored results
    assert main(["bench", "--render", str(tmp_path / "results.json"), "--out", str(tmp_path / "again")]) == 0
    assert (tmp_path / "again" / "RESULTS.md").read_text() == text
