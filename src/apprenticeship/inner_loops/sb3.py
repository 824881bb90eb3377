"""A deep-RL inner loop: stable-baselines3 on a Gymnasium environment with reward ``w . phi``.

Needs the ``deep`` extra (torch, stable-baselines3), imported only when this module is used.

Each :meth:`~StableBaselinesInnerLoop.best_response` sets the new weights in every
sub-environment's :class:`~apprenticeship.envs.wrappers.FeatureRewardWrapper`, trains for
``timesteps`` environment steps, and estimates the trained policy's ``mu`` by Monte Carlo
(deterministic actions, ``evaluation_episodes`` episodes of at most ``horizon`` steps, in fresh
environments). With ``warm_start=True`` the same model keeps training across outer iterations
(``reset_num_timesteps=False``, so its timestep counter accumulates); off-policy learners (SAC,
DQN) have their replay buffer emptied when the reward changes, since stored rewards belong to
the old ``w``. With ``warm_start=False`` every response trains a new model from scratch.

Each response is a deterministic function of the model, the weights and the call index: the
random generators are reseeded and the training episodes restarted at every call (so an episode
never spans two outer iterations). :meth:`~StableBaselinesInnerLoop.save_checkpoint` and
:meth:`~StableBaselinesInnerLoop.load_checkpoint` therefore let a killed run, resumed with the
outer loop's ``resume=``, repeat the uninterrupted history exactly.

The policies it returns are frozen copies (:class:`FrozenPolicy`) of the model's network at that
iteration, so later training does not change earlier responses.
"""

from __future__ import annotations

import copy
import json
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any, Literal

import gymnasium as gym
import numpy as np

from apprenticeship._validation import check_gamma, check_positive_int
from apprenticeship.envs.rollouts import monte_carlo_feature_expectations_env
from apprenticeship.envs.wrappers import FeatureRewardWrapper
from apprenticeship.features import FeatureMap
from apprenticeship.inner_loops.base import InnerLoopResponse

Learner = Literal["ppo", "sac", "dqn"]


class FrozenPolicy:
    """A snapshot of an SB3 policy network: ``policy(observations) -> actions``."""

    def __init__(self, network: Any, deterministic: bool = True) -> None:
        self.network = network
        self.deterministic = deterministic

    def __call__(self, observations: np.ndarray) -> np.ndarray:
        actions, _ = self.network.predict(observations, deterministic=self.deterministic)
        return np.asarray(actions)

    def __repr__(self) -> str:
        return f"FrozenPolicy({type(self.network).__name__})"


def _frozen_copy(network: Any) -> Any:
    """A new policy network of the same class and constructor arguments, with equal weights.

    (``copy.deepcopy`` fails on SB3 policies whose tensors are not graph leaves.)
    """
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


