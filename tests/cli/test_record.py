"""``apprenticeship record``: scripted and SB3 experts into the library's demonstrations file."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

import apprenticeship as ap
from apprenticeship.cli import main


def test_record_a_scripted_expert(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    out = tmp_path / "demos.npz"
    code = main(["record", "CartPole-v1", "--expert", "cartpole-balance", "--episodes", "2",
                 "--max-steps", "50", "--seed", "3", "--out", str(out), "--json"])  # fmt: skip
    assert code == 0
    summary = json.loads(capsys.readouterr().out)
    demos = ap.load_demonstrations(out)
    assert len(demos) == summary["episodes"] == 2
    assert demos.n_transitions == summary["transitions"] == 100  # balanced past 50 steps
    assert demos.truncated.all() and not demos.terminated.any()
    assert summary["mean_return"] == 50.0  # +1 per step
    assert demos.metadata["expert"] == "cartpole-balance" and demos.metadata["seed"] == 3
    first = ap.load_demonstrations(out).observations[0]
    import gymnasium

    np.testing.assert_array_equal(first, gymnasium.make("CartPole-v1").reset(seed=3)[0])


@pytest.mark.parametrize(
    ("arguments", "message"),
    [
        (["CartPole-v1", "--expert", "nope"], "neither a scripted expert"),
        (["CartPole-v1", "--expert", "pendulum-energy"], "written for Pendulum-v1"),
        (["NoSuchEnv-v0", "--expert", "cartpole-balance"], "not a registered"),
        (["CartPole-v1", "--expert", "cartpole-balance", "--episodes", "0"], "positive"),
    ],
)
def test_record_user_errors(
    arguments: list[str], message: str, capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    with pytest.raises(SystemExit) as exit_info:
        main(["record", *arguments, "--out", str(tmp_path / "d.npz")])
    assert exit_info.value.code == 2
    error = capsys.readouterr().err
    assert message in error and error.count("\n") == 1


def test_help_says_a_model_zip_is_trusted(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit):
        main(["record", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert "unpickles" in text and "you trust" in text


@pytest.mark.slow  # trains a 256-step PPO (torch's import and start dominate: ~5 s)
def test_record_an_sb3_model(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    sb3 = pytest.importorskip("stable_baselines3")
    model = sb3.PPO("MlpPolicy", "CartPole-v1", n_steps=64, batch_size=64, n_epochs=1, seed=0,
                    device="cpu")  # fmt: skip
    model.learn(total_timesteps=256)
    zip_path = tmp_path / "ppo.zip"
    model.save(zip_path)
    out = tmp_path / "demos.npz"
    assert main(["record", "CartPole-v1", "--expert", str(zip_path), "--episodes", "2",
                 "--max-steps", "20", "--out", str(out)]) == 0  # fmt: skip
    demos = ap.load_demonstrations(out)
    # The recorded actions are the model's own deterministic choices.
    expected, _ = model.predict(demos.acting_observations, deterministic=True)
    np.testing.assert_array_equal(demos.actions, expected)
    assert demos.metadata["expert_kind"] == "sb3"
    assert "wrote" in capsys.readouterr().out


@pytest.mark.slow  # one PPO iteration on CartPole (~6 s)
def test_learn_rbf_on_cartpole_from_recorded_demos(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    pytest.importorskip("stable_baselines3")
    demos = tmp_path / "demos.npz"
    assert main(["record", "CartPole-v1", "--expert", "cartpole-balance", "--episodes", "2",
                 "--max-steps", "50", "--out", str(demos)]) == 0  # fmt: skip
    capsys.readouterr()
    common = ["learn", "--env", "CartPole-v1", "--demos", str(demos), "--timesteps", "64",
              "--max-iterations", "1", "--n-envs", "1", "--evaluation-episodes", "2",
              "--json"]  # fmt: skip
    assert main([*common, "--features", "rbf:2"]) == 0  # the range comes from the demos
    assert json.loads(capsys.readouterr().out)["features"] == 2**4
    assert main([*common, "--features", "tile:2:3", "--feature-range=-3:3"]) == 0
    assert json.loads(capsys.readouterr().out)["features"] == 2 * 3**4
    assert main(common) == 0  # --features auto: 5**4 > 256, so 5 centres along each number
    captured = capsys.readouterr()
    summary = json.loads(captured.out)
    assert summary["features"] == 5 * 4 and summary["feature_spec"] == "rbf-each:5"
    assert "--features auto: rbf-each:5" in captured.err
    with pytest.raises(SystemExit) as exit_info:
        main([*common, "--demos", __file__])
    assert exit_info.value.code == 2
    assert "cannot read demonstrations" in capsys.readouterr().err
