"""Deep inner loops: warm vs cold starts, and projection / max-margin / GAIL / BC compared.

``python benchmarks/bench_deep.py [--tasks highway highway-long cartpole] [--iterations 8]
[--timesteps 12000]``

Three tasks, each with a scripted expert demonstrated ``--demonstrations`` times:

* ``highway``: ``apprenticeship/HighwayVector-v0`` (Box observations), the "nice" style's
  expert, the paper's 15 features (:class:`~apprenticeship.envs.highway.HighwayFeatures`),
  episodes of 200 steps, gamma 0.95; the true return is the style's reward.
* ``highway-long``: the same with the paper's setting, 1,200-step episodes (2 minutes at 10 Hz)
  and gamma 0.99.
* ``cartpole``: ``CartPole-v1``, a linear-feedback expert that balances for all 500 steps,
  Gaussian RBF features (3 per dimension, 81) on clipped observations, gamma 0.99; the true
  return is the environment's (steps balanced).

Methods, all on the same demonstrations and with the same PPO settings:

* projection with a warm-started and with a cold-started inner loop, max-margin (warm), and
  projection warm-started with the critic re-initialised for each new ``w``
  (``reset_critic=True``): ``--iterations`` outer iterations of ``--timesteps`` PPO steps each;
* GAIL with the same total number of environment steps (4 rounds per outer iteration);
* behavioural cloning (a policy network fitted to the demonstrations; no environment steps).

Reported: the margin ``t`` after every iteration, the environment steps and wall time for the
warm run to reach the cold run's final margin, and the true return relative to the expert,
``(J - J_random) / (J_expert - J_random)`` (1 = expert, 0 = uniformly random), of the
apprenticeship mixture (``sum_i lambda_i J(pi_i)``, exact given each ``J(pi_i)``) and of the best
policy in the set. Each finished (task, method) is stored in ``--out/TASK.json`` and skipped
when the script is run again, so an interrupted benchmark resumes (tasks can run as separate
processes). ``--plot FILE`` draws the
return-vs-steps figure.
"""

from __future__ import annotations

import argparse
import json
import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

import apprenticeship as ap


@dataclass(frozen=True)
class Task:
    env_id: str
    env_kwargs: dict[str, Any]
    features: ap.FeatureMap
    expert: Callable[[np.ndarray], Any]
    gamma: float
    horizon: int
    learner_kwargs: dict[str, Any] = field(default_factory=dict)

    def make(self) -> Any:
        import gymnasium as gym

        import apprenticeship.envs  # noqa: F401 - registers the highway

        return gym.make(self.env_id, max_episode_steps=self.horizon, **self.env_kwargs)


def cartpole_expert(observation: np.ndarray) -> int:
    """Push toward the side the pole falls to, damped, keeping the cart near the centre."""
    x, x_dot, theta, theta_dot = observation
    return int(3.0 * theta + theta_dot + 0.1 * x + 0.3 * x_dot > 0)


def make_tasks() -> dict[str, Task]:
    from apprenticeship.envs.highway import HighwayFeatures, expert_policy
    from apprenticeship.experiments.reproductions.highway import STYLES

    highway = Task(
        env_id="apprenticeship/HighwayVector-v0",
        env_kwargs={"reward_weights": STYLES["nice"]},
        features=HighwayFeatures(),
        expert=expert_policy(STYLES["nice"]),
        gamma=0.95,
        horizon=200,
    )
    return {
        "highway": highway,
        "highway-long": replace(highway, gamma=0.99, horizon=1200),
        "cartpole": Task(
            env_id="CartPole-v1",
            env_kwargs={},
            features=ap.RadialBasisFeatures(
                low=[-2.4, -2.0, -0.21, -2.5], high=[2.4, 2.0, 0.21, 2.5], centers_per_dimension=3
            ),
            expert=cartpole_expert,
            gamma=0.99,
            horizon=500,
        ),
    }


