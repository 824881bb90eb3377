"""The highway-fast-v0 driving-style experiment: its table (closed form), its input check, and
one tiny run end to end (slow: highway-env and DQN)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from apprenticeship.envs.highway_fast import STYLE_WEIGHTS, HighwayFastFeatures
from apprenticeship.experiments.reproductions.driving_styles import (
    format_table,
    reproduce_driving_styles,
)

NAMES = list(HighwayFastFeatures().names)


def test_table_shows_discounted_time_fractions_side_by_side() -> None:
    expert = [0.0, 0.0, 5.0, 0.0, 5.0, 0.0, 0.0, 1.0, 4.0, 0.0]  # (1 - 0.8) * 5 = 1
    learned = [2.5, 2.5, 0.0, 5.0, 0.0, 0.0, 0.5, 0.0, 4.5, 0.25]
    row = {
        "expert": expert,
        "mixture": learned,
        "nearest": learned,
        "nearest_iteration": 2,
        "margins": [6.0, 3.25],
        "return_expert": 1.5,
        "return_mixture": 0.25,
        "return_nearest": 0.25,
        "return_random": -1.0,
        "training_steps": 3000.0,
        "seconds": 12.4,
    }
    summary = {"gamma": 0.8, "features": NAMES, "styles": {"right-lane": row}, "seconds": 20.0}
    lines = format_table(summary).splitlines()
    assert "| right-lane | expert | 0.000 | 0.000 | 1.000 | 0.000 | 1.000 | 0.000 | 0.000 | " \
        "0.200 | 0.800 | 0.000 |" in lines  # fmt: skip
    assert "| right-lane | nearest (pi_2) | 0.500 | 0.500 | 0.000 | 1.000 | 0.000 | 0.000 | " \
        "0.100 | 0.000 | 0.900 | 0.050 |" in lines  # fmt: skip
    assert (
        "| right-lane | 6.000 -> 3.250 | 1.500 / 0.250 / 0.250 / -1.000 | 0.50 / 0.50 | 3000 | 12 |"
        in lines
    )


def test_unknown_styles_are_refused(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="unknown styles"):
        reproduce_driving_styles(tmp_path, styles=("polite",))
    assert not (tmp_path / "cells.jsonl").exists()


@pytest.mark.slow
def test_a_tiny_run_records_learns_and_draws(tmp_path: Path) -> None:
    pytest.importorskip("highway_env")
    pytest.importorskip("stable_baselines3")
    summary = reproduce_driving_styles(
        tmp_path,
        iterations=1,
        timesteps=40,
        episodes=2,
        evaluation_episodes=1,
        styles=("right-lane",),
        progress=False,
    )
    row = summary["styles"]["right-lane"]
    expert = np.asarray(row["expert"])
    # two demonstrations starting anywhere: the right lane dominates, the left lane is left
    assert expert[2] > expert[0] + expert[1]
    assert row["return_expert"] == pytest.approx(float(np.dot(STYLE_WEIGHTS["right-lane"], expert)))
    assert len(row["margins"]) == 2 and row["margins"][1] <= row["margins"][0] + 1e-12
    assert row["training_steps"] == 40
    for gif in (Path(row["gif"]), tmp_path / "right-lane_expert.gif"):
        assert gif.is_file() and 0 < gif.stat().st_size < 1_000_000
    assert "| right-lane | expert |" in format_table(summary)
