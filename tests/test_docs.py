"""The documentation site: it builds with warnings as errors (every gallery example executes),
its API reference covers every public name, and the prose pages' Python blocks run."""

from __future__ import annotations

import importlib
import os
import posixpath
import re
import subprocess
import sys
from pathlib import Path

import pytest

import apprenticeship as ap

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
#: The public subpackages whose ``__all__`` the reference must cover.
SUBPACKAGES = (
    "algorithms", "baselines", "cli", "data", "envs", "experiments.compare", "inner_loops", "irl",
    "planning", "playground", "tabular", "worlds",
)  # fmt: skip


def _prose_pages() -> list[Path]:
    return sorted(p for p in DOCS.rglob("*.md") if "_build" not in p.parts)


@pytest.fixture(scope="module")
def built_site(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """``make docs``'s command into a fresh directory (minutes: the gallery runs)."""
    pytest.importorskip("sphinx")
    out = tmp_path_factory.mktemp("docs") / "html"
    env = {**os.environ, "PYTHONPATH": str(ROOT / "src"), "MPLBACKEND": "Agg"}
    result = subprocess.run(
        [sys.executable, "-m", "sphinx", "-W", "--keep-going", "-q", "-b", "html",
         "-D", "sphinx_gallery_conf.run_stale_examples=1",  # run every example, even unchanged
         str(DOCS), str(out)],
        capture_output=True, text=True, env=env, timeout=1200,
    )  # fmt: skip
    assert result.returncode == 0, f"the docs build failed:\n{result.stderr[-6000:]}"
    return out


def _inventory(site: Path) -> set[str]:
    from sphinx.util.inventory import InventoryFile

    with (site / "objects.inv").open("rb") as stream:
        inventory = InventoryFile.load(stream, "", posixpath.join)
    data = getattr(inventory, "data", inventory)
    return {name for entries in data.values() for name in entries}


@pytest.mark.slow
def test_every_public_name_is_in_the_built_reference(built_site: Path) -> None:
    documented = _inventory(built_site)
    missing = [f"apprenticeship.{n}" for n in ap.__all__ if f"apprenticeship.{n}" not in documented]
    for package in SUBPACKAGES:
        module = importlib.import_module(f"apprenticeship.{package}")
        for name in module.__all__:
            # a re-export of a top-level name is documented once, on the top-level page
            shared = getattr(ap, name, None) is getattr(module, name)
            if f"apprenticeship.{package}.{name}" not in documented and not (
                shared and f"apprenticeship.{name}" in documented
            ):
                missing.append(f"apprenticeship.{package}.{name}")
    assert not missing, f"not in the API reference: {missing}"


@pytest.mark.slow
def test_the_gallery_ran_and_drew_its_figures(built_site: Path) -> None:
    examples = sorted(p.stem for p in (ROOT / "examples").glob("plot_*.py"))
    assert len(examples) >= 6
    for stem in examples:
        page = (built_site / "auto_examples" / f"{stem}.html").read_text()
        assert re.search(rf"sphx_glr_{stem}_\d+\.png", page), f"{stem} drew no figure"


@pytest.mark.slow
def test_the_cli_reference_comes_from_the_parser(built_site: Path) -> None:
    page = (built_site / "cli.html").read_text()
    for command in ("learn", "compare", "reproduce", "playground", "--version"):
        assert command in page


@pytest.mark.slow
@pytest.mark.parametrize("page", _prose_pages(), ids=lambda p: str(p.relative_to(DOCS)))
def test_prose_python_blocks_run(
    page: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    blocks = re.findall(r"```python\n(.*?)```", page.read_text(), flags=re.DOTALL)
    monkeypatch.chdir(tmp_path)  # blocks may write files (a result, demonstrations)
    namespace: dict[str, object] = {}
    for block in blocks:  # a page's blocks run in order, sharing one namespace
        exec(compile(block, str(page), "exec"), namespace)


def test_intersphinx_is_offline() -> None:
    """Every intersphinx inventory is a local file of docs/_inventories (no network at build)."""
    text = (DOCS / "conf.py").read_text()
    mapping = text[text.index("intersphinx_mapping") :]
    mapping = mapping[: mapping.index("\n}\n")]
    for project in ("numpy", "scipy", "gymnasium", "stable-baselines3"):
        assert f'"{project}"' in mapping
        assert (DOCS / "_inventories" / f"{project}.inv").is_file()
    assert "objects.inv" not in mapping and "None" not in mapping
