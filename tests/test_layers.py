"""The package's layer rules.

The import-linter contracts in pyproject.toml, plus two checks that need no extra tool (no module
reads another module's ``_private`` names; no import cycles between sibling modules), so they also
run where import-linter is not installed.
"""

from __future__ import annotations

import ast
import os
import shutil
import subprocess
import sys
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import pytest

PROJECT_ROOT = Path(__file__).resolve().parent.parent
SOURCE_ROOT = PROJECT_ROOT / "src"
PACKAGE = "apprenticeship"


def module_name(path: Path) -> str:
    """``src/apprenticeship/planning/soft.py`` -> ``apprenticeship.planning.soft``."""
    parts = path.relative_to(SOURCE_ROOT).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


MODULE_PATHS = {module_name(path): path for path in sorted((SOURCE_ROOT / PACKAGE).rglob("*.py"))}


def is_private(name: str) -> bool:
    return name.startswith("_") and not (name.startswith("__") and name.endswith("__"))


@dataclass(frozen=True)
class ImportedName:
    """One name that a module of the package reads from another module of the package."""

    importer: str
    line: int
    module: str
    name: str

    def __str__(self) -> str:
        return f"{self.importer}:{self.line} uses {self.module}.{self.name}"


def absolute_module(importer: str, node: ast.ImportFrom) -> str:
    """The module a ``from ... import`` names, with relative imports resolved."""
    if node.level == 0:
        return node.module or ""
    is_package = MODULE_PATHS[importer].name == "__init__.py"
    base = importer.split(".")
    base = base[: len(base) - node.level + (1 if is_package else 0)]
    return ".".join([*base, *([node.module] if node.module else [])])


def dotted(node: ast.expr) -> list[str] | None:
    """``a.b.c`` as ``["a", "b", "c"]``; None for anything that is not a plain attribute chain."""
    if isinstance(node, ast.Name):
        return [node.id]
    if isinstance(node, ast.Attribute):
        head = dotted(node.value)
        return None if head is None else [*head, node.attr]
    return None


def parse(module: str) -> ast.Module:
    return ast.parse(MODULE_PATHS[module].read_text(encoding="utf-8"))


def names_read(importer: str, tree: ast.Module) -> Iterator[ImportedName]:
    """Every name ``importer`` (parsed as ``tree``) reads from a package module.

    ``from m import x`` and ``alias.x`` where ``alias`` is bound to a package module by an
    import anywhere in it.
    """
    module_aliases: dict[str, str] = {}
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                if alias.name.split(".")[0] == PACKAGE:
                    bound = alias.asname or alias.name.split(".")[0]
                    module_aliases[bound] = alias.name if alias.asname else PACKAGE
        elif isinstance(node, ast.ImportFrom):
            source = absolute_module(importer, node)
            if source.split(".")[0] != PACKAGE:
                continue
            for alias in node.names:
                if f"{source}.{alias.name}" in MODULE_PATHS:
                    module_aliases[alias.asname or alias.name] = f"{source}.{alias.name}"
                else:
                    yield ImportedName(importer, node.lineno, source, alias.name)
    for node in ast.walk(tree):
        if not isinstance(node, ast.Attribute):
            continue
        # ``alias.sub.name``: the first part past the longest module prefix is the name read (an
        # inner chain of a longer one may report the same name again).
        chain = dotted(node)
        if chain is None or chain[0] not in module_aliases:
            continue
        module = module_aliases[chain[0]]
        for part in chain[1:]:
            if f"{module}.{part}" not in MODULE_PATHS:
                yield ImportedName(importer, node.lineno, module, part)
                break
            module = f"{module}.{part}"


def private_class_members(tree: ast.Module) -> set[str]:
    """The ``_private`` methods and attributes the module's classes define.

    In the class body or as ``self._x = ...``.
    """
    members: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.ClassDef):
            for statement in node.body:
                if isinstance(statement, (ast.FunctionDef, ast.AsyncFunctionDef)):
                    members.add(statement.name)
                elif isinstance(statement, ast.AnnAssign) and isinstance(
                    statement.target, ast.Name
                ):
                    members.add(statement.target.id)
        elif (
            isinstance(node, ast.Attribute)
            and isinstance(node.ctx, ast.Store)
            and isinstance(node.value, ast.Name)
            and node.value.id == "self"
        ):
            members.add(node.attr)
    return {member for member in members if is_private(member)}


def private_member_uses(
    importer: str, tree: ast.Module, members_elsewhere: dict[str, str]
) -> Iterator[ImportedName]:
    """``obj._x`` where ``_x`` is a private member of a class of another package module.

    The member is named in ``members_elsewhere`` (member -> module) and is of no class of
    ``importer`` itself.
    """
    own = private_class_members(tree)
    for node in ast.walk(tree):
        if (
            isinstance(node, ast.Attribute)
            and node.attr in members_elsewhere
            and node.attr not in own
            and not (isinstance(node.value, ast.Name) and node.value.id in {"self", "cls"})
        ):
            yield ImportedName(importer, node.lineno, members_elsewhere[node.attr], node.attr)


def private_name_uses() -> list[ImportedName]:
    """Each read of another module's ``_private`` name or of a private member of one of its classes.

    Imports of private modules are the private_modules contract's to judge: inside the package,
    ``apprenticeship._validation`` and ``apprenticeship._linear`` are public.
    """
    trees = {module: parse(module) for module in MODULE_PATHS}
    members = {
        member: module for module, tree in trees.items() for member in private_class_members(tree)
    }
    uses = {
        use
        for importer, tree in trees.items()
        for use in names_read(importer, tree)
        if is_private(use.name)
    }
    uses.update(
        use
        for importer, tree in trees.items()
        for use in private_member_uses(
            importer, tree, {m: owner for m, owner in members.items() if owner != importer}
        )
    )
    return sorted(uses, key=str)


