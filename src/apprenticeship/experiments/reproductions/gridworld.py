"""Reproduce Abbeel & Ng (2004) Sec. 4.1, the gridworld's Fig. 3 and Fig. 4.

Fig. 3 shows convergence, Fig. 4 performance against the number of expert trajectories, with the
behavioural-cloning baselines.

Settings follow the paper: 128 x 128 grid, 64 macrocell features, 30% noise, gamma 0.99,
sparse random true weights. The paper does not give the length of its demonstrations; by default
they are truncated at the 0.01-horizon (917 steps), and the ``paper`` preset
(:meth:`GridworldReproduction.paper`) records 75-step demonstrations, the length at which Fig. 4's
small-``m`` points come out as the paper's (``docs/reproducing.md`` has the numbers).

* Fig. 3: for each instance, projection and max-margin against the *exact* expert mu_E, 30
  iterations (eps = 0); the ``(1 - gamma)``-scaled margin per iteration (the distance to mu_E).
* Fig. 4: for each instance and number ``m`` of expert trajectories, apprenticeship learning
  (projection, up to 15 iterations, stopping at ``(1 - gamma) t <= 0.001``; the best policy
  in the set hardly changes after iteration 15: ``docs/reproducing.md``) with all 64
  features and with only the features of non-zero true weight, and the three baselines.
  Performance is the true value of the best policy in the returned set divided by the expert's
  (the paper's measure), and also the mixture's.

Every (instance, m, method) is one sweep cell (:mod:`apprenticeship.experiments.sweep`).
"""

from __future__ import annotations

import contextlib
import functools
import statistics
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from apprenticeship.algorithms.learner import apprenticeship_learning
from apprenticeship.baselines import (
    mimic_the_expert,
    parameterized_majority,
    parameterized_stochastic,
)
from apprenticeship.data.demonstrations import Demonstrations, rollout
from apprenticeship.data.storage import StoredFileError, holds_directory_lock
from apprenticeship.experiments.plots import plot_margin_curves, plot_performance_against_m
from apprenticeship.experiments.report import (
    markdown_header,
    markdown_row,
    standard_error,
    total_time_line,
    write_csv,
)
from apprenticeship.experiments.reproductions.common import (
    STORE_NAME,
    ReproductionRun,
    SweepOptions,
)
from apprenticeship.experiments.sweep import Cell, Executor
from apprenticeship.feature_expectations import (
    empirical_feature_expectations,
    expected_return,
    feature_expectations,
    truncation_horizon,
)
from apprenticeship.inner_loops.tabular import TabularInnerLoop
from apprenticeship.planning import policy_iteration
from apprenticeship.tabular.mdp import TabularMDP
from apprenticeship.tabular.policies import TabularPolicy
from apprenticeship.worlds.gridworld import gridworld, macrocell_of_states, sample_sparse_weights

#: Absolute planning tolerance of the inner loop: unit reward weights and features of norm <= 1
#: bound |R| by 1, so values by 100; 0.01 is a relative 1e-4, far below the margins reached.
PLANNING_TOLERANCE = 0.01

METHODS = ("irl_nonzero", "irl_all", "param_stochastic", "param_majority", "mimic")
METHOD_LABELS = {
    "irl_nonzero": "IRL, non-zero-weight features only",
    "irl_all": "IRL, all 64 features",
    "param_stochastic": "parameterized policy, stochastic",
    "param_majority": "parameterized policy, majority vote",
    "mimic": "mimic the expert",
}
#: Fig. 4 of the paper, read off the plot (+-0.02), from the reference notes.
PAPER_FIG4: dict[str, dict[int, float]] = {
    "irl_nonzero": dict(zip((1, 2, 5, 10, 20, 50, 100, 1000, 10**4, 10**5),
                            (.78, .85, .91, .93, .98, .98, .99, 1.0, 1.0, 1.0), strict=True)),
    "irl_all": dict(zip((1, 2, 5, 10, 20, 50, 100, 1000, 10**4, 10**5),
                        (.54, .74, .89, .92, .97, .98, .99, 1.0, 1.0, 1.0), strict=True)),
    "param_stochastic": dict(zip((1, 2, 5, 10, 20, 50, 100, 1000, 10**4, 10**5),
                                 (.15, .19, .30, .40, .61, .76, .85, .87, .87, .865), strict=True)),
    "param_majority": dict(zip((1, 2, 5, 10, 20, 50, 100, 1000, 10**4, 10**5),
                               (.15, .19, .28, .35, .50, .62, .69, .71, .725, .71), strict=True)),
    "mimic": dict(zip((1, 2, 5, 10, 20, 50, 100, 1000, 10**4, 10**5),
                      (.11, .13, .16, .20, .26, .39, .55, .95, 1.0, 1.0), strict=True)),
}  # fmt: skip
#: Fig. 3 of the paper: scaled distance at iterations 3, 5, 10, 20, 30.
FIG3_ALGORITHMS = ("max_margin", "projection")
#: The iterations the Fig. 3 table reports.
FIG3_CHECKPOINTS = (3, 5, 10, 20, 30)
PAPER_FIG3 = {
    "max_margin": {3: 0.040, 5: 0.024, 10: 0.0095, 20: 0.0037, 30: 0.0020},
    "projection": {3: 0.037, 5: 0.019, 10: 0.0075, 20: 0.0030, 30: 0.0017},
}


