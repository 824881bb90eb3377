"""The documentation site.

It builds with warnings as errors (every gallery example executes), its API reference covers every
public name, and the prose pages' Python blocks run.
"""

from __future__ import annotations

import importlib
import os
import posixpath
import re
import subprocess
import sys
from html.parser import HTMLParser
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


class _Resources(HTMLParser):
    """The URLs a page loads: ``<script src>``, every ``<link href>``, inline ``<style>``."""

    def __init__(self) -> None:
        super().__init__()
        self.urls: list[str] = []
        self.styles: list[str] = []
        self._in_style = False

    def handle_starttag(self, tag: str, attrs: list[tuple[str, str | None]]) -> None:
        values = dict(attrs)
        if tag == "script" and values.get("src"):
            self.urls.append(str(values["src"]))
        elif tag == "link" and values.get("href"):
            self.urls.append(str(values["href"]))
        self._in_style = tag == "style"

    def handle_endtag(self, tag: str) -> None:
        self._in_style = False

    def handle_data(self, data: str) -> None:
        if self._in_style:
            self.styles.append(data)


_EXTERNAL = re.compile(r"^\s*['\"]?(?:[a-z][a-z0-9+.-]*:)?//", re.IGNORECASE)
_FONT_FACE = re.compile(r"@font-face\s*{[^}]*}", re.IGNORECASE)
_CSS_URL = re.compile(r"url\(\s*([^)]*)\)", re.IGNORECASE)


def _external_font_urls(css: str) -> list[str]:
    return [url for face in _FONT_FACE.findall(css) for url in _CSS_URL.findall(face)
            if _EXTERNAL.match(url)]  # fmt: skip


@pytest.mark.slow
def test_no_page_loads_anything_from_the_network(built_site: Path) -> None:
    """Offline, every page renders.

    No script, style sheet, icon or font from another host, and the formulas' MathJax is the
    copy shipped with the site.
    """
    pages = [p for p in built_site.rglob("*.html") if ".doctrees" not in p.parts]
    assert len(pages) > 50
    offenders = []
    for page in pages:
        resources = _Resources()
        resources.feed(page.read_text(errors="replace"))
        offenders += [f"{page.name}: {url}" for url in resources.urls if _EXTERNAL.match(url)]
        offenders += [f"{page.name}: {url}" for css in resources.styles
                      for url in _external_font_urls(css)]  # fmt: skip
    for sheet in built_site.rglob("*.css"):
        offenders += [f"{sheet.name}: {url}" for url in _external_font_urls(sheet.read_text())]
    assert not offenders, f"external resources: {offenders[:20]}"
    theory = (built_site / "theory.html").read_text()
    scripts = re.findall(r'<script[^>]*src="([^"]*mathjax[^"]*)"', theory)
    assert scripts == ["_static/mathjax/tex-chtml.js"]
    assert (built_site / scripts[0]).stat().st_size > 100_000  # the renderer itself
    fonts = built_site / "_static" / "mathjax" / "output" / "chtml" / "fonts"
    assert len(list(fonts.rglob("*.woff"))) > 10  # its TeX fonts, loaded relative to the script


@pytest.mark.slow
def test_the_cli_reference_prints_options_as_typed(built_site: Path) -> None:
    """``--option`` stays two hyphens (no en dash) and quotes stay straight: copy-paste works."""
    text = re.sub(r"<[^>]+>", "", (built_site / "cli.html").read_text())
    assert "--scaled-eps" in text and "--demonstration-length" in text
    assert not re.search(r"[\u2013\u2014]\w", text), "an option printed with an en/em dash"
    assert "\u2019" not in text and "\u201c" not in text  # no curly quotes
    index = (built_site / "searchindex.js").read_text()
    assert "&#x27;" not in index and "&amp;" not in index  # the search page shows no entities


@pytest.mark.slow
def test_every_internal_anchor_lands(built_site: Path) -> None:
    """Every ``page.html#id`` link (viewcode's source pages among them) names an id there."""
    ids: dict[Path, set[str]] = {}
    broken = []
    for page in built_site.rglob("*.html"):
        if ".doctrees" in page.parts:
            continue
        for target, anchor in re.findall(r'href="([^"#:]*\.html)#([^"]+)"', page.read_text()):
            path = (page.parent / target).resolve()
            if not path.is_file():
                continue
            if path not in ids:
                ids[path] = set(re.findall(r'\bid="([^"]+)"', path.read_text()))
            if anchor not in ids[path]:
                broken.append(f"{page.relative_to(built_site)} -> {target}#{anchor}")
    assert not broken, f"{len(broken)} broken anchors: {broken[:10]}"


@pytest.mark.slow
def test_getting_started_links_the_names_it_lists(built_site: Path) -> None:
    """The table of every name and the tour's code link each name to its reference."""
    page = (built_site / "getting_started.html").read_text()
    references = set(re.findall(r'href="api/[^"#]+\.html#(apprenticeship\.[\w.]+)"', page))
    for name in ("apprenticeship.gridworld", "apprenticeship.TabularMDP.reward_table",
                 "apprenticeship.projection", "apprenticeship.maxent_irl",
                 "apprenticeship.inner_loops.sb3.StableBaselinesInnerLoop"):  # fmt: skip
        assert name in references
    assert len(references) >= 80
    assert 'class="sphinx-codeautolink-a"' in page  # the tour's code
