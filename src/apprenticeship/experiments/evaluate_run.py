"""A deep run's policies on the environment's own reward: ``apprenticeship evaluate DIR``.

The learner never saw that reward (it trained on ``w . phi``); here every component runs
``episodes`` episodes (undiscounted return, cut at the run's horizon, episode ``i`` reset with
seed ``seed + i``, deterministic actions where the component is a network), and so do uniformly
random actions. The mixture's expected return is ``sum_i lambda_i R_i``, the mixture weights
times the components' returns (exactly what drawing a component per episode has in
expectation), with standard error ``sqrt(sum_i lambda_i^2 se_i^2)``. Returns are also shown
normalised, ``(R - R_random) / (R_demonstrations - R_random)``, where the demonstrations file
had rewards; the 95% interval of a normalised return maps the return's interval (the
denominator taken as known).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from apprenticeship._validation import check_positive_int
from apprenticeship.experiments.deep_run import DeepRun

__all__ = ["Evaluation", "PolicyReturn", "episode_returns", "evaluate_deep_run", "record_gif"]

#: The normal quantile of a 95% interval.
Z_95 = 1.959963984540054


@dataclass(frozen=True)
class PolicyReturn:
    """A policy's mean return on the environment's reward over ``episodes`` episodes."""

    name: str
    mean: float
    standard_error: float
    episodes: int
    weight: float | None = None
    normalised: float | None = None
    normalised_interval: tuple[float, float] | None = None

    @property
    def interval(self) -> tuple[float, float]:
        """The 95% interval of the mean."""
        half = Z_95 * self.standard_error
        return (self.mean - half, self.mean + half)


@dataclass(frozen=True)
class Evaluation:
    """What ``apprenticeship evaluate`` reports (also its ``--json`` output)."""

    environment: str
    episodes: int
    seed: int
    mixture: PolicyReturn
    components: tuple[PolicyReturn, ...]
    random: PolicyReturn
    demonstrations: PolicyReturn | None
    note: str = "return on the environment's own reward, which the learner never saw"


def episode_returns(
    make_env: Callable[[], Any],
    policy: Callable[[np.ndarray], np.ndarray],
    *,
    episodes: int,
    seed: int,
    horizon: int,
) -> np.ndarray:
    """The undiscounted return of each of ``episodes`` episodes of a batch ``policy``."""
    episodes = check_positive_int(episodes, "episodes")
    env = make_env()
    returns = np.zeros(episodes)
    try:
        env.action_space.seed(seed)
        for episode in range(episodes):
            observation, _ = env.reset(seed=seed + episode)
            for _ in range(horizon):
                action = np.asarray(policy(np.asarray(observation)[None]))[0]
                observation, reward, terminated, truncated, _ = env.step(action)
                returns[episode] += float(reward)
                if terminated or truncated:
                    break
    finally:
        env.close()
    return returns


def _summary(name: str, returns: np.ndarray, weight: float | None = None) -> PolicyReturn:
    error = float(returns.std(ddof=1) / np.sqrt(returns.size)) if returns.size > 1 else 0.0
    return PolicyReturn(name, float(returns.mean()), error, int(returns.size), weight)


def _normalised(item: PolicyReturn, low: float, high: float | None) -> PolicyReturn:
    if high is None or high == low:
        return item
    scale = high - low
    lower, upper = item.interval
    return PolicyReturn(
        item.name, item.mean, item.standard_error, item.episodes, item.weight,
        (item.mean - low) / scale, ((lower - low) / scale, (upper - low) / scale),
    )  # fmt: skip


def evaluate_deep_run(run: DeepRun, *, episodes: int, seed: int = 0) -> Evaluation:
    """The returns of every component, the mixture and random actions on the environment's reward.

    See the module; normalised where the demonstrations carry rewards.
    """
    from apprenticeship.envs.policies import RandomPolicy

    episodes = check_positive_int(episodes, "episodes")
    horizon = run.description.horizon
    weights = np.asarray(run.result.mixture_weights, dtype=np.float64)
    components = [
        _summary(f"pi_{index}", episode_returns(
            run.make_env, policy, episodes=episodes, seed=seed, horizon=horizon
        ), float(weights[index]))
        for index, policy in enumerate(run.components)
    ]  # fmt: skip
    probe = run.make_env()
    random_policy = RandomPolicy(probe.action_space, seed)
    probe.close()
    random = _summary(
        "random actions",
        episode_returns(run.make_env, random_policy, episodes=episodes, seed=seed,
                        horizon=horizon),
    )  # fmt: skip
    means = np.array([item.mean for item in components])
    errors = np.array([item.standard_error for item in components])
    mixture = PolicyReturn(
        "mixture", float(weights @ means), float(np.sqrt(weights**2 @ errors**2)), episodes, 1.0
    )
    demonstrations = None
    stored = run.description.demonstration_returns
    if stored:
        demonstrations = _summary("demonstrations", np.asarray(stored, dtype=np.float64))
    high = None if demonstrations is None else demonstrations.mean
    return Evaluation(
        environment=run.description.environment,
        episodes=episodes,
        seed=seed,
        mixture=_normalised(mixture, random.mean, high),
        components=tuple(_normalised(item, random.mean, high) for item in components),
        random=_normalised(random, random.mean, high),
        demonstrations=None if demonstrations is None else _normalised(
            demonstrations, random.mean, high),
    )  # fmt: skip


def record_gif(run: DeepRun, path: str | Path, *, seed: int = 0, fps: int = 30) -> int:
    """Write one episode of the mixture as an animated GIF; returns the component that drove it.

    The component is drawn with ``seed``.
    """
    from PIL import Image

    mixture = run.mixture_policy()
    component = mixture.start_episode(np.random.default_rng(seed))
    env = run.make_env(render_mode="rgb_array")
    frames = []
    try:
        observation, _ = env.reset(seed=seed)
        frames.append(env.render())
        for _ in range(run.description.horizon):
            action = np.asarray(mixture(np.asarray(observation)[None]))[0]
            observation, _, terminated, truncated, _ = env.step(action)
            frames.append(env.render())
            if terminated or truncated:
                break
    finally:
        env.close()
    images = [Image.fromarray(np.asarray(frame)) for frame in frames if frame is not None]
    if not images:
        raise ValueError(f"{run.description.environment} renders no rgb_array frames")
    images[0].save(
        Path(path), save_all=True, append_images=images[1:], duration=int(1000 / fps), loop=0
    )
    return component
