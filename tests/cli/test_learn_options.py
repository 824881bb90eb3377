"""``learn``'s options: the generated Gymnasium group, and the other kind's refused.

The Gymnasium group is generated from the inner loop's settings (one flag per field, with help,
values round-tripping); the other kind's options are refused in one line.
"""

from __future__ import annotations

import argparse
import json
from dataclasses import fields
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import apprenticeship as ap
from apprenticeship.cli import main
from apprenticeship.cli.options import settings_values, with_flags
from apprenticeship.cli.parser import build_parser
from apprenticeship.inner_loops.sb3_settings import StableBaselinesSettings, setting_flags
from conftest import cli_user_error


def learn_parser() -> argparse.ArgumentParser:
    commands = next(
        action
        for action in build_parser()._actions
        if isinstance(action, argparse._SubParsersAction)
    )
    parser: argparse.ArgumentParser = commands.choices["learn"]
    return parser


user_error = cli_user_error


# ---------------------------------------------------------------------- the generated group
def test_every_setting_has_exactly_one_option_with_help() -> None:
    actions = learn_parser()._actions
    for item in fields(StableBaselinesSettings):
        mine = [action for action in actions if action.dest == item.name]
        assert len(mine) == 1, item.name  # one option, and no other option writes its value
        (action,) = mine
        flags = setting_flags(item)
        assert set(flags) <= set(action.option_strings) and flags[0].startswith("--")
        assert len(item.metadata["help"]) > 10 and action.help.startswith(item.metadata["help"])
    # No two options store into one value (argparse refuses a clash of flags, but a dest shared
    # by a tabular option and a setting would pass silently); deprecated aliases are hidden.
    dests = [
        action.dest
        for action in actions
        if action.option_strings and action.help != argparse.SUPPRESS
    ]
    assert len(dests) == len(set(dests))


def non_default(item: Any) -> tuple[Any, list[str]]:
    """A value other than the field's default, and the arguments that give it."""
    flag = setting_flags(item)[-1]  # the alias, where there is one, stores into the same field
    value: Any
    if isinstance(item.default, bool):
        value = not item.default
        return value, [("--" if value else "--no-") + flag.removeprefix("--")]
    if item.name == "learner":
        return "dqn", [flag, "dqn"]
    if item.name == "learner_kwargs":
        value = {"learning_starts": 5, "policy_kwargs": {"net_arch": [8, 8]}}
        return value, [flag, json.dumps(value)]
    if item.name in ("min_improvement", "pretrain_learning_rate", "mu_standard_error_target"):
        return 0.125, [flag, "0.125"]
    value = {"timesteps": 512, "max_timesteps": 1024, "evaluation_episodes": 3}.get(item.name, 7)
    return value, [flag, str(value)]


def test_values_round_trip_through_the_options() -> None:
    expected: dict[str, Any] = {}
    argv = ["learn"]
    for item in fields(StableBaselinesSettings):
        expected[item.name], arguments = non_default(item)
        argv += arguments
    args = build_parser().parse_args(argv)
    assert settings_values(args) == expected
    # Every value differs from the default, and the settings accept them all.
    defaults = StableBaselinesSettings().description()
    assert all(expected[name] != defaults[name] for name in expected)
    assert StableBaselinesSettings(**settings_values(args)).description() == expected
    # Left out, each option gives the field's default, but for the command line's own
    # defaults of a first run (a cloned pi_0 behind normalised observations).
    assert StableBaselinesSettings(**settings_values(build_parser().parse_args(["learn"]))) == (
        StableBaselinesSettings(pretrain_epochs=30, normalize=True)
    )
    library = StableBaselinesSettings()
    assert library.pretrain_epochs == 0 and not library.normalize


def test_the_mu_target_is_given_on_the_scaled_axis() -> None:
    pytest.importorskip("gymnasium")
    from apprenticeship.experiments.learn_gym import settings_on_scaled_axis

    given = {"max_evaluation_episodes": 40, "mu_standard_error_target": 0.002}
    settings = settings_on_scaled_axis(given, gamma=0.9, scaled_eps=0.01)
    assert settings.mu_standard_error_target == pytest.approx(0.02)
    # Left out with --mu-max-episodes: half of --scaled-eps, unscaled.
    default = settings_on_scaled_axis({"max_evaluation_episodes": 40}, gamma=0.9, scaled_eps=0.01)
    assert default.mu_standard_error_target == pytest.approx(0.05)
    assert settings_on_scaled_axis({}, gamma=0.9, scaled_eps=0.01) == StableBaselinesSettings()


def test_validation_messages_name_the_flags() -> None:
    assert with_flags("max_timesteps (50) must be >= timesteps (100)") == (
        "--max-timesteps (50) must be >= --timesteps (100)"
    )
    assert with_flags("max_evaluation_episodes needs mu_standard_error_target") == (
        "--mu-max-episodes needs --mu-target"
    )
    # A field's name inside a word or before a possessive is left alone.
    assert with_flags("an off-policy learner's replay buffer") == (
        "an off-policy learner's replay buffer"
    )


