"""LPAL (one linear program) versus projection with the exact inner loop, by gridworld size.

``python benchmarks/bench_lpal.py [--sizes 16 32 50 64 96 128] [--gamma 0.99] [--seed 0]``

For each ``N x N`` paper gridworld (macrocells of ``N / 8`` cells, or the divisor of ``N``
nearest it, e.g. 5 for ``N = 50``: 100 features), the expert is the optimal policy of a sparse
random reward and ``mu_E`` its exact feature expectations. Then:

* **LPAL**: :func:`apprenticeship.lpal` with HiGHS's interior point method, with
  crossover to a vertex (the default) and without. It solves the game exactly (to the LP
  tolerance 1e-9): ``B = v* = 0`` here and ``mu(pi) = mu_E``.
* **LPAL by column generation** (``method="column_generation"``, the default gap
  ``1e-4 / (1 - gamma)``): its time and its certified gap ``(1 - gamma) (upper_bound - B)``.
* **projection**: Abbeel & Ng's projection algorithm with :class:`~apprenticeship.TabularInnerLoop`
  (modified policy iteration, warm starts, exact ``mu``) until the scaled margin
  ``(1 - gamma) t <= 1e-3`` (``--eps``), at most 300 iterations; the table also gives the time at
  which it first reached ``1e-2`` (the scale of the paper's plots). LPAL's answer is at least as
  accurate as either (its ``(1 - gamma) ||mu - mu_E||_2`` is shown), so "projection wins" means:
  the iterative method reaches a useful accuracy sooner than the LP reaches the exact one.

Times are wall-clock seconds of one run (CPU seconds in brackets, less sensitive to other load on
a shared machine); a size where HiGHS exceeds ``--time-limit`` is reported as such.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

import apprenticeship as ap
from apprenticeship.algorithms.linear_program import lpal

#: The coarser accuracy reported too: ``(1 - gamma) t <= 1e-2``, the scale of the paper's plots.
COARSE = 1e-2


def macrocell_size(size: int) -> int:
    """``size / 8`` when it divides; otherwise the divisor of ``size`` nearest ``size / 8``."""
    divisors = [d for d in range(1, size + 1) if size % d == 0]
    return min(divisors, key=lambda d: (abs(d - size / 8), d))


def timed(function, *args, **kwargs):  # type: ignore[no-untyped-def]
    """``function(*args, **kwargs)`` with its wall-clock and CPU seconds."""
    wall, cpu = time.perf_counter(), time.process_time()
    value = function(*args, **kwargs)
    return value, time.perf_counter() - wall, time.process_time() - cpu


def run_size(
    size: int, gamma: float, seed: int, eps: float, time_limit: float, max_iterations: int
) -> dict[str, str]:
    """LPAL (full LP, column generation) against projection on one gridworld size."""
    mdp = ap.gridworld(size, macrocell_size(size), gamma=gamma)
    weights = ap.sample_sparse_weights(mdp.n_features, np.random.default_rng(seed))
    expert = ap.policy_iteration(mdp, weights, evaluation_sweeps=20).policy
    mu_expert = ap.feature_expectations(mdp, expert)
    scale = 1.0 - gamma
    row = {
        "size": f"{size} x {size}",
        "states": f"{mdp.n_states:,}",
        "k": str(mdp.n_features),
    }
    lp_times: list[float] = []
    for crossover, label in ((True, "lpal"), (False, "lpal_nox")):
        try:
            result, wall, cpu = timed(
                lpal, mdp, mu_expert, method="highs-ipm", crossover=crossover,
                time_limit=time_limit,
            )  # fmt: skip
        except RuntimeError:
            row[label] = f"> {time_limit:.0f}"
            lp_times.append(float("inf"))
            continue
        lp_times.append(wall)
        row[label] = f"{wall:.2f} ({cpu:.2f})"
        if "lpal_accuracy" not in row:  # from the first LP that finished
            exact = result.exact_feature_expectations(mdp)
            row["lpal_accuracy"] = f"{scale * np.linalg.norm(exact - mu_expert):.1e}"
            row["lpal_mu_check"] = f"{np.abs(exact - result.feature_expectations).max():.0e}"
    columns, wall, cpu = timed(
        lpal, mdp, mu_expert, method="column_generation", time_limit=time_limit
    )
    row["lpal_cg"] = f"{wall:.2f} ({cpu:.2f}), {columns.solver_iterations} columns"
    row["lpal_cg_gap"] = f"{scale * columns.optimality_gap:.1e}"
    inner = ap.TabularInnerLoop(mdp)
    run, wall, cpu = timed(
        ap.projection, mu_expert, inner, eps=eps / scale, max_iterations=max_iterations, seed=seed
    )
    best_lp = min(lp_times)
    coarse = next((r for r in run.history if scale * r.margin <= COARSE), None)
    if coarse is None:
        row["proj_coarse"] = f"not reached in {run.iterations} it"
        row["faster_coarse"] = "LPAL"
    else:
        row["proj_coarse"] = f"{coarse.wall_seconds:.2f} ({coarse.iteration} it)"
        row["faster_coarse"] = "projection" if coarse.wall_seconds < best_lp else "LPAL"
    if run.converged:
        row["proj"] = f"{wall:.2f} ({cpu:.2f}), {run.iterations} it"
        row["faster"] = "projection" if wall < best_lp else "LPAL"
    else:
        row["proj"] = f"not reached: {wall:.2f} ({cpu:.2f}), {run.iterations} it"
        row["faster"] = "LPAL"
    row["proj_accuracy"] = f"{scale * run.guarantee:.1e}"
    return row


def crossover_size(rows: list[dict[str, str]], key: str) -> str | None:
    """The first size from which projection is faster at every larger size measured."""
    for index, row in enumerate(rows):
        if all(later[key] == "projection" for later in rows[index:]):
            return row["size"]
    return None


def main() -> None:
    """Parse the command line, run the measurement and print its table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", type=int, nargs="+", default=[16, 32, 50, 64, 96, 128])
    parser.add_argument("--gamma", type=float, default=0.99)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--eps", type=float, default=1e-3, help="projection's (1 - gamma) t")
    parser.add_argument("--time-limit", type=float, default=600.0, help="HiGHS seconds per LP")
    parser.add_argument("--max-iterations", type=int, default=300, help="projection's cap")
    args = parser.parse_args()
    ap.feature_expectations(ap.gridworld(8, 4), ap.TabularPolicy.uniform(64, 4))  # imports
    print(
        f"gamma = {args.gamma}, expert seed {args.seed}; projection to (1 - gamma) t <= "
        f"{args.eps:g}; seconds wall (CPU)"
    )
    columns = {
        "size": "grid",
        "states": "states",
        "k": "k",
        "lpal": "LPAL ipm s",
        "lpal_nox": "LPAL ipm, no crossover s",
        "lpal_accuracy": "LPAL (1-g)||mu-mu_E||",
        "lpal_mu_check": "LPAL mu vs engine",
        "lpal_cg": "LPAL column generation s",
        "lpal_cg_gap": "its (1-g) certified gap",
        "proj_coarse": "projection to 1e-2 s",
        "proj": f"projection to {args.eps:g} s",
        "proj_accuracy": "projection (1-g)||mu-mu_E||",
        "faster_coarse": "faster (1e-2)",
        "faster": f"faster ({args.eps:g})",
    }
    print("| " + " | ".join(columns.values()) + " |")
    print("|" + "---|" * len(columns))
    rows = []
    for size in args.sizes:
        row = run_size(size, args.gamma, args.seed, args.eps, args.time_limit, args.max_iterations)
        rows.append(row)
        print("| " + " | ".join(row.get(key, "-") for key in columns) + " |", flush=True)
    for key, accuracy in (("faster_coarse", COARSE), ("faster", args.eps)):
        size = crossover_size(rows, key)
        print(
            f"(1 - gamma) t <= {accuracy:g}: "
            + (
                "LPAL is faster at the largest size measured"
                if size is None
                else f"projection (exact inner loop) is faster from {size} on"
            )
        )


if __name__ == "__main__":
    main()
