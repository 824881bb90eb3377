"""
Reading a saved result: its guarantee and its mixture
=====================================================

``result.save(DIR)`` (and ``apprenticeship learn --out DIR``) writes ``result.json`` and
``arrays.npz``; :meth:`~apprenticeship.ApprenticeshipResult.load` reads them back without
pickle. The result carries the whole history, the policies, the mixture weights ``lambda`` and
the guarantee ``||sum_i lambda_i mu_i - mu_E||_2``, which bounds ``|J(mixture) - J(expert)|``
for every reward ``w . phi`` with ``||w||_2 <= 1``.
"""

import tempfile

import matplotlib.pyplot as plt
import numpy as np

import apprenticeship as ap

rng = np.random.default_rng(1)
mdp = ap.gridworld(16, 4)
w_true = ap.sample_sparse_weights(mdp.n_features, rng)
expert = ap.policy_iteration(mdp, w_true).policy
demos = ap.rollout(mdp, expert, 5, ap.truncation_horizon(mdp.gamma, 0.01), rng)
mu_expert = ap.empirical_feature_expectations(demos, mdp.features, mdp.gamma)  # from 5 demos
run = ap.max_margin(mu_expert, ap.TabularInnerLoop(mdp), eps=0.1, max_iterations=30,
                    gamma=mdp.gamma)  # fmt: skip

with tempfile.TemporaryDirectory() as directory:
    run.save(directory)
    result = ap.ApprenticeshipResult.load(directory)
assert result == run
print(result)

# %%
# The guarantee holds relative to the ``mu_E`` given: for the hidden reward (``||w*|| <= 1``)
# ``|J(mixture) - w* . mu_E|`` is at most the guarantee. (Against the true expert add the
# estimation error of ``mu_E`` from five demonstrations.)
mixture = result.mixture_policy()
gap = abs(ap.expected_return(mdp, mixture, w_true) - float(w_true @ result.mu_expert))
print(f"guarantee {result.guarantee:.4f} >= |J(mixture) - w* . mu_E| = {gap:.4f}")
assert gap <= result.guarantee + 1e-9
print(f"(1 - gamma)-scaled guarantee: {result.scaled_guarantee:.5f}")

# %%
# The mixture: which policies it draws (one per episode, at t = 0) and how often.
frame = result.to_dataframe()
print(frame[["margin", "scaled_margin", "mixture_weight"]].round(4).to_string())
figure, axis = plt.subplots(figsize=(7, 3), layout="constrained")
axis.bar(frame.index, frame["mixture_weight"])
axis.set_xlabel("policy pi_i (iteration)")
axis.set_ylabel("mixture weight lambda_i")
plt.show()

# %%
# And the run at a glance.
result.plot()
plt.show()
