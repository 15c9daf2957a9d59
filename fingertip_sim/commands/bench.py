"""`fingertip-sim bench`: the speed-accuracy trade of every tier, written to bench/RESULTS.md with plots.

See fingertip_sim.studies.tradeoff for what is measured. ``--quick`` runs a small matrix (the test
suite checks that the command produces its table and figures); the committed results are a full run.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import os
import platform
import time
from pathlib import Path
from typing import Any

import numpy as np

from fingertip_sim.commands.progress import ItemProgress
from fingertip_sim.model.config import TIERS, FingertipConfig
from fingertip_sim.model.fingertip import Fingertip
from fingertip_sim.model.presets import PRESETS
from fingertip_sim.model.timeseries import press_slide_profile, stage_array
from fingertip_sim.studies import mujoco_baseline, mujoco_flex, tradeoff
from fingertip_sim.studies.report import markdown_table, new_figure, save_figure

# Tiers whose whole-scene runs would take hours here: their cost is sampled over a few steps.
COST_ONLY = {"seed": 3}

# Ho & Hirai's C++ took 4-10 minutes per hemisphere trial (a press and slide at 5 mm/s).
SEED_CPP_SECONDS = (240.0, 600.0)


def register(sub: Any) -> None:
    p = sub.add_parser("bench", help="measure the speed-accuracy trade of the tiers", description=__doc__)
    p.add_argument("--out", type=Path, default=Path("bench"), help="directory for RESULTS.md and figures")
    p.add_argument("--quick", action="store_true", help="a small matrix (seconds, for tests)")
    p.add_argument("--repeats", type=int, default=3, help="timed repeats per configuration (median)")
    p.add_argument("--tiers", default=",".join(TIERS), help="comma-separated tiers to measure")
    p.add_argument(
        "--render", type=Path, metavar="JSON", help="re-write the table and plots from a results.json of an earlier run"
    )
    p.add_argument(
        "--mujoco-only",
        action="store_true",
        help="re-measure only the MuJoCo section (rigid sphere, flexcomp soft body, ours on the same scene) and "
        "rewrite RESULTS.md with every other table from OUT/results.json",
    )
    p.add_argument(
        "--yaw-cost", action="store_true",
        help=f"measure only the per-step cost of yaw and replace RESULTS.md's section '{YAW_SECTION}' (no sweep)",
    )
    p.set_defaults(func=run)


# The surface tier's solve tolerance: its default, and tighter ones at the default mesh and step.
SURFACE_TOLERANCES = (1e-4, 1e-5)


def variants(tier: str, quick: bool) -> list[tradeoff.Variant]:
    tolerances = SURFACE_TOLERANCES[:1] if quick else SURFACE_TOLERANCES
    if quick:
        out = [tradeoff.Variant(tier, h, 1e-3) for h in (1.0e-3, 0.5e-3)]
        return out + ([tradeoff.Variant(tier, 1.0e-3, 1e-3, t) for t in tolerances] if tier == "surface" else [])
    spacings: tuple[float, ...] = (0.5e-3, 0.35e-3, 0.25e-3, 0.18e-3)
    dts: tuple[float, ...] = (1e-2, 1e-3, 1e-4)
    if tier == "lumped":
        spacings = (0.25e-3,)
    if tier in COST_ONLY:
        spacings, dts = (1.0e-3, 0.5e-3, 0.25e-3), (1e-3,)
    out = [tradeoff.Variant(tier, h, dt) for h in spacings for dt in dts]
    return out + ([tradeoff.Variant(tier, 0.25e-3, 1e-3, t) for t in tolerances] if tier == "surface" else [])


def render(args: argparse.Namespace) -> int:
    """Tables and plots from a saved run (e.g. after the presets changed); nothing is re-measured."""
    raw = json.loads(args.render.read_text())
    ms = [tradeoff.Measurement(**{**m, "variant": tradeoff.Variant(**m["variant"])}) for m in raw["measurements"]]
    mj = mujoco_baseline.MujocoResult(**raw["mujoco"]) if raw.get("mujoco") else None
    ours = {t: (v["stepped"], v["batch"], v["contact_nodes"]) for t, v in raw["ours_per_step_us"].items()}
    args.quick, args.repeats = raw["quick"], raw["repeats"]
    args.numba_threads = raw.get("numba_threads", "not recorded")  # the run's, not this process's
    args.default_tolerance = raw.get("surface_default_tolerance", DEFAULT_TOLERANCE)
    scaling = [tuple(row) for row in raw["scaling"]]
    write_results(
        args.out, ms, scaling, mj, ours, tradeoff.Variant(**raw["reference"]), args, raw["elapsed_s"],  # type: ignore[arg-type]
        flex=raw.get("mujoco_flex"),
    )
    if raw.get("yaw_cost"):  # the section, and its record in the results.json just written
        put_yaw_section(args.out / "RESULTS.md", raw["yaw_cost"])
        again = json.loads((args.out / "results.json").read_text())
        again["yaw_cost"] = raw["yaw_cost"]
        (args.out / "results.json").write_text(json.dumps(again, indent=1, default=float))
    print(f"wrote {args.out / 'RESULTS.md'} from {args.render}")
    return 0


def run(args: argparse.Namespace) -> int:
    if args.render is not None:
        return render(args)
    if args.mujoco_only:
        return mujoco_only(args)
    os.environ.setdefault("NUMBA_NUM_THREADS", "1")
    args.numba_threads = os.environ["NUMBA_NUM_THREADS"]
    if args.yaw_cost:
        return write_yaw_cost(args)
    args.default_tolerance = DEFAULT_TOLERANCE
    tiers = [t for t in args.tiers.split(",") if t]
    out: Path = args.out
    out.mkdir(parents=True, exist_ok=True)
    started = time.time()
    tradeoff.warm_up(tiers)
    # the finest mesh and step, solved to a tolerance tighter than any variant's
    reference = tradeoff.Variant(
        "surface", 0.5e-3 if args.quick else 0.15e-3, 1e-3 if args.quick else 1e-4, 1e-6 if args.quick else 1e-5
    )
    if "surface" not in tiers:
        reference = dataclasses.replace(reference, tier=tiers[-1], tolerance=None)
    full_tiers = [t for t in tiers if t not in COST_ONLY]
    sampled_tiers = [t for t in tiers if t in COST_ONLY]
    measurements: list[tradeoff.Measurement] = []
    for scene in tradeoff.SCENES:
        vs = [v for tier in full_tiers for v in variants(tier, args.quick)]
        with ItemProgress(len(vs), f"bench {scene.name}") as progress:
            measurements += tradeoff.measure_scene(
                scene, vs, reference, repeats=1 if args.quick else args.repeats, progress=progress
            )
        for tier in sampled_tiers:
            for v in variants(tier, args.quick):
                print(f"  {scene.name}: {v.label} (cost sample)", flush=True)
                config = scene.config(**v.settings)
                step_us, n = tradeoff.sample_step_cost(config, v.dt, steps=COST_ONLY[tier])
                measurements.append(tradeoff.Measurement.cost_only(scene.name, v, n, COST_ONLY[tier], step_us))
    spacings = (1.0e-3, 0.5e-3) if args.quick else tradeoff.SCALING_SPACINGS
    scaling = tradeoff.scaling_study(
        full_tiers, spacings, steps=50 if args.quick else 400, repeats=1 if args.quick else 3
    )
    for tier in sampled_tiers:
        for h in (s for s in spacings if s >= 0.25e-3):
            step_us, n = tradeoff.sample_step_cost(
                FingertipConfig(tier=tier, node_spacing=h), 1e-3, steps=COST_ONLY[tier]
            )
            scaling.append((tier, n, step_us))
    mj, ours = against_mujoco(full_tiers, sampled_tiers, args.quick)
    write_results(out, measurements, scaling, mj, ours, reference, args, time.time() - started,
                  flex=None if args.quick else stored_flex(out))
    write_yaw_cost(args)  # its own section, kept in results.json
    print(f"wrote {out / 'RESULTS.md'}")
    return 0


def mujoco_profile(dt: float = 1e-3) -> list[Any]:
    return press_slide_profile(depth=1e-3, dt=dt, press_time=0.05, speed=5e-3, slide_distance=4.5e-3)


def against_mujoco(
    full_tiers: list[str], sampled_tiers: list[str], quick: bool
) -> tuple[mujoco_baseline.MujocoResult | None, dict[str, tuple[float, float, int]]]:
    """MuJoCo's rigid sphere and ours on the same scene at the default hemisphere, per step."""
    mj = None
    profile = mujoco_profile()
    if mujoco_baseline.available():
        mj = mujoco_baseline.run(profile, radius=0.01, dt=1e-3, mu=0.8)
    # ours on the same scene at the default hemisphere: stepped from Python like mj_step, and batched
    ours = {
        tier: tradeoff.per_step_costs(FingertipConfig(tier=tier), profile, 1e-3, repeats=1 if quick else 3)
        for tier in full_tiers
    }
    for tier in sampled_tiers:
        step_us, n = tradeoff.sample_step_cost(FingertipConfig(tier=tier), 1e-3, steps=COST_ONLY[tier])
        ours[tier] = (step_us, math.nan, n)
    return mj, ours


