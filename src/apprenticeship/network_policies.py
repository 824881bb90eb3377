"""Policies over Gymnasium observations for the deep methods: ``policy(observations) -> actions``.

* :class:`FrozenPolicy`: a snapshot of a stable-baselines3 policy network (what the deep inner
  loop returns for each iteration and what network behavioural cloning fits), optionally with
  the :class:`ObservationNormalizer` it was trained behind;
* :class:`RandomPolicy`: uniformly random actions (the deep inner loop's ``pi_0``).

Neither imports torch or stable-baselines3: they call the methods of the network they are given
(:func:`frozen_network_copy` makes such a network independent of further training).
"""

from __future__ import annotations

import copy
from typing import Any

import gymnasium as gym
import numpy as np


class ObservationNormalizer:
    """``clip((o - mean) / sqrt(var + epsilon), -clip, clip)`` with frozen statistics."""

    def __init__(self, mean: np.ndarray, var: np.ndarray, clip: float, epsilon: float) -> None:
        self.mean = np.array(mean, dtype=np.float64)
        self.scale = np.sqrt(np.array(var, dtype=np.float64) + epsilon)
        self.clip = float(clip)

    @classmethod
    def of(cls, vec_normalize: Any) -> ObservationNormalizer:
        """A frozen copy of a ``VecNormalize``'s observation statistics."""
        statistics = vec_normalize.obs_rms
        return cls(statistics.mean, statistics.var, vec_normalize.clip_obs, vec_normalize.epsilon)

    def __call__(self, observations: np.ndarray) -> np.ndarray:
        normalised = (np.asarray(observations, dtype=np.float64) - self.mean) / self.scale
        return np.clip(normalised, -self.clip, self.clip).astype(np.float32)


class FrozenPolicy:
    """A snapshot of an SB3 policy network: ``policy(observations) -> actions``.

    ``observation_normalizer``, if given, maps raw observations to the network's inputs (a
    frozen copy of ``VecNormalize``'s statistics at the time of the snapshot).
    """

    def __init__(
        self,
        network: Any,
        deterministic: bool = True,
        observation_normalizer: ObservationNormalizer | None = None,
    ) -> None:
        self.network = network
        self.deterministic = deterministic
        self.observation_normalizer = observation_normalizer

    def __call__(self, observations: np.ndarray) -> np.ndarray:
        if self.observation_normalizer is not None:
            observations = self.observation_normalizer(observations)
        actions, _ = self.network.predict(observations, deterministic=self.deterministic)
        return np.asarray(actions)

    def __repr__(self) -> str:
        return f"FrozenPolicy({type(self.network).__name__})"


def frozen_network_copy(network: Any) -> Any:
    """A new SB3 policy network of the same class and constructor arguments, with equal weights,
    in evaluation mode (``copy.deepcopy`` fails on SB3 policies whose tensors are not graph
    leaves)."""
    frozen = type(network)(**network._get_constructor_parameters())
    frozen.load_state_dict(network.state_dict())
    frozen.set_training_mode(False)
    return frozen


class RandomPolicy:
    """Uniformly random actions from an action space (the default ``pi_0``)."""

    def __init__(self, action_space: gym.Space[Any], seed: int) -> None:
        self.action_space = copy.deepcopy(action_space)
        self.action_space.seed(seed)

    def __call__(self, observations: np.ndarray) -> np.ndarray:
        return np.array([self.action_space.sample() for _ in range(len(observations))])

    def __repr__(self) -> str:
        return "RandomPolicy()"
