"""Sphinx configuration of the apprenticeship documentation (``make docs``).

Offline and deterministic: intersphinx reads the small local inventories in ``_inventories/``
(written by ``_inventories/make_inventories.py``), and the gallery's examples run at build
time with fixed seeds.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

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
    "myst_parser",
    "sphinxarg.ext",
    "sphinx_gallery.gen_gallery",
]

source_suffix = {".rst": "restructuredtext", ".md": "markdown"}
exclude_patterns = ["_build", "scripts", "measurements", "_inventories", "compare_table.md",
                    "auto_examples/*.ipynb", "auto_examples/*.py", "auto_examples/*.zip",
                    "auto_examples/*.md5", "auto_examples/*.codeobj.json"]  # fmt: skip
templates_path: list[str] = []

# --- prose (MyST)
myst_enable_extensions = ["dollarmath", "colon_fence", "deflist"]
myst_heading_anchors = 3

# --- API reference
autodoc_default_options = {"members": True}
autodoc_member_order = "bysource"
autodoc_typehints = "description"
autodoc_typehints_description_target = "documented_params"
autodoc_preserve_defaults = True
autodoc_inherit_docstrings = False  # gymnasium's own step() docstrings are not ours to render
autodoc_mock_imports: list[str] = []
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
