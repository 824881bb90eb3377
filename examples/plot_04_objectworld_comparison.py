"""
Projection, max-margin, MWAL and MaxEnt on the objectworld
==========================================================

The objectworld (Levine et al. 2011) has a true reward that is *not* linear in its features,
the harder case for the linear-reward learners. ``compare``'s machinery runs every algorithm on
the same demonstrations of the optimal expert and scores each learned policy with the expected
value difference (EVD, lower is better) against the true reward. Here a 16 x 16 objectworld,
m = 4, 16 and 64 demonstrations and two seeds, run serially; ``apprenticeship compare`` runs
the full table (docs: the comparison page).
"""

import tempfile

import matplotlib.pyplot as plt

from apprenticeship.experiments.compare import CompareSettings, run_compare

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
