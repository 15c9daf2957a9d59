"""The README documents every parameter, topic and service the node declares."""

from __future__ import annotations

from pathlib import Path

from fingertip_sim.model.params import fields_of
from fingertip_sim.ros_params import PREFIXES, markdown_tables, ros_name

README = (Path(__file__).resolve().parent.parent / "README.md").read_text()


def test_every_parameter_is_documented() -> None:
    names = [ros_name(p, f.name) for p, t in PREFIXES.items() for f in fields_of(t)]
    missing = [n for n in names if f"`{n}`" not in README]
    assert not missing, f"README lacks {missing}; regenerate its tables with `python -m fingertip_sim.ros_params`"


def test_parameter_rows_are_the_generated_ones() -> None:
    # defaults, ranges and descriptions as the node declares them, not as they were when the table was pasted
    rows = [line for line in markdown_tables().splitlines() if line.startswith("| `")]
    stale = [row.split("|")[1].strip() for row in rows if row not in README.splitlines()]
    assert not stale, f"README rows differ for {stale}; regenerate them with `python -m fingertip_sim.ros_params`"


def test_every_topic_and_service_is_documented() -> None:
    names = [
        "~/cmd/depth", "~/cmd/normal_force", "~/cmd/velocity", "~/cmd/orientation", "~/wrench",
        "~/contact/nodes", "~/contact/stick_ratio", "~/contact/phase", "/diagnostics",
        "~/reset", "~/tare", "~/record",
    ]
    assert [n for n in names if f"`{n}`" not in README] == []