def load_average() -> str:
    try:
        return " / ".join(f"{v:.2f}" for v in os.getloadavg())
    except OSError:
        return "unknown"


def mujoco_only(args: argparse.Namespace) -> int:
    """Re-measure the MuJoCo section; every other table comes unchanged from the run in OUT/results.json."""
    path = args.out / "results.json"
    if not path.exists():
        raise SystemExit(f"bench --mujoco-only: no {path} (run `fingertip-sim bench --out {args.out}` first)")
    if not mujoco_baseline.available():
        raise SystemExit("bench --mujoco-only: MuJoCo is not installed (pip install -r requirements-bench.txt)")
    os.environ.setdefault("NUMBA_NUM_THREADS", "1")
    raw = json.loads(path.read_text())
    started, load_before = time.time(), load_average()
    tiers = list(raw["ours_per_step_us"])
    tradeoff.warm_up(tiers)
    mj, ours = against_mujoco(
        [t for t in tiers if t not in COST_ONLY], [t for t in tiers if t in COST_ONLY], args.quick
    )
    profile = mujoco_profile()
    rows = mujoco_flex.measure(mujoco_profile, mujoco_flex.matrix(args.quick))
    raw["mujoco"] = dataclasses.asdict(mj) if mj else None
    raw["ours_per_step_us"] = {t: {"stepped": a, "batch": b, "contact_nodes": n} for t, (a, b, n) in ours.items()}
    raw["mujoco_flex"] = {
        "rows": rows,
        "ours_partial_slip": ours_partial_slip([t for t in tiers if t not in COST_ONLY], profile),
        "elapsed_s": time.time() - started,
        "load": [load_before, load_average()],
        "quick": bool(args.quick),
    }
    path.write_text(json.dumps(raw, indent=1, default=float))
    args.render = path
    return render(args)


