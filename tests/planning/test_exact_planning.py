"""Value iteration, (modified) policy iteration: brute force, agreement, ties, warm starts."""

from __future__ import annotations

import numpy as np
import pytest

import apprenticeship as ap
from conftest import brute_force_optimum, brute_force_policy_values


@pytest.mark.parametrize("seed", range(6))
def test_planners_match_brute_force_enumeration(seed: int) -> None:
    mdp = ap.random_mdp(5, 3, 3, branching=2, gamma=0.9, seed=seed)
    rewards = np.random.default_rng(seed).random(5)
    optimum, optimal_policies = brute_force_optimum(mdp, rewards)
    howard = ap.policy_iteration(mdp, ap.StateRewards(rewards))
    assert howard.converged
    np.testing.assert_allclose(howard.values, optimum, atol=1e-10)
    assert tuple(howard.policy.deterministic_actions) in optimal_policies
    tol = 1e-8
    for result in (
        ap.value_iteration(mdp, ap.StateRewards(rewards), tol=tol),
        ap.policy_iteration(mdp, ap.StateRewards(rewards), evaluation_sweeps=5, tol=tol),
    ):
        assert result.converged
        # Values within tol/2 of V*; the greedy policy tol-optimal in every state.
        assert np.abs(result.values - optimum).max() <= tol / 2
        achieved = brute_force_policy_values(mdp, result.policy.probabilities, rewards)
        assert (optimum - achieved).max() <= tol
        assert result.suboptimality_bound <= tol


def test_value_and_policy_iteration_agree_on_the_gridworld() -> None:
    mdp = ap.gridworld(size=32, macrocell_size=8)
    weights = ap.sample_sparse_weights(mdp.n_features, np.random.default_rng(3))
    howard = ap.policy_iteration(mdp, weights)
    tol = 1e-6
    for result in (
        ap.value_iteration(mdp, weights, tol=tol),
        ap.policy_iteration(mdp, weights, evaluation_sweeps=20, tol=tol),
    ):
        assert np.abs(result.values - howard.values).max() <= tol / 2
        achieved = ap.policy_values(mdp, result.policy, weights)
        assert (howard.values - achieved).max() <= tol


def test_q_values_are_consistent_with_values() -> None:
    mdp = ap.random_mdp(30, 4, 5, seed=1)
    weights = np.linspace(0.1, 0.5, 5)
    result = ap.policy_iteration(mdp, weights)
    rewards = mdp.features @ weights
    expected_q = rewards[:, None] + mdp.gamma * (mdp.transitions @ result.values).reshape(30, 4)
    np.testing.assert_allclose(result.q_values, expected_q, atol=1e-12)
    np.testing.assert_allclose(result.q_values.max(axis=1), result.values, atol=1e-9)


def test_symmetric_grid_ties_terminate_deterministically() -> None:
    # A constant reward makes every action tie everywhere; a uniform reward on a symmetric grid
    # is where tie-flipping policy iteration never terminates.
    mdp = ap.gridworld(size=16, macrocell_size=4)
    first = ap.policy_iteration(mdp, np.full(mdp.n_features, 1.0))
    assert first.converged and first.iterations <= 2
    # Lowest action index among ties: all north.
    np.testing.assert_array_equal(first.policy.deterministic_actions, 0)
    center = np.zeros(mdp.n_features)
    center[[5, 6, 9, 10]] = 0.25  # symmetric reward in the middle 4 macrocells
    results = [ap.policy_iteration(mdp, center) for _ in range(2)]
    assert all(result.converged for result in results)
    assert results[0].policy == results[1].policy


def test_ties_keep_the_current_action() -> None:
    mdp = ap.gridworld(size=8, macrocell_size=4)
    start = ap.TabularPolicy.deterministic(np.full(mdp.n_states, 2), 4)
    result = ap.policy_iteration(mdp, np.ones(mdp.n_features), initial_policy=start)
    np.testing.assert_array_equal(result.policy.deterministic_actions, 2)
    assert result.iterations == 1  # the warm-started policy is already optimal


