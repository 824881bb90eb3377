"""The driving-style experiment on highway-env's highway-fast-v0, learned with projection + DQN.

``python benchmarks/bench_highway_env.py [--iterations 3] [--timesteps 1500] [--styles nice ...]``

Runs :func:`~apprenticeship.experiments.reproductions.driving_styles.reproduce_driving_styles`
(one style at a time, resumable from ``--out/cells.jsonl``), writes ``--out/summary.json`` and
``--out/table.md`` (the Table-1-style comparison) and a GIF per learned style in ``--gifs``.
Needs the ``highway``, ``deep`` and ``plots`` extras. Run it niced on a shared machine; the
learner uses one torch thread.
"""

from __future__ import annotations

import argparse
import json
import os
from pathlib import Path

from apprenticeship.experiments.reproductions.driving_styles import (
    format_table,
    reproduce_driving_styles,
)

ROOT = Path(__file__).resolve().parents[1]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=ROOT / "benchmarks/results/highway_env")
    parser.add_argument("--gifs", type=Path, default=ROOT / "docs/figures/highway_env")
    parser.add_argument("--iterations", type=int, default=4)
    parser.add_argument("--timesteps", type=int, default=3_000)
    parser.add_argument("--episodes", type=int, default=5)
    parser.add_argument("--evaluation-episodes", type=int, default=10)
    parser.add_argument("--return-episodes", type=int, default=16)
    parser.add_argument("--learner", choices=("dqn", "ppo"), default="dqn")
    parser.add_argument("--pretrain", action="store_true", help="PPO only: BC-pretrained actor")
    parser.add_argument("--bc-epochs", type=int, default=300)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--styles", nargs="+")
    args = parser.parse_args()
    summary = reproduce_driving_styles(
        args.out,
        gif_dir=args.gifs,
        iterations=args.iterations,
        timesteps=args.timesteps,
        episodes=args.episodes,
        evaluation_episodes=args.evaluation_episodes,
        return_episodes=args.return_episodes,
        learner=args.learner,
        pretrain=args.pretrain,
        bc_epochs=args.bc_epochs,
        seed=args.seed,
        styles=None if args.styles is None else tuple(args.styles),
        progress=False,
    )
    summary["load_average"] = list(os.getloadavg())
    (args.out / "summary.json").write_text(json.dumps(summary, indent=1) + "\n")
    table = format_table(summary)
    (args.out / "table.md").write_text(table + "\n")
    print(table)


if __name__ == "__main__":
    main()
