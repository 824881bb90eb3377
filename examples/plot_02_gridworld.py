"""
The paper's gridworld, end to end
=================================

Abbeel & Ng's gridworld (Sec. 4.1) at a small size: 32 x 32 cells, 4 x 4 macrocells (64
features), 30% noise, ``gamma = 0.99`` and a sparse random true reward. The expert is optimal
for it; we record 20 demonstrations of the 0.01-horizon (917 steps), estimate ``mu_E``, run the
projection algorithm with the exact inner loop, and draw the true reward, the learned reward
(``w_hat`` of the last iteration, on the states) and the occupancy of the apprentice's mixture
next to the expert's.
"""

import matplotlib.pyplot as plt
import numpy as np

import apprenticeship as ap
from apprenticeship.experiments.plots import log_occupancy

rng = np.random.default_rng(0)
mdp = ap.gridworld(32, 4)
w_true = ap.sample_sparse_weights(mdp.n_features, rng)
expert = ap.policy_iteration(mdp, w_true, evaluation_sweeps=20).policy
horizon = ap.truncation_horizon(mdp.gamma, 0.01)
demos = ap.rollout(mdp, expert, n_episodes=20, horizon=horizon, rng=rng)
mu_expert = ap.empirical_feature_expectations(demos, mdp.features, mdp.gamma)

result = ap.projection(mu_expert, ap.TabularInnerLoop(mdp), eps=1.0, max_iterations=30, seed=0)
mixture = result.mixture_policy()
ratio = ap.expected_return(mdp, mixture, w_true) / ap.expected_return(mdp, expert, w_true)
print(result)
print(f"true performance of the mixture / expert: {ratio:.3f}")

# %%
# Heat maps (states as the 32 x 32 grid). Occupancies on a log scale.
side = 32
panels = {
    "true reward  Phi w*": mdp.features @ w_true,
    "learned reward  Phi w_hat": mdp.features @ result.weights[-1],
    "expert occupancy (log10)": log_occupancy(ap.occupancy_measure(mdp, expert)),
    "apprentice (mixture) occupancy (log10)": log_occupancy(
        sum(weight * ap.occupancy_measure(mdp, policy)
            for weight, policy in zip(result.mixture_weights, result.policies, strict=True))
    ),
}  # fmt: skip
figure, axes = plt.subplots(2, 2, figsize=(8.5, 8), layout="constrained")
for axis, (title, values) in zip(axes.ravel(), panels.items(), strict=True):
    image = axis.imshow(np.asarray(values).reshape(side, side), cmap="viridis")
    axis.set_title(title, fontsize=10)
    axis.set_xticks([])
    axis.set_yticks([])
    figure.colorbar(image, ax=axis, fraction=0.046)
plt.show()

# %%
# The margin per iteration, ``eps`` and the mixture's guarantee: ``result.plot()``.
result.plot()
plt.show()
