"""Our MCE IRL against imitation 1.0.1's ``MCEIRL`` on ``compare``'s FrozenLake task.

Both learn from the same model (the task's transitions, one-hot state features, ``D``,
``gamma = 0.99``) and the same demonstrations (``compare``'s seed and ``m``, 917 steps each,
from the exact optimal expert). imitation's MCE IRL is finite-horizon: it gets horizon 917 and the
demonstrations' discounted state occupancy over their 918 observations (its ``MCEIRL`` accepts an
occupancy measure), a linear reward net on the one-hot observations (``BasicRewardNet`` without
hidden layers: one weight per state and a bias) and Adam. Ours runs as ``compare`` runs it
(infinite horizon, ``l2 = 0.1``) and as imitation's counterpart (``horizon=917``, same ``l2``).

imitation pins gymnasium 0.29, so it lives in its own virtualenv (torch pinned first, else pip
pulls a multi-GB CUDA build)::

    python3 -m venv /work/venvs/imitation
    /work/venvs/imitation/bin/pip install torch==2.13.0
    /work/venvs/imitation/bin/pip install imitation==1.0.1

Then, from the repository with this library importable::

    python scripts/compare_imitation_mce.py [--imitation-python PATH] [--terminal sink]
        [--m 4 64] [--seeds 0 1] [--lr 1.0] [--iterations 300]

For every learner it prints: the Pearson correlation of its learned state reward with the true
reward and with our ``compare`` MCE reward over the 16 map states (correlation ignores the
constant shift and the scale that no MCE fit can pin down), and the true-reward performance
``J / J(expert)`` of its learned soft policy and of the optimal policy for its reward (the
policy ``compare`` scores). Exit status 0 when imitation's side ran.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import warnings
from pathlib import Path
from typing import Any

import numpy as np

DEFAULT_PYTHON = "/work/venvs/imitation/bin/python"


def imitation_side(folder: Path, lr: float, iterations: int) -> None:
    """Run inside imitation's virtualenv: MCEIRL on each saved problem."""
    import imitation
    import torch as th
    from gymnasium import spaces
    from imitation.algorithms.mce_irl import MCEIRL, mce_occupancy_measures, mce_partition_fh
    from imitation.rewards.reward_nets import BasicRewardNet
    from imitation.util import logger
    from seals.base_envs import TabularModelPOMDP

    print(f"imitation {imitation.__version__}, torch {th.__version__}")
    for path in sorted(folder.glob("problem_*.npz")):
        problem = np.load(path)
        env = TabularModelPOMDP(
            transition_matrix=problem["transitions"],
            observation_matrix=problem["features"],
            reward_matrix=problem["true_reward"],
            horizon=int(problem["horizon"]),
            initial_state_dist=problem["initial"],
        )
        th.manual_seed(0)
        net = BasicRewardNet(
            env.observation_space,
            spaces.Discrete(env.action_dim),
            hid_sizes=[],
            use_action=False,
            use_next_state=False,
            use_done=False,
        )
        trainer = MCEIRL(
            problem["occupancy"],
            env,
            net,
            rng=np.random.default_rng(0),
            optimizer_kwargs={"lr": lr},
            discount=float(problem["gamma"]),
            log_interval=None,
            custom_logger=logger.configure(str(folder / "log"), format_strs=[]),
        )
        visitations = trainer.train(max_iter=iterations)
        with th.no_grad():
            obs = th.as_tensor(env.observation_matrix, dtype=net.dtype)
            reward = net(obs, None, None, None).numpy().ravel()
        gamma = float(problem["gamma"])
        pi = trainer.policy.pi  # (horizon, S, A), planned with discount gamma
        _, discounted = mce_occupancy_measures(env, pi=pi, discount=gamma)
        # The policy whose occupancy train() matched: mce_occupancy_measures plans it with
        # mce_partition_fh's default discount 1.0 (the final reward, one Adam step later).
        _, _, fitted = mce_partition_fh(env, reward=reward)
        _, matched = mce_occupancy_measures(env, pi=fitted, discount=gamma)
        np.savez(
            path.with_name(path.name.replace("problem", "imitation")),
            reward=reward,
            value=float(discounted @ problem["true_reward"]),
            fitted_value=float(matched @ problem["true_reward"]),
            linf=float(np.abs(visitations - problem["occupancy"]).max()),
        )


