"""The tissue law: the densification column, its tangent stiffness, and the bulk compliance in series."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from fingertip_sim.model.tissue import (
    _local_depth,
    bulk_yield,
    column_energy,
    column_force,
    column_forces,
    column_stiffness,
    local_depth,
    total_force,
)

K, L = 200.0, 3.0e-3


def test_linear_when_exponent_is_zero() -> None:
    assert column_force(1e-3, K, L, 0.0) == pytest.approx(K * 1e-3, rel=1e-15)
    assert column_stiffness(1e-3, K, L, 0.0) == pytest.approx(K, rel=1e-14)
    assert column_force(-1e-3, K, L, 2.0) == 0.0
    assert column_stiffness(-1e-3, K, L, 2.0) == 0.0


@pytest.mark.parametrize("q", [0.5, 1.0, 3.0, 6.0])
@pytest.mark.parametrize("c", [0.2e-3, 1.5e-3, 2.7e-3])
def test_stiffness_is_the_derivative(q: float, c: float) -> None:
    h = 1e-9
    fd = (column_force(c + h, K, L, q) - column_force(c - h, K, L, q)) / (2 * h)
    assert column_stiffness(c, K, L, q) == pytest.approx(fd, rel=1e-6)
    assert column_force(c, K, L, q) == pytest.approx(K * c / (1 - c / L) ** q, rel=1e-14)


def test_stiffens_without_bound_and_refuses_full_compression() -> None:
    forces = [column_force(c, K, L, 2.0) for c in np.linspace(0.1, 0.999, 20) * L]
    assert all(b > a for a, b in itertools.pairwise(forces))
    assert column_force(0.999 * L, K, L, 2.0) > 1e5 * column_force(0.001 * L, K, L, 2.0)
    with pytest.raises(ValueError, match="fully compressed"):
        column_force(L, K, L, 2.0)


def test_vector_forms_agree() -> None:
    rng = np.random.default_rng(1)
    gap = rng.uniform(0, 1e-3, 50)
    kn = rng.uniform(10, 100, 50)
    ln = rng.uniform(2e-3, 4e-3, 50)
    f = np.empty(50)
    k = np.empty(50)
    total = column_forces(1.2e-3, gap, kn, ln, 2.5, f, k)
    expected = [column_force(1.2e-3 - g, a, b, 2.5) for g, a, b in zip(gap, kn, ln, strict=True)]
    np.testing.assert_allclose(f, expected, rtol=1e-14)
    assert total == pytest.approx(sum(expected), rel=1e-13)
    assert total_force(1.2e-3, gap, kn, ln, 2.5) == pytest.approx(total, rel=1e-13)


def test_stiffening_raises_the_force_depth_exponent_of_a_paraboloid() -> None:
    # Winkler paraboloid: linear columns give F ~ d^2 exactly; stiffening columns a larger exponent
    h = 0.1e-3
    g = np.arange(-80, 81) * h
    x, y = np.meshgrid(g, g)
    gap = ((x**2 + y**2) / (2 * 0.01)).ravel()
    kn = np.full(gap.shape, 1e5 * h * h / 4e-3)
    ln = np.full(gap.shape, 4e-3)

    def exponent(q: float) -> float:
        d = np.array([0.4e-3, 0.8e-3])
        f = [total_force(float(di), gap, kn, ln, q) for di in d]
        return math.log(f[1] / f[0]) / math.log(2.0)

    assert exponent(0.0) == pytest.approx(2.0, abs=0.02)
    assert exponent(2.0) > exponent(0.0) + 0.1


def test_local_depth_solves_the_series_spring() -> None:
    gap = np.linspace(0.0, 2e-3, 400)
    kn = np.full(400, 50.0)
    ln = np.full(400, 4e-3)
    assert local_depth(1e-3, gap, kn, ln, 2.0, math.inf, 1.0) == 1e-3
    previous = 0.0
    for delta in (0.5e-3, 1e-3, 2e-3, 3e-3):
        d = local_depth(delta, gap, kn, ln, 2.0, 3.0, 1.3)
        f = total_force(d, gap, kn, ln, 2.0)
        assert d + bulk_yield(f, 3.0, 1.3) == pytest.approx(delta, abs=1e-11)
        assert previous < d < delta
        previous = d


@pytest.mark.parametrize("guess", [-1.0, 0.0, 0.3e-3, 0.9e-3, 5e-3])
def test_local_depth_is_the_same_from_any_start(guess: float) -> None:
    """The bundle tier warm-starts the solve from the previous step's depth: the root must not depend on it."""
    gap = np.linspace(0.0, 2e-3, 400)
    kn = np.full(400, 50.0)
    ln = np.full(400, 4e-3)
    d_max = float(np.min(gap + ln)) * (1.0 - 1e-9)
    ref = local_depth(2e-3, gap, kn, ln, 2.0, 3.0, 1.3)
    assert _local_depth(2e-3, d_max, gap, kn, ln, 2.0, 3.0, 1.3, 1e-12, guess) == pytest.approx(ref, abs=2e-12)


