"""Behavioural cloning for Gymnasium environments: the floor the deep methods are compared with.

A stable-baselines3 ``ActorCriticPolicy`` (the network PPO would use) is fitted by maximum
likelihood to the demonstrated (observation, action) pairs, so discrete and continuous action
spaces are handled alike (categorical or Gaussian heads). It uses no environment steps. The
tabular baselines of the paper (mimic the expert, per-group frequencies) are in
:mod:`apprenticeship.baselines`.

Needs the ``deep`` extra (torch, stable-baselines3); imported only when used.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import gymnasium as gym
import numpy as np

from apprenticeship._validation import check_positive_int
from apprenticeship.data.demonstrations import Demonstrations
from apprenticeship.envs.policies import FrozenPolicy, fit_demonstrated_actions


@dataclass(frozen=True)
class CloningLog:
    """The mean negative log-likelihood of the demonstrated actions after each epoch."""

    losses: list[float] = field(default_factory=list)


@dataclass(frozen=True)
class CloningResult:
    """What :func:`behavioral_cloning_network` returns: the fitted policy and its losses."""

    policy: FrozenPolicy
    log: CloningLog

    def __post_init__(self) -> None:
        if not isinstance(self.policy, FrozenPolicy):
            raise TypeError(f"policy must be a FrozenPolicy, got {type(self.policy)}")
        if not isinstance(self.log, CloningLog):
            raise TypeError(f"log must be a CloningLog, got {type(self.log)}")


def behavioral_cloning_network(
    demonstrations: Demonstrations,
    observation_space: gym.Space[Any],
    action_space: gym.Space[Any],
    *,
    epochs: int = 50,
    batch_size: int = 256,
    learning_rate: float = 3e-3,
    seed: int = 0,
) -> CloningResult:
    """Fit a policy network to the demonstrations by maximum likelihood.

    Args:
        demonstrations: (observation, action) pairs; the last observation of each trajectory
            has no action and is not used.
        observation_space, action_space: the environment's spaces.
        epochs: passes over the pairs (Adam, shuffled minibatches of ``batch_size``).
        learning_rate: Adam's step size.
        seed: seeds the network's initialisation and the shuffling.

    Returns:
        A :class:`CloningResult`: the trained network as a
        :class:`~apprenticeship.envs.policies.FrozenPolicy` (deterministic: the most likely
        action) and the per-epoch losses.

    Example:
        >>> import gymnasium as gym
        >>> from apprenticeship.envs.rollouts import record_demonstrations
        >>> env = gym.make("CartPole-v1")
        >>> demos = record_demonstrations(env, lambda o: int(o[2] + 0.5 * o[3] > 0), 2, seed=0)
        >>> cloned = behavioral_cloning_network(
        ...     demos, env.observation_space, env.action_space, epochs=5)
        >>> bool(cloned.log.losses[-1] < cloned.log.losses[0])
        True
    """
    import torch
    from stable_baselines3.common.policies import ActorCriticPolicy

    epochs = check_positive_int(epochs, "epochs")
    batch_size = check_positive_int(batch_size, "batch_size")
    if demonstrations.actions.shape[0] == 0:
        raise ValueError("behavioural cloning needs at least one demonstrated action")
    torch.manual_seed(seed)
    network = ActorCriticPolicy(
        observation_space, action_space, lr_schedule=lambda _: learning_rate
    )
    losses = fit_demonstrated_actions(
        network,
        demonstrations.acting_observations,
        demonstrations.actions,
        optimizer=network.optimizer,
        epochs=epochs,
        batch_size=batch_size,
        rng=np.random.default_rng(seed),
    )
    return CloningResult(FrozenPolicy(network), CloningLog(losses))
