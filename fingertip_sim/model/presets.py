"""Named speed-accuracy presets (`fast`, `balanced`, `accurate`): a tier, a node spacing and a time step.

They are chosen from the Pareto front that `fingertip-sim bench` measures (bench/RESULTS.md marks the
configuration each one uses); change them only together with a new bench run.
"""

from __future__ import annotations

import dataclasses


@dataclasses.dataclass(frozen=True)
class Preset:
    tier: str
    node_spacing: float  # [m]
    dt: float  # physics step [s]
    why: str


# From bench/RESULTS.md (hemisphere scene, reference surface h = 0.15 mm, dt = 0.1 ms), all on its Pareto front.
PRESETS: dict[str, Preset] = {
    "fast": Preset(
        "bundle", 0.5e-3, 1e-3, "per-node stick/slip at ~400x real time; independent cantilevers, no surface coupling"
    ),
    "balanced": Preset(
        "surface", 0.5e-3, 1e-3, "the full model at ~40x real time, friction curve within 0.7 % of the reference"
    ),
    "accurate": Preset(
        "surface", 0.25e-3, 1e-3, "the default mesh: friction curve within 0.07 % of the reference, ~10x real time"
    ),
}


def preset_parameters(name: str) -> dict[str, object]:
    """The node parameters a preset sets (``config/presets/NAME.yaml`` holds the same)."""
    if name not in PRESETS:
        raise KeyError(f"preset {name!r} is not one of {', '.join(PRESETS)}")
    p = PRESETS[name]
    return {"model.tier": p.tier, "model.node_spacing": p.node_spacing, "rate": round(1.0 / p.dt)}
