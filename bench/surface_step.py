"""Per-step cost of the ``surface`` and ``seed`` tiers, by contact phase (the committed bench/SURFACE_STEP.md).

The same run as bench/model_step.py (press to 1 mm in 50 ms, slide +x at 5 mm/s for 5 mm, 1 ms steps,
through the ``Fingertip`` facade), timed per step and split by the phase the step ended in, because
these tiers cost very differently while the stick/slip split moves and while it does not.

``surface`` is measured with both friction solves in the same run: ``active_set`` (the exact reference:
active-set fixed point on cached sparse LU factorisations, the solver before) and ``gauss_seidel``
(the default: nonsmooth block Gauss-Seidel with Anderson acceleration, stopping at
``surface_tolerance``). The accuracy columns compare each Gauss-Seidel run with the reference run at the
same spacing: friction-force curve (largest and RMS difference over the peak force) and stick ratio.
A tolerance sweep at the default mesh shows the cost-accuracy trade of ``surface_tolerance``.

The bench scene (``fingertip-sim bench``'s hemisphere: fingertip_sim.studies.tradeoff SCENES[0], press, slide
1.5x and reverse 0.5x the lumped gross-slip displacement at 5 mm/s) is measured as the bench measures it
(``run_variant``: the batch path, median of 3 runs), then stepped once more through ``Fingertip.step`` for the
sweeps and step times per phase, and compared with ``active_set`` on the same scene. ``--scene-json`` writes
those numbers; ``--before-json`` adds a before column read from such a file (written by this script run on
an earlier commit: ``PYTHONPATH=<worktree of that commit> python bench/surface_step.py --scene-only
--scene-json before.json``).

The seed tier's explicit step is bounded by the membrane's viscous rate c / m, which grows as the node
spacing shrinks (m ~ h^2), so its default-mesh cost is extrapolated: sub-steps needed per 1 ms step
(from its stability bound at the default mesh) times the measured cost of one sub-step there.

    python bench/surface_step.py [--spacings 0.25e-3,0.5e-3,1e-3] [--out bench/SURFACE_STEP.md]
        [--scene-spacings 0.5e-3,0.25e-3,0.18e-3] [--before-json before.json] [--scene-json out.json] [--scene-only]
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import statistics
import sys
import time
from typing import Any

import numpy as np
from model_step import reference_us

from fingertip_sim.model.config import FingertipConfig
from fingertip_sim.model.fingertip import Fingertip
from fingertip_sim.model.state import Phase, StageInput
from fingertip_sim.model.tiers.seed import SeedSolver
from fingertip_sim.model.tiers.surface import SurfaceSolver
from fingertip_sim.model.timeseries import press_slide_profile
from fingertip_sim.studies.tradeoff import (
    SCALING_SPACINGS,
    SCALING_UNTIMED,
    SCENES,
    Variant,
    loglog_slope,
    lumped_gross_slip,
    run_variant,
    scaling_stages,
    warm_up,
)

DT = 1e-3
PHASES = ("press", "stick", "partial slip", "gross slip")
_PHASE_LABELS = {Phase.STICK: "stick", Phase.PARTIAL_SLIP: "partial slip"}


def phase_label(phase: Phase, pressing: bool) -> str:
    """The row of ``PHASES`` a step is counted in: "press" while ``pressing``, else the phase it ended in."""
    return "press" if pressing else _PHASE_LABELS.get(phase, "gross slip")


def surface_run(spacing: float, solver: str, tolerance: float | None = None) -> dict[str, Any]:
    kw: dict[str, Any] = {"surface_solver": solver}
    if tolerance is not None:
        kw["surface_tolerance"] = tolerance
    t0 = time.perf_counter()
    ft = Fingertip(FingertipConfig(tier="surface", node_spacing=spacing, **kw))
    inputs = press_slide_profile(depth=1e-3, dt=DT, press_time=0.05, speed=5e-3, slide_distance=5e-3)
    st = ft.step(inputs[0], DT)
    cold = time.perf_counter() - t0
    by_phase: dict[str, list[float]] = {k: [] for k in PHASES}
    sweeps: dict[str, list[int]] = {k: [] for k in PHASES}
    curve = [(-st.force[0], st.stick_ratio)]
    solver_obj = ft.solver
    assert isinstance(solver_obj, SurfaceSolver)
    for k, stage in enumerate(inputs[1:], start=1):
        t = time.perf_counter()
        st = ft.step(stage, DT)
        el = time.perf_counter() - t
        phase = phase_label(st.phase, pressing=k < 50)
        by_phase[phase].append(el)
        sweeps[phase].append(solver_obj.iterations)
        curve.append((-st.force[0], st.stick_ratio))
    total = sum(sum(v) for v in by_phase.values())
    return {
        "nodes": st.n_contact,
        "cold_ms": 1e3 * cold,
        "phases": {k: (len(v), 1e6 * statistics.median(v) if v else math.nan) for k, v in by_phase.items()},
        "p95": 1e6 * float(np.percentile(np.concatenate([by_phase[k] for k in PHASES[1:]]), 95)),
        "max": 1e6 * max(max(v) for v in by_phase.values() if v),
        "iters": {k: float(np.mean(v)) if v else math.nan for k, v in sweeps.items()},
        "mean_us": 1e6 * total / (len(inputs) - 1),
        "q_over_p": float(-st.force[0] / st.normal_force),
        "factorisations": solver_obj.factorisations,
        "capped": solver_obj.capped_steps,
        "curve": np.array(curve),
    }


def accuracy(run: dict[str, Any], ref: dict[str, Any]) -> str:
    a, b = run["curve"], ref["curve"]
    top = float(np.max(b[:, 0]))
    err = np.abs(a[:, 0] - b[:, 0]) / top
    ds = np.abs(a[:, 1] - b[:, 1])
    return f"{err.max():.1e} | {math.sqrt(float(np.mean(err**2))):.1e} | {ds.max():.3f} | {ds.mean():.1e}"


def seed_substep_cost(spacing: float, steps: int = 20) -> dict[str, float]:
    """Stable sub-step and measured cost per sub-step while sliding, at one spacing."""
    ft = Fingertip(FingertipConfig(tier="seed", node_spacing=spacing))
    solver = ft.solver
    assert isinstance(solver, SeedSolver)
    h_press = 1e-6
    for k in range(1, 6):
        ft.step(StageInput(depth=1e-3 * k / 5), h_press)
    x = 0.0
    ft.step(StageInput(depth=1e-3, x=x, vx=5e-3), h_press)
    h = solver.max_stable_dt()
    assert h is not None
    # Steps of 50 sub-steps each: long enough to hide the per-step Python path, short at any spacing.
    dt = 50.0 * 0.9 * h
    t = time.perf_counter()
    subs = 0
    for _ in range(steps):
        x += 5e-3 * dt
        st = ft.step(StageInput(depth=1e-3, x=x, vx=5e-3), dt)
        subs += solver.substeps
    per_sub = (time.perf_counter() - t) / subs
    assert st.is_finite()
    return {"spacing": spacing, "nodes": float(st.n_contact), "h_max": h, "per_sub_us": 1e6 * per_sub,
            "subs_per_ms": math.ceil(DT / (0.9 * h))}  # fmt: skip


def scene_profile(spacing: float) -> tuple[Any, list[StageInput]]:
    sc = SCENES[0]
    s_star = lumped_gross_slip(sc)
    profile = press_slide_profile(
        depth=sc.depth, dt=DT, press_time=sc.press_time, speed=sc.speed, slide_distance=sc.slide_factor * s_star,
        reverse_distance=sc.reverse_factor * s_star,
    )  # fmt: skip
    return sc, profile


def scene_run(spacing: float, reference: bool) -> dict[str, Any]:
    """The bench scene at one spacing: the bench's own timing, then phases, sweeps and the curve by ``step``."""
    sc, profile = scene_profile(spacing)
    s_star = lumped_gross_slip(sc)
    out: dict[str, Any] = {"spacing": spacing}
    _ts, wall, n_contact = run_variant(
        sc, Variant("surface", spacing, DT), sc.slide_factor * s_star, sc.reverse_factor * s_star, repeats=3
    )
    steps = len(profile)
    out.update(nodes=n_contact, steps=steps, run_us=1e6 * wall / steps, x_real_time=steps * DT / wall)
    ft = Fingertip(sc.config(tier="surface", node_spacing=spacing))
    solver = ft.solver
    assert isinstance(solver, SurfaceSolver)
    by_phase: dict[str, list[float]] = {k: [] for k in PHASES}
    sweeps: dict[str, list[int]] = {k: [] for k in PHASES}
    curve = []
    n_prev = -1
    for stage in profile:
        t = time.perf_counter()
        st = ft.step(stage, DT)
        el = time.perf_counter() - t
        n = st.n_contact
        phase = phase_label(st.phase, pressing=n != n_prev)
        n_prev = n
        by_phase[phase].append(1e6 * el)
        sweeps[phase].append(solver.iterations)
        curve.append((-st.force[0], st.stick_ratio))
    out["phases"] = {k: [len(v), float(np.mean(v)) if v else math.nan, float(np.mean(sweeps[k])) if v else math.nan]
                     for k, v in by_phase.items()}  # fmt: skip
    out["step_us"] = float(np.mean(np.concatenate([by_phase[k] for k in PHASES])))
    out["sweeps"] = int(sum(sum(v) for v in sweeps.values()))
    out["curve"] = np.array(curve).tolist()
    if reference:
        ref = Fingertip(sc.config(tier="surface", node_spacing=spacing, surface_solver="active_set"))
        out["reference_curve"] = [(-r.force[0], r.stick_ratio) for r in (ref.step(s, DT) for s in profile)]
    return out


