"""Behavioural cloning for Gymnasium environments: the floor the deep methods are compared with.

A stable-baselines3 ``ActorCriticPolicy`` (the network PPO would use) is fitted by maximum
likelihood to the demonstrated (observation, action) pairs, so discrete and continuous action
spaces are handled alike (categorical or Gaussian heads). It uses no environment steps. The
tabular baselines of the paper (mimic the expert, per-group frequencies) are in
:mod:`apprenticeship.baselines`.

By default it is run as a careful user would run it: Box observations are standardised with the
demonstrations' own mean and variance (a network fed MountainCar's raw velocity, within
``+-0.07``, barely sees it), and the number of epochs is chosen on held-out demonstrations
before the network is fitted to all of them.

Needs the ``deep`` extra (torch, stable-baselines3); imported only when used.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import gymnasium as gym
import numpy as np

from apprenticeship._validation import check_positive_int
from apprenticeship.data.demonstrations import Demonstrations
from apprenticeship.envs.policies import (
    FrozenPolicy,
    ObservationNormalizer,
    action_log_likelihood,
    demonstrated_pair_tensors,
    fit_demonstrated_actions,
)

#: ``VecNormalize``'s defaults, so a cloned network sees inputs on the scale PPO's would.
STANDARDISATION_CLIP = 10.0
STANDARDISATION_EPSILON = 1e-8


@dataclass(frozen=True)
class CloningLog:
    """How the fit went.

    Attributes:
        losses: the mean negative log-likelihood of the demonstrated actions during each epoch
            of the final fit (on every demonstration).
        validation_losses: when epochs were chosen on held-out demonstrations, the held-out
            mean negative log-likelihood after each epoch of the selection fit; else empty.
        epochs: the number of epochs of the final fit.
    """

    losses: list[float] = field(default_factory=list)
    validation_losses: list[float] = field(default_factory=list)
    epochs: int = 0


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


def demonstration_standardizer(
    demonstrations: Demonstrations, observation_space: gym.Space[Any]
) -> ObservationNormalizer | None:
    """The standardisation of observations by the demonstrations' own mean and variance.

    It uses ``VecNormalize``'s clip and epsilon; ``None`` for an ``observation_space`` that is
    not a flat ``Box`` (a ``Discrete`` observation is one-hot encoded by the network itself).
    """
    if not isinstance(observation_space, gym.spaces.Box) or len(observation_space.shape) != 1:
        return None
    observations = np.asarray(demonstrations.observations, dtype=np.float64)
    return ObservationNormalizer(
        observations.mean(axis=0),
        observations.var(axis=0),
        STANDARDISATION_CLIP,
        STANDARDISATION_EPSILON,
    )


def held_out_split(
    demonstrations: Demonstrations, fraction: float, rng: np.random.Generator
) -> tuple[np.ndarray, np.ndarray]:
    """Boolean masks over the demonstrated actions: (fitted, held out).

    Whole trajectories are held out (pairs of one trajectory are strongly correlated):
    ``max(1, round(fraction * n))`` of ``n >= 2`` trajectories, drawn by ``rng``. A single
    trajectory is split in time: its last ``fraction`` of actions are held out.
    """
    if not 0.0 < fraction < 1.0:
        raise ValueError(f"validation_fraction must be in (0, 1), got {fraction}")
    lengths = demonstrations.lengths
    trajectory = np.repeat(np.arange(len(lengths)), lengths)
    if len(lengths) >= 2:
        n_held = min(len(lengths) - 1, max(1, round(fraction * len(lengths))))
        held = np.zeros(len(lengths), dtype=bool)
        held[rng.choice(len(lengths), size=n_held, replace=False)] = True
        held_out = held[trajectory]
    else:
        n_actions = int(lengths[0])
        held_out = np.arange(n_actions) >= n_actions - max(1, round(fraction * n_actions))
    if held_out.all() or not held_out.any():
        raise ValueError(
            "too few demonstrated actions to hold some out for choosing the epochs: pass "
            "validation_fraction=None and a fixed number of epochs"
        )
    return ~held_out, held_out


def behavioral_cloning_network(
    demonstrations: Demonstrations,
    observation_space: gym.Space[Any],
    action_space: gym.Space[Any],
    *,
    epochs: int = 50,
    batch_size: int = 256,
    learning_rate: float = 3e-3,
    standardize: bool = True,
    validation_fraction: float | None = 0.2,
    seed: int = 0,
) -> CloningResult:
    """Fit a policy network to the demonstrations by maximum likelihood.

    Args:
        demonstrations: (observation, action) pairs; the last observation of each trajectory
            has no action and is not used.
        observation_space: the environment's observation space.
        action_space: the environment's action space.
        epochs: passes over the pairs (Adam, shuffled minibatches of ``batch_size``); with
            ``validation_fraction``, the most epochs the selection tries.
        batch_size: pairs per Adam step.
        learning_rate: Adam's step size.
        standardize: feed the network standardised observations (the demonstrations' mean and
            variance, see :func:`demonstration_standardizer`; ignored for non-``Box`` spaces).
            ``False`` feeds raw observations.
        validation_fraction: choose the number of epochs (1 to ``epochs``) with the lowest
            negative log-likelihood on this fraction of the demonstrations, held out
            (:func:`held_out_split`), then fit a new network to all of them for that many
            epochs. ``None`` fits all of them for ``epochs`` epochs.
        seed: seeds the network's initialisation, the split and the shuffling.

    Returns:
        A :class:`CloningResult`: the trained network as a
        :class:`~apprenticeship.envs.policies.FrozenPolicy` (deterministic: the most likely
        action; standardising its inputs itself) and the losses.

    Example:
        >>> import gymnasium as gym
        >>> from apprenticeship.envs.rollouts import record_demonstrations
        >>> env = gym.make("CartPole-v1")
        >>> demos = record_demonstrations(env, lambda o: int(o[2] + 0.5 * o[3] > 0), 2, seed=0)
        >>> cloned = behavioral_cloning_network(
        ...     demos, env.observation_space, env.action_space, epochs=5)
        >>> 1 <= cloned.log.epochs <= 5 and len(cloned.log.validation_losses) == 5
        True
    """
    import torch

    epochs = check_positive_int(epochs, "epochs")
    batch_size = check_positive_int(batch_size, "batch_size")
    if demonstrations.actions.shape[0] == 0:
        raise ValueError("behavioural cloning needs at least one demonstrated action")
    normalizer = (
        demonstration_standardizer(demonstrations, observation_space) if standardize else None
    )
    observations = demonstrations.acting_observations
    inputs = normalizer(observations) if normalizer is not None else observations
    actions = demonstrations.actions
    rng = np.random.default_rng(seed)

    def fit(mask: np.ndarray, n_epochs: int) -> tuple[Any, list[float]]:
        torch.manual_seed(seed)
        network = _new_network(observation_space, action_space, learning_rate)
        losses = fit_demonstrated_actions(
            network,
            inputs[mask],
            actions[mask],
            optimizer=network.optimizer,
            epochs=n_epochs,
            batch_size=batch_size,
            rng=np.random.default_rng(seed),
        )
        return network, losses

    validation_losses: list[float] = []
    if validation_fraction is not None:
        fitted, held_out = held_out_split(demonstrations, validation_fraction, rng)
        validation_losses = _held_out_losses(
            observation_space,
            action_space,
            learning_rate,
            (inputs[fitted], actions[fitted]),
            (inputs[held_out], actions[held_out]),
            epochs=epochs,
            batch_size=batch_size,
            seed=seed,
        )
        epochs = int(np.argmin(validation_losses)) + 1
    network, losses = fit(np.ones(len(actions), dtype=bool), epochs)
    policy = FrozenPolicy(network, observation_normalizer=normalizer)
    return CloningResult(policy, CloningLog(losses, validation_losses, epochs))


def _new_network(
    observation_space: gym.Space[Any], action_space: gym.Space[Any], learning_rate: float
) -> Any:
    from stable_baselines3.common.policies import ActorCriticPolicy

    return ActorCriticPolicy(observation_space, action_space, lr_schedule=lambda _: learning_rate)


def _held_out_losses(
    observation_space: gym.Space[Any],
    action_space: gym.Space[Any],
    learning_rate: float,
    fitted: tuple[np.ndarray, np.ndarray],
    held_out: tuple[np.ndarray, np.ndarray],
    *,
    epochs: int,
    batch_size: int,
    seed: int,
) -> list[float]:
    """The held-out mean negative log-likelihood after each of ``epochs`` epochs.

    A new network is fitted to ``fitted`` one epoch at a time, with the same shuffling stream.
    """
    import torch

    torch.manual_seed(seed)
    network = _new_network(observation_space, action_space, learning_rate)
    rng = np.random.default_rng(seed)
    held_inputs, held_actions = demonstrated_pair_tensors(*held_out, action_space)
    losses = []
    for _ in range(epochs):
        fit_demonstrated_actions(
            network,
            fitted[0],
            fitted[1],
            optimizer=network.optimizer,
            epochs=1,
            batch_size=batch_size,
            rng=rng,
        )
        with torch.no_grad():
            likelihood = action_log_likelihood(network, held_inputs, held_actions)
        losses.append(float(-likelihood.mean()))
    return losses