def ours_partial_slip(tiers: list[str], profile: list[Any]) -> dict[str, list[list[float]]]:
    """Each tier's friction force and stick ratio at the sampled stage displacements of the MuJoCo scene."""
    stages = stage_array(profile)
    xs = [s.x for s in profile]
    out = {}
    for tier in tiers:
        o = Fingertip(FingertipConfig(tier=tier)).run(stages, 1e-3)
        ks = [next(k for k, xk in enumerate(xs) if xk >= x - 1e-12) for x in mujoco_flex.SAMPLE_X]
        out[tier] = [[float(o.force[k, 0]), float(o.stick_ratio[k])] for k in ks]
    return out


def stored_flex(out: Path) -> dict[str, Any] | None:
    """The flexcomp section an earlier ``--mujoco-only`` stored in OUT/results.json, marked as carried over: a full
    run does not re-measure it (it takes most of an hour), and must not drop it."""
    path = out / "results.json"
    if not path.exists():
        return None
    flex = json.loads(path.read_text()).get("mujoco_flex")
    if not flex or flex.get("quick"):
        return None
    return {**flex, "carried_over": True}


def flex_lines(flex: dict[str, Any]) -> list[str]:
    """The flexcomp rows of the MuJoCo section, from what ``mujoco_only`` stored."""
    rows = flex["rows"]
    load = flex["load"]
    same_run = ("an earlier run than the rigid sphere and our rows above (a full `fingertip-sim bench` keeps this "
                "section as it was; `--mujoco-only` re-measures it with them)" if flex.get("carried_over") else
                "the rigid sphere and our rows above come from the same run")
    lines = [
        "\n### MuJoCo's deformable: a flexcomp soft hemisphere\n",
        f"Measured by `fingertip-sim bench --mujoco-only{' --quick' if flex['quick'] else ''}` in "
        f"{flex['elapsed_s']:.0f} s (load average 1/5/15 min {load[0]} before, {load[1]} after, 2 cores shared); "
        f"{same_run}. The soft body (`studies/mujoco_flex.py`) is "
        "our default fingertip's shape: a solid hemisphere of 10 mm radius, its flat top pinned to the stage, meshed "
        "as vertical columns on a square grid of our node spacing (graded layers, hexahedra split into 6 "
        "tetrahedra, columns within 5.5 mm of the axis), E = 150 kPa (ours), Poisson 0.3, Rayleigh damping "
        "6.7e-4 s (our 100 Pa s over E), density 1100 kg/m^3 times the mass scale, friction 0.8 (our kinetic; MuJoCo "
        "has one coefficient), elliptic cones, Newton, contact solref 2 ms / solimp 0.99 0.999. The stage's joints are "
        "set to the profile every step (flex elasticity does not accept a mocap body). MuJoCo collides every flex "
        "vertex with the plane, one contact each, so contact vertices count what our contact nodes count. Cost is the "
        "median over the run's steps of one run (each row takes minutes); `us/step` includes setting the stage.\n",
    ]
    table = []
    for r in rows:
        table.append(
            [
                r["label"],
                r["note"],
                r["vertices"],
                r["dofs"],
                "yes" if r["stable"] else f"no (diverged at step {r['steps']})",
                r["steps"],
                r["step_us_median"],
                r["step_us_median"] * 1e-6 / r["dt"],
                r["contact_vertices"],
                r["normal_force"],
                r["penetration"] * 1e3,
                r["normal_end"] if r["whole_run"] else math.nan,
                r["penetration_end"] * 1e3 if r["whole_run"] else math.nan,
                r["friction_end"] if r["whole_run"] else math.nan,
                -r["friction_end"] / (r["mu"] * r["normal_end"]) if r["whole_run"] else math.nan,
            ]
        )
    lines.append(
        markdown_table(
            [
                "setting",
                "",
                "vertices",
                "dofs",
                "stable",
                "steps",
                "us/step",
                "wall s / sim s",
                "contact vertices",
                "normal force at end of press [N]",
                "deepest vertex in plate [mm]",
                "normal force at end [N]",
                "deepest at end [mm]",
                "friction at end [N]",
                "friction / mu N at end",
            ],
            table,
        )
    )
    lines.append(
        "\nPartial slip on the same scene: friction force (plate on fingertip, x) and the fraction of the contact "
        "that sticks at each stage displacement. Ours: the area-weighted stick ratio every node reports. MuJoCo: "
        "the fraction of contacts whose friction force lies inside the cone (|f_t| < 0.99 mu f_n) and, after the "
        f"slash, of contacts whose vertex moves slower than {mujoco_flex.STICK_SPEED_FRACTION:g} of the slide speed "
        "over the plate (its soft friction lets a contact inside the cone creep); in brackets the contacts' median "
        "speed over the plate as a fraction of the slide speed:\n"
    )
    header = ["model"] + [f"x = {x * 1e3:g} mm" for x in mujoco_flex.SAMPLE_X]
    prow = []
    for tier, pts in flex["ours_partial_slip"].items():
        prow.append([f"ours `{tier}` (949 nodes)", *(f"{f:.3g} N, {s:.2f}" for f, s in pts)])
    for r in rows:
        if not r["whole_run"]:
            continue
        cells = []
        for sample in r["samples"]:
            if sample is None:
                cells.append("—")
                continue
            _, friction, speed, cone, creep = sample
            cells.append(f"{friction:.3g} N, {cone:.2f} / {speed:.2f} ({creep:.2f})")
        prow.append([f"MuJoCo flexcomp {r['label']} ({r['contact_vertices']} contacts)", *cells])
    lines.append(markdown_table(header, prow))
    lines.append(
        "\nLike for like, with caveats. Same shape, modulus, damping, friction, scene and step; not the same "
        "model. (1) Ours take each node's stiffness from the material and stick or slip by its friction law exactly; "
        "MuJoCo's flex vertices carry mass and its contacts are soft constraints whose stiffness scales with that "
        "mass: at the real density (1100 kg/m^3) "
        "the vertices sink through the plate by nearly the whole press, whatever solimp or a 0.1 ms step, so the "
        "rows that carry load scale the masses up, which slows the body's own dynamics (its normal force is still "
        "building when the press ends). (2) Contacts are per vertex against the plane, for interior vertices too: "
        "where the body sinks past its first layer, those count. (3) MuJoCo has one friction coefficient "
        "(ours static 1.0, kinetic 0.8: it gets 0.8) and no true stick: a contact inside the cone creeps at a "
        "speed its regularisation sets, so its friction force depends on the slide speed and the stick counts "
        "above are its cone test, not ours. (4) Flex elasticity is explicit under Euler and is no longer taken "
        "implicitly by `implicit`/`implicitfast` (MuJoCo refuses the model); only `discrete` is stable at 1 ms. "
        "(5) MuJoCo's cost includes building the contact list and the constraint solve over every contact; it runs "
        "single-threaded here as ours does.\n"
    )
    return lines


