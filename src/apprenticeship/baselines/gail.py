"""GAIL (Ho & Ermon 2016) on torch and stable-baselines3's PPO, without the ``imitation`` package.

A discriminator ``D(s, a)`` (an MLP) learns to tell expert pairs (label 1) from the learner's
(label 0) by logistic loss, optionally with a gradient penalty on interpolated inputs; PPO is
trained on the reward ``-log(1 - D(s, a))``, supplied by a vector-environment wrapper that scores
each step's (observation, action). Rounds alternate: PPO collects and learns for ``steps`` steps,
then the discriminator takes ``discriminator_steps`` updates on expert pairs against PPO's latest
rollout. Each round logs the discriminator's accuracy and the learner's mean environment return.

Inputs are encoded as stable-baselines3's policies see them (``preprocess_obs``, without image
scaling): ``Discrete`` observations and actions one-hot, ``MultiDiscrete`` ones one-hot per
component, ``Box`` ones as floats, then flattened.

Needs the ``deep`` extra: unlike most modules, this one imports stable-baselines3 (and torch)
on import, since its reward wrapper is a ``VecEnvWrapper``; only the deep code paths import it.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import gymnasium as gym
import numpy as np
from stable_baselines3.common.vec_env import VecEnv, VecEnvWrapper

from apprenticeship._validation import callback_stops
from apprenticeship.data.demonstrations import Demonstrations


def encode(values: np.ndarray, space: gym.Space[Any]) -> np.ndarray:
    """Rows of ``values`` as SB3's ``preprocess_obs`` encodes them, flattened: shape ``(n, d)``.

    One-hot for ``Discrete`` spaces, floats for ``Box``; no image scaling.
    """
    import torch
    from stable_baselines3.common.preprocessing import preprocess_obs

    array = np.asarray(values)
    if isinstance(space, gym.spaces.Discrete):  # preprocess_obs assumes start = 0
        array = array.reshape(-1).astype(np.int64) - space.start
    encoded = preprocess_obs(torch.as_tensor(array), space, normalize_images=False)
    if not isinstance(encoded, torch.Tensor):
        raise TypeError(f"GAIL encodes array spaces only, got {space}")
    return np.asarray(encoded.reshape(array.shape[0], -1).numpy(), dtype=np.float32)


def expert_pairs(
    demonstrations: Demonstrations, observation_space: gym.Space[Any], action_space: gym.Space[Any]
) -> np.ndarray:
    """Encoded (observation, action) inputs of every demonstrated transition."""
    observations = demonstrations.acting_observations
    return np.concatenate(
        [encode(observations, observation_space), encode(demonstrations.actions, action_space)], 1
    )


class Discriminator:
    """``D(s, a) = sigmoid(MLP([s, a]))`` with its optimiser (torch, imported lazily)."""

    def __init__(
        self,
        input_size: int,
        *,
        hidden: int = 64,
        learning_rate: float = 1e-3,
        gradient_penalty: float = 0.0,
        seed: int = 0,
    ) -> None:
        import torch

        torch.manual_seed(seed)
        self.torch = torch
        self.network = torch.nn.Sequential(
            torch.nn.Linear(input_size, hidden),
            torch.nn.Tanh(),
            torch.nn.Linear(hidden, hidden),
            torch.nn.Tanh(),
            torch.nn.Linear(hidden, 1),
        )
        self.optimizer = torch.optim.Adam(self.network.parameters(), lr=learning_rate)
        self.gradient_penalty = float(gradient_penalty)

    def logits(self, inputs: np.ndarray) -> Any:
        """The discriminator's logits for rows of ``inputs`` (a torch tensor, shape ``(n,)``)."""
        return self.network(self.torch.as_tensor(inputs, dtype=self.torch.float32)).squeeze(-1)

    def probability(self, inputs: np.ndarray) -> np.ndarray:
        """``D(s, a)``: the probability that each pair is the expert's."""
        with self.torch.no_grad():
            return self.torch.sigmoid(self.logits(inputs)).numpy()

    def reward(self, inputs: np.ndarray) -> np.ndarray:
        """GAIL's learner reward ``-log(1 - D(s, a))`` (computed stably from the logits)."""
        with self.torch.no_grad():
            return self.torch.nn.functional.softplus(self.logits(inputs)).numpy()

    def update(self, expert: np.ndarray, learner: np.ndarray) -> dict[str, float]:
        """One logistic-loss step (plus the optional gradient penalty); returns loss, accuracy."""
        torch = self.torch
        expert_t = torch.as_tensor(expert, dtype=torch.float32)
        learner_t = torch.as_tensor(learner, dtype=torch.float32)
        logits = self.network(torch.cat([expert_t, learner_t])).squeeze(-1)
        labels = torch.cat([torch.ones(len(expert_t)), torch.zeros(len(learner_t))])
        loss = torch.nn.functional.binary_cross_entropy_with_logits(logits, labels)
        if self.gradient_penalty > 0:
            size = min(len(expert_t), len(learner_t))
            mix = torch.rand(size, 1)
            points = (mix * expert_t[:size] + (1 - mix) * learner_t[:size]).requires_grad_(True)
            (gradient,) = torch.autograd.grad(self.network(points).sum(), points, create_graph=True)
            loss = loss + self.gradient_penalty * ((gradient.norm(dim=1) - 1) ** 2).mean()
        self.optimizer.zero_grad()
        loss.backward()
        self.optimizer.step()
        accuracy = ((logits > 0).float() == labels).float().mean()
        return {"loss": float(loss.detach()), "accuracy": float(accuracy)}


