"""Measure the reproduction page's two open questions (docs/reproducing.md).

Fig. 3: for projection against the exact expert ``mu_E`` on the paper's 128 x 128 gridworld,
the ``(1 - gamma)``-scaled distance of projection's own ``mu_bar_i`` and the distance from
``mu_E`` to the convex hull of ``mu_0 .. mu_i`` (the mixture's, Wolfe's min-norm point), per
iteration, averaged over instances; max-margin's curve (which is that hull distance of its own
iterates) beside them.

Fig. 4: the all-64-features IRL row at small ``m`` with demonstrations of several lengths
(the paper does not give its length; ours is the 0.01-horizon, 917 steps).

Usage (writes JSON to docs/measurements/):
    python docs/scripts/measure_reproduction.py fig3 --instances 40
    python docs/scripts/measure_reproduction.py fig4 --instances 20
    python docs/scripts/measure_reproduction.py fig4 --instances 20 --lengths 60 75 --tag _short
    python docs/scripts/measure_reproduction.py plot     # docs/figures/fig3_hull.png
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

import apprenticeship as ap
from apprenticeship.experiments.reproductions.gridworld import PLANNING_TOLERANCE

OUT = Path(__file__).resolve().parents[1] / "measurements"


def _instance(mdp: ap.TabularMDP, seed: int) -> tuple[np.ndarray, ap.TabularPolicy, float]:
    weights = ap.sample_sparse_weights(mdp.n_features, np.random.default_rng(seed))
    expert = ap.policy_iteration(mdp, weights, evaluation_sweeps=20).policy
    return weights, expert, ap.expected_return(mdp, expert, weights)


def fig3(instances: int, iterations: int) -> dict[str, object]:
    """Fig. 3's curves: per distance, the mean and standard error over ``instances``."""
    mdp = ap.gridworld(128, 16)
    scale = 1.0 - mdp.gamma
    curves: dict[str, list[list[float]]] = {"mu_bar": [], "hull": [], "max_margin": []}
    for seed in range(instances):
        _, expert, _ = _instance(mdp, seed)
        mu_e = ap.feature_expectations(mdp, expert)
        run = ap.apprenticeship_learning(
            mu_e,
            ap.TabularInnerLoop(mdp, tol=PLANNING_TOLERANCE),
            algorithm="projection",
            eps=0.0,
            max_iterations=iterations,
        )
        mus = run.feature_expectations
        curves["mu_bar"].append([scale * t for t in run.margins])
        curves["hull"].append(
            [scale * ap.nearest_point_in_hull(mu_e, mus[: i + 1]).distance for i in range(len(mus))]
        )
        mm = ap.apprenticeship_learning(
            mu_e,
            ap.TabularInnerLoop(mdp, tol=PLANNING_TOLERANCE),
            algorithm="max_margin",
            eps=0.0,
            max_iterations=iterations,
        )
        curves["max_margin"].append([scale * t for t in mm.margins])
        print(
            f"fig3 instance {seed}: mu_bar {curves['mu_bar'][-1][-1]:.4f} "
            f"hull {curves['hull'][-1][-1]:.4f} max-margin {curves['max_margin'][-1][-1]:.4f}",
            flush=True,
        )
    summary = {}
    for name, rows in curves.items():
        length = min(len(r) for r in rows)
        array = np.array([r[:length] for r in rows])
        summary[name] = {
            "mean": array.mean(axis=0).tolist(),
            "se": (array.std(axis=0, ddof=1) / np.sqrt(len(rows))).tolist(),
        }
    return {"instances": instances, "iterations": iterations, "curves": summary}


