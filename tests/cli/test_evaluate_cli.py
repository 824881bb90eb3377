"""``evaluate`` / ``export`` refusals and ``learn --learner-setting``: one line and exit 2."""

from __future__ import annotations

from pathlib import Path

import pytest

from apprenticeship.cli import main
from apprenticeship.cli.common import key_json


def _fails(arguments: list[str], capsys: pytest.CaptureFixture[str]) -> str:
    with pytest.raises(SystemExit) as exit_info:
        main(arguments)
    assert exit_info.value.code == 2
    return capsys.readouterr().err


def test_evaluate_and_export_refuse_a_folder_that_is_no_deep_run(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert "manifest" in _fails(["evaluate", str(tmp_path), "--episodes", "2"], capsys)
    assert "manifest" in _fails(["export", str(tmp_path), "--out", str(tmp_path / "m.zip")], capsys)
    error = _fails(["evaluate", str(tmp_path), "--gif", str(tmp_path / "no" / "x.gif")], capsys)
    assert "does not exist" in error


def test_learner_settings_are_key_json_pairs(capsys: pytest.CaptureFixture[str]) -> None:
    assert key_json("net_arch=[64, 64]") == ("net_arch", [64, 64])
    assert key_json('policy_kwargs={"log_std_init": -1}') == ("policy_kwargs", {"log_std_init": -1})
    error = _fails(["learn", "--env", "CartPole-v1", "--learner-setting", "gamma"], capsys)
    assert "write KEY=JSON" in error
