"""Training helpers over a stable-baselines3 model, for the deep inner loop.

For :class:`~apprenticeship.inner_loops.sb3.StableBaselinesInnerLoop`: the adaptive step budget
(:class:`RewardPlateau`, :func:`train_adaptively`), a fresh critic for a warm-started actor
(:func:`reinitialise_critic`) and a policy fitted to demonstrations (:func:`pretrain_policy`). The
replay buffer's handling for a new ``w`` is in :mod:`~apprenticeship.inner_loops.sb3_replay`.

Nothing here imports stable-baselines3, and torch only inside :func:`pretrain_policy`: the
functions work on the model objects they are given.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np

from apprenticeship.data.demonstrations import Demonstrations
from apprenticeship.envs.policies import fit_demonstrated_actions


class RewardPlateau:
    """An SB3 callback that ends training once the mean reward per step stops improving.

    It is the callable form ``callback(locals, globals) -> bool``. Training ends once the mean
    reward per step has not improved by ``min_improvement`` (relative to its scale) over
    ``patience`` consecutive windows of ``check_every`` steps (never, with ``patience=None``);
    it also tells :func:`train_adaptively` whether the reward is still climbing.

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
        """Count the step's rewards; at the end of a window, decide whether training goes on.

        Returns ``False`` (SB3's stop) once the reward has plateaued for ``patience``
        windows.
        """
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
        """Whether training should go on: the latest window improved on all earlier ones.

        By ``min_improvement``, and at least two windows have finished.
        """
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
    """Train ``timesteps`` steps, then ``chunk`` more at a time while ``trend`` is climbing.

    Up to ``max_timesteps`` in all; returns the number of extensions.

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


def reinitialise_critic(model: Any, learner: str) -> None:
    """Fresh critic weights and optimiser for a PPO or SAC ``model``; the actor keeps its own.

    The weights come from a new policy of the same constructor arguments. DQN has no separate
    critic (nothing changes).
    """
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


def pretrain_policy(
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
    """Fit a ``model``'s policy to the demonstrated pairs and return the mean loss per epoch.

    The pairs are (observation, action); fitting is
    :func:`~apprenticeship.envs.policies.fit_demonstrated_actions` with a fresh Adam optimiser,
    so the learner's own optimiser state is untouched. PPO's and SAC's actor are fitted by
    maximum likelihood; DQN's Q-network by DQfD's large-margin loss
    (:func:`~apprenticeship.envs.policies.action_margin_loss`: the greedy action is the
    demonstrated one), its target network then set equal to it.

    ``normalizer``, a ``VecNormalize`` or ``None``: its observation statistics are first
    updated with the demonstrations' observations, which the policy then sees normalised, as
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
    parameters = {
        "sac": lambda: policy.actor.parameters(),
        "dqn": lambda: policy.q_net.parameters(),
    }.get(learner, policy.parameters)()
    optimizer = torch.optim.Adam(parameters, lr=learning_rate)
    losses = fit_demonstrated_actions(
        policy,
        observations,
        demonstrations.actions,
        optimizer=optimizer,
        epochs=epochs,
        batch_size=batch_size,
        rng=rng,
    )
    if learner == "dqn":
        policy.q_net_target.load_state_dict(policy.q_net.state_dict())
    return losses


def ppo_rollout(timesteps: int, n_envs: int, batch_size: int | None = None) -> tuple[int, int]:
    """PPO's ``n_steps`` per environment and mini-batch size for a budget of ``timesteps``.

    Whole rollouts of at most 2,048 steps per environment fit in ``timesteps // n_envs`` steps
    (SB3's default of 2,048 would overshoot small budgets), and each rollout of
    ``n_steps * n_envs`` transitions is a whole number of mini-batches (``batch_size``, default
    64 or the rollout if smaller), so SB3 never trains on a truncated one (and never warns).

    Example:
        >>> ppo_rollout(10_000, 4)  # 1,250 steps would leave 5,000 % 64 = 8 over
        (1248, 64)
        >>> ppo_rollout(100, 1), ppo_rollout(40, 1), ppo_rollout(3_000, 3, batch_size=100)
        ((64, 64), (40, 40), (1000, 100))
    """
    per_env = max(timesteps // n_envs, 8)
    rollouts = -(-per_env // 2_048)  # whole rollouts of at most 2,048 steps
    n_steps = max(per_env // rollouts, 8)
    batch = min(64, n_steps * n_envs) if batch_size is None else int(batch_size)
    step = batch // math.gcd(batch, n_envs)  # n_steps * n_envs is a multiple of batch
    if n_steps >= step:
        n_steps -= n_steps % step
    elif batch_size is None:
        batch = n_steps * n_envs
    return n_steps, batch
