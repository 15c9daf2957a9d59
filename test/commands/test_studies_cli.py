"""The study commands produce their tables and figures (quick matrices; the committed results are full runs)."""

from __future__ import annotations

from pathlib import Path

import pytest

from fingertip_sim.cli import main
from fingertip_sim.studies import tradeoff


def test_bench_quick_writes_table_and_plots(tmp_path: Path) -> None:
    assert main(["bench", "--quick", "--tiers", "lumped,bundle", "--out", str(tmp_path)]) == 0
    text = (tmp_path / "RESULTS.md").read_text()
    for heading in ("## hemisphere", "## cylinder", "Against MuJoCo", "contact-node count", "Ho & Hirai's C++"):
        assert heading in text
    assert "| bundle | 0.5 |" in text
    for png in ("pareto_hemisphere.png", "pareto_cylinder.png", "scaling.png"):
        assert (tmp_path / png).stat().st_size > 5000


def test_bench_yaw_cost_replaces_only_its_section(tmp_path: Path) -> None:
    """``--yaw-cost`` measures no sweep: it writes the yaw-cost table into RESULTS.md, keeps the rest, and a second
    run replaces that section instead of adding one."""
    before = "# Speed-accuracy trade\nthe sweep's text\n\n## Cost against node count\nrows\n"
    (tmp_path / "RESULTS.md").write_text(before)
    for _ in range(2):
        assert main(["bench", "--yaw-cost", "--quick", "--tiers", "lumped,bundle", "--out", str(tmp_path)]) == 0
    text = (tmp_path / "RESULTS.md").read_text()
    assert text.startswith("# Speed-accuracy trade\nthe sweep's text\n") and "## Cost against node count\nrows" in text
    assert text.count("## Cost of yaw") == 1
    assert "`fingertip-sim bench --yaw-cost --quick --tiers lumped,bundle`" in text
    assert "load average" in text
    for tier in ("lumped", "bundle"):
        for motion in ("no yaw", "held at psi = 0.1 rad", "twisting at 1 rad/s"):
            assert f"| {tier} | {motion} | 949 |" in text


def test_pareto_front() -> None:
    pts = [(1.0, 0.5), (2.0, 0.1), (3.0, 0.2), (0.5, 0.9), (2.0, 0.05)]
    assert tradeoff.pareto_front(pts) == [3, 0, 4]


def test_relative_l2_interpolates_onto_reference_grid() -> None:
    import numpy as np

    t_ref = np.linspace(0.0, 1.0, 101)
    t = np.linspace(0.0, 1.0, 11)
    assert tradeoff.relative_l2(t, 2.0 * t, t_ref, 2.0 * t_ref) < 1e-12
    assert abs(tradeoff.relative_l2(t, 1.1 * t, t_ref, t_ref) - 0.1) < 1e-12


def test_bench_quick_shows_the_surface_tolerance_trade(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """The surface tier's rows name their solve tolerance; the target row is the tier at its default."""
    assert main(["bench", "--quick", "--tiers", "surface", "--out", str(tmp_path)]) == 0
    text = (tmp_path / "RESULTS.md").read_text()
    assert "| surface | 1 | 0.001 | 0.0001 |" in text and "| surface | 0.5 | 0.001 | 0.001 (default) |" in text
    assert "tol=1e-06" in text  # the reference is solved tighter than any variant
    assert "`surface` at `surface_tolerance` 0.001" in text
    # --render rewrites the same table from the run's results.json (thread count included: the run's, not ours)
    monkeypatch.delenv("NUMBA_NUM_THREADS", raising=False)
    assert main(["bench", "--render", str(tmp_path / "results.json"), "--out", str(tmp_path / "again")]) == 0
    assert (tmp_path / "again" / "RESULTS.md").read_text() == text


def test_a_full_bench_keeps_the_stored_flexcomp_section_marked_as_carried_over(tmp_path: Path) -> None:
    import json

    from fingertip_sim.commands.bench import stored_flex

    assert stored_flex(tmp_path) is None  # nothing stored yet
    flex = {"rows": [], "ours_partial_slip": {}, "elapsed_s": 3192.0, "load": [3.37, 2.24], "quick": False}
    (tmp_path / "results.json").write_text(json.dumps({"mujoco_flex": flex}))
    assert stored_flex(tmp_path) == {**flex, "carried_over": True}
    (tmp_path / "results.json").write_text(json.dumps({"mujoco_flex": {**flex, "quick": True}}))
    assert stored_flex(tmp_path) is None  # a --quick section is a test's, not one to keep