# ---------------------------------------------------------------------- the other kind, refused
@pytest.mark.parametrize(
    ("argv", "named"),
    [
        (["--size", "8", "--timesteps", "5"], "--timesteps applies to Gymnasium environments"),
        (["--timesteps", "-5"], "--timesteps applies to Gymnasium environments"),
        (["--size", "8", "--inner", "sac", "--timesteps", "5", "--no-normalize", "--features",
          "rbf:3"], "drop --features, --inner, --timesteps, --normalize"),
        (["--no-warm-start"], "--warm-start applies to Gymnasium environments"),
        (["--stop-within-noise", "0.5"], "--stop-within-noise applies to Gymnasium"),
        (["--mu-episodes", "3"], "--mu-episodes applies to Gymnasium"),
    ],
)  # fmt: skip
def test_a_tabular_run_refuses_the_gymnasium_options(
    capsys: pytest.CaptureFixture[str], argv: list[str], named: str
) -> None:
    error = user_error(capsys, ["learn", "--env", "gridworld", *argv])
    assert named in error and "--env gridworld is a tabular task" in error


def test_a_default_value_given_explicitly_is_accepted(capsys: pytest.CaptureFixture[str]) -> None:
    argv = ["learn", "--size", "16", "--macrocell", "4", "-m", "5", "--max-iterations", "2",
            "--timesteps", "10000", "--warm-start", "--json"]  # fmt: skip
    assert main(argv) == 0
    assert json.loads(capsys.readouterr().out)["states"] == 256


@pytest.fixture
def cartpole_demos(tmp_path: Path) -> Path:
    pytest.importorskip("gymnasium")
    pytest.importorskip("stable_baselines3")
    pytest.importorskip("torch")
    path = tmp_path / "cartpole.npz"
    ap.save_demonstrations(
        ap.Demonstrations(
            observations=np.zeros((3, 4), dtype=np.float32),
            actions=np.array([0, 1]),
            offsets=np.array([0, 2]),
            terminated=np.array([False]),
            truncated=np.array([True]),
        ),
        path,
    )
    return path


@pytest.mark.parametrize(
    ("argv", "named"),
    [
        (["--size", "8"], "--size applies to the tabular tasks"),
        (["-m", "20"], "--demonstrations applies to the tabular tasks"),
        (["--horizon", "100"], "--horizon applies to the tabular tasks"),
        (["--timesteps", "-5"], "--timesteps must be an integer >= 1, got -5"),
        (["--timesteps", "100", "--max-timesteps", "50"],
         "--max-timesteps (50) must be >= --timesteps (100)"),
        (["--mu-max-episodes", "50", "--mu-episodes", "60"],
         "--mu-max-episodes (50) must be >= --mu-episodes (60)"),
        (["--inner", "ppo", "--replay-demonstrations"], "PPO has none"),
        (["--algorithm", "gail", "--pretrain-epochs", "3"],
         "--pretrain-epochs does not apply to --algorithm gail"),
        (["--algorithm", "gail", "--features", "rbf:2"], "--features does not apply"),
        (["--algorithm", "gail", "--stop-within-noise", "0.5"],
         "--stop-within-noise does not apply to --algorithm gail"),
        (["--algorithm", "gail", "--stop-not-improving", "5"],
         "--stop-not-improving does not apply to --algorithm gail"),
    ],
)  # fmt: skip
def test_a_gymnasium_run_refuses_tabular_options_and_bad_settings(
    capsys: pytest.CaptureFixture[str], cartpole_demos: Path, argv: list[str], named: str
) -> None:
    error = user_error(
        capsys, ["learn", "--env", "CartPole-v1", "--demos", str(cartpole_demos), *argv]
    )
    assert named in error, error


def test_learner_kwargs_must_be_a_json_object(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as stop:
        main(["learn", "--env", "CartPole-v1", "--learner-kwargs", "[1, 2]"])
    assert stop.value.code == 2
    assert "argument --learner-kwargs: must be a JSON object" in capsys.readouterr().err


@pytest.mark.slow  # one short PPO iteration on FrozenLake, then a refused resume
def test_a_resume_with_a_changed_setting_is_refused_naming_it(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    pytest.importorskip("stable_baselines3")
    import gymnasium

    from apprenticeship.envs.rollouts import record_demonstrations

    record_demonstrations(gymnasium.make("FrozenLake-v1"), lambda obs: 1, 3, seed=0).save(
        tmp_path / "expert.npz"
    )
    arguments = ["learn", "--env", "FrozenLake-v1", "--demos", str(tmp_path / "expert.npz"),
                 "--timesteps", "64", "--n-envs", "1", "--max-iterations", "1",
                 "--mu-episodes", "1", "--scaled-eps", "1e-9", "--out", str(tmp_path / "run"),
                 "--json", "--no-plots"]  # fmt: skip
    assert main(arguments) == 0
    capsys.readouterr()
    error = user_error(capsys, [*arguments, "--max-iterations", "2", "--resume",
                                "--timesteps", "128"])  # fmt: skip
    assert "saved with timesteps=64, not 128" in error
    error = user_error(capsys, [*arguments, "--resume", "--gamma", "0.9"])
    assert "saved with gamma=0.99, not 0.9" in error
