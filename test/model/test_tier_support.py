"""Tiers refuse what they do not implement (fingerpad, tissue law and its shear column, adhesive friction, shear area),
naming who does."""

from __future__ import annotations

import pytest

from fingertip_sim.model.config import FingertipConfig
from fingertip_sim.model.fingertip import Fingertip
from fingertip_sim.model.params import ConfigError
from fingertip_sim.model.tiers import check_support


@pytest.mark.parametrize("tier", ["lumped", "seed"])
def test_fingerpad_only_on_the_bundle_and_surface_tiers(tier: str) -> None:
    config = FingertipConfig(shape="fingerpad", tier=tier, node_spacing=1.0e-3)
    with pytest.raises(ConfigError, match=rf"tier = '{tier}' does not implement shape = 'fingerpad'.*'bundle' or "
                                          r"'surface'"):
        Fingertip(config)


@pytest.mark.parametrize("tier", ["bundle", "surface"])
def test_bundle_and_surface_run_the_fingerpad(tier: str) -> None:
    check_support(FingertipConfig(shape="fingerpad", tier=tier))
    Fingertip(FingertipConfig(shape="fingerpad", tier=tier, node_spacing=1.0e-3))


@pytest.mark.parametrize(
    ("change", "match"),
    [
        ({"tier": "seed", "tissue_exponent": 2.0}, r"tier = 'seed' does not implement the tissue law"),
        ({"tier": "seed", "shear_area_reduction": 0.1}, r"tier = 'seed' does not implement shear_area"),
        ({"tier": "lumped", "friction_law": "adhesive"}, r"tier = 'lumped' does not implement friction_law"),
        ({"tier": "bundle", "bulk_stiffness": 2.0}, r"bulk_stiffness = 2.0.*shape = 'hemisphere'"),
    ],
)
def test_unsupported_features_are_refused(change: dict[str, object], match: str) -> None:
    with pytest.raises(ConfigError, match=match):
        check_support(FingertipConfig(**change))  # type: ignore[arg-type]


@pytest.mark.parametrize("tier", ["bundle", "surface", "seed"])
def test_adhesive_friction_is_accepted_where_implemented(tier: str) -> None:
    check_support(FingertipConfig(tier=tier, friction_law="adhesive"))
