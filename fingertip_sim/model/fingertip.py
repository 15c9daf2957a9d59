"""The facade of the contact model: shape + material + friction + tier -> one ContactState per step.

``Fingertip(config)`` validates the configuration (ConfigError naming the parameter and its limit),
builds the cantilever bundle and the tier's solver. ``step(stage, dt)`` checks its inputs (finite,
dt > 0, depth within the shape's limit; ValueError naming the value) and delegates to the solver.
``run(stages, dt)`` is the batch path of offline runs: K steps from a (K, 8) array of depth, x, y,
vx, vy, theta, psi, omega (or (K, 6) without the yaw, which counts as zero), validated at once,
in one kernel call for tiers that offer one (``BatchSolver``) or a
Python loop of ``step`` otherwise; the results are those of K calls of ``step``.
The ROS node, the offline simulator and the benchmarks all use this class.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import numpy.typing as npt

from fingertip_sim.model.cantilevers import Bundle, build_bundle
from fingertip_sim.model.config import FingertipConfig
from fingertip_sim.model.state import BATCH_COLUMNS, BatchOutputs, ContactState, FloatArray, StageInput, pack_state
from fingertip_sim.model.tiers import Solver, make_solver, yaw_support

_STAGE_FIELDS = tuple(f.name for f in dataclasses.fields(StageInput))
_PLANAR_FIELDS = 6  # the columns before psi, omega: a (K, 6) batch has no yaw


class Fingertip:
    """A simulated soft fingertip on a rigid plate."""

    def __init__(self, config: FingertipConfig) -> None:
        self._config = config.validated()
        self._bundle = build_bundle(self._config)
        self._solver = make_solver(self._config, self._bundle)
        # a tier that knows better (the fingerpad's bulk compliance lets the stage go deeper than the pad)
        limit = getattr(self._solver, "max_stage_depth", None)
        self._max_depth = float(limit()) if limit is not None else self._bundle.shape.max_depth
        self._solver_step = self._solver.step  # bound once: the per-step path is hot
        self._no_yaw = yaw_support(self._config)  # None when the tier models psi, omega; else why not

    @property
    def config(self) -> FingertipConfig:
        return self._config

    @property
    def bundle(self) -> Bundle:
        return self._bundle

    @property
    def solver(self) -> Solver:
        return self._solver

    @property
    def max_depth(self) -> float:
        """Deepest admissible stage depth [m]: the base plane reaching the plate, or for a fingerpad with bulk
        compliance the stage depth of a 50 N normal force (``tiers.fingerpad_path.MAX_PAD_FORCE``)."""
        return self._max_depth

    @property
    def max_orientation(self) -> float:
        """Largest admissible |theta| [rad], the finger's roll about its own axis (inf where the shape ignores it)."""
        return self._bundle.shape.max_orientation

    def stuck_stiffness(self) -> tuple[float, float]:
        """(k_xy [N/m], k_yaw [N m/rad]) of the whole contact stuck: every cantilever's tangential stiffness summed,
        and weighted by its squared distance from the axis. An upper bound at any depth for the bundle-based tiers
        (the membrane does not strain under a rigid shift); the held plate's stability check takes it."""
        b = self._bundle
        k = b.k_tangential
        return float(np.sum(k)), float(np.sum(k * (b.x * b.x + b.y * b.y)))

    @property
    def yaw_refusal(self) -> str | None:
        """None when the tier models yaw about the plate normal (``StageInput.psi``, ``omega``), else why not."""
        return self._no_yaw

    def max_stable_dt(self) -> float | None:
        """Largest stable time step of the tier, None when every dt is stable."""
        return self._solver.max_stable_dt()

    def reset(self) -> None:
        """Forget all contact history (the next contact starts stuck at its touch-down point)."""
        self._solver.reset()

    def step(self, stage: StageInput, dt: float) -> ContactState:
        """Advance one step of ``dt`` seconds to the stage state ``stage``.

        Per-node arrays of the returned state may be views of solver buffers, valid until the next
        step: copy them to keep them.
        """
        if type(dt) is not float or not 0.0 < dt < math.inf:  # one test on the common path (ROS node: 1-2.5 kHz)
            if isinstance(dt, bool) or not isinstance(dt, (int, float)) or not math.isfinite(dt) or dt <= 0.0:
                raise ValueError(f"dt = {dt!r} s must be a finite number > 0")
            dt = float(dt)
        depth = stage.depth
        try:
            # one sum is finite iff every term is (barring overflow near 1e308): the cheap common path
            ok = math.isfinite(depth + stage.x + stage.y + stage.vx + stage.vy + stage.theta + stage.psi + stage.omega)
        except TypeError:
            ok = False
        if not ok:
            for name in _STAGE_FIELDS:
                value = getattr(stage, name)
                if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
                    raise ValueError(f"stage.{name} = {value!r} must be a finite number")
        if depth > self._max_depth:
            raise ValueError(
                f"stage.depth = {depth!r} m is beyond the fingertip: it must be <= {self._max_depth:g} m "
                f"(the {self._config.shape}'s limit)"
            )
        if self._no_yaw is not None and (stage.psi != 0.0 or stage.omega != 0.0):
            raise ValueError(f"stage.psi = {stage.psi!r} rad, stage.omega = {stage.omega!r} rad/s: {self._no_yaw}")
        return self._solver_step(stage, dt)

    def run(self, stages: npt.ArrayLike, dt: float) -> BatchOutputs:
        """Advance ``len(stages)`` steps of ``dt`` seconds; row k of ``stages`` is (depth, x, y, vx, vy, theta, psi,
        omega), or the first six of them (no yaw).

        The same checks as ``step`` (ValueError naming the row and the value), then one call of the
        tier's batch kernel, or a loop of ``step`` for tiers without one. The model's state carries
        over from and into ``step`` calls: run and step can be mixed.
        """
        if isinstance(dt, bool) or not isinstance(dt, (int, float)) or not math.isfinite(dt) or dt <= 0.0:
            raise ValueError(f"dt = {dt!r} s must be a finite number > 0")
        arr = np.ascontiguousarray(stages, dtype=np.float64)
        if arr.ndim != 2 or arr.shape[1] not in (_PLANAR_FIELDS, len(_STAGE_FIELDS)):
            raise ValueError(
                f"stages has shape {arr.shape}; it must be (K, {len(_STAGE_FIELDS)}): {', '.join(_STAGE_FIELDS)} "
                f"(or (K, {_PLANAR_FIELDS}) without psi, omega)"
            )
        if arr.shape[1] == _PLANAR_FIELDS:  # the yaw columns of a batch without them are zero
            arr = np.concatenate([arr, np.zeros((arr.shape[0], len(_STAGE_FIELDS) - _PLANAR_FIELDS))], axis=1)
        if arr.shape[0] == 0:
            return BatchOutputs.from_columns(np.empty((0, len(BATCH_COLUMNS))))
        # one sum is finite iff every term is (barring overflow near 1e308): the cheap common path
        if not math.isfinite(float(arr.sum())):
            finite = np.isfinite(arr)
            if not finite.all():
                k, c = (int(i) for i in np.argwhere(~finite)[0])
                raise ValueError(f"stages[{k}].{_STAGE_FIELDS[c]} = {float(arr[k, c])!r} must be a finite number")
        if float(arr[:, 0].max()) > self._max_depth:
            k = int(np.argmax(arr[:, 0] > self._max_depth))
            raise ValueError(
                f"stages[{k}].depth = {float(arr[k, 0])!r} m is beyond the fingertip: "
                f"it must be <= {self._max_depth:g} m (the {self._config.shape}'s limit)"
            )
        if self._no_yaw is not None and bool(np.any(arr[:, _PLANAR_FIELDS:] != 0.0)):
            k, c = (int(i) for i in np.argwhere(arr[:, _PLANAR_FIELDS:] != 0.0)[0])
            name = _STAGE_FIELDS[_PLANAR_FIELDS + c]
            raise ValueError(f"stages[{k}].{name} = {float(arr[k, _PLANAR_FIELDS + c])!r}: {self._no_yaw}")
        batch = getattr(self._solver, "run", None)
        if batch is not None:
            result: BatchOutputs = batch(arr, float(dt))
            return result
        return self._run_stepping(arr, float(dt))

    def _run_stepping(self, arr: FloatArray, dt: float) -> BatchOutputs:
        packed = np.empty((arr.shape[0], len(BATCH_COLUMNS)))
        step = self._solver_step
        for k, row in enumerate(arr.tolist()):
            pack_state(step(StageInput(*row), dt), packed[k])
        return BatchOutputs.from_columns(packed)
