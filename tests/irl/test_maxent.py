"""Maximum (causal) entropy IRL.

Brute force, gradients, recovery, identities (soft planning itself is tested in
tests/planning/test_soft_planning.py).
"""

from __future__ import annotations

import numpy as np
import pytest

import apprenticeship as ap
from apprenticeship.irl.maxent import MaxEntResult, maxent_dual, maxent_irl
from apprenticeship.planning.soft import (
    SoftPlanningResult,
    soft_occupancy_measure,
    soft_policy_iteration,
    soft_value_iteration,
)
from conftest import dense_features, dense_transitions


# ---------------------------------------------------------------------- dense references
def brute_force_forward(mdp: ap.TabularMDP, result: SoftPlanningResult, optimistic: bool):
    """sum_{t<H} gamma^t Pr(s_t) by a dense forward pass (tilted dynamics if optimistic)."""
    P = dense_transitions(mdp)  # (A, S, S)
    d, total = mdp.initial.copy(), np.zeros(mdp.n_states)
    for t in range(result.horizon):
        total += mdp.gamma**t * d
        pi = np.exp(result.q_values[t] - result.values[t][:, None])
        dynamics = P
        if optimistic:
            tilted = P * np.exp(result.values[t + 1])[None, None, :]
            dynamics = tilted / tilted.sum(axis=2, keepdims=True)
        d = np.einsum("s,sa,ast->t", d, pi, dynamics)
    return total


def deterministic_mdp(n_states: int, n_actions: int, n_features: int, seed: int) -> ap.TabularMDP:
    return ap.random_mdp(n_states, n_actions, n_features, branching=1, gamma=0.9, seed=seed)


# ---------------------------------------------------------------------- soft planning
@pytest.mark.parametrize("seed", range(3))
def test_causal_equals_non_causal_under_deterministic_dynamics(seed: int) -> None:
    mdp = deterministic_mdp(12, 3, 4, seed)
    weights = np.random.default_rng(seed).normal(size=4) * 3
    causal = soft_policy_iteration(mdp, weights, causal=True, tol=1e-12)
    optimistic = soft_policy_iteration(mdp, weights, causal=False, tol=1e-12)
    np.testing.assert_allclose(causal.values, optimistic.values, atol=1e-10)
    np.testing.assert_allclose(causal.q_values, optimistic.q_values, atol=1e-10)
    finite_c = soft_value_iteration(mdp, weights, causal=True, horizon=6)
    finite_n = soft_value_iteration(mdp, weights, causal=False, horizon=6)
    np.testing.assert_allclose(finite_c.q_values, finite_n.q_values, atol=1e-12)
    # ... and so are the IRL objectives and gradients.
    mu = np.full(4, 2.0)
    for horizon in (None, 6):
        value_c, grad_c = maxent_dual(mdp, mu, weights, causal=True, horizon=horizon)
        value_n, grad_n = maxent_dual(mdp, mu, weights, causal=False, horizon=horizon)
        assert value_c == pytest.approx(value_n, abs=1e-9)
        np.testing.assert_allclose(grad_c, grad_n, atol=1e-9)


def test_finite_horizon_occupancy_matches_a_dense_forward_pass() -> None:
    mdp = ap.random_mdp(7, 3, 4, seed=5, gamma=0.9)
    weights = np.array([2.0, -1.0, 0.0, 1.0])
    for causal in (True, False):
        result = soft_value_iteration(mdp, weights, causal=causal, horizon=9)
        for optimistic in (False, True):
            np.testing.assert_allclose(
                soft_occupancy_measure(mdp, result, optimistic=optimistic),
                brute_force_forward(mdp, result, optimistic),
                atol=1e-13,
            )
    # The finite-horizon feature expectations enter maxent_dual's gradient.
    result = soft_value_iteration(mdp, weights, horizon=9)
    mu = dense_features(mdp).T @ brute_force_forward(mdp, result, optimistic=False)
    _, gradient = maxent_dual(mdp, np.ones(4), weights, horizon=9)
    np.testing.assert_allclose(gradient, np.ones(4) - mu, atol=1e-12)
    # Infinite horizon: the stationary occupancy equals the engine's occupancy_measure.
    stationary = soft_policy_iteration(mdp, weights)
    np.testing.assert_allclose(
        soft_occupancy_measure(mdp, stationary), ap.occupancy_measure(mdp, stationary.policy)
    )


