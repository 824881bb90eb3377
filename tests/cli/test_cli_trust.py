"""Command-line inputs that once crashed or stalled end in one line and exit status 2.

They ended in a traceback, a MemoryError or a minutes-long allocation; each now ends in one line on
stderr and exit status 2, quickly (budgets are checked first).
"""

from __future__ import annotations

import json
import time
import zipfile
from pathlib import Path

import numpy as np
import pytest

import apprenticeship as ap
from apprenticeship.cli import main
from conftest import cli_user_error

SMALL_GRID = ["--size", "8", "--macrocell", "4", "--max-iterations", "1", "--json"]
DEEP_QUICK = ["--timesteps", "64", "--max-iterations", "1", "--n-envs", "1", "--mu-episodes", "1"]


def one_line_error(capsys: pytest.CaptureFixture[str], argv: list[str], seconds: float = 30) -> str:
    """:func:`cli_user_error`, within ``seconds``."""
    start = time.perf_counter()
    error = cli_user_error(capsys, argv)
    assert time.perf_counter() - start < seconds
    return error


@pytest.mark.parametrize(
    ("options", "expected"),
    [
        (["--gamma", "0.9999999"], "207,232,649 steps"),  # was a 154 GiB MemoryError
        (["--demonstrations", str(10**12)], "budget of 134,217,728"),
        (["--horizon", str(10**12)], "more than the budget"),
        (["--demonstrations", str(10**400)], "budget"),
    ],
)
def test_learn_budgets_are_checked_before_anything_is_allocated(
    capsys: pytest.CaptureFixture[str], options: list[str], expected: str
) -> None:
    assert expected in one_line_error(capsys, ["learn", *SMALL_GRID, *options], seconds=5)


@pytest.mark.parametrize(
    ("options", "expected"),
    [
        (["--eps", "1e308"], None),
        (["--eps", "1e-308"], "too small"),
        (["--features", str(10**400), "--eps", "0.1"], "at most 2**53"),
    ],
)
def test_bounds_at_the_edges_of_float64(
    capsys: pytest.CaptureFixture[str], options: list[str], expected: str | None
) -> None:
    argv = ["bounds", "--features", "4", "--gamma", "0.9", *options, "--json"]
    argv = argv if "--features" not in options else ["bounds", "--gamma", "0.9", *options]
    if expected is None:  # eps = 1e308 asks for nothing: 0 iterations, 0 trajectories
        assert main(argv) == 0
        numbers = json.loads(capsys.readouterr().out)
        assert numbers["trajectories"] == 0 and numbers["horizon"] == 0
        assert numbers["iterations"] == 0.0
        return
    assert expected in one_line_error(capsys, argv)


