"""The IRL scores (EVD, misprediction rate) against closed forms and brute force on tiny MDPs."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

import apprenticeship as ap
from apprenticeship.metrics import (
    expected_value_difference,
    expected_value_difference_of_reward,
    misprediction_rate,
)
from conftest import brute_force_optimum, brute_force_policy_values, dense_transitions


def tiny_mdp(seed: int) -> ap.TabularMDP:
    return ap.random_mdp(4, 3, 2, branching=2, gamma=0.8, seed=seed)


def hand_built_mdp() -> ap.TabularMDP:
    """Two states; action 0 stays, action 1 switches. Reward 1 in state 0 only."""
    stay = np.eye(2)
    switch = np.eye(2)[::-1]
    return ap.TabularMDP(
        np.stack([stay, switch]), features=np.eye(2), initial=[0.5, 0.5], gamma=0.9
    )


def test_misprediction_on_a_constructed_case() -> None:
    mdp = hand_built_mdp()
    reward = np.array([1.0, 0.0])
    optimal = ap.TabularPolicy.deterministic([0, 1], n_actions=2)
    wrong = ap.TabularPolicy.deterministic([1, 0], n_actions=2)
    assert misprediction_rate(mdp, reward, optimal) == 0.0
    assert misprediction_rate(mdp, reward, wrong) == 1.0
    assert misprediction_rate(mdp, reward, ap.TabularPolicy.uniform(2, 2)) == 0.5
    assert misprediction_rate(mdp, reward, ap.MixturePolicy([optimal, wrong], [0.25, 0.75])) == (
        pytest.approx(0.75)
    )
    # V* = (10, 9); the wrong policy leaves state 0 for good: V = (1, 0). EVD = (9 + 9) / 2.
    assert expected_value_difference(mdp, reward, wrong) == pytest.approx(9.0)
    # A constant reward makes every action optimal.
    assert misprediction_rate(mdp, np.ones(2), wrong) == 0.0


@pytest.mark.parametrize("seed", range(3))
def test_every_brute_force_optimal_policy_scores_zero(seed: int) -> None:
    mdp = tiny_mdp(seed)
    reward = np.random.default_rng(seed).normal(size=4)
    _, optimal = brute_force_optimum(mdp, reward)
    for actions in optimal:
        policy = ap.TabularPolicy.deterministic(list(actions), n_actions=3)
        assert expected_value_difference(mdp, reward, policy) == 0.0
        assert expected_value_difference(mdp, reward, policy, initial=mdp.initial) == 0.0
        assert misprediction_rate(mdp, reward, policy) == 0.0


@pytest.mark.parametrize("seed", range(3))
def test_evd_and_misprediction_match_brute_force_for_every_deterministic_policy(
    seed: int,
) -> None:
    mdp = tiny_mdp(seed)
    reward = np.random.default_rng(seed).normal(size=4)
    best, _ = brute_force_optimum(mdp, reward)
    # Q* from the brute-force V*: the optimal actions of each state.
    q_values = reward[:, None] + mdp.gamma * np.einsum("ast,t->sa", dense_transitions(mdp), best)
    optimal_actions = q_values >= q_values.max(axis=1, keepdims=True) - 1e-9
    for actions in itertools.product(range(3), repeat=4):
        probabilities = np.eye(3)[list(actions)]
        policy = ap.TabularPolicy(probabilities)
        values = brute_force_policy_values(mdp, probabilities, reward)
        uniform_start = float(np.mean(best - values))
        evd = expected_value_difference(mdp, reward, policy)
        assert evd == pytest.approx(uniform_start, abs=1e-9)
        assert evd >= 0.0
        at_d = expected_value_difference(mdp, reward, policy, initial=mdp.initial)
        assert at_d == pytest.approx(float(mdp.initial @ (best - values)), abs=1e-9)
        wrong = 1.0 - optimal_actions[np.arange(4), list(actions)]
        assert misprediction_rate(mdp, reward, policy) == pytest.approx(wrong.mean())


def test_the_expert_is_never_mispredicted_and_its_reward_scores_zero() -> None:
    mdp = ap.gridworld(size=8, macrocell_size=4, gamma=0.9)
    weights = np.array([0.6, 0.0, 0.4, 0.0])
    reward = mdp.state_rewards(ap.FeatureWeights(weights))
    expert = ap.policy_iteration(mdp, ap.StateRewards(reward)).policy
    assert misprediction_rate(mdp, reward, expert) == 0.0
    assert misprediction_rate(mdp, ap.FeatureWeights(weights), expert) == 0.0
    # Positive scaling and shifting a reward leaves its optimal policies unchanged.
    assert expected_value_difference_of_reward(mdp, reward, 3.0 * reward + 1.0) == 0.0
    assert expected_value_difference_of_reward(mdp, reward, ap.FeatureWeights(weights)) == 0.0
    uniform = ap.TabularPolicy.uniform(mdp.n_states, mdp.n_actions)
    assert misprediction_rate(mdp, reward, uniform) > 0.0


def test_metric_input_errors() -> None:
    mdp = ap.gridworld(size=8, macrocell_size=4)
    policy = ap.TabularPolicy.uniform(mdp.n_states, mdp.n_actions)
    with pytest.raises(ValueError, match="FeatureWeights"):
        expected_value_difference(mdp, np.ones(4), policy)  # k = 4 weights, not S rewards
    with pytest.raises(TypeError, match="TabularPolicy"):
        misprediction_rate(mdp, np.ones(64), np.ones((64, 4)))  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="build the policy for this MDP"):
        expected_value_difference(mdp, np.ones(64), ap.TabularPolicy.uniform(3, 4))
    with pytest.raises(ValueError, match="true_reward"):
        expected_value_difference(mdp, np.full(64, np.nan), policy)
