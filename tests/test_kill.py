"""Kill tests: SIGKILL ``learn --out`` and a small sweep at random moments.

Every directory left behind resumes to the uninterrupted history bit for bit, or is refused in one
line.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

import apprenticeship as ap
from apprenticeship.cli import main
from apprenticeship.data.storage import MANIFEST_NAME

SRC = str(Path(__file__).resolve().parent.parent / "src")
LEARN = ["learn", "--size", "16", "--macrocell", "4", "--demonstrations", "5",
         "--max-iterations", "25", "--scaled-eps", "1e-9", "--no-plots", "--json"]  # fmt: skip
SWEEP = """
import sys
sys.path.insert(0, {tests!r})
from experiments.test_sweep import dispatch, tiny_cells
from apprenticeship.experiments.sweep import run_sweep
run_sweep(dispatch, tiny_cells(), store=sys.argv[1], executor="serial", progress=False)
"""


def killed_run(arguments: list[str], delay: float) -> None:
    environment = {**os.environ, "PYTHONPATH": SRC}
    process = subprocess.Popen(arguments, env=environment, stdout=subprocess.DEVNULL,
                               stderr=subprocess.DEVNULL)  # fmt: skip
    time.sleep(delay)
    process.send_signal(signal.SIGKILL)
    process.wait()


def killed_after_first_checkpoint(arguments: list[str], folder: Path, delay: float) -> None:
    """Start the command and SIGKILL it ``delay`` seconds after its first checkpoint in ``folder``.

    Timed from the child's own progress, so a loaded machine's slower start does not move every
    kill before the first checkpoint.
    """
    environment = {**os.environ, "PYTHONPATH": SRC}
    process = subprocess.Popen(arguments, env=environment, stdout=subprocess.DEVNULL,
                               stderr=subprocess.DEVNULL)  # fmt: skip
    while process.poll() is None and not (folder / MANIFEST_NAME).exists():
        time.sleep(0.005)
    time.sleep(delay)
    process.send_signal(signal.SIGKILL)
    process.wait()


def history(result: ap.ApprenticeshipResult) -> tuple[list[float], np.ndarray, np.ndarray]:
    probabilities = np.array([policy.probabilities for policy in result.policies])
    return result.margins, result.feature_expectations, probabilities


@pytest.mark.slow
def test_killed_learn_runs_resume_exactly_or_are_refused(tmp_path: Path, capsys) -> None:  # type: ignore[no-untyped-def]
    # The uninterrupted run, timed: when its first checkpoint was committed and when it ended.
    # Kills fall from 3/4 of the first checkpoint's time (refusals) to near the end, scaled by
    # this machine's own timings, so that imports and iterations of any speed (a loaded
    # machine, a quiet one) still spread them over the run.
    command = [sys.executable, "-m", "apprenticeship.cli", *LEARN]
    environment = {**os.environ, "PYTHONPATH": SRC}
    start = time.perf_counter()
    process = subprocess.Popen([*command, "--out", str(tmp_path / "whole")], env=environment,
                               stdout=subprocess.DEVNULL)  # fmt: skip
    first_checkpoint = None
    while process.poll() is None:
        if first_checkpoint is None and (tmp_path / "whole" / MANIFEST_NAME).exists():
            first_checkpoint = time.perf_counter() - start
        time.sleep(0.005)
    duration = time.perf_counter() - start
    assert process.returncode == 0
    first_checkpoint = duration if first_checkpoint is None else first_checkpoint
    reference = history(ap.ApprenticeshipResult.load(tmp_path / "whole"))
    rng = np.random.default_rng(0)
    outcomes = {"resumed": 0, "refused": 0}
    for index in range(24):
        folder = tmp_path / f"killed{index}"
        delay = rng.uniform(
            0.75 * first_checkpoint, first_checkpoint + 0.95 * (duration - first_checkpoint)
        )
        killed_run([*command, "--out", str(folder)], float(delay))
        try:
            code = main([*LEARN, "--out", str(folder), "--resume"])
        except SystemExit as stop:
            code = stop.code
        captured = capsys.readouterr()
        if code == 0:
            outcomes["resumed"] += 1
            resumed = history(ap.ApprenticeshipResult.load(folder))
            assert resumed[0] == reference[0]  # margins, bit for bit
            np.testing.assert_array_equal(resumed[1], reference[1])
            np.testing.assert_array_equal(resumed[2], reference[2])
        else:
            outcomes["refused"] += 1
            assert code == 2 and len(captured.err.strip().splitlines()) == 1, captured.err
            assert "resume" in captured.err
    assert outcomes["resumed"] >= 8  # most kills fall after the first checkpoint


@pytest.mark.slow
def test_a_killed_sweep_completes_to_the_uninterrupted_results(tmp_path: Path) -> None:
    from apprenticeship.experiments.sweep import run_sweep
    from experiments.test_sweep import comparable, dispatch, tiny_cells

    cells = tiny_cells()
    reference = comparable(run_sweep(dispatch, cells, executor="serial", progress=False))
    script = SWEEP.format(tests=str(Path(__file__).resolve().parent))
    rng = np.random.default_rng(1)
    for index in range(8):
        store = tmp_path / f"cells{index}.jsonl"
        killed_run([sys.executable, "-c", script, str(store)], float(rng.uniform(0.5, 3.0)))
        finished = comparable(run_sweep(dispatch, cells, store=store, executor="serial",
                                        progress=False))  # fmt: skip
        assert finished == reference
        lines = store.read_text().splitlines()
        assert len({json.loads(line)["key"] for line in lines}) == len(cells) == len(lines)


COMPARE = ["compare", "--quick", "--tasks", "frozenlake", "--algorithms", "expert", "projection",
           "mimic", "maxent", "--demonstrations", "4", "16", "--seeds", "2", "--executor",
           "serial", "--json"]  # fmt: skip


def compare_rows(folder: Path) -> list[dict[str, str]]:
    import csv

    with (folder / "compare.csv").open() as handle:
        return [{key: value for key, value in row.items() if key != "seconds"}
                for row in csv.DictReader(handle)]  # fmt: skip


@pytest.mark.slow
def test_killed_compare_runs_complete_to_the_uninterrupted_table(tmp_path: Path, capsys) -> None:  # type: ignore[no-untyped-def]
    command = [sys.executable, "-m", "apprenticeship.cli", *COMPARE]
    environment = {**os.environ, "PYTHONPATH": SRC}
    start = time.perf_counter()
    subprocess.run([*command, "--out", str(tmp_path / "whole")], env=environment, check=True,
                   stdout=subprocess.DEVNULL)  # fmt: skip
    duration = time.perf_counter() - start
    reference = compare_rows(tmp_path / "whole")
    rng = np.random.default_rng(2)
    for index in range(6):
        folder = tmp_path / f"killed{index}"
        killed_run([*command, "--out", str(folder)], float(rng.uniform(0.3, 0.95) * duration))
        assert main([*COMPARE, "--out", str(folder)]) == 0  # a dead holder's lock is taken over
        capsys.readouterr()
        assert compare_rows(folder) == reference
        keys = [
            json.loads(line)["key"] for line in (folder / "cells.jsonl").read_text().splitlines()
        ]
        assert len(keys) == len(set(keys)) == len(reference)


@pytest.mark.slow
def test_killed_deep_learn_runs_resume_exactly_or_are_refused(tmp_path: Path, capsys) -> None:  # type: ignore[no-untyped-def]
    pytest.importorskip("stable_baselines3")
    import gymnasium

    from apprenticeship.envs.rollouts import record_demonstrations

    demos = record_demonstrations(gymnasium.make("FrozenLake-v1"), lambda obs: 1, 5, seed=0)
    demos.save(tmp_path / "expert.npz")
    deep = ["learn", "--env", "FrozenLake-v1", "--demos", str(tmp_path / "expert.npz"),
            "--inner", "dqn", "--timesteps", "64", "--n-envs", "1", "--max-iterations", "6",
            "--evaluation-episodes", "2", "--scaled-eps", "1e-9", "--gamma", "0.95", "--json",
            "--no-plots", "--pretrain-epochs", "0", "--no-normalize", "--stop-within-noise", "0",
            "--stop-not-improving", "0"]  # fmt: skip
    command = [sys.executable, "-m", "apprenticeship.cli", *deep]
    environment = {**os.environ, "PYTHONPATH": SRC}
    start = time.perf_counter()
    process = subprocess.Popen([*command, "--out", str(tmp_path / "whole")], env=environment,
                               stdout=subprocess.DEVNULL)  # fmt: skip
    first_checkpoint = None
    while process.poll() is None:
        if first_checkpoint is None and (tmp_path / "whole" / MANIFEST_NAME).exists():
            first_checkpoint = time.perf_counter() - start
        time.sleep(0.01)
    duration = time.perf_counter() - start
    assert process.returncode == 0
    first_checkpoint = duration if first_checkpoint is None else first_checkpoint
    reference = ap.ApprenticeshipResult.load(tmp_path / "whole")
    rng = np.random.default_rng(3)
    outcomes = {"resumed": 0, "refused": 0}
    for index in range(6):
        folder = tmp_path / f"killed{index}"
        if index < 2:  # from before the first checkpoint to after it, timed from the start
            delay = rng.uniform(0.8 * first_checkpoint, 1.2 * first_checkpoint)
            killed_run([*command, "--out", str(folder)], float(delay))
        else:  # timed from the child's own first checkpoint, up to near the end
            delay = rng.uniform(0.0, 0.9 * (duration - first_checkpoint))
            killed_after_first_checkpoint([*command, "--out", str(folder)], folder, float(delay))
        try:
            code = main([*deep, "--out", str(folder), "--resume"])
        except SystemExit as stop:
            code = stop.code
        captured = capsys.readouterr()
        if code == 0:
            outcomes["resumed"] += 1
            resumed = ap.ApprenticeshipResult.load(folder)
            assert resumed.margins == reference.margins  # bit for bit
            np.testing.assert_array_equal(
                resumed.feature_expectations, reference.feature_expectations
            )
        else:
            outcomes["refused"] += 1
            assert code == 2 and len(captured.err.strip().splitlines()) == 1, captured.err
            assert "resume" in captured.err
    assert outcomes["resumed"] >= 3
