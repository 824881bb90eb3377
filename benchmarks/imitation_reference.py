"""An external reference row for ``bench_deep.py``: imitation 1.0.1's behavioural cloning.

``python benchmarks/imitation_reference.py [--tasks mountaincar mountaincar-noisy] [--seeds 0 1 2]
[--imitation-python /work/venvs/imitation/bin/python]``

imitation pins gymnasium 0.29, so it runs in its own virtualenv (built as
``scripts/check_imitation_interop.py`` describes). For each task and seed this script records the
benchmark's own demonstrations (``bench_deep.demonstrations``: 5 episodes, the same reset
seeds, nominal starts), writes them in imitation's ``.npz`` layout
(:func:`apprenticeship.data.interop.save_imitation_npz`) and runs this file in imitation's
virtualenv with ``--imitation-side``: ``imitation.algorithms.bc.BC`` with its defaults (a
32-32 MLP, batch 32, Adam) trained for ``--epochs`` epochs, then its deterministic policy
evaluated on the benchmark's evaluation episodes (reset seeds ``10_000 + 100 s + i``, the
same horizon, and for the ``-noisy`` tasks the same
:class:`~apprenticeship.envs.perturbations.ExecutionNoise` and
:class:`~apprenticeship.envs.perturbations.StartBounds`, imported from this repository's
``src``: they use only Gymnasium's wrapper API, which 0.29 shares). The classic-control
dynamics and start draws are the same code in both Gymnasium versions. Returns are normalised
with the benchmark's stored references (``--out/TASK.json``) and stored in
``--out/imitation/TASK.json``; a table is printed.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Any

HERE = Path(__file__).resolve().parent
SOURCE = HERE.parent / "src"
DEFAULT_PYTHON = "/work/venvs/imitation/bin/python"


def imitation_side(folder: Path) -> None:
    """Run inside imitation's virtualenv: train BC on ``folder/demos.npz``, evaluate it."""
    import gymnasium as gym
    import numpy as np
    import torch
    from imitation.algorithms import bc
    from imitation.data import serialize

    sys.path.insert(0, str(SOURCE))
    from apprenticeship.envs.perturbations import ExecutionNoise, StartBounds

    spec = json.loads((folder / "spec.json").read_text())
    torch.manual_seed(spec["seed"])
    trajectories = serialize.load(folder / "demos.npz")

    def make() -> Any:
        env = gym.make(spec["env_id"], max_episode_steps=spec["horizon"])
        if spec["start_bounds"] is not None:
            env = StartBounds(env, *spec["start_bounds"])
        if spec["execution_noise"] > 0:
            env = ExecutionNoise(env, spec["execution_noise"])
        return env

    env = make()
    trainer = bc.BC(
        observation_space=env.observation_space,
        action_space=env.action_space,
        demonstrations=trajectories,
        rng=np.random.default_rng(spec["seed"]),
    )
    trainer.train(n_epochs=spec["epochs"], progress_bar=False)
    returns = []
    for episode in range(spec["episodes"]):
        observation, _ = env.reset(seed=spec["evaluation_seed"] + episode)
        total, done = 0.0, False
        while not done:
            action, _ = trainer.policy.predict(observation, deterministic=True)
            observation, reward, terminated, truncated, _ = env.step(action)
            total += float(reward)
            done = terminated or truncated
        returns.append(total)
    print(json.dumps({"mean_return": float(np.mean(returns)), "returns": returns}))


def main(argv: list[str] | None = None) -> None:
    """Parse the command line, run imitation's learners on every task and seed, print the table."""
    parser = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    parser.add_argument("--tasks", nargs="+", default=["mountaincar", "mountaincar-noisy"])
    parser.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2])
    parser.add_argument("--demonstrations", type=int, default=5)
    parser.add_argument("--epochs", type=int, default=30)
    parser.add_argument("--episodes", type=int, default=10)
    parser.add_argument("--imitation-python", default=DEFAULT_PYTHON)
    parser.add_argument("--out", type=Path, default=HERE / "results" / "deep")
    parser.add_argument("--imitation-side", type=Path, help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.imitation_side is not None:
        imitation_side(args.imitation_side)
        return

    sys.path.insert(0, str(HERE))
    import bench_deep
    from apprenticeship.data.interop import save_imitation_npz
    from apprenticeship.experiments.report import confidence_interval, format_interval

    tasks = bench_deep.make_tasks()
    for name in args.tasks:
        task = tasks[name]
        references = bench_deep.load_store(args.out, name).get("reference", {})
        rows = {}
        for seed in args.seeds:
            if str(seed) not in references:
                raise SystemExit(f"no stored reference for {name} seed {seed}: run bench_deep")
            demos = bench_deep.demonstrations(task, args.demonstrations, seed)
            with tempfile.TemporaryDirectory() as tmp:
                folder = Path(tmp)
                save_imitation_npz(demos, folder / "demos.npz")
                spec = {
                    "env_id": task.env_id,
                    "horizon": task.horizon,
                    "execution_noise": task.execution_noise,
                    "start_bounds": task.start_bounds,
                    "seed": seed,
                    "epochs": args.epochs,
                    "episodes": args.episodes,
                    "evaluation_seed": bench_deep.Settings.evaluation_seed(seed),
                }
                (folder / "spec.json").write_text(json.dumps(spec))
                done = subprocess.run(
                    [args.imitation_python, __file__, "--imitation-side", str(folder)],
                    capture_output=True,
                    text=True,
                    check=True,
                )
            measured = json.loads(done.stdout.strip().splitlines()[-1])
            reference = references[str(seed)]
            measured["normalised"] = bench_deep.normalised_return(
                measured["mean_return"], reference["expert_return"], reference["random_return"]
            )
            rows[str(seed)] = measured
            print(f"{name} seed {seed}: {measured['normalised']:.3f}", flush=True)
        out = args.out / "imitation"
        out.mkdir(parents=True, exist_ok=True)
        stored = {
            "method": f"imitation 1.0.1 BC ({args.epochs} epochs)",
            "demonstrations": args.demonstrations,
            "runs": rows,
        }
        (out / f"{name}.json").write_text(json.dumps(stored, indent=1))
        values = [rows[str(s)]["normalised"] for s in args.seeds]
        shown = ", ".join(f"{v:.2f}" for v in values)
        interval = format_interval(confidence_interval(values), 2)
        print(f"| {name} | imitation 1.0.1 BC | {args.demonstrations} | {interval} ({shown}) |")


if __name__ == "__main__":
    main()
