"""An ATI Mini40-style six-axis loadcell: range, resolution, noise, bias drift, tare and saturation.

Pure numpy (no ROS), shared by the node and the offline simulator. It turns the contact model's true
wrench into what the sensor reports, one sample per call.

Figures (ATI Industrial Automation, Mini40 transducer, metric calibrations):

=========  ===========  ========  ===========  ===============  ===============  ================
cal.       Fx, Fy       Fz        Tx, Ty, Tz   res. Fx, Fy      res. Fz          res. T
=========  ===========  ========  ===========  ===============  ===============  ================
SI-20-1    ±20 N        ±60 N     ±1 N·m       1/200 N          1/100 N          1/8000 N·m
SI-40-2    ±40 N        ±120 N    ±2 N·m       1/100 N          1/50 N           1/4000 N·m
SI-80-4    ±80 N        ±240 N    ±4 N·m       1/50 N           1/25 N           1/2000 N·m
=========  ===========  ========  ===========  ===============  ===============  ================

The sensing ranges are those of ATI's Mini40 specification table and of the ``max`` attributes of
an SI-80-4 calibration file (``FTSensor BodyStyle="Mini40"``); the resolutions are ATI's published
DAQ-system resolutions for each calibration (the smallest change the 16-bit acquisition resolves).
The default is SI-80-4, the calibration of the thesis's rig (Mini40-SI-80-4 beneath the plate, sampled
at 2.5 kHz by a PCIe-6034E DAQ card).

Frame and signs. The reported wrench is the load the fingertip transmits to the sensor, expressed in
the loadcell frame: origin at the sensor origin, ``FingertipConfig.sensor_height`` above the
fingertip base on the finger's axis; axes parallel to the plate frame (z up, away from the plate;
x along the slide axis); the sensor is mounted on the stage and does not turn with ``theta``. So
``Fz > 0`` while the fingertip is pressed onto the plate, and sliding the stage toward +x gives
``Fx < 0`` (friction opposes the motion). These are the signs of ``ContactState.force`` and
``ContactState.moment``, which the model already takes about the same origin.

Signal chain per sample, per axis: true load + bias -> saturation (clip at ± range, flagged) ->
minus the tare offset -> plus Gaussian noise (sigma per axis, seeded generator) -> quantised to the
resolution. The bias is a random walk (``drift_*`` per sqrt(second)), as a strain-gauge bridge drifts
with temperature; ``tare()`` zeroes the current (noise-free) reading, as ATI's bias command does.
"""

from __future__ import annotations

import dataclasses
from typing import NamedTuple

import numpy as np

from fingertip_sim.model.params import spec, validate
from fingertip_sim.model.state import FloatArray

AXES = ("fx", "fy", "fz", "tx", "ty", "tz")

# calibration -> (ranges, resolutions), order Fx Fy Fz Tx Ty Tz, units N and N m
CALIBRATIONS: dict[str, tuple[tuple[float, ...], tuple[float, ...]]] = {
    "SI-20-1": ((20.0, 20.0, 60.0, 1.0, 1.0, 1.0), (1 / 200, 1 / 200, 1 / 100, 1 / 8000, 1 / 8000, 1 / 8000)),
    "SI-40-2": ((40.0, 40.0, 120.0, 2.0, 2.0, 2.0), (1 / 100, 1 / 100, 1 / 50, 1 / 4000, 1 / 4000, 1 / 4000)),
    "SI-80-4": ((80.0, 80.0, 240.0, 4.0, 4.0, 4.0), (1 / 50, 1 / 50, 1 / 25, 1 / 2000, 1 / 2000, 1 / 2000)),
}


@dataclasses.dataclass(frozen=True)
class LoadcellConfig:
    """Sensor settings (SI units); ROS parameters ``loadcell.*``."""

    calibration: str = spec(
        "SI-80-4", unit="", description="Mini40 calibration (sets ranges and resolution)", choices=tuple(CALIBRATIONS)
    )
    quantise: bool = spec(True, unit="", description="round each axis to the calibration's resolution")
    noise_fx: float = spec(0.01, unit="N", description="Gaussian noise sigma on Fx", low=0.0, high=10.0)
    noise_fy: float = spec(0.01, unit="N", description="Gaussian noise sigma on Fy", low=0.0, high=10.0)
    noise_fz: float = spec(0.02, unit="N", description="Gaussian noise sigma on Fz", low=0.0, high=10.0)
    noise_tx: float = spec(2.5e-4, unit="N m", description="Gaussian noise sigma on Tx", low=0.0, high=1.0)
    noise_ty: float = spec(2.5e-4, unit="N m", description="Gaussian noise sigma on Ty", low=0.0, high=1.0)
    noise_tz: float = spec(2.5e-4, unit="N m", description="Gaussian noise sigma on Tz", low=0.0, high=1.0)
    drift_force: float = spec(
        1.0e-3, unit="N/sqrt(s)", description="bias random walk on each force axis", low=0.0, high=10.0
    )
    drift_torque: float = spec(
        1.0e-5, unit="N m/sqrt(s)", description="bias random walk on each torque axis", low=0.0, high=1.0
    )
    seed: int = spec(1, unit="", description="seed of the noise and drift generator", low=0.0, high=2.0**31 - 1)

    def validated(self) -> LoadcellConfig:
        validate(self, "loadcell.")
        return self

    @property
    def ranges(self) -> FloatArray:
        return np.array(CALIBRATIONS[self.calibration][0])

    @property
    def resolution(self) -> FloatArray:
        return np.array(CALIBRATIONS[self.calibration][1])

    @property
    def noise(self) -> FloatArray:
        return np.array([self.noise_fx, self.noise_fy, self.noise_fz, self.noise_tx, self.noise_ty, self.noise_tz])

    @property
    def drift(self) -> FloatArray:
        return np.array([self.drift_force] * 3 + [self.drift_torque] * 3)