#: The demonstration length of the ``paper`` preset: with 75-step demonstrations Fig. 4's
#: all-features row at m = 1, 2 is within one standard error of the paper's (docs/reproducing.md).
PAPER_DEMONSTRATION_LENGTH = 75


@dataclass(frozen=True)
class GridworldReproduction:
    """The settings of one reproduction (defaults: the paper's stated ones).

    ``demonstration_length`` is the number of steps of each expert demonstration of Fig. 4;
    ``None`` (default) is the 0.01-horizon of ``gamma`` (917 steps at 0.99).
    """

    size: int = 128
    macrocell: int = 16
    fig4_instances: int = 20
    fig3_instances: int = 40
    trajectories: tuple[int, ...] = (1, 2, 5, 10, 20, 50, 100, 1000, 10_000)
    iterations: int = 30
    fig4_iterations: int = 15
    fig4_eps: float = 0.001
    seed: int = 0
    demonstration_length: int | None = None

    def __post_init__(self) -> None:
        length = self.demonstration_length
        if length is not None and (isinstance(length, bool) or not isinstance(length, int)
                                   or length < 1):  # fmt: skip
            raise ValueError(
                f"demonstration_length must be a positive number of steps (e.g. "
                f"{PAPER_DEMONSTRATION_LENGTH}), or None (unset) for the 0.01-horizon; "
                f"got {length!r}"
            )

    @classmethod
    def paper(cls) -> GridworldReproduction:
        """The paper's settings with 75-step demonstrations.

        The protocol whose Fig. 4 matches the paper's at small ``m`` (the paper does not
        state its demonstration length).
        """
        return cls(demonstration_length=PAPER_DEMONSTRATION_LENGTH)

    @classmethod
    def quick(cls) -> GridworldReproduction:
        """A small preset for CI: 32 x 32 grid (8 x 8 macrocells), few instances, m <= 100."""
        return cls(size=32, macrocell=4, fig4_instances=3, fig3_instances=3,
                   trajectories=(1, 5, 20, 100), iterations=15, fig4_iterations=15)  # fmt: skip


#: The named presets of ``apprenticeship reproduce gridworld --preset``.
PRESETS = {
    "horizon": GridworldReproduction,
    "paper": GridworldReproduction.paper,
    "quick": GridworldReproduction.quick,
}


def demonstration_steps(settings: GridworldReproduction, gamma: float = 0.99) -> int:
    """The length of each Fig. 4 demonstration under ``settings``.

    The 0.01-horizon of ``gamma`` unless ``demonstration_length`` is set.
    """
    if settings.demonstration_length is not None:
        return settings.demonstration_length
    return truncation_horizon(gamma, 0.01)


def describe_protocol(settings: GridworldReproduction, gamma: float = 0.99) -> str:
    """One paragraph saying which demonstrations Fig. 4 used.

    It also says how that relates to the paper's figure; it is printed at the top of the report.
    """
    steps = demonstration_steps(settings, gamma)
    if settings.demonstration_length is None:
        source = "the 0.01-horizon"
    else:
        source = "the paper preset" if steps == PAPER_DEMONSTRATION_LENGTH else "as set"
    head = (
        f"Protocol: {settings.size} x {settings.size} gridworld, {settings.fig4_instances} "
        f"Fig. 4 instances, demonstrations of {steps} steps ({source})."
    )
    if settings.size != 128 or settings.macrocell != 16:
        return f"{head} Not the paper's 128 x 128 world: its values are not Fig. 4's."
    note = "The paper does not give its demonstration length."
    if steps == PAPER_DEMONSTRATION_LENGTH:
        return (
            f"{head} {note} With {steps}-step demonstrations the all-features row comes "
            "out at about 0.55 / 0.70 at m = 1, 2, Fig. 4's .54 / .74; the figure's other points "
            "at m <= 50 come out up to 0.13 lower (a 75-step mu_E holds 53% of the discounted "
            "weight of any policy's mu), and within 0.05 from m = 100 on."
        )
    return (
        f"{head} {note} Its small-m points match {PAPER_DEMONSTRATION_LENGTH}-step "
        "demonstrations (--preset paper); the 0.01-horizon's 917-step ones put the all-features "
        "row at about 0.76 / 0.85 at m = 1, 2 (Fig. 4: .54 / .74) and within 0.05 of Fig. 4 "
        "from m = 5 on."
    )


