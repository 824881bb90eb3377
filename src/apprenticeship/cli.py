"""The ``apprenticeship`` command line.

``apprenticeship gridworld``: build the paper's gridworld, draw a sparse true reward, plan the
expert's optimal policy, sample expert demonstrations and print the expert's feature expectations
three ways (exact occupancy, Monte Carlo with standard errors, empirical from the demonstrations).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections.abc import Callable, Sequence
from contextlib import AbstractContextManager, nullcontext
from typing import Any

import numpy as np

from apprenticeship.demonstrations import rollout, save_demonstrations
from apprenticeship.feature_expectations import (
    empirical_feature_expectations,
    expected_return,
    feature_expectations,
    monte_carlo_feature_expectations,
    truncation_horizon,
)
from apprenticeship.planning import PlanningCallback, policy_iteration
from apprenticeship.worlds.gridworld import gridworld, sample_sparse_weights


def _progress(
    enabled: bool, description: str
) -> tuple[AbstractContextManager[Any], PlanningCallback | None]:
    """A rich spinner with the planner's current bound, when rich is installed and enabled."""
    if not enabled:
        return nullcontext(), None
    try:
        from rich.progress import Progress, SpinnerColumn, TextColumn, TimeElapsedColumn
    except ImportError:
        return nullcontext(), None
    progress = Progress(
        SpinnerColumn(), TextColumn("{task.description}"), TimeElapsedColumn(), transient=True
    )
    task = progress.add_task(description, total=None)

    def update(iteration: int, bound: float) -> None:
        progress.update(
            task, description=f"{description}: iteration {iteration}, bound {bound:.2e}"
        )

    return progress, update


def _gridworld(args: argparse.Namespace) -> int:
    rng = np.random.default_rng(args.seed)
    timings: dict[str, float] = {}
    start = time.perf_counter()
    mdp = gridworld(args.size, args.macrocell, slip=args.slip, gamma=args.gamma)
    timings["build_s"] = time.perf_counter() - start
    weights = sample_sparse_weights(mdp.n_features, rng)
    show_progress = not args.json and sys.stderr.isatty()
    context, callback = _progress(show_progress, "planning the expert")
    start = time.perf_counter()
    with context:
        plan = policy_iteration(mdp, weights, evaluation_sweeps=20, callback=callback)
    timings["planning_s"] = time.perf_counter() - start
    start = time.perf_counter()
    mu_exact = feature_expectations(mdp, plan.policy)
    timings["exact_mu_s"] = time.perf_counter() - start
    horizon = args.horizon or truncation_horizon(mdp.gamma, args.eps)
    start = time.perf_counter()
    demonstrations = rollout(mdp, plan.policy, args.demonstrations, horizon, rng)
    mu_empirical = empirical_feature_expectations(demonstrations, mdp.features, mdp.gamma)
    timings["demonstrations_s"] = time.perf_counter() - start
    start = time.perf_counter()
    estimate = monte_carlo_feature_expectations(mdp, plan.policy, args.monte_carlo, horizon, rng)
    timings["monte_carlo_s"] = time.perf_counter() - start
    if args.save_demonstrations:
        save_demonstrations(demonstrations, args.save_demonstrations)
    scale = 1.0 - mdp.gamma
    summary = {
        "mdp": {"states": mdp.n_states, "actions": mdp.n_actions, "features": mdp.n_features,
                "gamma": mdp.gamma, "memory_bytes": mdp.nbytes},
        "true_weights_nonzero": np.flatnonzero(weights).tolist(),
        "expert_value": expected_return(mdp, plan.policy, weights),
        "planning": {"method": plan.method, "iterations": plan.iterations,
                     "suboptimality_bound": plan.suboptimality_bound},
        "horizon": horizon,
        "demonstrations": args.demonstrations,
        "mu_exact": mu_exact.tolist(),
        "mu_empirical": mu_empirical.tolist(),
        "mu_monte_carlo": estimate.mean.tolist(),
        "mu_monte_carlo_standard_error": estimate.standard_error.tolist(),
        "empirical_error_l2_scaled": float(scale * np.linalg.norm(mu_empirical - mu_exact)),
        "timings": timings,
    }  # fmt: skip
    if args.json:
        print(json.dumps(summary))
        return 0
    _print_report(summary, weights, scale, print)
    return 0


