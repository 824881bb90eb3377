"""The driving-style experiment on highway-env's highway-fast-v0, learned with projection.

``python benchmarks/bench_highway_env.py [--iterations 4] [--timesteps 6000] [--styles nice ...]
[--learner ppo --pretrain]``; ``--merge DIR ... --out OUT`` merges finished runs' summaries into
one table.

Runs :func:`~apprenticeship.experiments.reproductions.driving_styles.reproduce_driving_styles`
(one style at a time, resumable from ``--out/cells.jsonl``: a finished style is kept, a killed
one continues from its last finished iteration, saved in ``--out/checkpoints/``; one line per
iteration on standard error), writes ``--out/summary.json`` and ``--out/table.md`` (the
Table-1-style comparison) and a GIF per learned style in ``--gifs``. Needs the ``highway``,
``deep`` and ``plots`` extras. Run it niced on a shared machine; the learner uses one torch thread.

The defaults: 5 demonstrations per style; DQN, warm, its replay buffer relabelled
for every new ``w``, 4 x 6,000 steps per style (16-24 minutes per style on a shared 2-core
machine); every policy measured on the same 16 evaluation episodes; behavioural cloning from
1 and 5 demonstrations beside it. Measured (seed 0, normalised mixture / nearest;
``docs/measurements/highway_env_styles.md``): right-lane 1.03 / 1.04, nice 0.74 / 0.72, tailgating
0.76 / 0.86, each above cloning (0.24-0.49). Levers: 2x steps per response (4 x 3,000 gave
nice 0.58 / 0.60, tailgating 0.57 / 0.61); two gradient steps per decision
(``--learner-setting gradient_steps=2``, 4 x 3,000, nice only) 0.70 / 0.67; the relabelled
buffer and a fourth iteration lifted nice from 0.34 / 0.16 (DQN, buffer emptied per ``w``,
3 x 3,000); PPO with a BC-pretrained actor (``--learner ppo --pretrain``, 3 x 2,048) stayed
at 0.28 / 0.25 (the clone generalises poorly from 5 episodes: 47% of held-out actions);
highway-env's pandas observation, replaced by the same arithmetic in numpy, was 41% of a
step (39.1 -> 22.5 ms of CPU). The longer runs (``--iterations 10 --evaluation-episodes 50
--return-episodes 100``, about 70 minutes per style on one core): nice from 50
demonstrations 1.00 (0.98 after 4 iterations), tailgating from 200 1.03 (0.95 after 6),
above cloning from the same demonstrations (0.91, 1.00); with ``--seed 1`` (other
demonstrations) nice 1.04 and tailgating 0.92 (cloning 0.87, 0.93).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path
from typing import Any

from apprenticeship.experiments.reproductions.driving_style_table import (
    format_table,
    merge_summaries,
)
from apprenticeship.experiments.reproductions.driving_styles import reproduce_driving_styles

ROOT = Path(__file__).resolve().parents[1]


def main() -> None:
    """Parse the command line and run (or merge) the driving-style experiment."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=ROOT / "benchmarks/results/highway_env")
    parser.add_argument("--gifs", type=Path, default=ROOT / "docs/figures/highway_env")
    parser.add_argument("--iterations", type=int, default=4)
    parser.add_argument("--timesteps", type=int, default=6_000)
    parser.add_argument("--episodes", type=int, default=5)
    parser.add_argument("--evaluation-episodes", type=int, default=10)
    parser.add_argument("--return-episodes", type=int, default=16)
    parser.add_argument("--learner", choices=("dqn", "ppo"), default="dqn")
    parser.add_argument("--pretrain", action="store_true", help="BC-pretrained policy (pi_0)")
    parser.add_argument("--bc-epochs", type=int, default=300)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument(
        "--replay-demonstrations",
        action="store_true",
        help="DQN: the demonstrated transitions also go into the replay buffer",
    )
    parser.add_argument("--styles", nargs="+")
    parser.add_argument(
        "--learner-setting",
        action="append",
        default=[],
        metavar="KEY=JSON",
        help="replace one of the learner's settings, e.g. gradient_steps=2 (repeatable)",
    )
    parser.add_argument(
        "--merge",
        nargs="+",
        type=Path,
        metavar="DIR",
        help="run nothing: merge the summaries of these --out directories (each style once) "
        "into --out/summary.json and --out/table.md",
    )
    args = parser.parse_args()
    if args.merge:
        summaries = []
        for directory in args.merge:
            path = directory / "summary.json"
            if not path.is_file():
                parser.error(f"--merge {directory}: no summary.json there (run that --out first)")
            summaries.append(json.loads(path.read_text()))
        write_report(args.out, merge_summaries(summaries))
        return
    overrides = {}
    for setting in args.learner_setting:
        key, sep, value = setting.partition("=")
        try:
            overrides[key] = json.loads(value)
        except json.JSONDecodeError:
            sep = ""
        if not sep:
            parser.error(f"--learner-setting {setting!r}: write KEY=JSON, e.g. gradient_steps=2")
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
        learner_overrides=overrides,
        replay_demonstrations=args.replay_demonstrations,
        progress=False,
        report=lambda line: print(line, file=sys.stderr, flush=True),
    )
    summary["load_average"] = list(os.getloadavg())
    write_report(args.out, summary)


def write_report(out: Path, summary: dict[str, Any]) -> None:
    """Write ``out/summary.json`` and ``out/table.md``, and print the table."""
    out.mkdir(parents=True, exist_ok=True)
    (out / "summary.json").write_text(json.dumps(summary, indent=1) + "\n")
    table = format_table(summary)
    (out / "table.md").write_text(table + "\n")
    print(table)


if __name__ == "__main__":
    main()
