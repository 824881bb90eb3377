"""``apprenticeship evaluate DIR`` and ``apprenticeship export DIR``: use a saved deep run.

Both read only what ``learn --env ENV_ID --out DIR`` committed (no pickle, none of the original
command's flags): :func:`apprenticeship.experiments.deep_run.load_deep_run`.
"""

from __future__ import annotations

import argparse
from typing import TYPE_CHECKING, Any

from apprenticeship.cli.common import add_json_option, add_seed_option, print_summary, writable_file

if TYPE_CHECKING:
    from apprenticeship.cli.common import Commands
    from apprenticeship.experiments.evaluate_run import PolicyReturn

_EVALUATE = """\
Run a deep run saved by `learn --env ENV_ID --out DIR` on the environment's own reward (which
the learner never saw): every component's return and the mixture's (the mixture weights times
the components' returns: what drawing one component per episode gives in expectation), beside
uniformly random actions, with 95% intervals; normalised against random actions (0) and the
demonstrations' returns (1) where the demonstrations file had rewards.
"""

_EXPORT = """\
Write one component of a deep run saved by `learn --env ENV_ID --out DIR` as a
stable-baselines3 model.zip (SB3's own save: PPO.load / SAC.load / DQN.load read it, and
unpickle parts of it; this library never reads it back). Components trained behind observation
normalisation are refused: a model.zip cannot carry the statistics.
"""


def add_commands(commands: Commands) -> None:
    """Add ``evaluate`` and ``export``."""
    evaluate = commands.add_parser(
        "evaluate",
        help="a saved deep run's mixture and components on the environment's own reward",
        description=_EVALUATE,
    )
    evaluate.add_argument("run", metavar="DIR", help="the --out directory of a deep learn run")
    evaluate.add_argument(
        "--episodes", type=int, default=20, help="episodes per component and for random (20)"
    )
    add_seed_option(evaluate, default=0, help="episode i is reset with seed S + i (0)")
    evaluate.add_argument("--gif", metavar="FILE", help="also record one mixture episode as a GIF")
    add_json_option(evaluate)
    evaluate.set_defaults(handler=run_evaluate)
    export = commands.add_parser(
        "export",
        help="one component of a saved deep run as a stable-baselines3 model.zip",
        description=_EXPORT,
    )
    export.add_argument("run", metavar="DIR", help="the --out directory of a deep learn run")
    export.add_argument(
        "--component",
        type=int,
        help="which policy: 0 is pi_0 (default: the one of largest mixture weight)",
    )
    export.add_argument("--out", required=True, metavar="FILE", help="the model.zip to write")
    add_json_option(export)
    export.set_defaults(handler=run_export)


def _line(item: PolicyReturn) -> str:
    low, high = item.interval
    text = f"{item.name:>16}: {item.mean:10.3f}  [{low:.3f}, {high:.3f}]"
    if item.normalised is not None and item.normalised_interval is not None:
        n_low, n_high = item.normalised_interval
        text += f"   normalised {item.normalised:6.3f}  [{n_low:.3f}, {n_high:.3f}]"
    if item.weight is not None and item.name != "mixture":
        text += f"   weight {item.weight:.3f}"
    return text


def run_evaluate(args: argparse.Namespace) -> int:
    """``apprenticeship evaluate``: load, run every component, print the table."""
    from dataclasses import asdict

    from apprenticeship.experiments.deep_run import load_deep_run
    from apprenticeship.experiments.evaluate_run import evaluate_deep_run, record_gif

    gif = writable_file(args.gif, "--gif") if args.gif else None
    run = load_deep_run(args.run)
    evaluation = evaluate_deep_run(run, episodes=args.episodes, seed=args.seed)
    summary: dict[str, Any] = asdict(evaluation)
    lines = [
        f"{evaluation.environment}: {evaluation.note}; {evaluation.episodes} episodes each "
        f"(seeds {args.seed}..{args.seed + args.episodes - 1}), mean and 95% interval",
        _line(evaluation.mixture),
        *(_line(item) for item in evaluation.components),
        _line(evaluation.random),
    ]
    if evaluation.demonstrations is not None:
        lines.append(_line(evaluation.demonstrations))
    else:
        lines.append("(the demonstrations file has no rewards: no normalised returns)")
    if gif is not None:
        component = record_gif(run, gif, seed=args.seed)
        summary["gif"], summary["gif_component"] = str(gif), component
        lines.append(f"wrote {gif} (one mixture episode, drawn component pi_{component})")
    return print_summary(summary, "\n".join(lines), as_json=args.json)


def run_export(args: argparse.Namespace) -> int:
    """``apprenticeship export``: one component as an SB3 model.zip."""
    from apprenticeship.experiments.deep_run import load_deep_run
    from apprenticeship.experiments.export_run import export_component

    out = writable_file(args.out, "--out")
    run = load_deep_run(args.run)
    index = export_component(run, out, component=args.component)
    summary = {"run": args.run, "component": index, "learner": run.description.learner,
               "out": str(out)}  # fmt: skip
    text = f"wrote {out}: pi_{index} of {args.run} as an SB3 {run.description.learner.upper()}"
    return print_summary(summary, text, as_json=args.json)