class StableBaselinesInnerLoop:
    """Best responses by PPO, SAC or DQN (stable-baselines3), optionally warm-started.

    Args:
        env_fn: makes one environment (its reward is replaced by ``w . phi``).
        features: the feature map ``phi`` of observations.
        learner: ``"ppo"`` (discrete or continuous actions), ``"sac"`` (continuous), ``"dqn"``.
        gamma: the discount of both the learner and ``mu``.
        n_envs: parallel environments for training (a ``DummyVecEnv``).
        timesteps: environment steps of training per outer iteration.
        warm_start: continue the previous model (see the module docstring).
        evaluation_episodes, horizon: the Monte Carlo estimate of ``mu``.
        seed: seeds the learner and the evaluation environments.
        learner_kwargs: passed to the SB3 constructor (e.g. ``n_steps``, ``learning_rate``).
    """

    def __init__(
        self,
        env_fn: Callable[[], gym.Env[Any, Any]],
        features: FeatureMap,
        *,
        learner: Learner = "ppo",
        gamma: float = 0.99,
        n_envs: int = 4,
        timesteps: int = 10_000,
        warm_start: bool = True,
        evaluation_episodes: int = 20,
        horizon: int = 500,
        seed: int = 0,
        learner_kwargs: dict[str, Any] | None = None,
    ) -> None:
        if learner not in ("ppo", "sac", "dqn"):
            raise ValueError(f"learner must be 'ppo', 'sac' or 'dqn', got {learner!r}")
        self.env_fn = env_fn
        self.features = features
        self.learner = learner
        self._gamma = check_gamma(gamma)
        self.n_envs = check_positive_int(n_envs, "n_envs")
        self.timesteps = check_positive_int(timesteps, "timesteps")
        self.warm_start = warm_start
        self.evaluation_episodes = check_positive_int(evaluation_episodes, "evaluation_episodes")
        self.horizon = check_positive_int(horizon, "horizon")
        self.seed = seed
        self.learner_kwargs = dict(learner_kwargs or {})
        self.model: Any = None
        self._calls = 0
        from stable_baselines3.common.env_util import make_vec_env

        self.training_envs = make_vec_env(
            lambda: FeatureRewardWrapper(env_fn(), features, gamma=self._gamma),
            n_envs=self.n_envs,
            seed=seed,
        )

    @property
    def n_features(self) -> int:
        return self.features.n_features

    @property
    def gamma(self) -> float:
        return self._gamma

    def initial_policy(self) -> RandomPolicy:
        return RandomPolicy(self.training_envs.action_space, self.seed)

    def evaluate(
        self, policy: Callable[[np.ndarray], np.ndarray], rng: np.random.Generator
    ) -> InnerLoopResponse[Callable[[np.ndarray], np.ndarray]]:
        start = time.perf_counter()
        estimate = monte_carlo_feature_expectations_env(
            [self.env_fn] * min(self.n_envs, self.evaluation_episodes),
            policy,
            self.features,
            gamma=self._gamma,
            n_episodes=self.evaluation_episodes,
            horizon=self.horizon,
            seed=self.seed + 1_000_003 * (self._calls + 1),
        )
        return InnerLoopResponse(
            policy,
            estimate.mean,
            {
                "mu_seconds": time.perf_counter() - start,
                "mu_max_standard_error": float(estimate.standard_error.max()),
            },
        )

    def best_response(
        self, weights: np.ndarray, rng: np.random.Generator
    ) -> InnerLoopResponse[Callable[[np.ndarray], np.ndarray]]:
        from stable_baselines3.common.utils import set_random_seed

        start = time.perf_counter()
        # Every call is a deterministic function of (model, weights, call index): reseed, and
        # restart the training episodes, so a run resumed from a checkpoint repeats exactly.
        set_random_seed(self.seed + self._calls)
        self.training_envs.seed(self.seed + self._calls)
        self.training_envs.env_method("set_weights", np.asarray(weights, dtype=np.float64))
        continuing = self.warm_start and self.model is not None
        if not continuing:
            self.model = self._new_model()
        else:
            if getattr(self.model, "replay_buffer", None) is not None:
                self.model.replay_buffer.reset()  # its rewards belong to the previous w
            self.model._last_obs = self.training_envs.reset()
            self.model._last_episode_starts = np.ones(self.n_envs, dtype=bool)
        self.model.learn(total_timesteps=self.timesteps, reset_num_timesteps=not continuing)
        self._calls += 1
        training_seconds = time.perf_counter() - start
        policy = FrozenPolicy(_frozen_copy(self.model.policy))
        response = self.evaluate(policy, rng)
        return InnerLoopResponse(
            policy,
            response.feature_expectations,
            {
                **response.statistics,
                "training_seconds": training_seconds,
                "environment_steps": float(self.timesteps),
                "model_timesteps": float(self.model.num_timesteps),
            },
        )

    def save_checkpoint(self, path: str | Path) -> None:
        """Save the model (weights, optimiser, timesteps) and the call count to ``path``."""
        folder = Path(path)
        folder.mkdir(parents=True, exist_ok=True)
        if self.model is not None:
            self.model.save(folder / "model.zip")
        (folder / "inner_loop.json").write_text(json.dumps({"calls": self._calls}))

    def load_checkpoint(self, path: str | Path) -> None:
        """Continue from :meth:`save_checkpoint`: the next response repeats the original run's."""
        from stable_baselines3 import DQN, PPO, SAC

        folder = Path(path)
        self._calls = int(json.loads((folder / "inner_loop.json").read_text())["calls"])
        if (folder / "model.zip").exists():
            algorithm: Any = {"ppo": PPO, "sac": SAC, "dqn": DQN}[self.learner]
            self.model = algorithm.load(folder / "model.zip", env=self.training_envs, device="cpu")

    def _new_model(self) -> Any:
        from stable_baselines3 import DQN, PPO, SAC

        algorithm = {"ppo": PPO, "sac": SAC, "dqn": DQN}[self.learner]
        return algorithm(
            "MlpPolicy",
            self.training_envs,
            gamma=self._gamma,
            seed=self.seed + self._calls,
            verbose=0,
            device="cpu",
            **self.learner_kwargs,
        )
