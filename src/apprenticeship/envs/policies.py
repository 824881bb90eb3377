"""Policies over Gymnasium observations for the deep methods: ``policy(observations) -> actions``.

* :class:`FrozenPolicy`: a snapshot of a stable-baselines3 policy network (what the deep inner
  loop returns for each iteration and what network behavioural cloning fits), optionally with
  the :class:`ObservationNormalizer` it was trained behind;
* :class:`RandomPolicy`: uniformly random actions (the deep inner loop's ``pi_0``);
* :class:`EpisodeMixturePolicy`: the mixture of a deep run, one component drawn per episode
  (saved and rebuilt by :mod:`apprenticeship.envs.policy_files`).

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
    def from_scale(cls, mean: np.ndarray, scale: np.ndarray, clip: float) -> ObservationNormalizer:
        """The normaliser dividing by ``scale`` (``sqrt(var + epsilon)``, as stored)."""
        normalizer = cls(mean, np.zeros_like(np.asarray(mean, dtype=np.float64)), clip, 0.0)
        normalizer.scale = np.array(scale, dtype=np.float64)
        return normalizer

    @classmethod
    def of(cls, vec_normalize: Any) -> ObservationNormalizer:
        """A frozen copy of a ``VecNormalize``'s observation statistics."""
        statistics = vec_normalize.obs_rms
        return cls(statistics.mean, statistics.var, vec_normalize.clip_obs, vec_normalize.epsilon)

    def __call__(self, observations: np.ndarray) -> np.ndarray:
        """The observations standardised and clipped to ``[-clip, clip]``, as float32."""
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
        """The network's actions for a batch of observations (normalised first, if it was)."""
        if self.observation_normalizer is not None:
            observations = self.observation_normalizer(observations)
        actions, _ = self.network.predict(observations, deterministic=self.deterministic)
        return np.asarray(actions)

    def __repr__(self) -> str:
        return f"FrozenPolicy({type(self.network).__name__})"


def frozen_network_copy(network: Any) -> Any:
    """A new SB3 policy network of the same class and arguments, with equal weights.

    In evaluation mode. (``copy.deepcopy`` fails on SB3 policies whose tensors are not graph
    leaves.)
    """
    frozen = type(network)(**network._get_constructor_parameters())
    frozen.load_state_dict(network.state_dict())
    frozen.set_training_mode(False)
    return frozen


class RandomPolicy:
    """Uniformly random actions from an action space (the default ``pi_0``)."""

    def __init__(self, action_space: gym.Space[Any], seed: int) -> None:
        self.action_space = copy.deepcopy(action_space)
        self.seed = int(seed)
        self.action_space.seed(seed)

    def __call__(self, observations: np.ndarray) -> np.ndarray:
        """One uniformly random action per observation, from the action space's sampler."""
        return np.array([self.action_space.sample() for _ in range(len(observations))])

    def __repr__(self) -> str:
        return "RandomPolicy()"


class EpisodeMixturePolicy:
    """A mixture of batch policies that draws one component per episode.

    The policy the guarantee of the paper is about: with probability ``weights[i]`` an episode
    is driven from start to end by ``components[i]``. Call :meth:`start_episode` at every
    reset; ``policy(observations)`` then acts with the drawn component.
    """

    def __init__(self, components: Any, weights: Any) -> None:
        self.components = tuple(components)
        weights = np.asarray(weights, dtype=np.float64).reshape(-1)
        if weights.shape != (len(self.components),) or not len(self.components):
            raise ValueError(
                f"a mixture needs one weight per component: {len(self.components)} components, "
                f"{weights.size} weights"
            )
        if (weights < 0).any() or not np.isclose(weights.sum(), 1.0):
            raise ValueError("mixture weights must be >= 0 and sum to 1")
        self.weights = weights / weights.sum()
        self.current = int(np.argmax(self.weights))

    def start_episode(self, rng: np.random.Generator) -> int:
        """Draw the component of the next episode (returned, and kept as ``current``)."""
        self.current = int(rng.choice(len(self.components), p=self.weights))
        return self.current

    def __call__(self, observations: np.ndarray) -> np.ndarray:
        """The actions of the component drawn for the current episode."""
        return np.asarray(self.components[self.current](observations))

    def __repr__(self) -> str:
        return f"EpisodeMixturePolicy({len(self.components)} components)"


