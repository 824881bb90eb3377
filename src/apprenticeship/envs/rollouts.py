"""Demonstrations and Monte Carlo feature expectations from Gymnasium environments.

:func:`monte_carlo_feature_expectations_env` runs vectorised rollouts and handles both autoreset
conventions: Gymnasium's *next-step* autoreset (the step after an episode ends returns the reset
observation and ignores the action) and *same-step* autoreset, as in stable-baselines3 (the step
that ends an episode already returns the reset observation; the last one is in
``info["final_obs"]``). Each sub-environment contributes the same number of complete episodes,
so short episodes are not over-represented.

Conventions are the library's: an episode of ``T`` steps contributes
``sum_{t=0}^{T} gamma^t phi(o_t)``; after ``terminated`` nothing accrues; episodes are cut at
``horizon`` steps (a ``TimeLimit``), which costs at most ``gamma^(horizon+1) / (1 - gamma)`` per
feature (:func:`~apprenticeship.truncation_error_bound`).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode, SyncVectorEnv

from apprenticeship._validation import check_gamma, check_positive_int
from apprenticeship.data.demonstrations import Demonstrations, Trajectory
from apprenticeship.feature_expectations import MonteCarloEstimate, truncation_error_bound
from apprenticeship.type_aliases import FeatureFunction

#: A batch policy: observations of shape ``(n_envs, ...)`` to actions ``(n_envs, ...)``.
BatchPolicy = Callable[[np.ndarray], np.ndarray]


def record_demonstrations(
    env: gym.Env[Any, Any],
    policy: Callable[[Any], Any],
    n_episodes: int,
    *,
    seed: int,
    max_steps: int | None = None,
    metadata: Mapping[str, Any] | None = None,
) -> Demonstrations:
    """Record ``n_episodes`` episodes of ``policy(observation) -> action`` in ``env``.

    Episode ``i`` is reset with seed ``seed + i``; an episode also ends after ``max_steps``
    steps (marked truncated). Rewards are the environment's. ``metadata`` (JSON values) is
    kept with the dataset and saved with it.
    """
    n_episodes = check_positive_int(n_episodes, "n_episodes")
    if max_steps is not None:
        max_steps = check_positive_int(max_steps, "max_steps")
    trajectories = []
    for episode in range(n_episodes):
        observation, _ = env.reset(seed=seed + episode)
        observations, actions, rewards = [observation], [], []
        terminated = truncated = False
        while not (terminated or truncated):
            action = policy(observation)
            observation, reward, terminated, truncated, _ = env.step(action)
            observations.append(observation)
            actions.append(action)
            rewards.append(float(reward))
            if max_steps is not None and len(actions) >= max_steps:
                truncated = truncated or not terminated
        trajectories.append(
            Trajectory(
                observations=np.asarray(observations),
                actions=np.asarray(actions),
                terminated=bool(terminated),
                truncated=bool(truncated),
                rewards=np.asarray(rewards),
            )
        )
    return Demonstrations.from_trajectories(trajectories, metadata)


def monte_carlo_feature_expectations_env(
    env_fns: Sequence[Callable[[], gym.Env[Any, Any]]],
    policy: BatchPolicy,
    features: FeatureFunction,
    *,
    gamma: float,
    n_episodes: int,
    horizon: int,
    seed: int,
    autoreset_mode: AutoresetMode = AutoresetMode.NEXT_STEP,
) -> MonteCarloEstimate:
    """Estimate ``mu(policy)`` from ``n_episodes`` episodes in a ``SyncVectorEnv``.

    Args:
        env_fns: one environment factory per sub-environment (each wrapped in a ``TimeLimit``
            of ``horizon`` steps here).
        policy: maps a batch of observations to a batch of actions.
        features: ``(n, ...)`` observations to ``(n, k)`` features.
        gamma: the discount.
        n_episodes: the episodes wanted; each sub-environment runs
            ``ceil(n_episodes / len(env_fns))`` of them, so at least ``n_episodes`` are averaged.
        horizon: the episode cut-off, in steps.
        seed: the vector environment is reset with it (sub-environment ``i`` gets ``seed + i``).
        autoreset_mode: ``NEXT_STEP`` (Gymnasium's default) or ``SAME_STEP`` (SB3's).

    Returns:
        A :class:`~apprenticeship.MonteCarloEstimate` that keeps the per-episode discounted
        sums (``episode_sums``), so batches can be pooled and ``return_standard_error(w)``
        is exact.
    """
    gamma = check_gamma(gamma)
    n_episodes = check_positive_int(n_episodes, "n_episodes")
    horizon = check_positive_int(horizon, "horizon")
    if autoreset_mode not in (AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP):
        raise ValueError("autoreset_mode must be NEXT_STEP or SAME_STEP")
    n_envs = len(env_fns)
    quota = math.ceil(n_episodes / n_envs)
    envs = SyncVectorEnv(
        [_time_limited(fn, horizon) for fn in env_fns], autoreset_mode=autoreset_mode
    )
    try:
        observations, _ = envs.reset(seed=seed)
        sums = _phi(features, observations)
        steps = np.zeros(n_envs, dtype=np.int64)
        starting = np.zeros(n_envs, dtype=bool)  # next-step mode: this step is a reset
        finished: list[list[np.ndarray]] = [[] for _ in range(n_envs)]
        while min(len(done) for done in finished) < quota:
            observations, _, terminated, truncated, info = envs.step(policy(observations))
            ended = terminated | truncated
            if autoreset_mode == AutoresetMode.NEXT_STEP:
                phi = _phi(features, observations)
                steps = np.where(starting, 0, steps + 1)
                discount = gamma**steps
                sums = np.where(starting[:, None], phi, sums + discount[:, None] * phi)
                for index in np.flatnonzero(ended):
                    finished[index].append(sums[index].copy())
                starting = ended
            else:
                last = observations.copy()
                if ended.any():
                    final = info["final_obs"]
                    for index in np.flatnonzero(ended):
                        last[index] = final[index]
                steps = steps + 1
                sums = sums + (gamma**steps)[:, None] * _phi(features, last)
                for index in np.flatnonzero(ended):
                    finished[index].append(sums[index].copy())
                fresh = _phi(features, observations)
                sums = np.where(ended[:, None], fresh, sums)
                steps = np.where(ended, 0, steps)
    finally:
        envs.close()
    episodes = np.array([episode for done in finished for episode in done[:quota]])
    return MonteCarloEstimate.from_episode_sums(
        episodes, horizon, truncation_error_bound(gamma, horizon)
    )


def monte_carlo_feature_expectations_to_target(
    env_fn: Callable[[], gym.Env[Any, Any]],
    policy: BatchPolicy,
    features: FeatureFunction,
    *,
    gamma: float,
    n_envs: int,
    n_episodes: int,
    max_episodes: int,
    standard_error_target: float | None,
    weights: np.ndarray | None,
    horizon: int,
    seed: int,
) -> tuple[MonteCarloEstimate, float]:
    """``mu(policy)`` by Monte Carlo, in batches until its standard error meets a target.

    The first batch runs ``n_episodes`` episodes (:func:`monte_carlo_feature_expectations_env`
    over ``min(n_envs, episodes)`` copies of ``env_fn``, reset with ``seed``; batch ``b`` with
    ``seed + 7,919 b``). More batches follow, each sized so that the pooled episodes reach the
    target if the spread holds (the count grows as ``(error / target)^2``, plus 10%; at least
    ``n_episodes`` more), until the error is at most ``standard_error_target`` or
    ``max_episodes`` episodes have run. The error is the exact standard error of the return
    ``weights . mu`` (from the per-episode returns), or without ``weights`` the Euclidean norm
    of the per-feature standard errors (a bound for every unit ``w``). A ``None`` target: one
    batch.

    Returns:
        The pooled estimate and its error.
    """
    sums: list[np.ndarray] = []
    wanted, batch = n_episodes, 0
    while True:
        batch_estimate = monte_carlo_feature_expectations_env(
            [env_fn] * min(n_envs, wanted),
            policy,
            features,
            gamma=gamma,
            n_episodes=wanted,
            horizon=horizon,
            seed=seed + 7_919 * batch,
        )
        assert batch_estimate.episode_sums is not None
        sums.append(batch_estimate.episode_sums)
        estimate = MonteCarloEstimate.from_episode_sums(
            np.concatenate(sums), horizon, batch_estimate.truncation_bound
        )
        error = (
            float(np.linalg.norm(estimate.standard_error))
            if weights is None
            else estimate.return_standard_error(weights)
        )
        used = estimate.n_episodes
        if standard_error_target is None or error <= standard_error_target or used >= max_episodes:
            return estimate, error
        needed = math.ceil(used * (error / max(standard_error_target, 1e-12)) ** 2 * 1.1)
        wanted = min(max(needed, used + n_episodes), max_episodes) - used
        batch += 1


def _time_limited(
    factory: Callable[[], gym.Env[Any, Any]], horizon: int
) -> Callable[[], gym.Env[Any, Any]]:
    def make() -> gym.Env[Any, Any]:
        return gym.wrappers.TimeLimit(factory(), horizon)

    return make


def _phi(features: FeatureFunction, observations: np.ndarray) -> np.ndarray:
    return np.asarray(features(np.asarray(observations)), dtype=np.float64)
