"""Every user error on the command line: one line naming the problem and the fix, exit 2.

Missing extras are simulated by blocking their import (``sys.modules[name] = None`` makes
``import name`` raise ``ModuleNotFoundError``).
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

import apprenticeship as ap
from apprenticeship._extras import MissingExtraError, missing_extra, require_extra
from apprenticeship.cli import main
from conftest import cli_user_error


def block_modules(monkeypatch: pytest.MonkeyPatch, *names: str) -> None:
    """Make ``import name`` (and its submodules) fail as if the package were not installed."""
    for loaded in list(sys.modules):
        if loaded.split(".")[0] in names:
            monkeypatch.delitem(sys.modules, loaded)
    for name in names:
        monkeypatch.setitem(sys.modules, name, None)


user_error = cli_user_error


def cartpole_demonstrations(path: Path) -> Path:
    """A valid two-step CartPole demonstration file."""
    demos = ap.Demonstrations(
        observations=np.zeros((3, 4), dtype=np.float32),
        actions=np.array([0, 1]),
        offsets=np.array([0, 2]),
        terminated=np.array([False]),
        truncated=np.array([True]),
    )
    ap.save_demonstrations(demos, path)
    return path


# ---------------------------------------------------------------------- learn
def test_learn_demos_on_a_tabular_env_is_refused(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    error = user_error(capsys, ["learn", "--env", "gridworld", "--demos", str(tmp_path / "x")])
    assert "--demos is for Gymnasium environments" in error and "-m N" in error


def test_learn_an_unknown_env_names_it(capsys: pytest.CaptureFixture[str]) -> None:
    pytest.importorskip("gymnasium")
    pytest.importorskip("stable_baselines3")
    error = user_error(capsys, ["learn", "--env", "NoSuchEnv-v9", "--demos", "x"])
    assert "--env NoSuchEnv-v9 is neither a tabular task" in error and "gridworld" in error


def test_learn_a_missing_demos_file_names_it(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    pytest.importorskip("gymnasium")
    pytest.importorskip("stable_baselines3")
    missing = tmp_path / "nothing.npz"
    error = user_error(capsys, ["learn", "--env", "CartPole-v1", "--demos", str(missing)])
    assert f"--demos {missing} does not exist" in error


def test_learn_gymnasium_without_stable_baselines3_names_the_extra(
    capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch, tmp_path: Path
) -> None:
    pytest.importorskip("gymnasium")
    demos = cartpole_demonstrations(tmp_path / "cartpole.npz")
    block_modules(monkeypatch, "stable_baselines3")
    error = user_error(capsys, ["learn", "--env", "CartPole-v1", "--demos", str(demos)])
    assert "needs stable_baselines3" in error
    assert "pip install 'apprenticeship[deep]'" in error


# ---------------------------------------------------------------------- gridworld
def test_gridworld_save_into_a_missing_folder_fails_before_planning(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    target = tmp_path / "missing" / "dir" / "x.npz"
    error = user_error(
        capsys,
        ["gridworld", "--size", "8", "--macrocell", "4", "--save-demonstrations", str(target)],
    )
    assert "does not exist" in error and "mkdir -p" in error
    assert not target.parent.exists()


def test_an_os_error_from_a_handler_is_one_line(
    capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    import apprenticeship.cli.tabular as tabular

    def denied(*_: object) -> int:
        raise PermissionError(13, "Permission denied", "/root/secret.npz")

    monkeypatch.setattr(tabular, "run_bounds", denied)
    error = user_error(capsys, ["bounds", "--features", "2", "--gamma", "0.9", "--eps", "0.1"])
    assert "cannot access /root/secret.npz: Permission denied" in error


# ---------------------------------------------------------------------- plot
@pytest.fixture(scope="module")
def saved_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("run") / "run"
    code = main(
        ["learn", "--size", "16", "--macrocell", "4", "-m", "5", "--max-iterations", "2",
         "--out", str(out), "--no-plots", "--json"]
    )  # fmt: skip
    assert code == 0
    return out


def test_plot_without_matplotlib_names_the_extra(
    capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch, saved_run: Path
) -> None:
    capsys.readouterr()
    block_modules(monkeypatch, "matplotlib")
    error = user_error(capsys, ["plot", str(saved_run)])
    assert "needs matplotlib" in error and "pip install 'apprenticeship[plots]'" in error


def test_learn_without_matplotlib_still_saves_and_says_no_plots(
    capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch, tmp_path: Path
) -> None:
    block_modules(monkeypatch, "matplotlib")
    out = tmp_path / "run"
    code = main(
        ["learn", "--size", "16", "--macrocell", "4", "-m", "5", "--max-iterations", "2",
         "--out", str(out)]
    )  # fmt: skip
    assert code == 0
    assert "no plots:" in capsys.readouterr().err and (out / "result.json").exists()


# ---------------------------------------------------------------------- reproduce highway
@pytest.mark.slow
def test_reproduce_highway_without_pillow_does_not_claim_gifs(
    capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch, tmp_path: Path
) -> None:
    block_modules(monkeypatch, "PIL")
    out = tmp_path / "highway"
    code = main(
        ["reproduce", "highway", "--iterations", "1", "--executor", "serial", "--out", str(out)]
    )
    assert code == 0
    captured = capsys.readouterr()
    assert not list(out.glob("*.gif"))
    assert "GIF" not in captured.out.splitlines()[-1]
    assert "no GIFs: Pillow is not installed" in captured.err


# ---------------------------------------------------------------------- the helper
def test_require_extra_names_purpose_and_extra(monkeypatch: pytest.MonkeyPatch) -> None:
    block_modules(monkeypatch, "ray")
    with pytest.raises(MissingExtraError, match=r"executor='ray' needs ray.*\[ray\]") as caught:
        require_extra("ray", "executor='ray'")
    assert isinstance(caught.value, ImportError)  # `except ImportError` keeps working
    assert missing_extra(caught.value) == str(caught.value)


def test_a_plain_module_not_found_of_an_extra_is_recognised() -> None:
    message = missing_extra(ModuleNotFoundError("No module named 'torch'", name="torch"))
    assert message is not None and "pip install 'apprenticeship[deep]'" in message
    # Not an extra: a bug or a broken installation, which keeps its traceback.
    assert missing_extra(ModuleNotFoundError("No module named 'numpyy'", name="numpyy")) is None
    assert missing_extra(ImportError("cannot import name 'x' from 'y'")) is None


def test_pyplot_without_matplotlib_raises_the_missing_extra_error(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    from apprenticeship.experiments.plots import pyplot

    block_modules(monkeypatch, "matplotlib")
    with pytest.raises(MissingExtraError, match=r"plots needs matplotlib"):
        pyplot()
