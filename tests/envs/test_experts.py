"""Scripted experts reach their tasks' goals; SB3 zips are recognised without unpickling."""

from __future__ import annotations

import json
import zipfile
from pathlib import Path

import gymnasium
import numpy as np
import pytest

from apprenticeship.envs.experts import SCRIPTED_EXPERTS, detect_sb3_algorithm, scripted_expert
from apprenticeship.envs.rollouts import record_demonstrations


def _returns(name: str, episodes: int) -> tuple[np.ndarray, np.ndarray]:
    env_id, policy = SCRIPTED_EXPERTS[name]
    demos = record_demonstrations(gymnasium.make(env_id), policy, episodes, seed=0)
    assert demos.rewards is not None
    returns = np.array([float(np.sum(t.rewards)) for t in demos])  # type: ignore[arg-type]
    return returns, demos.terminated


def test_cartpole_balance_solves_cartpole() -> None:
    returns, _ = _returns("cartpole-balance", 3)
    assert returns.mean() >= 195  # Gymnasium's "solved" threshold for CartPole


@pytest.mark.parametrize("name", ["mountaincar-energy", "acrobot-energy"])
def test_energy_pumping_reaches_the_goal(name: str) -> None:
    returns, terminated = _returns(name, 3)
    assert terminated.all()  # the goal is reached before the 200 / 500 step limit
    assert returns.min() > -200


def test_pendulum_energy_swings_up() -> None:
    returns, _ = _returns("pendulum-energy", 3)
    assert returns.mean() > -300  # a random policy scores about -1200


def test_expert_names_and_tasks_are_checked() -> None:
    with pytest.raises(ValueError, match="unknown scripted expert"):
        scripted_expert("nope")
    with pytest.raises(ValueError, match="Pendulum-v1"):
        scripted_expert("pendulum-energy", "CartPole-v1")


def test_algorithm_is_read_from_the_zip_json(tmp_path: Path) -> None:
    for module, expected in [("stable_baselines3.sac.policies", "sac"),
                             ("stable_baselines3.dqn.policies", "dqn"),
                             ("stable_baselines3.common.policies", "ppo")]:  # fmt: skip
        path = tmp_path / f"{expected}.zip"
        with zipfile.ZipFile(path, "w") as archive:
            archive.writestr("data", json.dumps({"policy_class": {"__module__": module}}))
        assert detect_sb3_algorithm(path) == expected
    (tmp_path / "bad.zip").write_bytes(b"not a zip")
    with pytest.raises(ValueError, match="--algo"):
        detect_sb3_algorithm(tmp_path / "bad.zip")