def test_private_name_scanner_finds_both_spellings() -> None:
    """``from m import _x``, relative ones included, and ``alias._x`` are found.

    Public names, dunders and modules (the package-private core modules included) are not.
    """
    source = """
from apprenticeship.experiments.plots import _pyplot, __doc__
from apprenticeship import _validation
from apprenticeship._validation import check_gamma
from ..planning import _relative
import apprenticeship.planning.soft as soft
import apprenticeship


def lazy():
    from apprenticeship.planning.soft import _lazy
    soft._policy_matrix(apprenticeship.tabular.mdp._resolve_reward, apprenticeship._linear.solve)
    return soft.soft_value_iteration, _validation.check_finite
"""
    uses = names_read("apprenticeship.tabular.mdp", ast.parse(source))
    assert sorted({f"{use.module}.{use.name}" for use in uses if is_private(use.name)}) == [
        "apprenticeship.experiments.plots._pyplot",
        "apprenticeship.planning._relative",
        "apprenticeship.planning.soft._lazy",
        "apprenticeship.planning.soft._policy_matrix",
        "apprenticeship.tabular.mdp._resolve_reward",
    ]
    member_source = "class Own:\n    def _mine(self): ...\n\ndef f(mdp, o):\n"
    member_source += "    return mdp._resolve_reward(1), o._mine(), self._resolve_reward\n"
    mdp_module = "apprenticeship.tabular.mdp"
    members = {"_resolve_reward": mdp_module, "_mine": mdp_module}
    found = private_member_uses(
        "apprenticeship.tabular.policies", ast.parse(member_source), members
    )
    assert [(use.module, use.name, use.line) for use in found] == [
        ("apprenticeship.tabular.mdp", "_resolve_reward", 5)
    ]


def test_no_module_reads_another_modules_private_names() -> None:
    offenders = private_name_uses()
    assert not offenders, "make the helper public in its home module:\n" + "\n".join(
        map(str, offenders)
    )


def sibling_edges(parent: str) -> dict[str, set[str]]:
    """Imports between the children of ``parent``.

    Each import is charged to the two children that contain its importer and its imported module
    (imports inside a child are ignored).
    """
    children = {
        name for name in MODULE_PATHS if name.rpartition(".")[0] == parent and name != parent
    }

    def child_of(module: str) -> str | None:
        for child in children:
            if module == child or module.startswith(child + "."):
                return child
        return None

    edges: dict[str, set[str]] = {child: set() for child in children}
    for importer in MODULE_PATHS:
        source_child = child_of(importer)
        if source_child is None:
            continue
        for imported in imported_modules(importer):
            target_child = child_of(imported)
            if target_child is not None and target_child != source_child:
                edges[source_child].add(target_child)
    return edges


def imported_modules(importer: str) -> set[str]:
    """The package modules ``importer`` imports, lazy and TYPE_CHECKING imports included."""
    tree = parse(importer)
    found: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            source = absolute_module(importer, node)
            found.add(source)
            found.update(f"{source}.{alias.name}" for alias in node.names)
    return {module for module in found if module in MODULE_PATHS}


def find_cycle(edges: dict[str, set[str]]) -> list[str] | None:
    """One cycle of the directed graph, or None (depth-first search with three colours)."""
    state: dict[str, int] = {}
    path: list[str] = []

    def visit(node: str) -> list[str] | None:
        state[node] = 1
        path.append(node)
        for successor in sorted(edges.get(node, ())):
            if state.get(successor) == 1:
                return [*path[path.index(successor) :], successor]
            if successor not in state and (cycle := visit(successor)) is not None:
                return cycle
        state[node] = 2
        path.pop()
        return None

    for node in sorted(edges):
        if node not in state and (cycle := visit(node)) is not None:
            return cycle
    return None


def test_find_cycle_on_small_graphs() -> None:
    assert find_cycle({"a": {"b"}, "b": {"c"}, "c": set()}) is None
    assert find_cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == ["a", "b", "c", "a"]


@pytest.mark.parametrize(
    "parent", sorted(name for name, path in MODULE_PATHS.items() if path.name == "__init__.py")
)
def test_no_import_cycles_between_siblings(parent: str) -> None:
    cycle = find_cycle(sibling_edges(parent))
    assert cycle is None, f"import cycle among the children of {parent}: {' -> '.join(cycle)}"


def lint_imports_command() -> list[str] | None:
    """``lint-imports`` beside this interpreter or on PATH, or None when it is not installed."""
    beside = Path(sys.executable).with_name("lint-imports")
    if beside.exists():
        return [str(beside)]
    on_path = shutil.which("lint-imports")
    return [on_path] if on_path else None


def test_import_linter_contracts_hold() -> None:
    """``lint-imports`` keeps every contract in pyproject.toml.

    The layers, the engine, outer loops that see the inner-loop protocol only, no cycles,
    private modules.
    """
    command = lint_imports_command()
    if command is None:
        if os.environ.get("CI", "").lower() in {"1", "true", "yes"}:
            pytest.fail("lint-imports is missing: the test extra installs import-linter in CI")
        pytest.skip("lint-imports is not installed (pip install -e '.[test]' installs it)")
    environment = {
        **os.environ,
        "PYTHONPATH": os.pathsep.join(
            [str(SOURCE_ROOT), *filter(None, [os.environ.get("PYTHONPATH")])]
        ),
    }
    result = subprocess.run(
        [*command, "--no-cache"],
        cwd=PROJECT_ROOT,
        env=environment,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert result.returncode == 0, result.stdout + result.stderr
