"""Test-time perturbations of a Gymnasium environment: the covariate shift that cloning meets.

A policy cloned from demonstrations sees only the states the expert visited; these wrappers move
it off them, as the literature's compounding-error argument has it (Ross & Bagnell 2010):

* :class:`ExecutionNoise`: with probability ``p`` per step the environment executes a uniformly
  random action instead of the one asked for (a "slippery" actuator);
* :class:`StartBounds`: episodes start from a wider (or other) start distribution, for the
  classic-control environments whose ``reset`` takes ``options={"low": ..., "high": ...}``
  (``MountainCar-v0``, ``Acrobot-v1``, ``CartPole-v1``).

Both are reproducible: a reset with a seed reseeds the wrapper's own generator from that seed and
the wrapper's ``seed``, so seeded evaluation episodes repeat exactly.
"""

from __future__ import annotations

from typing import Any, SupportsFloat

import gymnasium as gym
import numpy as np


def _noise_generator(seed: int, reset_seed: int | None) -> np.random.Generator:
    return np.random.default_rng(seed if reset_seed is None else [seed, reset_seed])


class ExecutionNoise(gym.Wrapper[Any, Any, Any, Any]):
    """Execute a uniformly random action instead of the agent's with probability ``probability``.

    The random action is drawn from the action space (``Discrete``: uniform over the actions;
    ``Box`` with finite bounds: uniform in the box). ``info["random_action"]`` says whether the
    step's action was replaced. ``seed`` (an ``int``) seeds the wrapper's generator; a
    ``reset(seed=s)`` reseeds it from ``(seed, s)``.

    Example:
        >>> import gymnasium as gym
        >>> env = ExecutionNoise(gym.make("CartPole-v1"), probability=1.0, seed=0)
        >>> _ = env.reset(seed=3)
        >>> env.step(0)[4]["random_action"]
        True
    """

    def __init__(self, env: gym.Env[Any, Any], probability: float, seed: int = 0) -> None:
        super().__init__(env)
        if not 0.0 <= float(probability) <= 1.0:
            raise ValueError(
                f"probability must be in [0, 1], got {probability}: it is the chance per step "
                "that a random action replaces the agent's"
            )
        space = env.action_space
        if isinstance(space, gym.spaces.Box):
            if not (np.isfinite(space.low).all() and np.isfinite(space.high).all()):
                raise ValueError(
                    "ExecutionNoise needs a Box action space with finite bounds to draw "
                    "uniform actions from; clip the actions first (gymnasium's ClipAction)"
                )
        elif not isinstance(space, gym.spaces.Discrete):
            raise ValueError(
                f"ExecutionNoise supports Discrete and bounded Box action spaces, got {space}"
            )
        self.probability = float(probability)
        self.seed = int(seed)
        self._rng = _noise_generator(self.seed, None)

    def _random_action(self) -> Any:
        space = self.env.action_space
        if isinstance(space, gym.spaces.Discrete):
            return np.int64(space.start + self._rng.integers(space.n))
        assert isinstance(space, gym.spaces.Box)
        return self._rng.uniform(space.low, space.high).astype(space.dtype)

    def reset(self, **kwargs: Any) -> tuple[Any, dict[str, Any]]:
        """Reset the environment; a reset ``seed`` also restarts the noise generator from it."""
        if kwargs.get("seed") is not None:
            self._rng = _noise_generator(self.seed, int(kwargs["seed"]))
        return self.env.reset(**kwargs)

    def step(self, action: Any) -> tuple[Any, SupportsFloat, bool, bool, dict[str, Any]]:
        """Step with ``action``, or with probability ``probability`` a uniformly random one.

        ``info["random_action"]`` says which happened.
        """
        replaced = bool(self._rng.random() < self.probability)
        executed = self._random_action() if replaced else action
        observation, reward, terminated, truncated, info = self.env.step(executed)
        return observation, reward, terminated, truncated, {**info, "random_action": replaced}


class StartBounds(gym.Wrapper[Any, Any, Any, Any]):
    """Start every episode from the environment's start distribution with bounds ``low, high``.

    Passes ``options={"low": low, "high": high}`` to ``reset`` (options the caller gives win),
    which Gymnasium's classic-control environments read as the bounds of their uniform start
    state (MountainCar: the position, default ``[-0.6, -0.4]``; Acrobot: every state variable,
    default ``[-0.1, 0.1]``; CartPole: every state variable, default ``[-0.05, 0.05]``).
    Other environments ignore the options: the wrapper is for those that read them.
    """

    def __init__(self, env: gym.Env[Any, Any], low: float, high: float) -> None:
        super().__init__(env)
        if not (np.isfinite(low) and np.isfinite(high) and low < high):
            raise ValueError(f"StartBounds needs finite low < high, got low={low}, high={high}")
        self.low, self.high = float(low), float(high)

    def reset(self, **kwargs: Any) -> tuple[Any, dict[str, Any]]:
        """Reset with ``options={"low": low, "high": high}`` (the caller's options win)."""
        options = {"low": self.low, "high": self.high, **(kwargs.pop("options", None) or {})}
        return self.env.reset(options=options, **kwargs)
