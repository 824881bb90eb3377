"""Redraw docs/figures/compare_evd.png and docs/figures/compare_quick_evd.png.

compare_evd.png is the full run, from docs/compare_table.md's means and t-intervals: its per-seed
rows are not kept, so the bars are the t-intervals clipped to EVD >= 0. compare_quick_evd.png comes
from a `compare --quick --out DIR` run's summary.json, with bootstrap intervals. Usage: python
docs/scripts/redraw_compare_figures.py QUICK_DIR
"""

from __future__ import annotations

import re
import sys
from pathlib import Path

from apprenticeship.experiments.compare import BASELINES, LABELS, CompareSummary, summarize
from apprenticeship.experiments.plots import compare_figure

DOCS = Path(__file__).resolve().parents[1]


def full_run_table() -> dict[str, dict[str, dict[str, dict[str, list[float]]]]]:
    """``table[task][algorithm][m]["evd"] = [mean, half]`` parsed from compare_table.md."""
    by_label = {label: name for name, label in LABELS.items()}
    table: dict[str, dict[str, dict[str, dict[str, list[float]]]]] = {}
    task, in_evd, ms = "", False, []
    for line in (DOCS / "compare_table.md").read_text().splitlines():
        if line.startswith("## "):
            task = line[3:].split(" (")[0]
        elif line.startswith("EVD"):
            in_evd = True
        elif line.endswith(":") and not line.startswith("|"):
            in_evd = False
        elif in_evd and line.startswith("| algorithm"):
            ms = [int(m) for m in re.findall(r"m = (\d+)", line)]
        elif in_evd and line.startswith("| ") and not line.startswith("|---"):
            cells = [cell.strip().strip("*") for cell in line.strip("|").split("|")]
            name = by_label[cells[0]]
            for m, text in zip(ms, cells[1:], strict=True):
                if text:
                    numbers = text.rstrip(" †‡°")  # the footnote marks
                    mean, half = (float(x) for x in numbers.split(" ± "))
                    table.setdefault(task, {}).setdefault(name, {})[str(m)] = {"evd": [mean, half]}
    return table


def main() -> None:
    """Redraw both figures (the quick one from the run directory given)."""
    figure = compare_figure(full_run_table(), "evd", labels=LABELS, dashed=BASELINES)
    figure.savefig(DOCS / "figures" / "compare_evd.png", dpi=90, bbox_inches="tight")
    quick = CompareSummary.load(sys.argv[1])
    figure = compare_figure(summarize(quick["rows"]), "evd", labels=LABELS, dashed=BASELINES)
    figure.savefig(DOCS / "figures" / "compare_quick_evd.png", dpi=90, bbox_inches="tight")


if __name__ == "__main__":
    main()
