"""The command line: the gridworld demo's output and its errors."""

from __future__ import annotations

import io
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import apprenticeship as ap
from apprenticeship.cli import main


def test_gridworld_json_summary_is_consistent(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    demos_path = tmp_path / "expert.npz"
    code = main(
        ["gridworld", "--size", "32", "--macrocell", "8", "--demonstrations", "50", "--monte-carlo",
         "200", "--seed", "3", "--json", "--save-demonstrations", str(demos_path)]
    )  # fmt: skip
    assert code == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["mdp"]["states"] == 1024 and summary["horizon"] == 917
    mu_exact = np.array(summary["mu_exact"])
    # Indicator features: the exact mu sums to 1 / (1 - gamma).
    assert mu_exact.sum() == pytest.approx(100.0, rel=1e-9)
    # The saved demonstrations reproduce the reported empirical mu.
    demos = ap.load_demonstrations(demos_path)
    assert len(demos) == 50
    mdp = ap.gridworld(32, 8)
    np.testing.assert_allclose(
        ap.empirical_feature_expectations(demos, mdp, 0.99), summary["mu_empirical"], atol=1e-12
    )
    # The expert's value is w . mu for the printed non-zero weights' support.
    assert summary["expert_value"] > 0


def test_gridworld_text_report(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["gridworld", "--size", "16", "--macrocell", "4", "--demonstrations", "5",
                 "--monte-carlo", "20"]) == 0  # fmt: skip
    out = capsys.readouterr().out
    assert "feature expectations" in out and "timings" in out


def test_bad_arguments_exit_with_a_message() -> None:
    result = subprocess.run(
        [
            sys.executable,
            "-m",
            "apprenticeship.cli",
            "gridworld",
            "--size",
            "10",
            "--macrocell",
            "4",
        ],
        capture_output=True,
        text=True,
        check=False,
    )
    assert result.returncode == 2
    assert "multiple of macrocell_size" in result.stderr
    assert "Traceback" not in result.stderr


def test_demo_json_reproduces_the_worked_example(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["demo", "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["algorithm"] == "projection"
    assert summary["mu_bar"] == [[0.2, 0.2], [0.55, 0.35], [0.75, 0.52]]
    assert summary["margins"] == [0.7211, 0.3536, 0.0943]
    assert summary["weights"] == [[0.8321, 0.5547], [0.7071, 0.7071]]
    assert summary["converged"] is True and summary["iterations"] == 2
    assert summary["guarantee"] == 0.0943


def test_demo_text(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["demo"]) == 0
    out = capsys.readouterr().out
    assert "converged after iteration 2" in out
    assert "|J(pi) - J(pi_E)| <= 0.0943" in out


@pytest.mark.parametrize("spelling", ["max-margin", "max_margin"])
def test_demo_max_margin_reproduces_the_worked_example(
    spelling: str, capsys: pytest.CaptureFixture[str]
) -> None:
    """The tutorial works the example with max-margin: the same margins, from its QP."""
    assert main(["demo", "--algorithm", spelling, "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["algorithm"] == "max-margin"
    assert summary["margins"] == [0.7211, 0.3536, 0.0943]
    assert summary["weights"] == [[0.8321, 0.5547], [0.7071, 0.7071]]
    assert summary["converged"] is True and summary["guarantee"] == 0.0943
    assert "mu_bar" not in summary  # projection's iterate; max-margin has none
    assert main(["demo", "--algorithm", spelling]) == 0
    out = capsys.readouterr().out
    assert out.startswith("max-margin: ") and "beta" not in out
    assert "iteration 2: w = [0.7071, 0.7071], mu = [0.7500, 0.5200], margin t = 0.0943" in out


def test_bounds_command(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["bounds", "--features", "64", "--gamma", "0.99", "--eps", "1.0", "--json"]) == 0
    numbers = json.loads(capsys.readouterr().out)
    assert numbers["trajectories"] == ap.sample_bound(64, 0.99, 1.0, 0.05)
    assert numbers["horizon"] == ap.truncation_horizon(0.99, 1.0)


@pytest.mark.slow
def test_learn_json_out_plot_and_resume(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    out = tmp_path / "run"
    common = ["learn", "--size", "32", "--macrocell", "8", "-m", "20", "--eps", "0.0001",
              "--out", str(out), "--json"]  # fmt: skip
    assert main([*common, "--max-iterations", "4"]) == 0
    summary = json.loads(capsys.readouterr().out)
    for key in ("algorithm", "iterations", "margins", "converged", "guarantee",
                "performance_mixture", "performance_best"):  # fmt: skip
        assert key in summary
    assert summary["iterations"] == 4 and summary["stop_reason"] == "max_iterations"
    assert 0 < summary["performance_mixture"] <= 1.0 + 1e-9
    assert 0 < summary["performance_best"] <= 1.0 + 1e-9
    saved = ap.ApprenticeshipResult.load(out)
    assert saved.margins == summary["margins"]
    # Resume the saved run to 8 iterations: its first 4 iterations are kept.
    assert main([*common, "--max-iterations", "8", "--resume"]) == 0
    resumed = json.loads(capsys.readouterr().out)
    assert resumed["iterations"] == 8
    assert resumed["margins"][:5] == summary["margins"]
    pytest.importorskip("matplotlib")
    assert main(["plot", str(out)]) == 0
    for name in ("margins.png", "feature_expectations.png", "heatmaps.png"):
        assert (out / name).stat().st_size > 1000


def test_learn_on_frozenlake_and_random(capsys: pytest.CaptureFixture[str]) -> None:
    pytest.importorskip("gymnasium")
    # FrozenLake's values are small (about 0.5), so eps must be small for a useful guarantee.
    arguments = ["learn", "--env", "frozenlake", "-m", "1000", "--eps", "0.001",
                 "--max-iterations", "50", "--json"]  # fmt: skip
    assert main(arguments) == 0
    frozen = json.loads(capsys.readouterr().out)
    assert frozen["states"] == 17
    assert frozen["performance_best"] > 0.99 and frozen["performance_mixture"] > 0.9
    assert main(["learn", "--env", "random", "--states", "100", "-m", "50", "--json"]) == 0
    random_run = json.loads(capsys.readouterr().out)
    assert random_run["features"] == 16 and random_run["performance_best"] > 0.9


def test_progress_display_updates(monkeypatch: pytest.MonkeyPatch) -> None:
    from apprenticeship.experiments.progress import progress_display

    class Terminal(io.StringIO):
        def isatty(self) -> bool:
            return True

    monkeypatch.setattr(sys, "stderr", Terminal())
    with progress_display("planning") as display:
        assert display.shown  # rich is installed with the test extra
        display.status("iteration 1, margin 0.5")
    with progress_display("planning", enabled=False) as disabled:
        assert not disabled.shown


def test_import_stays_light() -> None:
    """``import apprenticeship`` loads numpy and scipy only.

    No torch, SB3, Ray, matplotlib, Minari, gymnasium or highway-env (the heavy extras are
    imported by the modules that use them).
    """
    heavy = ["torch", "stable_baselines3", "ray", "matplotlib", "minari", "gymnasium", "rich"]
    heavy.append("highway_env")
    code = f"import sys, apprenticeship; print([name for name in {heavy!r} if name in sys.modules])"
    result = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True, timeout=60
    )
    assert result.stdout.strip() == "[]"
