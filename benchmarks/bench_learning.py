"""Apprenticeship-learning benchmark: 30 iterations on the 128 x 128 paper gridworld.

``python benchmarks/bench_learning.py [--iterations 30] [--instances 3]``: for each algorithm
(projection, max-margin) and inner-loop start (warm: each plan starts from the previous
response's policy and reuses its LU factorisation; cold: from scratch), run exactly
``--iterations`` iterations (eps = 0) against the exact expert mu_E of a sparse random reward,
and report the total time, the time per iteration and its split into planning, exact mu and the
outer step (projection update or the max-margin / min-norm-point QP). Medians over instances.
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

import apprenticeship as ap


def run_once(
    mdp: ap.TabularMDP, seed: int, algorithm: str, warm: bool, iterations: int
) -> dict[str, float]:
    """One apprenticeship run on ``mdp``: seconds by part, iterations, final scaled margin."""
    weights = ap.sample_sparse_weights(mdp.n_features, np.random.default_rng(seed))
    expert = ap.policy_iteration(mdp, weights, evaluation_sweeps=20).policy
    mu_expert = ap.feature_expectations(mdp, expert)
    inner = ap.TabularInnerLoop(mdp, warm_start=warm)
    start = time.perf_counter()
    result = ap.apprenticeship_learning(
        mu_expert,
        inner,
        algorithm=algorithm,
        eps=0.0,
        max_iterations=iterations,  # type: ignore[arg-type]
    )
    total = time.perf_counter() - start
    records = result.history[1:]
    return {
        "total_s": total,
        "iterations": float(result.iterations),
        "planning_s": sum(r.statistics["planning_seconds"] for r in records),
        "mu_s": sum(r.statistics["mu_seconds"] for r in records)
        + result.history[0].statistics["mu_seconds"],
        "step_s": sum(r.statistics["step_seconds"] for r in result.history),
        "scaled_margin": (1 - mdp.gamma) * result.margins[-1],
    }


def main() -> None:
    """Parse the command line, run the measurement and print its table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--iterations", type=int, default=30)
    parser.add_argument("--instances", type=int, default=3)
    parser.add_argument("--size", type=int, default=128)
    args = parser.parse_args()
    mdp = ap.gridworld(args.size, args.size // 8)
    ap.feature_expectations(mdp, ap.TabularPolicy.uniform(mdp.n_states, mdp.n_actions))  # imports
    print(f"{args.size} x {args.size} gridworld, {args.iterations} iterations, ", end="")
    print(f"median of {args.instances}")
    print(
        "| algorithm | start | total s | per iteration s | planning | exact mu | outer step ",
        end="",
    )
    print("| (1-gamma) t |")
    print("|---|---|---|---|---|---|---|---|")
    for algorithm in ("projection", "max_margin"):
        for warm in (True, False):
            runs = [
                run_once(mdp, seed, algorithm, warm, args.iterations)
                for seed in range(args.instances)
            ]
            median = {key: statistics.median(run[key] for run in runs) for key in runs[0]}
            total = median["total_s"]
            print(
                f"| {algorithm} | {'warm' if warm else 'cold'} | {total:.2f} | "
                f"{total / median['iterations']:.3f} | {100 * median['planning_s'] / total:.0f}% | "
                f"{100 * median['mu_s'] / total:.0f}% | {100 * median['step_s'] / total:.1f}% | "
                f"{median['scaled_margin']:.4f} |"
            )


if __name__ == "__main__":
    main()