DEFAULT_TOLERANCE = FingertipConfig().surface_tolerance


def tolerance_cell(v: tradeoff.Variant, default: float) -> str:
    if v.tier != "surface":
        return "-"
    return f"{v.tolerance:g}" if v.tolerance is not None else f"{default:g} (default)"


def preset_of(m: tradeoff.Measurement) -> str:
    names = [
        name
        for name, p in PRESETS.items()
        if p.tier == m.variant.tier
        and m.variant.tolerance is None
        and math.isclose(p.node_spacing, m.variant.node_spacing)
        and math.isclose(p.dt, m.variant.dt)
    ]
    return ", ".join(names)


def write_results(
    out: Path,
    ms: list[tradeoff.Measurement],
    scaling: list[tuple[str, int, float]],
    mj: mujoco_baseline.MujocoResult | None,
    ours: dict[str, tuple[float, float, int]],
    reference: tradeoff.Variant,
    args: argparse.Namespace,
    elapsed: float,
    *,
    flex: dict[str, Any] | None = None,
) -> None:
    lines = [
        "# Speed-accuracy trade (`fingertip-sim bench`)\n",
        f"Produced by `fingertip-sim bench{' --quick' if args.quick else ''}` in {elapsed:.0f} s on "
        f"{platform.processor() or platform.machine()}, Python {platform.python_version()}, one thread "
        f"(NUMBA_NUM_THREADS={args.numba_threads}). Cost is wall time per simulated second "
        + ("(one run)" if args.quick else f"(median of {args.repeats} runs, or of as many as make "
           f"{tradeoff.MIN_TIMED:g} s for a short run)")
        + f"; errors are against the reference `{reference.label}` "
        "of the same scene: relative L2 of the friction-force curve and of the stick-ratio curve over the whole "
        "press-slide-reverse run, and the relative error of the stage displacement at gross slip.\n",
    ]
    for scene in tradeoff.SCENES:
        rows = [m for m in ms if m.scene == scene.name]
        front = set(tradeoff.pareto_front([(m.wall_per_sim_s, m.friction_error) for m in rows]))
        lines.append(f"\n## {scene.name}\n")
        table = [
            [
                m.variant.tier,
                m.variant.node_spacing * 1e3,
                m.variant.dt,
                tolerance_cell(m.variant, args.default_tolerance),
                m.n_contact,
                m.step_us,
                m.wall_per_sim_s,
                1.0 / m.wall_per_sim_s,
                m.friction_error,
                m.stick_error,
                m.gross_slip_error,
                "yes" if i in front else "",
                preset_of(m),
            ]
            for i, m in enumerate(rows)
        ]
        lines.append(
            markdown_table(
                [
                    "tier",
                    "spacing [mm]",
                    "dt [s]",
                    "surface tolerance",
                    "contact nodes",
                    "us/step",
                    "wall s / sim s",
                    "x real time",
                    "friction L2",
                    "stick-ratio L2",
                    "gross-slip x err",
                    "Pareto",
                    "preset",
                ],
                table,
            )
        )
        plot_pareto(out / f"pareto_{scene.name}.png", rows, front, scene.name)
        lines.append(f"\n![error vs cost, {scene.name}](pareto_{scene.name}.png)\n")
    lines.append("\n## Targets at the default hemisphere, 1 kHz step\n")
    target = {"surface": 10.0, "bundle": 100.0, "lumped": 5000.0}
    trows = []
    for m in ms:
        v = m.variant
        at_default = v.dt == 1e-3 and math.isclose(v.node_spacing, 0.25e-3) and v.tolerance is None
        if m.scene == "hemisphere" and at_default and v.tier in target:
            rt = 1.0 / m.wall_per_sim_s
            trows.append([v.tier, m.n_contact, rt, target[v.tier], "met" if rt >= target[v.tier] else "MISSED"])
    lines.append(markdown_table(["tier", "contact nodes", "x real time", "target", ""], trows))
    lines.append(
        f"\nEach tier at its defaults (`surface` at `surface_tolerance` {args.default_tolerance:g}; its rows at the "
        "tighter tolerances are in the table above).\n"
    )
    hemi = [m for m in ms if m.scene == "hemisphere" and m.variant.dt == 1e-3]
    if hemi:
        lines.append(
            "\nHo & Hirai's C++ took 4-10 minutes per hemisphere trial. The same scene here (wall time of the "
            "whole press-slide-reverse run):\n"
        )
        lines.append(
            markdown_table(
                ["configuration", "our run [s]", "seed / ours (4 min)", "seed / ours (10 min)"],
                [
                    [
                        m.variant.label,
                        m.wall_per_sim_s * (m.steps * m.variant.dt),
                        SEED_CPP_SECONDS[0] / (m.wall_per_sim_s * m.steps * m.variant.dt),
                        SEED_CPP_SECONDS[1] / (m.wall_per_sim_s * m.steps * m.variant.dt),
                    ]
                    for m in hemi
                ],
            )
        )
    lines.append("\n## Against MuJoCo\n")
    mj_scene = (
        "the default hemisphere (10 mm, 0.25 mm spacing) pressed 1 mm in 50 ms and slid 4.5 mm at 5 mm/s, 1 ms step"
    )
    if mj is None:
        lines.append(
            "MuJoCo is not installed (`pip install -r requirements-bench.txt`); no comparison in this run. "
            f"Ours on {mj_scene}:\n"
        )
    else:
        lines.append(
            f"MuJoCo {mj.version}: a rigid sphere of 10 mm radius pressed and slid on a plane at a 1 ms step, "
            f"stepped from Python: {mj.step_us_median:.2f} us per `mj_step` (median of {mj.steps}); it gives one "
            f"contact force (end of run: normal {mj.normal_force:.3g} N, tangential {mj.friction_force:.3g} N). "
            f"Ours on the same scene ({mj_scene}), per step: stepped from Python the same way (`Fingertip.step` in "
            "a loop, what the ROS node does) and through the batch path offline runs take (`Fingertip.run`, "
            "one kernel call for the whole run where the tier has one):\n"
        )

    def ratio(us: float) -> float:
        return us / mj.step_us_median if mj is not None else math.nan

    mrows = [
        [
            tier,
            n_contact,
            stepped_us,
            ratio(stepped_us),
            batch_us,
            ratio(batch_us),
            "total wrench, analytic stick ratio" if tier == "lumped" else "every node's forces and stick/slip",
        ]
        for tier, (stepped_us, batch_us, n_contact) in ours.items()
    ]
    lines.append(
        markdown_table(
            [
                "tier",
                "contact nodes",
                "stepped us/step",
                "stepped / MuJoCo",
                "batch us/step",
                "batch / MuJoCo",
                "gives",
            ],
            mrows,
        )
    )
    if flex is not None:
        lines += flex_lines(flex)
    lines.append("\n## Cost against contact-node count (hemisphere, 1 mm depth, sliding, 1 ms step)\n")
    srows = []
    for tier in dict.fromkeys(t for t, _, _ in scaling):
        pts = [(n, c) for t, n, c in scaling if t == tier]
        slope = tradeoff.loglog_slope([n for n, _ in pts], [c for _, c in pts]) if len(pts) > 1 else math.nan
        srows.append([tier, " / ".join(f"{n}: {c:.3g}" for n, c in pts), slope])
    lines.append(markdown_table(["tier", "nodes: us/step", "log-log slope"], srows))
    plot_scaling(out / "scaling.png", scaling)
    lines.append("\n![cost vs node count](scaling.png)\n")
    (out / "RESULTS.md").write_text("".join(lines))
    raw: dict[str, Any] = {
        "measurements": [dataclasses.asdict(m) for m in ms],
        "scaling": scaling,
        "mujoco": dataclasses.asdict(mj) if mj else None,
        "mujoco_flex": flex,
        "ours_per_step_us": {t: {"stepped": a, "batch": b, "contact_nodes": n} for t, (a, b, n) in ours.items()},
        "reference": dataclasses.asdict(reference),
        "elapsed_s": elapsed,
        "quick": bool(args.quick),
        "repeats": args.repeats,
        "numba_threads": args.numba_threads,
        "surface_default_tolerance": args.default_tolerance,
    }
    (out / "results.json").write_text(json.dumps(raw, indent=1, default=float))


