"""External reference rows for ``bench_deep.py``: imitation 1.0.1's BC, GAIL and AIRL.

``python benchmarks/imitation_reference.py [--tasks pendulum mountaincar ...] [--algorithms bc gail
airl] [--seeds 0 1 2] [--imitation-python /work/venvs/imitation/bin/python] [--report-only]``

imitation pins gymnasium 0.29, so it runs in its own virtualenv (built as
``scripts/check_imitation_interop.py`` describes). For each task, algorithm and seed this script
records the benchmark's own demonstrations (``bench_deep.demonstrations``: 5 episodes, the same
reset seeds, nominal starts), writes them in imitation's ``.npz`` layout
(:func:`apprenticeship.data.interop.save_imitation_npz`) and runs this file in imitation's
virtualenv with ``--imitation-side``, which trains one learner and evaluates its deterministic
policy on the benchmark's evaluation episodes (reset seeds ``10_000 + 100 s + i``, the same
horizon, and for the ``-noisy`` tasks the same
:class:`~apprenticeship.envs.perturbations.ExecutionNoise` and
:class:`~apprenticeship.envs.perturbations.StartBounds`, imported from this repository's
``src``: they use only Gymnasium's wrapper API, which 0.29 shares). The classic-control
dynamics and start draws are the same code in both Gymnasium versions (0.29's Acrobot names
``np.float_``, which the virtualenv's NumPy 2 dropped: the imitation side restores that alias
of ``np.float64``). Torch runs on one thread.

* ``bc``: ``imitation.algorithms.bc.BC`` with its defaults (a 32-32 MLP on raw observations,
  batch 32, Adam) for ``--epochs`` epochs. No environment steps.
* ``gail`` / ``airl``: ``imitation.algorithms.adversarial.gail.GAIL`` / ``.airl.AIRL`` with
  the settings of imitation's own ``train_adversarial`` script for its classic-control named
  configs (``acrobot``, ``mountain_car``, ``pendulum``; :data:`ADVERSARIAL`): a PPO generator
  with the script's defaults (8 environments, 2,048 steps per round, learning rate 3e-4,
  minibatch 64, 10 epochs, no entropy bonus, gamma 0.99), ``BasicRewardNet`` (GAIL) or
  ``BasicShapedRewardNet`` (AIRL) with ``RunningNorm`` on the inputs and the output wrapped in
  ``NormalizedRewardNet(RunningNorm)``, 4 discriminator updates per round,
  ``gen_replay_buffer_capacity`` equal to the round's 2,048 steps, ``demo_batch_size`` 1,024
  (or every demonstrated transition where 5 episodes hold fewer: imitation refuses a batch
  larger than its data), ``allow_variable_horizon`` on MountainCar, Acrobot and CartPole as
  the script sets. The total environment steps are those of the task's projection rows in
  ``bench_deep.py`` (``BUDGETS``: steps per iteration x iterations; :func:`adversarial_budget`
  keeps the 8 environments and sizes the rounds so they add up exactly, e.g. 12,000 Pendulum
  steps as 6 rounds of 8 x 250). The ``-noisy`` tasks train in the perturbed environment, as
  ``bench_deep.py``'s own GAIL does, so each is a run of its own.

Returns are normalised with the benchmark's stored references (``--out/TASK.json``, read only)
and stored in ``--out/imitation/TASK.json`` as ``{"algorithms": {"gail": {"method",
"demonstrations", "command", "runs": {seed: ...}}, ...}}``; a finished (task, algorithm,
seed) with the same method is skipped when the command runs again. A table (mean +- the 95%
Student-t half-width over seeds, per-seed values, the command of each row) is printed and
written to ``--out/imitation/table.md``.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

HERE = Path(__file__).resolve().parent
SOURCE = HERE.parent / "src"
DEFAULT_PYTHON = "/work/venvs/imitation/bin/python"
ALGORITHMS = ("bc", "gail", "airl")
#: The classic-control tasks of ``bench_deep.py`` (imitation's pinned stack runs these).
CLASSIC_TASKS = ("pendulum", "mountaincar", "acrobot", "mountaincar-noisy", "acrobot-noisy")
DEFAULT_TASKS = CLASSIC_TASKS
DEFAULTS: dict[str, Any] = {
    "seeds": [0, 1, 2],
    "demonstrations": 5,
    "epochs": 30,
    "episodes": 10,
    "steps": None,
}

#: imitation 1.0.1's ``train_adversarial`` settings for its classic-control named configs (its
#: defaults, with SB3's PPO defaults replaced by the ``rl`` ingredient's).
ADVERSARIAL: dict[str, Any] = {
    "n_envs": 8,
    "round_steps": 2048,
    "ppo": {"learning_rate": 3e-4, "batch_size": 64, "n_epochs": 10, "ent_coef": 0.0},
    "demo_batch_size": 1024,
    "n_disc_updates_per_round": 4,
}
#: The environments whose named configs set ``allow_variable_horizon`` (episodes can terminate).
VARIABLE_HORIZON = ("Acrobot-v1", "MountainCar-v0", "CartPole-v1")


@dataclass(frozen=True)
class AdversarialBudget:
    """A GAIL/AIRL run's environment steps: ``rounds`` rounds of ``n_envs x n_steps``."""

    total: int
    n_envs: int
    n_steps: int

    def __post_init__(self) -> None:
        if self.n_envs < 1 or self.n_steps < 1 or self.total % (self.n_envs * self.n_steps):
            raise ValueError(
                f"{self}: the total must be a positive multiple of n_envs x n_steps, so that "
                "imitation's rounds spend exactly it"
            )

    @property
    def rounds(self) -> int:
        """Generator rounds: ``total / (n_envs n_steps)``."""
        return self.total // (self.n_envs * self.n_steps)


