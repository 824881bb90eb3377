"""A deep-RL inner loop: stable-baselines3 on a Gymnasium environment with reward ``w . phi``.

Needs the ``deep`` extra (torch, stable-baselines3), imported only when this module is used.

Each :meth:`~StableBaselinesInnerLoop.best_response` sets the new weights in every
sub-environment's :class:`~apprenticeship.envs.wrappers.FeatureRewardWrapper`, trains for
``timesteps`` environment steps, and estimates the trained policy's ``mu`` by Monte Carlo
(deterministic actions, ``evaluation_episodes`` episodes of at most ``horizon`` steps, in fresh
environments). With ``warm_start=True`` the same model keeps training across outer iterations
(``reset_num_timesteps=False``, so its timestep counter accumulates); off-policy learners (SAC,
DQN) have their replay buffer emptied when the reward changes, since stored rewards belong to
the old ``w``; with ``relabel_replay_buffer=True`` they keep it instead and every stored
reward is recomputed for the new ``w`` (the reward is ``w . phi`` of the stored observations,
:func:`~apprenticeship.envs.feature_rewards`), so no transition is thrown away.
With ``reset_critic=True`` a warm start keeps the actor but gives the critic (PPO's value
network, SAC's Q-networks) fresh initial weights and restarts the optimiser, since the old
critic estimates returns of the old reward; it is off by default because the old critic is
usually a better start than a random one (``benchmarks/bench_deep.py`` measures both: on
CartPole the reset slowed learning a lot, on the highway it made no real difference). With
``warm_start=False`` every response trains a new model from scratch.

With ``normalize=True`` the training environments are wrapped in SB3's ``VecNormalize``
(observations and rewards). Its observation statistics carry over between warm-started
iterations (the observations do not depend on ``w``), but its reward statistics are reset
whenever ``w`` changes: they describe the returns of the previous reward. Frozen responses
normalise observations with the statistics of their own iteration.

``patience`` stops an iteration's training early once the mean training reward per step under
``w`` has not improved by ``min_improvement`` (relative to its scale) over ``patience``
consecutive windows of ``check_every`` environment steps; ``timesteps`` stays the budget.
The steps actually used are reported as the response's ``environment_steps``.

Three levers for sample efficiency and for an outer loop that does not react to noise
(issue 12; ``benchmarks/bench_deep.py`` measures each):

* ``pretrain=demonstrations``: every new model's policy is first fitted to the demonstrated
  (observation, action) pairs (the fitting loop of network behavioural cloning: PPO's and
  SAC's actor by maximum likelihood, DQN's Q-network by DQfD's large-margin loss), so
  ``pi_0`` is the cloned policy and warm starts continue from it;
* ``max_timesteps``: an iteration whose training reward under ``w`` is still climbing after
  ``timesteps`` steps goes on in chunks of ``check_every`` steps, up to the cap
  (:func:`train_adaptively`);
* ``max_evaluation_episodes`` with ``mu_standard_error_target``: Monte Carlo episodes are added
  until the standard error of the return ``w . mu`` reaches the target. Every response carries
  the per-feature standard error of its ``mu`` (``InnerLoopResponse.standard_error``), which
  the outer loop turns into the margin's standard error.

Each response is a deterministic function of the model, the weights and the call index: the
random generators are reseeded and the training episodes restarted at every call (so an episode
never spans two outer iterations). :meth:`~StableBaselinesInnerLoop.save_checkpoint` and
:meth:`~StableBaselinesInnerLoop.load_checkpoint` therefore let a killed run, resumed with the
outer loop's ``resume=``, repeat the uninterrupted history exactly.

The policies it returns are frozen copies
(:class:`~apprenticeship.envs.policies.FrozenPolicy`) of the model's network at that
iteration, so later training does not change earlier responses.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from apprenticeship._validation import check_gamma, check_positive_int, check_real
from apprenticeship.data.demonstrations import Demonstrations
from apprenticeship.data.storage import CommittedDirectory, DirectoryWriter
from apprenticeship.envs.policies import (
    FrozenPolicy,
    ObservationNormalizer,
    RandomPolicy,
    frozen_network_copy,
)
from apprenticeship.envs.rollouts import monte_carlo_feature_expectations_to_target
from apprenticeship.envs.wrappers import FeatureRewardWrapper
from apprenticeship.features import FeatureMap
from apprenticeship.inner_loops.base import InnerLoopResponse
from apprenticeship.inner_loops.sb3_checkpoint import (
    CHECKPOINT_KIND,
    CheckpointFormatError,
    restore_checkpoint,
    stage_checkpoint,
)
from apprenticeship.inner_loops.sb3_replay import ReplayBufferReuse, check_replay_options
from apprenticeship.inner_loops.sb3_training import (
    RewardPlateau,
    pretrain_policy,
    reinitialise_critic,
    train_adaptively,
)
from apprenticeship.type_aliases import SB3Algorithm

__all__ = [
    "CheckpointFormatError",
    "FrozenPolicy",
    "ObservationNormalizer",
    "RandomPolicy",
    "RewardPlateau",
    "SB3Algorithm",
    "StableBaselinesInnerLoop",
    "train_adaptively",
]

#: Deprecated alias of :data:`~apprenticeship.type_aliases.SB3Algorithm` (removed in the next
#: release).
Learner = SB3Algorithm


class StableBaselinesInnerLoop:
    """Best responses by PPO, SAC or DQN (stable-baselines3), optionally warm-started.

    Args:
        env_fn: makes one environment (its reward is replaced by ``w . phi``).
        features: the feature map ``phi`` of observations.
        learner: ``"ppo"`` (discrete or continuous actions), ``"sac"`` (continuous), ``"dqn"``.
        gamma: the discount of both the learner and ``mu``.
        n_envs: parallel environments for training (a ``DummyVecEnv``).
        timesteps: environment steps of training per outer iteration (PPO's rollout length
            ``n_steps`` defaults to the largest length of at most 2,048 such that whole
            rollouts fill ``timesteps // n_envs`` steps per environment).
        warm_start: continue the previous model (see the module docstring).
        evaluation_episodes, horizon: the Monte Carlo estimate of ``mu``.
        seed: seeds the learner and the evaluation environments.
        learner_kwargs: passed to the SB3 constructor (e.g. ``n_steps``, ``learning_rate``).
        reset_critic: on warm starts, re-initialise the critic (see the module docstring).
        normalize: wrap the training environments in ``VecNormalize`` (see the module
            docstring: reward statistics are reset for every new ``w``).
        patience, check_every, min_improvement: early stopping within an iteration (off when
            ``patience`` is None; see the module docstring).
        max_timesteps: with a value above ``timesteps``, an iteration that is still climbing
            after ``timesteps`` steps (its last window of ``check_every`` steps improved the
            mean training reward under ``w`` by ``min_improvement``) goes on in chunks of
            ``check_every`` steps while it climbs, up to ``max_timesteps`` (see
            :func:`train_adaptively`); ``None`` (default): exactly ``timesteps``.
        pretrain: demonstrations to fit the policy to before the first ``w``
            (:func:`~apprenticeship.inner_loops.sb3_training.pretrain_policy`: PPO's and SAC's
            actor by maximum likelihood, DQN's Q-network by a large margin for the
            demonstrated actions): every new model starts from them, :meth:`initial_policy` is
            the pretrained policy, and warm starts continue from it.
        pretrain_epochs, pretrain_learning_rate, pretrain_batch_size: that fit's passes over
            the pairs, Adam's step size (a fresh optimiser over the fitted network, so the
            learner's own optimiser state is untouched) and minibatch size.
        relabel_replay_buffer: on warm starts of SAC or DQN, keep the replay buffer and
            recompute its rewards for the new ``w`` instead of emptying it (see the module
            docstring); the buffer then also goes into checkpoints.
        replay_demonstrations: demonstrations whose transitions SAC or DQN find in every new
            replay buffer, beside their own steps (:func:`~apprenticeship.inner_loops.
            sb3_replay.add_demonstrations_to_replay_buffer`), with rewards ``w . phi`` for
            each ``w``: off-policy learning from the expert's own state-action pairs from the
            first update on. They are stored again whenever the buffer is emptied; with
            ``relabel_replay_buffer`` they stay while the buffer holds them (give it a
            ``buffer_size`` above the run's steps plus the demonstrated transitions).
        max_evaluation_episodes, mu_standard_error_target: as many Monte Carlo episodes as the
            margin needs: after ``evaluation_episodes``, more are run until the standard error
            of the return ``w . mu`` (exact, from the per-episode returns; for ``pi_0``, which
            answers no ``w``, the Euclidean norm of the per-feature standard errors, a bound
            for every unit ``w``) is at most ``mu_standard_error_target`` (in the units of
            ``mu``), or ``max_evaluation_episodes`` episodes have run. ``None`` (default):
            exactly ``evaluation_episodes``.
    """

    def __init__(
        self,
        env_fn: Callable[[], gym.Env[Any, Any]],
        features: FeatureMap,
        *,
        learner: SB3Algorithm = "ppo",
        gamma: float = 0.99,
        n_envs: int = 4,
        timesteps: int = 10_000,
        warm_start: bool = True,
        evaluation_episodes: int = 20,
        horizon: int = 500,
        seed: int = 0,
        learner_kwargs: dict[str, Any] | None = None,
        reset_critic: bool = False,
        normalize: bool = False,
        patience: int | None = None,
        check_every: int = 2_048,
        min_improvement: float = 0.01,
        max_timesteps: int | None = None,
        pretrain: Demonstrations | None = None,
        pretrain_epochs: int = 30,
        pretrain_learning_rate: float = 3e-3,
        pretrain_batch_size: int = 256,
        max_evaluation_episodes: int | None = None,
        mu_standard_error_target: float | None = None,
        relabel_replay_buffer: bool = False,
        replay_demonstrations: Demonstrations | None = None,
    ) -> None:
        if learner not in ("ppo", "sac", "dqn"):
            raise ValueError(f"learner must be 'ppo', 'sac' or 'dqn', got {learner!r}")
        check_replay_options(
            learner,
            learner_kwargs,
            relabel=relabel_replay_buffer,
            replay_demonstrations=replay_demonstrations is not None,
        )
        if pretrain is not None and pretrain.actions.shape[0] == 0:
            raise ValueError("pretrain needs demonstrations with at least one action")
        self.pretrain = pretrain
        self.pretrain_epochs = check_positive_int(pretrain_epochs, "pretrain_epochs")
        self.pretrain_learning_rate = check_real(
            pretrain_learning_rate, "pretrain_learning_rate", minimum=0, strict=True
        )
        self.pretrain_batch_size = check_positive_int(pretrain_batch_size, "pretrain_batch_size")
        #: The mean loss per epoch of the latest pretraining (negative log-likelihood, or
        #: DQN's margin loss).
        self.pretrain_losses: list[float] = []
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
        self.reset_critic = reset_critic
        self.normalize = normalize
        self.patience = None if patience is None else check_positive_int(patience, "patience")
        self.check_every = check_positive_int(check_every, "check_every")
        if not np.isfinite(min_improvement) or min_improvement < 0:
            raise ValueError(f"min_improvement must be >= 0, got {min_improvement}")
        self.min_improvement = float(min_improvement)
        self.max_timesteps = self.timesteps
        if max_timesteps is not None:
            self.max_timesteps = check_positive_int(max_timesteps, "max_timesteps")
            if self.max_timesteps < self.timesteps:
                raise ValueError(
                    f"max_timesteps ({max_timesteps}) must be >= timesteps ({timesteps}): it caps "
                    "the extended budget"
                )
        self.max_evaluation_episodes = self.evaluation_episodes
        self.mu_standard_error_target = None
        if max_evaluation_episodes is not None:
            self.max_evaluation_episodes = check_positive_int(
                max_evaluation_episodes, "max_evaluation_episodes"
            )
            if self.max_evaluation_episodes < self.evaluation_episodes:
                raise ValueError(
                    f"max_evaluation_episodes ({max_evaluation_episodes}) must be >= "
                    f"evaluation_episodes ({evaluation_episodes})"
                )
            if mu_standard_error_target is None:
                raise ValueError(
                    "max_evaluation_episodes needs mu_standard_error_target (the standard error "
                    "of w . mu to reach, in the units of mu; e.g. eps / 2)"
                )
        if mu_standard_error_target is not None:
            self.mu_standard_error_target = check_real(
                mu_standard_error_target, "mu_standard_error_target", minimum=0
            )
        self.model: Any = None
        #: The call count at which the current model was built (it seeds the model).
        self.model_built_at = 0
        self._calls = 0
        from stable_baselines3.common.env_util import make_vec_env
        from stable_baselines3.common.vec_env import VecNormalize

        self.training_envs: Any = make_vec_env(
            lambda: FeatureRewardWrapper(env_fn(), features, gamma=self._gamma),
            n_envs=self.n_envs,
            seed=seed,
        )
        # Observations are normalised only where VecNormalize can (Box spaces).
        self._normalize_observations = normalize and isinstance(
            self.training_envs.observation_space, gym.spaces.Box
        )
        if normalize:
            self.training_envs = VecNormalize(
                self.training_envs, norm_obs=self._normalize_observations, gamma=self._gamma
            )
        self.replay_buffer_reuse = ReplayBufferReuse(
            features,
            self._gamma,
            self.training_envs.observation_space.shape,
            self.training_envs.action_space,
            relabel=bool(relabel_replay_buffer),
            demonstrations=replay_demonstrations,
        )

    @property
    def relabel_replay_buffer(self) -> bool:
        """Whether a warm start keeps the replay buffer, relabelled (the constructor's option)."""
        return self.replay_buffer_reuse.relabel

    @property
    def replay_demonstrations(self) -> Demonstrations | None:
        """The demonstrations stored in every new or emptied replay buffer (or ``None``)."""
        return self.replay_buffer_reuse.demonstrations

    @property
    def n_features(self) -> int:
        return self.features.n_features

    @property
    def gamma(self) -> float:
        return self._gamma

    def initial_policy(self) -> Callable[[np.ndarray], np.ndarray]:
        """Uniformly random actions; with ``pretrain``, the policy fitted to the
        demonstrations (the model warm starts then continue)."""
        if self.pretrain is None:
            return RandomPolicy(self.training_envs.action_space, self.seed)
        if self.model is None:
            if self.normalize:
                self._reset_reward_statistics(observations_too=True)
            self.model = self._start_model(self._calls)
        return self._frozen_policy()

    def evaluate(
        self, policy: Callable[[np.ndarray], np.ndarray], rng: np.random.Generator
    ) -> InnerLoopResponse[Callable[[np.ndarray], np.ndarray]]:
        return self._evaluate(policy, None)

    def _evaluate(
        self, policy: Callable[[np.ndarray], np.ndarray], weights: np.ndarray | None
    ) -> InnerLoopResponse[Callable[[np.ndarray], np.ndarray]]:
        """``mu(policy)`` by Monte Carlo, in batches until the standard error the margin needs
        is reached (see ``max_evaluation_episodes``)."""
        start = time.perf_counter()
        estimate, error = monte_carlo_feature_expectations_to_target(
            self.env_fn,
            policy,
            self.features,
            gamma=self._gamma,
            n_envs=self.n_envs,
            n_episodes=self.evaluation_episodes,
            max_episodes=self.max_evaluation_episodes,
            standard_error_target=self.mu_standard_error_target,
            weights=weights,
            horizon=self.horizon,
            seed=self.seed + 1_000_003 * (self._calls + 1),
        )
        statistics = {
            "mu_seconds": time.perf_counter() - start,
            "mu_max_standard_error": float(estimate.standard_error.max()),
            "mu_episodes": float(estimate.n_episodes),
        }
        if weights is not None:
            statistics["return_on_w"] = float(estimate.mean @ weights)
            statistics["return_standard_error"] = error
        return InnerLoopResponse(policy, estimate.mean, statistics, estimate.standard_error)

    def _frozen_policy(self) -> FrozenPolicy:
        return FrozenPolicy(
            frozen_network_copy(self.model.policy),
            observation_normalizer=(
                ObservationNormalizer.of(self.training_envs)
                if self._normalize_observations
                else None
            ),
        )

    def _start_model(self, at_call: int) -> Any:
        """A new model (:meth:`new_model`), fitted to ``pretrain`` where given. With observation
        normalisation the statistics start from the demonstrations' observations, so that
        the fitted actor sees the inputs training will give it."""
        model = self.new_model(at_call)
        if self.pretrain is None:
            return model
        self.pretrain_losses = pretrain_policy(
            model,
            self.pretrain,
            learner=self.learner,
            normalizer=self.training_envs if self._normalize_observations else None,
            epochs=self.pretrain_epochs,
            learning_rate=self.pretrain_learning_rate,
            batch_size=self.pretrain_batch_size,
            rng=np.random.default_rng(self.seed + at_call),
        )
        return model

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
        if self.normalize:
            self._reset_reward_statistics(observations_too=not continuing)
        if not continuing:
            self.model = self._start_model(self._calls)
        self.replay_buffer_reuse.prepare(getattr(self.model, "replay_buffer", None), weights)
        if continuing:
            if self.reset_critic:
                reinitialise_critic(self.model, self.learner)
            self.model._last_obs = self.training_envs.reset()
            self.model._last_episode_starts = np.ones(self.n_envs, dtype=bool)
        timesteps_before = self.model.num_timesteps if continuing else 0
        adaptive = self.max_timesteps > self.timesteps
        callback = (
            RewardPlateau(
                self.patience,
                self.check_every,
                self.min_improvement,
                self.training_envs if self.normalize else None,
            )
            if self.patience is not None or adaptive
            else None
        )
        first_call = [not continuing]

        def learn(steps: int) -> None:
            self.model.learn(
                total_timesteps=steps, reset_num_timesteps=first_call[0], callback=callback
            )
            first_call[0] = False

        extensions = 0
        if callback is None:
            learn(self.timesteps)
        else:
            extensions = train_adaptively(
                learn,
                callback,
                lambda: int(self.model.num_timesteps - timesteps_before),
                timesteps=self.timesteps,
                max_timesteps=self.max_timesteps,
                chunk=self.check_every,
            )
        self._calls += 1
        training_seconds = time.perf_counter() - start
        policy = self._frozen_policy()
        response = self._evaluate(policy, np.asarray(weights, dtype=np.float64))
        return InnerLoopResponse(
            policy,
            response.feature_expectations,
            {
                **response.statistics,
                "training_seconds": training_seconds,
                "environment_steps": float(self.model.num_timesteps - timesteps_before),
                "model_timesteps": float(self.model.num_timesteps),
                "stopped_early": float(bool(callback is not None and callback.stopped_early)),
                "extensions": float(extensions),
            },
            response.standard_error,
        )

    def relabel_rewards(self, weights: np.ndarray) -> None:
        """Recompute every reward in the model's replay buffer as the training environments'
        :class:`~apprenticeship.envs.wrappers.FeatureRewardWrapper` would give it under
        ``weights`` (:func:`~apprenticeship.inner_loops.sb3_replay.relabel_replay_buffer`)."""
        self.replay_buffer_reuse.relabel_rewards(self.model.replay_buffer, weights)

    def _reset_reward_statistics(self, observations_too: bool) -> None:
        """Forget ``VecNormalize``'s return statistics (and, for a new model, its observation
        statistics): they were gathered under the previous ``w``."""
        from stable_baselines3.common.running_mean_std import RunningMeanStd

        self.training_envs.ret_rms = RunningMeanStd(shape=())
        self.training_envs.returns = np.zeros(self.n_envs)
        if observations_too and self._normalize_observations:
            self.training_envs.obs_rms = RunningMeanStd(
                shape=self.training_envs.observation_space.shape
            )

    def save_checkpoint(self, path: str | Path) -> None:
        """Save the model's tensors and counters, the normalisation statistics and the call
        count to ``path``, committed under one manifest; nothing in it needs pickle (see
        :mod:`apprenticeship.inner_loops.sb3_checkpoint`)."""
        writer = DirectoryWriter(path, CHECKPOINT_KIND)
        self.stage_checkpoint(writer)
        writer.commit()

    def stage_checkpoint(self, writer: DirectoryWriter, prefix: str = "") -> None:
        """Stage the checkpoint's files in ``writer`` under ``prefix`` (e.g. ``"inner/"``)."""
        stage_checkpoint(self, writer, prefix)

    def load_checkpoint(self, path: str | Path, *, calls: int | None = None) -> None:
        """Continue from :meth:`save_checkpoint`: the next response repeats the original run's.

        Rebuilds the model from this loop's own settings and loads only arrays into it (no
        pickle). ``calls``, when given, must equal the checkpoint's call count.

        Raises:
            CheckpointFormatError: (a ``ValueError``) if the checkpoint is missing, damaged,
                or does not fit this loop.
        """
        committed = CommittedDirectory.open(path, CHECKPOINT_KIND, error=CheckpointFormatError)
        self.restore_checkpoint(committed, calls=calls)

    def restore_checkpoint(
        self, committed: CommittedDirectory, prefix: str = "", *, calls: int | None = None
    ) -> None:
        """Restore from files staged by :meth:`stage_checkpoint` in a committed directory."""
        restore_checkpoint(self, committed, prefix, calls)

    @property
    def calls(self) -> int:
        """How many best responses this loop has computed (restored from a checkpoint)."""
        return self._calls

    @calls.setter
    def calls(self, value: int) -> None:
        self._calls = check_positive_int(value, "calls", minimum=0)

    def new_model(self, at_call: int) -> Any:
        """A fresh SB3 model of this loop's settings, seeded as it is at call ``at_call``."""
        from stable_baselines3 import DQN, PPO, SAC

        self.model_built_at = at_call

        algorithm = {"ppo": PPO, "sac": SAC, "dqn": DQN}[self.learner]
        options = dict(self.learner_kwargs)
        if self.learner == "ppo" and "n_steps" not in options:
            # PPO trains on whole rollouts of n_steps per environment: keep one rollout within
            # the per-iteration budget (SB3's default of 2,048 would overshoot small budgets).
            per_env = max(self.timesteps // self.n_envs, 8)
            rollouts = -(-per_env // 2_048)  # whole rollouts of at most 2,048 steps
            options["n_steps"] = max(per_env // rollouts, 8)
            options.setdefault("batch_size", min(64, options["n_steps"] * self.n_envs))
        return algorithm(
            "MlpPolicy",
            self.training_envs,
            gamma=self._gamma,
            seed=self.seed + at_call,
            verbose=0,
            device="cpu",
            **options,
        )
