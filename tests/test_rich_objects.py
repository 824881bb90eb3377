"""Results as Python users expect them.

A readable repr, ``plot()`` returning the figure and ``to_dataframe()``, for
:class:`ApprenticeshipResult` and ``compare``'s :class:`CompareSummary`; and the compare figures'
readability fixes (range-respecting intervals, distinct colours, tick labels at the ``m`` drawn).
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import pytest

import apprenticeship as ap
from apprenticeship.experiments.compare import LABELS, CompareSummary, summarize
from apprenticeship.experiments.compare.summary import bootstrap_interval
from apprenticeship.experiments.plots import PALETTE, clipped_errors, compare_figure

pd = pytest.importorskip("pandas")
matplotlib = pytest.importorskip("matplotlib")
matplotlib.use("Agg")


@pytest.fixture
def worked() -> ap.ApprenticeshipResult:
    """The tutorial's worked example: margins 0.7211, 0.3536, 0.0943."""
    inner = ap.ReplayInnerLoop([0.2, 0.2], [[0.55, 0.35], [0.75, 0.52], [0.79, 0.58]])
    return ap.max_margin([0.8, 0.6], inner, eps=0.1)


def test_result_repr_names_the_headline_numbers(worked: ap.ApprenticeshipResult) -> None:
    text = repr(worked)
    assert "max_margin" in text and "iterations=2" in text and "margin=0.09434" in text


def test_result_to_dataframe_has_one_row_per_iteration(worked: ap.ApprenticeshipResult) -> None:
    frame = worked.to_dataframe()
    assert list(frame.index) == [0, 1, 2]
    np.testing.assert_allclose(frame["margin"], [np.sqrt(0.52), np.sqrt(0.125), 0.0943], atol=1e-4)
    np.testing.assert_allclose(frame["mixture_weight"].sum(), 1.0)
    assert frame["scaled_margin"].isna().all()  # a replay knows no gamma
    assert frame["margin_standard_error"].isna().all()  # and its mu are exact


def test_result_plot_returns_the_figure(worked: ap.ApprenticeshipResult) -> None:
    import matplotlib.pyplot as plt

    figure = worked.plot()
    left, right = figure.axes
    np.testing.assert_allclose(left.lines[0].get_ydata(), worked.margins)
    assert len(right.patches) == 2 * worked.mu_expert.size
    plt.close(figure)


def _rows() -> list[dict[str, object]]:
    rows = []
    for algorithm, evds in (("projection", [0.1, 0.4]), ("mimic", [3.0, 40.0])):
        for m in (4, 64):
            for seed, evd in enumerate(evds):
                rows.append({"task": "gridworld", "algorithm": algorithm, "m": m, "seed": seed,
                             "evd": evd / m, "performance": 0.9, "misprediction": 0.2,
                             "seconds": 0.1})  # fmt: skip
    return rows


def test_compare_summary_views(tmp_path: Path) -> None:
    rows = _rows()
    summary = CompareSummary({"rows": rows, "table": summarize(rows), "seconds": 12.0})
    assert repr(summary) == (
        "CompareSummary(8 cells; tasks ['gridworld']; algorithms ['projection', 'mimic']; "
        "m [4, 64]; 2 seeds; 12 s)"
    )
    frame = summary.to_dataframe()
    assert frame.shape[0] == 8 and set(frame["algorithm"]) == {"projection", "mimic"}
    (tmp_path / "summary.json").write_text(json.dumps(summary))
    assert CompareSummary.load(tmp_path) == summary
    with pytest.raises(ValueError, match="apprenticeship compare --out"):
        CompareSummary.load(tmp_path / "missing")


def test_bootstrap_interval_stays_within_the_data() -> None:
    low, high = bootstrap_interval([0.0, 0.1, 5.0])
    assert 0.0 <= low <= high <= 5.0
    assert bootstrap_interval([None, float("nan")]) == (None, None)


def test_clipped_errors_respect_the_range() -> None:
    errors = clipped_errors(np.array([0.3, 0.9]), np.array([200.0, 0.5]), (0.0, 1.0))
    np.testing.assert_allclose(errors, [[0.3, 0.5], [0.7, 0.1]])


def test_compare_figure_is_readable() -> None:
    """EVD bars stay >= 0 over two seeds, colours are distinct, ticks sit at the m drawn.

    A t-interval reached far below 0; each algorithm has its own colour, and the x ticks are
    labelled exactly at the m drawn.
    """
    import matplotlib.pyplot as plt

    rows = _rows()
    figure = compare_figure(summarize(rows), "evd", labels=LABELS)
    (axis,) = [a for a in figure.axes if a.get_title() == "gridworld"]
    for collection in axis.collections:  # the error bars' vertical segments
        for segment in collection.get_segments():
            assert segment[:, 1].min() >= 0.0
    colours = [container.lines[0].get_color() for container in axis.containers]
    assert len(set(colours)) == len(colours) == 2 and set(colours) <= set(PALETTE)
    assert list(axis.get_xticks()) == [4, 64] and not list(axis.get_xticks(minor=True))
    plt.close(figure)


def test_missing_pandas_or_matplotlib_names_the_extra(
    worked: ap.ApprenticeshipResult, monkeypatch: pytest.MonkeyPatch
) -> None:
    from apprenticeship._extras import MissingExtraError

    monkeypatch.setitem(sys.modules, "pandas", None)
    with pytest.raises(MissingExtraError, match=r"apprenticeship\[pandas\]"):
        worked.to_dataframe()
    with pytest.raises(MissingExtraError, match=r"apprenticeship\[pandas\]"):
        CompareSummary({"rows": []}).to_dataframe()
    monkeypatch.setitem(sys.modules, "matplotlib.pyplot", None)
    with pytest.raises(MissingExtraError, match=r"apprenticeship\[plots\]"):
        worked.plot()