def finite_horizon_value(problem: dict[str, Any], policy: np.ndarray) -> float:
    """``sum_{t <= H} gamma^t E[r(s_t)]`` of a time-indexed policy ``(H, S, A)``.

    The last step's state is counted as imitation's occupancy counts it.
    """
    transitions, reward, gamma = problem["transitions"], problem["true_reward"], problem["gamma"]
    state = problem["initial"].copy()
    value = 0.0
    for t in range(policy.shape[0]):
        value += gamma**t * float(state @ reward)
        state = np.einsum("s,sa,sat->t", state, policy[t], transitions)
    return value + gamma ** policy.shape[0] * float(state @ reward)


def our_side(python: str, terminal: str, ms: list[int], seeds: list[int], lr: float,
             iterations: int) -> int:  # fmt: skip
    """Write each problem, run imitation's side, and score every learner's reward."""
    from apprenticeship.experiments.compare import TaskSpec, build_task, task_demonstrations
    from apprenticeship.feature_expectations import (
        empirical_feature_expectations,
        expected_return,
    )
    from apprenticeship.irl.maxent import maxent_irl
    from apprenticeship.planning import policy_iteration
    from apprenticeship.tabular.mdp import StateRewards

    warnings.simplefilter("ignore")  # divergence warnings are reported in the table instead
    with tempfile.TemporaryDirectory() as name:
        folder = Path(name)
        ours: dict[str, dict[str, Any]] = {}
        for seed in seeds:
            spec = TaskSpec("frozenlake", seed=seed, terminal=terminal)  # type: ignore[arg-type]
            task = build_task(spec)
            mdp = task.mdp
            dense = mdp.transitions.toarray().reshape(mdp.n_states, mdp.n_actions, mdp.n_states)
            features = np.asarray(mdp.features.toarray() if hasattr(mdp.features, "toarray")
                                  else mdp.features, dtype=np.float64)  # fmt: skip
            for m in ms:
                demos = task_demonstrations(spec, m)
                key = f"seed{seed}_m{m}"
                problem = {
                    "transitions": dense,
                    "features": features,
                    "initial": np.asarray(mdp.initial, dtype=np.float64),
                    "gamma": mdp.gamma,
                    "horizon": task.horizon,
                    "true_reward": task.true_reward,
                    # One-hot features: the discounted state occupancy over t = 0 .. H.
                    "occupancy": np.asarray(
                        empirical_feature_expectations(demos, np.eye(mdp.n_states), mdp.gamma)
                    ),
                }
                np.savez(folder / f"problem_{key}.npz", **problem)
                runs = {
                    "ours, infinite horizon (compare)": maxent_irl(
                        mdp, demos, causal=True, l2=0.1, max_iterations=200
                    ),
                    "ours, horizon 917": maxent_irl(
                        mdp, demos, causal=True, horizon=task.horizon, l2=0.1, max_iterations=200
                    ),
                }
                ours[key] = {"task": task, "problem": problem, "runs": runs}
        done = subprocess.run(
            [python, __file__, "--imitation-side", str(folder), "--lr", str(lr),
             "--iterations", str(iterations)],
            check=False,
        )  # fmt: skip
        if done.returncode != 0:
            print(f"imitation's side failed (exit {done.returncode})")
            return 1
        print(f"FrozenLake 4x4, terminal={terminal}, imitation MCEIRL: Adam lr {lr}, "
              f"{iterations} iterations at most")  # fmt: skip
        print("| seed | m | learner | corr(true) | corr(compare MCE) | soft policy | "
              "optimal policy for its reward | notes |")  # fmt: skip
        print("|---|---|---|---|---|---|---|---|")
        for key, entry in ours.items():
            task, problem = entry["task"], entry["problem"]
            mdp, states = task.mdp, slice(0, 16)
            reference = entry["runs"]["ours, infinite horizon (compare)"].rewards[states]
            theirs = np.load(folder / f"{key.join(['imitation_', '.npz'])}")
            rows: list[tuple[str, np.ndarray, float, str]] = []
            for label, result in entry["runs"].items():
                soft = result.planning.policies[0] if result.horizon is None else None
                if soft is not None:
                    soft_value = expected_return(mdp, soft, StateRewards(task.true_reward))
                else:
                    stacked = np.stack([p.probabilities for p in result.policies])
                    soft_value = finite_horizon_value(problem, stacked)
                note = ("diverged" if result.diverged else
                        "converged" if result.converged else "not converged")  # fmt: skip
                norm = float(np.linalg.norm(result.weights))
                note += f", {result.iterations} iterations, |theta| {norm:.3g}"
                rows.append((label, np.asarray(result.rewards), soft_value, note))
            gap = f"L-inf occupancy gap {float(theirs['linf']):.3g}"
            rows.append(
                (
                    "imitation 1.0.1 MCEIRL, horizon 917",
                    theirs["reward"],
                    float(theirs["value"]),
                    f"{gap}; policy planned with its discount",
                )
            )
            rows.append(("imitation 1.0.1 MCEIRL, horizon 917", theirs["reward"],
                         float(theirs["fitted_value"]),
                         f"{gap}; planned with discount 1, as its fit was"))  # fmt: skip
            for label, reward, soft_value, note in rows:
                greedy = policy_iteration(mdp, StateRewards(reward)).policy
                greedy_value = expected_return(mdp, greedy, StateRewards(task.true_reward))
                seed, m = key.removeprefix("seed").split("_m")
                print(
                    f"| {seed} | {m} | {label} | "
                    f"{np.corrcoef(reward[states], task.true_reward[states])[0, 1]:.3f} | "
                    f"{np.corrcoef(reward[states], reference)[0, 1]:.3f} | "
                    f"{soft_value / task.expert_value:.3f} | "
                    f"{greedy_value / task.expert_value:.3f} | {note} |"
                )
        print(f"(uniformly random policy: {task.random_value / task.expert_value:.3f})")
    return 0


