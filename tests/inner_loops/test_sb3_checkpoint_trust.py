"""A re-signed deep checkpoint is checked against the model its settings build.

Version, every tensor's shape (an optimiser's moments against their parameters), counters, and the
replay buffer's values; each failure is a ``CheckpointFormatError`` (a ValueError).
"""

from __future__ import annotations

import io
import json
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import apprenticeship as ap

pytest.importorskip("stable_baselines3")
pytest.importorskip("torch")

from apprenticeship.data.storage import CommittedDirectory, DirectoryWriter, read_npz
from apprenticeship.envs import TabularEnv
from apprenticeship.inner_loops.sb3 import StableBaselinesInnerLoop
from apprenticeship.inner_loops.sb3_checkpoint import CheckpointFormatError
from apprenticeship.inner_loops.sb3_settings import StableBaselinesSettings

MDP = ap.random_mdp(6, 2, 6, gamma=0.9, seed=0)


def make_inner(learner: str) -> StableBaselinesInnerLoop:
    options: dict[str, Any] = {"n_steps": 32, "batch_size": 32, "n_epochs": 1}
    if learner == "dqn":
        options = {"learning_starts": 16, "buffer_size": 500}
    settings = StableBaselinesSettings(
        learner=learner, n_envs=1, timesteps=64, evaluation_episodes=1, horizon=10,  # type: ignore[arg-type]
        learner_kwargs=options, relabel_replay_buffer=learner == "dqn",
    )  # fmt: skip
    return StableBaselinesInnerLoop(
        lambda: TabularEnv(MDP, max_episode_steps=20), ap.OneHotFeatures(6), settings,
        gamma=0.9, seed=0,
    )  # fmt: skip


_SAVED: dict[str, Path] = {}


@pytest.fixture(scope="module")
def saved(tmp_path_factory: pytest.TempPathFactory) -> Callable[[str], Path]:
    """A checkpoint of each learner after one best response (made once per module)."""

    def checkpoint(learner: str) -> Path:
        if learner not in _SAVED:
            inner = make_inner(learner)
            inner.best_response(np.full(6, 0.3), np.random.default_rng(0))
            folder = tmp_path_factory.mktemp(learner) / "checkpoint"
            inner.save_checkpoint(folder)
            _SAVED[learner] = folder
        return _SAVED[learner]

    return checkpoint


def resign(folder: Path, target: Path, change: Callable[[dict[str, Any]], None]) -> None:
    """Copy ``folder`` to ``target`` with its files changed by ``change``, under a fresh manifest.

    ``change`` sees JSON as a dict and each npz as ``{"name.npz": arrays}``.
    """
    committed = CommittedDirectory.open(folder, "sb3 checkpoint")
    files: dict[str, Any] = {}
    for name in committed.files:
        data = committed.read_bytes(name)
        files[name] = (
            json.loads(data) if name.endswith(".json") else read_npz(io.BytesIO(data), label=name)
        )
    change(files)
    writer = DirectoryWriter(target, "sb3 checkpoint")
    for name, value in files.items():
        if name.endswith(".json"):
            writer.add_json(name, value)
        else:
            writer.add_npz(name, value)
    writer.commit()


def adam_moment(files: dict[str, Any]) -> tuple[dict[str, Any], str]:
    """The first Adam exp_avg tensor's index in the optimiser state, and its array key."""
    state_dicts = files["inner_loop.json"]["model"]["state_dicts"]
    optimizer = state_dicts["policy.optimizer"]["dict"]
    state = dict(optimizer)["state"]["dict"]
    entries = dict(state[0][1]["dict"])
    return files, entries["exp_avg"]["tensor"]


def truncate_adam(files: dict[str, Any]) -> None:
    _, key = adam_moment(files)
    files["parameters.npz"][key] = files["parameters.npz"][key].reshape(-1)[:0]


def huge_counter(files: dict[str, Any]) -> None:
    files["inner_loop.json"]["model"]["counters"]["num_timesteps"] = 10**400


def version_99(files: dict[str, Any]) -> None:
    files["inner_loop.json"]["version"] = 99


def nan_weight(files: dict[str, Any]) -> None:
    arrays = files["parameters.npz"]
    key = sorted(k for k in arrays if arrays[k].dtype.kind == "f" and arrays[k].size)[0]
    arrays[key] = np.full_like(arrays[key], np.nan)


def negative_action(files: dict[str, Any]) -> None:
    actions = files["replay_buffer.npz"]["actions"]
    actions[0] = -(2**62)


def huge_calls(files: dict[str, Any]) -> None:
    files["inner_loop.json"]["calls"] = 10**30  # seeds SB3 with seed + calls: NumPy needs < 2**32


def two_element_adam_step(files: dict[str, Any]) -> None:
    state_dicts = files["inner_loop.json"]["model"]["state_dicts"]
    state = dict(state_dicts["policy.optimizer"]["dict"])["state"]["dict"]
    key = dict(state[0][1]["dict"])["step"]["tensor"]
    files["parameters.npz"][key] = np.zeros(2, dtype=files["parameters.npz"][key].dtype)


CASES: list[tuple[str, Callable[[dict[str, Any]], None], str]] = [
    ("dqn", huge_calls, "valid call count"),
    ("ppo", two_element_adam_step, "state step is not one number"),
    ("ppo", truncate_adam, "exp_avg of parameter"),
    ("ppo", huge_counter, "num_timesteps"),
    ("dqn", huge_counter, "num_timesteps"),
    ("ppo", version_99, "version 99"),
    ("ppo", nan_weight, "not finite"),
    ("dqn", negative_action, "outside the action space"),
]


@pytest.mark.parametrize(("learner", "change", "match"), CASES)
def test_a_resigned_checkpoint_that_does_not_fit_is_refused(
    saved: Callable[[str], Path], tmp_path: Path, learner: str,
    change: Callable[[dict[str, Any]], None], match: str,
) -> None:  # fmt: skip
    resign(saved(learner), tmp_path / "changed", change)
    with pytest.raises(CheckpointFormatError, match=match):
        make_inner(learner).load_checkpoint(tmp_path / "changed")


@pytest.mark.slow
@pytest.mark.parametrize("learner", ["ppo", "dqn"])
def test_an_unchanged_resigned_checkpoint_still_loads_and_continues(
    saved: Callable[[str], Path], tmp_path: Path, learner: str
) -> None:
    folder = saved(learner)
    resign(folder, tmp_path / "same", lambda files: None)
    first, second = make_inner(learner), make_inner(learner)
    first.load_checkpoint(folder)
    second.load_checkpoint(tmp_path / "same")
    rng_a, rng_b = np.random.default_rng(1), np.random.default_rng(1)
    a = first.best_response(np.full(6, -0.2), rng_a).feature_expectations
    b = second.best_response(np.full(6, -0.2), rng_b).feature_expectations
    np.testing.assert_array_equal(a, b)