def fig4(instances: int, lengths: list[int], ms: list[int], iterations: int) -> dict[str, object]:
    """Fig. 4's performance / expert for each demonstration length and ``m``, over ``instances``."""
    mdp = ap.gridworld(128, 16)
    table: dict[str, dict[str, list[float]]] = {}
    for seed in range(instances):
        weights, expert, expert_value = _instance(mdp, seed)
        for length in lengths:
            for m in ms:
                demos = ap.rollout(mdp, expert, m, length, np.random.default_rng([seed, m]))
                mu_e = ap.empirical_feature_expectations(demos, mdp.features, mdp.gamma)
                run = ap.apprenticeship_learning(
                    mu_e,
                    ap.TabularInnerLoop(mdp, tol=PLANNING_TOLERANCE),
                    algorithm="projection",
                    eps=0.001 / (1.0 - mdp.gamma),
                    max_iterations=iterations,
                )
                values = run.values(weights)
                cell = table.setdefault(str(length), {}).setdefault(str(m), [])
                cell.append(float(values.max()) / expert_value)
        print(f"fig4 instance {seed} done", flush=True)
    summary = {
        length: {
            m: {"mean": float(np.mean(v)), "se": float(np.std(v, ddof=1) / np.sqrt(len(v)))}
            for m, v in by_m.items()
        }
        for length, by_m in table.items()
    }
    return {"instances": instances, "iterations": iterations, "table": summary}


def plot_fig3() -> Path:
    """Draw docs/figures/fig3_hull.png from fig3.json.

    Both projection curves, max-margin's and the paper's points.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from apprenticeship.experiments.reproductions.gridworld import PAPER_FIG3

    data = json.loads((OUT / "fig3.json").read_text())
    figure, axis = plt.subplots(figsize=(7, 4.5), layout="constrained")
    labels = {
        "mu_bar": "projection: ||mu_E - mu_bar_i|| (its own iterate)",
        "hull": "projection: distance to the hull of mu_0..mu_i (the mixture)",
        "max_margin": "max-margin (the hull of its own iterates)",
    }
    for name, label in labels.items():
        curve = data["curves"][name]
        mean, se = np.array(curve["mean"]), np.array(curve["se"])
        axis.errorbar(range(len(mean)), mean, yerr=se, capsize=2, label=label)
    for name, marker in (("projection", "o"), ("max_margin", "s")):
        points = PAPER_FIG3[name]
        axis.plot(list(points), list(points.values()), marker, color="black", fillstyle="none",
                  label=f"paper, {name.replace('_', '-')}")  # fmt: skip
    axis.set_yscale("log")
    axis.set_xlabel("iteration")
    axis.set_ylabel("(1 - gamma) distance to mu_E")
    axis.set_title(f"128 x 128 gridworld, exact mu_E, {data['instances']} instances (mean +- s.e.)")
    axis.legend(fontsize=8)
    path = Path(__file__).resolve().parents[1] / "figures" / "fig3_hull.png"
    figure.savefig(path, dpi=90)
    return path


def main() -> None:
    """Parse the command line and answer one question, writing its JSON (or print the plot)."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("question", choices=("fig3", "fig4", "plot"))
    parser.add_argument("--instances", type=int, default=20)
    parser.add_argument("--iterations", type=int, default=None)
    parser.add_argument("--lengths", type=int, nargs="+", default=[50, 100, 200, 300, 500, 917])
    parser.add_argument("-m", type=int, nargs="+", default=[1, 2])
    parser.add_argument("--tag", default="", help="suffix of the output file's name")
    args = parser.parse_args()
    if args.question == "plot":
        print(plot_fig3())
        return
    start = time.perf_counter()
    if args.question == "fig3":
        result = fig3(args.instances, args.iterations or 30)
    else:
        result = fig4(args.instances, args.lengths, args.m, args.iterations or 15)
    result["seconds"] = time.perf_counter() - start
    OUT.mkdir(exist_ok=True)
    (OUT / f"{args.question}{args.tag}.json").write_text(json.dumps(result, indent=1))
    print(f"{args.question}: {result['seconds']:.0f} s", flush=True)


if __name__ == "__main__":
    main()