# ---------------------------------------------------------------------- the IRL objective
@pytest.mark.parametrize("causal", [True, False])
@pytest.mark.parametrize("horizon", [None, 8])
def test_gradient_matches_central_finite_differences(causal: bool, horizon: int | None) -> None:
    mdp = ap.random_mdp(8, 3, 4, branching=3, gamma=0.9, seed=7)
    rng = np.random.default_rng(1)
    theta = rng.normal(size=4)
    mu_expert = rng.random(4) * 3
    kwargs = {"causal": causal, "horizon": horizon, "l2": 0.1, "planning_tol": 1e-14}
    _, gradient = maxent_dual(mdp, mu_expert, theta, **kwargs)
    step = 1e-5
    numeric = np.empty(4)
    for i in range(4):
        shift = np.zeros(4)
        shift[i] = step
        upper, _ = maxent_dual(mdp, mu_expert, theta + shift, **kwargs)
        lower, _ = maxent_dual(mdp, mu_expert, theta - shift, **kwargs)
        numeric[i] = (upper - lower) / (2 * step)
    assert np.abs(numeric - gradient).max() <= 1e-6 * np.abs(gradient).max()


def test_expected_discounted_log_likelihood_equals_the_dual() -> None:
    # For ANY expert policy under stochastic dynamics: E[sum_t gamma^t log pi_theta(a_t|s_t)]
    # = theta . mu_E - E_D[V_theta(s_0)], exactly.
    mdp = ap.random_mdp(9, 3, 4, branching=3, gamma=0.9, seed=3)
    rng = np.random.default_rng(0)
    expert = ap.TabularPolicy(rng.dirichlet(np.ones(3), size=9))
    occupancy = ap.occupancy_measure(mdp, expert)
    mu_expert = ap.feature_expectations(mdp, expert)
    theta = rng.normal(size=4) * 2
    soft = soft_policy_iteration(mdp, theta, tol=1e-13)
    expected_log_likelihood = float(
        np.sum(occupancy[:, None] * expert.probabilities * soft.log_probabilities)
    )
    dual, _ = maxent_dual(mdp, mu_expert, theta)
    assert expected_log_likelihood == pytest.approx(dual, abs=1e-10)


def test_empirical_log_likelihood_identity_under_deterministic_dynamics() -> None:
    # Deterministic dynamics, horizon H: (1/m) sum_i sum_{t<H} gamma^t log pi_t(a_t|s_t)
    # = theta . mu_E^H - (1/m) sum_i V_0(s_0^i) exactly, for every theta.
    mdp = deterministic_mdp(10, 3, 4, seed=1)
    rng = np.random.default_rng(2)
    behaviour = ap.TabularPolicy(rng.dirichlet(np.ones(3), size=10))
    demos = ap.rollout(mdp, behaviour, n_episodes=7, horizon=6, rng=rng)
    result = maxent_irl(mdp, demos, horizon=6, l2=0.5, max_iterations=3)
    starts = demos.observations[demos.offsets[:-1] + np.arange(len(demos))]
    expected = result.weights @ result.expert_feature_expectations - np.mean(
        result.planning.values[0][starts]
    )
    assert result.log_likelihood == pytest.approx(expected, abs=1e-10)


