"""Calibration: the normal-loading forward model, the bounded simplex fit, the measurement CSV and the ROS YAML."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest
import yaml

from fingertip_sim import calibration as cal
from fingertip_sim.cli import main
from fingertip_sim.model.config import FingertipConfig
from fingertip_sim.model.params import ConfigError

REFERENCE = Path(__file__).resolve().parents[1] / "data" / "reference"
LAWS = REFERENCE / "seed001_power_laws.csv"
needs_reference = pytest.mark.skipif(not LAWS.exists(), reason="shared reference data not present")

PAD = FingertipConfig(
    shape="fingerpad", tier="bundle", node_spacing=0.5e-3, youngs_modulus=5.0e3, tissue_exponent=3.5,
    fingerpad_core_radius=2.5e-3, fingerpad_core_offset=0.9e-3, fingerpad_length=9e-3,
    fingerpad_modulus_gradient=3.5, bulk_stiffness=5.0, bulk_exponent=1.0,
)


def test_forward_model_matches_the_winkler_sphere() -> None:
    # hemisphere, linear columns, no bulk: F = pi E d^2 and A = pi (2 R d - d^2) in the continuum
    config = FingertipConfig(shape="hemisphere", node_spacing=0.1e-3, youngs_modulus=1e5)
    r = cal.NormalResponse(config, 0.0)
    for f in (0.1, 0.5, 2.0):
        d = math.sqrt(f / (math.pi * 1e5))
        assert r.stage_depth(f) == pytest.approx(d, rel=0.02)
        assert r.area(f) == pytest.approx(math.pi * (2 * 0.01 * d - d * d), rel=0.03)


def test_rubber_cof_and_bulk_depth() -> None:
    config = PAD.__class__(**{**PAD.__dict__, "friction_law": "rubber", "rubber_k": 1.06})
    r = cal.NormalResponse(config, 0.0)
    for f in (0.12, 0.45, 1.0):
        assert r.cof(f) == pytest.approx(1.06 * f ** (-1.0 / 3.0), rel=1e-9)  # normalised: K N^(2/3) exactly
        assert r.stage_depth(f) == pytest.approx(r.pad_depth(f) + 1e-3 * f / 5.0, rel=1e-12)
    assert r.length(1.0) > 0.0
    with pytest.raises(ValueError, match="outside the modelled range"):
        r.pad_depth(1e-15)


def test_adhesive_cof_is_tau_times_area_over_load_and_falls_with_angle() -> None:
    config = PAD.__class__(**{**PAD.__dict__, "friction_law": "adhesive"})
    tau = config.adhesive_shear_kinetic
    r0, r45 = cal.NormalResponse(config, 0.0), cal.NormalResponse(config, math.radians(45))
    for f in (0.12, 0.45, 1.0):
        assert r0.cof(f) == pytest.approx(tau * r0.area(f) / f, rel=0.02)  # area(): interpolated in log F
        assert r45.cof(f) < r0.cof(f)  # the stiffer orientation: less area at the same load
    assert r0.cof(1.0) < r0.cof(0.45) < r0.cof(0.12)


def test_rotation_stiffens_and_shrinks_the_contact() -> None:
    r0, r45 = cal.NormalResponse(PAD, 0.0), cal.NormalResponse(PAD, math.radians(45))
    assert r45.stage_depth(1.0) < r0.stage_depth(1.0)
    assert r45.area(1.0) < r0.area(1.0)


def test_power_law_fit_is_exact_on_a_power_law() -> None:
    x = np.geomspace(0.1, 2.0, 7)
    k, m = cal.fit_power_law(x, 3.0 * x**0.27)
    assert (k, m) == (pytest.approx(3.0, rel=1e-12), pytest.approx(0.27, rel=1e-12))


def test_measurements_validate_and_round_trip(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="quantity"):
        cal.Measurement("pressure", 0.0, 1.0, 1.0)
    with pytest.raises(ValueError, match="force"):
        cal.Measurement("area_mm2", 0.0, float("nan"), 1.0)
    rows = [cal.Measurement("area_mm2", math.radians(45), 0.5, 60e-6), cal.Measurement("cof", 0.0, 1.0, 1.2, 2.0)]
    path = cal.write_measurements(rows, tmp_path / "m.csv", "test rows")
    back = cal.read_measurements(path)
    assert [b.quantity for b in back] == ["area_mm2", "cof"]
    assert back[0].value == pytest.approx(60e-6) and back[0].theta == pytest.approx(math.radians(45))
    assert back[1].weight == 2.0
    (tmp_path / "bad.csv").write_text("quantity,rotation_deg,normal_force_N,value\nmass,0,1,1\n")
    with pytest.raises(ValueError, match="row 2"):
        cal.read_measurements(tmp_path / "bad.csv")


@needs_reference
def test_fit_improves_and_the_yaml_loads(tmp_path: Path) -> None:
    rows = cal.sample_power_laws(LAWS, "S1", [0.0, 45.0], forces=(0.1, 0.5, 2.0))
    start = FingertipConfig(**{**PAD.__dict__, "youngs_modulus": 60e3, "tissue_exponent": 1.0})
    seen: list[float] = []
    result = cal.calibrate(start, rows, ["youngs_modulus", "tissue_exponent"], maxiter=40, restarts=0,
                           progress=seen.append)
    assert result.objective < 0.5 * result.objective_start
    assert len(seen) == result.evaluations
    lo, hi, _ = cal.BOUNDS["youngs_modulus"]
    assert lo <= result.config.youngs_modulus <= hi
    assert {q.quantity for q in result.quality} == {"depth_mm", "area_mm2"}
    path = cal.write_ros_yaml(result.config, tmp_path / "fit.yaml", "test fit\nsecond line")
    data = yaml.safe_load(path.read_text())
    model = data["fingertip_node"]["ros__parameters"]["model"]
    assert model["shape"] == "fingerpad"
    assert all(isinstance(v, float) for k, v in model.items() if isinstance(getattr(start, k), float))
    assert cal.read_ros_yaml(path, FingertipConfig()) == result.config


def test_refuses_unknown_parameters(tmp_path: Path) -> None:
    rows = [cal.Measurement("area_mm2", 0.0, 1.0, 100e-6)]
    with pytest.raises(ConfigError, match="not a model parameter"):
        cal.calibrate(PAD, rows, ["stiffness"])
    with pytest.raises(ConfigError, match="no search range"):
        cal.calibrate(PAD, rows, ["node_spacing"])
    bad = tmp_path / "bad.yaml"
    bad.write_text("fingertip_node:\n  ros__parameters:\n    model:\n      tissue_exponent: -1.0\n")
    with pytest.raises(ConfigError, match=r"model\.tissue_exponent"):
        cal.read_ros_yaml(bad)


@needs_reference
def test_cli_fits_and_writes_yaml_and_quality(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "pad.yaml"
    status = main(["calibrate", "--fit", "youngs_modulus", "--maxiter", "8", "--restarts", "0", "--node-spacing",
                   "0.6e-3", "--out", str(out), "--quiet", "--reference", str(REFERENCE)])
    assert status == 0
    config = cal.read_ros_yaml(out)
    assert config.shape == "fingerpad"
    report = out.with_suffix(".quality.md").read_text()
    assert "R^2" in report and "area_mm2" in report
    assert "Fitted: youngs_modulus" in capsys.readouterr().out


SEED002 = REFERENCE / "seed002_table1.csv"
SEED002_FIT = ["youngs_modulus", "tissue_exponent", *cal.SEED002_GEOMETRY_BOUNDS]


def _seed002_area_rows() -> list[cal.Measurement]:
    return [cal.Measurement("area_mm2", 0.0, r["force"], r["area"]) for r in cal.seed002_rows(SEED002)]


@needs_reference
def test_staged_geometry_fit_stays_in_its_ranges_and_beats_the_material_fit() -> None:
    base = FingertipConfig(**{**PAD.__dict__, "fingerpad_inclination": math.radians(30.0)})
    rows = _seed002_area_rows()
    seen: list[float] = []
    material = cal.calibrate(base, rows, SEED002_FIT[:2], bounds=cal.SEED002_GEOMETRY_BOUNDS, maxiter=40,
                             restarts=0)
    result = cal.calibrate_staged(base, rows, [SEED002_FIT[:2], SEED002_FIT], bounds=cal.SEED002_GEOMETRY_BOUNDS,
                                  maxiter=40, restarts=0, progress=seen.append)
    assert result.names == tuple(SEED002_FIT)
    assert result.start == tuple(getattr(base, n) for n in SEED002_FIT)
    assert result.objective_start == pytest.approx(cal.objective(base, rows))
    assert result.objective <= material.objective < result.objective_start  # the geometry stage only improves
    assert result.objective == pytest.approx(cal.objective(result.config, rows))
    assert len(seen) == result.evaluations
    for name, value in zip(result.names, result.fitted, strict=True):
        lo, hi, _ = {**cal.BOUNDS, **cal.SEED002_GEOMETRY_BOUNDS}[name]
        assert lo <= value <= hi, name
        assert getattr(result.config, name) == value
    # bulk compliance is left out of the area fit because the area cannot see it
    stiff = FingertipConfig(**{**result.config.__dict__, "bulk_stiffness": 50.0})
    assert cal.objective(stiff, rows) == pytest.approx(result.objective, rel=1e-12)
    # a parameter pinned to its range's end is reported, the others are not
    lo_major = cal.SEED002_GEOMETRY_BOUNDS["fingerpad_major"][0]
    pinned = [lo_major if n == "fingerpad_major" else (v if n != "tissue_exponent" else 4.0)
              for n, v in zip(result.names, result.fitted, strict=True)]
    flagged = cal.at_bounds(dataclasses.replace(result, fitted=tuple(pinned)), cal.SEED002_GEOMETRY_BOUNDS)
    assert ("fingerpad_major", "lower") in flagged
    assert "tissue_exponent" not in dict(flagged)
    with pytest.raises(ConfigError, match="stages"):
        cal.calibrate_staged(base, rows, [])


@needs_reference
def test_seed002_study_writes_a_row_per_table_row(tmp_path: Path) -> None:
    from fingertip_sim.commands.calibrate import seed002_study

    table = cal.seed002_rows(SEED002)
    text, fig = seed002_study(PAD, REFERENCE, SEED002_FIT, 1.06, tmp_path, True, ["fingerpad_modulus_gradient"],
                              maxiter=12)
    assert fig.exists() and fig.stat().st_size > 0
    for t in table:  # one row per Table 1 row in each of the two result tables (main fit and sensitivity)
        row = f"| {t['depth'] * 1e3:g} | {t['force']:g} | {t['area'] * 1e6:g} |"
        assert text.count(row) == 2, row
    verdict = text.split("**Against the 10 % target.**", 1)[1].split("\n", 1)[0]
    for t in table:
        assert verdict.split("CoF rubber")[0].count(f"{t['force']:g} N") == 1  # each row judged, once
    # the rubber law's 0.12 N miss is seed 002's own K N^(2/3) miss (-12.6 %), whatever the contact
    assert "**outside** at 0.12 N (-12.6 %)" in verdict.split("CoF rubber")[1].split("CoF adhesive")[0]


# a document as docs/fingerpad.md is laid out: hand-written text around the two generators' blocks, with
# the things a careless rewrite loses (non-ASCII, trailing spaces, blank lines, no final newline)
HAND_HEAD = "Hand-written preface — kept.  \n\n"
HAND_MIDDLE = "\n\n## Known differences (hand-written)\n\nθ_eff rolls; µ-law table:\n\n| a | b |\n|---|---|\n\n\n"
HAND_TAIL = "\n\n### Another hand-written section\n\nno final newline"


def _document(calibrate_body: str, study_body: str) -> str:
    from fingertip_sim.commands import calibrate as cmd
    from fingertip_sim.commands import fingerpad_study as study

    return (HAND_HEAD + f"{cmd.BEGIN}\n{calibrate_body}\n{cmd.END}" + HAND_MIDDLE
            + f"{study.BEGIN}\n{study_body}\n{study.END}" + HAND_TAIL)


def test_write_generated_replaces_only_its_block(tmp_path: Path) -> None:
    from fingertip_sim.commands import calibrate as cmd
    from fingertip_sim.commands import fingerpad_study as study

    doc = tmp_path / "fingerpad.md"
    doc.write_text(_document("# old head\nold numbers\n", "## Sliding\nold sliding\n"))
    cmd.write_generated(doc, cmd.BEGIN, cmd.END, "# new head\nnew numbers\n", first=True)
    assert doc.read_text() == _document("# new head\nnew numbers\n", "## Sliding\nold sliding\n")
    study.write_section(tmp_path, "## Sliding\nnew sliding\n")
    expected = _document("# new head\nnew numbers\n", "## Sliding\nnew sliding\n")
    assert doc.read_text() == expected
    study.write_section(tmp_path, "## Sliding\nnew sliding\n")  # a rerun changes nothing
    assert doc.read_bytes() == expected.encode()
    # without its markers a block goes on top (first) or at the end; the file's text is not touched
    bare = tmp_path / "bare.md"
    bare.write_text("hand\n")
    cmd.write_generated(bare, cmd.BEGIN, cmd.END, "gen", first=True)
    assert bare.read_text() == f"{cmd.BEGIN}\ngen\n{cmd.END}\n\nhand\n"
    bare.write_text("hand")
    cmd.write_generated(bare, cmd.BEGIN, cmd.END, "gen")
    assert bare.read_text() == f"hand\n\n{cmd.BEGIN}\ngen\n{cmd.END}\n"
    cmd.write_generated(tmp_path / "new" / "x.md", cmd.BEGIN, cmd.END, "gen")
    assert (tmp_path / "new" / "x.md").read_text() == f"{cmd.BEGIN}\ngen\n{cmd.END}\n"


@pytest.mark.parametrize("broken", ["{b}\nx\n", "x\n{e}\n", "{e}\nx\n{b}\n", "{b}\n{e}\n{b}\n{e}\n"])
def test_write_generated_refuses_ambiguous_markers(tmp_path: Path, broken: str) -> None:
    from fingertip_sim.commands import calibrate as cmd

    doc = tmp_path / "fingerpad.md"
    text = "hand\n" + broken.format(b=cmd.BEGIN, e=cmd.END)
    doc.write_text(text)
    with pytest.raises(ValueError, match="fix the markers by hand"):
        cmd.write_generated(doc, cmd.BEGIN, cmd.END, "gen")
    assert doc.read_text() == text  # nothing written


@needs_reference
def test_predict_keeps_the_sliding_section_and_hand_written_text(tmp_path: Path,
                                                                  monkeypatch: pytest.MonkeyPatch) -> None:
    from fingertip_sim.commands import calibrate as cmd

    # seed 002's area fits are the expensive part and are tested above; here only where the text goes
    monkeypatch.setattr(cmd, "seed002_study", lambda *a, **k: ("SEED 002 STUB\n", tmp_path / "figures" / "s.png"))
    params = tmp_path / "pad.yaml"
    cal.write_ros_yaml(PAD, params, "test pad")
    doc = tmp_path / "fingerpad.md"
    before = _document("# old head\nold numbers\n", "## Sliding\nold sliding\n")
    doc.write_text(before)
    status = main(["calibrate", "--predict", "--params", str(params), "--docs", str(tmp_path), "--angles", "0",
                   "--reference", str(REFERENCE), "--quiet"])
    assert status == 0
    after = doc.read_text()
    head, _, rest = after.partition(cmd.BEGIN)
    block, _, tail = rest.partition(cmd.END)
    assert head == HAND_HEAD
    assert tail == before.partition(cmd.END)[2]  # Known differences, the sliding block, the rest: verbatim
    assert block.startswith("\n# The human fingerpad: calibration and predictions\n")
    assert "SEED 002 STUB" in block and "old numbers" not in block
    assert "previous step's tangential and normal" in block
