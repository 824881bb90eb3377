"""The public errors (``apprenticeship.errors``) and the shared type aliases.

One base, one class per failure, the builtin bases kept, every class exported from the top level and
still importable from its old home; and the shared type aliases of ``apprenticeship.type_aliases``.
"""

from __future__ import annotations

import ast
import importlib
import inspect
import typing
from pathlib import Path

import pytest

import apprenticeship as ap
from apprenticeship import errors, type_aliases

#: Each class, its documented builtin base, and the old homes that still give it by name.
ERRORS = {
    "StoredFileError": (ValueError, ["apprenticeship.data.storage"]),
    "DemonstrationFormatError": (ValueError, ["apprenticeship.data.demonstrations"]),
    "ResultFormatError": (
        ValueError,
        ["apprenticeship.algorithms", "apprenticeship.algorithms.result"],
    ),
    "CheckpointFormatError": (
        ValueError,
        ["apprenticeship.inner_loops.sb3_checkpoint", "apprenticeship.inner_loops.sb3"],
    ),
    "DirectoryLockedError": (ValueError, ["apprenticeship.data.storage"]),
    "SolverConvergenceError": (RuntimeError, ["apprenticeship._linear"]),
    "MissingExtraError": (ImportError, ["apprenticeship._extras"]),
    "MaxEntDivergenceWarning": (RuntimeWarning, ["apprenticeship.irl.maxent"]),
    "MaxEntShiftWarning": (RuntimeWarning, ["apprenticeship.irl.maxent"]),
    "NotImprovingWarning": (RuntimeWarning, []),
    "ApprenticeshipDeprecationWarning": (DeprecationWarning, []),
}
NEEDS_GYMNASIUM = {"apprenticeship.inner_loops.sb3"}


def test_the_table_covers_every_class_of_the_module() -> None:
    defined = {
        name
        for name, value in vars(errors).items()
        if inspect.isclass(value) and value.__module__ == errors.__name__
    }
    assert defined == set(ERRORS) | {"ApprenticeshipError", "ApprenticeshipWarning"}
    assert set(errors.__all__) == defined


@pytest.mark.parametrize("name", sorted(ERRORS))
def test_each_class_keeps_its_builtin_base_under_the_package_base(name: str) -> None:
    cls = getattr(errors, name)
    builtin, _ = ERRORS[name]
    assert issubclass(cls, builtin)
    package_base = ap.ApprenticeshipWarning if issubclass(cls, Warning) else ap.ApprenticeshipError
    assert issubclass(cls, package_base)
    # Raised, it is caught by a handler of either base.
    for handler in (builtin, package_base):
        with pytest.raises(handler):
            raise cls("a message")


@pytest.mark.parametrize("name", sorted(ERRORS))
def test_each_class_is_exported_and_keeps_its_old_homes(name: str) -> None:
    cls = getattr(errors, name)
    assert name in ap.__all__ and getattr(ap, name) is cls
    for home in ERRORS[name][1]:
        if home in NEEDS_GYMNASIUM:
            pytest.importorskip("gymnasium")
        assert getattr(importlib.import_module(home), name) is cls


def test_the_bases_are_exported_and_apart() -> None:
    assert {"ApprenticeshipError", "ApprenticeshipWarning"} <= set(ap.__all__)
    assert not issubclass(ap.ApprenticeshipWarning, ap.ApprenticeshipError)
    file_errors = ("DemonstrationFormatError", "ResultFormatError", "CheckpointFormatError")
    assert all(issubclass(getattr(ap, name), ap.StoredFileError) for name in file_errors)


def test_every_deprecation_the_library_warns_of_has_the_package_class() -> None:
    """A plain ``DeprecationWarning`` would escape the filter that makes ours errors in the tests.

    (``pyproject.toml``'s ``filterwarnings``.)
    """
    plain = {"DeprecationWarning", "PendingDeprecationWarning", "FutureWarning"}
    own, found = [], []
    for path in sorted(Path(ap.__file__).parent.rglob("*.py")):
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if not (isinstance(node, ast.Call) and ast.unparse(node.func) == "warnings.warn"):
                continue
            categories = [*node.args[1:2], *(k.value for k in node.keywords if k.arg == "category")]
            names = {ast.unparse(category) for category in categories}
            if names & plain:
                found.append(f"{path.name}:{node.lineno}")
            own.extend(names & {"ApprenticeshipDeprecationWarning"})
    assert own and not found


def imported_modules(module: object) -> set[str]:
    tree = ast.parse(inspect.getsource(module))  # type: ignore[arg-type]
    found: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            found.add("." * node.level + (node.module or ""))
    return found


def test_the_bottom_modules_import_nothing_of_the_package() -> None:
    """Every module may import them (the import-linter layers say so too)."""
    assert imported_modules(errors) == {"__future__"}
    assert not {
        name for name in imported_modules(type_aliases) if name.startswith(("apprenticeship", "."))
    }


def test_a_damaged_demonstration_file_raises_the_package_error(tmp_path: Path) -> None:
    path = tmp_path / "demos.npz"
    path.write_bytes(b"not a zip archive")
    with pytest.raises(ap.ApprenticeshipError) as caught:
        ap.load_demonstrations(path)
    assert type(caught.value) is ap.DemonstrationFormatError


def test_a_missing_extra_is_an_import_error_naming_the_extra() -> None:
    from apprenticeship._extras import require_extra

    with pytest.raises(ImportError, match=r"pip install 'apprenticeship\[deep\]'") as caught:
        require_extra("no_such_module_for_the_test", "the test", extra="deep")
    assert isinstance(caught.value, ap.MissingExtraError)


# ---------------------------------------------------------------------- type aliases
def test_the_type_aliases_are_those_of_the_signatures() -> None:
    assert set(type_aliases.__all__) == {
        "FeatureFunction",
        "PlanningCallback",
        "SB3Algorithm",
        "SeedLike",
    }
    # The old homes give the same objects.
    from apprenticeship._validation import SeedLike
    from apprenticeship.features import FeatureFunction
    from apprenticeship.planning import PlanningCallback

    assert SeedLike is type_aliases.SeedLike
    assert FeatureFunction is type_aliases.FeatureFunction
    assert PlanningCallback is type_aliases.PlanningCallback
    # The public signatures name them: the annotation resolves to the alias itself.
    assert typing.get_type_hints(ap.random_mdp)["seed"] == type_aliases.SeedLike
    assert typing.get_type_hints(ap.policy_iteration)["callback"] == (
        type_aliases.PlanningCallback | None
    )


def test_the_old_learner_names_are_deprecated_aliases() -> None:
    pytest.importorskip("gymnasium")
    from apprenticeship.experiments import compare
    from apprenticeship.experiments.compare import learners
    from apprenticeship.inner_loops import sb3

    assert sb3.Learner is type_aliases.SB3Algorithm and "SB3Algorithm" in sb3.__all__
    for module in (compare, learners):
        with pytest.warns(ap.ApprenticeshipDeprecationWarning, match="use ComparedAlgorithm"):
            assert module.Learner is compare.ComparedAlgorithm
    assert "Learner" not in compare.__all__ and "ComparedAlgorithm" in compare.__all__
    with pytest.raises(AttributeError):
        _ = compare.NotAName
