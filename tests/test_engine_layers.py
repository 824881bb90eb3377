"""The engine's layers below the model.

Transitions, tabular features and rewards on plain arrays (tabular/rewards.py, tabular/_features.py,
tabular/transitions.py), against dense brute force.
"""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp

import apprenticeship as ap
from apprenticeship.algorithms.linear_program import lpal_constraints
from apprenticeship.tabular._features import TabularFeatures
from apprenticeship.tabular.rewards import (
    FeatureWeights,
    StateActionRewards,
    StateRewards,
    explicit_reward,
    policy_rewards,
    resolve_reward,
    reward_table,
    state_action_rewards,
)
from apprenticeship.tabular.transitions import (
    ScaledPolicyMatrix,
    as_stacked_transitions,
    average_over_actions,
    state_action_selector,
)
from conftest import dense_features, dense_transitions


def random_probabilities(n_states: int, n_actions: int, seed: int) -> np.ndarray:
    return np.random.default_rng(seed).dirichlet(np.ones(n_actions), size=n_states)


# ---------------------------------------------------------------------- transitions
def test_the_three_transition_layouts_give_one_stacked_matrix() -> None:
    dense = np.random.default_rng(0).dirichlet(np.ones(5), size=(3, 5))  # (A, S, S)
    stacked, n_actions = as_stacked_transitions(dense)
    per_action, _ = as_stacked_transitions([sp.csr_matrix(dense[a]) for a in range(3)])
    again, _ = as_stacked_transitions(stacked)
    assert n_actions == 3 and stacked.shape == (15, 5)
    rows = stacked.toarray().reshape(5, 3, 5)  # [state, action, next state]
    np.testing.assert_allclose(rows.transpose(1, 0, 2), dense, rtol=1e-14)
    np.testing.assert_allclose(per_action.toarray(), stacked.toarray(), rtol=1e-14)
    # Re-validating rescales a copy (the caller's matrix is never changed), within an ulp.
    np.testing.assert_allclose(again.toarray(), stacked.toarray(), rtol=1e-15)


def _ragged_transitions(n_states: int, n_actions: int, seed: int) -> sp.csr_matrix:
    """Stacked transitions whose rows hold 1 to ``n_states`` entries, varying within a state."""
    rng = np.random.default_rng(seed)
    dense = rng.random((n_actions, n_states, n_states))
    dense *= rng.random((n_actions, n_states, 1)) > rng.random((n_actions, n_states, n_states))
    dense[:, np.arange(n_states), np.arange(n_states)] += 0.1  # no empty row
    return as_stacked_transitions(dense / dense.sum(axis=2, keepdims=True))[0]


@pytest.mark.parametrize("layout", ["ragged", "gridworld"])
def test_the_scaled_policy_matrix_is_the_row_gather_after_every_update(layout: str) -> None:
    # Ragged rows need padded slots; the gridworld's rows fill theirs (the gather fast path).
    if layout == "ragged":
        stacked, n_actions = _ragged_transitions(23, 3, seed=4), 3
    else:
        mdp = ap.gridworld(size=8, macrocell_size=4)
        stacked, n_actions = mdp.transitions, mdp.n_actions
    n_states = stacked.shape[1]
    rng = np.random.default_rng(5)
    actions = rng.integers(0, n_actions, n_states)
    held = ScaledPolicyMatrix(stacked, n_actions, actions, scale=0.75)
    for step in range(6):
        if step < 5:  # a few states at a time, named by the caller
            changed = np.sort(rng.choice(n_states, size=1 + 2 * step, replace=False))
            actions = actions.copy()
            actions[changed] = (actions[changed] + rng.integers(1, n_actions, changed.size)) % (
                n_actions
            )
            held.set_actions(actions, changed)
        else:  # every state anew, the changes found by comparison
            actions = rng.integers(0, n_actions, n_states)
            held.set_actions(actions)
        gathered = stacked[np.arange(n_states) * n_actions + actions]
        np.testing.assert_array_equal(held.matrix.toarray(), 0.75 * gathered.toarray())
        np.testing.assert_array_equal(held.actions, actions)
        # Padded slots store explicit zeros; the gridworld's slots are exactly its rows.
        assert (held.matrix.nnz > gathered.nnz) == (layout == "ragged")
        vector = rng.random(n_states)
        np.testing.assert_allclose(held.matrix @ vector, 0.75 * (gathered @ vector), rtol=1e-14)


def test_average_over_actions_is_the_dense_policy_matrix() -> None:
    mdp = ap.random_mdp(7, 3, 2, seed=1)
    probabilities = random_probabilities(7, 3, seed=1)
    expected = np.einsum("sa,ast->st", probabilities, dense_transitions(mdp))
    np.testing.assert_allclose(
        average_over_actions(mdp.transitions, probabilities).toarray(), expected, atol=1e-15
    )
    policy = ap.TabularPolicy(probabilities)
    np.testing.assert_allclose(mdp.policy_transition_matrix(policy).toarray(), expected)
    # All-ones weights sum a flat state-action vector per state.
    values = np.arange(21.0)
    summed = state_action_selector(np.ones((7, 3))) @ values
    np.testing.assert_array_equal(summed, values.reshape(7, 3).sum(axis=1))


