"""Where cloning fails and where it does not: the apprentice against careful cloning, per seed.

``python benchmarks/beyond_cloning.py [--out benchmarks/results/deep]`` reads the runs that
``bench_deep.py`` stored (and ``imitation_reference.py``'s, when present) and prints one compact
table: for each regime the apprentice's ``pi_0``, its final mixture, behavioural cloning run as
a careful user would (``BC, standardised``: standardised observations, epochs chosen on
held-out demonstrations) from the SAME demonstrations, and GAIL at the same environment steps,
each with its per-seed values and 95% Student-t interval over the seeds. It runs nothing: each
row's ``command`` is the ``bench_deep.py`` call that produces its runs.

Two verdicts compare the mixture with careful cloning:

* ``beyond intervals``: the two 95% intervals do not overlap (the issue's reading);
* ``paired``: the 95% interval of the per-seed difference (same seed, same demonstrations,
  same evaluation episodes) excludes 0.

The regimes are fixed here, before the runs they read: few demonstrations of a continuous
task (Pendulum, 5 episodes of 200 steps), the short highway from 5 demonstrations, one
demonstration on the paper's 1,200-step highway, and covariate shift at test time (the
``-noisy`` tasks). The last rows are the tasks where careful cloning already reaches the
expert: there the apprentice's rows are cloning's result (``pi_0`` is the clone), shown so the
table says what the iterations do not add.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

import numpy as np  # noqa: E402

import bench_deep  # noqa: E402
from apprenticeship.experiments.report import confidence_interval, format_interval  # noqa: E402


@dataclass(frozen=True)
class Regime:
    """One row: the apprentice's method on a task from ``demonstrations`` episodes."""

    label: str
    task: str
    method: str
    demonstrations: int
    budget: tuple[int, int]
    cloning_fails: bool
    gail_budget: tuple[int, int] | None = None

    def __post_init__(self) -> None:
        if self.task not in bench_deep.TASK_NAMES:
            raise ValueError(f"unknown task {self.task!r}: one of {bench_deep.TASK_NAMES}")
        if self.method not in bench_deep.METHODS:
            raise ValueError(f"unknown method {self.method!r}")

    def command(self) -> str:
        """The ``bench_deep.py`` calls that store this row's runs.

        The apprentice's first, then careful cloning's and GAIL's (GAIL at ``gail_budget``, or
        at the task's own budget).
        """
        steps, iterations = self.budget
        demos = "" if self.demonstrations == 5 else f" --demonstrations {self.demonstrations}"
        gail = (
            ""
            if self.gail_budget is None
            else (f" --timesteps {self.gail_budget[0]} --iterations {self.gail_budget[1]}")
        )
        return (
            f'python benchmarks/bench_deep.py --tasks {self.task} --methods "{self.method}"'
            f"{demos} --timesteps {steps} --iterations {iterations}; "
            f'python benchmarks/bench_deep.py --tasks {self.task} --methods "BC, standardised" '
            f"GAIL{demos}{gail}"
        )


REGIMES: tuple[Regime, ...] = (
    Regime("Pendulum-v1, 5 demos", "pendulum", "projection warm", 5, (4_000, 3), True),
    Regime("highway (200 steps), 5 demos", "highway", "projection warm", 5, (6_000, 5), True),
    Regime(
        "highway-long (1,200 steps), 1 demo",
        "highway-long",
        "projection warm",
        1,
        (6_000, 10),
        True,
        gail_budget=(6_000, 10),
    ),
    Regime("highway-noisy, 5 demos", "highway-noisy", "projection warm", 5, (6_000, 5), True),
    Regime(
        "mountaincar-noisy, 5 demos",
        "mountaincar-noisy",
        "projection warm + BC pretraining",
        5,
        (16_384, 3),
        False,
    ),
    Regime(
        "acrobot-noisy, 5 demos",
        "acrobot-noisy",
        "projection warm + BC pretraining",
        5,
        (16_384, 3),
        False,
    ),
    Regime(
        "MountainCar-v0, 5 demos",
        "mountaincar",
        "projection warm + BC pretraining",
        5,
        (4_096, 2),
        False,
    ),
    Regime(
        "Acrobot-v1, 5 demos", "acrobot", "projection warm + BC pretraining", 5, (4_096, 2), False
    ),
    Regime(
        "CartPole-v1, 5 demos",
        "cartpole",
        "projection warm + BC pretraining",
        5,
        (12_288, 4),
        False,
    ),
    Regime(
        "highway-long (1,200 steps), 5 demos",
        "highway-long",
        "projection warm",
        5,
        (6_000, 10),
        False,
    ),
)


def normaliser(task_store: dict[str, Any], seed: int) -> tuple[float, float] | None:
    """``(expert, random)`` returns of ``seed``'s reference, or None when not measured."""
    reference = task_store.get("reference", {}).get(str(seed))
    if reference is None:
        return None
    return float(reference["expert_return"]), float(reference["random_return"])


