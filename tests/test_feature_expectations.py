"""Exact, Monte Carlo and empirical feature expectations, returns and truncation."""

from __future__ import annotations

import numpy as np
import pytest

import apprenticeship as ap
from conftest import brute_force_feature_expectations, brute_force_policy_values


def random_policy(mdp: ap.TabularMDP, rng: np.random.Generator) -> ap.TabularPolicy:
    return ap.TabularPolicy(rng.dirichlet(np.ones(mdp.n_actions), size=mdp.n_states))


@pytest.mark.parametrize("seed", range(5))
def test_exact_mu_matches_dense_inverse(seed: int) -> None:
    rng = np.random.default_rng(seed)
    mdp = ap.random_mdp(40, 3, 6, branching=4, gamma=0.95, seed=seed)
    for policy in (
        random_policy(mdp, rng),
        ap.TabularPolicy.deterministic(rng.integers(0, 3, 40), 3),
    ):
        expected = brute_force_feature_expectations(mdp, policy.probabilities)
        for method in ("direct", "iterative"):
            mu = ap.feature_expectations(mdp, policy, method=method)
            assert np.abs(mu - expected).max() <= 1e-10


def test_occupancy_sums_to_effective_horizon() -> None:
    mdp = ap.gridworld(size=32, macrocell_size=8)
    policy = ap.TabularPolicy.uniform(mdp.n_states, mdp.n_actions)
    occupancy = ap.occupancy_measure(mdp, policy)
    assert occupancy.min() >= 0
    assert occupancy.sum() == pytest.approx(1 / (1 - mdp.gamma), rel=1e-12)
    # Indicator features partition the states: mu sums to the same.
    assert ap.feature_expectations(mdp, policy).sum() == pytest.approx(100.0, rel=1e-12)


def test_return_equals_w_dot_mu_equals_d_dot_v(rng: np.random.Generator) -> None:
    mdp = ap.random_mdp(60, 4, 5, seed=4)
    policy = random_policy(mdp, rng)
    weights = rng.random(5)
    mu = ap.feature_expectations(mdp, policy)
    values = ap.policy_values(mdp, policy, weights)
    brute = brute_force_policy_values(mdp, policy.probabilities, mdp.features @ weights)
    np.testing.assert_allclose(values, brute, atol=1e-10)
    assert ap.expected_return(mdp, policy, weights) == pytest.approx(weights @ mu, abs=1e-10)
    assert weights @ mu == pytest.approx(mdp.initial @ values, abs=1e-10)


def test_mixture_mu_is_the_weighted_sum(rng: np.random.Generator) -> None:
    mdp = ap.random_mdp(30, 3, 4, seed=5)
    components = [random_policy(mdp, rng) for _ in range(3)]
    weights = np.array([0.2, 0.5, 0.3])
    mixture = ap.MixturePolicy(components, weights)
    expected = sum(
        w * ap.feature_expectations(mdp, p) for w, p in zip(weights, components, strict=True)
    )
    np.testing.assert_allclose(ap.feature_expectations(mdp, mixture), expected, atol=1e-12)
    reward = rng.random(4)
    assert ap.expected_return(mdp, mixture, reward) == pytest.approx(
        float(reward @ expected), abs=1e-10
    )


@pytest.mark.parametrize("seed", range(3))
def test_monte_carlo_agrees_within_four_standard_errors(seed: int) -> None:
    rng = np.random.default_rng(seed)
    mdp = ap.random_mdp(25, 3, 4, gamma=0.8, seed=seed)
    policy = random_policy(mdp, rng)
    exact = ap.feature_expectations(mdp, policy)
    horizon = ap.truncation_horizon(mdp.gamma, 1e-6)
    estimate = ap.monte_carlo_feature_expectations(mdp, policy, 4000, horizon, rng)
    assert estimate.truncation_bound <= 1e-6
    assert (estimate.standard_error > 0).all()
    assert (
        np.abs(estimate.mean - exact) <= 4 * estimate.standard_error + estimate.truncation_bound
    ).all()


