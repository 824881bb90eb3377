"""The figures from plain tables, and a saved run's tables.

The figures are :mod:`apprenticeship.experiments.plots`'s; the tables
:func:`apprenticeship.experiments.learn.run_tables`'s.
"""

from __future__ import annotations

import ast
from pathlib import Path

import numpy as np
import pytest

import apprenticeship.experiments.plots as plots
from apprenticeship.experiments.learn import TaskConfig, learn, plot_run, run_tables


def test_plots_import_no_experiment() -> None:
    """The figures take tables: the module imports no experiment, not even inside a function."""
    tree = ast.parse(Path(plots.__file__).read_text())
    imported = {
        node.module or "" for node in ast.walk(tree) if isinstance(node, ast.ImportFrom)
    } | {alias.name for node in ast.walk(tree) if isinstance(node, ast.Import)
         for alias in node.names}  # fmt: skip
    allowed = {"apprenticeship._extras"}  # the optional-dependency helper, not an experiment
    assert not {name for name in imported if name.startswith("apprenticeship")} - allowed


def test_run_tables_of_a_saved_gridworld_run(tmp_path: Path) -> None:
    config = TaskConfig(size=8, macrocell=4)
    summary, result, _ = learn(config, demonstrations=5, max_iterations=3, out=tmp_path)
    tables = run_tables(tmp_path)
    scale = 1.0 - config.gamma
    assert tables.algorithm == "projection" and tables.scale_label == "(1 - gamma) "
    np.testing.assert_allclose(tables.margins, summary.scaled_margins)
    np.testing.assert_allclose(tables.mu_expert, scale * result.mu_expert)
    np.testing.assert_allclose(tables.mu_apprentice, scale * result.mixture_feature_expectations)
    assert len(tables.heatmaps) == 4
    assert all(panel.shape == (8, 8) for panel in tables.heatmaps.values())
    pytest.importorskip("matplotlib")
    paths = plot_run(tmp_path)
    assert [path.name for path in paths] == [
        "margins.png", "feature_expectations.png", "heatmaps.png"
    ]  # fmt: skip


def test_plot_compare_and_the_gridworld_figures_from_tables(tmp_path: Path) -> None:
    pytest.importorskip("matplotlib")
    cell = {"evd": [0.5, 0.1], "performance": [0.9, None], "best": 0.9, "best_se": 0.01}
    table = {"task a": {"x": {"1": cell, "4": cell}, "y": {"1": cell}}}
    written = plots.plot_compare(table, tmp_path, labels={"x": "X", "y": "Y"}, dashed={"y"})
    assert [path.name for path in written] == ["evd.png", "performance.png"]
    fig4 = plots.plot_performance_against_m(
        table["task a"], tmp_path / "fig4.png", labels={"x": "X"}, title="Fig. 4"
    )
    fig3 = plots.plot_margin_curves(
        {"projection": {"0": [0.1, 0.01], "1": [0.05, 0.01]}}, tmp_path / "fig3.png", title="3"
    )
    assert all(path.stat().st_size > 1000 for path in (*written, fig4, fig3))
