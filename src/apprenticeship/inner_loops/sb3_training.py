"""Training helpers over a stable-baselines3 model, for
:class:`~apprenticeship.inner_loops.sb3.StableBaselinesInnerLoop`: the adaptive step budget
(:class:`RewardPlateau`, :func:`train_adaptively`), a replay buffer relabelled for a new ``w``
(:func:`relabel_replay_buffer`), demonstrated transitions stored in a replay buffer
(:func:`add_demonstrations_to_replay_buffer`), a fresh critic for a warm-started actor
(:func:`reinitialise_critic`) and an actor fitted to demonstrations (:func:`pretrain_actor`).

Nothing here imports stable-baselines3, and torch only inside :func:`pretrain_actor`: the
functions work on the model objects they are given.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from apprenticeship.demonstrations import Demonstrations
from apprenticeship.envs.wrappers import feature_rewards
from apprenticeship.features import FeatureMap
from apprenticeship.network_policies import fit_action_likelihood


class RewardPlateau:
    """An SB3 callback (the callable form ``callback(locals, globals) -> bool``) that ends
    training once the mean reward per step has not improved by ``min_improvement`` (relative
    to its scale) over ``patience`` consecutive windows of ``check_every`` steps (never, with
    ``patience=None``), and tells :func:`train_adaptively` whether the reward is still climbing.

    ``normalized``, a ``VecNormalize`` or ``None``, gives the rewards before normalisation.
    """

    def __init__(
        self, patience: int | None, check_every: int, min_improvement: float, normalized: Any
    ) -> None:
        self.patience = patience
        self.check_every = check_every
        self.min_improvement = min_improvement
        self.normalized = normalized
        self.window_total = 0.0
        self.window_steps = 0
        self.best = -np.inf
        self.stale = 0
        self.stopped_early = False
        #: The mean reward per step of every finished window, in order.
        self.window_means: list[float] = []
        #: Whether the latest finished window improved on every earlier one.
        self.improved = False

    def __call__(self, local_variables: dict[str, Any], global_variables: dict[str, Any]) -> bool:
        rewards = (
            self.normalized.get_original_reward()
            if self.normalized is not None
            else np.asarray(local_variables["rewards"])
        )
        self.window_total += float(np.sum(rewards))
        self.window_steps += len(rewards)
        if self.window_steps < self.check_every:
            return True
        mean = self.window_total / self.window_steps
        self.window_total, self.window_steps = 0.0, 0
        self.window_means.append(mean)
        # The first window always counts as an improvement (before it, the best is -inf).
        self.improved = not self.window_means[:-1] or mean > self.best + (
            self.min_improvement * max(abs(self.best), 1e-12)
        )
        if self.improved:
            self.best, self.stale = mean, 0
            return True
        self.stale += 1
        self.stopped_early = self.patience is not None and self.stale >= self.patience
        return not self.stopped_early

    @property
    def climbing(self) -> bool:
        """Whether training should go on: the latest window improved on all earlier ones by
        ``min_improvement`` (and at least two windows have finished)."""
        return len(self.window_means) >= 2 and self.improved and not self.stopped_early


def train_adaptively(
    learn: Callable[[int], None],
    trend: RewardPlateau,
    steps_used: Callable[[], int],
    *,
    timesteps: int,
    max_timesteps: int,
    chunk: int,
) -> int:
    """Train ``timesteps`` steps, then ``chunk`` more at a time while ``trend`` is still
    climbing, up to ``max_timesteps`` in all; return the number of extensions.

    ``learn(n)`` trains ``n`` more steps (feeding ``trend``, an SB3 callback);
    ``steps_used()`` counts the steps trained so far in this iteration (a learner may overshoot
    ``n``: PPO trains in whole rollouts). Stops as soon as ``trend`` stops early on a plateau.
    """
    learn(timesteps)
    extensions = 0
    while trend.climbing and steps_used() + chunk <= max_timesteps:
        learn(chunk)
        extensions += 1
    return extensions


def relabel_replay_buffer(
    buffer: Any,
    features: FeatureMap,
    weights: np.ndarray,
    observation_shape: tuple[int, ...],
    *,
    gamma: float,
) -> None:
    """Recompute every reward stored in an SB3 ``ReplayBuffer`` as ``w . phi`` under
    ``weights``, as :class:`~apprenticeship.envs.wrappers.FeatureRewardWrapper` would give it
    (:func:`~apprenticeship.envs.wrappers.feature_rewards` of the stored observations, next
    observations and terminations; the buffer stores raw observations, also behind
    ``VecNormalize``).

    Raises:
        ValueError: for a buffer without stored next observations (a dict observation space,
            or ``optimize_memory_usage``).
    """
    if getattr(buffer, "next_observations", None) is None or isinstance(buffer.observations, dict):
        raise ValueError(
            f"cannot relabel a {type(buffer).__name__}: relabel_replay_buffer needs SB3's "
            "ReplayBuffer with stored next observations (Box or Discrete observations, no "
            "optimize_memory_usage)"
        )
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


def add_demonstrations_to_replay_buffer(
    buffer: Any, demonstrations: Demonstrations, action_space: Any
) -> int:
    """Store every demonstrated transition ``(o_t, a_t, o_{t+1})`` in an SB3 ``ReplayBuffer``
    as the learner's own steps would be stored (raw observations; Box actions rescaled to
    [-1, 1] as SB3 stores them; an episode's last step done, and marked a time-out where the
    episode was truncated rather than terminated), with zero rewards: call
    :func:`relabel_replay_buffer` afterwards to give them ``w . phi``. Return the number of
    buffer rows written.

    A buffer of ``n_envs`` columns takes ``n_envs`` transitions per row; a last, partial row is
    completed with the first transitions again, so that no slot holds stale data.

    Raises:
        ValueError: for a buffer without stored next observations, or one too small to hold
            the demonstrations.
    """
    if getattr(buffer, "next_observations", None) is None or isinstance(buffer.observations, dict):
        raise ValueError(
            f"cannot store demonstrations in a {type(buffer).__name__}: it needs SB3's "
            "ReplayBuffer with stored next observations (Box or Discrete observations, no "
            "optimize_memory_usage)"
        )
    trajectory, time = demonstrations.observation_trajectory_index()
    lengths = demonstrations.lengths
    acting = time != lengths[trajectory]  # o_t with an action after it
    rows_of_actions = np.flatnonzero(acting)
    observations = demonstrations.observations[rows_of_actions]
    next_observations = demonstrations.observations[rows_of_actions + 1]
    last_step = time[acting] == lengths[trajectory[acting]] - 1
    terminated = np.asarray(demonstrations.terminated, dtype=bool)[trajectory[acting]]
    truncated = np.asarray(demonstrations.truncated, dtype=bool)[trajectory[acting]]
    dones = last_step & (terminated | truncated)
    timeouts = last_step & truncated & ~terminated
    actions = np.asarray(demonstrations.actions, dtype=np.float64)
    low, high = getattr(action_space, "low", None), getattr(action_space, "high", None)
    if low is not None and high is not None:  # a Box: SB3 stores actions scaled to [-1, 1]
        actions = (
            2.0
            * (actions.reshape(len(actions), -1) - low.reshape(-1))
            / (high.reshape(-1) - low.reshape(-1))
            - 1.0
        )
    n_transitions = len(actions)
    n_envs = int(buffer.n_envs)
    rows = -(-n_transitions // n_envs)
    if rows > buffer.buffer_size:
        raise ValueError(
            f"the demonstrations' {n_transitions} transitions need {rows} rows of the replay "
            f"buffer ({n_envs} per row), which has {buffer.buffer_size}: raise buffer_size"
        )
    order = np.arange(rows * n_envs) % n_transitions  # a partial last row repeats the first
    positions = (buffer.pos + np.arange(rows)) % buffer.buffer_size

    def table(values: np.ndarray, shape: tuple[int, ...]) -> np.ndarray:
        return values[order].reshape(rows, n_envs, *shape)

    observation_shape = buffer.obs_shape
    buffer.observations[positions] = table(observations, observation_shape)
    buffer.next_observations[positions] = table(next_observations, observation_shape)
    buffer.actions[positions] = table(actions.reshape(n_transitions, -1), (buffer.action_dim,))
    buffer.rewards[positions] = 0.0
    buffer.dones[positions] = table(dones.astype(np.float32), ())
    if buffer.handle_timeout_termination:
        buffer.timeouts[positions] = table(timeouts.astype(np.float32), ())
    if buffer.pos + rows >= buffer.buffer_size:
        buffer.full = True
    buffer.pos = int((buffer.pos + rows) % buffer.buffer_size)
    return rows


def reinitialise_critic(model: Any, learner: str) -> None:
    """Fresh critic weights (from a new policy of the same constructor arguments) and a fresh
    optimiser for a PPO or SAC ``model``; the actor keeps its weights. DQN has no separate
    critic (nothing changes)."""
    policy = model.policy
    fresh = type(policy)(**policy._get_constructor_parameters())
    if learner == "ppo":
        policy.mlp_extractor.value_net.load_state_dict(fresh.mlp_extractor.value_net.state_dict())
        policy.value_net.load_state_dict(fresh.value_net.state_dict())
        policy.optimizer = policy.optimizer_class(
            policy.parameters(), lr=model.lr_schedule(1.0), **policy.optimizer_kwargs
        )
    elif learner == "sac":
        policy.critic.load_state_dict(fresh.critic.state_dict())
        policy.critic_target.load_state_dict(fresh.critic.state_dict())
        policy.critic.optimizer = policy.optimizer_class(
            policy.critic.parameters(), lr=model.lr_schedule(1.0), **policy.optimizer_kwargs
        )


def pretrain_actor(
    model: Any,
    demonstrations: Demonstrations,
    *,
    learner: str,
    normalizer: Any,
    epochs: int,
    learning_rate: float,
    batch_size: int,
    rng: np.random.Generator,
) -> list[float]:
    """Fit a PPO or SAC ``model``'s actor to the demonstrated (observation, action) pairs by
    maximum likelihood (:func:`~apprenticeship.network_policies.fit_action_likelihood`, with a
    fresh Adam optimiser, so the learner's own optimiser state is untouched); return the mean
    negative log-likelihood per epoch.

    ``normalizer``, a ``VecNormalize`` or ``None``: its observation statistics are first
    updated with the demonstrations' observations, which the actor then sees normalised, as
    training will give them.
    """
    import torch

    observations = np.asarray(demonstrations.acting_observations, dtype=np.float64)
    if normalizer is not None:
        statistics = normalizer.obs_rms
        flat = observations.reshape(len(observations), *statistics.mean.shape)
        statistics.update(flat)
        observations = normalizer.normalize_obs(flat)
    policy = model.policy
    parameters = policy.actor.parameters() if learner == "sac" else policy.parameters()
    optimizer = torch.optim.Adam(parameters, lr=learning_rate)
    return fit_action_likelihood(
        policy,
        observations,
        demonstrations.actions,
        optimizer=optimizer,
        epochs=epochs,
        batch_size=batch_size,
        rng=rng,
    )
