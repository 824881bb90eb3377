"""State-action features phi(s, a) and state-action rewards R(s, a) in the tabular engine."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
import scipy.sparse as sp

import apprenticeship as ap
from conftest import dense_transitions


def random_policy(mdp: ap.TabularMDP, rng: np.random.Generator) -> ap.TabularPolicy:
    return ap.TabularPolicy(rng.dirichlet(np.ones(mdp.n_actions), size=mdp.n_states))


def with_features(mdp: ap.TabularMDP, features: object) -> ap.TabularMDP:
    return ap.TabularMDP(mdp.transitions, features, mdp.initial, mdp.gamma)


def repeated_state_features(mdp: ap.TabularMDP) -> np.ndarray:
    """phi(s, a) = phi(s) as an (S * A, k) matrix in state-major row order."""
    return np.repeat(np.asarray(mdp.features), mdp.n_actions, axis=0)


def random_state_action_mdp(
    n_states: int, n_actions: int, n_features: int, seed: int, gamma: float = 0.9
) -> ap.TabularMDP:
    base = ap.random_mdp(n_states, n_actions, 1, branching=2, gamma=gamma, seed=seed)
    raw = np.random.default_rng(seed).random((n_states, n_actions, n_features))
    return with_features(base, ap.normalize_features(raw))


def dense_policy_values(
    mdp: ap.TabularMDP, probabilities: np.ndarray, table: np.ndarray
) -> np.ndarray:
    """V^pi = (I - gamma P_pi)^-1 R_pi by a dense solve, for an (S, A) reward table."""
    P_pi = np.einsum("sa,ast->st", probabilities, dense_transitions(mdp))
    R_pi = (probabilities * table).sum(axis=1)
    return np.linalg.solve(np.eye(mdp.n_states) - mdp.gamma * P_pi, R_pi)


def dense_state_action_mu(mdp: ap.TabularMDP, probabilities: np.ndarray) -> np.ndarray:
    """Return mu = sum_{s,a} d(s) pi(a|s) phi(s, a) with d from a dense solve."""
    P_pi = np.einsum("sa,ast->st", probabilities, dense_transitions(mdp))
    occupancy = np.linalg.solve(np.eye(mdp.n_states) - mdp.gamma * P_pi.T, mdp.initial)
    phi = np.asarray(mdp.features).reshape(mdp.n_states, mdp.n_actions, -1)
    return np.einsum("s,sa,sak->k", occupancy, probabilities, phi)


# ---------------------------------------------------------------------- construction
def test_layouts_dense_three_d_and_sparse_give_the_same_model() -> None:
    base = ap.random_mdp(5, 3, 1, seed=0)
    raw = np.random.default_rng(0).random((5, 3, 4)) / 2
    flat = raw.reshape(15, 4)
    models = [with_features(base, f) for f in (raw, flat, sp.csr_matrix(flat))]
    for mdp in models:
        assert mdp.state_action_features and (mdp.n_features, mdp.features.shape) == (4, (15, 4))
        # Row s * A + a is phi(s, a), like the rows of the stacked transitions.
        np.testing.assert_array_equal(mdp.features_of([2, 4], actions=[1, 0]), raw[[2, 4], [1, 0]])
        assert "state_action_features=True" in repr(mdp)
    state_only = ap.random_mdp(5, 3, 4, seed=0)
    assert not state_only.state_action_features
    assert "state_action_features" not in repr(state_only)
    # With one action, S * A == S rows are read as state features (the two coincide).
    single = ap.TabularMDP(np.ones((1, 3, 3)) / 3, np.eye(3), np.ones(3) / 3, 0.9)
    assert not single.state_action_features


def test_normalize_features_keeps_the_three_d_shape() -> None:
    raw = np.random.default_rng(1).normal(size=(4, 2, 3)) * 5
    normalised = ap.normalize_features(raw)
    assert normalised.shape == (4, 2, 3)
    np.testing.assert_allclose(normalised.reshape(8, 3), ap.normalize_features(raw.reshape(8, 3)))


@pytest.mark.parametrize(
    ("features", "message"),
    [
        (np.ones((5, 2)) / 2, "features have 5 rows"),
        (np.ones((3, 3, 2)) / 2, r"shape \(S, A, k\) = \(2, 2, k\)"),
        (np.full((4, 2), 1.5), r"\[0, 1\].*normalize_features"),
        (np.full((2, 2, 2), -0.5), r"\[0, 1\].*normalize_features"),
        (np.where(np.eye(4, 2) == 1, np.nan, 0.0), "features contains NaN"),
        (np.array([[0, 1], [1, 0], [1, 1], [0, 1]], float), r"phi\(s, a\).*state 1, action 0"),
        (sp.csr_matrix(np.full((4, 2), 2.0)), "normalize_features"),
        (np.ones((2, 2, 2, 1)) / 2, r"shape \(S, k\).*\(S, A, k\)"),
    ],
)
def test_validation_errors_name_the_problem(features: object, message: str) -> None:
    P = np.full((2, 2, 2), 0.5)
    with pytest.raises(ValueError, match=message):
        ap.TabularMDP(P, features, [0.5, 0.5], 0.9)


def test_feature_lookup_and_occupancy_errors() -> None:
    mdp = random_state_action_mdp(3, 2, 4, seed=0)
    with pytest.raises(ValueError, match="pass actions="):
        mdp.features_of([0, 1])
    with pytest.raises(ValueError, match=r"actions must lie in \[0, 2\)"):
        mdp.features_of([0, 1], actions=[0, 2])
    with pytest.raises(ValueError, match=r"states must lie in \[0, 3\)"):
        mdp.features_of([3], actions=[0])
    with pytest.raises(ValueError, match="same shape"):
        mdp.features_of([0, 1], actions=[0])
    with pytest.raises(ValueError, match="state-action occupancy"):
        mdp.expected_features(np.ones(3))
    with pytest.raises(ValueError, match=r"shape \(3,\) \(states\) or \(3, 2\)"):
        mdp.expected_features(np.ones(4))
    # With state features, actions are checked but phi(s, a) = phi(s).
    state_mdp = ap.random_mdp(3, 2, 4, seed=0)
    np.testing.assert_array_equal(
        state_mdp.features_of([2, 0], [1, 1]), state_mdp.features_of([2, 0])
    )
    np.testing.assert_allclose(
        state_mdp.expected_features(np.ones((3, 2))), state_mdp.expected_features(np.full(3, 2.0))
    )


# ---------------------------------------------------------------------- rewards
def test_reward_forms_resolve_to_one_table() -> None:
    mdp = random_state_action_mdp(4, 3, 5, seed=2)
    weights = np.array([0.3, -0.2, 0.5, 0.1, 0.0])
    expected = (np.asarray(mdp.features) @ weights).reshape(4, 3)
    np.testing.assert_allclose(mdp.reward_table(weights), expected)
    np.testing.assert_allclose(mdp.reward_table(ap.FeatureWeights(weights)), expected)
    np.testing.assert_array_equal(mdp.reward_table(expected), expected)
    np.testing.assert_array_equal(mdp.reward_table(expected.ravel()), expected)
    np.testing.assert_array_equal(
        mdp.reward_table(ap.StateActionRewards(expected.ravel())), expected
    )
    state = np.arange(4.0)
    np.testing.assert_array_equal(mdp.reward_table(state), np.repeat(state[:, None], 3, axis=1))
    np.testing.assert_array_equal(mdp.reward_table(ap.StateRewards(state)), mdp.reward_table(state))
    with pytest.raises(ValueError, match=r"mdp.reward_table\(reward\)"):
        mdp.state_rewards(weights)
    np.testing.assert_array_equal(mdp.state_rewards(state), state)
    policy = ap.TabularPolicy.deterministic([2, 0, 1, 1], 3)
    np.testing.assert_array_equal(
        mdp.policy_rewards(policy, expected), expected[range(4), [2, 0, 1, 1]]
    )
    np.testing.assert_array_equal(mdp.policy_rewards(policy, state), state)


def test_reward_errors_and_ambiguity() -> None:
    mdp = random_state_action_mdp(3, 2, 6, seed=0)  # S * A == k == 6
    with pytest.raises(ValueError, match=r"ap.StateActionRewards\(r\) or ap.FeatureWeights\(w\)"):
        mdp.reward_table(np.ones(6))
    with pytest.raises(ValueError, match=r"shape \(3, 2\) \(S, A\)"):
        mdp.reward_table(np.ones((3, 3)))
    with pytest.raises(ValueError, match=r"shape \(3, 2\) \(S, A\)"):
        mdp.reward_table(ap.StateActionRewards(np.ones(5)))
    with pytest.raises(ValueError, match="state-action rewards contains NaN"):
        mdp.reward_table(np.array([[0.0, np.nan], [0.0, 0.0], [0.0, 0.0]]))
    with pytest.raises(ValueError, match="got length 4; state-action rewards R"):
        mdp.reward_table(np.ones(4))
    with pytest.raises(
        ValueError, match=r"2-D state-action rewards \(3, 2\); got shape \(3, 2, 1\)"
    ):
        mdp.reward_table(np.ones((3, 2, 1)))
    # Identity state-action features: weights and flat state-action rewards coincide.
    identity = with_features(mdp, np.eye(6))
    np.testing.assert_array_equal(
        identity.reward_table(np.arange(6.0)), np.arange(6.0).reshape(3, 2)
    )
    # S == k with state-action features: state rewards or weights?
    square = random_state_action_mdp(3, 2, 3, seed=0)
    with pytest.raises(ValueError, match=r"ap.StateRewards\(r\) or ap.FeatureWeights\(w\)"):
        square.reward_table(np.ones(3))


def test_mixture_and_warm_start_accept_rewards_when_states_equal_features() -> None:
    # S == k: a resolved state reward must not be re-read as weights (this raised before).
    mdp = ap.random_mdp(4, 2, 4, seed=0)
    policy = ap.TabularPolicy.uniform(4, 2)
    weights = ap.FeatureWeights(np.full(4, 0.5))
    mixture = ap.MixturePolicy([policy, policy], [0.5, 0.5])
    np.testing.assert_allclose(
        ap.policy_values(mdp, mixture, weights), ap.policy_values(mdp, policy, weights)
    )
    warm = ap.value_iteration(mdp, weights, initial_policy=policy)
    np.testing.assert_allclose(warm.values, ap.value_iteration(mdp, weights).values, atol=1e-4)


# ---------------------------------------------------------------------- phi(s, a) = phi(s)
@pytest.mark.parametrize("layout", ["flat", "three_d", "sparse"])
def test_action_independent_features_equal_state_features(layout: str) -> None:
    rng = np.random.default_rng(3)
    state_mdp = ap.random_mdp(30, 3, 5, branching=3, gamma=0.9, seed=3)
    flat = repeated_state_features(state_mdp)
    features = {
        "flat": flat,
        "three_d": flat.reshape(30, 3, 5),
        "sparse": sp.csr_matrix(flat),
    }[layout]
    sa_mdp = with_features(state_mdp, features)
    assert sa_mdp.state_action_features
    weights = rng.normal(size=5)
    np.testing.assert_allclose(sa_mdp.reward_table(weights), state_mdp.reward_table(weights))
    for plan in (
        lambda m: ap.value_iteration(m, weights),
        lambda m: ap.policy_iteration(m, weights),
        lambda m: ap.policy_iteration(m, weights, evaluation_sweeps=5),
    ):
        ours, reference = plan(sa_mdp), plan(state_mdp)
        assert ours.policy == reference.policy
        np.testing.assert_allclose(ours.values, reference.values, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(ours.q_values, reference.q_values, rtol=1e-12, atol=1e-12)
    stochastic = random_policy(state_mdp, rng)
    mixture = ap.MixturePolicy([stochastic, ours.policy], [0.3, 0.7])
    for policy in (stochastic, ours.policy, mixture):
        np.testing.assert_allclose(
            ap.feature_expectations(sa_mdp, policy),
            ap.feature_expectations(state_mdp, policy),
            rtol=1e-12,
            atol=1e-12,
        )
        np.testing.assert_allclose(
            ap.policy_values(sa_mdp, policy, weights),
            ap.policy_values(state_mdp, policy, weights),
            rtol=1e-12,
            atol=1e-12,
        )
        assert ap.expected_return(sa_mdp, policy, weights) == pytest.approx(
            ap.expected_return(state_mdp, policy, weights), rel=1e-12
        )
    # The inner loop, its warm start and evaluate() are unchanged.
    inner_sa, inner_state = ap.TabularInnerLoop(sa_mdp), ap.TabularInnerLoop(state_mdp)
    for w in (weights, weights + 0.01):
        sa_response = inner_sa.best_response(w, rng)
        state_response = inner_state.best_response(w, rng)
        assert sa_response.policy == state_response.policy
        np.testing.assert_allclose(
            sa_response.feature_expectations, state_response.feature_expectations, rtol=1e-12
        )
    np.testing.assert_allclose(
        inner_sa.evaluate(stochastic, rng).feature_expectations,
        inner_state.evaluate(stochastic, rng).feature_expectations,
        rtol=1e-12,
    )


def test_action_independent_features_give_the_same_empirical_mu_over_pairs() -> None:
    """With phi(s, a) = phi(s), the pairs (s_t, a_t), t < T, count every observation but o_T."""
    state_mdp = ap.random_mdp(20, 3, 4, gamma=0.9, seed=5)
    sa_mdp = with_features(state_mdp, repeated_state_features(state_mdp))
    policy = random_policy(state_mdp, np.random.default_rng(5))
    demos = ap.rollout(state_mdp, policy, 7, 12, np.random.default_rng(6))
    sa_sums = ap.discounted_feature_sums(demos, sa_mdp, sa_mdp.gamma)
    without_last = ap.Demonstrations.from_trajectories(
        [ap.Trajectory(t.observations[:-1], t.actions[:-1]) for t in demos]
    )
    np.testing.assert_allclose(
        sa_sums, ap.discounted_feature_sums(without_last, state_mdp, state_mdp.gamma), rtol=1e-13
    )
    last = state_mdp.features_of(demos.observations.reshape(7, 13)[:, -1])
    np.testing.assert_allclose(
        sa_sums + state_mdp.gamma**12 * last,
        ap.discounted_feature_sums(demos, state_mdp, state_mdp.gamma),
        rtol=1e-13,
    )
    np.testing.assert_allclose(
        ap.empirical_feature_expectations(demos, sa_mdp, sa_mdp.gamma), sa_sums.mean(axis=0)
    )
    # A dense (S, A, k) array works without the model.
    np.testing.assert_allclose(
        ap.empirical_feature_expectations(
            demos, np.asarray(sa_mdp.features).reshape(20, 3, 4), sa_mdp.gamma
        ),
        sa_sums.mean(axis=0),
    )


# ---------------------------------------------------------------------- brute force
@pytest.mark.parametrize("seed", range(4))
def test_planners_attain_the_best_deterministic_policy(seed: int) -> None:
    mdp = random_state_action_mdp(4, 3, 3, seed=seed)
    rng = np.random.default_rng(seed)
    for reward in (rng.normal(size=3), rng.normal(size=(4, 3))):
        table = mdp.reward_table(reward)
        values = [
            dense_policy_values(mdp, np.eye(3)[list(actions)], table)
            for actions in itertools.product(range(3), repeat=4)
        ]
        best = np.max(values, axis=0)
        # An optimal policy dominates every other one in every state.
        assert any(np.allclose(v, best, atol=1e-12) for v in values)
        howard = ap.policy_iteration(mdp, reward)
        np.testing.assert_allclose(howard.values, best, atol=1e-10)
        # Q(s, a) = R(s, a) + gamma sum_s2 P(s2 | s, a) V(s2).
        backup = table + mdp.gamma * (mdp.transitions @ howard.values).reshape(4, 3)
        np.testing.assert_allclose(howard.q_values, backup, atol=1e-12)
        np.testing.assert_allclose(
            dense_policy_values(mdp, howard.policy.probabilities, table), best, atol=1e-10
        )
        for fast in (
            ap.value_iteration(mdp, reward),
            ap.policy_iteration(mdp, reward, evaluation_sweeps=3),
        ):
            assert fast.converged
            assert np.abs(fast.values - best).max() <= fast.suboptimality_bound / 2 + 1e-12
            achieved = dense_policy_values(mdp, fast.policy.probabilities, table)
            assert (best - achieved).max() <= fast.suboptimality_bound + 1e-12


@pytest.mark.parametrize("seed", range(4))
def test_exact_mu_occupancy_and_return_match_dense_solves(seed: int) -> None:
    mdp = random_state_action_mdp(6, 3, 4, seed=seed, gamma=0.95)
    rng = np.random.default_rng(seed)
    stochastic = random_policy(mdp, rng)
    deterministic = ap.TabularPolicy.deterministic(rng.integers(0, 3, 6), 3)
    weights, table = rng.normal(size=4), rng.normal(size=(6, 3))
    for policy in (stochastic, deterministic):
        expected_mu = dense_state_action_mu(mdp, policy.probabilities)
        for method in ("direct", "iterative"):
            np.testing.assert_allclose(
                ap.feature_expectations(mdp, policy, method=method), expected_mu, atol=1e-10
            )
        values = ap.policy_values(mdp, policy, table)
        np.testing.assert_allclose(
            values, dense_policy_values(mdp, policy.probabilities, table), atol=1e-10
        )
        # J = D . V = sum x R, and w . mu for R = Phi w.
        assert ap.expected_return(mdp, policy, table) == pytest.approx(mdp.initial @ values)
        assert ap.expected_return(mdp, policy, weights) == pytest.approx(weights @ expected_mu)
        # x solves the dual-LP flow constraints: sum_a x(s') = D(s') + gamma P^T x.
        x = ap.state_action_occupancy(mdp, policy)
        inflow = mdp.initial + mdp.gamma * (mdp.transitions.T @ x.ravel())
        np.testing.assert_allclose(x.sum(axis=1), inflow, atol=1e-12)
        np.testing.assert_allclose(x.sum(axis=1), ap.occupancy_measure(mdp, policy), atol=1e-12)
    mixture = ap.MixturePolicy([stochastic, deterministic], [0.25, 0.75])
    np.testing.assert_allclose(
        ap.feature_expectations(mdp, mixture),
        0.25 * dense_state_action_mu(mdp, stochastic.probabilities)
        + 0.75 * dense_state_action_mu(mdp, deterministic.probabilities),
        atol=1e-10,
    )
    np.testing.assert_allclose(
        ap.state_action_occupancy(mdp, mixture),
        0.25 * ap.state_action_occupancy(mdp, stochastic)
        + 0.75 * ap.state_action_occupancy(mdp, deterministic),
        atol=1e-12,
    )


# ---------------------------------------------------------------------- sampled estimates
def test_empirical_and_monte_carlo_mu_use_the_demonstrated_pairs() -> None:
    mdp = random_state_action_mdp(3, 2, 3, seed=7)
    demos = ap.Demonstrations.from_trajectories(
        [
            ap.Trajectory([0, 1, 2], [1, 0]),
            ap.Trajectory([2], np.zeros(0, dtype=np.int64)),  # no pairs: contributes 0
        ]
    )
    phi = np.asarray(mdp.features).reshape(3, 2, 3)
    first = phi[0, 1] + mdp.gamma * phi[1, 0]
    np.testing.assert_allclose(
        ap.discounted_feature_sums(demos, mdp, mdp.gamma), [first, np.zeros(3)]
    )
    np.testing.assert_allclose(ap.empirical_feature_expectations(demos, mdp, mdp.gamma), first / 2)
    policy = ap.TabularPolicy.uniform(3, 2)
    estimate = ap.monte_carlo_feature_expectations(mdp, policy, 4000, 60, np.random.default_rng(8))
    assert estimate.truncation_bound == pytest.approx(mdp.gamma**60 / (1 - mdp.gamma))
    exact = ap.feature_expectations(mdp, policy)
    error = np.abs(estimate.mean - exact)
    assert (error <= 5 * estimate.standard_error + estimate.truncation_bound).all()


def test_empirical_mu_errors_for_unusable_actions() -> None:
    mdp = random_state_action_mdp(3, 2, 3, seed=0)
    floats = ap.Demonstrations.from_trajectories([ap.Trajectory([0, 1], [0.5])])
    with pytest.raises(ValueError, match="integer indices"):
        ap.empirical_feature_expectations(floats, mdp, 0.9)
    out_of_range = ap.Demonstrations.from_trajectories([ap.Trajectory([0, 1], [2])])
    with pytest.raises(ValueError, match=r"actions must be action indices in \[0, 2\)"):
        ap.discounted_feature_sums(out_of_range, mdp, 0.9)
    bad_state = ap.Demonstrations.from_trajectories([ap.Trajectory([0, 3], [1])])
    with pytest.raises(ValueError, match=r"state indices in \[0, 3\)"):
        ap.empirical_feature_expectations(bad_state, mdp, 0.9)


# ---------------------------------------------------------------------- apprenticeship learning
def test_projection_matches_an_expert_on_action_indicator_features() -> None:
    """phi(s, a) = e_{cell(s) A + a}: the expert's mu says which action it takes where."""
    grid = ap.gridworld(size=8, macrocell_size=4, gamma=0.9)
    cells = ap.macrocell_of_states(8, 4)
    A = grid.n_actions
    rows = np.arange(grid.n_states * A)
    columns = np.repeat(cells, A) * A + np.tile(np.arange(A), grid.n_states)
    features = sp.csr_matrix((np.ones(rows.size), (rows, columns)), shape=(rows.size, 4 * A))
    mdp = with_features(grid, features)
    assert mdp.state_action_features and mdp.n_features == 16
    true_weights = np.random.default_rng(9).normal(size=16)
    expert = ap.policy_iteration(mdp, true_weights).policy
    mu_expert = ap.feature_expectations(mdp, expert)
    eps = 0.05
    result = ap.projection(mu_expert, ap.TabularInnerLoop(mdp), eps=eps, max_iterations=100)
    assert result.converged
    mixture = result.mixture_policy()
    assert np.linalg.norm(ap.feature_expectations(mdp, mixture) - mu_expert) <= eps + 1e-9
    expert_value = ap.expected_return(mdp, expert, true_weights)
    assert ap.expected_return(mdp, mixture, true_weights) == pytest.approx(
        expert_value, abs=eps * np.linalg.norm(true_weights) + 1e-9
    )
    # The expert's demonstrations estimate the same mu from its (state, action) pairs.
    # T + 1 steps give T + 1 pairs, so the missing tail is at most gamma^(T+1) / (1 - gamma).
    horizon = ap.truncation_horizon(mdp.gamma, 0.01) + 1
    demos = ap.rollout(mdp, expert, 300, horizon, np.random.default_rng(10))
    mu_demos = ap.empirical_feature_expectations(demos, mdp, mdp.gamma)
    sums = ap.discounted_feature_sums(demos, mdp, mdp.gamma)
    standard_error = sums.std(axis=0, ddof=1) / np.sqrt(300)
    tail = ap.truncation_error_bound(mdp.gamma, horizon - 1)
    assert tail <= 0.01
    assert (np.abs(mu_demos - mu_expert) <= 5 * standard_error + tail).all()
