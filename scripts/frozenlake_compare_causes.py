"""Why MaxEnt and MCE IRL scored 0.000 on ``compare``'s FrozenLake with the sink model.

And how the absorbing model and the penalty change that (the measurements behind docs/compare.md).

For each FrozenLake model (the featureless sink, the sink with a feature of its own, absorbing
holes and goal: ``compare``'s default), ``l2`` and ``compare``'s demonstrations (seeds, ``m``),
MCE IRL (or MaxEnt with ``--non-causal``) is fitted as ``compare`` fits it, and the line gives
the fit's state (converged / diverged, ``||theta||``) and the true-reward performance
``J / J(expert)`` of the optimal policy for the learned reward (the one ``compare`` scores) and
of the learned soft policy. Usage::

    python scripts/frozenlake_compare_causes.py [--models sink sink-feature absorbing]
        [--l2 0 0.1] [--m 4 64] [--seeds 0] [--non-causal]
"""

from __future__ import annotations

import argparse
import warnings

import numpy as np
import scipy.sparse as sp

from apprenticeship.experiments.compare import TaskSpec, build_task, task_demonstrations
from apprenticeship.feature_expectations import expected_return
from apprenticeship.irl.maxent import maxent_irl
from apprenticeship.planning import policy_iteration
from apprenticeship.tabular.mdp import StateRewards, TabularMDP

MODELS = ("sink", "sink-feature", "absorbing")


def model(name: str, seed: int) -> tuple[TabularMDP, TaskSpec]:
    """The task's model and the spec whose demonstrations it uses.

    The model is the sink model with an identity feature matrix for "sink-feature".
    """
    spec = TaskSpec(
        "frozenlake", seed=seed, terminal="absorbing" if name == "absorbing" else "sink"
    )
    mdp = build_task(spec).mdp
    if name == "sink-feature":  # a 17th one-hot feature for the sink
        eye = sp.eye(mdp.n_states, format="csr")
        mdp = TabularMDP(mdp.transitions, eye, mdp.initial, mdp.gamma)
    return mdp, spec


def main() -> None:
    """Parse the command line and print the scores of each model and penalty."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--models", nargs="+", choices=MODELS, default=list(MODELS))
    parser.add_argument("--l2", type=float, nargs="+", default=[0.0, 0.1])
    parser.add_argument("--m", type=int, nargs="+", default=[4, 64])
    parser.add_argument("--seeds", type=int, nargs="+", default=[0])
    parser.add_argument("--non-causal", action="store_true", help="MaxEnt (2008) instead of MCE")
    parser.add_argument("--iterations", type=int, default=100, help="L-BFGS cap (quick: 100)")
    args = parser.parse_args()
    warnings.simplefilter("ignore")  # divergence is reported on the line instead
    for name in args.models:
        for l2 in args.l2:
            for m in args.m:
                greedy, soft = [], []
                for seed in args.seeds:
                    mdp, spec = model(name, seed)
                    task = build_task(spec)
                    reward = StateRewards(task.true_reward)
                    fit = maxent_irl(mdp, task_demonstrations(spec, m), causal=not args.non_causal,
                                     l2=l2, max_iterations=args.iterations)  # fmt: skip
                    planned = policy_iteration(mdp, StateRewards(fit.rewards)).policy
                    greedy.append(expected_return(mdp, planned, reward) / task.expert_value)
                    soft.append(expected_return(mdp, fit.policy, reward) / task.expert_value)
                    state = (
                        "diverged" if fit.diverged else "converged" if fit.converged else "short"
                    )
                    print(f"{name:12} l2={l2:<5g} m={m:<4} seed={seed}: {state:9} "
                          f"||theta|| {np.linalg.norm(fit.weights):9.3g}  optimal policy for "
                          f"its reward {greedy[-1]:.3f}  soft policy {soft[-1]:.3f}")  # fmt: skip
                if len(args.seeds) > 1:
                    print(f"{name:12} l2={l2:<5g} m={m:<4} mean: optimal policy "
                          f"{np.mean(greedy):.3f}  soft policy {np.mean(soft):.3f}")  # fmt: skip


if __name__ == "__main__":
    main()