# ---------------------------------------------------------------------- tabular features
def test_occupancy_to_mu_for_state_and_state_action_features() -> None:
    rng = np.random.default_rng(2)
    occupancy = rng.uniform(size=4)
    probabilities = random_probabilities(4, 3, seed=2)
    state = TabularFeatures(rng.uniform(size=(4, 2)) / 2, n_states=4, n_actions=3)
    np.testing.assert_allclose(
        state.expected_under_policy(occupancy, probabilities), state.matrix.T @ occupancy
    )
    phi = rng.uniform(size=(4, 3, 2)) / 2
    pairs = TabularFeatures(phi, n_states=4, n_actions=3)
    brute = np.einsum("s,sa,sak->k", occupancy, probabilities, phi)
    np.testing.assert_allclose(pairs.expected_under_policy(occupancy, probabilities), brute)


@pytest.mark.parametrize("state_action", [False, True])
def test_the_state_action_matrix_turns_a_flat_occupancy_into_mu(state_action: bool) -> None:
    mdp = ap.random_mdp(6, 2, 3, seed=3)
    if state_action:
        features = np.random.default_rng(3).uniform(size=(6, 2, 3)) / 2
        mdp = ap.TabularMDP(mdp.transitions, features, mdp.initial, mdp.gamma)
    x = np.random.default_rng(4).uniform(size=(6, 2))
    matrix = mdp.feature_table.state_action_matrix()
    assert matrix.shape == (12, 3)
    np.testing.assert_allclose(x.ravel() @ matrix, mdp.expected_features(x), rtol=1e-12)
    _, feature_block = lpal_constraints(mdp)
    np.testing.assert_array_equal(matrix.T.toarray(), feature_block.toarray())


def test_feature_table_facts() -> None:
    assert TabularFeatures(np.eye(3), 3, 2).is_identity
    assert TabularFeatures(sp.identity(3, format="csr"), 3, 2).is_identity
    assert not TabularFeatures(np.eye(3)[:, :2], 3, 2).is_identity
    dense = TabularFeatures(np.full((3, 2), 0.5), 3, 2)
    assert dense.nbytes == 3 * 2 * 8 and not dense.matrix.flags.writeable
    np.testing.assert_allclose(dense.weighted(np.array([1.0, 3.0])), [2.0, 2.0, 2.0])
    with pytest.raises(ValueError, match="lie in \\[0, 1\\]"):
        TabularFeatures(np.full((3, 2), 2.0), 3, 2)


# ---------------------------------------------------------------------- rewards
def test_every_reward_form_resolves_to_the_dense_definition() -> None:
    mdp = ap.random_mdp(5, 2, 3, seed=5)
    phi = dense_features(mdp)
    features = mdp.feature_table
    weights = np.array([1.0, -1.0, 0.5])
    np.testing.assert_allclose(resolve_reward(weights, features), phi @ weights)
    np.testing.assert_allclose(resolve_reward(FeatureWeights(weights), features), phi @ weights)
    table = np.arange(10.0).reshape(5, 2)
    np.testing.assert_array_equal(resolve_reward(table, features), table)
    np.testing.assert_array_equal(
        resolve_reward(StateActionRewards(table.ravel()), features), table
    )
    np.testing.assert_array_equal(resolve_reward(StateRewards(np.ones(5)), features), np.ones(5))
    np.testing.assert_array_equal(
        reward_table(np.arange(5.0), 2), np.repeat(np.arange(5.0), 2).reshape(5, 2)
    )
    for compact in (np.arange(5.0), table):
        again = resolve_reward(explicit_reward(compact), features)
        np.testing.assert_array_equal(again, compact)


def test_ambiguous_lengths_must_be_wrapped_unless_features_are_the_identity() -> None:
    ambiguous = TabularFeatures(np.full((3, 3), 0.5), 3, 2)
    with pytest.raises(ValueError, match=r"ap\.StateRewards"):
        resolve_reward(np.ones(3), ambiguous)
    identity = TabularFeatures(np.eye(3), 3, 2)
    np.testing.assert_array_equal(resolve_reward([1.0, 2.0, 3.0], identity), [1.0, 2.0, 3.0])
    with pytest.raises(ValueError, match="state-action rewards must have shape"):
        state_action_rewards(np.ones((3, 3)), 3, 2)


def test_policy_rewards_average_the_actions() -> None:
    table = np.array([[1.0, 3.0], [4.0, 8.0]])
    probabilities = np.array([[0.5, 0.5], [0.25, 0.75]])
    np.testing.assert_allclose(policy_rewards(table, probabilities), [2.0, 7.0])
    np.testing.assert_array_equal(
        policy_rewards(table, np.eye(2)[[1, 0]], np.array([1, 0])), [3.0, 4.0]
    )
    state = np.array([5.0, 6.0])
    assert policy_rewards(state, probabilities) is state
