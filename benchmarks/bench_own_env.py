"""The command line's untouched defaults on three held-out environments, beside cloning.

Held out (fixed before any run or tuning; none is in ``bench_deep.py``, and no default of the
library was chosen on them):

* ``LunarLander-v3`` (``gymnasium[box2d]``): expert Gymnasium's own heuristic controller
  (``gymnasium.envs.box2d.lunar_lander.heuristic``); features ``rbf:2`` (256);
* ``InvertedDoublePendulum-v5`` (``gymnasium[mujoco]``): expert an SAC policy this script
  trains once for ``--expert-steps`` steps on the environment's reward (kept as arrays under
  the results folder, read back without pickle); features ``rbf:2`` (512);
* highway-env's ``merge-v0``: expert a DQN policy this script trains once for
  ``--merge-expert-steps`` steps on the environment's reward, with highway-env's published DQN
  settings for its scenarios (kept as arrays under the results folder); no ``--features`` on the
  command line: its observation holds 25 numbers, so the default ``auto`` picks ``rbf-each:5``
  (125 features; ``rbf:2`` would make ``2^25``). The threshold of that choice comes from the
  paper's bounds, not from this environment.

For every task and seed ``s`` (at least 3): ``--demos`` demonstrations recorded from reset
seeds ``1000 s + i``, then ``apprenticeship learn --env ENV --demos FILE --features SPEC --seed
s --out DIR`` with nothing else on the command line (the defaults; ``--features SPEC`` only
where the table names one; ``--default-features`` leaves it off everywhere, so the default
``auto`` chooses), then ``apprenticeship
evaluate DIR --episodes 20 --seed 50000``; beside it, network behavioural cloning
(:func:`~apprenticeship.baselines.cloning.behavioral_cloning_network`, its defaults) from the
same demonstrations, evaluated on the same episodes. Normalised returns: random actions 0, the
demonstrations 1. The table gives per-seed values, the mean with a 95% t interval over seeds,
and wall time. Run with ``nice -n 10``; ``--tasks`` picks a subset, ``--smoke`` shrinks every
budget to check the script in a minute (its numbers mean nothing).
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

RESULTS = Path(__file__).resolve().parent / "results" / "own_env"
#: The held-out tasks: (environment id, feature specification; ``None``: the default).
TASKS: dict[str, tuple[str, str | None]] = {
    "lunarlander": ("LunarLander-v3", "rbf:2"),
    "double-pendulum": ("InvertedDoublePendulum-v5", "rbf:2"),
    "merge": ("highway_env:merge-v0", None),  # the module registers the environment
}
#: highway-env's DQN settings for its scenarios (its documentation's DQN example): the merge
#: expert's learner, not a setting of the run under test.
HIGHWAY_DQN = {
    "policy_kwargs": {"net_arch": [256, 256]}, "learning_rate": 5e-4, "buffer_size": 15_000,
    "learning_starts": 200, "batch_size": 32, "gamma": 0.8, "train_freq": 1,
    "gradient_steps": 1, "target_update_interval": 50, "exploration_fraction": 0.7,
}  # fmt: skip


def lunar_expert() -> Any:
    """Gymnasium's heuristic LunarLander controller as a policy of observations."""
    import gymnasium
    from gymnasium.envs.box2d.lunar_lander import heuristic

    env = gymnasium.make("LunarLander-v3").unwrapped
    return lambda observation: int(heuristic(env, observation))


def trained_expert(env_id: str, learner: str, steps: int, cache: Path, **settings: Any) -> Any:
    """An SB3 policy trained on the environment's reward (cached as our own arrays)."""
    import gymnasium
    import stable_baselines3

    import apprenticeship.envs  # noqa: F401 - registers highway-env's environments
    from apprenticeship.data.storage import CommittedDirectory, DirectoryWriter
    from apprenticeship.envs.policies import FrozenPolicy, frozen_network_copy
    from apprenticeship.envs.policy_files import load_policies, stage_policies

    if not (cache / "manifest.json").exists():
        algorithm = getattr(stable_baselines3, learner.upper())
        model = algorithm("MlpPolicy", gymnasium.make(env_id), seed=0, device="cpu", verbose=0,
                          **settings)  # fmt: skip
        model.learn(steps)
        writer = DirectoryWriter(cache, "expert")
        stage_policies(writer, [FrozenPolicy(frozen_network_copy(model.policy))], "")
        writer.commit()
    (policy,) = load_policies(CommittedDirectory.open(cache, "expert"), "")
    return lambda observation: policy(np.asarray(observation)[None])[0]


def expert_of(task: str, args: argparse.Namespace) -> Any:
    """The expert of ``task`` (module docstring)."""
    if task == "lunarlander":
        return lunar_expert()
    if task == "double-pendulum":
        return trained_expert("InvertedDoublePendulum-v5", "sac", args.expert_steps,
                              RESULTS / f"expert-sac-{args.expert_steps}")  # fmt: skip
    steps = args.merge_expert_steps
    cache = RESULTS / f"expert-dqn-merge-{steps}"
    return trained_expert("highway_env:merge-v0", "dqn", steps, cache, **HIGHWAY_DQN)