def test_warm_start_needs_fewer_iterations() -> None:
    mdp = ap.gridworld(size=64, macrocell_size=8)
    weights = ap.sample_sparse_weights(mdp.n_features, np.random.default_rng(7))
    cold = ap.policy_iteration(mdp, weights, evaluation_sweeps=20)
    perturbed = weights + 0.01 * np.random.default_rng(8).random(mdp.n_features)
    perturbed /= perturbed.sum()
    fresh = ap.policy_iteration(mdp, perturbed, evaluation_sweeps=20)
    # The recommended warm start: the previous policy, re-evaluated exactly under the new reward.
    warm = ap.policy_iteration(mdp, perturbed, evaluation_sweeps=20, initial_policy=cold.policy)
    assert warm.converged
    assert warm.iterations < fresh.iterations / 2
    # Old values as V_0 help too, if less (value errors only shrink geometrically).
    warm_values = ap.policy_iteration(
        mdp, perturbed, evaluation_sweeps=20, initial_values=cold.values
    )
    assert warm_values.iterations < fresh.iterations
    assert (
        np.abs(warm.values - fresh.values).max()
        <= fresh.suboptimality_bound + warm.suboptimality_bound
    )
    howard_warm = ap.policy_iteration(mdp, perturbed, initial_policy=cold.policy)
    howard_cold = ap.policy_iteration(mdp, perturbed)
    assert howard_warm.iterations < howard_cold.iterations
    np.testing.assert_allclose(howard_warm.values, howard_cold.values, atol=1e-9)


def test_max_iterations_reports_not_converged() -> None:
    mdp = ap.gridworld(size=16, macrocell_size=4)
    weights = ap.sample_sparse_weights(mdp.n_features, np.random.default_rng(0))
    result = ap.value_iteration(mdp, weights, max_iterations=3)
    assert not result.converged and result.iterations == 3
    assert result.suboptimality_bound > 0


def test_callback_sees_every_iteration() -> None:
    mdp = ap.gridworld(size=8, macrocell_size=4)
    seen: list[tuple[int, float]] = []
    result = ap.value_iteration(mdp, [1.0, 0, 0, 0], callback=lambda i, b: seen.append((i, b)))
    assert [i for i, _ in seen] == list(range(1, result.iterations + 1))


def test_planner_input_errors() -> None:
    mdp = ap.gridworld(size=8, macrocell_size=4)
    with pytest.raises(ValueError, match="length 64 or feature weights of length 4"):
        ap.value_iteration(mdp, np.ones(5))
    with pytest.raises(ValueError, match="NaN"):
        ap.value_iteration(mdp, [np.nan, 0, 0, 0])
    with pytest.raises(ValueError, match="tol must be a positive number"):
        ap.value_iteration(mdp, [1.0, 0, 0, 0], tol=-1.0)
    with pytest.raises(ValueError, match="evaluation_sweeps must be an integer >= 1"):
        ap.policy_iteration(mdp, [1.0, 0, 0, 0], evaluation_sweeps=0)
    with pytest.raises(ValueError, match="initial_values must have length 64"):
        ap.value_iteration(mdp, [1.0, 0, 0, 0], initial_values=np.zeros(3))
    with pytest.raises(ValueError, match="policy has shape"):
        ap.policy_iteration(mdp, [1.0, 0, 0, 0], initial_policy=ap.TabularPolicy.uniform(3, 4))


def test_iterative_and_direct_evaluation_agree() -> None:
    mdp = ap.gridworld(size=32, macrocell_size=8)
    policy = ap.TabularPolicy.uniform(mdp.n_states, mdp.n_actions)
    weights = np.linspace(0, 1, 16) / 8
    direct = ap.policy_values(mdp, policy, weights, method="direct")
    iterative = ap.policy_values(mdp, policy, weights, method="iterative", tol=1e-11)
    assert np.abs(direct - iterative).max() <= 1e-11


def _tie_broken(q: np.ndarray, current: np.ndarray | None, tie: float) -> np.ndarray:
    """The documented tie rule, written plainly.

    Per state, keep ``current`` if its Q-value is within ``tie`` of the best, else take the
    lowest-index action within ``tie``.
    """
    best = q.max(axis=1)
    actions = np.empty(q.shape[0], dtype=np.int64)
    for state in range(q.shape[0]):
        within = np.flatnonzero(q[state] >= best[state] - tie)
        keep = current is not None and current[state] in within
        actions[state] = current[state] if keep and current is not None else within[0]
    return actions


