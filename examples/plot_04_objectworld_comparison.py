"""
Projection, max-margin, MWAL and MaxEnt on the objectworld
==========================================================

The objectworld (Levine et al. 2011) has a true reward that is *not* linear in its features,
the harder case for the linear-reward learners. ``compare``'s machinery runs every algorithm on
the same demonstrations of the optimal expert and scores each learned policy with the expected
value difference (EVD, lower is better) against the true reward. Here a 16 x 16 objectworld,
m = 4, 16 and 64 demonstrations and two seeds, run serially; ``apprenticeship compare`` runs
the full table (docs: the comparison page).

With two seeds the linear learners' EVD does not fall with ``m`` here, and may even rise: the
last section measures why.
"""

import tempfile

import matplotlib.pyplot as plt

import apprenticeship as ap
from apprenticeship.experiments.compare import CompareSettings, TaskSpec, build_task, run_compare

settings = CompareSettings(
    tasks=("objectworld",),
    algorithms=("expert", "projection", "max_margin", "mwal", "maxent", "mimic"),
    demonstrations=(4, 16, 64),
    seeds=2,
    objectworld_size=16,
    iterations=15,
    mwal_iterations=40,
    maxent_iterations=60,
)
with tempfile.TemporaryDirectory() as out:
    summary = run_compare(settings, out, executor="serial", progress=False, plots=False)
print(summary)

# %%
# The mean EVD per algorithm and ``m`` (one row per cell in ``summary.to_dataframe()``).
frame = summary.to_dataframe()
print(frame.pivot_table(index="algorithm", columns="m", values="evd").round(3))

# %%
# The figure ``apprenticeship compare`` writes: EVD against ``m`` with the 95% bootstrap
# interval over seeds (never below 0), on a symmetric-log axis.
summary.plot("evd")
plt.show()

# %%
# Why the EVD of the linear learners does not fall with ``m``
# ------------------------------------------------------------
# The objectworld's true reward is not linear in its features, so even the *exact* ``mu_E``
# (infinitely many demonstrations) leaves projection an EVD floor: its best match of the
# expert's feature expectations is not the expert's behaviour. More demonstrations bring the
# learner's ``mu`` closer to the expert's, not its EVD below that floor; around the floor, which
# policy a noisy estimate of ``mu_E`` leads to is luck (seed 0's four demonstrations happen to
# give an EVD below its floor). The floor of each of the two seeds above:
for seed in range(settings.seeds):
    task = build_task(TaskSpec("objectworld", seed=seed, size=settings.objectworld_size))
    exact = ap.projection(
        ap.feature_expectations(task.mdp, task.expert),
        ap.TabularInnerLoop(task.mdp),
        eps=0.001 / (1.0 - task.mdp.gamma),
        max_iterations=settings.iterations,
    )
    value = ap.expected_return(task.mdp, exact.mixture_policy(), ap.StateRewards(task.true_reward))
    print(f"seed {seed}: projection's EVD from the exact mu_E = {task.expert_value - value:.3f}")

# %%
# Over ten seeds (``docs/scripts/measure_objectworld_floor.py``, its numbers in
# ``docs/measurements/objectworld_floor.json``) projection's mean EVD falls from 1.75 +- 0.36 at
# m = 4 to 1.01 +- 0.16 at m = 16 and then stays at the exact-``mu_E`` floor, 0.89 +- 0.19
# (0.95 +- 0.20 at m = 256, 0.98 +- 0.20 at m = 1024), while the ``(1 - gamma)``-scaled distance
# of its ``mu`` from the exact ``mu_E`` keeps shrinking (0.062 at m = 4, 0.021 at m = 64, 0.005
# at m = 1024). With two seeds, the ups and downs of the table above are within that noise.
# Mimicking the expert does not go through the features, so it keeps improving with ``m``.
