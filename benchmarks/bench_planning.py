"""Planning and exact feature-expectation benchmark on the paper's gridworld, with pymdptoolbox.

Run with ``make bench`` (which creates ``.venv-bench`` with this package and pymdptoolbox), or
directly: ``python benchmarks/bench_planning.py [--sizes 32 64 ...] [--peer-sizes 32 64 128]``.

Every measurement runs in a fresh subprocess so that its peak RSS is its own. For each grid side:

* build: ``ap.gridworld(size, size // 8)`` (64 macrocell features, as in the paper);
* plan: modified policy iteration (20 sweeps per policy) from scratch, to the library's default
  tolerance (greedy policy within ``1e-6 * max|R| / (1 - gamma)`` of optimal in every state);
* exact mu: the occupancy solve for the planned policy (l1 error <= 1e-10);
* warm re-plan: the same planner after a small change of w (1% noise), warm-started from the
  previous policy;
* peer: pymdptoolbox's ``ValueIteration`` (its default epsilon 0.01) on the same MDP given as
  sparse per-action matrices, construction (its input checks) included, under a time limit.
"""

from __future__ import annotations

import argparse
import json
import resource
import subprocess
import sys
import time
from pathlib import Path

import numpy as np


def _peak_rss_mib() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def measure_ours(size: int) -> dict[str, float]:
    """Build, plan, evaluate and re-plan one ``size x size`` gridworld: seconds and memory."""
    import apprenticeship as ap

    start = time.perf_counter()
    mdp = ap.gridworld(size, size // 8)
    build = time.perf_counter() - start
    weights = ap.sample_sparse_weights(mdp.n_features, np.random.default_rng(0))
    start = time.perf_counter()
    plan = ap.policy_iteration(mdp, weights, evaluation_sweeps=20)
    planning = time.perf_counter() - start
    start = time.perf_counter()
    mu = ap.feature_expectations(mdp, plan.policy)
    exact_mu = time.perf_counter() - start
    changed = weights + 0.01 * np.random.default_rng(1).random(mdp.n_features) * weights.max()
    changed /= changed.sum()
    start = time.perf_counter()
    warm = ap.policy_iteration(mdp, changed, evaluation_sweeps=20, initial_policy=plan.policy)
    warm_replan = time.perf_counter() - start
    assert plan.converged and warm.converged
    assert abs(mu.sum() * (1 - mdp.gamma) - 1.0) < 1e-8
    return {
        "states": mdp.n_states,
        "build_s": build,
        "plan_s": planning,
        "plan_iterations": plan.iterations,
        "exact_mu_s": exact_mu,
        "warm_replan_s": warm_replan,
        "warm_iterations": warm.iterations,
        "model_mib": mdp.nbytes / 2**20,
        "peak_rss_mib": _peak_rss_mib(),
    }


def measure_peer(size: int) -> dict[str, float]:
    """The peer's (pymdptoolbox's) value iteration on the same gridworld: seconds, peak memory."""
    import mdptoolbox.mdp

    import apprenticeship as ap

    mdp = ap.gridworld(size, size // 8)
    weights = ap.sample_sparse_weights(mdp.n_features, np.random.default_rng(0))
    rewards = np.asarray(mdp.features @ weights)
    matrices = [mdp.transition_matrix(action) for action in range(mdp.n_actions)]
    start = time.perf_counter()
    solver = mdptoolbox.mdp.ValueIteration(matrices, rewards, mdp.gamma)
    checks = time.perf_counter() - start
    solver.run()
    total = time.perf_counter() - start
    return {"peer_checks_s": checks, "peer_total_s": total, "peer_peak_rss_mib": _peak_rss_mib()}


def _run_worker(kind: str, size: int, timeout: float) -> dict[str, float] | None:
    command = [sys.executable, __file__, "--worker", kind, str(size)]
    try:
        done = subprocess.run(command, capture_output=True, text=True, timeout=timeout, check=False)
    except subprocess.TimeoutExpired:
        return {"timeout_s": timeout}
    if done.returncode != 0:
        tail = done.stderr.strip().splitlines()[-1:] or ["(no output)"]
        print(f"  {kind} {size}: failed: {tail[0]}", file=sys.stderr)
        return None
    result: dict[str, float] = json.loads(done.stdout.strip().splitlines()[-1])
    return result


def main() -> None:
    """Measure each size in a worker process (ours, then the peer's) and write the JSON."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", type=int, nargs="+", default=[32, 64, 128, 256, 512, 1024])
    parser.add_argument("--peer-sizes", type=int, nargs="*", default=[32, 64, 128])
    parser.add_argument("--peer-timeout", type=float, default=900.0)
    parser.add_argument("--output", type=Path, default=Path("benchmarks/results/planning.json"))
    parser.add_argument("--worker", nargs=2, metavar=("KIND", "SIZE"), help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.worker:
        kind, size = args.worker[0], int(args.worker[1])
        print(json.dumps(measure_ours(size) if kind == "ours" else measure_peer(size)))
        return
    try:
        import mdptoolbox  # noqa: F401

        peer_available = True
    except ImportError:
        peer_available = False
        print("pymdptoolbox is not installed: peer columns left empty (use `make bench`)")
    rows = []
    for size in args.sizes:
        print(f"measuring {size} x {size} ...", file=sys.stderr, flush=True)
        row: dict[str, float | str] = {"size": size}
        row.update(_run_worker("ours", size, timeout=1800) or {})
        if peer_available and size in args.peer_sizes:
            row.update(_run_worker("peer", size, timeout=args.peer_timeout) or {})
        rows.append(row)
    args.output.parent.mkdir(parents=True, exist_ok=True)
    args.output.write_text(json.dumps(rows, indent=2))
    print(_table(rows))


def _table(rows: list[dict[str, float | str]]) -> str:
    header = (
        "| grid | states | build s | plan s (iters) | exact mu s | plan + mu s | warm re-plan s "
        "(iters) | peak RSS MiB | pymdptoolbox VI s (checks s) | peer peak RSS MiB | speed-up |"
    )
    lines = [header, "|" + "---|" * (header.count("|") - 1)]
    for row in rows:
        ours = float(row["plan_s"]) + float(row["exact_mu_s"])
        if "peer_total_s" in row:
            peer = f"{row['peer_total_s']:.2f} ({row['peer_checks_s']:.2f})"
            peer_rss = f"{row['peer_peak_rss_mib']:.0f}"
            ratio = f"{float(row['peer_total_s']) / ours:.0f}x"
        elif "timeout_s" in row:
            limit = float(row["timeout_s"])
            peer, peer_rss, ratio = f"> {limit:.0f} (timed out)", "", f"> {limit / ours:.0f}x"
        else:
            peer = peer_rss = ratio = ""
        lines.append(
            f"| {row['size']} x {row['size']} | {int(row['states']):,} | {row['build_s']:.2f} | "
            f"{row['plan_s']:.2f} ({row['plan_iterations']}) | {row['exact_mu_s']:.2f} | "
            f"{ours:.2f} | {row['warm_replan_s']:.2f} ({row['warm_iterations']}) | "
            f"{row['peak_rss_mib']:.0f} | {peer} | {peer_rss} | {ratio} |"
        )
    return "\n".join(lines)


if __name__ == "__main__":
    main()
