"""``apprenticeship record ENV_ID --expert EXPERT``: demonstrations from a scripted or SB3 expert.

Episodes are recorded with :func:`apprenticeship.envs.rollouts.record_demonstrations` and saved
with :func:`apprenticeship.data.demonstrations.save_demonstrations` (one atomic write).
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import TYPE_CHECKING

from apprenticeship.cli.common import add_json_option, add_seed_option, print_summary, writable_file

if TYPE_CHECKING:
    from apprenticeship.cli.common import Commands

_DESCRIPTION = """\
Record demonstrations of EXPERT in the Gymnasium environment ENV_ID and save them in the
library's .npz format (for `learn --env ENV_ID --demos FILE`). EXPERT is a scripted controller
by name (cartpole-balance, mountaincar-energy, acrobot-energy, pendulum-energy) or the path of
a stable-baselines3 model zip (as rl-zoo3 publishes them). A model zip is loaded with SB3's own
PPO/SAC/DQN.load, which unpickles parts of it and can run any code the file holds: pointing
--expert at a zip means you trust that file.
"""


def add_commands(commands: Commands) -> None:
    """Add ``record``."""
    record = commands.add_parser(
        "record",
        help="record expert demonstrations in a Gymnasium environment",
        description=_DESCRIPTION,
    )
    record.add_argument("env", metavar="ENV_ID", help="a registered Gymnasium id (CartPole-v1)")
    record.add_argument(
        "--expert",
        required=True,
        help="a scripted expert's name, or the path of an SB3 model zip you trust (it is "
        "unpickled)",
    )
    record.add_argument(
        "--algo",
        choices=["ppo", "sac", "dqn"],
        help="the SB3 algorithm of a model zip (default: read from the zip's JSON data)",
    )
    record.add_argument("--episodes", type=int, default=10, help="episodes to record (10)")
    record.add_argument("--out", required=True, metavar="FILE", help="the .npz file to write")
    record.add_argument("--max-steps", type=int, help="cut each episode after T steps")
    add_seed_option(record, default=0, help="episode i is reset with seed S + i (0)")
    add_json_option(record)
    record.set_defaults(handler=run_record)


def run_record(args: argparse.Namespace) -> int:
    """``apprenticeship record``: record, save, print the episodes' returns."""
    import gymnasium
    import numpy as np

    import apprenticeship.envs  # noqa: F401 - registers the package's environments
    from apprenticeship.data.demonstrations import save_demonstrations
    from apprenticeship.envs.experts import SCRIPTED_EXPERTS, load_sb3_expert, scripted_expert
    from apprenticeship.envs.rollouts import record_demonstrations

    out = writable_file(args.out, "--out")
    if args.episodes < 1 or (args.max_steps is not None and args.max_steps < 1):
        raise ValueError("--episodes and --max-steps must be positive integers")
    try:
        env = gymnasium.make(args.env)
    except gymnasium.error.Error as error:
        raise ValueError(
            f"--env {args.env} is not a registered Gymnasium environment ({error}); check the id"
        ) from None
    if args.expert in SCRIPTED_EXPERTS:
        policy = scripted_expert(args.expert, args.env)
        kind = "scripted"
    elif Path(args.expert).is_file():
        policy = load_sb3_expert(args.expert, args.algo)
        kind = "sb3"
    else:
        raise ValueError(
            f"--expert {args.expert} is neither a scripted expert "
            f"({', '.join(SCRIPTED_EXPERTS)}) nor an existing model zip; check the name or path"
        )
    try:
        demonstrations = record_demonstrations(
            env,
            policy,
            args.episodes,
            seed=args.seed,
            max_steps=args.max_steps,
            metadata={"environment": args.env, "expert": args.expert, "expert_kind": kind,
                      "seed": args.seed},
        )  # fmt: skip
    finally:
        env.close()
    save_demonstrations(demonstrations, out)
    returns = [float(np.sum(t.rewards)) for t in demonstrations if t.rewards is not None]
    summary = {
        "environment": args.env,
        "expert": args.expert,
        "episodes": len(demonstrations),
        "transitions": demonstrations.n_transitions,
        "mean_return": float(np.mean(returns)),
        "returns": returns,
        "out": str(out),
    }
    text = (
        f"{args.env}: {len(demonstrations)} episodes, {demonstrations.n_transitions} steps of "
        f"{args.expert}; return {np.mean(returns):.2f} (min {min(returns):.2f}, max "
        f"{max(returns):.2f}); wrote {out}"
    )
    return print_summary(summary, text, as_json=args.json)
