"""The shared report helpers (:mod:`apprenticeship.experiments.report`)."""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np
import pytest

from apprenticeship.experiments.report import (
    confidence_interval,
    format_interval,
    markdown_header,
    markdown_row,
    standard_error,
    write_csv,
)


def test_standard_error_is_the_sample_deviation_over_root_n() -> None:
    values = np.array([0.2, 0.4, 0.9, 1.3])
    assert standard_error(values) == pytest.approx(values.std(ddof=1) / 2.0)
    assert standard_error([3.0]) == 0.0


def test_confidence_interval_widens_the_standard_error_by_a_t_quantile() -> None:
    values = [0.2, 0.4, 0.9, 1.3]
    mean, half = confidence_interval(values)
    assert mean == pytest.approx(np.mean(values))
    assert half == pytest.approx(3.182446305284263 * standard_error(values))


def test_write_csv_keeps_column_order_and_writes_none_as_empty(tmp_path: Path) -> None:
    rows = [{"b": 1, "a": None}, {"b": 2, "a": 0.5}]
    write_csv(tmp_path / "x.csv", rows, ("a", "b"))
    with (tmp_path / "x.csv").open() as handle:
        reader = csv.DictReader(handle)
        assert reader.fieldnames == ["a", "b"]
        assert list(reader) == [{"a": "", "b": "1"}, {"a": "0.5", "b": "2"}]
    write_csv(tmp_path / "y.csv", rows)  # default: the first row's keys
    assert (tmp_path / "y.csv").read_text().splitlines()[0] == "b,a"
    with pytest.raises(ValueError, match="no rows"):
        write_csv(tmp_path / "z.csv", [])


def test_markdown_helpers_write_a_table() -> None:
    lines = [*markdown_header(["name", "m = 1", "m = 2"]), markdown_row(["x", "", "0.50"])]
    assert lines == ["| name | m = 1 | m = 2 |", "|---|---|---|", "| x |  | 0.50 |"]


def test_format_interval() -> None:
    assert format_interval([1.23456, 0.5], 3) == "1.235 ± 0.500"
    assert format_interval([1.0, None], 1) == "1.0"
    assert format_interval([None, None], 1) == format_interval([math.inf, 1.0], 1) == "n/a"
    assert format_interval(2.0, 2) == "2.00"
