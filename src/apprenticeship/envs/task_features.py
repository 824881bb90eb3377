"""Readable feature sets for known Gymnasium tasks, by name (``learn --features acrobot``).

Each is a few numbers in ``[0, 1]`` that a person would use to say how the task is going (the
deep benchmark's features):

* ``cartpole`` (``CartPole-v1``): Gaussian radial basis features, 3 centres per dimension over
  cart position +-2.4, speed +-2, pole angle +-0.21 and angular speed +-2.5;
* ``acrobot`` (``Acrobot-v1``): alive, the tip's height, the two joints' absolute speeds;
* ``mountaincar`` (``MountainCar-v0``): alive, the track's height, the absolute speed;
* ``pendulum`` (``Pendulum-v1``): the squared angle from upright and the squared angular speed.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from apprenticeship.features import CallableFeatures, FeatureMap, RadialBasisFeatures

__all__ = [
    "NAMED_FEATURES",
    "acrobot_features",
    "mountaincar_features",
    "named_features",
    "pendulum_features",
]


def acrobot_features(observations: np.ndarray) -> np.ndarray:
    """Alive, tip height, |joint 1 speed|, |joint 2 speed|: each in [0, 1]."""
    cos1, sin1, cos2, sin2, speed1, speed2 = np.asarray(observations, dtype=np.float64).T
    tip = -cos1 - (cos1 * cos2 - sin1 * sin2)
    return np.stack(
        [
            np.ones_like(cos1),
            (tip + 2.0) / 4.0,
            np.abs(speed1) / (4 * math.pi),
            np.abs(speed2) / (9 * math.pi),
        ],
        axis=1,
    )


def mountaincar_features(observations: np.ndarray) -> np.ndarray:
    """Alive, track height, speed: each in [0, 1]."""
    position, velocity = np.asarray(observations, dtype=np.float64).T
    return np.stack(
        [np.ones_like(position), (np.sin(3 * position) + 1) / 2, np.abs(velocity) / 0.07], axis=1
    )


def pendulum_features(observations: np.ndarray) -> np.ndarray:
    """Squared angle from upright and squared angular speed, scaled into [0, 1]."""
    cosine, sine, speed = np.asarray(observations, dtype=np.float64).T
    return np.stack([np.arctan2(sine, cosine) ** 2 / math.pi**2, speed**2 / 64.0], axis=1)


def _cartpole() -> FeatureMap:
    return RadialBasisFeatures(
        low=[-2.4, -2.0, -0.21, -2.5], high=[2.4, 2.0, 0.21, 2.5], centers_per_dimension=3
    )


#: The named feature sets: name -> (the environment id they are written for, a builder).
NAMED_FEATURES: dict[str, tuple[str, Callable[[], FeatureMap]]] = {
    "cartpole": ("CartPole-v1", _cartpole),
    "acrobot": ("Acrobot-v1", lambda: CallableFeatures(acrobot_features, 4)),
    "mountaincar": ("MountainCar-v0", lambda: CallableFeatures(mountaincar_features, 3)),
    "pendulum": ("Pendulum-v1", lambda: CallableFeatures(pendulum_features, 2)),
}


def named_features(name: str, env_id: str | None = None) -> FeatureMap:
    """The feature set ``name``; with ``env_id``, refuses one written for another task."""
    if name not in NAMED_FEATURES:
        raise ValueError(f"unknown feature set {name!r}: use one of {', '.join(NAMED_FEATURES)}")
    written_for, build = NAMED_FEATURES[name]
    if env_id is not None and env_id.split("/")[-1] != written_for:
        raise ValueError(
            f"the feature set {name!r} is written for {written_for}, not {env_id}; use rbf or "
            "tile features there"
        )
    return build()