def true_returns(
    task: Task, policy: Callable[[np.ndarray], Any], episodes: int, seed: int
) -> float:
    """Mean undiscounted environment return of the batch policy ``policy`` over ``episodes``."""
    from apprenticeship.envs.rollouts import record_demonstrations

    env = task.make()
    try:
        demos = record_demonstrations(env, lambda o: policy(o[None])[0], episodes, seed=seed)
    finally:
        env.close()
    assert demos.rewards is not None
    return float(demos.rewards.sum() / len(demos))


#: Inner-loop levers (issue 12) as method variants of warm projection: name -> lever options.
LEVERS: dict[str, tuple[str, ...]] = {
    "projection warm, pretrained": ("pretrain",),
    "projection warm, adaptive mu": ("mu",),
    "projection warm, adaptive steps": ("steps",),
    "projection warm, all levers": ("pretrain", "mu", "steps"),
}


def lever_options(
    levers: tuple[str, ...], demos: ap.Demonstrations, args: argparse.Namespace
) -> dict[str, Any]:
    """The ``StableBaselinesInnerLoop`` options that switch ``levers`` on."""
    options: dict[str, Any] = {}
    if "pretrain" in levers:
        options.update(pretrain=demos, pretrain_epochs=args.pretrain_epochs)
    if "mu" in levers:
        options.update(max_evaluation_episodes=args.mu_max_episodes,
                       mu_standard_error_target=args.mu_target)  # fmt: skip
    if "steps" in levers:
        options.update(max_timesteps=args.max_timesteps_factor * args.timesteps,
                       check_every=args.timesteps // 3)  # fmt: skip
    return options


def run_apprenticeship(
    task: Task,
    mu_expert: np.ndarray,
    algorithm: str,
    warm: bool,
    args: argparse.Namespace,
    reset_critic: bool = False,
    levers: dict[str, Any] | None = None,
    expert_standard_error: np.ndarray | None = None,
) -> dict[str, Any]:
    from apprenticeship.inner_loops.sb3 import StableBaselinesInnerLoop

    inner = StableBaselinesInnerLoop(
        task.make,
        task.features,
        learner="ppo",
        gamma=task.gamma,
        n_envs=4,
        timesteps=args.timesteps,
        warm_start=warm,
        reset_critic=reset_critic,
        evaluation_episodes=args.evaluation_episodes,
        horizon=task.horizon,
        seed=args.seed,
        learner_kwargs=task.learner_kwargs,
        **(levers or {}),
    )
    start = time.perf_counter()
    result = ap.apprenticeship_learning(
        mu_expert,
        inner,
        algorithm=algorithm,  # type: ignore[arg-type]
        eps=0.0,
        max_iterations=args.iterations,
        seed=args.seed,
        expert_standard_error=expert_standard_error,
    )
    seconds = time.perf_counter() - start
    seed = args.seed + 7
    returns = [true_returns(task, policy, args.return_episodes, seed) for policy in result.policies]
    steps = np.cumsum([0.0] + [r.statistics["environment_steps"] for r in result.history[1:]])
    mixture_returns = []
    for i in range(len(result.history)):
        hull = ap.nearest_point_in_hull(mu_expert, result.feature_expectations[: i + 1])
        mixture_returns.append(float(hull.weights @ np.asarray(returns[: i + 1])))
    return {
        "margins": [float(m) for m in result.margins],
        "environment_steps": [float(s) for s in steps],
        "wall_seconds": [float(r.wall_seconds) for r in result.history],
        "returns": returns,
        "mixture_returns": mixture_returns,
        "guarantee": result.guarantee,
        "scaled_guarantee": result.scaled_guarantee,
        "seconds": seconds,
        "margin_standard_errors": result.margin_standard_errors,
        "mu_episodes": [r.statistics.get("mu_episodes") for r in result.history],
    }


def run_gail(task: Task, demos: ap.Demonstrations, args: argparse.Namespace) -> dict[str, Any]:
    from apprenticeship.baselines.gail import gail

    rounds = 4 * args.iterations
    start = time.perf_counter()
    log = gail(
        task.make,
        demos,
        rounds=rounds,
        steps=args.timesteps // 4,
        n_envs=4,
        gamma=task.gamma,
        seed=args.seed,
        ppo_kwargs=task.learner_kwargs,
    ).log
    return {
        "environment_steps": [float(s) for s in log.environment_steps],
        "returns": [float(r) for r in log.learner_return],
        "discriminator_accuracy": [float(a) for a in log.discriminator_accuracy],
        "seconds": time.perf_counter() - start,
    }


def run_bc(task: Task, demos: ap.Demonstrations, args: argparse.Namespace) -> dict[str, Any]:
    from apprenticeship.baselines.cloning import behavioral_cloning_network

    env = task.make()
    start = time.perf_counter()
    policy = behavioral_cloning_network(
        demos, env.observation_space, env.action_space, epochs=args.bc_epochs, seed=args.seed
    ).policy
    env.close()
    seconds = time.perf_counter() - start
    return {
        "returns": [true_returns(task, policy, args.return_episodes, args.seed + 7)],
        "seconds": seconds,
    }


METHODS = (
    "projection warm",
    "projection cold",
    "max-margin warm",
    "projection warm, critic reset",
    "GAIL",
    "behavioural cloning",
    *LEVERS,
)


def run_method(
    method: str,
    task: Task,
    demos: ap.Demonstrations,
    mu_expert: np.ndarray,
    args: argparse.Namespace,
) -> dict[str, Any]:
    if method == "GAIL":
        return run_gail(task, demos, args)
    if method == "behavioural cloning":
        return run_bc(task, demos, args)
    algorithm = "projection" if method.startswith("projection") else "max_margin"
    warm = "warm" in method
    expert = ap.MonteCarloEstimate.from_episode_sums(
        ap.discounted_feature_sums(demos, task.features, task.gamma), 0, 0.0
    )
    return run_apprenticeship(
        task, mu_expert, algorithm, warm, args, "critic reset" in method,
        levers=lever_options(LEVERS.get(method, ()), demos, args),
        expert_standard_error=expert.standard_error,
    )  # fmt: skip


def steps_to_reach(run: dict[str, Any], margin: float) -> tuple[float, float] | None:
    """Environment steps and wall seconds at the first iteration with margin <= ``margin``."""
    for t, steps, seconds in zip(
        run["margins"], run["environment_steps"], run["wall_seconds"], strict=True
    ):
        if t <= margin:
            return steps, seconds
    return None


def report(results: dict[str, dict[str, Any]]) -> None:
    for name, task_results in results.items():
        reference = task_results["reference"]
        expert, random = reference["expert_return"], reference["random_return"]

        def relative(value: float, expert: float = expert, random: float = random) -> float:
            return (value - random) / (expert - random)

        print(f"\n## {name}: expert return {expert:.2f}, random {random:.2f}")
        warm, cold = task_results.get("projection warm"), task_results.get("projection cold")
        if warm and cold:
            target = cold["margins"][-1]
            reached = steps_to_reach(warm, target)
            cold_steps, cold_seconds = cold["environment_steps"][-1], cold["wall_seconds"][-1]
            if reached is None:
                print(f"warm never reached the cold final margin {target:.3f}")
            else:
                print(
                    f"cold final margin {target:.3f} after {cold_steps:,.0f} steps "
                    f"({cold_seconds:.0f} s); warm reached it after {reached[0]:,.0f} steps "
                    f"({reached[1]:.0f} s): {reached[0] / cold_steps:.2f} of the steps"
                )
        print(
            "| method | env steps | wall s | margin t | guarantee | mixture / expert "
            "| best / expert |"
        )
        print("|---|---|---|---|---|---|---|")
        for method, run in task_results.items():
            if method == "reference":
                continue
            steps = run.get("environment_steps", [0.0])[-1]
            if "margins" in run:
                print(
                    f"| {method} | {steps:,.0f} | {run['seconds']:.0f} | "
                    f"{run['margins'][-1]:.3f} | "
                    f"{run['guarantee']:.3f} | {relative(run['mixture_returns'][-1]):.2f} | "
                    f"{relative(max(run['returns'])):.2f} |"
                )
            else:
                final = relative(run["returns"][-1])
                print(
                    f"| {method} | {steps:,.0f} | {run['seconds']:.0f} | - | - | "
                    f"{final:.2f} (final) | - |"
                )


def plot(results: dict[str, dict[str, Any]], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figure, axes = plt.subplots(1, len(results), figsize=(5.5 * len(results), 4), squeeze=False)
    for axis, (name, task_results) in zip(axes[0], results.items(), strict=True):
        reference = task_results["reference"]
        expert, random = reference["expert_return"], reference["random_return"]
        for method, run in task_results.items():
            if method == "reference":
                continue
            values = np.asarray(run.get("mixture_returns", run["returns"]))
            relative = (values - random) / (expert - random)
            if method == "behavioural cloning":
                axis.axhline(relative[-1], color="grey", linestyle="--", label=method)
            else:
                axis.plot(run["environment_steps"], relative, marker=".", label=method)
        axis.axhline(1.0, color="black", linewidth=0.8, label="expert")
        axis.set_title(name)
        axis.set_xlabel("environment steps")
        axis.set_ylabel("return relative to the expert")
        axis.legend(fontsize=8)
    figure.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    figure.savefig(path, dpi=110)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tasks", nargs="+", default=["highway", "highway-long", "cartpole"])
    parser.add_argument("--iterations", type=int, default=8)
    parser.add_argument("--timesteps", type=int, default=12_000)
    parser.add_argument("--demonstrations", type=int, default=20)
    parser.add_argument("--evaluation-episodes", type=int, default=10)
    parser.add_argument("--return-episodes", type=int, default=10)
    parser.add_argument("--bc-epochs", type=int, default=30)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--pretrain-epochs", type=int, default=30, help="the pretrained variants")
    parser.add_argument("--mu-max-episodes", type=int, default=100, help="adaptive mu's cap")
    parser.add_argument("--mu-target", type=float, default=0.05,
                        help="adaptive mu: the standard error of w . mu to reach")  # fmt: skip
    parser.add_argument("--max-timesteps-factor", type=int, default=3,
                        help="adaptive steps: the cap as a multiple of --timesteps")  # fmt: skip
    parser.add_argument("--threads", type=int, default=1, help="torch threads (1)")
    parser.add_argument("--out", type=Path, default=Path("benchmarks/results/deep"))
    parser.add_argument("--plot", type=Path, default=None)
    parser.add_argument("--report-only", action="store_true")
    parser.add_argument("--methods", nargs="+", default=None, help="run only these methods")
    args = parser.parse_args()

    import torch

    from apprenticeship.envs.rollouts import record_demonstrations
    from apprenticeship.network_policies import RandomPolicy

    torch.set_num_threads(args.threads)
    stored: dict[str, dict[str, Any]] = {
        name: json.loads((args.out / f"{name}.json").read_text())
        for name in args.tasks
        if (args.out / f"{name}.json").exists()
    }

    def save(name: str) -> None:
        args.out.mkdir(parents=True, exist_ok=True)
        (args.out / f"{name}.json").write_text(json.dumps(stored[name], indent=1))

    tasks = make_tasks()
    for name in [] if args.report_only else args.tasks:
        task = tasks[name]
        done = stored.setdefault(name, {})
        env = task.make()
        demos = record_demonstrations(env, task.expert, args.demonstrations, seed=args.seed)
        random_policy = RandomPolicy(env.action_space, args.seed)
        env.close()
        mu_expert = ap.empirical_feature_expectations(demos, task.features, task.gamma)
        if "reference" not in done:
            assert demos.rewards is not None
            done["reference"] = {
                "expert_return": float(demos.rewards.sum() / len(demos)),
                "random_return": true_returns(task, random_policy, args.return_episodes, args.seed),
            }
            save(name)
        for method in METHODS:
            if method in done or (args.methods is not None and method not in args.methods):
                continue
            print(f"{name}: {method} ...", flush=True)
            done[method] = run_method(method, task, demos, mu_expert, args)
            save(name)
    selected = {name: stored[name] for name in args.tasks if name in stored}
    report(selected)
    if args.plot is not None:
        plot(selected, args.plot)


if __name__ == "__main__":
    main()
