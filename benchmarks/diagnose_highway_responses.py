"""How good is each deep best response on the highway? Exact answers from the tabular model.

``python benchmarks/diagnose_highway_responses.py [--task highway] [--learner dqn] [--seed 0]``

``apprenticeship/HighwayVector-v0`` samples :func:`apprenticeship.worlds.highway.highway_mdp`,
so a network policy (deterministic actions) is a tabular policy: its action in each of the
6,655 states is its action on that state's vector observation. This script runs projection
over the deep inner loop of ``benchmarks/bench_deep.py``'s task (its learner settings unless
``--learner``/``--kwargs`` say otherwise) and, for every response, reports

* its exact normalised return (the benchmark's undiscounted episode return, computed from the
  state distributions of the episode's steps, not sampled);
* ``|mu_MC - mu_exact|``: the Monte Carlo estimate of ``mu`` that steered the outer loop
  against the policy's exact ``mu``;
* ``w . mu_exact`` against ``w . mu*``, the exact best response's (policy iteration on the
  model for the same ``w``): how near-optimal the learner's answer to ``w`` is, and
  ``w . mu_0`` (the initial policy's), how far it moved;
* the mixture's normalised return with the hull weights of the Monte Carlo ``mu`` (the
  benchmark's) and of the exact ``mu``.

Results go to ``--out`` (a JSON file per run) and are printed as a table.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

import apprenticeship as ap
from apprenticeship.tabular.mdp import TabularMDP

sys.path.insert(0, str(Path(__file__).resolve().parent))
import bench_deep


def tabular_actions(policy: Callable[[np.ndarray], Any]) -> np.ndarray:
    """The action of a batch policy of vector observations in every highway state."""
    from apprenticeship.envs.highway import vector_observations
    from apprenticeship.worlds import highway

    observations = vector_observations(np.arange(highway.N_STATES))
    return np.asarray(policy(observations), dtype=np.int64).reshape(-1)


def exact_return_and_mu(
    mdp: TabularMDP, actions: npt.ArrayLike, weights: npt.ArrayLike, horizon: int
) -> tuple[float, np.ndarray]:
    """A deterministic policy's expected episode return and its ``mu``, exactly.

    The return is the environment's: ``sum_{t=1}^{H} E[w . phi(s_t)]`` (each step's reward is
    the new state's), and ``mu = sum_{t=0}^{H-1} gamma^t E[phi(s_t)]`` (the Monte Carlo
    estimate's convention), from the start distribution ``mdp.initial``.
    """
    transposed = mdp.transitions_for_actions(actions).T.tocsr()
    features = mdp.features.toarray()
    rewards = features @ np.asarray(weights, dtype=np.float64)
    distribution = np.asarray(mdp.initial, dtype=np.float64).copy()
    total, mu, discount = 0.0, np.zeros(features.shape[1]), 1.0
    for _ in range(horizon):
        mu += discount * (distribution @ features)
        discount *= mdp.gamma
        distribution = transposed @ distribution
        total += float(distribution @ rewards)
    return total, mu


def uniform_return(mdp: TabularMDP, weights: npt.ArrayLike, horizon: int) -> float:
    """The expected episode return of uniformly random actions (see :func:`exact_return_and_mu`)."""
    uniform = ap.TabularPolicy.uniform(mdp.n_states, mdp.n_actions)
    transposed = mdp.policy_transition_matrix(uniform).T.tocsr()
    rewards = mdp.features.toarray() @ np.asarray(weights, dtype=np.float64)
    distribution = np.asarray(mdp.initial, dtype=np.float64).copy()
    total = 0.0
    for _ in range(horizon):
        distribution = transposed @ distribution
        total += float(distribution @ rewards)
    return total


def optimal_actions(mdp: TabularMDP, weights: npt.ArrayLike) -> np.ndarray:
    """The exact best response to ``R = w . phi`` (policy iteration on the model)."""
    actions = ap.policy_iteration(mdp, np.asarray(weights, dtype=np.float64)).policy
    table = actions.deterministic_actions
    assert table is not None
    return np.asarray(table)


def diagnose(
    result: ap.ApprenticeshipResult, mu_expert: np.ndarray, task: bench_deep.Task
) -> list[dict[str, float]]:
    """One row per iteration of ``result`` (see the module docstring)."""
    from apprenticeship.experiments.reproductions.highway import STYLES
    from apprenticeship.worlds import highway

    true_weights = np.asarray(STYLES["nice"])
    mdp = highway.highway_mdp(gamma=task.gamma)
    expert_return, _ = exact_return_and_mu(
        mdp, optimal_actions(mdp, true_weights), true_weights, task.horizon
    )
    random_return = uniform_return(mdp, true_weights, task.horizon)

    def normalised(value: float) -> float:
        return bench_deep.normalised_return(value, expert_return, random_return)

    returns: list[float] = []
    exact_mus: list[np.ndarray] = []
    rows = []
    for index, (policy, record) in enumerate(zip(result.policies, result.history, strict=True)):
        value, mu = exact_return_and_mu(mdp, tabular_actions(policy), true_weights, task.horizon)
        returns.append(value)
        exact_mus.append(mu)
        row = {
            "iteration": float(index),
            "return": normalised(value),
            "mu_error": float(np.linalg.norm(record.feature_expectations - mu)),
            "margin": float(record.margin),
        }
        if record.weights is not None:
            weights = np.asarray(record.weights)
            _, best_mu = exact_return_and_mu(
                mdp, optimal_actions(mdp, weights), weights, task.horizon
            )
            row.update(
                on_w=float(weights @ mu),
                on_w_optimal=float(weights @ best_mu),
                on_w_initial=float(weights @ exact_mus[0]),
            )
        estimated = ap.nearest_point_in_hull(mu_expert, result.feature_expectations[: index + 1])
        exact = ap.nearest_point_in_hull(mu_expert, np.array(exact_mus))
        row["mixture"] = normalised(float(estimated.weights @ np.array(returns)))
        row["mixture_exact_mu"] = normalised(float(exact.weights @ np.array(returns)))
        rows.append(row)
    return rows


def main(argv: Sequence[str] | None = None) -> None:
    """Parse the command line, learn one task and grade each deep response on the tabular model."""
    parser = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    parser.add_argument("--task", default="highway", choices=["highway", "highway-long"])
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--demonstrations", type=int, default=5)
    parser.add_argument("--timesteps", type=int, help="steps per iteration (the task's own)")
    parser.add_argument("--iterations", type=int, help="outer iterations (the task's own)")
    parser.add_argument("--learner", choices=["ppo", "dqn"], help="the task's own by default")
    parser.add_argument("--n-envs", type=int)
    parser.add_argument("--kwargs", default=None, help="learner_kwargs as JSON")
    parser.add_argument("--options", default="{}", help="extra inner-loop options as JSON")
    parser.add_argument("--bc-epochs", type=int, default=0, help="actor pretraining (PPO)")
    parser.add_argument("--evaluation-episodes", type=int, default=10)
    parser.add_argument("--out", type=Path, default=Path("benchmarks/results/deep/diagnostics"))
    parser.add_argument("--label", default=None, help="the output file's name (no suffix)")
    args = parser.parse_args(argv)

    import torch

    from apprenticeship.inner_loops.sb3 import StableBaselinesInnerLoop, StableBaselinesSettings

    torch.set_num_threads(1)
    task = bench_deep.make_tasks()[args.task]
    learner = args.learner or task.learner
    own = learner == task.learner
    learner_kwargs = (
        json.loads(args.kwargs) if args.kwargs else (task.learner_kwargs if own else {})
    )
    options = {**(task.inner_options if own else {}), **json.loads(args.options)}
    demos = bench_deep.demonstrations(task, args.demonstrations, args.seed)
    if args.bc_epochs:
        options.update(pretrain_epochs=args.bc_epochs)
    mu_expert = ap.empirical_feature_expectations(demos, task.features, task.gamma)
    settings = StableBaselinesSettings(
        learner=learner,
        n_envs=args.n_envs or (task.n_envs if own else 4),
        timesteps=args.timesteps or task.budget.timesteps,
        evaluation_episodes=args.evaluation_episodes,
        horizon=task.horizon,
        learner_kwargs=learner_kwargs,
        **options,
    )
    inner = StableBaselinesInnerLoop(
        task.make, task.features, settings, gamma=task.gamma, seed=args.seed, demonstrations=demos
    )
    result, seconds = bench_deep.learn_by_projection(
        mu_expert, inner, args.iterations or task.budget.iterations, args.seed
    )
    rows = diagnose(result, mu_expert, task)
    print(f"{args.task} {learner} seed {args.seed}: {seconds:.0f} s")
    print("it | return | |mu_MC - mu| | t | w.mu | w.mu* | w.mu_0 | mixture | mixture (exact mu)")
    for row in rows:
        on_w = " | ".join(
            f"{row[key]:.3f}" if key in row else "-"
            for key in ("on_w", "on_w_optimal", "on_w_initial")
        )
        print(
            f"{row['iteration']:.0f} | {row['return']:.3f} | {row['mu_error']:.3f} "
            f"| {row['margin']:.3f} | {on_w} | {row['mixture']:.3f} | {row['mixture_exact_mu']:.3f}"
        )
    label = args.label or f"{args.task}-{learner}-seed{args.seed}"
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / f"{label}.json").write_text(
        json.dumps({"argv": list(argv or sys.argv[1:]), "seconds": seconds, "rows": rows}, indent=1)
    )


if __name__ == "__main__":
    main()