def test_monte_carlo_of_a_mixture_draws_one_component_per_episode() -> None:
    mdp = ap.gridworld(size=8, macrocell_size=4, slip=0.0, gamma=0.9)
    north = ap.TabularPolicy.deterministic(np.zeros(64, dtype=np.int64), 4)
    south = ap.TabularPolicy.deterministic(np.full(64, 2), 4)
    mixture = ap.MixturePolicy([north, south], [0.5, 0.5])
    demos = ap.rollout(mdp, mixture, 200, 20, np.random.default_rng(0))
    components = np.asarray(demos.metadata["components"])
    for trajectory, component in zip(demos, components, strict=True):
        assert (trajectory.actions == (0 if component == 0 else 2)).all()
    estimate = ap.monte_carlo_feature_expectations(
        mdp, mixture, 4000, 200, np.random.default_rng(1)
    )
    exact = ap.feature_expectations(mdp, mixture)
    assert (np.abs(estimate.mean - exact) <= 4 * estimate.standard_error + 1e-6).all()


def test_empirical_mu_by_hand() -> None:
    phi = np.array([[1.0, 0.0], [0.0, 1.0], [0.6, 0.8]])
    demos = ap.Demonstrations.from_trajectories(
        [
            ap.Trajectory(observations=[0, 1, 2], actions=[0, 1]),
            ap.Trajectory(observations=[2], actions=np.zeros(0, dtype=int), terminated=True),
        ]
    )
    gamma = 0.5
    first = phi[0] + gamma * phi[1] + gamma**2 * phi[2]
    second = phi[2]
    np.testing.assert_allclose(
        ap.empirical_feature_expectations(demos, phi, gamma), (first + second) / 2, atol=1e-15
    )
    # A feature map over raw observations gives the same numbers.
    mapped = ap.empirical_feature_expectations(demos, lambda obs: phi[obs], gamma)
    np.testing.assert_allclose(mapped, (first + second) / 2, atol=1e-15)


def test_empirical_mu_of_long_rollouts_converges_to_exact() -> None:
    mdp = ap.random_mdp(20, 2, 3, gamma=0.9, seed=9)
    policy = ap.TabularPolicy.uniform(20, 2)
    horizon = ap.truncation_horizon(mdp.gamma, 1e-4)
    demos = ap.rollout(mdp, policy, 5000, horizon, np.random.default_rng(2))
    sums = ap.discounted_feature_sums(demos, mdp.features, mdp.gamma)
    empirical = ap.empirical_feature_expectations(demos, mdp, mdp.gamma)
    np.testing.assert_allclose(empirical, sums.mean(axis=0))
    standard_error = sums.std(axis=0, ddof=1) / np.sqrt(5000)
    exact = ap.feature_expectations(mdp, policy)
    assert (np.abs(empirical - exact) <= 4 * standard_error + 1e-4).all()


def test_truncation_horizon_matches_the_paper_and_bounds_the_tail() -> None:
    assert ap.truncation_horizon(0.99, 0.01) == 917
    for gamma in (0.5, 0.9, 0.99, 0.999):
        for eps in (1e-1, 1e-3, 1e-6):
            horizon = ap.truncation_horizon(gamma, eps)
            assert gamma**horizon / (1 - gamma) <= eps
            assert horizon == 0 or gamma ** (horizon - 1) / (1 - gamma) > eps
            assert ap.truncation_error_bound(gamma, horizon) <= gamma * eps
    # The bound is the exact tail of a constant feature.
    mdp = ap.TabularMDP(np.ones((1, 1, 1)), np.ones((1, 1)), [1.0], 0.9)
    demos = ap.rollout(mdp, ap.TabularPolicy.uniform(1, 1), 1, 10, np.random.default_rng(0))
    truncated = ap.empirical_feature_expectations(demos, mdp, 0.9)[0]
    assert 10.0 - truncated == pytest.approx(ap.truncation_error_bound(0.9, 10), rel=1e-12)


def test_feature_expectation_input_errors() -> None:
    mdp = ap.gridworld(size=8, macrocell_size=4)
    demos = ap.Demonstrations.from_trajectories([ap.Trajectory(observations=[0, 99], actions=[0])])
    with pytest.raises(ValueError, match=r"state indices in \[0, 64\)"):
        ap.empirical_feature_expectations(demos, mdp, 0.99)
    with pytest.raises(ValueError, match=r"gamma must lie in \[0, 1\)"):
        ap.empirical_feature_expectations(demos, mdp, 1.0)
    with pytest.raises(ValueError, match="policy has shape"):
        ap.feature_expectations(mdp, ap.TabularPolicy.uniform(3, 4))
    with pytest.raises(ValueError, match="eps must be a positive number"):
        ap.truncation_horizon(0.9, 0.0)
    with pytest.raises(ValueError, match=r"shape \(n, k\)"):
        ap.empirical_feature_expectations(demos, lambda obs: np.ones(3), 0.9)