def per_seed(
    task_store: dict[str, Any], method: str, demonstrations: int, budget: tuple[int, int] | None
) -> dict[int, tuple[float | None, float]]:
    """``{seed: (pi_0, final)}`` normalised returns of one method's stored runs.

    ``pi_0`` is None for methods without iterations (cloning, GAIL). ``budget`` (steps,
    iterations) selects the apprentice's runs of that budget; None takes any.
    """
    values: dict[int, tuple[float | None, float]] = {}
    for key, run in task_store.get("runs", {}).items():
        name, demos, seed = bench_deep.parse_key(key)
        if name != method or demos != demonstrations:
            continue
        if budget is not None and tuple(run.get("budget", ())) != budget:
            continue
        scale = normaliser(task_store, seed)
        if scale is None:
            continue
        curve = bench_deep.curve(run)
        final = run["final_return"] if "final_return" in run else curve[-1]
        initial = curve[0] if "mixture_returns" in run else None
        values[seed] = (
            None if initial is None else bench_deep.normalised_return(initial, *scale),
            bench_deep.normalised_return(final, *scale),
        )
    return values


def imitation_per_seed(out: Path, task: str, demonstrations: int) -> dict[str, dict[int, float]]:
    """The stored rows of imitation 1.0.1 for ``task``: ``{algorithm: {seed: normalised}}``.

    Reads both layouts ``imitation_reference.py`` writes: one method per file (its BC rows),
    or ``{"algorithms": {name: {"demonstrations": n, "runs": {seed: {...}}}}}``.
    """
    path = out / "imitation" / f"{task}.json"
    if not path.exists():
        return {}
    stored = json.loads(path.read_text())
    entries = stored.get("algorithms") or {stored.get("method", "BC"): stored}
    found: dict[str, dict[int, float]] = {}
    for name, entry in entries.items():
        if entry.get("demonstrations", demonstrations) != demonstrations:
            continue
        runs = {int(seed): float(run["normalised"]) for seed, run in entry["runs"].items()}
        if runs:
            found[str(name)] = runs
    return found


def cell(values: Sequence[float]) -> str:
    """``mean ± half (v0, v1, ...)``; ``-`` when nothing ran."""
    if not values:
        return "-"
    seeds = ", ".join(f"{v:.2f}" for v in values)
    return f"{format_interval(confidence_interval(list(values)), 2)} ({seeds})"


def verdicts(mixture: dict[int, float], cloning: dict[int, float]) -> tuple[str, str]:
    """The two comparisons of the mixture with careful cloning (see the module docstring)."""
    if len(mixture) < 2 or len(cloning) < 2:
        return "-", "-"
    mean_m, half_m = confidence_interval(list(mixture.values()))
    mean_c, half_c = confidence_interval(list(cloning.values()))
    assert half_m is not None and half_c is not None
    if mean_m - half_m > mean_c + half_c:
        apart = "above"
    elif mean_m + half_m < mean_c - half_c:
        apart = "below"
    else:
        apart = "overlap"
    shared = sorted(set(mixture) & set(cloning))
    if len(shared) < 2:
        return apart, "-"
    difference, half = confidence_interval([mixture[s] - cloning[s] for s in shared])
    if half is None or not math.isfinite(half):
        return apart, "-"
    sign = "above" if difference - half > 0 else "below" if difference + half < 0 else "tie"
    return apart, f"{sign} ({difference:+.2f} ± {half:.2f})"


def rows(out: Path) -> list[dict[str, Any]]:
    """One dict per regime with its per-seed values and verdicts."""
    found = []
    for regime in REGIMES:
        store = bench_deep.load_store(out, regime.task)
        apprentice = per_seed(store, regime.method, regime.demonstrations, regime.budget)
        cloning = per_seed(store, "BC, standardised", regime.demonstrations, None)
        gail = per_seed(store, "GAIL", regime.demonstrations, None)
        gail_steps = {
            run["environment_steps"][-1]
            for key, run in store.get("runs", {}).items()
            if bench_deep.parse_key(key)[:2] == ("GAIL", regime.demonstrations)
        }
        mixture = {seed: final for seed, (_, final) in sorted(apprentice.items())}
        initial = [first for _, (first, _) in sorted(apprentice.items()) if first is not None]
        bc = {seed: final for seed, (_, final) in sorted(cloning.items())}
        apart, paired = verdicts(mixture, bc)
        found.append(
            {
                "regime": regime,
                "pi_0": initial,
                "mixture": list(mixture.values()),
                "bc": list(bc.values()),
                "gail": [final for _, (_, final) in sorted(gail.items())],
                "gail_steps": sorted(gail_steps),
                "imitation": imitation_per_seed(out, regime.task, regime.demonstrations),
                "apart": apart,
                "paired": paired,
            }
        )
    return found


