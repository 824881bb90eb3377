"""Deep components as JSON and arrays: every network kind round-trips to the same actions."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

import gymnasium

from apprenticeship.data.storage import CommittedDirectory, DirectoryWriter
from apprenticeship.envs.policies import (
    EpisodeMixturePolicy,
    FrozenPolicy,
    ObservationNormalizer,
    RandomPolicy,
    frozen_network_copy,
)
from apprenticeship.envs.policy_files import load_policies, stage_policies
from apprenticeship.errors import CheckpointFormatError


def _policies() -> list[object]:
    from stable_baselines3 import DQN, PPO, SAC

    cartpole, pendulum = gymnasium.make("CartPole-v1"), gymnasium.make("Pendulum-v1")
    ppo = PPO("MlpPolicy", cartpole, seed=1, device="cpu", policy_kwargs={"net_arch": [8]})
    sac = SAC("MlpPolicy", pendulum, seed=2, device="cpu", policy_kwargs={"net_arch": [16, 4]})
    dqn = DQN("MlpPolicy", cartpole, seed=3, device="cpu")
    normalizer = ObservationNormalizer(np.arange(3.0), np.array([1.0, 4.0, 9.0]), 5.0, 1e-8)
    return [
        RandomPolicy(cartpole.action_space, 7),
        FrozenPolicy(frozen_network_copy(ppo.policy)),
        FrozenPolicy(frozen_network_copy(sac.policy), observation_normalizer=normalizer),
        FrozenPolicy(frozen_network_copy(dqn.policy)),
    ]


def _save(folder: Path, policies: list[object]) -> CommittedDirectory:
    writer = DirectoryWriter(folder, "components test")
    stage_policies(writer, policies, "components/")
    writer.commit()
    return CommittedDirectory.open(folder, "components test")


def test_every_component_kind_round_trips(tmp_path: Path) -> None:
    policies = _policies()
    loaded = load_policies(_save(tmp_path, policies), "components/")
    rng = np.random.default_rng(0)
    cartpole = rng.normal(size=(16, 4)).astype(np.float32)
    pendulum = rng.normal(size=(16, 3)).astype(np.float32)
    for index, observations in ((1, cartpole), (2, pendulum), (3, cartpole)):
        np.testing.assert_array_equal(loaded[index](observations), policies[index](observations))
    assert isinstance(loaded[0], RandomPolicy) and loaded[0].seed == 7
    np.testing.assert_array_equal(
        loaded[0](cartpole), RandomPolicy(gymnasium.make("CartPole-v1").action_space, 7)(cartpole)
    )
    restored = loaded[2].observation_normalizer
    assert restored is not None
    np.testing.assert_allclose(restored(pendulum), policies[2].observation_normalizer(pendulum))


def test_a_tampered_class_name_is_refused(tmp_path: Path) -> None:
    committed = _save(tmp_path, _policies()[1:2])
    path = tmp_path / "components" / "components.json"
    description = json.loads(path.read_text())
    description["components"][0]["settings"]["activation_fn"] = {"class": "system"}
    writer = DirectoryWriter(tmp_path, "components test")
    for name in committed.files:
        writer.add_bytes(name, committed.read_bytes(name))
    writer.add_json("components/components.json", description)
    writer.commit()
    with pytest.raises(CheckpointFormatError, match="not a torch class"):
        load_policies(CommittedDirectory.open(tmp_path, "components test"), "components/")


def test_an_unsupported_policy_is_refused(tmp_path: Path) -> None:
    with pytest.raises(TypeError, match="cannot save a function"):
        _save(tmp_path, [lambda observations: observations])


def test_the_mixture_draws_components_in_proportion() -> None:
    mixture = EpisodeMixturePolicy([lambda o: o * 0, lambda o: o * 0 + 1], [0.25, 0.75])
    rng = np.random.default_rng(0)
    draws = np.array([mixture.start_episode(rng) for _ in range(4000)])
    # Binomial(4000, 0.75): standard deviation 27.4 draws; 5 of them is a 1e-6 tail.
    assert abs(draws.sum() - 3000) < 5 * 27.4
    mixture.current = 1
    np.testing.assert_array_equal(mixture(np.zeros(3)), np.ones(3))
    with pytest.raises(ValueError, match="one weight per component"):
        EpisodeMixturePolicy([abs], [0.5, 0.5])
    with pytest.raises(ValueError, match="sum to 1"):
        EpisodeMixturePolicy([abs, abs], [0.5, 0.6])
