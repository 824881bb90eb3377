"""Named feature sets from the command line, and the hints of a wrong feature spec."""

from __future__ import annotations

import gymnasium
import numpy as np
import pytest

from apprenticeship.envs.task_features import NAMED_FEATURES, named_features
from apprenticeship.experiments.feature_specs import parse_feature_spec
from apprenticeship.inner_loops.sb3_training import ppo_rollout


def test_every_named_set_maps_its_task_into_the_unit_box() -> None:
    for name, (env_id, _) in NAMED_FEATURES.items():
        env = gymnasium.make(env_id)
        env.action_space.seed(0)
        features = parse_feature_spec(name, env.observation_space)
        samples = [env.reset(seed=0)[0]]
        for _ in range(199):  # observations the task gives under random actions
            observation, _, terminated, truncated, _ = env.step(env.action_space.sample())
            samples.append(env.reset()[0] if terminated or truncated else observation)
        phi = features(np.array(samples))
        assert phi.shape == (200, features.n_features)
        assert (phi >= 0).all() and (phi <= 1 + 1e-12).all(), name


def test_a_named_set_for_another_task_and_onehot_on_a_box_are_refused() -> None:
    with pytest.raises(ValueError, match="written for Acrobot-v1, not CartPole-v1"):
        named_features("acrobot", "CartPole-v1")
    with pytest.raises(ValueError, match=r"Box space use rbf .* tile .* named feature set"):
        parse_feature_spec("onehot", gymnasium.make("CartPole-v1").observation_space)


@pytest.mark.parametrize("timesteps, n_envs, batch", [(10_000, 4, None), (5_000, 3, None),
                                                      (777, 2, 32), (100, 8, None)])  # fmt: skip
def test_ppo_rollouts_are_whole_mini_batches(
    timesteps: int, n_envs: int, batch: int | None
) -> None:
    n_steps, batch_size = ppo_rollout(timesteps, n_envs, batch)
    assert (n_steps * n_envs) % batch_size == 0
    assert n_steps * n_envs <= max(timesteps, 8 * n_envs)
    assert n_steps * n_envs > timesteps / 2 - 64 * n_envs  # at most one mini-batch lost per env
