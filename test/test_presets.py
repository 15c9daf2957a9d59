"""The named presets: their parameter files say what presets.py says, and each sits on the measured Pareto front."""

from __future__ import annotations

import json
import math
from pathlib import Path

import yaml

from fingertip_sim.model.presets import PRESETS, preset_parameters
from fingertip_sim.studies import tradeoff

ROOT = Path(__file__).resolve().parent.parent


def test_preset_files_match_the_module() -> None:
    assert set(PRESETS) == {"fast", "balanced", "accurate"}
    for name in PRESETS:
        params = yaml.safe_load((ROOT / "config" / "presets" / f"{name}.yaml").read_text())["fingertip_node"][
            "ros__parameters"
        ]
        flat = {"rate": params["rate"], **{f"model.{k}": v for k, v in params["model"].items()}}
        assert flat == preset_parameters(name)


def test_presets_are_on_the_committed_pareto_front() -> None:
    raw = json.loads((ROOT / "bench" / "results.json").read_text())
    rows = [m for m in raw["measurements"] if m["scene"] == "hemisphere"]
    on_front = tradeoff.pareto_front([(m["wall_per_sim_s"], m["friction_error"]) for m in rows])
    front = {(v["tier"], v["node_spacing"], v["dt"], v["tolerance"]) for v in (rows[i]["variant"] for i in on_front)}
    for p in PRESETS.values():  # at the tier's default solve tolerance
        assert (p.tier, p.node_spacing, p.dt, None) in front
    balanced = next(
        m for m in rows if m["variant"] == {"tier": "surface", "node_spacing": 0.5e-3, "dt": 1e-3, "tolerance": None}
    )
    assert balanced["friction_error"] < 0.02  # issue 4: balanced within 2 % of the reference
    assert not math.isnan(balanced["wall_per_sim_s"])
