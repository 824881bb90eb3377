"""Experts to record demonstrations from: scripted controllers for classic control, SB3 models.

Scripted experts (:data:`SCRIPTED_EXPERTS`, by name), each a plain function of one observation,
checked on Gymnasium 1.x's environments (mean returns over episodes reset with seeds 0-9):

* ``cartpole-balance`` (``CartPole-v1``): push the cart towards the pole's lean, leading with its
  angular velocity (and a little cart position and velocity); 500 (the cap) in every episode.
* ``mountaincar-energy`` (``MountainCar-v0``): push in the direction of the car's velocity, which
  pumps energy until it reaches the flag; about -120.
* ``acrobot-energy`` (``Acrobot-v1``): torque in the direction of the second joint's angular
  velocity; about -82.
* ``pendulum-energy`` (``Pendulum-v1``): swing up with full torque along the velocity while the
  energy is below the upright's, damp above it, and a PD controller near the top; about -150.

:func:`load_sb3_expert` loads a stable-baselines3 model zip (as the rl-zoo3 publishes them) with
SB3's own ``load``, which **unpickles** parts of the file: load only files you trust.
"""

from __future__ import annotations

import json
import os
import zipfile
from collections.abc import Callable
from typing import Any

import numpy as np

#: A policy for one environment: ``policy(observation) -> action``.
Expert = Callable[[Any], Any]


def _cartpole_balance(observation: Any) -> int:
    position, velocity, angle, angular_velocity = np.asarray(observation, dtype=np.float64)
    return int(angle + 0.5 * angular_velocity + 0.01 * position + 0.1 * velocity > 0)


def _mountaincar_energy(observation: Any) -> int:
    return 2 if float(np.asarray(observation)[1]) >= 0 else 0


def _acrobot_energy(observation: Any) -> int:
    return 2 if float(np.asarray(observation)[5]) > 0 else 0


def _pendulum_energy(observation: Any) -> np.ndarray:
    cosine, sine, angular_velocity = np.asarray(observation, dtype=np.float64)
    angle = np.arctan2(sine, cosine)
    energy = 0.5 * angular_velocity**2 + 10.0 * (cosine - 1.0)  # 0 upright at rest (g = 10)
    if cosine > 0.9:
        torque = -10.0 * angle - 2.0 * angular_velocity
    elif energy < 0:
        torque = 2.0 * np.sign(angular_velocity)
    else:
        torque = -angular_velocity
    return np.array([np.clip(torque, -2.0, 2.0)], dtype=np.float32)


#: Scripted experts by name: (the environment they are written for, the controller).
SCRIPTED_EXPERTS: dict[str, tuple[str, Expert]] = {
    "cartpole-balance": ("CartPole-v1", _cartpole_balance),
    "mountaincar-energy": ("MountainCar-v0", _mountaincar_energy),
    "acrobot-energy": ("Acrobot-v1", _acrobot_energy),
    "pendulum-energy": ("Pendulum-v1", _pendulum_energy),
}

#: The most bytes a model zip's JSON ``data`` member may declare (read to tell its algorithm).
MAX_MODEL_DATA_BYTES = 2**24

#: SB3 algorithms :func:`load_sb3_expert` can load.
SB3_ALGORITHMS = ("ppo", "sac", "dqn")


def scripted_expert(name: str, env_id: str | None = None) -> Expert:
    """The scripted expert ``name``; with ``env_id``, refuses one written for another task."""
    if name not in SCRIPTED_EXPERTS:
        raise ValueError(
            f"unknown scripted expert {name!r}: use one of {', '.join(SCRIPTED_EXPERTS)} or the "
            "path of a stable-baselines3 model zip"
        )
    task, policy = SCRIPTED_EXPERTS[name]
    if env_id is not None and env_id.split("-v")[0] != task.split("-v")[0]:
        raise ValueError(f"scripted expert {name!r} is written for {task}, not {env_id}")
    return policy


def detect_sb3_algorithm(path: str | os.PathLike[str]) -> str:
    """Which of :data:`SB3_ALGORITHMS` saved the zip, from its JSON ``data`` (nothing unpickled)."""
    try:
        with zipfile.ZipFile(path) as archive:
            info = archive.getinfo("data")
            if info.file_size > MAX_MODEL_DATA_BYTES:
                raise ValueError(f"its data member declares {info.file_size:,} bytes")
            data = json.loads(archive.read(info))
        module = str(data["policy_class"]["__module__"])
    except (
        OSError, zipfile.BadZipFile, KeyError, TypeError, ValueError, NotImplementedError,
        RecursionError, EOFError,
    ) as error:  # fmt: skip
        raise ValueError(
            f"{os.fspath(path)!r} is not a stable-baselines3 model zip ({error}); pass --algo "
            f"({'|'.join(SB3_ALGORITHMS)}) if it is one"
        ) from None
    for algorithm in ("sac", "dqn"):
        if f".{algorithm}." in module:
            return algorithm
    if module.endswith("common.policies"):
        return "ppo"
    raise ValueError(f"cannot tell the algorithm of {os.fspath(path)!r} ({module}); pass --algo")


def load_sb3_expert(
    path: str | os.PathLike[str], algorithm: str | None = None, *, device: str = "cpu"
) -> Expert:
    """A deterministic policy from an SB3 model zip, loaded with ``PPO/SAC/DQN.load``.

    SB3's loader unpickles parts of the zip: pass only a file you trust. ``algorithm``
    (``ppo``, ``sac`` or ``dqn``) defaults to :func:`detect_sb3_algorithm`'s answer.
    """
    from apprenticeship._extras import require_extra

    sb3 = require_extra("stable_baselines3", "recording from an SB3 model", "deep")
    if algorithm is not None and algorithm not in SB3_ALGORITHMS:
        raise ValueError(f"--algo must be one of {', '.join(SB3_ALGORITHMS)}, got {algorithm!r}")
    if not os.path.isfile(path):
        raise ValueError(f"no model zip at {os.fspath(path)!r}; check the path")
    try:
        saved_by = detect_sb3_algorithm(path)
    except ValueError:
        if algorithm is None:
            raise
        saved_by = algorithm  # not told by its data: trust --algo
    if algorithm is not None and algorithm != saved_by:
        raise ValueError(
            f"{os.fspath(path)!r} was saved by {saved_by.upper()}, not {algorithm.upper()}; "
            f"pass --algo {saved_by} (or leave --algo out)"
        )
    try:
        model = getattr(sb3, saved_by.upper()).load(os.fspath(path), device=device)
    except (KeyError, AttributeError, TypeError, EOFError, zipfile.BadZipFile) as error:
        raise ValueError(
            f"{os.fspath(path)!r} could not be loaded as a {saved_by.upper()} model "
            f"({type(error).__name__}: {error}); check that it is an unmodified SB3 model zip"
        ) from None

    def act(observation: Any) -> Any:
        action, _ = model.predict(observation, deterministic=True)
        return action.item() if np.ndim(action) == 0 else action

    return act