def plot_pareto(path: Path, rows: list[tradeoff.Measurement], front: set[int], title: str) -> None:
    fig, ax = new_figure()
    for tier in dict.fromkeys(m.variant.tier for m in rows):
        pts = [(m.wall_per_sim_s, max(m.friction_error, 1e-6)) for m in rows if m.variant.tier == tier]
        ax.scatter(*zip(*pts, strict=True), label=tier, s=25)
    f = sorted((rows[i].wall_per_sim_s, max(rows[i].friction_error, 1e-6)) for i in front)
    if f:
        ax.step(*zip(*f, strict=True), where="post", color="k", lw=1, label="Pareto front")
    for m in rows:
        name = preset_of(m)
        if name:
            ax.annotate(
                name, (m.wall_per_sim_s, max(m.friction_error, 1e-6)), textcoords="offset points", xytext=(4, 4)
            )
    ax.axvline(1.0, color="grey", ls=":", lw=1)
    ax.set(
        xscale="log",
        yscale="log",
        xlabel="wall seconds per simulated second",
        ylabel="friction-curve relative L2 error",
        title=f"speed-accuracy trade: {title}",
    )
    ax.legend()
    save_figure(fig, path)


def plot_scaling(path: Path, scaling: list[tuple[str, int, float]]) -> None:
    fig, ax = new_figure()
    for tier in dict.fromkeys(t for t, _, _ in scaling):
        pts = np.array([(n, c) for t, n, c in scaling if t == tier], dtype=float)
        ax.plot(pts[:, 0], pts[:, 1], "o-", label=tier)
    ax.set(xscale="log", yscale="log", xlabel="contact nodes", ylabel="us per step", title="cost against node count")
    ax.legend()
    save_figure(fig, path)