def test_demo_with_an_eps_below_every_margin_stops_at_its_responses(
    capsys: pytest.CaptureFixture[str],
) -> None:
    assert main(["demo", "--eps", "1e-308", "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["iterations"] == 3 and not summary["converged"]
    # The worked example's margins, then the third response's (it was never asked for there).
    assert summary["margins"][:3] == [0.7211, 0.3536, 0.0943]
    assert len(summary["margins"]) == 4 and 0 < summary["margins"][3] < 0.0943


# ---------------------------------------------------------------------- Gymnasium runs
def frozenlake_demonstrations(path: Path) -> Path:
    trajectory = ap.Trajectory([0, 4, 8, 9, 10, 14, 15], [1, 1, 2, 2, 1, 2], terminated=True,
                               truncated=False)  # fmt: skip
    ap.save_demonstrations(ap.Demonstrations.from_trajectories([trajectory] * 3), path)
    return path


def pendulum_demonstrations(path: Path) -> Path:
    rng = np.random.default_rng(0)
    angles = rng.uniform(-np.pi, np.pi, 11)
    observations = np.stack([np.cos(angles), np.sin(angles), rng.uniform(-1, 1, 11)], axis=1)
    trajectory = ap.Trajectory(observations.astype(np.float32), rng.uniform(-2, 2, (10, 1)))
    ap.save_demonstrations(ap.Demonstrations.from_trajectories([trajectory]), path)
    return path


def test_feature_maps_beyond_the_budget_are_refused_before_they_are_built(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    pytest.importorskip("stable_baselines3")
    demos = pendulum_demonstrations(tmp_path / "p.npz")
    argv = ["learn", "--env", "Pendulum-v1", "--demos", str(demos), *DEEP_QUICK]
    err = one_line_error(capsys, [*argv, "--features", "rbf:1000"], seconds=20)
    assert "1,000,000,000 features" in err  # was a MemoryError after 40 s
    err = one_line_error(capsys, [*argv, "--features", "tile:8:1000"], seconds=20)
    assert "features, more than the 65,536" in err


def test_a_feature_range_nested_deeper_than_python_can_parse_is_one_line(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    pytest.importorskip("stable_baselines3")
    demos = pendulum_demonstrations(tmp_path / "p.npz")
    deep = "[" * 100_000 + "]" * 100_000
    argv = ["learn", "--env", "Pendulum-v1", "--demos", str(demos), "--features", "rbf:3",
            f"--feature-range={deep}", *DEEP_QUICK]  # fmt: skip
    err = one_line_error(capsys, argv)
    assert "feature range" in err and len(err) < 300  # the range is shown shortened


@pytest.mark.parametrize(
    ("environment", "learner", "needs"),
    [("FrozenLake-v1", "sac", "continuous (Box)"), ("Pendulum-v1", "dqn", "Discrete")],
)
def test_a_learner_that_cannot_act_in_the_action_space_is_one_line(
    capsys: pytest.CaptureFixture[str], tmp_path: Path, environment: str, learner: str, needs: str
) -> None:
    pytest.importorskip("stable_baselines3")
    if environment == "FrozenLake-v1":
        demos, features = frozenlake_demonstrations(tmp_path / "f.npz"), "onehot"
    else:
        demos, features = pendulum_demonstrations(tmp_path / "p.npz"), "rbf:3"
    argv = ["learn", "--env", environment, "--demos", str(demos), "--features", features,
            "--inner", learner, *DEEP_QUICK]  # fmt: skip
    err = one_line_error(capsys, argv)
    assert f"the {learner} learner needs {needs} actions" in err  # was an AssertionError


def test_a_demonstrations_zip_of_an_unsupported_version_is_one_line(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    pytest.importorskip("stable_baselines3")
    path = frozenlake_demonstrations(tmp_path / "f.npz")
    data = bytearray(path.read_bytes())
    central = data.find(b"PK\x01\x02")
    while central >= 0:  # "version needed to extract" of each central directory entry: 10.9
        data[central + 6 : central + 8] = (109).to_bytes(2, "little")
        central = data.find(b"PK\x01\x02", central + 4)
    path.write_bytes(bytes(data))
    with pytest.raises(NotImplementedError):
        zipfile.ZipFile(path)  # what the file makes the zipfile module do
    argv = ["learn", "--env", "FrozenLake-v1", "--demos", str(path), *DEEP_QUICK]
    assert "cannot read demonstrations" in one_line_error(capsys, argv)


def test_a_model_zip_of_another_algorithm_than_algo_is_one_line(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    pytest.importorskip("stable_baselines3")
    foreign = tmp_path / "foreign.zip"
    with zipfile.ZipFile(foreign, "w") as archive:  # a PPO model's JSON data, nothing else
        policy = {"__module__": "stable_baselines3.common.policies"}
        archive.writestr("data", json.dumps({"policy_class": policy}))
    argv = ["record", "CartPole-v1", "--expert", str(foreign), "--algo", "sac",
            "--out", str(tmp_path / "d.npz")]  # fmt: skip
    assert "saved by PPO, not SAC" in one_line_error(capsys, argv)  # was a KeyError


@pytest.mark.slow  # two short PPO trainings, about 25 s
def test_normalize_with_out_on_discrete_observations_checkpoints_and_resumes(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    pytest.importorskip("stable_baselines3")
    demos = frozenlake_demonstrations(tmp_path / "f.npz")
    out = tmp_path / "run"
    argv = ["learn", "--env", "FrozenLake-v1", "--demos", str(demos), "--normalize",
            "--out", str(out), "--no-plots", "--json", "--stop-within-noise", "0",
            "--stop-not-improving", "0", *DEEP_QUICK]  # fmt: skip
    assert main(argv) == 0  # was an AttributeError at the first checkpoint
    first = json.loads(capsys.readouterr().out)
    assert (out / "inner" / "normalization.npz.pending").exists() or (
        out / "inner" / "normalization.npz"
    ).exists()
    resumed = [*argv, "--max-iterations", "2", "--resume"]  # the later --max-iterations wins
    assert main(resumed) == 0
    second = json.loads(capsys.readouterr().out)
    assert second["iterations"] == first["iterations"] + 1


@pytest.mark.parametrize(
    ("argv", "expected"),
    [
        # argparse hands "--slip=--" over as an empty list, not a float.
        (["gridworld", "--size", "8", "--macrocell", "4", "--slip=--"], "slip must be"),
        # At gamma = 1e-308 FrozenLake's goal is worth 0: relative performance is undefined.
        (["learn", "--env", "frozenlake", "--gamma", "1e-308", "-m", "2", "--horizon", "20",
          "--max-iterations", "1", "--json"], "expert's value under the true reward is 0"),
    ],
)  # fmt: skip
def test_what_the_command_line_fuzz_found(
    capsys: pytest.CaptureFixture[str], argv: list[str], expected: str
) -> None:
    assert expected in one_line_error(capsys, argv)