# ---------------------------------------------------------------------- cell functions
@functools.lru_cache(maxsize=2)
def _world(size: int, macrocell: int) -> TabularMDP:
    return gridworld(size, macrocell)


@functools.lru_cache(maxsize=8)
def _instance(size: int, macrocell: int, seed: int) -> tuple[np.ndarray, TabularPolicy, float]:
    mdp = _world(size, macrocell)
    weights = sample_sparse_weights(mdp.n_features, np.random.default_rng(seed))
    expert = policy_iteration(mdp, weights, evaluation_sweeps=20).policy
    return weights, expert, expected_return(mdp, expert, weights)


@functools.lru_cache(maxsize=4)
def _demonstrations(size: int, macrocell: int, seed: int, m: int, length: int) -> Demonstrations:
    mdp = _world(size, macrocell)
    _, expert, _ = _instance(size, macrocell, seed)
    rng = np.random.default_rng([seed, m])
    return rollout(mdp, expert, m, length, rng)


def fig4_cell(parameters: Mapping[str, Any]) -> dict[str, Any]:
    """Performance of one method for one instance and one ``m`` (a sweep cell)."""
    size, macrocell, seed = parameters["size"], parameters["macrocell"], parameters["seed"]
    m, method = parameters["m"], parameters["method"]
    start = time.perf_counter()
    mdp = _world(size, macrocell)
    weights, _, expert_value = _instance(size, macrocell, seed)
    demos = _demonstrations(size, macrocell, seed, m, parameters["length"])
    cells = macrocell_of_states(size, macrocell)
    result: dict[str, Any] = {}
    if method in ("irl_all", "irl_nonzero"):
        model, model_weights = mdp, weights
        if method == "irl_nonzero":
            support = np.flatnonzero(weights)
            model = TabularMDP(mdp.transitions, mdp.features[:, support], mdp.initial, mdp.gamma)
            model_weights = weights[support]
        mu_expert = empirical_feature_expectations(demos, model.features, model.gamma)
        run = apprenticeship_learning(
            mu_expert,
            TabularInnerLoop(model, tol=PLANNING_TOLERANCE),
            algorithm="projection",
            eps=parameters["eps"] / (1.0 - mdp.gamma),
            max_iterations=parameters["iterations"],
        )
        # Exact values from the exact mu_i: J(pi_i) = w* . mu_i (the dropped features have
        # zero true weight), and the mixture's is sum_i lambda_i J(pi_i).
        values = run.values(model_weights)
        result["performance_best"] = float(values.max()) / expert_value
        result["performance_mixture"] = float(run.mixture_weights @ values) / expert_value
        result["iterations"] = run.iterations
    else:
        n_states, n_actions = mdp.n_states, mdp.n_actions
        if method == "mimic":
            policy = mimic_the_expert(demos, n_states, n_actions)
        elif method == "param_stochastic":
            policy = parameterized_stochastic(demos, n_states, n_actions, cells)
        elif method == "param_majority":
            policy = parameterized_majority(demos, n_states, n_actions, cells)
        else:
            raise ValueError(f"unknown method {method!r}")
        performance = expected_return(mdp, policy, weights) / expert_value
        result["performance_best"] = result["performance_mixture"] = performance
    result["seconds"] = time.perf_counter() - start
    return result


#: What a stored cell of each figure holds (checked when the store is read).
FIG4_FIELDS = {"performance_best": "number", "performance_mixture": "number",
               "seconds": "number", "iterations": "count?"}  # fmt: skip
FIG3_FIELDS = {"scaled_margins": "numbers"}


