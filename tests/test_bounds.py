"""Abbeel & Ng's bounds: the closed forms behind Theorems 1 and 2 and the truncation horizon."""

from __future__ import annotations

import math

import numpy as np
import pytest

import apprenticeship as ap
from apprenticeship.bounds import achieved_accuracy, bounds, iteration_bound, sample_bound


def hoeffding_failure_probability(k: int, gamma: float, eps: float, m: int) -> float:
    """Union over k features of Hoeffding's two-sided tail: k * 2 exp(-2 m t^2).

    For (1 - gamma) mu_i in [0, 1] at deviation t = eps (1 - gamma) / (2 sqrt(k)).
    """
    return 2 * k * math.exp(-m * (eps * (1 - gamma)) ** 2 / (2 * k))


@pytest.mark.parametrize(
    ("k", "gamma", "eps", "delta"),
    [(64, 0.99, 1.0, 0.05), (4, 0.9, 0.5, 0.1), (1, 0.5, 0.25, 0.01), (16, 0.0, 2.0, 0.5)],
)
def test_sample_bound_is_the_smallest_m_the_union_bound_accepts(
    k: int, gamma: float, eps: float, delta: float
) -> None:
    m = sample_bound(k, gamma, eps, delta)
    assert hoeffding_failure_probability(k, gamma, eps, m) <= delta * (1 + 1e-12)
    assert hoeffding_failure_probability(k, gamma, eps, m - 1) > delta
    # Solved the other way round: m trajectories guarantee an eps at most the one asked for,
    # and m - 1 would not.
    assert achieved_accuracy(k, gamma, m, delta) <= eps * (1 + 1e-12)
    if m > 1:
        assert achieved_accuracy(k, gamma, m - 1, delta) > eps


def test_achieved_accuracy_shrinks_as_one_over_root_m() -> None:
    first = achieved_accuracy(8, 0.9, 100, 0.05)
    assert achieved_accuracy(8, 0.9, 400, 0.05) == pytest.approx(first / 2, rel=1e-12)
    # The closed form at a hand-checkable point: k = 1, delta = 2/e, gamma = 0, m = 2.
    assert achieved_accuracy(1, 0.0, 2, 2 / math.e) == pytest.approx(1.0, rel=1e-12)


def test_iteration_bound_closed_forms() -> None:
    # k / ((1 - gamma)^2 eps^2) * log(k / ((1 - gamma) eps)), the logarithm floored at 1.
    assert iteration_bound(2, 0.5, 1.0) == pytest.approx(8 * math.log(4), rel=1e-12)
    assert iteration_bound(1, 0.0, 1.0) == pytest.approx(1.0)  # log(1) = 0 is floored at 1
    assert iteration_bound(64, 0.99, 1.0) == pytest.approx(640000 * math.log(6400), rel=1e-12)
    # Halving eps multiplies the leading factor by 4 and adds log 2 inside the logarithm.
    ratio = iteration_bound(64, 0.9, 0.5) / iteration_bound(64, 0.9, 1.0)
    assert ratio == pytest.approx(4 * math.log(1280) / math.log(640), rel=1e-12)


@pytest.mark.parametrize(("gamma", "eps"), [(0.99, 0.01), (0.9, 0.1), (0.5, 0.3), (0.95, 2.0)])
def test_truncation_horizon_is_the_smallest_sufficient_horizon(gamma: float, eps: float) -> None:
    horizon = ap.truncation_horizon(gamma, eps)
    assert gamma**horizon / (1 - gamma) <= eps
    if horizon > 0:
        assert gamma ** (horizon - 1) / (1 - gamma) > eps
    # The tail it leaves is what truncation_error_bound reports, at most gamma * eps.
    if horizon > 0:
        tail = ap.truncation_error_bound(gamma, horizon)
        assert tail == pytest.approx(sum(gamma**t for t in range(horizon + 1, 20000)), rel=1e-9)
        assert tail <= gamma * eps * (1 + 1e-12)


def test_the_papers_setting() -> None:
    result = bounds(64, 0.99, 0.01)
    assert result.horizon == 917  # gamma = 0.99, eps = 0.01, as in the paper's discussion
    assert result.trajectories == sample_bound(64, 0.99, 0.01, 0.05)
    assert result.iterations == iteration_bound(64, 0.99, 0.01)
    assert (result.n_features, result.gamma, result.eps, result.delta) == (64, 0.99, 0.01, 0.05)


def test_bound_input_errors() -> None:
    for delta in (0.0, 1.0, -0.5):
        with pytest.raises(ValueError, match="delta must lie in"):
            sample_bound(4, 0.9, 0.1, delta)
        with pytest.raises(ValueError, match="delta must lie in"):
            achieved_accuracy(4, 0.9, 10, delta)
    with pytest.raises(ValueError, match="eps"):
        iteration_bound(4, 0.9, 0.0)
    with pytest.raises(ValueError, match="gamma"):
        sample_bound(4, 1.0, 0.1, 0.05)
    with pytest.raises(ValueError, match="n_features"):
        iteration_bound(0, 0.9, 0.1)
    assert np.isfinite(iteration_bound(1000, 0.999, 1e-3))