# ---------------------------------------------------------------------- learning
@pytest.mark.parametrize("horizon", [None, 10])
def test_mce_recovers_the_soft_optimal_expert(horizon: int | None) -> None:
    mdp = ap.random_mdp(30, 4, 5, branching=3, gamma=0.9, seed=11)
    true_theta = np.array([2.0, -1.5, 1.0, 0.0, -0.5])
    expert = soft_value_iteration(mdp, true_theta, horizon=horizon, tol=1e-13)
    features = dense_features(mdp)
    mu_expert = features.T @ soft_occupancy_measure(mdp, expert)
    result = maxent_irl(mdp, mu_expert, horizon=horizon)
    assert isinstance(result, MaxEntResult)
    assert result.converged, result.message
    assert np.abs(result.feature_gap).max() <= 1e-6
    assert result.gradient_norm_history[-1] <= 1e-6
    assert result.objective_history.shape == (result.evaluations,)
    # The causal-entropy maximiser is unique: the expert's policy comes back.
    learned = result.policies if horizon else (result.policy,)
    true = expert.policies
    for mine, theirs in zip(learned, true, strict=True):
        np.testing.assert_allclose(mine.probabilities, theirs.probabilities, atol=1e-5)
    np.testing.assert_allclose(result.weights, true_theta, atol=1e-4)
    np.testing.assert_allclose(result.rewards, features @ result.weights)
    # The dual only went up across accepted steps and ended at its maximum.
    assert result.dual_objective >= result.objective_history[0]


def test_mce_imitates_an_optimal_gridworld_expert_from_demonstrations() -> None:
    mdp = ap.gridworld(size=16, macrocell_size=4, gamma=0.9)
    true_weights = ap.sample_sparse_weights(
        mdp.n_features, np.random.default_rng(4), zero_probability=0.7
    )
    optimum = ap.policy_iteration(mdp, true_weights)
    demos = ap.rollout(mdp, optimum.policy, 200, 80, np.random.default_rng(5))
    result = maxent_irl(mdp, demos, l2=1e-3)
    assert result.log_likelihood is not None and result.log_likelihood < 0
    np.testing.assert_allclose(
        result.expert_feature_expectations,
        ap.empirical_feature_expectations(demos, mdp, mdp.gamma),
    )
    best = ap.expected_return(mdp, optimum.policy, true_weights)
    learned = ap.expected_return(mdp, result.policy, true_weights)
    uniform = ap.expected_return(
        mdp, ap.TabularPolicy.uniform(mdp.n_states, mdp.n_actions), true_weights
    )
    assert best - learned <= 0.05 * abs(best)
    assert learned - uniform > 0.5 * (best - uniform)


def test_value_iteration_planner_gives_the_same_answer() -> None:
    mdp = ap.random_mdp(15, 3, 4, seed=8, gamma=0.8)
    expert = soft_policy_iteration(mdp, [1.0, 0.0, -1.0, 0.5])
    mu = ap.feature_expectations(mdp, expert.policy)
    newton = maxent_irl(mdp, mu)
    slow = maxent_irl(mdp, mu, planner="value_iteration")
    np.testing.assert_allclose(newton.weights, slow.weights, atol=1e-5)
    assert newton.seconds > 0 and slow.converged


def test_finite_horizon_demonstrations_are_truncated_to_the_horizon() -> None:
    mdp = ap.random_mdp(8, 2, 3, seed=9, gamma=0.9)
    demos = ap.rollout(
        mdp, ap.TabularPolicy.uniform(8, 2), n_episodes=5, horizon=12, rng=np.random.default_rng(0)
    )
    result = maxent_irl(mdp, demos, horizon=4, l2=1.0)
    _, time_index = demos.observation_trajectory_index()
    observations = demos.observations[time_index < 4]
    weights = mdp.gamma ** time_index[time_index < 4]
    expected = (weights[:, None] * dense_features(mdp)[observations]).sum(axis=0) / 5
    np.testing.assert_allclose(result.expert_feature_expectations, expected)
    assert len(result.policies) == 4
    with pytest.raises(ValueError, match="time-indexed"):
        _ = result.policy