def scaling_sweeps(spacings: tuple[float, ...], steps: int = 400) -> list[dict[str, float]]:
    """The bench's node-count scene (``tradeoff.scaling_study``: press to 1 mm in 10 ms, slide at 5 mm/s, 1 ms
    steps) through the batch path, split into sweeps per step and the cost of a sweep: where the growth is."""
    out = []
    stages = scaling_stages(dt=DT, steps=steps)
    for h in spacings:
        ft = Fingertip(FingertipConfig(tier="surface", node_spacing=h))
        solver = ft.solver
        assert isinstance(solver, SurfaceSolver)
        ft.run(stages[:SCALING_UNTIMED], DT)
        done = solver.sweeps_total
        t0 = time.perf_counter()
        ft.run(stages[SCALING_UNTIMED:], DT)
        wall = time.perf_counter() - t0
        k = len(stages) - SCALING_UNTIMED
        n = ft.bundle.n_in_contact(1e-3)
        sweeps = (solver.sweeps_total - done) / k
        out.append({"nodes": n, "us": 1e6 * wall / k, "sweeps": sweeps, "ns_node_sweep": 1e9 * wall / k / sweeps / n})
        print(f"scaling {n} nodes: {out[-1]}", file=sys.stderr)
    return out


def scaling_lines(rows: list[dict[str, float]]) -> list[str]:
    n = [r["nodes"] for r in rows]
    # (+ 0.0: a slope that rounds to zero is printed as 0.00, not -0.00)
    slope = {key: round(loglog_slope(n, [r[key] for r in rows]), 2) + 0.0 for key in ("us", "sweeps", "ns_node_sweep")}
    lines = [
        "",
        "## surface: why the cost grows faster than the node count",
        "",
        "The bench's cost-against-node-count scene (hemisphere, 1 mm depth, sliding at 5 mm/s, 1 ms steps, the "
        "batch path), its cost split into Gauss-Seidel sweeps per step and the cost of a step per sweep and node "
        "(set-up, outputs and coarse corrections spread over the sweeps). Log-log slopes against the node count: "
        f"cost {slope['us']:.2f}, sweeps per step {slope['sweeps']:.2f}, cost per sweep and node "
        f"{slope['ns_node_sweep']:.2f}. A sweep's cost is linear in the nodes; what grows is the number of sweeps: "
        "the membrane couples the nodes over a physical length (~2 mm), so a finer mesh has more nodes in it and "
        "more slow, smooth error modes per step, which a sweep damps slowly and the coarse correction (a V-cycle "
        "after a sweep that moved the nodes by more than 3 tolerances, and after every unconverged sweep from "
        "6000 contact nodes on; kept only if the potential decreases) only in part: the solve is not "
        "mesh-independent.",
        "",
        "| contact nodes | us/step | sweeps per step | ns per sweep and node |",
        "|---|---|---|---|",
    ]
    lines += [f"| {r['nodes']} | {r['us']:.0f} | {r['sweeps']:.2f} | {r['ns_node_sweep']:.1f} |" for r in rows]
    return lines


