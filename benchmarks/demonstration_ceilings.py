"""What the demonstrations alone allow: the ceilings of feature matching from ``N`` episodes.

``python benchmarks/demonstration_ceilings.py [--part vector styles] [--out DIR]``

Projection matches ``mu_E`` as estimated from the demonstrations, not the expert's true
feature expectations; with few episodes the estimate is off, and so is a policy that matches
it perfectly. Two measurements of how much that costs, independent of any learner:

* ``vector`` (``apprenticeship/HighwayVector-v0``, both tasks of ``bench_deep.py``): projection
  with EXACT best responses (:class:`~apprenticeship.inner_loops.tabular.TabularInnerLoop` on
  the tabular model the environment samples, random ``pi_0``) towards ``mu_E`` from the
  benchmark's own demonstrations (5 and 20 episodes, seeds 0-2), the mixture's return computed
  exactly and normalised as the benchmark does (the exact expert and uniform actions), after 2,
  5, 10 and 30 responses, with projection's margin ``t`` there (the margin an inner loop with
  exact answers and exact ``mu`` reaches after that many responses: no warm start can do
  better at the same number of responses); with ``||mu_E - mu_true||``, the estimate's
  distance from the expert's exact ``mu``.
* ``styles`` (highway-env's ``highway-fast-v0``, the ``highway`` extra): each scripted style
  expert drives 100 episodes (reset seeds 0-99, the demonstrations' seeds); the style's return
  ``w_style . mu_E`` of the first 5, 20 and 100 of them, normalised on the common evaluation
  episodes of ``bench_highway_env.py`` (16 episodes, seed 0) as its table is, and the standard
  deviation of one episode's normalised return (so the standard error of ``N`` episodes is
  that over ``sqrt N``).

Results: ``--out``/``ceilings_vector.json`` and ``ceilings_styles.json``, printed as they come.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

import apprenticeship as ap

sys.path.insert(0, str(Path(__file__).resolve().parent))
import bench_deep
from diagnose_highway_responses import exact_return_and_mu, optimal_actions, uniform_return


def policy_return(
    mdp: ap.TabularMDP, policy: ap.TabularPolicy, weights: Any, horizon: int
) -> float:
    """A tabular policy's exact expected episode return.

    A deterministic one's (:func:`~diagnose_highway_responses.exact_return_and_mu`) or, for the
    stochastic ``pi_0``, uniform actions' (:func:`~diagnose_highway_responses.uniform_return`).
    """
    actions = policy.deterministic_actions
    if actions is None:
        assert np.allclose(policy.probabilities, 1.0 / mdp.n_actions), "pi_0 is uniform"
        return uniform_return(mdp, weights, horizon)
    return exact_return_and_mu(mdp, actions, weights, horizon)[0]


def vector_ceiling(
    task: bench_deep.Task, count: int, seed: int, responses: Sequence[int] = (2, 5, 10, 30)
) -> dict[str, float]:
    """Projection's exact-response mixture on ``task`` towards ``mu_E`` from demonstrations.

    There are ``count`` demonstrations, of seed ``seed``. Returns the mixture's normalised
    return and projection's margin ``t`` after each number of ``responses``, and
    ``||mu_E - mu_true||``.
    """
    from apprenticeship.experiments.reproductions.highway import STYLES
    from apprenticeship.worlds import highway

    true_weights = np.asarray(STYLES["nice"])
    mdp = highway.highway_mdp(gamma=task.gamma)
    expert_return, mu_true = exact_return_and_mu(
        mdp, optimal_actions(mdp, true_weights), true_weights, task.horizon
    )
    random_return = uniform_return(mdp, true_weights, task.horizon)
    demos = bench_deep.demonstrations(task, count, seed)
    mu_expert = ap.empirical_feature_expectations(demos, task.features, task.gamma)
    result = ap.apprenticeship_learning(
        mu_expert,
        ap.TabularInnerLoop(mdp),
        algorithm="projection",
        eps=0.0,
        max_iterations=max(responses),
        seed=seed,
    )
    returns = np.array(
        [policy_return(mdp, policy, true_weights, task.horizon) for policy in result.policies]
    )
    row: dict[str, float] = {}
    for k in responses:
        hull = ap.nearest_point_in_hull(mu_expert, result.feature_expectations[: k + 1])
        mixture = float(hull.weights @ returns[: k + 1])
        row[f"after {k}"] = bench_deep.normalised_return(mixture, expert_return, random_return)
        row[f"margin after {k}"] = float(result.margins[k])
    row["mu_E error"] = float(np.linalg.norm(mu_expert - mu_true))
    return row


def style_ceiling(
    style: str, episodes: int = 100, counts: Sequence[int] = (5, 20, 100)
) -> dict[str, float]:
    """The normalised style return of ``mu_E`` from the first ``counts`` of ``episodes``.

    Also one episode's standard deviation (see the module docstring).
    """
    from apprenticeship.envs.highway_fast import (
        HIGHWAY_FAST_EXPERTS,
        STYLE_WEIGHTS,
        HighwayFastFeatures,
        batch_expert,
        make_highway_fast_env,
    )
    from apprenticeship.envs.policies import RandomPolicy
    from apprenticeship.envs.rollouts import record_demonstrations
    from apprenticeship.experiments.reproductions.driving_styles import GAMMA, style_mu

    weights = np.asarray(STYLE_WEIGHTS[style])
    features = HighwayFastFeatures()
    env = make_highway_fast_env()
    demos = record_demonstrations(env, HIGHWAY_FAST_EXPERTS[style], episodes, seed=0)
    expert = float(weights @ style_mu(batch_expert(HIGHWAY_FAST_EXPERTS[style]), 16, 0))
    random = float(weights @ style_mu(RandomPolicy(env.action_space, 0), 16, 0))
    env.close()

    def normalised(indices: Sequence[int]) -> float:
        chosen = ap.Demonstrations.from_trajectories([demos[i] for i in indices])
        mu = ap.empirical_feature_expectations(chosen, features, GAMMA)
        return bench_deep.normalised_return(float(weights @ mu), expert, random)

    row = {f"mu_E({count})": normalised(range(count)) for count in counts}
    row["one episode's sd"] = float(np.std([normalised([i]) for i in range(episodes)], ddof=1))
    return row


def main(argv: Sequence[str] | None = None) -> None:
    """Parse the command line, run the chosen parts and write their results into ``--out``."""
    parser = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    parser.add_argument(
        "--part", nargs="+", default=["vector", "styles"], choices=["vector", "styles"]
    )
    parser.add_argument("--out", type=Path, default=Path("benchmarks/results/deep/diagnostics"))
    args = parser.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    if "vector" in args.part:
        tasks = bench_deep.make_tasks()
        rows: dict[str, Any] = {}
        for name in ("highway", "highway-long"):
            for count in (5, 20):
                for seed in (0, 1, 2):
                    key = f"{name} | {count} demos | seed {seed}"
                    rows[key] = vector_ceiling(tasks[name], count, seed)
                    print(key, {k: round(v, 3) for k, v in rows[key].items()}, flush=True)
        (args.out / "ceilings_vector.json").write_text(json.dumps(rows, indent=1) + "\n")
    if "styles" in args.part:
        styles: dict[str, Any] = {}
        for style in ("nice", "tailgating", "right-lane"):
            styles[style] = style_ceiling(style)
            print(style, {k: round(v, 3) for k, v in styles[style].items()}, flush=True)
        (args.out / "ceilings_styles.json").write_text(json.dumps(styles, indent=1) + "\n")


if __name__ == "__main__":
    main()