YAW_SECTION = "## Cost of yaw (default hemisphere, 1 ms step)"


def write_yaw_cost(args: argparse.Namespace) -> int:
    """Measure ``tradeoff.yaw_costs`` on the MuJoCo comparison's scene and put its table in ``args.out``/RESULTS.md,
    replacing that section (or appending it): the rest of the file stays as its own run wrote it. The measurement is
    kept in results.json too (``yaw_cost``), so that ``--render`` writes the section again."""
    tiers = [t for t in args.tiers.split(",") if t]
    quick = bool(args.quick)
    load_before = os.getloadavg()
    started = time.time()
    profile = mujoco_profile()
    sampled = {t: (1 if quick else COST_ONLY[t]) for t in tiers if t in COST_ONLY}
    if quick:  # the tests: a short slide, a coarse seed
        profile = profile[:60]
    repeats = 1 if quick else max(args.repeats, 5)
    rows = tradeoff.yaw_costs(tiers, profile, 1e-3, repeats=repeats, sampled=sampled)
    command = "fingertip-sim bench --yaw-cost" + (" --quick" if quick else "") + (
        f" --tiers {args.tiers}" if args.tiers != ",".join(TIERS) else "")
    run = {
        "rows": rows, "command": command, "elapsed_s": time.time() - started, "load": [load_before[0],
        os.getloadavg()[0]], "cores": os.cpu_count(), "machine": platform.processor() or platform.machine(),
        "numba_threads": args.numba_threads, "repeats": repeats, "quick": quick, "sampled": sampled,
    }  # fmt: skip
    args.out.mkdir(parents=True, exist_ok=True)
    put_yaw_section(args.out / "RESULTS.md", run)
    raw_path = args.out / "results.json"
    if raw_path.exists():
        raw = json.loads(raw_path.read_text())
        raw["yaw_cost"] = run
        raw_path.write_text(json.dumps(raw, indent=1, default=float))
    print(f"wrote {YAW_SECTION!r} into {args.out / 'RESULTS.md'}")
    return 0


