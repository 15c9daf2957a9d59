"""Sliding predictions of the calibrated fingerpad (seed 001's protocol): area change, CoF, stick ratio.

Protocol (seed 001, section 2): the stage holds the normal force by force control (1 N unless given),
then slides the finger over the plate at 20 mm/s. Direction: the stage moves the finger, and +x is the
finger's radial side (``fingerpad``: u toward the radial side, +x at theta = 0), so *radial* sliding is
velocity > 0 (the finger moves toward its radial side; the plate's friction on it points ulnarly,
F_x < 0) and *ulnar* sliding is velocity < 0. Seed 001 slid the plate under a fixed finger: the
relative motion is the same.

Area change: (A_steady - A_onset) / A_onset, A_onset the area at the last step before the slide starts
(the normally loaded finger), A_steady the mean over the last ``STEADY_SHARE`` of the stroke. Static CoF:
the peak of |F_t| / F_n before gross slip ends the stick-slip transition (the first step in gross slip),
dynamic CoF: the mean of |F_t| / F_n over the steady window. Everything comes from
``offline.run_scene`` with the ``bundle`` tier (the fingerpad's live theta, roll and bulk compliance).

Roll compliance and shear-induced area reduction (``shear_area_reduction``, the bundle tier's
a (1 - beta (u / l0)^2) per node): the two parameters of this study that the normal-loading calibration
cannot fix. ``fit_sliding`` picks both together (bounded Nelder-Mead, scipy) on the *measured 0 and 45
degree* area changes alone (``reference/seed001_sliding_area_change.csv``); the 15 and 30 degree values
are predictions.
"""

from __future__ import annotations

import csv
import dataclasses
import math
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np

from fingertip_sim.model.config import FingertipConfig
from fingertip_sim.model.params import replace_validated
from fingertip_sim.model.state import Phase
from fingertip_sim.model.timeseries import TimeSeries
from fingertip_sim.offline import run_scene
from fingertip_sim.scene import Scene, parse_scene

SPEED = 20.0e-3  # m/s (seed 001)
HOLD = 1.0  # s of normal loading before the slide (the stage rotates first, then presses)
STROKE = 0.6  # s of sliding (12 mm at 20 mm/s)
STEADY_SHARE = 0.3  # the last 30 % of the stroke is "steady sliding"
DIRECTIONS = {"radial": 1.0, "ulnar": -1.0}


def slide_scene(theta_deg: float, direction: str, force: float = 1.0) -> Scene:
    """Seed 001's protocol at one orientation: rotate, press to ``force`` by force control, slide."""
    sign = DIRECTIONS[direction]
    rotate = abs(math.radians(theta_deg)) / 2.0 + 0.1  # the stage turns at <= 2 rad/s, out of contact
    return parse_scene(
        {
            "name": f"seed001_slide_{direction}_{theta_deg:g}deg_{force:g}N",
            "duration": rotate + HOLD + STROKE,
            "timeline": [
                {"t": 0.0, "orientation": math.radians(theta_deg)},
                {"t": rotate, "normal_force": force},
                {"t": rotate + HOLD, "velocity": sign * SPEED},
            ],
        }
    )


@dataclasses.dataclass(frozen=True)
class SlideResult:
    theta_deg: float
    direction: str
    force: float
    area_onset: float  # [m^2]
    area_steady: float  # [m^2]
    static_cof: float
    dynamic_cof: float
    series: TimeSeries
    slide_start: int  # first step of the slide

    @property
    def area_change(self) -> float:
        """Relative change of the contact area from onset to steady sliding (-0.1 = 10 % smaller)."""
        return self.area_steady / self.area_onset - 1.0


def slide(config: FingertipConfig, theta_deg: float, direction: str, force: float = 1.0,
          dt: float = 1.0e-3) -> SlideResult:
    """One run of seed 001's protocol (module docstring)."""
    scene = slide_scene(theta_deg, direction, force)
    ts = run_scene(config, scene, dt=dt)
    start_t = scene.events[-1].t
    start = int(np.searchsorted(ts.t, start_t - 1e-12))
    moving = start + int(np.argmax(np.abs(ts.stage[start:, 3]) > 0.0))
    steady = slice(ts.t.shape[0] - max(2, round(STEADY_SHARE * (ts.t.shape[0] - moving))), ts.t.shape[0])
    cof = ts.friction / np.maximum(ts.normal, 1e-12)
    gross = np.flatnonzero(ts.phase[moving:] == int(Phase.GROSS_SLIP))
    end = moving + (int(gross[0]) + 1 if gross.size else ts.t.shape[0] - moving)
    return SlideResult(theta_deg, direction, force, float(ts.contact_area[moving - 1]),
                       float(np.mean(ts.contact_area[steady])), float(np.max(cof[moving:end])),
                       float(np.mean(cof[steady])), ts, moving)


