"""Deep maximum causal entropy IRL: its gradient, its fit and its advantage on nonlinear rewards."""

from __future__ import annotations

import numpy as np
import pytest

import apprenticeship as ap
from apprenticeship.irl.deep_maxent import (
    _Network,
    deep_maxent_irl,
    state_visitation,
)
from apprenticeship.planning.soft import soft_occupancy_measure, soft_policy_iteration


def dual(mdp: ap.TabularMDP, rewards: np.ndarray, visitation: np.ndarray) -> float:
    values = soft_policy_iteration(mdp, ap.StateRewards(rewards), tol=1e-12).values
    return float(rewards @ visitation - mdp.initial @ values)


def test_backpropagated_gradient_matches_finite_differences() -> None:
    mdp = ap.random_mdp(7, 3, 4, gamma=0.9, seed=0)
    rng = np.random.default_rng(1)
    visitation = rng.dirichlet(np.ones(7)) / (1 - mdp.gamma)
    inputs = np.asarray(mdp.features)
    network = _Network([4, 5, 1], np.random.default_rng(2))
    rewards, layers = network.forward(inputs)
    plan = soft_policy_iteration(mdp, ap.StateRewards(rewards), tol=1e-12)
    gradients = network.backward(layers, visitation - soft_occupancy_measure(mdp, plan))
    step = 1e-6
    for parameter, gradient in zip([*network.weights, *network.biases], gradients, strict=True):
        for index in np.ndindex(parameter.shape):
            saved = parameter[index]
            parameter[index] = saved + step
            up = dual(mdp, network.forward(inputs)[0], visitation)
            parameter[index] = saved - step
            down = dual(mdp, network.forward(inputs)[0], visitation)
            parameter[index] = saved
            assert gradient[index] == pytest.approx((up - down) / (2 * step), rel=1e-4, abs=1e-7)


def test_state_visitation_is_the_discounted_count() -> None:
    demos = ap.Demonstrations.from_trajectories(
        [ap.Trajectory(observations=np.array([0, 1, 1]), actions=np.array([0, 0]))]
    )
    np.testing.assert_allclose(state_visitation(demos, 3, 0.5), [1.0, 0.5 + 0.25, 0.0])


def test_beats_linear_mce_on_a_nonlinear_reward() -> None:
    """Objectworld's reward is an AND of two indicators: deep MaxEnt fits it, MCE cannot."""
    world = ap.objectworld(12, seed=3)
    truth = ap.StateRewards(world.true_reward)
    expert = ap.policy_iteration(world.mdp, truth).policy
    demos = ap.rollout(world.mdp, expert, 128, 66, np.random.default_rng(0))
    deep = deep_maxent_irl(world.mdp, demos, iterations=150, seed=0)
    assert deep.objective[-1] > deep.objective[0]
    linear = ap.maxent_irl(world.mdp, demos, l2=0.1)
    deep_evd = ap.expected_value_difference_of_reward(
        world.mdp, truth, ap.StateRewards(deep.rewards)
    )
    linear_evd = ap.expected_value_difference_of_reward(
        world.mdp, truth, ap.StateRewards(linear.rewards)
    )
    uniform = ap.expected_value_difference(
        world.mdp, truth, ap.TabularPolicy.uniform(world.mdp.n_states, 5)
    )
    assert deep_evd < 0.8 * linear_evd and deep_evd < 0.1 * uniform


def test_reproducible_and_clear_errors() -> None:
    world = ap.objectworld(6, seed=0)
    expert = ap.policy_iteration(world.mdp, ap.StateRewards(world.true_reward)).policy
    demos = ap.rollout(world.mdp, expert, 8, 20, np.random.default_rng(0))
    first = deep_maxent_irl(world.mdp, demos, iterations=5, seed=4)
    second = deep_maxent_irl(world.mdp, demos, iterations=5, seed=4)
    np.testing.assert_array_equal(first.rewards, second.rewards)
    with pytest.raises(ValueError, match="one per state"):
        deep_maxent_irl(world.mdp, np.ones(3))
    with pytest.raises(ValueError, match="learning_rate"):
        deep_maxent_irl(world.mdp, demos, learning_rate=-1.0)
    with pytest.raises(TypeError, match="TabularMDP"):
        deep_maxent_irl("mdp", demos)  # type: ignore[arg-type]
