"""The replay buffer of an off-policy learner (SAC, DQN) when the reward ``w . phi`` changes.

Used by :class:`~apprenticeship.inner_loops.sb3.StableBaselinesInnerLoop`.

Stored rewards belong to the ``w`` they were collected under. :class:`ReplayBufferReuse` says
what a warm-started learner's buffer becomes for a new ``w``: emptied (the default), or kept
with every reward recomputed (:func:`relabel_replay_buffer`); and whether the demonstrated
transitions are in every new or emptied buffer (:func:`add_demonstrations_to_replay_buffer`).

Nothing here imports stable-baselines3: the functions work on the buffers they are given
(SB3's ``ReplayBuffer``: arrays of ``buffer_size`` rows by ``n_envs`` columns).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from apprenticeship._validation import check_gamma
from apprenticeship.data.demonstrations import Demonstrations
from apprenticeship.envs.wrappers import feature_rewards
from apprenticeship.features import FeatureMap
from apprenticeship.inner_loops.sb3_settings import check_replay_options

__all__ = [
    "ReplayBufferReuse",
    "add_demonstrations_to_replay_buffer",
    "check_replay_options",
    "relabel_replay_buffer",
    "require_stored_next_observations",
]


def require_stored_next_observations(buffer: Any, purpose: str) -> None:
    """Refuse a buffer that does not store next observations.

    A dict observation space or ``optimize_memory_usage`` stores none; ``purpose`` (e.g.
    ``"relabel"``) needs them.

    Raises:
        ValueError: naming the buffer's type and what it needs.
    """
    if getattr(buffer, "next_observations", None) is None or isinstance(buffer.observations, dict):
        raise ValueError(
            f"cannot {purpose} a {type(buffer).__name__}: it needs SB3's ReplayBuffer with "
            "stored next observations (Box or Discrete observations, no optimize_memory_usage)"
        )


def relabel_replay_buffer(
    buffer: Any,
    features: FeatureMap,
    weights: np.ndarray,
    observation_shape: tuple[int, ...],
    *,
    gamma: float,
) -> None:
    """Recompute every reward stored in an SB3 ``ReplayBuffer`` as ``w . phi`` under ``weights``.

    As :class:`~apprenticeship.envs.wrappers.FeatureRewardWrapper` would give it:
    :func:`~apprenticeship.envs.wrappers.feature_rewards` of the stored observations, next
    observations and terminations (the buffer stores raw observations, also behind
    ``VecNormalize``).

    Raises:
        ValueError: for a buffer without stored next observations
            (:func:`require_stored_next_observations`).
    """
    require_stored_next_observations(buffer, "relabel")
    rows = buffer.size()
    if rows == 0:
        return
    terminated = buffer.dones[:rows]
    if buffer.handle_timeout_termination:  # ``dones`` counts truncations too
        terminated = terminated * (1.0 - buffer.timeouts[:rows])
    rewards = feature_rewards(
        features,
        weights,
        buffer.observations[:rows].reshape(-1, *observation_shape),
        buffer.next_observations[:rows].reshape(-1, *observation_shape),
        terminated.reshape(-1) > 0.5,
        gamma=gamma,
    )
    buffer.rewards[:rows] = rewards.reshape(rows, -1)


def _demonstrated_transitions(
    demonstrations: Demonstrations, action_space: Any
) -> dict[str, np.ndarray]:
    """Every transition ``(o_t, a_t, o_{t+1})`` as SB3 stores its own steps.

    Raw observations, Box actions rescaled to [-1, 1], an episode's last step done and, where
    the episode was truncated rather than terminated, a time-out.
    """
    trajectory, time = demonstrations.observation_trajectory_index()
    lengths = demonstrations.lengths
    acting = time != lengths[trajectory]  # o_t with an action after it
    rows_of_actions = np.flatnonzero(acting)
    last_step = time[acting] == lengths[trajectory[acting]] - 1
    terminated = np.asarray(demonstrations.terminated, dtype=bool)[trajectory[acting]]
    truncated = np.asarray(demonstrations.truncated, dtype=bool)[trajectory[acting]]
    actions = np.asarray(demonstrations.actions, dtype=np.float64).reshape(len(rows_of_actions), -1)
    low, high = getattr(action_space, "low", None), getattr(action_space, "high", None)
    if low is not None and high is not None:
        actions = 2.0 * (actions - low.reshape(-1)) / (high.reshape(-1) - low.reshape(-1)) - 1.0
    return {
        "observations": demonstrations.observations[rows_of_actions],
        "next_observations": demonstrations.observations[rows_of_actions + 1],
        "actions": actions,
        "dones": (last_step & (terminated | truncated)).astype(np.float32),
        "timeouts": (last_step & truncated & ~terminated).astype(np.float32),
    }


def add_demonstrations_to_replay_buffer(
    buffer: Any, demonstrations: Demonstrations, action_space: Any
) -> int:
    """Store every demonstrated transition in an SB3 ``ReplayBuffer``, with zero rewards.

    Each ``(o_t, a_t, o_{t+1})`` is stored as the learner's own steps would be (raw
    observations; Box actions rescaled to [-1, 1] as SB3 stores them; an episode's last step
    done, and marked a time-out where the episode was truncated rather than terminated). Call
    :func:`relabel_replay_buffer` afterwards to give them ``w . phi``. Returns the number of
    buffer rows written.

    A buffer of ``n_envs`` columns takes ``n_envs`` transitions per row; a last, partial row is
    completed with the first transitions again, so that no slot holds stale data.

    Raises:
        ValueError: for a buffer without stored next observations, or one too small to hold
            the demonstrations.
    """
    require_stored_next_observations(buffer, "store demonstrations in")
    transitions = _demonstrated_transitions(demonstrations, action_space)
    n_transitions = len(transitions["actions"])
    n_envs = int(buffer.n_envs)
    rows = -(-n_transitions // n_envs)
    if rows > buffer.buffer_size:
        raise ValueError(
            f"the demonstrations' {n_transitions} transitions need {rows} rows of the replay "
            f"buffer ({n_envs} per row), which has {buffer.buffer_size}: raise buffer_size"
        )
    order = np.arange(rows * n_envs) % n_transitions  # a partial last row repeats the first
    positions = (buffer.pos + np.arange(rows)) % buffer.buffer_size
    shapes = {
        "observations": buffer.obs_shape,
        "next_observations": buffer.obs_shape,
        "actions": (buffer.action_dim,),
        "dones": (),
        "timeouts": (),
    }
    if not buffer.handle_timeout_termination:
        del shapes["timeouts"]
    for name, shape in shapes.items():
        getattr(buffer, name)[positions] = transitions[name][order].reshape(rows, n_envs, *shape)
    buffer.rewards[positions] = 0.0
    if buffer.pos + rows >= buffer.buffer_size:
        buffer.full = True
    buffer.pos = int((buffer.pos + rows) % buffer.buffer_size)
    return rows


@dataclass(frozen=True)
class ReplayBufferReuse:
    """What an off-policy learner's replay buffer becomes when ``w`` changes.

    Args:
        features, gamma: the reward ``w . phi`` (as the training environments'
            :class:`~apprenticeship.envs.wrappers.FeatureRewardWrapper` gives it).
        observation_shape: the training environments' observation shape.
        action_space: their action space (Box actions are stored rescaled to [-1, 1]).
        relabel: keep a warm-started learner's buffer with every reward recomputed for the new
            ``w``, instead of emptying it.
        demonstrations: transitions stored in every new or emptied buffer, with rewards under
            the current ``w`` (``None``: none).
    """

    features: FeatureMap
    gamma: float
    observation_shape: tuple[int, ...]
    action_space: Any
    relabel: bool = False
    demonstrations: Demonstrations | None = None

    def __post_init__(self) -> None:
        check_gamma(self.gamma)
        if self.demonstrations is not None and self.demonstrations.n_transitions == 0:
            raise ValueError("replay_demonstrations needs at least one transition")

    def relabel_rewards(self, buffer: Any, weights: np.ndarray) -> None:
        """Every stored reward recomputed under ``weights`` (:func:`relabel_replay_buffer`)."""
        relabel_replay_buffer(
            buffer,
            self.features,
            np.asarray(weights, dtype=np.float64),
            self.observation_shape,
            gamma=self.gamma,
        )

    def prepare(self, buffer: Any, weights: np.ndarray) -> None:
        """Make ``buffer`` ready to train on ``weights``.

        One that holds transitions (of an earlier ``w``) is relabelled, or emptied; an empty
        one (a new model's, also a pretrained one's) or an emptied one gets the
        demonstrations. ``buffer`` may be ``None`` (an on-policy learner): nothing happens.
        """
        if buffer is None:
            return
        if buffer.size() > 0 and self.relabel:
            self.relabel_rewards(buffer, weights)
            return
        buffer.reset()  # its rewards, if any, belong to the previous w
        if self.demonstrations is not None:
            add_demonstrations_to_replay_buffer(buffer, self.demonstrations, self.action_space)
            self.relabel_rewards(buffer, weights)