def fig3_cell(parameters: Mapping[str, Any]) -> dict[str, Any]:
    """Scaled margins per iteration of one algorithm against an exact expert (a sweep cell)."""
    size, macrocell, seed = parameters["size"], parameters["macrocell"], parameters["seed"]
    mdp = _world(size, macrocell)
    _, expert, _ = _instance(size, macrocell, seed)
    run = apprenticeship_learning(
        feature_expectations(mdp, expert),
        TabularInnerLoop(mdp, tol=PLANNING_TOLERANCE),
        algorithm=parameters["algorithm"],
        eps=0.0,
        max_iterations=parameters["iterations"],
    )
    return {"scaled_margins": [(1.0 - mdp.gamma) * margin for margin in run.margins]}


# ---------------------------------------------------------------------- the reproduction
@holds_directory_lock("out", "reproduce gridworld")
def reproduce_gridworld(
    settings: GridworldReproduction,
    out: Path,
    *,
    executor: Executor = "process",
    workers: int | None = None,
    address: str | None = None,
    progress: bool = True,
) -> dict[str, Any]:
    """Run both figures through the sweep runner, write CSVs, plots and a report; return it.

    Args:
        settings: what to run.
        out: the output directory (created; its ``cells.jsonl`` is resumed from).
        executor: ``"process"``, ``"serial"`` or ``"ray"`` (see
            :func:`~apprenticeship.experiments.sweep.run_sweep`).
        workers: processes for ``"process"`` (default: all cores).
        address: a Ray cluster address.
        progress: show the sweep's progress bar on a terminal.

    Returns:
        The summary: ``fig4`` (per method and ``m``: mean performance, its standard error, the
        mixture's and the paper's), ``fig3`` (per algorithm and iteration: mean scaled margin
        and its standard error), ``seconds`` and ``settings``.
    """
    run = ReproductionRun(out, SweepOptions(executor, workers, address, progress))
    fig4_cells, fig3_cells = _fig4_cells(settings), _fig3_cells(settings)
    fig4 = run.sweep(fig4_cell, fig4_cells, "Fig. 4 cells", FIG4_FIELDS)
    fig3 = run.sweep(fig3_cell, fig3_cells, "Fig. 3 cells", FIG3_FIELDS)
    lengths = {len(fig3[cell.key]["scaled_margins"]) for cell in fig3_cells}
    if len(lengths) > 1:
        raise StoredFileError(
            f"{out / STORE_NAME}: the stored Fig. 3 curves have different lengths "
            f"{sorted(lengths)}; remove the store (its cells run again)"
        )
    rows = [
        {
            "instance": cell.key.split("/")[1],
            "m": cell.parameters["m"],
            "method": cell.parameters["method"],
            **fig4[cell.key],
        }
        for cell in fig4_cells
    ]
    write_csv(out / "fig4.csv", rows)
    curves = {
        algorithm: np.array(
            [fig3[cell.key]["scaled_margins"] for cell in fig3_cells
             if cell.parameters["algorithm"] == algorithm]
        )
        for algorithm in FIG3_ALGORITHMS
        if fig3_cells  # --fig3-instances 0: Fig. 4 only
    }  # fmt: skip
    if curves:
        write_csv(out / "fig3.csv", _fig3_rows(curves))
    summary = {
        "fig4": _fig4_table(rows, settings.trajectories),
        "fig3": {
            algorithm: {
                str(i): [float(curve[:, i].mean()), standard_error(curve[:, i])]
                for i in range(curve.shape[1])
            }
            for algorithm, curve in curves.items()
        },
        "seconds": run.seconds(),
        "settings": settings.__dict__,
        "demonstration_steps": demonstration_steps(settings),
        "protocol": describe_protocol(settings),
    }
    with contextlib.suppress(ImportError):  # plots need the `plots` extra
        _plot(out, summary, settings)
    return summary


def _cell(settings: GridworldReproduction, key: str, seed: int, **parameters: Any) -> Cell:
    """A cell on the settings' gridworld for the instance ``seed``."""
    return Cell(key, {"size": settings.size, "macrocell": settings.macrocell, "seed": seed,
                      **parameters})  # fmt: skip


def _fig4_cells(settings: GridworldReproduction) -> list[Cell]:
    """One cell per Fig. 4 instance, ``m`` and method."""
    return [
        _cell(settings, f"fig4/{instance}/{m}/{method}", settings.seed + instance, m=m,
              method=method, iterations=settings.fig4_iterations, eps=settings.fig4_eps,
              length=demonstration_steps(settings))
        for instance in range(settings.fig4_instances)
        for m in settings.trajectories
        for method in METHODS
    ]  # fmt: skip