def measured_area_change(path: Path) -> dict[tuple[str, float], float]:
    """(direction, rotation_deg) -> relative area change of seed 001 Fig. 4.2b (fractions)."""
    with path.open() as fh:
        rows = list(csv.DictReader(line for line in fh if not line.lstrip().startswith("#")))
    return {(r["direction"].strip(), float(r["rotation_deg"])): float(r["area_change_percent"]) / 100.0
            for r in rows}


@dataclasses.dataclass(frozen=True)
class SlidingFit:
    roll_compliance: float  # [rad/(N m)]
    shear_area_reduction: float  # beta
    error: float  # sum of squared area-change errors at the measured points
    evaluations: int


def fit_sliding(config: FingertipConfig, measured: dict[tuple[str, float], float], *,
                roll_bounds: tuple[float, float], beta_bounds: tuple[float, float] | None = (0.0, 2.0),
                start: tuple[float, float] = (10.0, 0.05), maxfev: int = 80,
                progress: Callable[[float, float, float], None] | None = None) -> SlidingFit:
    """roll_compliance and (unless ``beta_bounds`` is None) shear_area_reduction minimising the squared
    area-change error at the measured points: bounded Nelder-Mead over (log c_roll, beta), or a bounded
    scalar search over log c_roll alone with beta kept from ``config``."""
    from scipy.optimize import minimize, minimize_scalar

    count = 0

    def err(log_c: float, beta: float) -> float:
        nonlocal count
        count += 1
        c = replace_validated(config, roll_compliance=float(math.exp(log_c)), shear_area_reduction=float(beta))
        e = sum((slide(c, deg, d).area_change - v) ** 2 for (d, deg), v in measured.items())
        if progress is not None:
            progress(math.exp(log_c), beta, e)
        return e

    lo, hi = math.log(roll_bounds[0]), math.log(roll_bounds[1])
    if beta_bounds is None:
        beta = config.shear_area_reduction
        res = minimize_scalar(lambda x: err(x, beta), bounds=(lo, hi), method="bounded",
                              options={"maxiter": 16, "xatol": 0.05})
        return SlidingFit(float(math.exp(res.x)), beta, float(res.fun), count)
    x0 = [min(max(math.log(start[0]), lo), hi), min(max(start[1], beta_bounds[0]), beta_bounds[1])]
    res = minimize(lambda x: err(float(x[0]), float(x[1])), x0, method="Nelder-Mead",
                   bounds=[(lo, hi), beta_bounds],
                   options={"maxfev": maxfev, "xatol": 0.01, "fatol": 1.0e-6, "initial_simplex":
                            [x0, [x0[0] + 0.5, x0[1]], [x0[0], x0[1] + 0.05]]})
    return SlidingFit(float(math.exp(res.x[0])), float(res.x[1]), float(res.fun), count)


def mindlin_stick_ratio(load_ratio: np.ndarray) -> np.ndarray:
    """Cattaneo-Mindlin sphere: stick area ratio (c/a)^2 = (1 - Q/(mu P))^(2/3) (DESIGN.md section 4)."""
    return np.asarray(np.clip(1.0 - load_ratio, 0.0, 1.0) ** (2.0 / 3.0))


def stick_curve(result: SlideResult) -> tuple[np.ndarray, np.ndarray]:
    """(Q / Q_steady, stick ratio) over the stick-to-slip transition of one run."""
    ts = result.series
    k = result.slide_start
    q_ss = float(np.mean(ts.friction[-max(2, round(STEADY_SHARE * (ts.t.shape[0] - k))):]))
    gross = np.flatnonzero(ts.phase[k:] == int(Phase.GROSS_SLIP))
    end = k + (int(gross[0]) + 1 if gross.size else ts.t.shape[0] - k)
    return ts.friction[k - 1:end] / q_ss, ts.stick_ratio[k - 1:end]


def sweep(config: FingertipConfig, angles: Sequence[float], forces: Sequence[float] = (1.0,),
          directions: Sequence[str] = ("radial", "ulnar"), dt: float = 1.0e-3,
          progress: Callable[[str], None] | None = None) -> list[SlideResult]:
    out = []
    for f in forces:
        for deg in angles:
            for d in directions:
                out.append(slide(config, deg, d, f, dt))
                if progress is not None:
                    progress(f"{d} {deg:g} deg {f:g} N: area {100 * out[-1].area_change:+.1f} %")
    return out