def run_cli(arguments: list[str]) -> dict[str, Any]:
    """Run ``apprenticeship ARGUMENTS --json`` in a subprocess and return its JSON line."""
    command = [sys.executable, "-m", "apprenticeship", *arguments, "--json"]
    completed = subprocess.run(command, capture_output=True, text=True, check=True)
    return dict(json.loads(completed.stdout.splitlines()[-1]))


def one_seed(task: str, seed: int, args: argparse.Namespace) -> dict[str, Any]:
    """One seed of ``task``: record demonstrations, learn through the command line, score."""
    import gymnasium

    from apprenticeship.baselines.cloning import behavioral_cloning_network
    from apprenticeship.data.demonstrations import save_demonstrations
    from apprenticeship.envs.rollouts import record_demonstrations
    from apprenticeship.experiments.evaluate_run import episode_returns

    env_id, features = TASKS[task]
    name = task
    if args.default_features and features is not None:
        features, name = None, f"{task} (auto)"  # the CLI's own default, ``--features auto``
    folder = RESULTS / name.replace(" (auto)", "-auto") / f"seed-{seed}"
    folder.mkdir(parents=True, exist_ok=True)
    expert = expert_of(task, args)
    env = gymnasium.make(env_id)
    demos = record_demonstrations(env, expert, args.demos, seed=1000 * seed)
    save_demonstrations(demos, folder / "demos.npz")
    start = time.perf_counter()
    learn = ["learn", "--env", env_id, "--demos", str(folder / "demos.npz"),
             *(["--features", features] if features else []), "--seed", str(seed),
             "--out", str(folder / "run"), "--no-plots"]  # fmt: skip
    if args.smoke:
        learn += ["--timesteps", "256", "--max-iterations", "1", "--mu-episodes", "2"]
    summary = run_cli(learn)
    seconds = time.perf_counter() - start
    episodes = 2 if args.smoke else 20
    evaluation = run_cli(["evaluate", str(folder / "run"), "--episodes", str(episodes),
                          "--seed", "50000"])  # fmt: skip
    cloned = behavioral_cloning_network(demos, env.observation_space, env.action_space, seed=seed)
    horizon = json.loads((folder / "run" / "run.json").read_text())["horizon"]  # the mixture's
    cloning = episode_returns(lambda: gymnasium.make(env_id), cloned.policy, episodes=episodes,
                              seed=50000, horizon=horizon)  # fmt: skip
    low = evaluation["random"]["mean"]
    high = evaluation["demonstrations"]["mean"]
    return {
        "task": name,
        "seed": seed,
        "mixture": evaluation["mixture"]["normalised"],
        "bc": (float(cloning.mean()) - low) / (high - low),
        "features": summary["feature_spec"],
        "iterations": summary["iterations"],
        "stop_reason": summary["stop_reason"],
        "seconds": seconds,
    }


def interval(values: list[float]) -> str:
    """``mean +- half-width`` of the 95% t-interval of ``values`` (the mean alone for one value)."""
    from scipy import stats

    mean = float(np.mean(values))
    if len(values) < 2:
        return f"{mean:.2f}"
    half = stats.t.ppf(0.975, len(values) - 1) * np.std(values, ddof=1) / np.sqrt(len(values))
    return f"{mean:.2f} +/- {half:.2f}"


def main() -> None:
    """Parse the command line, run every task and seed and print the table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tasks", nargs="+", choices=list(TASKS), default=list(TASKS))
    parser.add_argument("--seeds", type=int, default=3)
    parser.add_argument("--demos", type=int, default=10)
    parser.add_argument("--expert-steps", type=int, default=50_000)
    parser.add_argument("--merge-expert-steps", type=int, default=20_000)
    parser.add_argument("--smoke", action="store_true")
    parser.add_argument(
        "--default-features",
        action="store_true",
        help="no --features for any task (the CLI's default, auto); rows as 'TASK (auto)'",
    )
    args = parser.parse_args()
    rows = [one_seed(task, seed, args) for task in args.tasks for seed in range(args.seeds)]
    saved = RESULTS / "rows.json"  # other tasks' and seeds' rows kept
    kept = json.loads(saved.read_text()) if saved.exists() else []
    ran = {(row["task"], row["seed"]) for row in rows}
    kept = [row for row in kept if (row["task"], row["seed"]) not in ran]
    saved.write_text(json.dumps(kept + rows, indent=2))
    print("| task | mixture (per seed) | mixture, 95% | BC (per seed) | BC, 95% | wall s |")
    print("| --- | --- | --- | --- | --- | --- |")
    for task in sorted({row["task"] for row in rows}):
        mine = [row for row in rows if row["task"] == task]
        mixture, bc = [row["mixture"] for row in mine], [row["bc"] for row in mine]
        times = [row["seconds"] for row in mine]
        print(f"| {task} | {', '.join(f'{v:.2f}' for v in mixture)} | {interval(mixture)} | "
              f"{', '.join(f'{v:.2f}' for v in bc)} | {interval(bc)} | "
              f"{', '.join(f'{seconds:.0f}' for seconds in times)} |")  # fmt: skip


if __name__ == "__main__":
    main()
