"""Any :class:`~apprenticeship.TabularMDP` as a Gymnasium environment (``Discrete`` spaces).

The environment samples the model itself (``s_0 ~ D``, ``s' ~ P(. | s, a)``), so exact results
on the model (planning, ``mu``) are checks for model-free code run on the environment. Episodes
never terminate; pass ``max_episode_steps`` to truncate them. The reward is 0 (wrap with
:class:`~apprenticeship.envs.wrappers.FeatureRewardWrapper` to give ``w . phi``).
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from apprenticeship.tabular.mdp import TabularMDP


class TabularEnv(gym.Env[np.int64, np.int64]):
    """A Gymnasium view of a tabular model; the observation is the state index."""

    metadata = {"render_modes": []}  # noqa: RUF012

    def __init__(self, mdp: TabularMDP, max_episode_steps: int | None = None) -> None:
        self.mdp = mdp
        self.observation_space = spaces.Discrete(mdp.n_states)
        self.action_space = spaces.Discrete(mdp.n_actions)
        self.max_episode_steps = max_episode_steps
        self._state = np.int64(0)
        self._steps = 0

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.int64, dict[str, Any]]:
        """Start an episode in a state drawn from the model's initial distribution."""
        super().reset(seed=seed)
        self._state = np.int64(self.mdp.sample_initial_states(1, self.np_random)[0])
        self._steps = 0
        return self._state, {}

    def step(self, action: Any) -> tuple[np.int64, float, bool, bool, dict[str, Any]]:
        """Take one step: the next state is drawn from the model; the reward is 0.

        An episode is truncated after ``max_episode_steps`` steps, never terminated.

        Raises:
            ValueError: ``action`` is not one of the model's actions.
        """
        if not self.action_space.contains(np.int64(action)):
            raise ValueError(f"action must be in 0..{self.mdp.n_actions - 1}, got {action!r}")
        next_state = self.mdp.sample_next_states(
            np.array([self._state]), np.array([int(action)]), self.np_random
        )[0]
        self._state = np.int64(next_state)
        self._steps += 1
        truncated = self.max_episode_steps is not None and self._steps >= self.max_episode_steps
        return self._state, 0.0, False, bool(truncated), {}
