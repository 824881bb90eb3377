"""A deep-RL inner loop: stable-baselines3 on a Gymnasium environment with reward ``w . phi``.

Needs the ``deep`` extra (torch, stable-baselines3), imported only when this module is used.
What it trains and measures with is one
:class:`~apprenticeship.inner_loops.sb3_settings.StableBaselinesSettings` (the names below are
its fields).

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
(``benchmarks/bench_deep.py`` measures each):

* ``pretrain_epochs > 0`` (with ``demonstrations=``): every new model's policy is first
  fitted to the demonstrated (observation, action) pairs (the fitting loop of network
  behavioural cloning: PPO's and SAC's actor by maximum likelihood, DQN's Q-network by DQfD's
  large-margin loss), so ``pi_0`` is the cloned policy and warm starts continue from it;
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
import warnings
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

import gymnasium as gym
import numpy as np

from apprenticeship._validation import check_gamma, check_positive_int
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
from apprenticeship.errors import ApprenticeshipDeprecationWarning
from apprenticeship.features import FeatureMap
from apprenticeship.inner_loops.base import InnerLoopResponse
from apprenticeship.inner_loops.sb3_checkpoint import (
    CHECKPOINT_KIND,
    CheckpointFormatError,
    restore_checkpoint,
    stage_checkpoint,
)
from apprenticeship.inner_loops.sb3_replay import ReplayBufferReuse
from apprenticeship.inner_loops.sb3_settings import (
    StableBaselinesSettings,
    settings_from_keywords,
)
from apprenticeship.inner_loops.sb3_training import (
    RewardPlateau,
    ppo_rollout,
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
    "StableBaselinesSettings",
    "settings_from_keywords",
    "train_adaptively",
]

#: Deprecated alias of :data:`~apprenticeship.type_aliases.SB3Algorithm` (removed in the next
#: release).
Learner = SB3Algorithm

#: The settings still readable (and writable) as attributes of the loop, deprecated.
_DELEGATED = frozenset(StableBaselinesSettings.field_names()) - {
    "relabel_replay_buffer",
    "replay_demonstrations",
}


def _warn_attribute(name: str) -> None:
    warnings.warn(
        f"StableBaselinesInnerLoop.{name} is deprecated: use .settings.{name} (and "
        f"dataclasses.replace(inner.settings, {name}=...) to change it)",
        ApprenticeshipDeprecationWarning,
        stacklevel=3,
    )


class StableBaselinesInnerLoop:
    """Best responses by PPO, SAC or DQN (stable-baselines3), optionally warm-started.

    Args:
        env_fn: makes one environment (its reward is replaced by ``w . phi``).
        features: the feature map ``phi`` of observations.
        settings: how to train and measure (:class:`~apprenticeship.inner_loops.sb3_settings.
            StableBaselinesSettings`; default: its defaults).
        gamma: the discount of both the learner and ``mu`` (the run's, shared with the outer
            loop).
        seed: seeds the learner and the evaluation environments.
        demonstrations: the expert's (observation, action) pairs, for
            ``settings.pretrain_epochs > 0`` (every new model's policy is first fitted to them:
            :meth:`initial_policy` is the fitted policy, and warm starts continue from it) and
            ``settings.replay_demonstrations`` (SAC or DQN find their transitions in every new
            replay buffer, rewarded ``w . phi`` for each ``w``; with
            ``relabel_replay_buffer`` they stay while the buffer holds them, so give it a
            ``buffer_size`` above the run's steps plus the demonstrated transitions).
        **keywords: deprecated: the settings as keywords (``learner=``, ``timesteps=``, ...;
            ``pretrain=`` and ``replay_demonstrations=`` as demonstrations), as before the
            settings had a class.
    """

    def __init__(
        self,
        env_fn: Callable[[], gym.Env[Any, Any]],
        features: FeatureMap,
        settings: StableBaselinesSettings | None = None,
        *,
        gamma: float = 0.99,
        seed: int = 0,
        demonstrations: Demonstrations | None = None,
        **keywords: Any,
    ) -> None:
        if keywords:
            if settings is not None or demonstrations is not None:
                raise TypeError(
                    "give settings= (and demonstrations=) or the deprecated keyword settings "
                    f"({', '.join(sorted(keywords))}), not both"
                )
            warnings.warn(
                "StableBaselinesInnerLoop's keyword settings are deprecated: pass "
                "settings=StableBaselinesSettings(...) (and demonstrations= to pretrain or "
                "replay them)",
                ApprenticeshipDeprecationWarning,
                stacklevel=2,
            )
            settings, demonstrations = settings_from_keywords(keywords)
        settings = StableBaselinesSettings() if settings is None else settings
        if not isinstance(settings, StableBaselinesSettings):
            raise TypeError(
                f"settings must be a StableBaselinesSettings, got {type(settings).__name__}"
            )
        if settings.uses_demonstrations and demonstrations is None:
            raise ValueError(
                "pretrain_epochs > 0 and replay_demonstrations need the demonstrations: pass "
                "demonstrations="
            )
        fitted = demonstrations if settings.pretrain else None
        if fitted is not None and fitted.actions.shape[0] == 0:
            raise ValueError("pretrain needs demonstrations with at least one action")
        #: What this loop trains and measures with (replace it, validated, to change a setting).
        self.settings = settings
        #: The demonstrations every new model is fitted to first (or ``None``).
        self.pretrain_demonstrations = fitted
        #: The mean loss per epoch of the latest pretraining (negative log-likelihood, or
        #: DQN's margin loss).
        self.pretrain_losses: list[float] = []
        self.env_fn = env_fn
        self.features = features
        self._gamma = check_gamma(gamma)
        self.seed = seed
        self.model: Any = None
        #: The call count at which the current model was built (it seeds the model).
        self.model_built_at = 0
        self._calls = 0
        from stable_baselines3.common.env_util import make_vec_env
        from stable_baselines3.common.vec_env import VecNormalize

        self.training_envs: Any = make_vec_env(
            lambda: FeatureRewardWrapper(env_fn(), features, gamma=self._gamma),
            n_envs=settings.n_envs,
            seed=seed,
        )
        check_action_space(settings.learner, self.training_envs.action_space)
        # Observations are normalised only where VecNormalize can (Box spaces).
        self._normalize_observations = settings.normalize and isinstance(
            self.training_envs.observation_space, gym.spaces.Box
        )
        if settings.normalize:
            self.training_envs = VecNormalize(
                self.training_envs, norm_obs=self._normalize_observations, gamma=self._gamma
            )
            if not self._normalize_observations:
                from stable_baselines3.common.running_mean_std import RunningMeanStd

                # VecNormalize keeps no observation statistics without norm_obs; unused ones
                # give the checkpoint (which saves and restores both) the same fields always.
                self.training_envs.obs_rms = RunningMeanStd(
                    shape=self.training_envs.observation_space.shape
                )
        self.replay_buffer_reuse = ReplayBufferReuse(
            features,
            self._gamma,
            self.training_envs.observation_space.shape,
            self.training_envs.action_space,
            relabel=settings.relabel_replay_buffer,
            demonstrations=demonstrations if settings.replay_demonstrations else None,
        )

    if not TYPE_CHECKING:
        # Deprecated: the settings read and written as attributes of the loop
        # (``inner.timesteps``); a write replaces ``settings``, validated.
        def __getattr__(self, name: str) -> Any:
            if name in _DELEGATED:
                _warn_attribute(name)
                return getattr(self.__dict__["settings"], name)
            raise AttributeError(f"{type(self).__name__!r} object has no attribute {name!r}")

        def __setattr__(self, name: str, value: Any) -> None:
            if name in _DELEGATED:
                _warn_attribute(name)
                value, name = replace(self.settings, **{name: value}), "settings"
            object.__setattr__(self, name, value)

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
        """The number of features of the feature map."""
        return self.features.n_features

    @property
    def gamma(self) -> float:
        """The discount of ``mu`` and of the learner."""
        return self._gamma

    def initial_policy(self) -> Callable[[np.ndarray], np.ndarray]:
        """``pi_0``: uniformly random actions, or with ``pretrain`` the fitted policy.

        With ``pretrain`` it is the policy fitted to the demonstrations (the model warm
        starts then continue).
        """
        if self.pretrain_demonstrations is None:
            return RandomPolicy(self.training_envs.action_space, self.seed)
        if self.model is None:
            if self.settings.normalize:
                self._reset_reward_statistics(observations_too=True)
            self.model = self._start_model(self._calls)
        return self._frozen_policy()

    def evaluate(
        self, policy: Callable[[np.ndarray], np.ndarray], rng: np.random.Generator
    ) -> InnerLoopResponse[Callable[[np.ndarray], np.ndarray]]:
        """``mu(policy)`` by Monte Carlo on the evaluation environments (``rng`` is not used)."""
        return self._evaluate(policy, None)

    def _evaluate(
        self, policy: Callable[[np.ndarray], np.ndarray], weights: np.ndarray | None
    ) -> InnerLoopResponse[Callable[[np.ndarray], np.ndarray]]:
        """``mu(policy)`` by Monte Carlo, in batches until the margin's standard error is reached.

        See ``max_evaluation_episodes``.
        """
        start = time.perf_counter()
        estimate, error = monte_carlo_feature_expectations_to_target(
            self.env_fn,
            policy,
            self.features,
            gamma=self._gamma,
            n_envs=self.settings.n_envs,
            n_episodes=self.settings.evaluation_episodes,
            max_episodes=self.settings.episode_cap,
            standard_error_target=self.settings.mu_standard_error_target,
            weights=weights,
            horizon=self.settings.horizon,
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
        """A new model (:meth:`new_model`), fitted to ``pretrain`` where given.

        With observation normalisation the statistics start from the demonstrations'
        observations, so that the fitted actor sees the inputs training will give it.
        """
        model = self.new_model(at_call)
        if self.pretrain_demonstrations is None:
            return model
        self.pretrain_losses = pretrain_policy(
            model,
            self.pretrain_demonstrations,
            learner=self.settings.learner,
            normalizer=self.training_envs if self._normalize_observations else None,
            epochs=self.settings.pretrain_epochs,
            learning_rate=self.settings.pretrain_learning_rate,
            batch_size=self.settings.pretrain_batch_size,
            rng=np.random.default_rng(self.seed + at_call),
        )
        return model

    def best_response(
        self, weights: np.ndarray, rng: np.random.Generator
    ) -> InnerLoopResponse[Callable[[np.ndarray], np.ndarray]]:
        """Train the learner on ``R = weights . phi``; its policy with its Monte Carlo ``mu``.

        Each call is a deterministic function of the model, ``weights`` and the call index,
        so a run resumed from a checkpoint repeats exactly; ``rng`` is not used.
        """
        from stable_baselines3.common.utils import set_random_seed

        start = time.perf_counter()
        # Every call is a deterministic function of (model, weights, call index): reseed, and
        # restart the training episodes, so a run resumed from a checkpoint repeats exactly.
        set_random_seed(self.seed + self._calls)
        self.training_envs.seed(self.seed + self._calls)
        self.training_envs.env_method("set_weights", np.asarray(weights, dtype=np.float64))
        continuing = self.settings.warm_start and self.model is not None
        if self.settings.normalize:
            self._reset_reward_statistics(observations_too=not continuing)
        if not continuing:
            self.model = self._start_model(self._calls)
        self.replay_buffer_reuse.prepare(getattr(self.model, "replay_buffer", None), weights)
        if continuing:
            if self.settings.reset_critic:
                reinitialise_critic(self.model, self.settings.learner)
            self.model._last_obs = self.training_envs.reset()
            self.model._last_episode_starts = np.ones(self.settings.n_envs, dtype=bool)
        timesteps_before = self.model.num_timesteps if continuing else 0
        adaptive = self.settings.timestep_cap > self.settings.timesteps
        callback = (
            RewardPlateau(
                self.settings.patience,
                self.settings.check_every,
                self.settings.min_improvement,
                self.training_envs if self.settings.normalize else None,
            )
            if self.settings.patience is not None or adaptive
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
            learn(self.settings.timesteps)
        else:
            extensions = train_adaptively(
                learn,
                callback,
                lambda: int(self.model.num_timesteps - timesteps_before),
                timesteps=self.settings.timesteps,
                max_timesteps=self.settings.timestep_cap,
                chunk=self.settings.check_every,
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
        """Recompute every reward in the model's replay buffer under ``weights``.

        As the training environments'
        :class:`~apprenticeship.envs.wrappers.FeatureRewardWrapper` would give it
        (:func:`~apprenticeship.inner_loops.sb3_replay.relabel_replay_buffer`).
        """
        self.replay_buffer_reuse.relabel_rewards(self.model.replay_buffer, weights)

    def _reset_reward_statistics(self, observations_too: bool) -> None:
        """Forget ``VecNormalize``'s return statistics: they were gathered under the previous ``w``.

        For a new model, its observation statistics too.
        """
        from stable_baselines3.common.running_mean_std import RunningMeanStd

        self.training_envs.ret_rms = RunningMeanStd(shape=())
        self.training_envs.returns = np.zeros(self.settings.n_envs)
        if observations_too and self._normalize_observations:
            self.training_envs.obs_rms = RunningMeanStd(
                shape=self.training_envs.observation_space.shape
            )

    def save_checkpoint(self, path: str | Path) -> None:
        """Save the model, the normalisation statistics and the call count to ``path``.

        The model's tensors and counters are committed under one manifest; nothing in it
        needs pickle (see :mod:`apprenticeship.inner_loops.sb3_checkpoint`).
        """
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

        algorithm = {"ppo": PPO, "sac": SAC, "dqn": DQN}[self.settings.learner]
        options = dict(self.settings.learner_kwargs)
        if self.settings.learner == "ppo" and "n_steps" not in options:
            # Whole rollouts within the per-iteration budget, each whole mini-batches.
            options["n_steps"], options["batch_size"] = ppo_rollout(
                self.settings.timesteps, self.settings.n_envs, options.get("batch_size")
            )
        return algorithm(
            "MlpPolicy",
            self.training_envs,
            gamma=self._gamma,
            seed=self.seed + at_call,
            verbose=0,
            device="cpu",
            **options,
        )


def check_action_space(learner: str, space: Any) -> None:
    """Refuse a learner that cannot act in ``space`` (SB3 would fail an assertion).

    SAC needs continuous (``Box``) actions, DQN discrete (``Discrete``) ones; PPO takes either.
    """
    needs = {"sac": (gym.spaces.Box, "continuous (Box)"), "dqn": (gym.spaces.Discrete, "Discrete")}
    if learner in needs and not isinstance(space, needs[learner][0]):
        other = "dqn or ppo" if learner == "sac" else "sac or ppo"
        raise ValueError(
            f"the {learner} learner needs {needs[learner][1]} actions, but the environment's "
            f"action space is {space}; use {other} (--inner) for this environment"
        )
