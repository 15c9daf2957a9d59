"""Fidelity tiers: the solver contract, the registry by tier name, and helpers every tier shares.

A tier is a class with ``step(stage, dt) -> ContactState``, ``reset()`` and ``max_stable_dt()``
(``None`` when any dt is stable), constructed as ``cls(config, bundle)``. A tier may also offer
``run(stages, dt) -> BatchOutputs`` (``BatchSolver``): K validated steps in one call, with results
identical to K calls of ``step``; the facade falls back to a Python loop for tiers without it.
Each tier module registers its class with ``@register("name")``; ``make_solver`` imports
``fingertip_sim.model.tiers.<name>`` on first use, so adding a tier is adding a module. Shared here:
the contact phase from the stick map and the moment origin, so that all tiers report the same wrench
convention (state.py).
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from typing import Protocol

import numpy as np

from fingertip_sim.model.cantilevers import Bundle
from fingertip_sim.model.config import TIERS, FingertipConfig
from fingertip_sim.model.params import ConfigError
from fingertip_sim.model.state import BatchOutputs, ContactState, FloatArray, Phase, StageInput

__all__ = [
    "REGISTRY",
    "BatchSolver",
    "ContactState",
    "Solver",
    "check_support",
    "classify_phase",
    "make_solver",
    "moment_origin",
    "register",
    "yaw_support",
]


class Solver(Protocol):
    """One fidelity tier behind the facade."""

    def step(self, stage: StageInput, dt: float) -> ContactState: ...

    def reset(self) -> None: ...

    def max_stable_dt(self) -> float | None: ...


class BatchSolver(Solver, Protocol):
    """A tier with a batch path: ``stages`` (K, 8) rows of depth, x, y, vx, vy, theta, psi, omega, already
    validated (``psi``, ``omega`` zero unless ``yaw_support`` allowed them)."""

    def run(self, stages: FloatArray, dt: float) -> BatchOutputs: ...


SolverFactory = Callable[[FingertipConfig, Bundle], Solver]
REGISTRY: dict[str, SolverFactory] = {}


def register(name: str) -> Callable[[SolverFactory], SolverFactory]:
    """Class decorator: make ``cls`` the solver of tier ``name``."""

    def deco(cls: SolverFactory) -> SolverFactory:
        REGISTRY[name] = cls
        return cls

    return deco


# What only some tiers implement: a tier not listed for a feature refuses it (``check_support``) instead of
# running it with the parts it knows and silently ignoring the rest.
FINGERPAD_TIERS = ("bundle", "surface")  # theta live, tissue law, bulk compliance, torsional roll (fingerpad_path)
SHEAR_AREA_TIERS = ("bundle", "surface")  # shear_area_reduction (bundle._sums, SurfaceSolver._shear_reduced)
TISSUE_TIERS = ("bundle", "surface")  # tissue_exponent: the column law f = k_n c / (1 - c/l0)^q (tissue.py)
TISSUE_SHEAR_TIERS = ("bundle", "surface")  # tissue_shear = densifying: k_t with the law's secant
# Yaw (StageInput.psi, omega): per-node tiers rotate the roots (surface, seed: in the membrane's co-rotating frame),
# lumped has its closed forms (tiers/lumped_planar.py). The cylinder's 2.5-D strip has no nodes along its axis and
# the fingerpad's path switches orientations by column.
YAW_TIERS = ("lumped", "bundle", "surface", "seed")
YAW_SHAPES = ("hemisphere",)
FRICTION_LAW_TIERS = {"adhesive": ("bundle", "surface", "seed")}  # lumped has closed forms for coulomb, rubber only


def check_support(config: FingertipConfig) -> None:
    """ConfigError when ``config.tier`` does not implement a feature ``config`` asks for, naming the tier that does."""
    tier = config.tier
    if config.shape == "fingerpad" and tier not in FINGERPAD_TIERS:
        raise ConfigError(
            f"tier = {tier!r} does not implement shape = 'fingerpad' (orientation theta, tissue law, bulk "
            f"compliance, torsional roll): use tier = {' or '.join(repr(t) for t in FINGERPAD_TIERS)}"
        )
    if config.tissue_exponent != 0.0 and tier not in TISSUE_TIERS:
        raise ConfigError(
            f"tier = {tier!r} does not implement the tissue law: tissue_exponent = {config.tissue_exponent!r} must "
            f"be 0 for this tier; use tier = {' or '.join(repr(t) for t in TISSUE_TIERS)}"
        )
    if config.tissue_exponent != 0.0 and config.tissue_shear == "densifying" and tier not in TISSUE_SHEAR_TIERS:
        raise ConfigError(
            f"tier = {tier!r} does not implement tissue_shear = 'densifying' (each cantilever's shear stiffness "
            f"growing with its compression): use tissue_shear = 'linear' or tier = "
            f"{' or '.join(repr(t) for t in TISSUE_SHEAR_TIERS)}"
        )
    if config.bulk_stiffness != 0.0 and config.shape != "fingerpad":
        raise ConfigError(
            f"bulk_stiffness = {config.bulk_stiffness!r}: the bulk compliance in series is implemented for "
            f"shape = 'fingerpad' only (tier = 'bundle'); it must be 0 for shape = {config.shape!r}"
        )
    if config.shear_area_reduction != 0.0 and tier not in SHEAR_AREA_TIERS:
        raise ConfigError(
            f"tier = {tier!r} does not implement shear_area_reduction = {config.shear_area_reduction!r} "
            f"(must be 0 for this tier): use tier = {' or '.join(repr(t) for t in SHEAR_AREA_TIERS)}"
        )
    tiers = FRICTION_LAW_TIERS.get(config.friction_law)
    if tiers is not None and tier not in tiers:
        raise ConfigError(
            f"tier = {tier!r} does not implement friction_law = {config.friction_law!r}: use tier = "
            f"{' or '.join(repr(t) for t in tiers)}"
        )


def yaw_support(config: FingertipConfig) -> str | None:
    """None when ``config`` models yaw (psi, omega), else why not: the facade names it when refusing a twist."""
    if config.tier not in YAW_TIERS:
        return (
            f"tier = {config.tier!r} does not model yaw about the plate normal yet: use tier = "
            f"{' or '.join(repr(t) for t in YAW_TIERS)}"
        )
    if config.shape not in YAW_SHAPES:
        return (
            f"shape = {config.shape!r} does not model yaw about the plate normal yet (the cylinder's strip has no "
            f"nodes along its axis; the fingerpad's orientation path is per column): use shape = 'hemisphere'"
        )
    return None


def make_solver(config: FingertipConfig, bundle: Bundle) -> Solver:
    """The solver of ``config.tier`` for ``bundle`` (``check_support`` first)."""
    check_support(config)
    name = config.tier
    if name not in REGISTRY:
        if name not in TIERS:
            raise ConfigError(f"tier = {name!r} is not one of {', '.join(TIERS)}")
        try:
            importlib.import_module(f"{__name__}.{name}")
        except ModuleNotFoundError as exc:
            if exc.name != f"{__name__}.{name}":
                raise
            raise ConfigError(f"tier = {name!r} is not implemented yet") from None
        if name not in REGISTRY:
            raise ConfigError(f"tier = {name!r}: module {__name__}.{name} registers no solver")
    return REGISTRY[name](config, bundle)


def classify_phase(n_contact: int, n_stick: int) -> Phase:
    """NO_CONTACT with no contact nodes, STICK when all stick, GROSS_SLIP when none does, else PARTIAL_SLIP."""
    if n_contact == 0:
        return Phase.NO_CONTACT
    if n_stick == n_contact:
        return Phase.STICK
    if n_stick == 0:
        return Phase.GROSS_SLIP
    return Phase.PARTIAL_SLIP


def moment_origin(bundle: Bundle, config: FingertipConfig, stage: StageInput) -> FloatArray:
    """The moment origin in the plate frame: ``sensor_height`` above the base plane, on the axis."""
    z = bundle.shape.base_height - stage.depth + config.sensor_height
    return np.array([stage.x, stage.y, z])


def moment_of_point_force(origin: FloatArray, point: FloatArray, force: FloatArray) -> FloatArray:
    """(point - origin) x force."""
    return np.asarray(np.cross(point - origin, force))
