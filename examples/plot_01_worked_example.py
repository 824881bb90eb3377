"""
The tutorial's worked example in two dimensions
===============================================

Two features, the expert's feature expectations ``mu_E = (0.8, 0.6)``, an initial policy with
``mu_0 = (0.2, 0.2)`` and three best responses given in advance (a
:class:`~apprenticeship.ReplayInnerLoop` plays them back, so no MDP is needed). We draw every
projection step (Abbeel & Ng 2004, Sec. 3.1): ``mu_bar`` moves along the segment towards the
new ``mu_i`` to the point nearest ``mu_E``; the margin ``t_i = ||mu_E - mu_bar_i||`` is the
radius of the circle around ``mu_E``. On these responses projection and max-margin (whose margin
is the distance from ``mu_E`` to the convex hull of the ``mu_i``) both give the worked margins
0.7211, 0.3536, 0.0943.
"""

import matplotlib.pyplot as plt
import numpy as np

import apprenticeship as ap

mu_expert = np.array([0.8, 0.6])
mu_0 = [0.2, 0.2]
responses = [[0.55, 0.35], [0.75, 0.52], [0.79, 0.58]]

projection = ap.projection(
    mu_expert, ap.ReplayInnerLoop(mu_0, responses), eps=0.01, max_iterations=3
)
max_margin = ap.max_margin(mu_expert, ap.ReplayInnerLoop(mu_0, responses), eps=0.1)
print("projection margins:", np.round(projection.margins, 4))
print("max-margin margins:", np.round(max_margin.margins, 4))  # 0.7211, 0.3536, 0.0943

# %%
# Each projection step, and each margin as a circle around ``mu_E``.
figure, axis = plt.subplots(figsize=(6.5, 5.5), layout="constrained")
mus = projection.feature_expectations
bars = np.array([record.mu_bar for record in projection.history])
axis.plot(*mu_expert, "k*", markersize=15, label="expert mu_E")
axis.plot(mus[:, 0], mus[:, 1], "o", color="tab:blue", label="responses mu_i")
for i, (x, y) in enumerate(mus):
    axis.annotate(f"mu_{i}", (x, y), textcoords="offset points", xytext=(6, -12))
for i in range(1, len(bars)):  # the segment mu_bar_{i-1} -> mu_i and the step along it
    axis.plot(*np.array([bars[i - 1], mus[i]]).T, ":", color="tab:blue", linewidth=1)
    axis.annotate("", bars[i], bars[i - 1], arrowprops={"arrowstyle": "->", "color": "tab:red"})
axis.plot(bars[:, 0], bars[:, 1], "s", color="tab:red", label="projection's mu_bar_i")
for i, margin in enumerate(projection.margins):
    axis.add_patch(plt.Circle(mu_expert, margin, fill=False, color="grey", alpha=0.25 + 0.1 * i))
axis.plot(*np.vstack([mus[1:], mus[1]]).T, "-", color="tab:green", alpha=0.5,
          label="hull of mu_1..mu_3 (max-margin)")  # fmt: skip
axis.set_xlim(0.1, 0.95)
axis.set_ylim(0.1, 0.75)
axis.set_aspect("equal")
axis.set_xlabel("feature 1")
axis.set_ylabel("feature 2")
axis.set_title("projection steps; circles: margin t_i around mu_E")
axis.legend(loc="upper left", fontsize=8)
plt.show()

# %%
# The margins per iteration for both algorithms, and the guarantee of the final mixture.
figure, axis = plt.subplots(figsize=(6, 3.5), layout="constrained")
axis.plot(projection.margins, "o-", label="projection")
axis.plot(max_margin.margins, "s-", label="max-margin")
axis.set_xlabel("iteration i")
axis.set_ylabel("margin t_i")
axis.set_xticks(range(len(projection.margins)))
axis.legend()
plt.show()
print(f"max-margin guarantee ||mu(mixture) - mu_E|| = {max_margin.guarantee:.4f}")