@dataclass
class GailLog:
    """Per round: discriminator accuracy on the last batch, learner's mean return, steps."""

    discriminator_accuracy: list[float] = field(default_factory=list)
    learner_return: list[float] = field(default_factory=list)
    environment_steps: list[int] = field(default_factory=list)


@dataclass(frozen=True, eq=False)
class GailRound:
    """One round of :func:`gail`, as its ``callback`` sees it.

    Attributes:
        round: the round's number (1 for the first).
        discriminator_accuracy: the discriminator's accuracy on its last batch.
        learner_return: the learner's mean environment return after the round.
        environment_steps: PPO's environment steps so far.
        model: the PPO model (trained through this round).
    """

    round: int
    discriminator_accuracy: float
    learner_return: float
    environment_steps: int
    model: Any


#: Called after every round of :func:`gail`; returning ``True`` stops the training there.
GailCallback = Callable[[GailRound], bool | None]


@dataclass(frozen=True, eq=False)
class GailResult:
    """What :func:`gail` returns: the trained model, the discriminator and the log.

    ``model`` is the trained PPO model (``model.policy`` acts; ``model.save`` stores it);
    ``log`` has one entry per round.
    """

    model: Any
    discriminator: Discriminator
    log: GailLog

    def __post_init__(self) -> None:
        if not isinstance(self.discriminator, Discriminator):
            raise TypeError(
                f"discriminator must be a Discriminator, got {type(self.discriminator)}"
            )
        if not isinstance(self.log, GailLog):
            raise TypeError(f"log must be a GailLog, got {type(self.log)}")


class DiscriminatorReward(VecEnvWrapper):
    """Replaces a vector environment's rewards by ``-log(1 - D(s, a))`` of each step.

    ``D`` sees each step's (observation, action); the environment's own reward is kept in
    ``infos[i]["env_reward"]``.
    """

    def __init__(
        self,
        venv: VecEnv,
        discriminator: Discriminator,
        observation_space: gym.Space[Any],
        action_space: gym.Space[Any],
    ) -> None:
        super().__init__(venv)
        self.discriminator = discriminator
        self.pair_spaces = (observation_space, action_space)
        self.last: Any = None
        self.actions: np.ndarray = np.empty(0)

    def reset(self) -> Any:
        """Reset the wrapped environments and remember their observations."""
        self.last = self.venv.reset()
        return self.last

    def step_async(self, actions: np.ndarray) -> None:
        """Send ``actions`` to the wrapped environments and remember them."""
        self.actions = actions
        self.venv.step_async(actions)

    def step_wait(self) -> Any:
        """Step the wrapped environments, rewarding each pair by the discriminator.

        Each (observation, action) pair gets ``-log(1 - D(s, a))``; the environment's own
        reward goes into ``infos[i]["env_reward"]``.
        """
        observations, rewards, dones, infos = self.venv.step_wait()
        observation_space, action_space = self.pair_spaces
        pairs = np.concatenate(
            [encode(self.last, observation_space), encode(self.actions, action_space)], 1
        )
        for info, reward in zip(infos, rewards, strict=True):
            info["env_reward"] = float(reward)
        self.last = observations
        return observations, self.discriminator.reward(pairs), dones, infos


