"""Behavioural cloning with a policy network: it fits the expert's actions."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")
gymnasium = pytest.importorskip("gymnasium")

from apprenticeship.baselines.cloning import behavioral_cloning_network  # noqa: E402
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