def adversarial_budget(
    total: int, n_envs: int = ADVERSARIAL["n_envs"], round_steps: int = ADVERSARIAL["round_steps"]
) -> AdversarialBudget:
    """The rounds nearest ``round_steps`` steps each that spend exactly ``total`` steps.

    ``n_envs`` stays; the rounds' count is the one nearest ``total / round_steps`` (at least 1)
    for which ``total`` divides into that many rounds of ``n_envs`` equal rollouts.

    Raises:
        ValueError: when ``total`` is not a positive multiple of ``n_envs``.
    """
    if total < 1 or n_envs < 1 or total % n_envs:
        raise ValueError(
            f"{total} environment steps do not split over {n_envs} environments: give a total "
            f"that is a positive multiple of {n_envs}"
        )
    target = max(round(total / round_steps), 1)
    rounds = min(
        (r for r in range(1, total // n_envs + 1) if (total // n_envs) % r == 0),
        key=lambda r: (abs(r - target), r),
    )
    return AdversarialBudget(total, n_envs, total // (n_envs * rounds))


def demo_batch_size(transitions: int, documented: int = ADVERSARIAL["demo_batch_size"]) -> int:
    """The documented demonstration batch of imitation, or every transition where fewer."""
    if transitions < 1:
        raise ValueError("the demonstrations hold no transition: record at least one step")
    return min(documented, transitions)


def method_name(algorithm: str, epochs: int, steps: int) -> str:
    """The stored ``method`` of one algorithm's runs (it names the settings they depend on)."""
    if algorithm == "bc":
        return f"imitation 1.0.1 BC ({epochs} epochs)"
    return f"imitation 1.0.1 {algorithm.upper()} (PPO generator, {steps:,} environment steps)"


def command_line(task: str, algorithm: str, options: dict[str, Any]) -> str:
    """The command that reproduces one row (options that differ from :data:`DEFAULTS` shown)."""
    words = ["python benchmarks/imitation_reference.py", f"--tasks {task}"]
    words.append(f"--algorithms {algorithm}")
    for name, default in DEFAULTS.items():
        value = options.get(name, default)
        if (name == "epochs" and algorithm != "bc") or (name == "steps" and algorithm == "bc"):
            continue
        if value != default:
            shown = " ".join(map(str, value)) if isinstance(value, list) else str(value)
            words.append(f"--{name} {shown}")
    return " ".join(words)


# --- imitation's side (runs in its virtualenv) --------------------------------------------


def imitation_side(folder: Path) -> None:
    """Run inside imitation's virtualenv: train one learner on ``folder/demos.npz``, evaluate."""
    import gymnasium as gym
    import numpy as np
    import torch
    from imitation.data import serialize

    sys.path.insert(0, str(SOURCE))
    from apprenticeship.envs.perturbations import ExecutionNoise, StartBounds

    if not hasattr(np, "float_"):
        # gymnasium 0.29's Acrobot integrates with ``np.float_``, an alias of ``np.float64``
        # that NumPy 2 (in imitation's virtualenv) removed: the same dtype, restored
        setattr(np, "float_", np.float64)  # noqa: B010 - the name NumPy 2 removed
    spec = json.loads((folder / "spec.json").read_text())
    torch.set_num_threads(1)
    torch.manual_seed(spec["seed"])
    trajectories = serialize.load(folder / "demos.npz")

    def perturb(env: Any, index: int = 0) -> Any:
        if spec["start_bounds"] is not None:
            env = StartBounds(env, *spec["start_bounds"])
        if spec["execution_noise"] > 0:
            env = ExecutionNoise(env, spec["execution_noise"], seed=100 * spec["seed"] + index)
        return env

    env = perturb(gym.make(spec["env_id"], max_episode_steps=spec["horizon"]))
    start = time.perf_counter()
    if spec["algorithm"] == "bc":
        policy, steps = train_bc(spec, trajectories, env), 0
    else:
        policy, steps = train_adversarial(spec, trajectories, perturb)
    seconds = time.perf_counter() - start
    returns = []
    for episode in range(spec["episodes"]):
        observation, _ = env.reset(seed=spec["evaluation_seed"] + episode)
        total, done = 0.0, False
        while not done:
            action, _ = policy.predict(observation, deterministic=True)
            observation, reward, terminated, truncated, _ = env.step(action)
            total += float(reward)
            done = terminated or truncated
        returns.append(total)
    measured = {"mean_return": float(np.mean(returns)), "returns": returns}
    print(json.dumps({**measured, "environment_steps": steps, "seconds": seconds}))


def train_bc(spec: dict[str, Any], trajectories: Any, env: Any) -> Any:
    """BC of imitation with its defaults for ``spec["epochs"]`` epochs; its policy."""
    import numpy as np
    from imitation.algorithms import bc

    trainer = bc.BC(
        observation_space=env.observation_space,
        action_space=env.action_space,
        demonstrations=trajectories,
        rng=np.random.default_rng(spec["seed"]),
    )
    trainer.train(n_epochs=spec["epochs"], progress_bar=False)
    return trainer.policy


def train_adversarial(spec: dict[str, Any], trajectories: Any, perturb: Any) -> tuple[Any, int]:
    """GAIL or AIRL with :data:`ADVERSARIAL`'s settings; the generator's policy and steps."""
    import numpy as np
    from imitation.algorithms.adversarial.airl import AIRL
    from imitation.algorithms.adversarial.gail import GAIL
    from imitation.rewards.reward_nets import (
        BasicRewardNet,
        BasicShapedRewardNet,
        NormalizedRewardNet,
    )
    from imitation.util.networks import RunningNorm
    from imitation.util.util import make_vec_env
    from stable_baselines3 import PPO

    budget = AdversarialBudget(spec["total_steps"], spec["n_envs"], spec["n_steps"])
    venv = make_vec_env(
        spec["env_id"],
        rng=np.random.default_rng(spec["seed"]),
        n_envs=budget.n_envs,
        max_episode_steps=spec["horizon"],
        post_wrappers=[perturb],
    )
    learner = PPO("MlpPolicy", venv, n_steps=budget.n_steps, seed=spec["seed"], **spec["ppo"])
    net_class = BasicRewardNet if spec["algorithm"] == "gail" else BasicShapedRewardNet
    reward_net = NormalizedRewardNet(
        net_class(venv.observation_space, venv.action_space, normalize_input_layer=RunningNorm),
        RunningNorm,
    )
    trainer_class = GAIL if spec["algorithm"] == "gail" else AIRL
    trainer = trainer_class(
        demonstrations=trajectories,
        demo_batch_size=spec["demo_batch_size"],
        gen_replay_buffer_capacity=budget.n_envs * budget.n_steps,
        n_disc_updates_per_round=spec["n_disc_updates_per_round"],
        venv=venv,
        gen_algo=learner,
        reward_net=reward_net,
        allow_variable_horizon=spec["env_id"] in VARIABLE_HORIZON,
    )
    trainer.train(budget.total)
    return learner.policy, int(learner.num_timesteps)


# --- this repository's side ----------------------------------------------------------------


def load_results(path: Path) -> dict[str, Any]:
    """``path``'s entries by algorithm; a file in the earlier BC-only layout is its ``bc``.

    The file holds ``{"algorithms": {algorithm: entry}}``.
    """
    if not path.exists():
        return {}
    stored = json.loads(path.read_text())
    return {"bc": stored} if "method" in stored else dict(stored["algorithms"])


def save_run(path: Path, algorithm: str, entry: dict[str, Any], seed: int, run: Any) -> None:
    """Add one seed's run to ``path`` (re-read first, replaced atomically)."""
    stored = load_results(path)
    previous = stored.get(algorithm, {})
    runs = previous.get("runs", {}) if previous.get("method") == entry["method"] else {}
    stored[algorithm] = {**entry, "runs": {**runs, str(seed): run}}
    temporary = path.with_name(f".{path.stem}.{os.getpid()}.json")
    temporary.write_text(json.dumps({"algorithms": stored}, indent=1))
    temporary.replace(path)


def table(results: dict[str, dict[str, Any]]) -> str:
    """The markdown table of stored results (task -> algorithm -> entry), one row per entry."""
    from apprenticeship.experiments.report import confidence_interval, format_interval

    lines = [
        "| task | method | demos | env steps | normalised return (per seed) | train s | command |",
        "|---|---|---|---|---|---|---|",
    ]
    for task, entries in results.items():
        for algorithm in [a for a in ALGORITHMS if a in entries]:
            entry = entries[algorithm]
            seeds = sorted(entry["runs"], key=int)
            values = [entry["runs"][s]["normalised"] for s in seeds]
            shown = ", ".join(f"{s}: {v:.2f}" for s, v in zip(seeds, values, strict=True))
            interval = format_interval(confidence_interval(values), 2)
            steps = entry["runs"][seeds[0]].get("environment_steps", 0) if seeds else 0
            wall = [entry["runs"][s].get("seconds") for s in seeds]
            wall_shown = "/".join("?" if w is None else f"{w:.0f}" for w in wall)
            command = entry.get("command") or command_line(task, algorithm, {})
            lines.append(
                f"| {task} | {entry['method']} | {entry['demonstrations']} | {steps:,} "
                f"| {interval} ({shown}) | {wall_shown} | `{command}` |"
            )
    return "\n".join(lines)


def run_one(args: argparse.Namespace, task: Any, algorithm: str, seed: int) -> dict[str, Any]:
    """One (task, algorithm, seed) in imitation's virtualenv: its measured returns."""
    import bench_deep
    from apprenticeship.data.interop import save_imitation_npz

    demos = bench_deep.demonstrations(task, args.demonstrations, seed)
    budget = adversarial_budget(args.steps or task.budget.total)
    spec = {
        "algorithm": algorithm,
        "env_id": task.env_id,
        "horizon": task.horizon,
        "execution_noise": task.execution_noise,
        "start_bounds": task.start_bounds,
        "seed": seed,
        "epochs": args.epochs,
        "episodes": args.episodes,
        "evaluation_seed": bench_deep.Settings.evaluation_seed(seed),
        "total_steps": budget.total,
        "n_envs": budget.n_envs,
        "n_steps": budget.n_steps,
        "ppo": ADVERSARIAL["ppo"],
        "demo_batch_size": demo_batch_size(int(demos.lengths.sum())),
        "n_disc_updates_per_round": ADVERSARIAL["n_disc_updates_per_round"],
    }
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        save_imitation_npz(demos, folder / "demos.npz")
        (folder / "spec.json").write_text(json.dumps(spec))
        done = subprocess.run(
            [args.imitation_python, __file__, "--imitation-side", str(folder)],
            capture_output=True,
            text=True,
        )
    if done.returncode != 0:
        raise SystemExit(f"{task.name} {algorithm} seed {seed} failed:\n{done.stderr[-3000:]}")
    measured: dict[str, Any] = json.loads(done.stdout.strip().splitlines()[-1])
    if algorithm != "bc":
        measured["demo_batch_size"] = spec["demo_batch_size"]
        measured["rounds"] = budget.rounds
    return measured


def main(argv: list[str] | None = None) -> None:
    """Parse the command line, run imitation's learners on every task and seed, print the table."""
    parser = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    parser.add_argument("--tasks", nargs="+", default=list(DEFAULT_TASKS), choices=CLASSIC_TASKS)
    parser.add_argument("--algorithms", nargs="+", default=list(ALGORITHMS), choices=ALGORITHMS)
    parser.add_argument("--seeds", nargs="+", type=int, default=DEFAULTS["seeds"])
    parser.add_argument("--demonstrations", type=int, default=DEFAULTS["demonstrations"])
    parser.add_argument("--epochs", type=int, default=DEFAULTS["epochs"], help="BC's epochs")
    parser.add_argument("--episodes", type=int, default=DEFAULTS["episodes"])
    parser.add_argument(
        "--steps",
        type=int,
        help="GAIL's and AIRL's environment steps (the task's projection budget in bench_deep)",
    )
    parser.add_argument("--imitation-python", default=DEFAULT_PYTHON)
    parser.add_argument("--out", type=Path, default=HERE / "results" / "deep")
    parser.add_argument("--report-only", action="store_true", help="print the stored table")
    parser.add_argument("--imitation-side", type=Path, help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.imitation_side is not None:
        imitation_side(args.imitation_side)
        return

    sys.path.insert(0, str(HERE))
    import bench_deep

    out = args.out / "imitation"
    tasks = bench_deep.make_tasks()
    options = {name: getattr(args, name) for name in DEFAULTS}
    for name in [] if args.report_only else args.tasks:
        task = tasks[name]
        references = bench_deep.load_store(args.out, name).get("reference", {})
        for algorithm in args.algorithms:
            steps = 0 if algorithm == "bc" else args.steps or task.budget.total
            entry = {
                "method": method_name(algorithm, args.epochs, steps),
                "demonstrations": args.demonstrations,
                "command": command_line(name, algorithm, options),
            }
            for seed in args.seeds:
                if str(seed) not in references:
                    raise SystemExit(f"no stored reference for {name} seed {seed}: run bench_deep")
                stored = load_results(out / f"{name}.json").get(algorithm, {})
                if stored.get("method") == entry["method"] and str(seed) in stored["runs"]:
                    continue
                measured = run_one(args, task, algorithm, seed)
                reference = references[str(seed)]
                measured["normalised"] = bench_deep.normalised_return(
                    measured["mean_return"], reference["expert_return"], reference["random_return"]
                )
                out.mkdir(parents=True, exist_ok=True)
                save_run(out / f"{name}.json", algorithm, entry, seed, measured)
                print(
                    f"{name} {algorithm} seed {seed}: {measured['normalised']:.3f} "
                    f"({measured['seconds']:.0f} s)",
                    flush=True,
                )
    results = {
        name: load_results(out / f"{name}.json")
        for name in CLASSIC_TASKS
        if (out / f"{name}.json").exists()
    }
    text = table(results)
    print(text)
    if results:
        (out / "table.md").write_text(text + "\n")


if __name__ == "__main__":
    main()
