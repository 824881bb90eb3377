"""Behavioural-cloning baselines: counts by hand, and their behaviour on the gridworld."""

from __future__ import annotations

import numpy as np
import pytest

import apprenticeship as ap


def small_demos() -> ap.Demonstrations:
    return ap.Demonstrations.from_trajectories(
        [
            ap.Trajectory(observations=[0, 1, 0, 2], actions=[1, 0, 1]),
            ap.Trajectory(observations=[1, 1], actions=[2]),
        ]
    )


def test_counts_by_hand() -> None:
    demos = small_demos()
    # Pairs: (0,1), (1,0), (0,1), (1,2); state 2 appears only as a final observation.
    mimic = ap.mimic_the_expert(demos, 4, 3)
    np.testing.assert_array_equal(mimic.probabilities[0], [0, 1, 0])
    np.testing.assert_array_equal(mimic.probabilities[1], [1, 0, 0])  # tie 0 vs 2: lowest index
    np.testing.assert_allclose(mimic.probabilities[2], 1 / 3)
    np.testing.assert_allclose(mimic.probabilities[3], 1 / 3)
    groups = np.array([0, 0, 1, 1])
    stochastic = ap.parameterized_stochastic(demos, 4, 3, groups)
    np.testing.assert_allclose(stochastic.probabilities[0], [0.25, 0.5, 0.25])
    np.testing.assert_allclose(stochastic.probabilities[1], [0.25, 0.5, 0.25])
    np.testing.assert_allclose(stochastic.probabilities[3], 1 / 3)
    majority = ap.parameterized_majority(demos, 4, 3, groups)
    np.testing.assert_array_equal(majority.probabilities[:2], [[0, 1, 0], [0, 1, 0]])


def test_errors() -> None:
    with pytest.raises(ValueError, match="outside"):
        ap.mimic_the_expert(small_demos(), 4, 2)
    with pytest.raises(ValueError, match="groups must give"):
        ap.parameterized_stochastic(small_demos(), 4, 3, [0, 1])
    with pytest.raises(ValueError, match="rule must be"):
        ap.behavioral_cloning(small_demos(), 4, 3, rule="vote")  # type: ignore[arg-type]


def test_baselines_on_the_gridworld() -> None:
    """Mimicking copies a deterministic expert wherever it has seen it, so it matches with data.

    With enough data it matches the expert; per-macrocell rules cannot represent it and stay
    below.
    """
    mdp = ap.gridworld(size=32, macrocell_size=8)
    rng = np.random.default_rng(0)
    weights = ap.sample_sparse_weights(mdp.n_features, rng)
    expert = ap.policy_iteration(mdp, weights, evaluation_sweeps=20).policy
    expert_value = ap.expected_return(mdp, expert, weights)
    demos = ap.rollout(mdp, expert, 2000, 200, rng)
    mimic = ap.mimic_the_expert(demos, mdp.n_states, mdp.n_actions)
    seen = np.bincount(demos.observations, minlength=mdp.n_states) > 0
    agree = mimic.probabilities[seen].argmax(axis=1) == expert.deterministic_actions[seen]
    assert agree.mean() > 0.95
    assert ap.expected_return(mdp, mimic, weights) >= 0.99 * expert_value
    cells = ap.macrocell_of_states(32, 8)
    for baseline in (ap.parameterized_stochastic, ap.parameterized_majority):
        value = ap.expected_return(
            mdp, baseline(demos, mdp.n_states, mdp.n_actions, cells), weights
        )
        assert value < expert_value