_NONE_SATURATED = (False, False, False, False, False, False)


class Reading(NamedTuple):
    """One sensor sample in the loadcell frame: Fx Fy Fz [N], Tx Ty Tz [N m] as floats, and which axes saturated.

    A named tuple: built once per sample on the node's every step, where a frozen dataclass costs ~1 us more.
    """

    values: tuple[float, float, float, float, float, float]
    saturated: tuple[bool, bool, bool, bool, bool, bool]

    @property
    def force(self) -> FloatArray:
        """Fx, Fy, Fz [N]."""
        return np.array(self.values[:3])

    @property
    def moment(self) -> FloatArray:
        """Tx, Ty, Tz [N m]."""
        return np.array(self.values[3:])

    @property
    def any_saturated(self) -> bool:
        return self.saturated is not _NONE_SATURATED and any(self.saturated)

    def saturated_axes(self) -> list[str]:
        return [a for a, s in zip(AXES, self.saturated, strict=True) if s]


class Loadcell:
    """A seeded, stateful sensor model; ``sample`` once per published reading (see module docstring)."""

    def __init__(self, config: LoadcellConfig | None = None) -> None:
        self._config = (config or LoadcellConfig()).validated()
        self.reset()

    @property
    def config(self) -> LoadcellConfig:
        return self._config

    def reconfigure(self, config: LoadcellConfig) -> None:
        """New settings; bias and tare are kept, the generator is reseeded only if the seed changed."""
        config = config.validated()
        if config.seed != self._config.seed:
            self._rng = np.random.default_rng(config.seed)
            self._normals.clear()
            self._next = 0
        self._config = config
        self._cache()

    def reset(self) -> None:
        """Zero bias, no tare, generator back to its seed."""
        self._rng = np.random.default_rng(self._config.seed)
        self._normals: list[list[float]] = []
        self._next = 0
        self._bias = [0.0] * 6
        self._offset = [0.0] * 6
        self._last_raw = [0.0] * 6
        self._cache()

    def _cache(self) -> None:
        c = self._config
        self._ranges = c.ranges.tolist()
        self._res = c.resolution.tolist()
        self._noise = c.noise.tolist()
        self._drift = c.drift.tolist()

    @property
    def bias(self) -> FloatArray:
        """Current bias [N, N m], Fx..Tz."""
        return np.array(self._bias)

    @property
    def offset(self) -> FloatArray:
        """Tare offset being subtracted [N, N m], Fx..Tz."""
        return np.array(self._offset)

    def tare(self) -> None:
        """Zero the current reading: subtract the last noise-free (bias included) load from now on."""
        self._offset = list(self._last_raw)

    def sample(self, force: FloatArray, moment: FloatArray, dt: float) -> Reading:
        """The reading for a true wrench (plate on fingertip, loadcell frame); ``dt`` [s] since the last sample."""
        # Six axes are too few for numpy to pay off per call: plain floats, normals drawn in blocks, the six axes
        # written out (a comprehension over zip costs ~1 us a stage; bench/NODE_OVERHEAD.md)
        if self._next >= len(self._normals):
            self._normals = self._rng.standard_normal((1024, 12)).tolist()
            self._next = 0
        z = self._normals[self._next]
        self._next += 1
        b0, b1, b2, b3, b4, b5 = self._bias
        if dt > 0.0:
            sq = dt**0.5
            d0, d1, d2, d3, d4, d5 = self._drift
            b0, b1, b2 = b0 + d0 * sq * z[6], b1 + d1 * sq * z[7], b2 + d2 * sq * z[8]
            b3, b4, b5 = b3 + d3 * sq * z[9], b4 + d4 * sq * z[10], b5 + d5 * sq * z[11]
            self._bias = [b0, b1, b2, b3, b4, b5]
        fx, fy, fz = force.tolist()
        tx, ty, tz = moment.tolist()
        raw = [fx + b0, fy + b1, fz + b2, tx + b3, ty + b4, tz + b5]
        saturated = _NONE_SATURATED
        r0, r1, r2, r3, r4, r5 = raw
        l0, l1, l2, l3, l4, l5 = self._ranges
        if abs(r0) > l0 or abs(r1) > l1 or abs(r2) > l2 or abs(r3) > l3 or abs(r4) > l4 or abs(r5) > l5:
            saturated = tuple(abs(r) > lim for r, lim in zip(raw, self._ranges, strict=True))  # type: ignore[assignment]
            raw = [min(max(r, -lim), lim) for r, lim in zip(raw, self._ranges, strict=True)]
            r0, r1, r2, r3, r4, r5 = raw
        self._last_raw = raw
        o0, o1, o2, o3, o4, o5 = self._offset
        s0, s1, s2, s3, s4, s5 = self._noise
        v0, v1, v2 = r0 - o0 + s0 * z[0], r1 - o1 + s1 * z[1], r2 - o2 + s2 * z[2]
        v3, v4, v5 = r3 - o3 + s3 * z[3], r4 - o4 + s4 * z[4], r5 - o5 + s5 * z[5]
        if self._config.quantise:
            q0, q1, q2, q3, q4, q5 = self._res
            v0, v1, v2 = round(v0 / q0) * q0, round(v1 / q1) * q1, round(v2 / q2) * q2
            v3, v4, v5 = round(v3 / q3) * q3, round(v4 / q4) * q4, round(v5 / q5) * q5
        return Reading((v0, v1, v2, v3, v4, v5), saturated)
