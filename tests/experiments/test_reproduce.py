"""`apprenticeship reproduce gridworld --quick`: outputs and the paper's qualitative findings."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import pytest

from apprenticeship.cli import main


@pytest.mark.slow
def test_quick_gridworld_reproduction(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "gridworld"
    assert main(["reproduce", "gridworld", "--quick", "--out", str(out), "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    fig4 = summary["fig4"]
    for m in ("1", "5", "20"):
        # Apprenticeship learning beats copying the expert's actions with few demonstrations.
        assert fig4["irl_all"][m]["best"] > fig4["mimic"][m]["best"] + 0.2
        assert fig4["irl_nonzero"][m]["best"] >= 0.9
    for method in ("param_stochastic", "param_majority"):
        assert fig4[method]["100"]["best"] < 0.95  # per-macrocell policies level off below
    for cells in fig4.values():
        for cell in cells.values():
            assert 0 < cell["best"] <= 1.0 + 1e-9 and cell["mixture"] <= cell["best"] + 1e-9
    # Fig. 3: margins shrink with iterations.
    for curve in summary["fig3"].values():
        assert curve["10"][0] < curve["1"][0]
    with (out / "fig4.csv").open() as handle:
        rows = list(csv.DictReader(handle))
    assert len(rows) == 3 * 4 * 5  # instances x m x methods
    assert (out / "report.md").read_text().startswith("Fig. 4")
    pytest.importorskip("matplotlib")
    assert (out / "fig4.png").stat().st_size > 1000 and (out / "fig3.png").stat().st_size > 1000
    # Running again resumes from the stored cells: nothing is recomputed, same numbers.
    assert main(["reproduce", "gridworld", "--quick", "--out", str(out), "--json"]) == 0
    again = json.loads(capsys.readouterr().out)
    assert again["fig4"] == summary["fig4"]
    assert again["seconds"] < summary["seconds"]
