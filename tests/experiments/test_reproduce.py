"""`apprenticeship reproduce gridworld --quick`: outputs and the paper's qualitative findings."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import pytest

from apprenticeship.cli import main
from apprenticeship.experiments.reproductions.gridworld import (
    PRESETS,
    GridworldReproduction,
    demonstration_steps,
    describe_protocol,
)
from apprenticeship.feature_expectations import truncation_horizon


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
    report = (out / "report.md").read_text()
    assert report.startswith("Protocol: 32 x 32 gridworld, 3 Fig. 4 instances, demonstrations of "
                             "917 steps (the 0.01-horizon). Not the paper's")  # fmt: skip
    assert "| (ours - paper) |" in report and "Fig. 3:" in report
    pytest.importorskip("matplotlib")
    assert (out / "fig4.png").stat().st_size > 1000 and (out / "fig3.png").stat().st_size > 1000
    # Running again resumes from the stored cells: nothing is recomputed, same numbers.
    assert main(["reproduce", "gridworld", "--quick", "--out", str(out), "--json"]) == 0
    again = json.loads(capsys.readouterr().out)
    assert again["fig4"] == summary["fig4"]
    assert again["seconds"] < summary["seconds"]


def test_the_presets_and_their_demonstration_lengths() -> None:
    """Demonstrations: the 0.01-horizon by default, 75 steps with the paper preset.

    The protocol line says which ran and how it relates to the paper's Fig. 4.
    """
    assert set(PRESETS) == {"horizon", "paper", "quick"}
    default, paper = PRESETS["horizon"](), PRESETS["paper"]()
    assert demonstration_steps(default) == truncation_horizon(0.99, 0.01) == 917
    assert demonstration_steps(paper) == 75
    assert paper == GridworldReproduction(demonstration_length=75)  # otherwise the paper's
    protocol = describe_protocol(paper)
    assert "(the paper preset)" in protocol and ".54 / .74" in protocol
    assert "--preset paper" in describe_protocol(default)
    assert "(as set)" in describe_protocol(GridworldReproduction(demonstration_length=200))
    with pytest.raises(ValueError, match="demonstration_length must be a positive"):
        GridworldReproduction(demonstration_length=0)


@pytest.mark.slow
def test_the_demonstration_length_reaches_the_cells(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """Fig. 4 only (--fig3-instances 0) with 1-step demonstrations.

    Each shows the expert only its start state, so mimicking it is the random policy almost
    everywhere, and a longer demonstration of the same instance and m does better.
    """
    common = ["reproduce", "gridworld", "--quick", "--instances", "1", "--trajectories", "5",
              "--fig3-instances", "0", "--executor", "serial", "--json"]  # fmt: skip
    runs = {}
    for length in (1, 60):
        out = tmp_path / str(length)
        assert main([*common, "--demonstration-length", str(length), "--out", str(out)]) == 0
        runs[length] = json.loads(capsys.readouterr().out)
        assert runs[length]["demonstration_steps"] == length
        assert f"demonstrations of {length} steps (as set)" in runs[length]["protocol"]
        assert runs[length]["fig3"] == {} and not (out / "fig3.csv").exists()
    assert runs[60]["fig4"]["mimic"]["5"]["best"] > runs[1]["fig4"]["mimic"]["5"]["best"]
    with pytest.raises(SystemExit) as exited:  # one line, status 2, as for every user error
        main([*common, "--demonstration-length", "0", "--out", str(tmp_path / "0")])
    assert exited.value.code == 2
    assert "demonstration_length must be a positive" in capsys.readouterr().err
