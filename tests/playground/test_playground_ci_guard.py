"""The browser test skips without Chromium locally, and fails without it on CI."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

BROWSER_TESTS = [
    Path(__file__).with_name(name)
    for name in ("test_playground_browser.py", "test_playground_highway_browser.py")
]


def run_browser_test(ci: bool, test: Path) -> subprocess.CompletedProcess[str]:
    env = {**os.environ, "PLAYGROUND_CHROMIUM": "/nonexistent/chromium"}
    env.pop("CI", None)
    if ci:
        env["CI"] = "true"
    command = [sys.executable, "-m", "pytest", "-q", "-rs", "-p", "no:cacheprovider"]
    return subprocess.run(
        [*command, str(test)], env=env, capture_output=True, text=True, timeout=120
    )


@pytest.mark.parametrize("test", BROWSER_TESTS, ids=lambda path: path.stem)
@pytest.mark.parametrize("ci", [False, True])
def test_missing_chromium_skips_locally_and_fails_on_ci(ci: bool, test: Path) -> None:
    outcome = run_browser_test(ci, test)
    if ci:
        assert outcome.returncode != 0
        assert "CI=true but no Chromium" in outcome.stdout + outcome.stderr
    else:
        assert outcome.returncode in (0, 5), outcome.stdout  # 5: nothing left to run
        assert "skipped" in outcome.stdout and "no Chromium" in outcome.stdout
