"""Behavioural cloning with a policy network: it fits the expert's actions."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")
gymnasium = pytest.importorskip("gymnasium")

import apprenticeship as ap  # noqa: E402
from apprenticeship.baselines.cloning import (  # noqa: E402
    behavioral_cloning_network,
    held_out_split,
)
from apprenticeship.envs.rollouts import record_demonstrations  # noqa: E402


def expert(observation: np.ndarray) -> int:
    return int(
        3 * observation[2] + observation[3] + 0.1 * observation[0] + 0.3 * observation[1] > 0
    )


@pytest.mark.slow
def test_cloned_network_agrees_with_the_expert_on_held_out_states() -> None:
    env = gymnasium.make("CartPole-v1")
    train = record_demonstrations(env, expert, 4, seed=0, max_steps=200)
    held_out = record_demonstrations(env, expert, 2, seed=100, max_steps=200)
    cloned = behavioral_cloning_network(
        train, env.observation_space, env.action_space, epochs=30, seed=0
    )
    policy, log = cloned.policy, cloned.log
    assert log.losses[-1] < 0.5 * log.losses[0]
    predicted = policy(held_out.acting_observations)
    agreement = float(np.mean(predicted == held_out.actions))
    assert agreement > 0.75  # a random policy agrees half the time


def test_cloning_needs_actions() -> None:
    env = gymnasium.make("CartPole-v1")
    demos = record_demonstrations(env, expert, 1, seed=0, max_steps=1)
    empty = type(demos)(
        observations=demos.observations[:1],
        actions=demos.actions[:0],
        offsets=np.array([0, 0]),
        terminated=np.array([False]),
        truncated=np.array([True]),
    )
    with pytest.raises(ValueError, match="at least one demonstrated action"):
        behavioral_cloning_network(empty, env.observation_space, env.action_space)


def _scaled_demonstrations(n_trajectories: int, length: int, seed: int) -> ap.Demonstrations:
    """Observations (x, v) with v on MountainCar's scale (+-0.07); the expert acts on x + 15 v."""
    rng = np.random.default_rng(seed)
    trajectories = []
    for _ in range(n_trajectories):
        observations = np.column_stack(
            (rng.uniform(-1.2, 0.6, length + 1), rng.uniform(-0.07, 0.07, length + 1))
        ).astype(np.float32)
        actions = (observations[:-1, 0] + 15 * observations[:-1, 1] > -0.3).astype(np.int64)
        trajectories.append(ap.Trajectory(observations, actions))
    return ap.Demonstrations.from_trajectories(trajectories)


def test_held_out_split_holds_out_whole_trajectories() -> None:
    demos = _scaled_demonstrations(5, 10, seed=0)
    fitted, held_out = held_out_split(demos, 0.2, np.random.default_rng(0))
    assert fitted.sum() == 40 and held_out.sum() == 10
    trajectory = np.repeat(np.arange(5), demos.lengths)
    # every trajectory is wholly on one side
    assert all(len(set(held_out[trajectory == i])) == 1 for i in range(5))
    single = _scaled_demonstrations(1, 10, seed=0)
    fitted, held_out = held_out_split(single, 0.2, np.random.default_rng(0))
    assert held_out.tolist() == [False] * 8 + [True] * 2
    with pytest.raises(ValueError, match="validation_fraction"):
        held_out_split(demos, 1.0, np.random.default_rng(0))


@pytest.mark.slow
def test_standardised_cloning_sees_a_small_scaled_input_that_raw_cloning_misses() -> None:
    space = gymnasium.spaces.Box(
        np.array([-1.2, -0.07], dtype=np.float32), np.array([0.6, 0.07], dtype=np.float32)
    )
    actions = gymnasium.spaces.Discrete(2)
    train = _scaled_demonstrations(5, 100, seed=0)
    test = _scaled_demonstrations(2, 200, seed=1)
    agreement = {}
    for standardize in (False, True):
        cloned = behavioral_cloning_network(
            train, space, actions, epochs=20, standardize=standardize, seed=0
        )
        predicted = cloned.policy(test.acting_observations)
        agreement[standardize] = float(np.mean(predicted == test.actions))
        # the epochs chosen are those with the lowest held-out loss
        assert cloned.log.epochs == int(np.argmin(cloned.log.validation_losses)) + 1
        assert len(cloned.log.losses) == cloned.log.epochs
    assert agreement[True] > 0.95
    assert agreement[True] > agreement[False] + 0.1


def test_cloned_policy_standardises_its_inputs_with_the_demonstrations_statistics() -> None:
    space = gymnasium.spaces.Box(-np.ones(2, dtype=np.float32), np.ones(2, dtype=np.float32))
    demos = _scaled_demonstrations(3, 20, seed=2)
    cloned = behavioral_cloning_network(
        demos, space, gymnasium.spaces.Discrete(2), epochs=2, validation_fraction=None
    )
    normalizer = cloned.policy.observation_normalizer
    assert normalizer is not None
    observations = demos.observations.astype(np.float64)
    expected = (observations - observations.mean(axis=0)) / np.sqrt(observations.var(axis=0) + 1e-8)
    np.testing.assert_allclose(normalizer(demos.observations), expected, rtol=1e-5, atol=1e-5)
    assert cloned.log.epochs == 2 and cloned.log.validation_losses == []
