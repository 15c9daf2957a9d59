"""`fingertip-sim stability`: the stability envelope of every tier, written to bench/STABILITY.md.

See fingertip_sim.studies.stability_envelope for the cells and what passes. ``--quick`` is the small matrix the
test suite runs; the committed table is the full one.
"""

from __future__ import annotations

import argparse
import platform
import time
from pathlib import Path
from typing import Any

from fingertip_sim.commands.progress import ItemProgress
from fingertip_sim.model.config import TIERS
from fingertip_sim.studies import stability_envelope as stability
from fingertip_sim.studies.report import fmt, markdown_table

NODE_SPACING = 0.5e-3  # [m], the base scene's
STATUSES = ("ok", "refused", "not run", "FAIL")
# Every tier, and the surface tier also at a tight tolerance: its default tolerance's inexact solve is what
# fails the energy check in a few cells (docs/model.md), the tight one says the model itself holds there.
DEFAULT_TIERS = tuple(
    t for tier in TIERS for t in ([tier, "surface[surface_tolerance=1e-6]"] if tier == "surface" else [tier])
)


def register(sub: Any) -> None:
    p = sub.add_parser("stability", help="run the stability envelope of the tiers", description=__doc__)
    p.add_argument("--out", type=Path, default=Path("bench"), help="directory for STABILITY.md")
    p.add_argument("--quick", action="store_true", help="the small matrix of the test suite")
    p.add_argument("--tiers", default=",".join(DEFAULT_TIERS), help="comma-separated tiers (or tier[setting=value])")
    p.add_argument("--steps", type=int, default=None, help="motion steps per cell (default 2000, --quick 150)")
    p.add_argument("--node-spacing", type=float, default=NODE_SPACING, help="node spacing of the base scene [m]")
    p.set_defaults(func=run)


def command_line(args: argparse.Namespace) -> str:
    """The command that reproduces this table (only the options that differ from their defaults)."""
    parts = ["fingertip-sim stability"]
    if args.quick:
        parts.append("--quick")
    if args.tiers != ",".join(DEFAULT_TIERS):
        parts.append(f"--tiers {args.tiers}")
    if args.steps is not None:
        parts.append(f"--steps {args.steps}")
    if args.node_spacing != NODE_SPACING:
        parts.append(f"--node-spacing {args.node_spacing:g}")
    return " ".join(parts)


def cell_text(o: stability.Outcome) -> str:
    if o.status == "ok":
        return f"ok (Ft/limit {fmt(o.limit_ratio)}, energy margin {fmt(o.energy_margin, 2)})"
    if o.status == "refused":
        return f"refused: {o.detail}"
    if o.status == "not run":
        return f"not run: {o.detail}"
    return f"**FAIL**: {o.detail}"


def run(args: argparse.Namespace) -> int:
    tiers = [t for t in args.tiers.split(",") if t]
    started = time.time()
    total = len(list(stability.cells(not args.quick, args.steps))) * len(tiers)
    with ItemProgress(total, "stability") as progress:
        outcomes = stability.run_matrix(
            tiers, full=not args.quick, node_spacing=args.node_spacing, steps=args.steps, progress=progress
        )
    conv: dict[str, list[object]] = {}
    for t in tiers:
        try:
            conv[t] = list(stability.convergence(t, args.node_spacing))
        except ValueError as exc:  # an explicit tier refusing the coarsest dt, with its largest stable dt
            conv[t] = [f"refused: {exc}", "", ""]
    names = list(dict.fromkeys(o.cell for o in outcomes))
    by = {(o.cell, o.tier): o for o in outcomes}
    rows = [[name, *[cell_text(by[(name, t)]) for t in tiers]] for name in names]
    failures = sum(o.status == "FAIL" for o in outcomes)
    text = [
        "# Stability envelope (`fingertip-sim stability`)\n\n",
        f"Produced by `{command_line(args)}` in {time.time() - started:.0f} s "
        f"({platform.machine()}, Python {platform.python_version()}). Base scene: hemisphere R = 10 mm, node "
        f"spacing {args.node_spacing * 1e3:g} mm, pressed 1 mm in 20 steps, then slid at 5 mm/s with dt = 1 ms "
        f"for {args.steps or (150 if args.quick else 2000)} steps; "
        "each row changes one thing (the `twist` rows turn the base about the plate normal through its axis instead "
        "of, or as well as, sliding it, in the tiers that model yaw). A cell is ok when every output is finite, the "
        "tangential force never exceeds the friction limit (mu_s F_n, or K F_n^(2/3) for rubber friction), and the "
        "stage's work is at least the change of stored elastic + kinetic energy from the end of the press on (margin = "
        f"min(W - dE) / scale, round-off allowance {stability.ENERGY_RTOL:g}). The stage's work is the trapezoidal "
        "rule on the base's force at the steps (and on its torque about the yaw axis, times tan(h/2)/(h/2) for a yaw "
        "step h, which makes it exact for the elastic branch; the base's force and torque include the moving nodes' "
        "inertia), except for a tier that integrates it between steps itself (the "
        "`seed` tier: RK6 quadrature of the base's power over its sub-steps, whose undamped oscillations the "
        "once-per-step force aliases). The `load` rows hold the plate as a free object instead (load mode: pressed "
        "by position control, the stage still, an oblique load on the plate of the default mass and damping unless "
        "the row says otherwise, as a multiple of mu_s F_n at the press); there the load's work on the plate must "
        "cover the plate's kinetic energy plus the fingertip's stored energy. "
        "'refused' is the error a user gets (with the default settings) instead of "
        "a result; 'not run' is a cell beyond a tier's bench budget, with what a user would get. "
        "A column `tier[setting=value]` runs the tier with that setting. "
        + "".join(
            f"The `{t}` tier runs at a node spacing of at least {s * 1e3:g} mm, at most {n} motion steps and "
            f"{m} sub-steps per step (its explicit sub-step makes the full matrix take hours). "
            for t, (s, n, m) in stability.BUDGET.items()
        )
        + "\n\n",
        markdown_table(["cell", *tiers], rows),
        f"\n{failures} failing cell(s). Per tier: "
        + "; ".join(
            f"`{t}` " + ", ".join(f"{sum(o.status == k for o in outcomes if o.tier == t)} {k}" for k in STATUSES)
            for t in tiers
        )
        + ".\n\n## Convergence as dt shrinks\n\n",
        "RMS difference of the friction curve between successive dt halvings (2, 1, 0.5, 0.25 ms) [N]; "
        "shrinking differences mean the tier converges. A tier that stops its per-step solve at a tolerance "
        "converges down to that tolerance's error and levels off there (`surface` at its default tolerance against "
        "`surface[surface_tolerance=1e-6]`). An explicit tier's sub-step is set by its stability bound, "
        "not by dt (dt only sets how often it reports), and a budgeted tier runs a shorter window "
        f"({stability.BUDGET_WINDOW:g} s: the press and {(stability.BUDGET_WINDOW - 0.02) * 5:g} mm of slide) on its "
        "bench mesh.\n\n",
        markdown_table(["tier", "2->1 ms", "1->0.5 ms", "0.5->0.25 ms"], [[t, *conv[t]] for t in tiers]),
    ]
    out: Path = args.out
    out.mkdir(parents=True, exist_ok=True)
    (out / "STABILITY.md").write_text("".join(text))
    print(f"wrote {out / 'STABILITY.md'}: {failures} failing cell(s)")
    return 1 if failures else 0
