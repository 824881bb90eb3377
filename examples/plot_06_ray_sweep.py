"""
Running a sweep on a Ray cluster
================================

Every reproduction and ``compare`` run is a set of independent cells for
:func:`~apprenticeship.experiments.sweep.run_sweep`, which runs them in local processes or on
Ray (the ``ray`` extra; ``address=`` names a cluster, none starts a local instance, as here).
Finished cells are appended to a JSON-lines store, so a rerun resumes; the results do not
depend on where the cells ran. The cells here: projection on small random gridworld instances,
one per seed, returning the final margin and the true performance of the mixture.
"""

import tempfile
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
import ray

from apprenticeship.experiments.sweep import Cell, run_sweep


def learn_cell(parameters):
    """One cell: a 16 x 16 gridworld instance, 10 demonstrations, projection."""
    import apprenticeship as ap

    rng = np.random.default_rng(parameters["seed"])
    mdp = ap.gridworld(16, 4)
    w_true = ap.sample_sparse_weights(mdp.n_features, rng)
    expert = ap.policy_iteration(mdp, w_true).policy
    demos = ap.rollout(mdp, expert, parameters["m"], ap.truncation_horizon(mdp.gamma, 0.01), rng)
    mu_expert = ap.empirical_feature_expectations(demos, mdp.features, mdp.gamma)
    run = ap.projection(mu_expert, ap.TabularInnerLoop(mdp), eps=0.1, max_iterations=20)
    value = ap.expected_return(mdp, run.mixture_policy(), w_true)
    return {
        "margin": run.margins[-1],
        "performance": value / ap.expected_return(mdp, expert, w_true),
    }


ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
cells = [Cell(f"seed={seed},m={m}", {"seed": seed, "m": m}) for seed in range(3) for m in (1, 10)]
with tempfile.TemporaryDirectory() as directory:
    store = Path(directory) / "cells.jsonl"
    results = run_sweep(learn_cell, cells, store=store, executor="ray", progress=False)
    rerun = run_sweep(learn_cell, cells, store=store, executor="ray", progress=False)  # resumed
ray.shutdown()
assert rerun == results
for key, value in results.items():
    print(key, {name: round(number, 4) for name, number in value.items()})

# %%
# Performance of the mixture over the seeds, for 1 and 10 demonstrations.
figure, axis = plt.subplots(figsize=(5, 3.5), layout="constrained")
for m in (1, 10):
    values = [results[f"seed={seed},m={m}"]["performance"] for seed in range(3)]
    axis.plot([m] * len(values), values, "o", label=f"m = {m}")
axis.set_xscale("log")
axis.set_xticks([1, 10], ["1", "10"])
axis.set_xlim(0.6, 16)
axis.set_xlabel("demonstrations m")
axis.set_ylabel("mixture / expert (true reward)")
axis.legend()
plt.show()
