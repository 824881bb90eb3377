"""GAIL: the discriminator separates expert from random behaviour; the loop runs and logs."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

import apprenticeship as ap

pytest.importorskip("torch")
pytest.importorskip("stable_baselines3")
gymnasium = pytest.importorskip("gymnasium")

from apprenticeship.baselines.gail import Discriminator, encode, expert_pairs, gail  # noqa: E402
from apprenticeship.envs import TabularEnv  # noqa: E402


def toy() -> tuple[ap.TabularMDP, ap.TabularPolicy]:
    mdp = ap.gridworld(size=8, macrocell_size=4, gamma=0.9)
    expert = ap.policy_iteration(mdp, [0.0, 0.0, 0.0, 1.0]).policy  # head for the bottom right
    return mdp, expert


@pytest.mark.slow
def test_discriminator_separates_expert_from_random_pairs() -> None:
    mdp, expert = toy()
    rng = np.random.default_rng(0)
    expert_demos = ap.rollout(mdp, expert, 50, 20, rng)
    random_demos = ap.rollout(mdp, ap.TabularPolicy.uniform(64, 4), 50, 20, rng)
    space_o, space_a = gymnasium.spaces.Discrete(64), gymnasium.spaces.Discrete(4)
    expert_inputs = expert_pairs(expert_demos, space_o, space_a)
    random_inputs = expert_pairs(random_demos, space_o, space_a)
    assert expert_inputs.shape == (1000, 68)
    # Bayes-optimal accuracy is ~0.875: a random pair shows the expert's action 1/4 of the time.
    discriminator = Discriminator(68, seed=0)
    for _ in range(500):
        batch_e = expert_inputs[rng.integers(1000, size=128)]
        batch_r = random_inputs[rng.integers(1000, size=128)]
        discriminator.update(batch_e, batch_r)
    held_out_e = expert_pairs(ap.rollout(mdp, expert, 20, 20, rng), space_o, space_a)
    held_out_r = expert_pairs(
        ap.rollout(mdp, ap.TabularPolicy.uniform(64, 4), 20, 20, rng), space_o, space_a
    )
    accuracy = 0.5 * ((discriminator.probability(held_out_e) > 0.5).mean()
                      + (discriminator.probability(held_out_r) < 0.5).mean())  # fmt: skip
    assert accuracy > 0.8
    # The learner's reward -log(1 - D) is higher on expert-like pairs.
    assert discriminator.reward(held_out_e).mean() > discriminator.reward(held_out_r).mean()


def test_encode_spaces() -> None:
    np.testing.assert_array_equal(encode(np.array([1, 0]), gymnasium.spaces.Discrete(3)),
                                  [[0, 1, 0], [1, 0, 0]])  # fmt: skip
    box = gymnasium.spaces.Box(-1, 1, shape=(2, 2))
    assert encode(np.zeros((5, 2, 2)), box).shape == (5, 4)


@pytest.mark.slow
def test_gail_loop_runs_and_logs() -> None:
    mdp, expert = toy()
    demos = ap.rollout(mdp, expert, 20, 20, np.random.default_rng(1))
    trained = gail(
        lambda: TabularEnv(mdp, max_episode_steps=20), demos, rounds=2, steps=128, n_envs=2,
        discriminator_steps=5, batch_size=64, gradient_penalty=1.0, gamma=0.9, seed=0,
        ppo_kwargs={"batch_size": 64, "n_epochs": 2},
    )  # fmt: skip
    model, log = trained.model, trained.log
    assert model.num_timesteps == 256 and log.environment_steps == [128, 256]
    assert len(log.discriminator_accuracy) == 2 and all(
        0 <= a <= 1 for a in log.discriminator_accuracy
    )
    assert len(log.learner_return) == 2


@pytest.mark.slow
def test_learn_command_runs_gail(tmp_path, capsys) -> None:  # type: ignore[no-untyped-def]
    import json

    from apprenticeship.cli import main
    from apprenticeship.envs.rollouts import record_demonstrations

    env = gymnasium.make("FrozenLake-v1")
    mdp = ap.from_gymnasium(env, terminal="sink", gamma=0.95)
    actions = ap.policy_iteration(mdp, ap.StateRewards(np.eye(17)[15])).policy.deterministic_actions
    record_demonstrations(env, lambda obs: int(actions[obs]), 10, seed=0).save(tmp_path / "d.npz")
    arguments = ["learn", "--env", "FrozenLake-v1", "--demos", str(tmp_path / "d.npz"),
                 "--algorithm", "gail", "--timesteps", "128", "--n-envs", "2",
                 "--max-iterations", "2", "--out", str(tmp_path / "gail"), "--json"]  # fmt: skip
    assert main(arguments) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["environment_steps"] == [128, 256] and len(summary["learner_return"]) == 2
    # The policy's parameters are plain arrays under a manifest; nothing needs pickle.
    from apprenticeship.data.storage import CommittedDirectory

    committed = CommittedDirectory.open(tmp_path / "gail", "gail run")
    parameters = committed.read_npz("policy.npz")
    assert parameters and all(array.dtype.kind == "f" for array in parameters.values())
    assert committed.read_json("summary.json") == summary
    assert not (tmp_path / "gail" / "model.zip").exists()
    with pytest.raises(SystemExit):
        main(["learn", "--algorithm", "gail"])
    assert "needs a Gymnasium environment" in capsys.readouterr().err


@pytest.mark.slow
def test_gail_stopped_after_one_round_is_the_run_of_one_round() -> None:
    import torch

    mdp, expert = toy()
    demos = ap.rollout(mdp, expert, 10, 20, np.random.default_rng(1))
    options = {
        "steps": 64, "n_envs": 2, "discriminator_steps": 2, "batch_size": 32, "gamma": 0.9,
        "seed": 0, "ppo_kwargs": {"batch_size": 32, "n_epochs": 1},
    }  # fmt: skip
    seen: list[Any] = []

    def stop_at_first(round_: Any) -> bool:
        seen.append(round_)
        return True

    env = lambda: TabularEnv(mdp, max_episode_steps=20)  # noqa: E731
    stopped = gail(env, demos, rounds=3, callback=stop_at_first, **options)
    one = gail(env, demos, rounds=1, **options)
    assert len(seen) == 1 and seen[0].round == 1 and seen[0].model is stopped.model
    assert stopped.log == one.log and stopped.model.num_timesteps == 64
    assert seen[0].learner_return == one.log.learner_return[0]
    for mine, theirs in zip(
        stopped.model.policy.parameters(), one.model.policy.parameters(), strict=True
    ):
        assert torch.equal(mine, theirs)
