"""Wrappers that turn a Gymnasium environment into the inner loop's forward-RL problem."""

from __future__ import annotations

from typing import Any, SupportsFloat

import gymnasium as gym
import numpy as np
import numpy.typing as npt

from apprenticeship.features import FeatureMap


def feature_rewards(
    feature_map: FeatureMap,
    weights: npt.ArrayLike,
    observations: npt.ArrayLike,
    next_observations: npt.ArrayLike,
    terminated: npt.ArrayLike,
    *,
    gamma: float,
) -> np.ndarray:
    """The rewards :class:`FeatureRewardWrapper` gives a batch of transitions ``o -> o'``.

    The reward is ``w . phi(o)``, plus ``gamma * w . phi(o')`` where the transition terminated
    the episode.

    Used to relabel stored transitions for new weights (an off-policy learner's replay buffer):
    the reward depends only on the observations and ``w``.
    """
    vector = np.asarray(weights, dtype=np.float64)
    rewards = np.asarray(feature_map(np.asarray(observations))) @ vector
    ended = np.asarray(terminated, dtype=bool).reshape(-1)
    if ended.any():
        last = np.asarray(feature_map(np.asarray(next_observations)[ended])) @ vector
        rewards[ended] += gamma * last
    return np.asarray(rewards, dtype=np.float64)


class FeatureRewardWrapper(gym.Wrapper[Any, Any, Any, Any]):
    """Replace the reward by ``R = w . phi``, so that returns are ``w . mu`` exactly.

    The reward of the step that leaves observation ``o_t`` is ``w . phi(o_t)``; when an episode
    terminates, ``gamma * w . phi(o_T)`` is added to its last reward (the terminal observation
    counts once, the library's convention), so the discounted return of an episode is
    ``w . sum_t gamma^t phi(o_t)``. On truncation nothing is added: the learner bootstraps.
    This is a full wrapper, not a ``RewardWrapper``, because it needs observations.

    :func:`feature_rewards` computes the same rewards for a batch of stored transitions.

    ``info`` keeps the environment's own reward as ``env_reward`` and the features of the new
    observation as ``features``. Change ``w`` in place with :meth:`set_weights`, also inside
    vector environments (``envs.call("set_weights", w)``, or ``env_method`` in stable-baselines3).
    """

    def __init__(
        self,
        env: gym.Env[Any, Any],
        feature_map: FeatureMap,
        weights: npt.ArrayLike | None = None,
        *,
        gamma: float = 0.99,
    ) -> None:
        super().__init__(env)
        self.feature_map = feature_map
        self.gamma = float(gamma)
        self.weights = np.zeros(feature_map.n_features)
        if weights is not None:
            self.set_weights(weights)
        self._features: np.ndarray | None = None

    def set_weights(self, weights: npt.ArrayLike) -> None:
        """Use new reward weights from the next step on."""
        vector = np.asarray(weights, dtype=np.float64).reshape(-1)
        if vector.shape != (self.feature_map.n_features,) or not np.isfinite(vector).all():
            raise ValueError(
                f"weights must be {self.feature_map.n_features} finite numbers, got {vector.shape}"
            )
        self.weights = vector

    def _phi(self, observation: Any) -> np.ndarray:
        return np.asarray(self.feature_map(np.asarray(observation)[None]))[0]

    def reset(self, **kwargs: Any) -> tuple[Any, dict[str, Any]]:
        """Reset the environment; ``info["features"]`` holds the first observation's features."""
        observation, info = self.env.reset(**kwargs)
        self._features = self._phi(observation)
        return observation, {**info, "features": self._features}

    def step(self, action: Any) -> tuple[Any, SupportsFloat, bool, bool, dict[str, Any]]:
        """Step the environment with the reward ``w . phi`` of the observation left.

        At a termination ``gamma * w . phi`` of the last observation is added (see
        :func:`feature_rewards`). ``info`` gains ``env_reward`` (the environment's own
        reward) and ``features`` (the new observation's).

        Raises:
            RuntimeError: ``reset`` was not called first.
        """
        if self._features is None:
            raise RuntimeError("call reset() before step()")
        observation, env_reward, terminated, truncated, info = self.env.step(action)
        reward = float(self.weights @ self._features)
        features = self._phi(observation)
        if terminated:
            reward += self.gamma * float(self.weights @ features)
        self._features = features
        return observation, reward, terminated, truncated, {
            **info, "env_reward": env_reward, "features": features,
        }  # fmt: skip