@pytest.mark.parametrize("offset", [1e-12, -1e-10, 3e-9, -1e-8, 2e-7, -5e-7])
@pytest.mark.parametrize("kn", [50.0, 0.05])
def test_local_depth_from_a_guess_near_the_root_is_the_root(offset: float, kn: float) -> None:
    """Near the root the solve takes its Newton step without evaluating again once the step's residual is
    bounded (Taylor remainder + the kinks of columns on their threshold): the answer must still solve the
    equation. Stiff dense columns (k_n = 50 N/m every 5 um) put a kink within every such step."""
    gap = np.linspace(0.0, 2e-3, 400)
    kn_a = np.full(400, kn)
    ln = np.full(400, 4e-3)
    d_max = float(np.min(gap + ln)) * (1.0 - 1e-9)
    k_b = 3.0 if kn > 1.0 else 3e-3
    ref = local_depth(2e-3, gap, kn_a, ln, 2.0, k_b, 1.3)
    d = _local_depth(2e-3, d_max, gap, kn_a, ln, 2.0, k_b, 1.3, 1e-12, ref + offset)
    assert d + bulk_yield(total_force(d, gap, kn_a, ln, 2.0), k_b, 1.3) == pytest.approx(2e-3, abs=1e-12)
    assert d == pytest.approx(ref, abs=2e-12)


def test_bulk_and_local_depth_refuse_bad_values() -> None:
    assert bulk_yield(0.0, 1.0, 1.0) == 0.0
    assert bulk_yield(2.0, 2.0, 1.0) == pytest.approx(1e-3)
    with pytest.raises(ValueError, match="force"):
        bulk_yield(float("nan"), 1.0, 1.0)
    gap = np.zeros(3)
    with pytest.raises(ValueError, match="delta"):
        local_depth(float("inf"), gap, np.ones(3), np.ones(3), 1.0, 1.0, 1.0)
    with pytest.raises(ValueError, match="k_bulk"):
        local_depth(1e-3, gap, np.ones(3), np.ones(3), 1.0, -1.0, 1.0)
    with pytest.raises(ValueError, match="fully compresses"):
        local_depth(2.0, gap, np.ones(3), np.ones(3), 1.0, math.inf, 1.0)


@pytest.mark.parametrize("q", [0.0, 0.5, 1.0, 2.0, 3.5, 6.7])
def test_energy_is_the_integral_of_force(q: float) -> None:
    from scipy import integrate

    c = 2.4e-3
    expected, _ = integrate.quad(lambda s: column_force(s, K, L, q), 0.0, c, epsabs=0.0, epsrel=1e-12)
    assert column_energy(c, K, L, q) == pytest.approx(expected, rel=1e-9)
    assert column_energy(-1e-3, K, L, q) == 0.0
