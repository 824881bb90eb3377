"""
Your own environment end to end: record, learn, evaluate, watch
===============================================================

The path of a user who brings a Gymnasium environment and a few demonstrations: record them
(here from a scripted controller; any ``policy(observation) -> action`` works), run
``apprenticeship learn --env ENV --demos FILE --out DIR``, then use the saved run without the
command's flags: ``apprenticeship evaluate DIR`` runs every component and the mixture on the
environment's own reward (which the learner never saw), and the mixture policy acts in the
environment, one component drawn per episode. CartPole with a deliberately tiny budget (two
iterations of 512 PPO steps, ``pi_0`` cloned from the demonstrations) keeps it to seconds; see
the docs page on your own environment for the settings of a real run.
"""

import tempfile
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

from apprenticeship.cli import main
from apprenticeship.experiments.deep_run import load_deep_run
from apprenticeship.experiments.evaluate_run import episode_returns, evaluate_deep_run

folder = Path(tempfile.mkdtemp())
demos, out = folder / "demos.npz", folder / "run"

# %%
# Record five demonstrations of a scripted balancing controller (rewards are kept in the file,
# so the evaluation can normalise against them).
main(["record", "CartPole-v1", "--expert", "cartpole-balance", "--episodes", "5",
      "--max-steps", "200", "--out", str(demos)])  # fmt: skip

# %%
# Learn: the ``cartpole`` named feature set, ``pi_0`` fitted to the demonstrations, and a
# budget far below a real run's. By default a run stops once the margin is within its Monte
# Carlo noise (``--stop-within-noise 1.96``), which a clone of five demonstrations often is
# at once; ``0`` here asks for the responses anyway, so that the mixture has several
# components. Every component is saved under ``DIR/components``.
main(["learn", "--env", "CartPole-v1", "--demos", str(demos), "--features", "cartpole",
      "--pretrain-epochs", "20", "--timesteps", "512", "--n-envs", "2", "--max-iterations", "2",
      "--mu-episodes", "4", "--mu-horizon", "200", "--stop-within-noise", "0", "--out", str(out),
      "--no-plots"])  # fmt: skip

# %%
# Evaluate from the directory alone (what ``apprenticeship evaluate DIR --episodes 5`` prints):
# returns on the environment's reward, normalised to random actions (0) and the demonstrations
# (1), with 95% intervals.
run = load_deep_run(out)
evaluation = evaluate_deep_run(run, episodes=5, seed=100)
for item in (evaluation.mixture, *evaluation.components, evaluation.random):
    low, high = item.interval
    print(f"{item.name:>15}: return {item.mean:7.2f} [{low:7.2f}, {high:7.2f}], "
          f"normalised {item.normalised:5.2f}")  # fmt: skip

# %%
# Watch: the mixture draws one component per episode; here each episode's return, coloured by
# the component that drove it.
mixture = run.mixture_policy()
rng = np.random.default_rng(0)
drawn, returns = [], []
for episode in range(8):
    component = mixture.start_episode(rng)
    drawn.append(component)
    returns.extend(episode_returns(run.make_env, mixture, episodes=1, seed=200 + episode,
                                   horizon=run.description.horizon))  # fmt: skip
figure, axis = plt.subplots(figsize=(7, 3.2), layout="constrained")
axis.bar(range(8), returns, color=[f"C{index}" for index in drawn])
axis.axhline(evaluation.demonstrations.mean, color="black", linestyle="--", label="demonstrations")
axis.axhline(evaluation.random.mean, color="grey", linestyle=":", label="random actions")
axis.set_xlabel("episode (colour: the component drawn)")
axis.set_ylabel("return on CartPole's reward")
axis.legend(fontsize=8)
plt.show()
