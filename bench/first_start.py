"""Benchmark: the node's first start after set-up, with and without the kernels compiled ahead.

Not a unit test; run it by hand and commit its output (``bench/FIRST_START.md``)::

    . scripts/env.sh && python bench/first_start.py --out bench/FIRST_START.md

Each case starts from an empty numba cache, as a fresh clone does. "ahead": ``python -m
fingertip_sim.model.warmup`` (what ``scripts/env.sh`` runs once per model source) is timed, then the
default node is started ``--starts`` times and timed from process start to its first ``~/wrench`` here.
"on first use": the node is started on the empty cache and compiles its kernels itself.
"""

# rclpy's public API is only partly annotated.
# mypy: disable-error-code="no-untyped-call"
from __future__ import annotations

import argparse
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import rclpy

sys.path.insert(0, str(Path(__file__).resolve().parent))
from node_rate import startup_time, write_report  # the bench's own start-up probe and report, beside this script


def warm_up(cache: str) -> float:
    started = time.monotonic()
    subprocess.run(
        [sys.executable, "-m", "fingertip_sim.model.warmup"], env=dict(os.environ, NUMBA_CACHE_DIR=cache), check=True,
        capture_output=True,
    )
    return time.monotonic() - started


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--starts", type=int, default=3, help="node starts after the warm-up")
    ap.add_argument("--out", type=Path, default=None)
    args = ap.parse_args(argv)
    rclpy.init()
    with tempfile.TemporaryDirectory(prefix="numba-ahead-") as ahead, tempfile.TemporaryDirectory(
        prefix="numba-lazy-"
    ) as lazy:
        warm_s = warm_up(ahead)
        starts = [startup_time(ahead) for _ in range(args.starts)]
        cold = startup_time(lazy)
    rclpy.try_shutdown()
    load1 = os.getloadavg()[0]
    lines = [
        "# First start of the node",
        "",
        "Measured by `bench/first_start.py` (see its docstring): the default node (surface tier, hemisphere),",
        "process start to its first `~/wrench` in another process, each case from an empty numba cache.",
        f"{time.strftime('%Y-%m-%d')}, {platform.node()}, {os.cpu_count()} cores, load average {load1:.1f} at the "
        "end (other work on the machine included).",
        "",
        "| case | time |",
        "|---|---|",
        f"| set-up: `python -m fingertip_sim.model.warmup` (once per model source) | {warm_s:.1f} s |",
        *[f"| first wrench after the warm-up, start {i + 1} | {s:.2f} s |" for i, s in enumerate(starts)],
        f"| first wrench with no warm-up (the node compiles) | {cold:.1f} s |",
        "",
    ]
    write_report("\n".join(lines), args.out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
