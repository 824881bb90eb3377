"""Levine et al.'s objectworld and the EVD / misprediction metrics, against brute force."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

import apprenticeship as ap
from apprenticeship.metrics import (
    expected_value_difference,
    expected_value_difference_of_reward,
    misprediction_rate,
)
from apprenticeship.worlds.objectworld import Objectworld, objectworld


def dense_transitions(mdp: ap.TabularMDP) -> np.ndarray:
    """The (S, A, S) dense transition array of a small MDP."""
    return mdp.transitions.toarray().reshape(mdp.n_states, mdp.n_actions, mdp.n_states)


def brute_force_optimal_values(mdp: ap.TabularMDP, rewards: np.ndarray) -> np.ndarray:
    """V* by dense value iteration run far past convergence (gamma^2000 is negligible)."""
    P = dense_transitions(mdp)
    values = np.zeros(mdp.n_states)
    for _ in range(2000):
        values = (rewards[:, None] + mdp.gamma * P @ values).max(axis=1)
    return values


def brute_force_values(
    mdp: ap.TabularMDP, probabilities: np.ndarray, rewards: np.ndarray
) -> np.ndarray:
    """V^pi = (I - gamma P_pi)^-1 R with a dense solve."""
    P_pi = np.einsum("sa,sat->st", probabilities, dense_transitions(mdp))
    return np.linalg.solve(np.eye(mdp.n_states) - mdp.gamma * P_pi, rewards)


def brute_force_layout(world: Objectworld) -> tuple[np.ndarray, np.ndarray]:
    """Indicators and true reward recomputed cell by cell from the object list."""
    size, n_colours = world.size, world.n_colours
    indicators = np.zeros((size * size, 2 * n_colours * size), dtype=bool)
    reward = np.zeros(size * size)
    for state in range(size * size):
        row, col = divmod(state, size)
        nearest = np.full((2, n_colours), np.inf)  # [inner/outer, colour]
        for cell, inner, outer in zip(
            world.object_states, world.inner_colours, world.outer_colours, strict=True
        ):
            distance = math.hypot(cell // size - row, cell % size - col)
            nearest[0, inner] = min(nearest[0, inner], distance)
            nearest[1, outer] = min(nearest[1, outer], distance)
        for kind in range(2):
            for colour in range(n_colours):
                for d in range(1, size + 1):
                    column = world.feature_index(colour, d, outer=bool(kind))
                    indicators[state, column] = nearest[kind, colour] < d
        if nearest[1, 0] < 3:
            reward[state] = 1.0 if nearest[1, 1] < 2 else -1.0
    return indicators, reward


@pytest.fixture(scope="module")
def small_world() -> Objectworld:
    # Dense enough that every colour appears and the reward takes all three values.
    world = objectworld(7, placement_probability=0.2, seed=3)
    assert set(world.true_reward.tolist()) == {-1.0, 0.0, 1.0}
    return world


# ---------------------------------------------------------------------- objectworld
def test_default_world_matches_the_paper() -> None:
    world = objectworld(seed=0)
    mdp = world.mdp
    assert (mdp.n_states, mdp.n_actions, mdp.n_features, mdp.gamma) == (1024, 5, 128, 0.9)
    np.testing.assert_allclose(mdp.initial, 1 / 1024)
    assert world.true_reward.shape == (1024,)
    assert world.object_positions.shape == (world.n_objects, 2)
    assert "size=32" in repr(world)


def test_layout_is_reproducible_and_differs_across_seeds() -> None:
    first = objectworld(16, seed=7)
    second = objectworld(16, seed=np.random.default_rng(7))
    np.testing.assert_array_equal(first.object_states, second.object_states)
    np.testing.assert_array_equal(first.inner_colours, second.inner_colours)
    np.testing.assert_array_equal(first.outer_colours, second.outer_colours)
    np.testing.assert_array_equal(first.mdp.features, second.mdp.features)
    np.testing.assert_array_equal(first.true_reward, second.true_reward)
    other = objectworld(16, seed=8)
    assert not np.array_equal(first.object_states, other.object_states)


def test_object_density_and_colours_on_a_big_grid() -> None:
    world = objectworld(128, seed=1)
    # 16384 cells: the density's standard deviation is 0.0017.
    assert abs(world.n_objects / 128**2 - 0.05) < 0.006
    for colours in (world.inner_colours, world.outer_colours):
        assert set(colours.tolist()) == {0, 1}
        assert abs(colours.mean() - 0.5) < 0.07
    assert objectworld(8, placement_probability=0.0, seed=0).n_objects == 0
    assert objectworld(8, placement_probability=1.0, seed=0).n_objects == 64


def test_transitions_noise_and_walls() -> None:
    size = 6
    world = objectworld(size, seed=0)
    P = dense_transitions(world.mdp)
    np.testing.assert_allclose(P.sum(axis=2), 1.0, atol=1e-14)
    interior = 2 * size + 3
    neighbours = {
        0: interior,
        1: interior - size,
        2: interior + size,
        3: interior - 1,
        4: interior + 1,
    }
    for action, target in neighbours.items():
        row = P[interior, action]
        assert row[target] == pytest.approx(0.7)
        for other, cell in neighbours.items():
            if other != action:
                assert row[cell] == pytest.approx(0.075)
        assert np.count_nonzero(row) == 5
    # Top-left corner: up and left hit walls and keep the agent in place.
    assert P[0, 0, 0] == pytest.approx(0.7 + 2 * 0.075)
    assert P[0, 1, 0] == pytest.approx(0.7 + 2 * 0.075)  # up blocked, left blocked, stay
    assert P[0, 4, 1] == pytest.approx(0.7)
    assert P[0, 2, size] == pytest.approx(0.7)
    deterministic = dense_transitions(objectworld(4, success_probability=1.0, seed=0).mdp)
    assert deterministic[5, 4, 6] == 1.0


def test_features_are_scaled_monotone_indicators() -> None:
    world = objectworld(12, n_colours=3, placement_probability=0.1, seed=5)
    features = np.asarray(world.mdp.features)
    k = 2 * 3 * 12
    assert features.shape == (144, k)
    assert features.min() >= 0 and features.max() <= 1
    assert np.sqrt((features**2).sum(axis=1)).max() <= 1 + 1e-12
    np.testing.assert_allclose(np.unique(features), [0.0, 1 / math.sqrt(k)])
    assert world.feature_scale == pytest.approx(1 / math.sqrt(k))
    blocks = world.indicators().reshape(144, 2 * 3, 12)
    # Within distance d implies within distance d + 1.
    assert (blocks[:, :, 1:] >= blocks[:, :, :-1]).all()
    # Within distance 1 means an object of that colour on the cell itself.
    on_cell = np.zeros(144, dtype=bool)
    on_cell[world.object_states] = True
    assert (blocks[:, :, 0].any(axis=1) == on_cell).all()


@pytest.mark.parametrize(
    ("size", "n_colours", "probability", "seed"), [(7, 2, 0.2, 3), (9, 3, 0.1, 4)]
)
def test_features_and_reward_match_brute_force(
    size: int, n_colours: int, probability: float, seed: int
) -> None:
    world = objectworld(size, n_colours=n_colours, placement_probability=probability, seed=seed)
    indicators, reward = brute_force_layout(world)
    np.testing.assert_array_equal(world.indicators(), indicators)
    np.testing.assert_array_equal(world.true_reward, reward)


def test_missing_colour_gives_no_indicators_and_zero_reward() -> None:
    empty = objectworld(5, placement_probability=0.0, seed=0)
    assert not empty.indicators().any()
    assert (empty.true_reward == 0).all()


def test_true_reward_on_a_hand_placed_layout() -> None:
    size = 9
    base = objectworld(size, placement_probability=0.0, seed=0)
    # Outer colour 0 at (4, 4) and outer colour 1 at (4, 6).
    states = np.array([4 * size + 4, 4 * size + 6])
    world = Objectworld(
        mdp=base.mdp,
        true_reward=base.true_reward,
        object_states=states,
        inner_colours=np.array([1, 0]),
        outer_colours=np.array([0, 1]),
        size=size,
        n_colours=2,
    )
    _, reward = brute_force_layout(world)
    grid = reward.reshape(size, size)
    assert grid[4, 5] == 1.0 and grid[4, 4] == -1.0  # 1 from colour 1, 2 from colour 0
    assert grid[4, 7] == 0.0  # 3 from colour 0: not strictly within 3
    assert grid[6, 6] == -1.0  # sqrt(8) from colour 0, 2 from colour 1: not within 2


def test_objectworld_argument_errors() -> None:
    with pytest.raises(ValueError, match="size must be an integer >= 1"):
        objectworld(0)
    with pytest.raises(ValueError, match=r"n_colours must be an integer >= 2.*colours 0 and 1"):
        objectworld(8, n_colours=1)
    with pytest.raises(ValueError, match="placement_probability must be a probability"):
        objectworld(8, placement_probability=1.5)
    with pytest.raises(ValueError, match="success_probability must be a probability"):
        objectworld(8, success_probability=float("nan"))
    with pytest.raises(ValueError, match="gamma must lie in"):
        objectworld(8, gamma=1.0)
    with pytest.raises(TypeError, match="Generator"):
        objectworld(8, seed="zero")  # type: ignore[arg-type]
    world = objectworld(6, seed=0)
    with pytest.raises(ValueError, match="needs 49 states"):
        replace(world, size=7)
    with pytest.raises(ValueError, match="true_reward must be 36 finite"):
        replace(world, true_reward=np.full(36, np.nan))
    with pytest.raises(ValueError, match="one colour per object"):
        replace(world, inner_colours=np.array([0]))
    with pytest.raises(ValueError, match=r"outer_colours must lie in \[0, 2\)"):
        replace(world, outer_colours=world.outer_colours + 5)
    with pytest.raises(ValueError, match="strictly increasing"):
        replace(world, object_states=np.array([3, 3]))
    with pytest.raises(ValueError, match="distance must lie in"):
        world.feature_index(0, 0, outer=True)
    with pytest.raises(ValueError, match="colour must lie in"):
        world.feature_index(2, 1, outer=True)


# ---------------------------------------------------------------------- metrics
def test_evd_of_optimal_and_uniform_policies(small_world: Objectworld) -> None:
    mdp, reward = small_world.mdp, small_world.true_reward
    optimal = ap.policy_iteration(mdp, ap.StateRewards(reward)).policy
    assert abs(expected_value_difference(mdp, reward, optimal)) < 1e-8
    assert expected_value_difference_of_reward(mdp, reward, reward) < 1e-8
    uniform = ap.TabularPolicy.uniform(mdp.n_states, mdp.n_actions)
    evd = expected_value_difference(mdp, reward, uniform)
    optimal_values = brute_force_optimal_values(mdp, reward)
    uniform_values = brute_force_values(mdp, uniform.probabilities, reward)
    expected = float(np.mean(optimal_values - uniform_values))
    assert evd > 0
    assert evd == pytest.approx(expected, rel=1e-9, abs=1e-10)
    # A point-mass start scores that one state.
    start = np.zeros(mdp.n_states)
    start[10] = 1.0
    at_ten = expected_value_difference(mdp, reward, uniform, initial=start)
    assert at_ten == pytest.approx(optimal_values[10] - uniform_values[10], abs=1e-9)


def test_evd_is_non_negative_and_linear_in_mixtures(small_world: Objectworld) -> None:
    mdp, reward = small_world.mdp, small_world.true_reward
    rng = np.random.default_rng(0)
    policies = [
        ap.TabularPolicy(rng.dirichlet(np.ones(mdp.n_actions), size=mdp.n_states)) for _ in range(4)
    ]
    scores = [expected_value_difference(mdp, reward, policy) for policy in policies]
    assert all(score > 0 for score in scores)
    weights = np.array([0.1, 0.2, 0.3, 0.4])
    mixture = ap.MixturePolicy(policies, weights)
    assert expected_value_difference(mdp, reward, mixture) == pytest.approx(
        float(weights @ scores), rel=1e-10
    )
    # Planning for the negated reward is worse than planning for a random one.
    assert expected_value_difference_of_reward(mdp, reward, -reward) > 0


def test_misprediction_on_objectworld(small_world: Objectworld) -> None:
    mdp, reward = small_world.mdp, small_world.true_reward
    optimal = ap.policy_iteration(mdp, ap.StateRewards(reward)).policy
    assert misprediction_rate(mdp, reward, optimal) == 0.0
    uniform = ap.TabularPolicy.uniform(mdp.n_states, mdp.n_actions)
    rate = misprediction_rate(mdp, reward, uniform)
    assert 0.0 < rate < 1.0
    # Brute force: an action is optimal when its dense Q* is within 1e-8 of the best.
    values = brute_force_optimal_values(mdp, reward)
    q_values = reward[:, None] + mdp.gamma * dense_transitions(mdp) @ values
    suboptimal = q_values < q_values.max(axis=1, keepdims=True) - 1e-7
    assert rate == pytest.approx(suboptimal.mean(), abs=1e-12)


def test_metric_argument_errors(small_world: Objectworld) -> None:
    mdp, reward = small_world.mdp, small_world.true_reward
    uniform = ap.TabularPolicy.uniform(mdp.n_states, mdp.n_actions)
    with pytest.raises(ValueError, match=r"true_reward must be state rewards of shape \(49,\)"):
        expected_value_difference(mdp, reward[:10], uniform)
    with pytest.raises(ValueError, match="NaN"):
        expected_value_difference(mdp, np.full(mdp.n_states, np.nan), uniform)
    with pytest.raises(ValueError, match="FeatureWeights"):
        misprediction_rate(mdp, np.zeros(mdp.n_features), uniform)
    with pytest.raises(ValueError, match="learned_reward must be state rewards"):
        expected_value_difference_of_reward(mdp, reward, np.zeros((7, 7)))
    with pytest.raises(ValueError, match="policy has shape"):
        expected_value_difference(mdp, reward, ap.TabularPolicy.uniform(3, 5))
    with pytest.raises(TypeError, match=r"TabularPolicy or ap\.MixturePolicy"):
        misprediction_rate(mdp, reward, uniform.probabilities)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="initial must sum to 1"):
        expected_value_difference(mdp, reward, uniform, initial=np.ones(mdp.n_states))
    with pytest.raises(ValueError, match="tolerance must be a finite number"):
        misprediction_rate(mdp, reward, uniform, tolerance=-1.0)
    # Feature weights are accepted when wrapped.
    weights = ap.FeatureWeights(np.ones(mdp.n_features))
    assert expected_value_difference(mdp, weights, uniform) >= 0
