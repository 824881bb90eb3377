"""The stable-baselines3 inner loop: warm starts continue the same model; cold starts do not."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

import apprenticeship as ap

pytest.importorskip("stable_baselines3")
torch = pytest.importorskip("torch")

from apprenticeship.envs import TabularEnv  # noqa: E402
from apprenticeship.inner_loops.sb3 import (  # noqa: E402
    StableBaselinesInnerLoop,
    StableBaselinesSettings,
)
from apprenticeship.inner_loops.sb3_training import reinitialise_critic  # noqa: E402


def make_inner(warm: bool) -> tuple[ap.TabularMDP, StableBaselinesInnerLoop]:
    mdp = ap.random_mdp(6, 2, 6, gamma=0.9, seed=0)
    one_hot = ap.OneHotFeatures(6)
    settings = StableBaselinesSettings(
        learner="ppo",
        n_envs=2,
        timesteps=128,
        warm_start=warm,
        evaluation_episodes=8,
        horizon=30,
        learner_kwargs={"n_steps": 64, "batch_size": 64, "n_epochs": 2},
    )
    inner = StableBaselinesInnerLoop(
        lambda: TabularEnv(mdp, max_episode_steps=30), one_hot, settings, gamma=0.9, seed=0
    )
    return mdp, inner


def parameters(policy: object) -> list[torch.Tensor]:
    return [p.detach().clone() for p in policy.network.parameters()]  # type: ignore[attr-defined]


@pytest.mark.slow
def test_warm_start_continues_the_same_model() -> None:
    _, inner = make_inner(warm=True)
    rng = np.random.default_rng(0)
    first = inner.best_response(np.eye(6)[0], rng)
    model = inner.model
    assert model.num_timesteps == 128
    after_first = [p.detach().clone() for p in model.policy.parameters()]
    second = inner.best_response(np.eye(6)[1], rng)
    assert inner.model is model  # the same model kept training
    assert model.num_timesteps == 256  # timesteps accumulate
    assert second.statistics["model_timesteps"] == 256
    # The first response is a frozen copy: equal to the model as it was after iteration 1...
    for frozen, saved in zip(parameters(first.policy), after_first, strict=True):
        assert torch.equal(frozen, saved)
    # ...while training went on from those parameters.
    changed = [
        not torch.equal(a, b) for a, b in zip(parameters(second.policy), after_first, strict=True)
    ]
    assert any(changed)
    assert first.feature_expectations.shape == (6,)
    # Weights reached every training environment.
    assert all(np.array_equal(w, np.eye(6)[1]) for w in inner.training_envs.get_attr("weights"))


@pytest.mark.slow
def test_cold_start_trains_a_new_model() -> None:
    _, inner = make_inner(warm=False)
    rng = np.random.default_rng(0)
    inner.best_response(np.eye(6)[0], rng)
    model = inner.model
    inner.best_response(np.eye(6)[1], rng)
    assert inner.model is not model and inner.model.num_timesteps == 128


@pytest.mark.slow
def test_outer_loop_runs_on_the_deep_inner_loop() -> None:
    mdp, inner = make_inner(warm=True)
    expert = ap.policy_iteration(mdp, ap.FeatureWeights(np.eye(6)[2])).policy
    mu_expert = ap.feature_expectations(mdp, expert)
    result = ap.projection(mu_expert, inner, eps=0.0, max_iterations=2, seed=0)
    assert result.iterations == 2 and result.gamma == 0.9
    assert all(record.statistics["environment_steps"] == 128 for record in result.history[1:])
    assert result.guarantee <= result.margins[0] + 1e-9


@pytest.mark.slow
def test_learn_command_on_a_gymnasium_environment(tmp_path, capsys) -> None:  # type: ignore[no-untyped-def]
    import json

    import gymnasium

    from apprenticeship.cli import main
    from apprenticeship.envs.rollouts import record_demonstrations

    env = gymnasium.make("FrozenLake-v1")
    mdp = ap.from_gymnasium(env, terminal="sink", gamma=0.95)
    actions = ap.policy_iteration(mdp, ap.StateRewards(np.eye(17)[15])).policy.deterministic_actions
    demos = record_demonstrations(env, lambda obs: int(actions[obs]), 20, seed=0)
    demos.save(tmp_path / "expert.npz")
    out = tmp_path / "run"
    arguments = ["learn", "--env", "FrozenLake-v1", "--demos", str(tmp_path / "expert.npz"),
                 "--features", "onehot", "--inner", "ppo", "--timesteps", "128", "--n-envs", "2",
                 "--max-iterations", "2", "--evaluation-episodes", "4", "--eps", "0",
                 "--stop-within-noise", "0",  # every iteration runs (the resume is the test)
                 "--gamma", "0.95", "--out", str(out), "--json"]  # fmt: skip
    assert main(arguments) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["iterations"] == 2 and summary["environment_steps"] == 256
    assert summary["features"] == 16 and summary["demonstrations"] == 20
    assert (out / "inner" / "parameters.npz").stat().st_size > 0 and not (
        out / "model.zip"
    ).exists()
    assert (out / "margins.png").exists()  # plots of the run
    assert len(ap.ApprenticeshipResult.load(out).margins) == 3
    # Resume the saved run to 3 iterations: its first ones are kept, one more is added.
    assert main([*arguments, "--max-iterations", "3", "--resume"]) == 0  # the later flag wins
    resumed = json.loads(capsys.readouterr().out)
    assert resumed["iterations"] == 3 and resumed["margins"][:3] == summary["margins"]
    with pytest.raises(SystemExit):
        main(["learn", "--env", "FrozenLake-v1"])  # no --demos: a clear error, exit 2
    assert "pass --demos FILE" in capsys.readouterr().err


@pytest.mark.slow
def test_resume_after_a_kill_repeats_the_uninterrupted_history(tmp_path) -> None:  # type: ignore[no-untyped-def]
    mdp, _ = make_inner(warm=True)
    expert = ap.policy_iteration(mdp, ap.FeatureWeights(np.eye(6)[2])).policy
    mu_expert = ap.feature_expectations(mdp, expert)
    _, whole_inner = make_inner(warm=True)
    whole = ap.projection(mu_expert, whole_inner, eps=0.0, max_iterations=3, seed=0)
    # A run killed after iteration 2, checkpointing the inner loop and the result each iteration.
    _, first_inner = make_inner(warm=True)
    saved: dict[str, ap.ApprenticeshipResult] = {}

    def checkpoint(partial: ap.ApprenticeshipResult) -> None:
        first_inner.save_checkpoint(tmp_path / "inner")
        saved["result"] = ap.ApprenticeshipResult.load(partial.save(tmp_path / "result"))

    ap.projection(mu_expert, first_inner, eps=0.0, max_iterations=2, seed=0, checkpoint=checkpoint)
    _, resumed_inner = make_inner(warm=True)
    resumed_inner.load_checkpoint(tmp_path / "inner")
    resumed = ap.projection(
        mu_expert, resumed_inner, eps=0.0, max_iterations=3, seed=0, resume=saved["result"]
    )
    assert resumed_inner.model.num_timesteps == whole_inner.model.num_timesteps == 384
    np.testing.assert_allclose(resumed.feature_expectations, whole.feature_expectations, atol=1e-12)
    np.testing.assert_allclose(resumed.margins, whole.margins, atol=1e-12)


def make_cartpole_inner(**options: object) -> StableBaselinesInnerLoop:
    import gymnasium as gym

    features = ap.RadialBasisFeatures(
        low=[-2.4, -3.0, -0.21, -3.0], high=[2.4, 3.0, 0.21, 3.0], centers_per_dimension=2
    )
    settings = StableBaselinesSettings(
        n_envs=2,
        timesteps=256,
        evaluation_episodes=2,
        horizon=20,
        learner_kwargs={"n_steps": 64, "batch_size": 64, "n_epochs": 1},
        **options,  # type: ignore[arg-type]
    )
    return StableBaselinesInnerLoop(
        lambda: gym.make("CartPole-v1"), features, settings, gamma=0.95, seed=0
    )


@pytest.mark.slow
def test_vec_normalize_reward_statistics_restart_for_each_w() -> None:
    inner = make_cartpole_inner(normalize=True)
    rng = np.random.default_rng(0)
    weights = np.zeros(inner.n_features)
    inner.best_response(weights + 1.0 / np.sqrt(len(weights)), rng)
    envs = inner.training_envs
    observations_seen = envs.obs_rms.count
    assert envs.ret_rms.count > 200  # statistics of the first reward's returns
    weights[0] = 1.0
    second = inner.best_response(weights, rng)
    # Reward statistics hold only the second iteration's 256 steps; observation statistics
    # (independent of w) carried over and kept growing.
    assert envs.ret_rms.count == pytest.approx(256, abs=1e-3)
    assert envs.obs_rms.count >= observations_seen + 256  # (+ the reset observations)
    # The frozen response normalises raw observations with its own iteration's statistics.
    normalizer = second.policy.observation_normalizer  # type: ignore[attr-defined]
    observation = np.array([[0.1, 0.2, 0.03, -0.4]])
    expected = (observation - envs.obs_rms.mean) / np.sqrt(envs.obs_rms.var + envs.epsilon)
    np.testing.assert_allclose(normalizer(observation), expected, rtol=1e-5)


@pytest.mark.slow
def test_early_stop_ends_training_when_the_return_stops_improving() -> None:
    # An improvement threshold no run can meet: training stops after 1 + patience windows.
    inner = make_cartpole_inner(patience=1, check_every=64, min_improvement=1e9)
    inner.settings = dataclasses.replace(inner.settings, timesteps=10_000)
    response = inner.best_response(np.full(inner.n_features, 0.1), np.random.default_rng(0))
    assert response.statistics["stopped_early"] == 1.0
    assert response.statistics["environment_steps"] <= 2 * 64 + 2
    # Without early stopping the whole budget is used.
    full = make_cartpole_inner()
    response = full.best_response(np.full(full.n_features, 0.1), np.random.default_rng(0))
    assert response.statistics["environment_steps"] == 256
    assert response.statistics["stopped_early"] == 0.0


@pytest.mark.slow
@pytest.mark.parametrize(
    ("learner", "environment"), [("sac", "Pendulum-v1"), ("dqn", "CartPole-v1")]
)
def test_off_policy_warm_start_keeps_the_model_and_empties_the_replay_buffer(
    learner: str, environment: str
) -> None:
    import gymnasium as gym

    probe = gym.make(environment)
    features = ap.RadialBasisFeatures(
        low=np.maximum(probe.observation_space.low, -3.0),
        high=np.minimum(probe.observation_space.high, 3.0),
        centers_per_dimension=2,
    )
    settings = StableBaselinesSettings(
        learner=learner,  # type: ignore[arg-type]
        n_envs=1,
        timesteps=150,
        evaluation_episodes=1,
        horizon=10,
        learner_kwargs={"learning_starts": 50, "buffer_size": 1_000},
    )
    inner = StableBaselinesInnerLoop(
        lambda: gym.make(environment), features, settings, gamma=0.9, seed=0
    )
    rng = np.random.default_rng(0)
    first = inner.best_response(np.full(inner.n_features, 0.2), rng)
    model = inner.model
    steps = first.statistics["environment_steps"]  # 150, rounded up to DQN's train_freq
    assert 150 <= steps < 160 and model.replay_buffer.size() == steps
    second = inner.best_response(np.full(inner.n_features, -0.2), rng)
    assert inner.model is model
    assert model.num_timesteps == steps + second.statistics["environment_steps"]
    # The buffer holds only transitions rewarded under the second w.
    assert model.replay_buffer.size() == second.statistics["environment_steps"]
    action = second.policy(probe.observation_space.sample()[None])
    assert probe.action_space.contains(action[0])


def test_warm_start_resets_the_critic_but_keeps_the_actor() -> None:
    _, inner = make_inner(warm=True)
    inner.settings = dataclasses.replace(inner.settings, reset_critic=True)
    inner.best_response(np.eye(6)[0], np.random.default_rng(0))
    policy = inner.model.policy
    actor = [p.detach().clone() for p in policy.mlp_extractor.policy_net.parameters()]
    critic = [p.detach().clone() for p in policy.value_net.parameters()]
    reinitialise_critic(inner.model, inner.settings.learner)
    assert inner.model.policy is policy
    assert all(
        torch.equal(a, b)
        for a, b in zip(actor, policy.mlp_extractor.policy_net.parameters(), strict=True)
    )
    assert not all(
        torch.equal(a, b) for a, b in zip(critic, policy.value_net.parameters(), strict=True)
    )
    # The optimiser is fresh (no Adam moments) and drives every parameter.
    assert not policy.optimizer.state
    optimised = {id(p) for group in policy.optimizer.param_groups for p in group["params"]}
    assert optimised == {id(p) for p in policy.parameters()}


def recommit(folder, change) -> None:  # type: ignore[no-untyped-def]
    """Re-commit ``folder`` with ``inner/inner_loop.json`` changed by ``change`` (or removed)."""
    import json

    from apprenticeship.data.storage import CommittedDirectory, DirectoryWriter

    committed = CommittedDirectory.open(folder, "run")
    writer = DirectoryWriter(folder, "deep learn run")
    for name in committed.files:
        data = committed.read_bytes(name)
        if name == "inner/inner_loop.json":
            description = change(json.loads(data))
            if description is None:
                continue
            data = json.dumps(description).encode()
        writer.add_bytes(name, data)
    writer.commit()


@pytest.mark.slow
def test_resume_runs_no_code_from_the_checkpoint_and_refuses_inconsistent_ones(
    tmp_path, capsys
) -> None:  # type: ignore[no-untyped-def]
    import pickle
    import shutil
    import zipfile

    import gymnasium

    from apprenticeship.cli import main
    from apprenticeship.envs.rollouts import record_demonstrations

    env = gymnasium.make("FrozenLake-v1")
    demos = record_demonstrations(env, lambda obs: 1, 5, seed=0)
    demos.save(tmp_path / "expert.npz")
    out = tmp_path / "run"
    arguments = ["learn", "--env", "FrozenLake-v1", "--demos", str(tmp_path / "expert.npz"),
                 "--timesteps", "64", "--n-envs", "2", "--max-iterations", "1",
                 "--evaluation-episodes", "2", "--scaled-eps", "1e-9", "--gamma", "0.95",
                 "--stop-within-noise", "0", "--out", str(out), "--json", "--no-plots"]  # fmt: skip
    assert main(arguments) == 0
    first = json.loads(capsys.readouterr().out)
    # A planted SB3 zip whose `data` member would write a marker file when unpickled.
    marker = tmp_path / "marker"

    class Payload:
        def __reduce__(self):  # type: ignore[no-untyped-def]
            return (open, (str(marker), "w"))

    with zipfile.ZipFile(out / "inner" / "model.zip", "w") as archive:
        archive.writestr("data", pickle.dumps(Payload()))
        archive.writestr("policy.pth", pickle.dumps(Payload()))
    shutil.copy(out / "inner" / "model.zip", out / "model.zip")
    assert main([*arguments, "--max-iterations", "2", "--resume"]) == 0
    resumed = json.loads(capsys.readouterr().out)
    assert not marker.exists() and resumed["margins"][:2] == first["margins"]
    # A checkpoint without its call count, or with one the history does not match: refused.
    for change, message in ((lambda d: {k: v for k, v in d.items() if k != "calls"}, "call count"),
                            (lambda d: {**d, "calls": 7}, "has 7 inner-loop calls but the saved"),
                            (lambda d: None, "no inner-loop checkpoint")):  # fmt: skip
        recommit(out, change)
        with pytest.raises(SystemExit) as stop:
            main([*arguments, "--max-iterations", "3", "--resume"])
        error = capsys.readouterr().err.strip()
        assert stop.value.code == 2 and message in error and len(error.splitlines()) == 1
    # A deleted parameters file: refused, never a fresh model.
    assert main(arguments) == 0
    capsys.readouterr()
    (out / "inner" / "parameters.npz").unlink()
    with pytest.raises(SystemExit):
        main([*arguments, "--max-iterations", "2", "--resume"])
    assert "parameters.npz is missing" in capsys.readouterr().err
