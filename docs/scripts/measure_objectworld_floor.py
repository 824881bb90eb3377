"""Measure why the objectworld gallery example's EVD does not fall with more demonstrations.

Projection (as ``apprenticeship compare`` runs it: at most 15 iterations, to
``(1 - gamma) t <= 0.001``) on the 16 x 16 objectworld of seeds ``0 .. N-1``, from the empirical
``mu_E`` of ``m`` demonstrations (the same draws as ``compare``) and from the exact ``mu_E``; for
each, the EVD of the mixture under the true reward and the ``(1 - gamma)``-scaled distance of
the mixture's ``mu`` from the exact ``mu_E``.

Usage (writes docs/measurements/objectworld_floor.json):
    python docs/scripts/measure_objectworld_floor.py --seeds 10
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

import apprenticeship as ap
from apprenticeship.experiments.compare import TaskSpec, build_task, task_demonstrations
from apprenticeship.experiments.compare.settings import SCALED_EPS

OUT = Path(__file__).resolve().parents[1] / "measurements" / "objectworld_floor.json"
COUNTS = (4, 16, 64, 256, 1024)


def _mean_se(values: list[float]) -> dict[str, float]:
    return {
        "mean": float(np.mean(values)),
        "se": float(np.std(values, ddof=1) / np.sqrt(len(values))),
    }


def main() -> None:
    """Parse the command line, run the measurement and print its table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=10)
    parser.add_argument("--size", type=int, default=16)
    args = parser.parse_args()
    start = time.perf_counter()
    evd: dict[str, list[float]] = {}
    distance: dict[str, list[float]] = {}
    for seed in range(args.seeds):
        spec = TaskSpec("objectworld", seed=seed, size=args.size)
        task = build_task(spec)
        mdp, reward = task.mdp, ap.StateRewards(task.true_reward)
        exact = ap.feature_expectations(mdp, task.expert)
        for m in (*COUNTS, "exact"):
            if m == "exact":
                mu_expert = exact
            else:
                demos = task_demonstrations(spec, int(m))
                mu_expert = ap.empirical_feature_expectations(demos, mdp.features, mdp.gamma)
            run = ap.projection(
                mu_expert,
                ap.TabularInnerLoop(mdp),
                eps=SCALED_EPS / (1.0 - mdp.gamma),
                max_iterations=15,
            )
            mixture_mu = run.mixture_weights @ np.asarray(run.feature_expectations)
            value = ap.expected_return(mdp, run.mixture_policy(), reward)
            evd.setdefault(str(m), []).append(float(task.expert_value - value))
            distance.setdefault(str(m), []).append(
                float((1.0 - mdp.gamma) * np.linalg.norm(mixture_mu - exact))
            )
        print(f"seed {seed}: EVD", {k: round(v[-1], 3) for k, v in evd.items()}, flush=True)
    summary = {
        "seeds": args.seeds,
        "size": args.size,
        "evd": {k: _mean_se(v) for k, v in evd.items()},
        "evd_per_seed": evd,
        "scaled_distance_to_exact_mu_expert": {k: _mean_se(v) for k, v in distance.items()},
        "seconds": time.perf_counter() - start,
    }
    OUT.write_text(json.dumps(summary, indent=1) + "\n")
    print(json.dumps({k: summary[k] for k in ("evd", "scaled_distance_to_exact_mu_expert")}))


if __name__ == "__main__":
    main()
