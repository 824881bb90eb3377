"""TabularPolicy and MixturePolicy: construction, validation and sampling."""

from __future__ import annotations

import numpy as np
import pytest

import apprenticeship as ap


def test_deterministic_and_uniform_constructors() -> None:
    policy = ap.TabularPolicy.deterministic([2, 0, 1], n_actions=3)
    np.testing.assert_array_equal(policy.probabilities, np.eye(3)[[2, 0, 1]])
    np.testing.assert_array_equal(policy.deterministic_actions, [2, 0, 1])
    uniform = ap.TabularPolicy.uniform(4, 5)
    np.testing.assert_allclose(uniform.probabilities, 0.2)
    assert uniform.deterministic_actions is None
    with pytest.raises(ValueError, match="read-only"):
        policy.probabilities[0, 0] = 1.0


@pytest.mark.parametrize(
    ("table", "message"),
    [
        (np.array([[0.5, 0.4]]), "do not sum to 1"),
        (np.array([[1.5, -0.5]]), "negative"),
        (np.array([[np.nan, 1.0]]), "NaN"),
        (np.ones(3) / 3, r"shape \(S, A\)"),
    ],
)
def test_policy_validation(table: np.ndarray, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        ap.TabularPolicy(table)


def test_deterministic_validation() -> None:
    with pytest.raises(ValueError, match=r"actions must lie in \[0, 2\)"):
        ap.TabularPolicy.deterministic([0, 2], n_actions=2)
    with pytest.raises(ValueError, match="integer"):
        ap.TabularPolicy.deterministic([0.5, 1.0], n_actions=2)


def test_action_sampling_frequencies() -> None:
    probabilities = np.array([[0.1, 0.6, 0.3], [0.0, 0.0, 1.0]])
    policy = ap.TabularPolicy(probabilities)
    draws = policy.sample_actions(np.zeros(60_000, dtype=int), np.random.default_rng(0))
    frequencies = np.bincount(draws, minlength=3) / draws.size
    standard_error = np.sqrt(probabilities[0] * (1 - probabilities[0]) / draws.size)
    assert (np.abs(frequencies - probabilities[0]) <= 4 * standard_error + 1e-12).all()
    assert (policy.sample_actions(np.ones(100, dtype=int), np.random.default_rng(1)) == 2).all()


def test_mixture_validation_and_component_draws() -> None:
    a = ap.TabularPolicy.uniform(3, 2)
    b = ap.TabularPolicy.deterministic([0, 1, 0], 2)
    mixture = ap.MixturePolicy([a, b], [0.3, 0.7])
    draws = mixture.sample_components(50_000, np.random.default_rng(0))
    assert abs(draws.mean() - 0.7) < 4 * np.sqrt(0.21 / 50_000)
    assert ap.MixturePolicy([a, b], [1.0 + 1e-17, -1e-17]).weights[1] == 0.0
    with pytest.raises(ValueError, match="must sum to 1"):
        ap.MixturePolicy([a, b], [0.5, 0.6])
    with pytest.raises(ValueError, match="negative"):
        ap.MixturePolicy([a, b], [1.5, -0.5])
    with pytest.raises(ValueError, match="length 2"):
        ap.MixturePolicy([a, b], [1.0])
    with pytest.raises(ValueError, match="at least one"):
        ap.MixturePolicy([], [])
    with pytest.raises(ValueError, match="share the MDP"):
        ap.MixturePolicy([a, ap.TabularPolicy.uniform(4, 2)], [0.5, 0.5])
