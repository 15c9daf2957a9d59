"""The per-step pipeline shared by the node and resimulate: deterministic, complete reset, output timing,
faults, stability refusal; and it imports without ROS."""

from __future__ import annotations

import math
import subprocess
import sys
from types import SimpleNamespace
from typing import Any

import numpy as np
import pytest

from fingertip_sim.model.config import FingertipConfig
from fingertip_sim.model.params import ConfigError
from fingertip_sim.model.state import ContactState, Phase, StageInput, no_contact_state
from fingertip_sim.sim.loadcell import LoadcellConfig
from fingertip_sim.sim.pipeline import Pipeline, cloud_points
from fingertip_sim.sim.stage import StageConfig


def configs(rate: int = 1000, wrench_rate: int = 250, cloud_rate: int = 100, tier: str = "bundle") -> dict[str, Any]:
    return {
        "": SimpleNamespace(rate=rate, wrench_rate=wrench_rate, cloud_rate=cloud_rate),
        "model.": FingertipConfig(tier=tier),
        "stage.": StageConfig(),
        "loadcell.": LoadcellConfig(),
    }


def run(pipe: Pipeline, steps: int, commands: dict[int, tuple[str, float]]) -> np.ndarray:
    """Outputs (Fx..Tz, stick ratio, phase) of ``steps`` steps; ``commands`` keyed by step index."""
    rows = []
    for k in range(steps):
        if k in commands:
            pipe.command(*commands[k])
        state = pipe.step()
        if pipe.signals_due:
            assert pipe.reading is not None
            rows.append([*pipe.reading.force, *pipe.reading.moment, state.stick_ratio, int(state.phase)])
    return np.array(rows)


PRESS_SLIDE = {0: ("depth", 1.0e-3), 150: ("velocity", 5.0e-3)}


@pytest.mark.parametrize(("tier", "steps"), [("bundle", 600), ("surface", 300)])
def test_identical_runs_and_a_complete_reset(tier: str, steps: int) -> None:
    """What resimulate relies on: the same commands give the same outputs, after a reset too."""
    first = run(Pipeline(configs(tier=tier)), steps, PRESS_SLIDE)
    assert first.shape == (steps // 4, 8)
    assert first[:, 2].max() > 0.3 and first[-1, 6] < first[0, 6]  # pressed, then slipping
    again = Pipeline(configs(tier=tier))
    np.testing.assert_array_equal(run(again, steps, PRESS_SLIDE), first)  # bit for bit

    # another history, then a reset: the same commands give the same outputs again
    pipe = Pipeline(configs(tier=tier))
    run(pipe, 200, {0: ("depth", 1.5e-3), 50: ("velocity", -8e-3), 120: ("orientation", 0.2)})
    pipe.tare()
    pipe.reset()
    np.testing.assert_array_equal(run(pipe, steps, PRESS_SLIDE), first)
    assert pipe.k == 200 + steps and pipe.sim_ns == (200 + steps) * 1_000_000  # the clock is not reset


def test_output_timing_and_start_at() -> None:
    pipe = Pipeline(configs(rate=1000, wrench_rate=250, cloud_rate=100), model_factory=FakeModel)
    due = [(pipe.step(), pipe.signals_due, pipe.cloud_due)[1:] for _ in range(40)]
    assert [k + 1 for k, (s, _) in enumerate(due) if s] == [4, 8, 12, 16, 20, 24, 28, 32, 36, 40]
    assert [k + 1 for k, (_, c) in enumerate(due) if c] == [1, 10, 20, 30, 40]
    pipe.start_at(2_000_000_000)
    pipe.step()
    assert pipe.k == 2001 and pipe.cloud_due and not pipe.signals_due
    with pytest.raises(ValueError, match="whole number"):
        pipe.start_at(1_500)


def test_tare_zeroes_the_reading() -> None:
    cfg = configs(wrench_rate=1000)
    cfg["loadcell."] = LoadcellConfig(noise_fx=0, noise_fy=0, noise_fz=0, noise_tx=0, noise_ty=0, noise_tz=0,
                                      drift_force=0, drift_torque=0)
    pipe = Pipeline(cfg, model_factory=FakeModel)
    pipe.command("depth", 1e-3)
    for _ in range(100):
        pipe.step()
    assert pipe.reading is not None and pipe.reading.force[2] > 0.1
    offset = pipe.tare()
    pipe.step()
    assert offset[2] > 0.1 and abs(pipe.reading.force[2]) < 0.05


class FakeModel:
    """A spring under the stage depth; non-finite at a chosen step."""

    def __init__(self, config: FingertipConfig, nan_at: int = -1, limit: float | None = None) -> None:
        self.n = 0
        self.nan_at = nan_at
        self.fired = False  # once: the fault's reset restarts the count
        self.limit = limit

    def step(self, stage: StageInput, dt: float) -> ContactState:
        self.n += 1
        fire = self.n == self.nan_at and not self.fired
        self.fired |= fire
        fz = math.nan if fire else 200.0 * max(stage.depth, 0.0)
        return ContactState(
            force=np.array([0.0, 0.0, fz]), moment=np.zeros(3), contact_area=1e-6, stick_ratio=1.0,
            phase=Phase.STICK, n_contact=1,
        )

    def reset(self) -> None:
        self.n = 0  # counts the session's steps: the build's warm-up and stiffness probe end with a reset

    def max_stable_dt(self) -> float | None:
        return self.limit

    @property
    def yaw_refusal(self) -> str | None:
        return "a fake model has no yaw"

    @property
    def max_depth(self) -> float:
        return 0.01

    @property
    def max_orientation(self) -> float:
        return math.inf


def test_a_non_finite_step_is_a_fault_and_the_session_goes_on() -> None:
    pipe = Pipeline(configs(wrench_rate=1000), model_factory=lambda c: FakeModel(c, nan_at=5))  # after the reset
    pipe.command("depth", 1e-3)
    faults = []
    for _ in range(10):
        state = pipe.step()
        faults.append(pipe.fault)
        assert math.isfinite(float(state.force[2]))
    assert [bool(f) for f in faults] == [False] * 4 + [True] + [False] * 5
    assert "non-finite model state at t = 0.005000 s" in faults[4]
    assert pipe.health_faults == 1


def test_a_step_beyond_the_tier_limit_is_refused() -> None:
    with pytest.raises(ConfigError, match=r"rate = 1000 Hz gives dt = 0.001 s.*raise rate to >= 10000 Hz"):
        Pipeline(configs(), model_factory=lambda c: FakeModel(c, limit=1e-4))


def test_cloud_points_layout() -> None:
    assert cloud_points(no_contact_state()).shape == (0, 9)
    pipe = Pipeline(configs())
    pipe.command("depth", 1e-3)
    for _ in range(100):
        state = pipe.step()
    pts = cloud_points(state)
    assert pts.dtype == np.float32 and pts.shape[1] == 9 and len(pts) == state.n_contact > 0
    assert float(pts[:, 3].sum()) == pytest.approx(float(state.force[2]), rel=1e-4)


def test_the_pipeline_imports_without_ros() -> None:
    code = "import sys, fingertip_sim.sim.pipeline; sys.exit('rclpy' in sys.modules)"
    assert subprocess.run([sys.executable, "-c", code], check=False).returncode == 0
