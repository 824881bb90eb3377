"""Every iterative learner's callback.

It sees each iterate, and returning True stops the learner there with exactly the iterates of the
first k steps of an unstopped run.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

import apprenticeship as ap
from apprenticeship.irl.deep_maxent import deep_maxent_irl
from apprenticeship.irl.maxent import MaxEntIterate, maxent_dual, maxent_irl
from apprenticeship.planning.soft import soft_policy_iteration


def soft_expert() -> tuple[ap.TabularMDP, np.ndarray]:
    mdp = ap.random_mdp(20, 3, 4, seed=0)
    expert = soft_policy_iteration(mdp, [2.0, -1.0, 0.5, 0.0]).policy
    return mdp, ap.feature_expectations(mdp, expert)


def stop_at(k: int, seen: list[Any]) -> Any:
    def callback(iterate: Any) -> bool:
        seen.append(iterate)
        return len(seen) == k

    return callback


def test_maxent_callback_sees_every_iterate_and_changes_nothing() -> None:
    mdp, mu_expert = soft_expert()
    plain = maxent_irl(mdp, mu_expert)
    seen: list[MaxEntIterate] = []
    watched = maxent_irl(mdp, mu_expert, callback=seen.append)
    assert plain.converged and watched.converged
    np.testing.assert_array_equal(watched.weights, plain.weights)
    np.testing.assert_array_equal(watched.objective_history, plain.objective_history)
    assert [it.iteration for it in seen] == list(range(1, plain.iterations + 1))
    np.testing.assert_array_equal(seen[-1].weights, plain.weights)
    evaluations = [it.evaluations for it in seen]
    assert evaluations == sorted(evaluations) and evaluations[-1] <= plain.evaluations
    for iterate in seen[:3]:  # each iterate reports the dual and gradient at its theta
        value, gradient = maxent_dual(mdp, mu_expert, iterate.weights)
        assert iterate.objective == pytest.approx(value, rel=1e-10, abs=1e-10)
        np.testing.assert_allclose(iterate.gradient, gradient, atol=1e-9)
        assert iterate.policy.probabilities.shape == (20, 3)


@pytest.mark.parametrize("k", [1, 2, 4])
def test_maxent_stopped_after_k_iterations_is_the_first_k(k: int) -> None:
    mdp, mu_expert = soft_expert()
    everything: list[MaxEntIterate] = []
    plain = maxent_irl(mdp, mu_expert, callback=everything.append)
    assert plain.iterations > 4
    seen: list[MaxEntIterate] = []
    stopped = maxent_irl(mdp, mu_expert, callback=stop_at(k, seen))
    assert stopped.iterations == k and not stopped.converged
    assert stopped.message == f"stopped by the callback at iteration {k}"
    for mine, theirs in zip(seen, everything[:k], strict=True):
        np.testing.assert_array_equal(mine.weights, theirs.weights)
    np.testing.assert_array_equal(stopped.weights, everything[k - 1].weights)
    n = stopped.evaluations
    np.testing.assert_array_equal(stopped.objective_history, plain.objective_history[:n])
    # Anything but True goes on.
    counted = maxent_irl(mdp, mu_expert, callback=lambda iterate: 1)
    np.testing.assert_array_equal(counted.weights, plain.weights)


def objectworld_demonstrations() -> tuple[ap.TabularMDP, ap.Demonstrations]:
    world = ap.objectworld(8, seed=0)
    expert = ap.policy_iteration(world.mdp, ap.StateRewards(world.true_reward)).policy
    return world.mdp, ap.rollout(world.mdp, expert, 16, 30, np.random.default_rng(0))


def test_deep_maxent_stopped_after_k_steps_is_the_run_of_k_steps() -> None:
    mdp, demos = objectworld_demonstrations()
    seen: list[Any] = []
    stopped = deep_maxent_irl(mdp, demos, iterations=50, seed=0, callback=stop_at(4, seen))
    short = deep_maxent_irl(mdp, demos, iterations=4, seed=0)
    assert stopped.iterations == 4 and len(seen) == 4
    np.testing.assert_array_equal(stopped.rewards, short.rewards)
    assert stopped.objective == short.objective and stopped.gradient_norms == short.gradient_norms
    # The callback sees each step: its objective, and the rewards it started from.
    assert [step.iteration for step in seen] == [1, 2, 3, 4]
    assert [step.objective for step in seen] == short.objective
    two = deep_maxent_irl(mdp, demos, iterations=2, seed=0)
    np.testing.assert_array_equal(seen[2].rewards, two.rewards)
    np.testing.assert_array_equal(seen[2].planning.policy.probabilities, two.policy.probabilities)


def test_column_generation_stopped_after_k_columns_is_the_run_of_k() -> None:
    mdp = ap.gridworld(size=8, macrocell_size=2, gamma=0.9)
    weights = ap.sample_sparse_weights(mdp.n_features, np.random.default_rng(1))
    mu_expert = ap.feature_expectations(mdp, ap.policy_iteration(mdp, weights).policy)
    full = ap.lpal(mdp, mu_expert, method="column_generation", gap_tol=1e-9)
    assert full.solver_iterations > 3
    seen: list[Any] = []
    stopped = ap.lpal(
        mdp, mu_expert, method="column_generation", gap_tol=1e-9, callback=stop_at(3, seen)
    )
    capped = ap.lpal(mdp, mu_expert, method="column_generation", gap_tol=1e-9, max_columns=3)
    assert stopped.status == 1 and "stopped by the callback" in stopped.message
    np.testing.assert_array_equal(stopped.occupancy, capped.occupancy)
    assert stopped.margin == capped.margin and stopped.upper_bound == capped.upper_bound
    # Each step: the certified bounds close in; the last is the result's.
    assert [step.iteration for step in seen] == [1, 2, 3]
    assert [step.n_columns for step in seen] == [1, 2, 3]
    assert all(step.margin <= step.upper_bound for step in seen)
    assert seen[-1].upper_bound == stopped.upper_bound
    with pytest.raises(ValueError, match="column_generation"):
        ap.lpal(mdp, mu_expert, method="highs-ds", callback=seen.append)