def _reference_planner(
    mdp: ap.TabularMDP,
    rewards: np.ndarray,
    tie: float,
    steps: int,
    sweeps: int,
    initial: np.ndarray | None = None,
) -> list[np.ndarray]:
    """The policy value iteration or modified policy iteration returns after each of ``steps``.

    Plain value iteration is ``sweeps=0``. Value iteration's is the tie-broken greedy policy of
    that iteration's Q against ``initial`` (no history); modified policy iteration's greedy step
    at each iteration is tie-broken against the previous one's.
    """
    n_states, n_actions = mdp.n_states, mdp.n_actions
    values = np.zeros(n_states)
    current = initial
    history = []
    for _ in range(steps):
        q = rewards[:, None] + mdp.gamma * (mdp.transitions @ values).reshape(n_states, n_actions)
        actions = _tie_broken(q, initial if sweeps == 0 else current, tie)
        history.append(actions)
        values = q.max(axis=1)
        if sweeps:
            current = actions
            matrix = mdp.transitions_for_actions(actions)
            for _ in range(sweeps):
                values = rewards + mdp.gamma * (matrix @ values)
    return history


@pytest.mark.parametrize("seed", range(3))
@pytest.mark.parametrize("sweeps", [0, 2])
@pytest.mark.parametrize("warm", [False, True])
def test_greedy_steps_follow_the_documented_tie_rule(seed: int, sweeps: int, warm: bool) -> None:
    # Rewards on a coarse grid of values make exact and near ties common; the policy after
    # every iteration (seen through max_iterations) must match the plain implementation.
    mdp = ap.random_mdp(30, 4, 3, branching=2, gamma=0.9, seed=seed)
    rng = np.random.default_rng(seed)
    rewards = rng.integers(0, 3, 30).astype(np.float64)
    initial = rng.integers(0, 4, 30) if warm else None
    tie = 0.05  # wide enough that value iteration's final rule and a per-step one differ here
    reference = _reference_planner(mdp, rewards, tie, 12, sweeps, initial)
    start = None if initial is None else ap.TabularPolicy.deterministic(initial, 4)
    for steps, expected in enumerate(reference, start=1):
        # initial_values=0 keeps the warm start's V_0 at zero, as in the reference.
        options = dict(max_iterations=steps, tol=1e-14, tie_tolerance=tie, initial_policy=start)
        if sweeps:
            result = ap.policy_iteration(
                mdp, ap.StateRewards(rewards), evaluation_sweeps=sweeps,
                initial_values=np.zeros(30), **options,
            )  # fmt: skip
        else:
            result = ap.value_iteration(
                mdp, ap.StateRewards(rewards), initial_values=np.zeros(30), **options
            )
        np.testing.assert_array_equal(result.policy.deterministic_actions, expected)


@pytest.mark.parametrize("seed", range(4))
def test_the_bound_of_every_value_iteration_holds_for_its_greedy_policy(seed: int) -> None:
    # Stopped after k backups (converged or not), the returned greedy policy is within the
    # reported bound of V* in every state, and the values bracket V* as MacQueen says.
    mdp = ap.random_mdp(5, 3, 3, branching=2, gamma=0.9, seed=seed)
    rewards = np.random.default_rng(seed).random(5)
    optimum, _ = brute_force_optimum(mdp, rewards)
    for steps in (1, 2, 5, 20, 200):
        result = ap.value_iteration(mdp, ap.StateRewards(rewards), max_iterations=steps)
        achieved = brute_force_policy_values(mdp, result.policy.probabilities, rewards)
        assert (optimum - achieved).max() <= result.suboptimality_bound + 1e-12
        if result.converged:  # centred values: within half the bound of V*
            assert np.abs(result.values - optimum).max() <= result.suboptimality_bound / 2 + 1e-12
        np.testing.assert_allclose(result.policy.deterministic_actions, result.q_values.argmax(1))
