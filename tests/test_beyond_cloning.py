"""The apprentice-against-careful-cloning report: per-seed values, intervals, verdicts (seconds)."""

from __future__ import annotations

import json
import shlex
from pathlib import Path
from typing import Any

import pytest
from scipy import stats

from conftest import load_benchmark_script

pytest.importorskip("stable_baselines3")

bench = load_benchmark_script("bench_deep")
report = load_benchmark_script("beyond_cloning")


def store(runs: dict[str, dict[str, Any]]) -> dict[str, Any]:
    """A task store with expert 10 and random 0 on seeds 0-2 (normalised = return / 10)."""
    references = {str(s): {"expert_return": 10.0, "random_return": 0.0} for s in range(3)}
    return {"reference": references, "runs": runs}


def test_per_seed_normalises_and_keeps_pi_0_apart_from_the_final_mixture() -> None:
    runs = {
        "projection warm | 5 demos | seed 0": {"mixture_returns": [1.0, 9.0], "budget": [4, 3]},
        "projection warm | 5 demos | seed 1": {"mixture_returns": [2.0, 8.0], "budget": [4, 3]},
        "projection warm | 5 demos | seed 2": {"mixture_returns": [0.0, 5.0], "budget": [9, 9]},
        "projection warm | 1 demos | seed 0": {"mixture_returns": [0.0, 3.0], "budget": [4, 3]},
        "BC, standardised | 5 demos | seed 0": {"final_return": 5.0},
    }
    found = report.per_seed(store(runs), "projection warm", 5, (4, 3))
    assert found == {0: (pytest.approx(0.1), pytest.approx(0.9)), 1: (0.2, 0.8)}
    # no budget filter: the other budget's seed is in, the other demonstration count is not
    assert set(report.per_seed(store(runs), "projection warm", 5, None)) == {0, 1, 2}
    assert report.per_seed(store(runs), "BC, standardised", 5, None) == {0: (None, 0.5)}
    # a seed without a reference is not normalised against another seed's
    lonely = store({"BC, standardised | 5 demos | seed 7": {"final_return": 5.0}})
    assert report.per_seed(lonely, "BC, standardised", 5, None) == {}


def test_verdicts_compare_the_intervals_and_the_paired_difference() -> None:
    mixture = {0: 0.90, 1: 0.95, 2: 1.00}
    cloning = {0: 0.10, 1: 0.20, 2: 0.15}
    apart, paired = report.verdicts(mixture, cloning)
    assert apart == "above"
    differences = [mixture[s] - cloning[s] for s in range(3)]
    mean = sum(differences) / 3
    half = stats.t.ppf(0.975, 2) * stats.tstd(differences) / 3**0.5
    assert paired == f"above ({mean:+.2f} ± {half:.2f})"
    # overlapping intervals, but the same seeds move together: the paired reading is sharper
    close = {0: 0.50, 1: 0.80, 2: 0.65}
    higher = {seed: value + 0.05 for seed, value in close.items()}
    higher[1] += 0.001  # a difference with a spread, so its interval is finite
    apart, paired = report.verdicts(higher, close)
    assert apart == "overlap" and paired.startswith("above")
    assert report.verdicts(close, higher)[1].startswith("below")
    assert report.verdicts({0: 1.0}, cloning) == ("-", "-")


def test_a_regime_names_a_benchmark_task_and_method() -> None:
    with pytest.raises(ValueError, match="unknown task"):
        report.Regime("x", "hopper", "projection warm", 5, (1, 1), True)
    with pytest.raises(ValueError, match="unknown method"):
        report.Regime("x", "pendulum", "projection lukewarm", 5, (1, 1), True)


@pytest.mark.parametrize("regime", report.REGIMES, ids=lambda r: r.label)
def test_each_row_command_is_a_bench_deep_call_with_the_rows_budget(regime: Any) -> None:
    commands = [shlex.split(part) for part in regime.command().split("; ")]
    assert [words[:2] for words in commands] == [["python", "benchmarks/bench_deep.py"]] * 2
    apprentice, baselines = (bench.argument_parser().parse_args(c[2:]) for c in commands)
    assert apprentice.tasks == baselines.tasks == [regime.task]
    assert apprentice.methods == [regime.method]
    assert (apprentice.timesteps, apprentice.iterations) == regime.budget
    assert baselines.methods == ["BC, standardised", "GAIL"]
    # the apprentice and GAIL learn from the row's demonstrations, cloning from them among others
    assert (apprentice.demonstrations or [5]) == [regime.demonstrations]
    assert (baselines.demonstrations or [5]) == [regime.demonstrations]
    assert regime.demonstrations in baselines.bc_demonstrations


def test_the_table_reads_stored_runs_and_says_what_is_missing(tmp_path: Path) -> None:
    runs = {
        f"projection warm | 5 demos | seed {s}": {
            "mixture_returns": [0.0, 9.0 + s / 10],
            "budget": [4_000, 3],
        }
        for s in range(3)
    }
    runs.update({f"BC, standardised | 5 demos | seed {s}": {"final_return": 1.0} for s in range(3)})
    (tmp_path / "pendulum.json").write_text(json.dumps(store(runs)))
    text = report.table(tmp_path)
    pendulum = next(line for line in text.splitlines() if line.startswith("| Pendulum"))
    assert "0.90, 0.91, 0.92" in pendulum and "0.10, 0.10, 0.10" in pendulum
    assert "| above | above (" in pendulum
    highway = next(line for line in text.splitlines() if line.startswith("| highway (200"))
    assert "| - | - | - | - |" in highway  # nothing stored: no numbers, no verdict
    assert "**where cloning falls short**" in text


def test_curves_are_per_seed_normalised_and_aligned_on_the_steps() -> None:
    runs = {
        f"projection warm | 5 demos | seed {s}": {
            "mixture_returns": [0.0, 5.0 + s, 9.0],
            "environment_steps": [0, 100, 200],
        }
        for s in range(3)
    }
    # a seed with another schedule is left out rather than averaged at the wrong steps
    runs["projection warm | 5 demos | seed 2"]["environment_steps"] = [0, 50, 200]
    steps, values = report.curves(store(runs), "projection warm", 5)
    assert steps.tolist() == [0, 100, 200]
    assert values.tolist() == [[0.0, 0.5, 0.9], [0.0, 0.6, 0.9]]
    assert report.curves(store(runs), "GAIL", 5) is None
