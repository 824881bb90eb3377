"""`python -m apprenticeship` (and `-m apprenticeship.cli`) is the `apprenticeship` command."""

from __future__ import annotations

import subprocess
import sys

import pytest

import apprenticeship


@pytest.mark.parametrize("module", ["apprenticeship", "apprenticeship.cli"])
def test_python_dash_m_runs_the_command(module: str) -> None:
    completed = subprocess.run(
        [sys.executable, "-m", module, "--version"], capture_output=True, text=True, check=False
    )
    assert completed.returncode == 0, completed.stderr
    assert completed.stdout.strip() == f"apprenticeship {apprenticeship.__version__}"


def test_python_dash_m_refuses_an_unknown_command_with_exit_2() -> None:
    completed = subprocess.run(
        [sys.executable, "-m", "apprenticeship", "no-such-command"],
        capture_output=True,
        text=True,
        check=False,
    )
    assert completed.returncode == 2
    assert "no-such-command" in completed.stderr