def action_log_likelihood(network: Any, observations: Any, actions: Any) -> Any:
    """The log-likelihood of each ``action`` given its ``observation`` under an SB3 policy.

    ``network`` is an ``ActorCriticPolicy`` (PPO's: categorical or Gaussian head, through its
    ``evaluate_actions``) or a ``SACPolicy`` (its actor's squashed Gaussian: the actions are
    scaled to ``[-1, 1]`` by the policy and kept ``1e-3`` inside the bounds, where ``atanh`` is
    finite). ``observations`` and ``actions`` are tensors (actions as the environment takes them:
    integer indices or float vectors). Returns a tensor of one log-likelihood per pair.
    """
    import torch

    if hasattr(network, "evaluate_actions"):
        _, log_probability, _ = network.evaluate_actions(observations, actions)
        return log_probability
    actor = getattr(network, "actor", None)
    if actor is None or not hasattr(actor, "get_action_dist_params"):
        raise TypeError(
            f"{type(network).__name__} has no actor whose likelihood can be fitted: use an "
            "ActorCriticPolicy (PPO) or a SACPolicy (SAC)"
        )
    low = torch.as_tensor(network.action_space.low, dtype=actions.dtype)
    high = torch.as_tensor(network.action_space.high, dtype=actions.dtype)
    scaled = (2.0 * (actions - low) / (high - low) - 1.0).clamp(-1.0 + 1e-3, 1.0 - 1e-3)
    mean, log_std, extra = actor.get_action_dist_params(observations)
    distribution = actor.action_dist.proba_distribution(mean, log_std, **extra)
    return distribution.log_prob(scaled)


#: DQfD's margin between a Q-network's value of the demonstrated action and of any other
#: (Hester et al., 2018, "Deep Q-learning from demonstrations": 0.8).
DEMONSTRATION_MARGIN = 0.8


def action_margin_loss(
    network: Any, observations: Any, actions: Any, margin: float = DEMONSTRATION_MARGIN
) -> Any:
    """DQfD's supervised large-margin loss of each (observation, action) pair, one per pair.

    Under an SB3 ``DQNPolicy`` the loss is ``max_a [Q(o, a) + margin [a != a_E]] - Q(o, a_E)``,
    which is 0 exactly when the demonstrated action's value exceeds every other's by ``margin``.
    Unlike a log-likelihood it does not push the values apart without bound, so
    temporal-difference learning can continue from them. Returns a tensor of one loss per pair.
    """
    import torch

    q_network = getattr(network, "q_net", None)
    if q_network is None:
        raise TypeError(
            f"{type(network).__name__} has no Q-network to fit a margin to: use a DQNPolicy"
        )
    q_values = q_network(observations)
    chosen = actions.reshape(-1, 1).long()
    penalties = torch.full_like(q_values, margin).scatter(1, chosen, 0.0)
    return (q_values + penalties).max(dim=1).values - q_values.gather(1, chosen).squeeze(1)


def demonstrated_pair_tensors(
    observations: np.ndarray, actions: np.ndarray, action_space: gym.Space[Any]
) -> tuple[Any, Any]:
    """(Observation, action) pairs as the tensors an SB3 policy's likelihood or margin takes.

    Observations become ``float32``; actions integer indices (``long``, one per pair) for a
    ``Discrete`` space, else ``float`` vectors (one row per pair).
    """
    import torch

    inputs = torch.as_tensor(np.asarray(observations, dtype=np.float32))
    targets = torch.as_tensor(np.array(actions))
    if isinstance(action_space, gym.spaces.Discrete):
        return inputs, targets.reshape(-1).long()
    return inputs, targets.reshape(len(targets), -1).float()


def fit_demonstrated_actions(
    network: Any,
    observations: np.ndarray,
    actions: np.ndarray,
    *,
    optimizer: Any,
    epochs: int,
    batch_size: int,
    rng: np.random.Generator,
) -> list[float]:
    """Fit an SB3 policy to (observation, action) pairs so that it acts as demonstrated.

    The one fitting loop of network behavioural cloning
    (:func:`~apprenticeship.baselines.cloning.behavioral_cloning_network`) and of the deep inner
    loop's pretraining (``pretrain_epochs``): ``epochs`` passes over the
    pairs in shuffled minibatches of ``batch_size``, each a step of ``optimizer`` on the mean
    loss per pair: the negative :func:`action_log_likelihood` for an actor (PPO, SAC), the
    :func:`action_margin_loss` for a Q-network (DQN, whose greedy action is then the
    demonstrated one). ``observations`` are the network's inputs (already normalised where the
    network expects that); ``actions`` integer indices (discrete) or vectors (continuous).
    Leaves the network in evaluation mode.

    Returns:
        The mean loss of the pairs during each epoch.
    """

    def loss_of(inputs: Any, targets: Any) -> Any:
        if hasattr(network, "q_net"):
            return action_margin_loss(network, inputs, targets)
        return -action_log_likelihood(network, inputs, targets)

    import torch

    inputs, targets = demonstrated_pair_tensors(observations, actions, network.action_space)
    losses = []
    network.set_training_mode(True)
    for _ in range(epochs):
        order = rng.permutation(len(targets))
        total = 0.0
        for start in range(0, len(order), batch_size):
            batch = torch.as_tensor(order[start : start + batch_size])
            loss = loss_of(inputs[batch], targets[batch]).mean()
            optimizer.zero_grad()
            loss.backward()
            optimizer.step()
            total += loss.item() * len(batch)
        losses.append(total / len(order))
    network.set_training_mode(False)
    return losses