def put_yaw_section(path: Path, run: dict[str, Any]) -> None:
    """The yaw-cost section of ``run`` (``write_yaw_cost``'s record) in the markdown file ``path``, in place of the
    one it has, or appended."""
    rows = [tuple(r) for r in run["rows"]]
    base = {r[0]: (r[2], r[3]) for r in rows if r[1] == "no yaw"}
    table = [
        [t, name, n, s, f"{s / base[t][0]:.3g}", b, "—" if math.isnan(b) else f"{b / base[t][1]:.3g}",
         "—" if sweeps is None else sweeps]
        for t, name, s, b, n, sweeps in rows
    ]
    section = [
        f"\n{YAW_SECTION}\n",
        f"Produced by `{run['command']}` in {run['elapsed_s']:.0f} s ({run['machine']}, "
        f"NUMBA_NUM_THREADS={run['numba_threads']}; load average over 1 min {run['load'][0]:.2f} before, "
        f"{run['load'][1]:.2f} after, on {run['cores']} cores shared with other work). The scene of the MuJoCo "
        "comparison (pressed 1 mm in 50 ms, slid 4.5 mm at 5 mm/s) at each tier's default configuration, three ways: "
        "as it is; with the base held yawed by 0.1 rad throughout; and twisting at 1 rad/s while it slides (psi "
        "changes every step). Per-step cost: "
        + ("one run" if run["quick"] else f"the median of {run['repeats']} runs")
        + " stepped through `Fingertip.step` in a Python loop and through the batch path `Fingertip.run`; "
        + "".join(f"`{t}`: the median of {n} sliding steps after a 5-step press (its explicit sub-steps), the held "
                  "yaw not run (it turns the state every step, as the twist does). " for t, n in run["sampled"].items())
        + "The lumped tier's yawed contact runs its planar disc (a 48 x 64 quadrature, `tiers/lumped_planar.py`); "
        "the surface tier turns its node state into the step's co-rotating frame only when psi changes, and its "
        "cost follows its Gauss-Seidel sweeps over the run (last column): a twisting contact slides in every "
        "direction. The seed tier's sub-step is set by its sliding friction's damping at a tenth of the base's "
        "speed, which a twist's rim speed raises.\n\n",
        markdown_table(["tier", "motion", "contact nodes", "stepped us/step", "/ no yaw", "batch us/step", "/ no yaw",
                        "surface sweeps"], table),
    ]
    text = path.read_text() if path.exists() else ""
    head, found, tail = text.partition(f"\n{YAW_SECTION}\n")
    if found:  # drop the old section up to the next one
        nxt = tail.find("\n## ")
        tail = "" if nxt < 0 else tail[nxt:]
    path.write_text(head.rstrip("\n") + "\n" + "".join(section) + tail)