def scene_accuracy(r: dict[str, Any], ref_curve: Any) -> str:
    if ref_curve is None:
        return "- | - | - | -"
    return accuracy({"curve": np.asarray(r["curve"])}, {"curve": np.asarray(ref_curve)})


def scene_lines(runs: list[dict[str, Any]], before: dict[str, Any] | None) -> list[str]:
    lines = [
        "",
        "## surface: the bench scene (`fingertip-sim bench`, hemisphere, press-slide-reverse, dt = 1 ms)",
        "",
        "Run mean and x real time: as the bench times it (`run_variant`, the batch `Fingertip.run`, median of 3). "
        "Per phase: mean step time [us] and Gauss-Seidel sweeps per step through `Fingertip.step` (press = the "
        "contact set changed). Accuracy: friction force curve (largest and RMS difference / peak force) and stick "
        "ratio (largest and mean difference) against `active_set` on the same scene (not run at the finest mesh).",
        "",
        "| code | contact nodes | run mean [us] | x real time | step() mean [us] | press [us] / sweeps "
        "| stick [us] / sweeps | partial slip [us] / sweeps | gross slip [us] / sweeps | sweeps total "
        "| force max | force RMS | stick ratio max | stick ratio mean |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    refs = {}
    for r in runs:
        refs[r["nodes"]] = r.get("reference_curve")
    rows = [("before", b) for b in (before or {}).get("runs", [])] + [("after", r) for r in runs]
    rows.sort(key=lambda x: (x[1]["nodes"], x[0] != "before"))
    for label, r in rows:
        ph = r["phases"]
        cells = " | ".join(f"{ph[k][1]:.0f} / {ph[k][2]:.2f}" if ph[k][0] else "-" for k in PHASES)
        ref = refs.get(r["nodes"]) or r.get("reference_curve")
        lines.append(
            f"| {label} | {r['nodes']} | {r['run_us']:.0f} | {r['x_real_time']:.2f} | {r['step_us']:.0f} | {cells} "
            f"| {r['sweeps']} | {scene_accuracy(r, ref)} |"
        )
    if before is not None:
        lines += ["", f"Before: {before.get('label', 'an earlier commit')}. Its accuracy columns are against this "
                  "run's `active_set` reference, so they include any change of the discretisation between the two "
                  "(the mesh, for one)."]
    return lines


def phase_cells(r: dict[str, Any]) -> str:
    ph = r["phases"]
    return " | ".join(f"{ph[k][1]:.0f} (n={ph[k][0]})" for k in PHASES)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--spacings", default="0.25e-3,0.5e-3,1e-3")
    ap.add_argument("--tolerances", default="1e-3,1e-4,1e-5,1e-6")
    ap.add_argument("--out", default=None)
    ap.add_argument("--scene-spacings", default="0.5e-3,0.25e-3,0.18e-3")
    ap.add_argument("--reference-max-nodes", type=int, default=1000, help="active_set on the scene up to this size")
    ap.add_argument("--before-json", default=None)
    ap.add_argument("--before-label", default=None)
    ap.add_argument("--scene-json", default=None)
    ap.add_argument("--scene-only", action="store_true")
    args = ap.parse_args(argv)
    warm_up(["surface"])
    scene_runs = []
    for sp in (float(x) for x in args.scene_spacings.split(",")):
        nodes = Fingertip(SCENES[0].config(tier="surface", node_spacing=sp)).bundle.n_in_contact(SCENES[0].depth)
        r = scene_run(sp, reference=nodes <= args.reference_max_nodes and not args.scene_only)
        print(f"scene {nodes} nodes: {r['run_us']:.0f} us, {r['x_real_time']:.2f}x real time", file=sys.stderr)
        scene_runs.append(r)
    if args.scene_json:
        with open(args.scene_json, "w", encoding="utf-8") as fh:
            json.dump({"label": args.before_label or "", "runs": [{k: v for k, v in r.items() if k != "reference_curve"}
                                                                   for r in scene_runs]}, fh)  # fmt: skip
    if args.scene_only:
        return 0
    before = None
    if args.before_json:
        with open(args.before_json, encoding="utf-8") as fh:
            before = json.load(fh)
        if args.before_label:
            before["label"] = args.before_label
    spacings = [float(s) for s in args.spacings.split(",")]
    tolerances = [float(s) for s in args.tolerances.split(",")]
    yard = reference_us()
    lines = [
        "# Surface and seed tier step cost (bench/surface_step.py)",
        "",
        "Hemisphere R = 10 mm, press to 1 mm in 50 ms, slide 5 mm at 5 mm/s, dt = 1 ms, one run per spacing "
        "and solver through `Fingertip.step`; median step time per contact phase (the phase the step ended in).",
        f"Machine: {platform.machine()}, {os.cpu_count()} cores shared with other jobs "
        f"(load average {', '.join(f'{x:.1f}' for x in os.getloadavg())} when measured; yardstick loop "
        f"{yard:.2f} us, see bench/MODEL_STEP.md); Python {platform.python_version()}.",
        "",
        "## surface: before (`active_set`, the exact reference) and after (`gauss_seidel`, the default)",
        "",
        "| spacing [mm] | contact nodes | solver | press [us] | stick [us] | partial slip [us] | gross slip [us] "
        "| run mean [us] | p95 after press [us] | max [us] | iterations per step (stick / partial / gross) "
        "| LU factorisations | capped | construct + first step [ms] | final Q/P |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    acc_lines = [
        "",
        "Accuracy of `gauss_seidel` (default tolerance) against `active_set` at the same spacing: friction "
        "force curve (largest and RMS difference / peak force) and stick ratio (largest and mean difference).",
        "",
        "| spacing [mm] | contact nodes | force max | force RMS | stick ratio max | stick ratio mean |",
        "|---|---|---|---|---|---|",
    ]
    refs: dict[float, dict[str, Any]] = {}
    for sp in spacings:
        for solver in ("active_set", "gauss_seidel"):
            r = surface_run(sp, solver)
            if solver == "active_set":
                refs[sp] = r
            it = r["iters"]
            lines.append(
                f"| {sp * 1e3:g} | {r['nodes']} | {solver} | {phase_cells(r)} | {r['mean_us']:.0f} | {r['p95']:.0f} "
                f"| {r['max']:.0f} | {it['stick']:.1f} / {it['partial slip']:.1f} / {it['gross slip']:.1f} "
                f"| {r['factorisations']} | {r['capped']} | {r['cold_ms']:.0f} | {r['q_over_p']:.4f} |"
            )
            print(lines[-1], file=sys.stderr)
            if solver == "gauss_seidel":
                acc_lines.append(f"| {sp * 1e3:g} | {r['nodes']} | {accuracy(r, refs[sp])} |")
    lines += acc_lines
    lines += scene_lines(scene_runs, before)
    lines += scaling_lines(scaling_sweeps(SCALING_SPACINGS))
    sp0 = spacings[0]
    lines += [
        "",
        f"## surface: `surface_tolerance` at {sp0 * 1e3:g} mm spacing (accuracy against `active_set`)",
        "",
        "| tolerance | stick [us] | partial slip [us] | gross slip [us] | run mean [us] "
        "| sweeps (partial / gross) | force max | force RMS | stick ratio max | stick ratio mean |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for tol in tolerances:
        r = surface_run(sp0, "gauss_seidel", tol)
        ph, it = r["phases"], r["iters"]
        lines.append(
            f"| {tol:g} | {ph['stick'][1]:.0f} | {ph['partial slip'][1]:.0f} | {ph['gross slip'][1]:.0f} "
            f"| {r['mean_us']:.0f} | {it['partial slip']:.1f} / {it['gross slip']:.1f} | {accuracy(r, refs[sp0])} |"
        )
        print(lines[-1], file=sys.stderr)
    lines += [
        "",
        "## seed (explicit RK6 + CSM, sub-stepped)",
        "",
        "| spacing [mm] | contact nodes | stable sub-step [s] | sub-steps per 1 ms step | per sub-step [us] "
        "| per 1 ms step [ms] | x real time |",
        "|---|---|---|---|---|---|---|",
    ]
    for sp in spacings:
        r2 = seed_substep_cost(sp)
        per_step_ms = r2["subs_per_ms"] * r2["per_sub_us"] / 1e3
        lines.append(
            f"| {sp * 1e3:g} | {r2['nodes']:.0f} | {r2['h_max']:.3g} | {r2['subs_per_ms']:.0f} "
            f"| {r2['per_sub_us']:.1f} | {per_step_ms:.1f} | {per_step_ms:.0f}x slower |"
        )
        print(lines[-1], file=sys.stderr)
    text = "\n".join(lines) + "\n"
    if args.out:
        with open(args.out, "w", encoding="utf-8") as fh:
            fh.write(text)
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
