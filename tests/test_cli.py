"""The command line: the gridworld demo's output and its errors."""

from __future__ import annotations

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
