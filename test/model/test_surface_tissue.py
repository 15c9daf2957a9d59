"""The tissue law f = k_n c / (1 - c/l0)^q in the surface tier: its normal forces, their energy, and the
limit without the membrane, where the surface tier is the bundle tier with the same columns."""

from __future__ import annotations

import numpy as np
import pytest

from fingertip_sim.model.config import FingertipConfig
from fingertip_sim.model.fingertip import Fingertip
from fingertip_sim.model.params import ConfigError
from fingertip_sim.model.state import StageInput
from fingertip_sim.model.tiers import check_support
from fingertip_sim.model.tissue import column_energy, column_force

Q = 3.0
DEPTH = 1.2e-3


def tissue(tier: str, **kw: object) -> Fingertip:
    kw.setdefault("node_spacing", 1.0e-3)
    return Fingertip(FingertipConfig(tier=tier, tissue_exponent=Q, mu_static=0.8, mu_kinetic=0.8, **kw))  # type: ignore[arg-type]


@pytest.mark.parametrize("solver", ["gauss_seidel", "active_set"])
def test_normal_forces_follow_the_tissue_law(solver: str) -> None:
    ft = tissue("surface", surface_solver=solver)
    for k in range(1, 11):
        st = ft.step(StageInput(depth=DEPTH * k / 10), 1e-3)
    b = ft.bundle
    idx = np.flatnonzero(b.gap < DEPTH)
    expected = [column_force(DEPTH - b.gap[i], b.k_normal[i], b.length[i], Q) for i in idx]
    assert st.nodes is not None
    np.testing.assert_allclose(np.sort(st.nodes.normal_force), np.sort(expected), rtol=1e-12)
    assert st.normal_force == pytest.approx(sum(expected), rel=1e-12)
    linear = sum(b.k_normal[i] * (DEPTH - b.gap[i]) for i in idx)
    assert st.normal_force > 1.2 * linear  # the law is in use: at this depth it is well above the linear column
    # at rest (no slide) the stored energy is the columns' alone
    energy = sum(column_energy(DEPTH - b.gap[i], b.k_normal[i], b.length[i], Q) for i in idx)
    assert st.elastic_energy == pytest.approx(energy, rel=1e-9)


def test_without_the_membrane_the_tissue_columns_are_the_bundle_tiers() -> None:
    states = {}
    for tier in ("bundle", "surface"):
        ft = tissue(tier, surface_stiffness=0.0)
        for k in range(1, 11):
            ft.step(StageInput(depth=DEPTH * k / 10), 1e-3)
        for k in range(1, 601):
            st = ft.step(StageInput(depth=DEPTH, x=k * 5e-6, vx=5e-3), 1e-3)
            if k == 150:
                partial = st.stick_ratio
        states[tier] = (st.force.copy(), partial, st.stick_ratio, st.elastic_energy)
    (fa, pa, sa, ea), (fb, pb, sb, eb) = states["bundle"], states["surface"]
    assert 0.0 < pa < 1.0 and pb == pytest.approx(pa, abs=1e-12)  # the same partial slip, node for node
    np.testing.assert_allclose(fb, fa, rtol=1e-8, atol=1e-12)
    assert sb == pytest.approx(sa, abs=1e-12)
    assert eb == pytest.approx(ea, rel=1e-8)


def slide_record(ft: Fingertip) -> np.ndarray:
    """Press, then slide while the press deepens: rows of force (3) and stick ratio."""
    for k in range(1, 11):
        ft.step(StageInput(depth=DEPTH * k / 10), 1e-3)
    out = []
    for k in range(1, 301):
        st = ft.step(StageInput(depth=DEPTH * (1.0 + 2e-4 * k), x=k * 5e-6, vx=5e-3), 1e-3)
        out.append((*st.force, st.stick_ratio))
    return np.array(out)


def test_the_densifying_shear_column_is_the_bundle_tiers() -> None:
    """tissue_shear = densifying: k_t (1 - c/l0)^-q per node, rebuilt with the depth; membrane off, the bundle
    tier's run (whose k_t densifies the same way), also where the press deepens during the slide."""
    a, b = (slide_record(tissue(tier, surface_stiffness=0.0, tissue_shear="densifying"))
            for tier in ("bundle", "surface"))
    assert np.any((a[:, 3] > 0.0) & (a[:, 3] < 1.0))
    np.testing.assert_allclose(b[:, 3], a[:, 3], rtol=0.0, atol=1e-12)  # stick ratios, node for node
    np.testing.assert_allclose(b[:, :3], a[:, :3], rtol=1e-8, atol=1e-12)
    linear = slide_record(tissue("surface", surface_stiffness=0.0, tissue_shear="linear"))
    first = int(np.argmax(a[:, 3] < 1.0))
    assert linear[first, 3] == 1.0  # the linear column is softer in shear: it still sticks there


def test_the_reference_solver_refuses_the_densifying_column() -> None:
    check_support(FingertipConfig(tier="surface", tissue_exponent=Q, tissue_shear="densifying"))
    with pytest.raises(ConfigError, match=r"surface_solver = 'active_set' does not implement tissue_shear"):
        tissue("surface", tissue_shear="densifying", surface_solver="active_set")