# ---------------------------------------------------------------------- bad input
def test_clear_errors_on_bad_input() -> None:
    mdp = ap.random_mdp(6, 2, 3, seed=0, gamma=0.9)
    mu = np.ones(3)
    with pytest.raises(ValueError, match="horizon"):
        maxent_irl(mdp, mu, horizon=0)
    with pytest.raises(ValueError, match="horizon"):
        maxent_irl(mdp, mu, horizon=2.5)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="length 3"):
        maxent_irl(mdp, np.ones(4))
    with pytest.raises(ValueError, match="NaN"):
        maxent_irl(mdp, [1.0, np.nan, 1.0])
    with pytest.raises(ValueError, match="same horizon"):
        maxent_irl(mdp, np.full(3, 5.0), horizon=3)  # infinite-horizon-sized mu_E, H = 3
    with pytest.raises(ValueError, match="outside"):
        maxent_irl(mdp, [-1.0, 0.0, 0.0])
    with pytest.raises(ValueError, match="l2"):
        maxent_irl(mdp, mu, l2=-1.0)
    with pytest.raises(ValueError, match="planner"):
        maxent_irl(mdp, mu, planner="newton")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="causal"):
        maxent_irl(mdp, mu, causal="yes")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="initial_weights"):
        maxent_irl(mdp, mu, initial_weights=[0.0])
    with pytest.raises(TypeError, match="TabularMDP"):
        maxent_irl("mdp", mu)  # type: ignore[arg-type]
    short = ap.rollout(mdp, ap.TabularPolicy.uniform(6, 2), 3, 4, np.random.default_rng(0))
    with pytest.raises(ValueError, match="at least 5 steps"):
        maxent_irl(mdp, short, horizon=5)
    wrong_actions = ap.Demonstrations.from_trajectories(
        [ap.Trajectory(observations=[0, 1], actions=[5])]
    )
    with pytest.raises(ValueError, match="actions must lie"):
        maxent_irl(mdp, wrong_actions)
    with pytest.raises(ValueError, match="state-action rewards must have shape"):
        soft_value_iteration(mdp, np.zeros((6, 3)))
    with pytest.raises(ValueError, match="horizon"):
        soft_value_iteration(mdp, mu, horizon=-1)
    with pytest.raises(ValueError, match="tol"):
        soft_policy_iteration(mdp, mu, tol=0.0)
    with pytest.raises(ValueError, match="initial_values"):
        soft_value_iteration(mdp, mu, initial_values=np.zeros(5))
    with pytest.raises(ValueError, match="q_values"):
        SoftPlanningResult(
            values=np.zeros(3), q_values=np.zeros((4, 2)), causal=True, horizon=None,
            iterations=1, converged=True, error_bound=0.0, method="value_iteration",
        )  # fmt: skip
    other = ap.random_mdp(5, 2, 3, seed=0)
    with pytest.raises(ValueError, match="plan in this MDP"):
        soft_occupancy_measure(other, soft_value_iteration(mdp, mu, horizon=2))


def test_mce_with_state_action_features_recovers_the_expert_feature_expectations() -> None:
    """Features that indicate (state, action) pairs: MCE matches a soft expert's mu exactly."""
    base = ap.random_mdp(5, 3, 4, gamma=0.9, seed=3)
    rng = np.random.default_rng(0)
    features = rng.uniform(0.0, 1.0, size=(5, 3, 4)) / 2.0
    mdp = ap.TabularMDP(base.transitions, features, base.initial, base.gamma)
    assert mdp.state_action_features
    theta = np.array([1.0, -0.5, 0.3, 0.0])
    from apprenticeship.planning.soft import soft_policy_iteration

    expert = soft_policy_iteration(mdp, ap.FeatureWeights(theta)).policy
    mu_expert = ap.feature_expectations(mdp, expert)
    result = maxent_irl(mdp, mu_expert, causal=True)
    np.testing.assert_allclose(result.feature_expectations, mu_expert, atol=1e-6)
    np.testing.assert_allclose(
        result.feature_expectations, ap.feature_expectations(mdp, result.policy), atol=1e-8
    )
    with pytest.raises(ValueError, match="state features only"):
        maxent_irl(mdp, mu_expert, horizon=5)
