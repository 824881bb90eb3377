"""imitation 1.0.1's reference rows: budgets, the store, the table (seconds; no imitation needed).

The end-to-end run needs imitation's own virtualenv and is skipped where it is missing.
"""

from __future__ import annotations

import json
import math
import shutil
from pathlib import Path

import pytest
from scipy import stats

from conftest import load_benchmark_script

reference = load_benchmark_script("imitation_reference")
bench = load_benchmark_script("bench_deep")
FIXTURE = Path(__file__).parent / "data" / "imitation_reference"


@pytest.mark.parametrize(
    ("task", "total", "rounds", "n_steps"),
    [("pendulum", 12_000, 6, 250), ("mountaincar", 49_152, 24, 256), ("acrobot", 49_152, 24, 256)],
)
def test_gail_and_airl_spend_exactly_the_projection_rows_steps(
    task: str, total: int, rounds: int, n_steps: int
) -> None:
    assert bench.BUDGETS[task].total == total
    budget = reference.adversarial_budget(bench.make_tasks()[task].budget.total)
    assert (budget.total, budget.n_envs, budget.rounds, budget.n_steps) == (
        total,
        8,
        rounds,
        n_steps,
    )
    assert budget.rounds * budget.n_envs * budget.n_steps == total


def test_the_rounds_are_those_nearest_imitations_2048_steps() -> None:
    # 10,000 steps / 8 environments = 1,250 = 2 * 5^4: 5 rounds (of 2,000) beat 2 or 10
    assert reference.adversarial_budget(10_000).rounds == 5
    # a prime number of steps per environment leaves one round
    assert reference.adversarial_budget(8 * 7919).rounds == 1
    assert reference.adversarial_budget(64).n_steps == 8
    with pytest.raises(ValueError, match="multiple of 8"):
        reference.adversarial_budget(12_001)
    with pytest.raises(ValueError, match="multiple of n_envs x n_steps"):
        reference.AdversarialBudget(100, 8, 3)


def test_the_demonstration_batch_is_capped_by_the_demonstrations() -> None:
    assert reference.demo_batch_size(5_000) == 1024
    assert reference.demo_batch_size(612) == 612
    with pytest.raises(ValueError, match="no transition"):
        reference.demo_batch_size(0)


def test_every_row_command_shows_only_the_options_that_differ() -> None:
    defaults = {"seeds": [0, 1, 2], "epochs": 30}
    base = "python benchmarks/imitation_reference.py --tasks acrobot --algorithms"
    assert reference.command_line("acrobot", "gail", defaults) == f"{base} gail"
    changed = {"seeds": [3, 4], "epochs": 50, "steps": 4096}
    assert reference.command_line("acrobot", "bc", changed) == f"{base} bc --seeds 3 4 --epochs 50"
    assert (
        reference.command_line("acrobot", "airl", changed)
        == f"{base} airl --seeds 3 4 --steps 4096"
    )
    assert reference.method_name("gail", 30, 49_152).endswith("49,152 environment steps)")


def test_the_store_keeps_other_algorithms_and_reads_the_bc_only_layout(tmp_path: Path) -> None:
    path = tmp_path / "pendulum.json"
    old = {"method": "imitation 1.0.1 BC (30 epochs)", "demonstrations": 5, "runs": {"0": {}}}
    path.write_text(json.dumps(old))
    assert reference.load_results(path) == {"bc": old}
    entry = {"method": "GAIL x", "demonstrations": 5, "command": "c"}
    reference.save_run(path, "gail", entry, 1, {"normalised": 0.5})
    reference.save_run(path, "gail", entry, 0, {"normalised": 0.25})
    stored = reference.load_results(path)
    assert set(json.loads(path.read_text())) == {"algorithms"}
    assert stored["bc"] == old
    assert stored["gail"]["runs"] == {"0": {"normalised": 0.25}, "1": {"normalised": 0.5}}
    # other settings (another method) start the algorithm's runs afresh
    reference.save_run(path, "gail", {**entry, "method": "GAIL y"}, 2, {"normalised": 1.0})
    assert reference.load_results(path)["gail"]["runs"] == {"2": {"normalised": 1.0}}
    assert reference.load_results(tmp_path / "missing.json") == {}


def test_the_table_of_a_recorded_run_shows_mean_interval_seeds_and_command(
    tmp_path: Path,
) -> None:
    # benchmarks/results/deep/imitation/pendulum.json as the first run stored it
    shutil.copytree(FIXTURE, tmp_path / "imitation")
    reference.main(["--report-only", "--out", str(tmp_path)])
    text = (tmp_path / "imitation" / "table.md").read_text()
    recorded = json.loads((FIXTURE / "pendulum.json").read_text())["algorithms"]
    rows = {line.split(" | ")[1]: line for line in text.splitlines()[2:]}
    assert set(rows) == {recorded[a]["method"] for a in ("bc", "gail", "airl")}
    for algorithm in ("bc", "gail", "airl"):
        entry = recorded[algorithm]
        values = [entry["runs"][s]["normalised"] for s in sorted(entry["runs"])]
        mean = sum(values) / len(values)
        spread = stats.tstd(values) if len(set(values)) > 1 else 0.0
        half = stats.t.ppf(0.975, len(values) - 1) * spread / math.sqrt(len(values))
        row = rows[entry["method"]]
        assert f"| {mean:.2f} ± {half:.2f} (" in row
        assert ", ".join(f"{s}: {v:.2f}" for s, v in enumerate(values)) in row
        command = "python benchmarks/imitation_reference.py --tasks pendulum --algorithms"
        assert f"`{command} {algorithm}`" in row
    gail_steps = recorded["gail"]["runs"]["0"]["environment_steps"]
    assert gail_steps == bench.BUDGETS["pendulum"].total
    assert f"| {gail_steps:,} |" in rows[recorded["gail"]["method"]]


@pytest.mark.slow
@pytest.mark.skipif(
    not Path(reference.DEFAULT_PYTHON).exists(), reason="imitation 1.0.1's virtualenv is missing"
)
@pytest.mark.parametrize("algorithm", ["gail", "airl"])
def test_imitations_adversarial_learner_runs_its_steps_and_is_normalised(
    tmp_path: Path, algorithm: str
) -> None:
    references = {"0": {"expert_return": -120.0, "random_return": -200.0}}
    (tmp_path / "mountaincar.json").write_text(json.dumps({"reference": references}))
    arguments = ["--tasks", "mountaincar", "--algorithms", algorithm, "--seeds", "0"]
    reference.main([*arguments, "--steps", "64", "--episodes", "2", "--out", str(tmp_path)])
    stored = reference.load_results(tmp_path / "imitation" / "mountaincar.json")
    run = stored[algorithm]["runs"]["0"]
    assert run["environment_steps"] == 64 and run["rounds"] == 1
    assert len(run["returns"]) == 2 and all(-200.0 <= r <= 0.0 for r in run["returns"])
    assert run["normalised"] == pytest.approx((run["mean_return"] + 200.0) / 80.0)
    assert stored[algorithm]["command"].endswith("--seeds 0 --episodes 2 --steps 64")