def gail(
    env_fn: Callable[[], gym.Env[Any, Any]],
    demonstrations: Demonstrations,
    *,
    rounds: int = 10,
    steps: int = 2048,
    n_envs: int = 4,
    discriminator_steps: int = 10,
    batch_size: int = 256,
    gradient_penalty: float = 0.0,
    entropy_bonus: float = 0.0,
    gamma: float = 0.99,
    seed: int = 0,
    ppo_kwargs: dict[str, Any] | None = None,
    callback: GailCallback | None = None,
) -> GailResult:
    """Train a PPO learner by GAIL; returns the PPO model, the discriminator and the log.

    ``entropy_bonus`` is PPO's entropy coefficient; ``gradient_penalty`` weights the
    discriminator's gradient penalty. ``callback`` is called after every round with its
    :class:`GailRound`; returning ``True`` stops the training there (the result is then that
    of a run of as many ``rounds``).
    """
    from stable_baselines3 import PPO
    from stable_baselines3.common.env_util import make_vec_env

    probe = env_fn()
    observation_space, action_space = probe.observation_space, probe.action_space
    probe.close()
    expert = expert_pairs(demonstrations, observation_space, action_space)
    discriminator = Discriminator(expert.shape[1], gradient_penalty=gradient_penalty, seed=seed)
    rng = np.random.default_rng(seed)
    envs = DiscriminatorReward(
        make_vec_env(env_fn, n_envs=n_envs, seed=seed),
        discriminator,
        observation_space,
        action_space,
    )
    options = {"n_steps": max(steps // n_envs, 8), "ent_coef": entropy_bonus, **(ppo_kwargs or {})}
    model = PPO("MlpPolicy", envs, gamma=gamma, seed=seed, verbose=0, device="cpu", **options)
    log = GailLog()
    for number in range(1, rounds + 1):
        model.learn(total_timesteps=steps, reset_num_timesteps=False)
        buffer = model.rollout_buffer
        count = buffer.buffer_size * buffer.n_envs  # (flattened after training)
        learner = np.concatenate(
            [
                encode(buffer.observations.reshape(count, -1), observation_space),
                encode(buffer.actions.reshape(count, -1), action_space),
            ],
            1,
        )
        result: dict[str, float] = {}
        for _ in range(discriminator_steps):
            expert_batch = expert[rng.integers(len(expert), size=batch_size)]
            learner_batch = learner[rng.integers(len(learner), size=batch_size)]
            result = discriminator.update(expert_batch, learner_batch)
        log.discriminator_accuracy.append(result.get("accuracy", float("nan")))
        log.learner_return.append(_mean_return(model, env_fn, seed))
        log.environment_steps.append(int(model.num_timesteps))
        if callback is not None:
            shown = GailRound(
                number,
                log.discriminator_accuracy[-1],
                log.learner_return[-1],
                log.environment_steps[-1],
                model,
            )
            if callback_stops(callback(shown)):
                break
    return GailResult(model, discriminator, log)


def _mean_return(model: Any, env_fn: Callable[[], gym.Env[Any, Any]], seed: int) -> float:
    """The learner's undiscounted environment return over 5 episodes (deterministic actions).

    Not SB3's ``evaluate_policy``, which would change the logged numbers: it seeds only the
    first reset (here episode ``i`` starts from ``reset(seed=seed + i)``), sums the vector
    environment's float32 rewards (here full-precision floats) and prefers a ``Monitor``'s
    rounded episode returns.
    """
    env = env_fn()
    totals = []
    for episode in range(5):
        observation, _ = env.reset(seed=seed + episode)
        total, done = 0.0, False
        while not done:
            action, _ = model.predict(observation, deterministic=True)
            if isinstance(env.action_space, gym.spaces.Discrete):
                action = int(action)  # toy-text environments index dicts by the action
            observation, reward, terminated, truncated, _ = env.step(action)
            total += float(reward)
            done = terminated or truncated
        totals.append(total)
    env.close()
    return float(np.mean(totals))