def table(out: Path) -> str:
    """The Markdown table (normalised returns: random actions 0, the expert 1)."""
    lines = [
        "| regime | learner, steps x iterations | pi_0 | mixture | careful BC, same demos "
        "| GAIL (PPO), same demos | imitation 1.0.1 | mixture vs BC: intervals | paired difference "
        "| command |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    section = None
    for row in rows(out):
        regime: Regime = row["regime"]
        if regime.cloning_fails != section:
            section = regime.cloning_fails
            title = "where cloning falls short" if section else "where cloning reaches the expert"
            lines.append(f"| **{title}** | | | | | | | | | |")
        learner = bench_deep.make_tasks()[regime.task].learner.upper()
        warm = regime.method.replace("projection warm", "projection, warm")
        imitation = "; ".join(
            f"{name}: {cell(list(v.values()))}" for name, v in row["imitation"].items()
        )
        gail = cell(row["gail"])
        if row["gail_steps"]:
            gail += " at " + ", ".join(f"{steps:,.0f}" for steps in row["gail_steps"]) + " steps"
        lines.append(
            f"| {regime.label} | {warm} ({learner}), {regime.budget[0]:,} x "
            f"{regime.budget[1]} | {cell(row['pi_0'])} | {cell(row['mixture'])} "
            f"| {cell(row['bc'])} | {gail} | {imitation or '-'} | {row['apart']} "
            f"| {row['paired']} | `{regime.command()}` |"
        )
    return "\n".join(lines) + "\n"


def curves(
    task_store: dict[str, Any], method: str, demonstrations: int
) -> tuple[np.ndarray, np.ndarray] | None:
    """Environment steps and the per-seed normalised return curves (seeds x points).

    The apprentice's curve is its mixture after each iteration (``pi_0`` at 0 steps), GAIL's
    its own per-round estimate; seeds whose curves differ in length are left out.
    """
    found: list[tuple[list[float], list[float]]] = []
    for key, run in sorted(task_store.get("runs", {}).items()):
        name, demos, seed = bench_deep.parse_key(key)
        scale = normaliser(task_store, seed)
        if name != method or demos != demonstrations or scale is None:
            continue
        if "environment_steps" not in run:
            continue
        values = [bench_deep.normalised_return(v, *scale) for v in bench_deep.curve(run)]
        found.append(([float(x) for x in run["environment_steps"]], values))
    if not found:
        return None
    steps = found[0][0]
    kept = [values for x, values in found if x == steps and len(values) == len(steps)]
    return np.asarray(steps), np.asarray(kept)


def plot(out: Path, path: Path) -> None:
    """The regimes where cloning falls short: return against environment steps, 95% bands."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from scipy import stats

    shown = [regime for regime in REGIMES if regime.cloning_fails]
    columns = 2
    rows_ = -(-len(shown) // columns)
    figure, grid = plt.subplots(rows_, columns, figsize=(9.0, 3.3 * rows_), sharey=True)
    axes = list(np.ravel(grid))[: len(shown)]
    for axis, regime in zip(axes, shown, strict=True):
        store = bench_deep.load_store(out, regime.task)
        for method, colour in ((regime.method, "tab:blue"), ("GAIL", "tab:red")):
            found = curves(store, method, regime.demonstrations)
            if found is None:
                continue
            steps, values = found
            mean = values.mean(axis=0)
            label = f"{'projection' if method == regime.method else method} ({len(values)} seeds)"
            axis.plot(steps, mean, marker="o", markersize=3, color=colour, label=label)
            if len(values) > 1:
                half = stats.t.ppf(0.975, len(values) - 1) * values.std(axis=0, ddof=1)
                half /= np.sqrt(len(values))
                axis.fill_between(steps, mean - half, mean + half, color=colour, alpha=0.2)
        cloning = [
            final
            for _, final in per_seed(
                store, "BC, standardised", regime.demonstrations, None
            ).values()
        ]
        if cloning:
            mean, half = confidence_interval(cloning)
            axis.axhline(mean, color="tab:gray", linestyle="--", label="careful BC (no steps)")
            if half is not None:
                axis.axhspan(mean - half, mean + half, color="tab:gray", alpha=0.15)
        axis.axhline(1.0, color="black", linewidth=0.8)
        axis.set_title(regime.label, fontsize=10)
        axis.set_xlabel("environment steps")
        axis.set_ylim(-0.4, 1.15)
        axis.grid(alpha=0.3)
    for axis in axes[::columns]:
        axis.set_ylabel("return (random 0, expert 1)")
    axes[0].legend(loc="lower right", fontsize=8)
    figure.tight_layout()
    figure.savefig(path, dpi=110)
    plt.close(figure)


def main(argv: Sequence[str] | None = None) -> None:
    """Print the table and write it beside the runs (``beyond_cloning.md``)."""
    parser = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("benchmarks/results/deep"))
    args = parser.parse_args(argv)
    text = table(args.out)
    print(text)
    (args.out / "beyond_cloning.md").write_text(text)
    plot(args.out, args.out / "beyond_cloning.png")


if __name__ == "__main__":
    main()
