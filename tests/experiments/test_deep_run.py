"""A saved deep run: rebuilt without its command's flags, evaluated, exported, watched."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

from apprenticeship.cli import main
from apprenticeship.experiments.deep_run import DeepRun, load_deep_run
from apprenticeship.experiments.evaluate_run import evaluate_deep_run
from apprenticeship.experiments.learn_gym import learn_gymnasium

SOURCE = Path(__file__).resolve().parents[2] / "src"


@pytest.fixture(scope="module")
def saved_run(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, DeepRun]:
    """One iteration of 128 PPO steps on CartPole from 3 scripted demonstrations, pi_0 cloned."""
    folder = tmp_path_factory.mktemp("deep-run")
    demos = folder / "demos.npz"
    assert main(["record", "CartPole-v1", "--expert", "cartpole-balance", "--episodes", "3",
                 "--max-steps", "60", "--out", str(demos), "--json"]) == 0  # fmt: skip
    result = _learn(demos, folder / "run", iterations=1)
    return folder / "run", DeepRun(result, load_deep_run(folder / "run").description)


def _learn(demos: Path, out: Path, *, iterations: int, resume: bool = False) -> Any:
    from apprenticeship.inner_loops.sb3_settings import StableBaselinesSettings

    settings = StableBaselinesSettings(
        timesteps=128, n_envs=1, evaluation_episodes=2, pretrain_epochs=1, horizon=60
    )
    outcome = learn_gymnasium(
        "CartPole-v1", demos, "rbf:2", settings, max_iterations=iterations, out=out,
        resume=resume,
    )  # fmt: skip
    return outcome.result


@pytest.mark.slow  # one more PPO iteration (~8 s)
def test_a_resumed_run_keeps_its_earlier_components(
    saved_run: tuple[Path, DeepRun], tmp_path: Path
) -> None:
    directory, live = saved_run
    copy = tmp_path / "run"
    shutil.copytree(directory, copy)
    _learn(directory.parent / "demos.npz", copy, iterations=2, resume=True)
    resumed = load_deep_run(copy)
    assert len(resumed.components) == 3
    observations = np.random.default_rng(2).normal(size=(64, 4)).astype(np.float32)
    for rebuilt, original in zip(resumed.components[:2], live.components, strict=True):
        np.testing.assert_array_equal(rebuilt(observations), original(observations))


def test_every_component_is_saved_and_rebuilt(saved_run: tuple[Path, DeepRun]) -> None:
    directory, live = saved_run
    loaded = load_deep_run(directory)
    assert len(loaded.components) == len(live.components) == 2  # pi_0 (the clone) and pi_1
    observations = np.random.default_rng(0).normal(size=(64, 4)).astype(np.float32)
    for rebuilt, original in zip(loaded.components, live.components, strict=True):
        np.testing.assert_array_equal(rebuilt(observations), original(observations))
    np.testing.assert_array_equal(loaded.result.mixture_weights, live.result.mixture_weights)
    assert loaded.description.demonstration_returns == (60.0, 60.0, 60.0)
    assert loaded.description.horizon == 60
    mixture = loaded.mixture_policy()
    assert mixture.components == loaded.components
    with pytest.raises(TypeError, match="episode_mixture_policy"):
        live.result.mixture_policy()


@pytest.mark.slow  # a fresh interpreter importing torch (~15 s on two shared cores)
def test_evaluate_from_a_fresh_process_matches_the_run(
    saved_run: tuple[Path, DeepRun], tmp_path: Path
) -> None:
    directory, live = saved_run
    own = evaluate_deep_run(live, episodes=4, seed=5)  # the run's live networks
    gif = tmp_path / "episode.gif"
    environment = {**os.environ, "PYTHONPATH": str(SOURCE)}
    completed = subprocess.run(
        [sys.executable, "-m", "apprenticeship", "evaluate", str(directory), "--episodes", "4",
         "--seed", "5", "--gif", str(gif), "--json"],
        capture_output=True, text=True, env=environment, timeout=300, check=True,
    )  # fmt: skip
    fresh = json.loads(completed.stdout)
    mixture = fresh["mixture"]
    half_width = 1.96 * np.hypot(mixture["standard_error"], own.mixture.standard_error)
    assert abs(mixture["mean"] - own.mixture.mean) <= half_width
    # Deterministic components and the same reset seeds: the very same returns.
    assert [item["mean"] for item in fresh["components"]] == [c.mean for c in own.components]
    assert fresh["note"].endswith("which the learner never saw")
    # Normalised against random actions (0) and the demonstrations' returns (1).
    random, demonstrations = fresh["random"]["mean"], fresh["demonstrations"]["mean"]
    assert demonstrations == 60.0
    expected = (mixture["mean"] - random) / (demonstrations - random)
    assert np.isclose(mixture["normalised"], expected)
    assert gif.read_bytes()[:4] == b"GIF8"


@pytest.mark.slow  # builds and saves an SB3 model (~6 s)
def test_export_writes_an_sb3_model_that_acts_as_the_component(
    saved_run: tuple[Path, DeepRun], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from stable_baselines3 import PPO

    directory, live = saved_run
    out = tmp_path / "model.zip"
    assert main(["export", str(directory), "--component", "1", "--out", str(out)]) == 0
    assert "pi_1" in capsys.readouterr().out
    model = PPO.load(out, device="cpu")
    observations = np.random.default_rng(1).normal(size=(64, 4)).astype(np.float32)
    actions, _ = model.predict(observations, deterministic=True)
    np.testing.assert_array_equal(actions, live.components[1](observations))
    with pytest.raises(SystemExit):
        main(["export", str(directory), "--component", "2", "--out", str(out)])
    assert "components 0..1" in capsys.readouterr().err


def test_a_directory_without_components_is_refused(
    saved_run: tuple[Path, DeepRun], tmp_path: Path
) -> None:
    import apprenticeship as ap
    from apprenticeship.errors import ResultFormatError

    with pytest.raises(ResultFormatError):
        load_deep_run(tmp_path)
    # A result read back by load_result holds labels, not policies.
    labels = ap.ApprenticeshipResult.load(saved_run[1].result.save(tmp_path / "result"))
    with pytest.raises(TypeError, match="load_deep_run"):
        labels.episode_mixture_policy()
    assert replace(labels, policies=saved_run[1].components).episode_mixture_policy()