def _fig3_cells(settings: GridworldReproduction) -> list[Cell]:
    """One cell per Fig. 3 instance and algorithm (their seeds start at ``seed + 1000``)."""
    return [
        _cell(settings, f"fig3/{instance}/{algorithm}", settings.seed + 1000 + instance,
              algorithm=algorithm, iterations=settings.iterations)
        for instance in range(settings.fig3_instances)
        for algorithm in FIG3_ALGORITHMS
    ]  # fmt: skip


def _fig3_rows(curves: Mapping[str, np.ndarray]) -> list[dict[str, Any]]:
    """The rows of ``fig3.csv``: one per algorithm, instance and iteration."""
    return [
        {"algorithm": algorithm, "instance": index, "iteration": iteration, "scaled_margin": value}
        for algorithm, curve in curves.items()
        for index, margins in enumerate(curve)
        for iteration, value in enumerate(margins)
    ]


def _fig4_table(rows: list[dict[str, Any]], trajectories: Sequence[int]) -> dict[str, Any]:
    table: dict[str, Any] = {}
    for method in METHODS:
        table[method] = {}
        for m in trajectories:
            best = [r["performance_best"] for r in rows if r["method"] == method and r["m"] == m]
            mixture = [
                r["performance_mixture"] for r in rows if r["method"] == method and r["m"] == m
            ]
            table[method][str(m)] = {
                "best": statistics.fmean(best),
                "best_se": standard_error(best),
                "mixture": statistics.fmean(mixture),
                "paper": PAPER_FIG4[method].get(m),
            }
    return table


def format_report(summary: Mapping[str, Any]) -> str:
    """The Fig. 4 table (ours vs the paper) and the Fig. 3 checkpoints, as Markdown.

    Args:
        summary: what :func:`reproduce_gridworld` returns.
    """
    fig4 = summary["fig4"]
    ms = list(next(iter(fig4.values())).keys())
    lines = [
        *([summary["protocol"], ""] if "protocol" in summary else []),
        "Fig. 4: performance / expert (best policy in the set; mixture in brackets); the "
        "paper's below, read off its plot (+-0.02)",
        "",
        *markdown_header(["method", *(f"m = {m}" for m in ms)]),
    ]
    for method, cells in fig4.items():
        ours = [f"{cells[m]['best']:.2f} ({cells[m]['mixture']:.2f})" for m in ms]
        paper = ["" if cells[m]["paper"] is None else f"{cells[m]['paper']:.2f}" for m in ms]
        difference = [
            "" if cells[m]["paper"] is None else f"{cells[m]['best'] - cells[m]['paper']:+.2f}"
            for m in ms
        ]
        lines.append(markdown_row([METHOD_LABELS[method], *ours]))
        lines.append(markdown_row(["(paper)", *paper]))
        lines.append(markdown_row(["(ours - paper)", *difference]))
    if not summary["fig3"]:
        return "\n".join([*lines, "", total_time_line(summary["seconds"])])
    lines += [
        "",
        "Fig. 3: (1 - gamma) distance to mu_E at iteration (mean +- s.e.); paper in brackets",
        "",
        *markdown_header(["algorithm", *(str(i) for i in FIG3_CHECKPOINTS)]),
    ]
    for algorithm, curve in summary["fig3"].items():
        cells = []
        for iteration in FIG3_CHECKPOINTS:
            if str(iteration) in curve:
                mean, error = curve[str(iteration)]
                cells.append(f"{mean:.4f} +- {error:.4f} ({PAPER_FIG3[algorithm][iteration]})")
            else:
                cells.append("")
        lines.append(markdown_row([algorithm, *cells]))
    lines.append("")
    lines.append(total_time_line(summary["seconds"]))
    return "\n".join(lines)


def _plot(out: Path, summary: Mapping[str, Any], settings: GridworldReproduction) -> None:
    plot_performance_against_m(
        summary["fig4"],
        out / "fig4.png",
        labels={method: METHOD_LABELS[method] for method in summary["fig4"]},
        title=f"Fig. 4: {settings.size} x {settings.size} gridworld, "
        f"{settings.fig4_instances} instances, {demonstration_steps(settings)}-step demonstrations",
    )
    if not summary["fig3"]:
        return
    plot_margin_curves(
        summary["fig3"],
        out / "fig3.png",
        title=f"Fig. 3: {settings.fig3_instances} instances, exact mu_E",
    )