def main() -> int:
    """Run the comparison with imitation's interpreter (or be its side of it); the exit status."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument(
        "--imitation-python",
        default=DEFAULT_PYTHON,
        help=f"the python of imitation's virtualenv ({DEFAULT_PYTHON})",
    )
    parser.add_argument(
        "--terminal",
        choices=("absorbing", "sink"),
        default="absorbing",
        help="FrozenLake's episode end (compare's default: absorbing)",
    )
    parser.add_argument("--m", type=int, nargs="+", default=[4, 64])
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1])
    parser.add_argument("--lr", type=float, default=1.0, help="imitation's Adam step size")
    parser.add_argument(
        "--iterations", type=int, default=300, help="imitation's MCEIRL.train max_iter"
    )
    parser.add_argument("--imitation-side", type=Path, help=argparse.SUPPRESS)
    args = parser.parse_args()  # fmt: skip
    if args.imitation_side is not None:
        imitation_side(args.imitation_side, args.lr, args.iterations)
        return 0
    if not Path(args.imitation_python).exists():
        print(f"no python at {args.imitation_python}: make imitation's virtualenv first (see "
              "this script's docstring)")  # fmt: skip
        return 2
    return our_side(args.imitation_python, args.terminal, args.m, args.seeds, args.lr,
                    args.iterations)  # fmt: skip


if __name__ == "__main__":
    sys.exit(main())
