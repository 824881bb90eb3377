"""``benchmarks/bench_highway_env.py --merge``: finished runs' summaries become one table."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import pytest

from apprenticeship.envs.highway_fast import HighwayFastFeatures
from conftest import load_benchmark_script

bench = load_benchmark_script("bench_highway_env")


def style_summary(style: str, episodes: int) -> dict[str, object]:
    mu = [0.0, 0.0, 5.0, 0.0, 5.0, 0.0, 0.0, 0.0, 5.0, 0.0]
    row = {
        "expert": mu,
        "mixture": mu,
        "nearest": mu,
        "nearest_iteration": 0,
        "mixture_weights": [1.0],
        "margins": [0.5],
        "evaluated": {
            "expert": mu,
            "random": [5.0, 0.0, 0.0, 5.0, 0.0, 0.0, 5.0, 0.0, 0.0, 0.0],
            f"bc {episodes}": mu,
            "responses": [mu],
        },
        "training_steps": 100.0,
        "seconds": 3.0,
    }
    return {
        "features": list(HighwayFastFeatures().names),
        "gamma": 0.8,
        "settings": {"episodes": episodes},
        "styles": {style: row},
        "seconds": 3.0,
    }


def run_main(monkeypatch: pytest.MonkeyPatch, *arguments: str) -> None:
    monkeypatch.setattr(sys, "argv", ["bench_highway_env.py", *arguments])
    bench.main()


def test_merge_writes_one_table_of_both_runs(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    for style, episodes in (("nice", 50), ("tailgating", 200)):
        (tmp_path / style).mkdir()
        summary = style_summary(style, episodes)
        (tmp_path / style / "summary.json").write_text(json.dumps(summary))
    out = tmp_path / "merged"
    run_main(monkeypatch, "--merge", str(tmp_path / "nice"), str(tmp_path / "tailgating"),
             "--out", str(out))  # fmt: skip
    merged = json.loads((out / "summary.json").read_text())
    assert merged["settings"] == {"nice": {"episodes": 50}, "tailgating": {"episodes": 200}}
    table = (out / "table.md").read_text()
    # the mixture is the expert's mu: 1.00 of it; each style cloned from its own count only
    assert "| 1.00 / 1.00 / 1.00 / - | 100 | 3 |" in table
    assert "| 1.00 / 1.00 / - / 1.00 | 100 | 3 |" in table
    with pytest.raises(SystemExit):
        run_main(monkeypatch, "--merge", str(tmp_path / "missing"), "--out", str(out))
