"""The old module paths (``apprenticeship.mdp``, ...) stay importable for one release.

Each is the module at its new path, imported with a DeprecationWarning, and nothing is imported
early.
"""

from __future__ import annotations

import importlib
import importlib.machinery
import subprocess
import sys
from pathlib import Path

import pytest

import apprenticeship as ap
from apprenticeship._moved_modules import MOVED_MODULES

NEEDS_GYMNASIUM = {"apprenticeship.network_policies"}


def _skip_without_gymnasium(old: str) -> None:
    if old in NEEDS_GYMNASIUM:
        pytest.importorskip("gymnasium")


@pytest.mark.parametrize(("old", "new"), sorted(MOVED_MODULES.items()))
def test_an_old_path_is_the_new_module_with_a_warning(
    old: str, new: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    _skip_without_gymnasium(old)
    monkeypatch.delitem(sys.modules, old, raising=False)
    with pytest.warns(DeprecationWarning, match=rf"^{old} moved to {new};") as record:
        module = importlib.import_module(old)
    assert module is importlib.import_module(new)
    # The module keeps its own name and spec (the import system's copy of the old one is undone).
    assert module.__name__ == new and module.__spec__ is not None and module.__spec__.name == new
    assert sys.modules[old] is module
    # The warning points at the line that imported the old path, not into the import system.
    assert Path(record[0].filename).resolve() == Path(__file__).resolve()


@pytest.mark.parametrize("old", sorted(MOVED_MODULES))
def test_no_file_is_left_at_an_old_path(old: str) -> None:
    """The moves are plain renames: the path finder finds nothing at the old names."""
    assert importlib.machinery.PathFinder.find_spec(old, list(ap.__path__)) is None


def test_names_imported_from_an_old_path_are_the_public_ones(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    for old in ("apprenticeship.mdp", "apprenticeship.demonstrations"):
        monkeypatch.delitem(sys.modules, old, raising=False)
    with pytest.warns(DeprecationWarning, match="apprenticeship.tabular.mdp"):
        from apprenticeship.mdp import TabularMDP
    with pytest.warns(DeprecationWarning, match="apprenticeship.data.demonstrations"):
        from apprenticeship.demonstrations import Demonstrations
    assert TabularMDP is ap.TabularMDP and Demonstrations is ap.Demonstrations


def test_an_old_path_as_an_attribute_of_the_package(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delitem(sys.modules, "apprenticeship.rewards", raising=False)
    monkeypatch.delattr(ap, "rewards", raising=False)
    with pytest.warns(DeprecationWarning, match="apprenticeship.tabular.rewards") as record:
        rewards = ap.rewards
    assert Path(record[0].filename).resolve() == Path(__file__).resolve()
    assert rewards is sys.modules["apprenticeship.tabular.rewards"]
    with pytest.raises(AttributeError, match="no attribute 'not_a_module'"):
        _ = ap.not_a_module


def test_the_finder_imports_nothing_until_an_old_path_is_imported() -> None:
    """A fresh ``import apprenticeship`` warns about nothing and leaves unneeded moved modules out.

    The network policies, which import gymnasium, stay unimported.
    """
    code = (
        "import sys, apprenticeship\n"
        "print('apprenticeship.envs.policies' in sys.modules, 'gymnasium' in sys.modules)\n"
    )
    result = subprocess.run(
        [sys.executable, "-W", "error::DeprecationWarning", "-c", code],
        capture_output=True,
        text=True,
        check=True,
        timeout=60,
    )
    assert result.stdout.split() == ["False", "False"]