def _print_report(
    summary: dict[str, Any], weights: np.ndarray, scale: float, emit: Callable[[str], None]
) -> None:
    info = summary["mdp"]
    emit(
        f"gridworld: {info['states']:,} states, {info['actions']} actions, {info['features']} "
        f"features, gamma {info['gamma']}, {info['memory_bytes'] / 2**20:.1f} MiB"
    )
    emit(f"true reward: non-zero weights on features {summary['true_weights_nonzero']}")
    planning = summary["planning"]
    emit(
        f"expert: {planning['method']} in {planning['iterations']} iterations "
        f"(suboptimality <= {planning['suboptimality_bound']:.1e}), "
        f"value {summary['expert_value']:.4f}"
    )
    emit(f"demonstrations: {summary['demonstrations']} trajectories of {summary['horizon']} steps")
    emit("")
    emit("(1 - gamma)-scaled feature expectations of the expert, features with true weight > 0")
    emit(
        f"{'feature':>8} {'weight':>8} {'exact':>10} {'empirical':>10} {'monte carlo':>12} "
        f"{'+- s.e.':>9}"
    )
    exact = np.asarray(summary["mu_exact"])
    empirical = np.asarray(summary["mu_empirical"])
    carlo = np.asarray(summary["mu_monte_carlo"])
    error = np.asarray(summary["mu_monte_carlo_standard_error"])
    for index in summary["true_weights_nonzero"]:
        emit(
            f"{index:>8} {weights[index]:>8.4f} {scale * exact[index]:>10.4f} "
            f"{scale * empirical[index]:>10.4f} {scale * carlo[index]:>12.4f} "
            f"{scale * error[index]:>9.4f}"
        )
    emit("")
    emit(f"||mu_empirical - mu_exact||_2 (scaled): {summary['empirical_error_l2_scaled']:.4f}")
    timings = summary["timings"]
    emit("timings: " + ", ".join(f"{key[:-2]} {value:.2f} s" for key, value in timings.items()))


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="apprenticeship",
        description="Apprenticeship learning via inverse RL (Abbeel & Ng 2004).",
    )
    commands = parser.add_subparsers(dest="command", required=True)
    grid = commands.add_parser(
        "gridworld",
        help="plan an expert in the paper's gridworld, sample demonstrations, print mu",
        description="Build the paper's gridworld, draw a sparse true reward, plan the expert, "
        "sample demonstrations and print its feature expectations (exact, Monte Carlo, empirical).",
    )
    grid.add_argument("--size", type=int, default=128, help="grid side (default 128)")
    grid.add_argument("--macrocell", type=int, default=16, help="macrocell side (default 16)")
    grid.add_argument("--slip", type=float, default=0.3, help="random-move probability (0.3)")
    grid.add_argument("--gamma", type=float, default=0.99, help="discount (default 0.99)")
    grid.add_argument("--demonstrations", type=int, default=100, help="expert trajectories (100)")
    grid.add_argument("--monte-carlo", type=int, default=1000, help="Monte Carlo episodes (1000)")
    grid.add_argument("--eps", type=float, default=0.01,
                      help="truncation tolerance that sets the horizon (default 0.01)")  # fmt: skip
    grid.add_argument("--horizon", type=int, default=None, help="override the horizon")
    grid.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    grid.add_argument("--save-demonstrations", metavar="FILE", help="write the demos (.npz)")
    grid.add_argument("--json", action="store_true", help="print one JSON object")
    grid.set_defaults(handler=_gridworld)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.handler(args))
    except ValueError as error:
        parser.exit(2, f"apprenticeship: error: {error}\n")


if __name__ == "__main__":
    raise SystemExit(main())
