"""No shared arrays.

What the public objects keep is a copy of what they were given, and what they hand out is read-only.
Editing the caller's array afterwards changes nothing, and the caller's array stays writable.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

import apprenticeship as ap

WORKED_EXPERT = [0.8, 0.6]
WORKED_INITIAL = [0.2, 0.2]
WORKED_RESPONSES = [[0.55, 0.35], [0.75, 0.52], [0.79, 0.58]]


def worked_inner() -> ap.ReplayInnerLoop:
    return ap.ReplayInnerLoop(WORKED_INITIAL, WORKED_RESPONSES)


def read_only(array: np.ndarray) -> bool:
    try:
        array.flat[0] = array.flat[0]
    except ValueError as error:
        return "read-only" in str(error)
    return False


@pytest.mark.parametrize("algorithm", [ap.projection, ap.max_margin])
def test_editing_mu_expert_after_the_run_changes_neither_mu_expert_nor_the_guarantee(
    algorithm: object,
) -> None:
    expert = np.array(WORKED_EXPERT)
    result = algorithm(expert, worked_inner(), eps=0.1)  # type: ignore[operator]
    guarantee, stored = result.guarantee, result.mu_expert.copy()
    expert[:] = 0.0
    np.testing.assert_array_equal(result.mu_expert, stored)
    assert result.guarantee == guarantee
    assert expert.flags.writeable  # the caller's array is left as it was


def test_editing_mu_expert_during_the_run_does_not_steer_it() -> None:
    expert = np.array(WORKED_EXPERT)
    untouched = ap.projection(WORKED_EXPERT, worked_inner(), eps=0.1)

    def vandalise(record: ap.IterationRecord) -> None:
        expert[:] = 0.0

    result = ap.projection(expert, worked_inner(), eps=0.1, callback=vandalise)
    assert result.margins == untouched.margins
    # The worked example's margins: ||mu_E - mu_bar_i|| = 0.7211, 0.3536, 0.0943.
    np.testing.assert_allclose(result.margins, [0.7211, 0.3536, 0.0943], atol=1e-4)


def test_result_arrays_are_read_only_so_the_guarantee_cannot_be_edited() -> None:
    result = ap.projection(WORKED_EXPERT, worked_inner(), eps=0.1)
    guarantee = result.guarantee
    for array in (result.mixture_weights, result.mu_expert, result.projection_weights):
        assert array is not None
        with pytest.raises(ValueError, match="read-only"):
            array[0] = 1.0
    for record in result.history:
        assert read_only(record.feature_expectations)
        if record.weights is not None:
            assert read_only(record.weights)
        if record.mu_bar is not None:
            assert read_only(record.mu_bar)
    assert result.guarantee == guarantee


def test_a_result_built_by_hand_copies_its_arrays() -> None:
    result = ap.projection(WORKED_EXPERT, worked_inner(), eps=0.1)
    weights = np.array(result.mixture_weights)
    rebuilt = dataclasses.replace(result, mixture_weights=weights)
    weights[:] = 0.0
    np.testing.assert_array_equal(rebuilt.mixture_weights, result.mixture_weights)
    assert weights.flags.writeable


def test_replay_inner_loop_replays_the_responses_it_was_given_not_later_edits() -> None:
    responses = [np.array(mu) for mu in WORKED_RESPONSES]
    initial = np.array(WORKED_INITIAL)
    inner = ap.ReplayInnerLoop(initial, responses)
    for response in responses:
        response[:] = 9.0
    initial[:] = 9.0
    result = ap.projection(WORKED_EXPERT, inner, eps=0.1)
    np.testing.assert_allclose(result.margins, [0.7211, 0.3536, 0.0943], atol=1e-4)
    first = inner.evaluate(1, np.random.default_rng(0)).feature_expectations
    np.testing.assert_array_equal(first, WORKED_RESPONSES[0])
    assert read_only(first)


def test_lpal_leaves_the_callers_mu_writable_and_its_result_unaliased() -> None:
    mdp = ap.random_mdp(5, 2, 3, seed=0)
    expert_policy = ap.TabularPolicy.uniform(mdp.n_states, mdp.n_actions)
    mu = np.array(ap.feature_expectations(mdp, expert_policy))
    result = ap.lpal(mdp, mu)
    assert mu.flags.writeable
    stored = result.mu_expert.copy()
    mu[:] = 0.0
    np.testing.assert_array_equal(result.mu_expert, stored)
    assert read_only(result.mu_expert) and read_only(result.feature_expectations)


@settings(max_examples=50, deadline=None)
@given(
    observations=hnp.arrays(np.int64, st.integers(2, 12), elements=st.integers(0, 20)),
    with_rewards=st.booleans(),
)
def test_trajectory_keeps_copies_of_what_it_was_given(
    observations: np.ndarray, with_rewards: bool
) -> None:
    actions = observations[1:] % 3  # a fresh array the caller owns
    rewards = np.linspace(0.0, 1.0, actions.shape[0]) if with_rewards else None
    kept = [observations.copy(), actions.copy()] + ([rewards.copy()] if with_rewards else [])
    trajectory = ap.Trajectory(observations, actions, rewards=rewards)
    for array in (observations, actions) + ((rewards,) if rewards is not None else ()):
        assert array.flags.writeable
        array[...] = 7
    stored = [trajectory.observations, trajectory.actions]
    if trajectory.rewards is not None:
        stored.append(trajectory.rewards)
    for expected, array in zip(kept, stored, strict=True):
        np.testing.assert_array_equal(array, expected)
        assert read_only(array)


def test_trajectories_of_a_dataset_are_views_that_stay_read_only() -> None:
    demos = ap.Demonstrations.from_trajectories([ap.Trajectory([0, 1, 2], [1, 0])])
    trajectory = demos[0]
    assert np.shares_memory(trajectory.actions, demos.actions)  # no copy per index
    assert read_only(trajectory.actions)


@settings(max_examples=50, deadline=None)
@given(
    values=hnp.arrays(np.float64, st.integers(1, 8), elements=st.floats(-10, 10, allow_nan=False)),
    wrapper=st.sampled_from(["state", "weights", "state_action"]),
)
def test_reward_wrappers_keep_copies(values: np.ndarray, wrapper: str) -> None:
    kept = values.copy()
    if wrapper == "state":
        stored = ap.StateRewards(values).values
    elif wrapper == "weights":
        stored = ap.FeatureWeights(values).weights
    else:
        stored = ap.StateActionRewards(values).values
    values[:] = 99.0
    assert isinstance(stored, np.ndarray)
    np.testing.assert_array_equal(stored, kept)
    assert read_only(stored)


def test_a_wrapped_reward_edited_afterwards_does_not_change_the_value() -> None:
    mdp = ap.random_mdp(3, 2, 3, seed=0)
    weights = np.array([1.0, 0.0, 0.0])
    reward = ap.FeatureWeights(weights)
    before = mdp.reward_table(reward)
    weights[:] = [0.0, 0.0, 1.0]
    np.testing.assert_array_equal(mdp.reward_table(reward), before)


def test_a_resolved_bare_reward_is_no_view_of_the_callers_array() -> None:
    mdp = ap.random_mdp(3, 2, 4, seed=0)
    rewards = np.arange(3.0)
    resolved = mdp.resolve_reward(rewards)
    assert not np.shares_memory(resolved, rewards)
    assert read_only(resolved)
