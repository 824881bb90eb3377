"""Before/after timings: the same measurement on two checkouts, alternated, medians, peak RSS.

``python benchmarks/bench_compare.py --baseline /path/to/landed/src CASE [CASE ...]
[--repeats 3] [--size N]`` runs each case in a fresh subprocess per checkout (the baseline's
``src`` first on ``PYTHONPATH``, then this checkout's), alternating ``baseline, new, baseline,
new, ...``, and prints one Markdown row per case: median seconds of each, their ratio, and the
peak RSS of each child (``resource.getrusage(RUSAGE_CHILDREN)``, read after each child exits, is
the largest so far, so each child's own peak is measured by running it alone in a fresh
intermediate process). To get a baseline checkout::

    git worktree add /tmp/landed 388c9a1   # then --baseline /tmp/landed/src

Cases (``--size`` is the grid side):

* ``plan_mu``: ``ap.gridworld(size, size // 8)``, modified policy iteration (20 sweeps) from
  scratch, then the exact ``mu`` of its policy (what ``bench_planning.py`` times as plan + mu);
* ``plan_mu_no_extra``: the same as if ``pypardiso`` were not installed;
* ``plan_mu_subnormals``: the same with ``FLUSH_SUBNORMALS = False`` in the new checkout (the
  factorisations on the subnormal numbers; a no-op in checkouts without the switch);
* ``backup``: 200 value-iteration backups (``max_iterations=200``) and, for reference, 200 bare
  ``P @ V``, reshape and row-max passes (column-wise maxima, the fastest numpy form); the
  second line reports the ratio of the two in each checkout;
* ``projection``: 30 projection iterations (eps = 0) with the warm tabular inner loop, as
  ``bench_learning.py`` runs them;
* ``projection_mmd``: the same with ``COLAMD_MAX_STATES = 0`` in the new checkout (the
  fill-reducing ordering at every size; a no-op in the landed one);
* ``maxent``: maximum-causal-entropy IRL from 100 expert trajectories (``--iterations``,
  ``--l2``: the penalty, default 0, where the optimal expert makes the fit diverge);
* ``maxent_full``: the same fit run to ``maxent_irl``'s own stopping rule (up to 500
  iterations), with its evaluations, outcome, final gradient norm and objective;
* ``lpal``: LPAL (``ap.lpal``) against the exact ``mu_E`` of a sparse random reward.
* ``lpal_column_generation``: the same with ``method="column_generation"`` in the new checkout
  (the landed one runs its full LP);
* ``lpal_clarabel``: the same with ``CLARABEL_MIN_PAIRS = 0`` in the new checkout (``"auto"``
  takes Clarabel, the ``lp`` extra, at every size; a no-op in the landed one).

The machine may be shared: compare only numbers from one run, and read the medians.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import statistics
import subprocess
import sys
import textwrap
from pathlib import Path

HERE = Path(__file__).resolve().parent
NEW_SRC = HERE.parent / "src"

CASES: dict[str, str] = {
    "plan_mu": """
        mdp = ap.gridworld(SIZE, max(SIZE // 8, 1))
        weights = ap.sample_sparse_weights(mdp.n_features, np.random.default_rng(0))
        start = time.perf_counter()
        plan = ap.policy_iteration(mdp, weights, evaluation_sweeps=20)
        mu = ap.feature_expectations(mdp, plan.policy)
        seconds = time.perf_counter() - start
        extra = {"mu0": float(mu[0]), "iterations": plan.iterations}
    """,
    "backup": """
        mdp = ap.gridworld(SIZE, max(SIZE // 8, 1))
        weights = ap.sample_sparse_weights(mdp.n_features, np.random.default_rng(0))
        ap.value_iteration(mdp, weights, max_iterations=5)
        start = time.perf_counter()
        ap.value_iteration(mdp, weights, max_iterations=200)
        seconds = time.perf_counter() - start
        values = np.zeros(mdp.n_states)
        start = time.perf_counter()
        for _ in range(200):  # the fastest row max: column-wise maxima (numpy's axis=1 is slow)
            q = (mdp.transitions @ values).reshape(mdp.n_states, mdp.n_actions)
            values = q[:, 0].copy()
            for action in range(1, mdp.n_actions):
                np.maximum(values, q[:, action], out=values)
        bare = time.perf_counter() - start
        extra = {"per_backup_ms": 1e3 * seconds / 200, "bare_ms": 1e3 * bare / 200,
                 "ratio_to_bare": seconds / bare}
    """,
    "projection": """
        mdp = ap.gridworld(SIZE, max(SIZE // 8, 1))
        weights = ap.sample_sparse_weights(mdp.n_features, np.random.default_rng(0))
        expert = ap.policy_iteration(mdp, weights, evaluation_sweeps=20).policy
        mu_expert = ap.feature_expectations(mdp, expert)
        start = time.perf_counter()
        result = ap.apprenticeship_learning(mu_expert, ap.TabularInnerLoop(mdp),
                                            algorithm="projection", eps=0.0, max_iterations=30)
        seconds = time.perf_counter() - start
        extra = {"margin": float(result.margins[-1])}
    """,
    "maxent": """
        mdp = ap.gridworld(SIZE, max(SIZE // 8, 1))
        weights = ap.sample_sparse_weights(mdp.n_features, np.random.default_rng(0))
        expert = ap.policy_iteration(mdp, weights, evaluation_sweeps=20).policy
        demos = ap.rollout(mdp, expert, 100, 200, np.random.default_rng(1))
        start = time.perf_counter()
        result = ap.maxent_irl(mdp, demos, max_iterations=ITERATIONS, l2=L2)
        seconds = time.perf_counter() - start
        extra = {"evaluations": int(getattr(result, "evaluations", -1))}
    """,
    "lpal": """
        mdp = ap.gridworld(SIZE, max(SIZE // 8, 1))
        weights = ap.sample_sparse_weights(mdp.n_features, np.random.default_rng(0))
        expert = ap.policy_iteration(mdp, weights, evaluation_sweeps=20).policy
        mu_expert = ap.feature_expectations(mdp, expert)
        start = time.perf_counter()
        result = ap.lpal(mdp, mu_expert)
        seconds = time.perf_counter() - start
        mu = ap.feature_expectations(mdp, result.policy)
        extra = {"margin": float(result.margin), "min_gap": float((mu - mu_expert).min()),
                 "method": result.method, "flow_residual": float(result.flow_residual)}
    """,
}


def _variant(case: str, setting: str) -> str:
    """``case`` run after one line of ``setting`` (indented like the cases, for dedent)."""
    return f"\n        from apprenticeship import _linear\n        {setting}\n" + CASES[case]


# plan + mu as without the fast extra, and projection with MMD_AT_PLUS_A at every size (both
# settings are no-ops on the landed code).
CASES["maxent_full"] = (
    CASES["maxent"]
    .replace("max_iterations=ITERATIONS", "max_iterations=500")
    .replace(
        'extra = {"evaluations": int(getattr(result, "evaluations", -1))}',
        'extra = {"evaluations": result.evaluations, "converged": result.converged,\n'
        '                 "diverged": bool(getattr(result, "diverged", False)),\n'
        '                 "gradient_norm": float(result.gradient_norm_history[-1]),\n'
        '                 "objective": float(result.objective_history[-1]),\n'
        '                 "max_abs_weight": float(np.abs(result.weights).max()),\n'
        '                 "weights_head": [float(w) for w in result.weights[:3]]}',
    )
)
CASES["plan_mu_no_extra"] = _variant("plan_mu", "_linear.pardiso_available = lambda: False")
CASES["projection_mmd"] = _variant("projection", "_linear.COLAMD_MAX_STATES = 0")
CASES["plan_mu_subnormals"] = _variant(
    "plan_mu",
    "import importlib.util; _fp = importlib.util.find_spec('apprenticeship._floating_point') and "
    "importlib.import_module('apprenticeship._floating_point'); "
    "_fp and setattr(_fp, 'FLUSH_SUBNORMALS', False)",
)
# LPAL's "auto" on Clarabel at every size (the lp extra; a no-op on the landed code, which runs
# highs-ipm): at 64 x 64 and above plain ``lpal`` already does.
# LPAL by column generation in the new checkout (certified gap 1e-4 / (1 - gamma)); the landed
# checkout, which has no such method, runs its default full LP (highs-ipm).
CASES["lpal_column_generation"] = _variant(
    "lpal",
    "from apprenticeship.algorithms import linear_program; lpal_method = 'column_generation' "
    "if hasattr(linear_program, 'FULL_LP_MAX_PAIRS') else 'highs-ipm'",
).replace("ap.lpal(mdp, mu_expert)", "ap.lpal(mdp, mu_expert, method=lpal_method)")
CASES["lpal_clarabel"] = _variant(
    "lpal",
    "from apprenticeship.algorithms import linear_program; linear_program.CLARABEL_MIN_PAIRS = 0",
)

PRELUDE = """
import json, resource, sys, time
import numpy as np
import apprenticeship as ap
SIZE = {size}
ITERATIONS = {iterations}
L2 = {l2}
"""

REPORT = """
print(json.dumps({"seconds": seconds, **extra}))
"""


def run_child(src: Path, case: str, size: int, iterations: int, l2: float) -> dict[str, float]:
    """Run one case under ``src`` in a fresh interpreter; its result and its peak RSS."""
    body = PRELUDE.format(size=size, iterations=iterations, l2=repr(l2))
    body += textwrap.dedent(CASES[case])
    wrapper = (
        "import resource, subprocess, sys, json\n"
        "done = subprocess.run([sys.executable, '-c', sys.argv[1]], capture_output=True, "
        "text=True)\n"
        "sys.stderr.write(done.stderr)\n"
        "peak = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024\n"
        "result = json.loads(done.stdout.strip().splitlines()[-1])\n"
        "result['peak_mib'] = peak\n"
        "print(json.dumps(result))\n"
    )
    env = {**os.environ, "PYTHONPATH": str(src)}
    done = subprocess.run(
        [sys.executable, "-c", wrapper, body + REPORT],
        capture_output=True,
        text=True,
        env=env,
        check=False,
    )
    if done.returncode != 0 or not done.stdout.strip():
        raise SystemExit(f"{case} under {src} failed:\n{done.stderr}")
    result: dict[str, float] = json.loads(done.stdout.strip().splitlines()[-1])
    return result


def main() -> None:
    """Time each case on the landed checkout and on this one, and print the table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("cases", nargs="+", choices=sorted(CASES))
    parser.add_argument("--baseline", type=Path, required=True, help="the landed checkout's src")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--size", type=int, default=128)
    parser.add_argument("--iterations", type=int, default=100)
    parser.add_argument("--l2", type=float, default=0.0, help="maxent cases: the l2 penalty")
    parser.add_argument("--json", type=Path, help="also write every run here")
    args = parser.parse_args()
    print(f"{os.cpu_count()} cores, load average {os.getloadavg()[0]:.1f} at the start")
    print("| case | size | landed s | new s | new / landed | landed peak MiB | new peak MiB |")
    print("|---|---|---|---|---|---|---|")
    everything = []
    for case in args.cases:
        runs: dict[str, list[dict[str, float]]] = {"landed": [], "new": []}
        for _ in range(args.repeats):
            for label, src in (("landed", args.baseline), ("new", NEW_SRC)):
                runs[label].append(run_child(src, case, args.size, args.iterations, args.l2))
        median = {
            label: statistics.median(run["seconds"] for run in results)
            for label, results in runs.items()
        }
        peak = {label: max(run["peak_mib"] for run in results) for label, results in runs.items()}
        print(
            f"| {case} | {args.size} | {median['landed']:.2f} | {median['new']:.2f} | "
            f"{median['new'] / median['landed']:.2f} | {peak['landed']:.0f} | {peak['new']:.0f} |",
            flush=True,
        )
        everything.append({"case": case, "size": args.size, "runs": runs})
        for label, results in runs.items():
            others = {k: v for k, v in results[-1].items() if k not in ("seconds", "peak_mib")}
            if others:
                print(f"  {label}: {others}", flush=True)
    if args.json is not None:
        args.json.write_text(json.dumps(everything, indent=1))
    _ = resource  # RUSAGE_CHILDREN is read in the wrapper


if __name__ == "__main__":
    main()
