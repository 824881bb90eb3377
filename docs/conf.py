"""Sphinx configuration of the apprenticeship documentation (``make docs``).

Offline and deterministic: intersphinx reads the small local inventories in ``_inventories/``
(written by ``_inventories/make_inventories.py``), the formulas are typeset by a copy of MathJax
shipped with the site (``sphinx-mathjax-offline``, no CDN), and the gallery's examples run at
build time with fixed seeds.
"""

from __future__ import annotations

import os
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import Any

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent / "src"))
os.environ.setdefault("MPLBACKEND", "Agg")

import apprenticeship  # noqa: E402

project = "apprenticeship"
author = "The apprenticeship developers"
copyright = "2026, The apprenticeship developers"
release = apprenticeship.__version__
version = release

extensions = [
    "sphinx.ext.autodoc",
    "sphinx.ext.napoleon",
    "sphinx.ext.intersphinx",
    "sphinx.ext.viewcode",
    "sphinx.ext.mathjax",
    "sphinx-mathjax-offline",  # MathJax copied into _static/mathjax: formulas render offline
    "myst_parser",
    "sphinxarg.ext",
    "sphinx_codeautolink",  # the names in code examples link to their reference
    "sphinx_gallery.gen_gallery",
]

source_suffix = {".rst": "restructuredtext", ".md": "markdown"}
exclude_patterns = ["_build", "scripts", "measurements", "_inventories", "compare_table.md",
                    "auto_examples/*.ipynb", "auto_examples/*.py", "auto_examples/*.zip",
                    "auto_examples/*.md5", "auto_examples/*.codeobj.json"]  # fmt: skip
templates_path: list[str] = []
# No smart quotes: docutils would print the CLI reference's `--option` as an en dash and its
# quotes as curly ones, which then fail when copied into a shell.
smartquotes = False

# --- prose (MyST)
myst_enable_extensions = ["dollarmath", "colon_fence", "deflist"]
myst_heading_anchors = 3

# --- names in code examples: a page's Python blocks run in order, as one program
codeautolink_concat_default = True

# --- API reference
autodoc_default_options = {"members": True}
autodoc_member_order = "bysource"
autodoc_typehints = "description"
autodoc_typehints_description_target = "documented_params"
autodoc_preserve_defaults = True
autodoc_inherit_docstrings = False  # gymnasium's own step() docstrings are not ours to render
autodoc_mock_imports: list[str] = []
# Name NumPy's array-like alias instead of expanding it into its private protocol types.
autodoc_type_aliases = {
    "npt.ArrayLike": "~numpy.typing.ArrayLike",
    "ArrayLike": "~numpy.typing.ArrayLike",
    "npt.NDArray": "~numpy.typing.NDArray",
    "RewardLike": "~numpy.typing.ArrayLike | ~apprenticeship.StateRewards | "
    "~apprenticeship.FeatureWeights | ~apprenticeship.StateActionRewards",
    "FeatureFunction": "Callable[[~numpy.ndarray], ~numpy.typing.ArrayLike]",
}
napoleon_google_docstring = True
napoleon_numpy_docstring = False
napoleon_use_rtype = False

# --- intersphinx, offline: the base URL of each project and a local inventory
intersphinx_mapping = {
    "numpy": ("https://numpy.org/doc/stable/", str(HERE / "_inventories" / "numpy.inv")),
    "scipy": ("https://docs.scipy.org/doc/scipy/", str(HERE / "_inventories" / "scipy.inv")),
    "gymnasium": ("https://gymnasium.farama.org/", str(HERE / "_inventories" / "gymnasium.inv")),
    "stable-baselines3": (
        "https://stable-baselines3.readthedocs.io/en/master/",
        str(HERE / "_inventories" / "stable-baselines3.inv"),
    ),
}

# --- the example gallery, executed at build time
sphinx_gallery_conf = {
    "examples_dirs": str(HERE.parent / "examples"),
    "gallery_dirs": "auto_examples",
    "filename_pattern": r"/plot_",
    "download_all_examples": False,
    "remove_config_comments": True,
    "within_subsection_order": "FileNameSortKey",
    "abort_on_example_error": True,
    "show_memory": False,
    "reset_modules": ("matplotlib",),
    "min_reported_time": 1,
    "write_computation_times": False,
}

# --- HTML
html_theme = "furo"
html_title = f"apprenticeship {release}"
html_static_path: list[str] = []
html_theme_options = {"source_directory": "docs/", "navigation_with_keys": True}


# --- two fixes of what the extensions emit
def _command_objects(self: Any) -> Iterator[tuple[str, str, str, str, str, int]]:
    """sphinx-argparse's commands for the search index under their names, not their descriptions.

    A name is e.g. ``apprenticeship demo``. Sphinx escapes an object's display name and the
    search page escapes it again, so a description's apostrophe showed as ``&#x27;``.
    """
    for name, _description, kind, docname, anchor, priority in self.data["commands"]:
        yield name, name, kind, docname, anchor, priority


def _viewcode_alias_ids(app: Any, doctree: Any) -> None:
    """Give each documented object an id under every package enclosing its source module.

    viewcode links all objects of one source module back through one module prefix (that of
    the first page documenting any of them): ``lpal`` (documented as ``apprenticeship.lpal``)
    and ``lpal_constraints`` (``apprenticeship.algorithms.lpal_constraints``) share
    ``algorithms/linear_program.py``, so the source page linked to
    ``#apprenticeship.algorithms.lpal``, which no page had.
    """
    import importlib

    from sphinx import addnodes

    for signature in doctree.findall(addnodes.desc_signature):
        module, fullname = signature.get("module"), signature.get("fullname")
        if not module or not fullname or not signature["ids"]:
            continue
        try:  # the top-level object's source module (a property has none of its own)
            target = getattr(importlib.import_module(module), fullname.split(".")[0])
        except (ImportError, AttributeError):
            continue
        source = getattr(target, "__module__", None) or ""
        if not source.startswith("apprenticeship"):
            continue
        parts = source.split(".")
        for depth in range(1, len(parts) + 1):
            alias = ".".join(parts[:depth]) + "." + fullname
            if alias not in signature["ids"] and alias not in doctree.ids:
                signature["ids"].append(alias)
                doctree.ids[alias] = signature


def _gallery_links_its_own_code(app: Any, docname: str, source: list[str]) -> None:
    """sphinx-gallery links the names in its examples' code itself: codeautolink skips them."""
    if docname.startswith("auto_examples/"):
        source[0] = ".. autolink-skip:: file\n\n" + source[0]


def setup(app: Any) -> None:
    """Sphinx's extension hook: the gallery links, the command domain and the viewcode ids."""
    from sphinxarg.ext import ArgParseDomain

    app.connect("source-read", _gallery_links_its_own_code)
    domain = type("CommandDomain", (ArgParseDomain,), {"get_objects": _command_objects})
    app.add_domain(domain, override=True)
    app.connect("doctree-read", _viewcode_alias_ids)
