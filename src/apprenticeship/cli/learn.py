"""``apprenticeship learn``: one command, one engine per kind of environment.

``--env`` picks the engine: a tabular task (``gridworld``, ``random``, ``frozenlake``; with a
known true reward, :mod:`apprenticeship.cli.tabular`) or a Gymnasium id (recorded
demonstrations and the deep inner loop, :mod:`apprenticeship.cli.deep`). Each kind has its own
option group; an option of the other kind given with a value other than its default is refused
before any work starts, rather than ignored. The Gymnasium group's inner-loop options are
generated from :class:`~apprenticeship.inner_loops.sb3_settings.StableBaselinesSettings`
(:mod:`apprenticeship.cli.options`).
"""

from __future__ import annotations

import argparse
from typing import TYPE_CHECKING, Any

from apprenticeship.cli import deep, tabular
from apprenticeship.cli.common import (
    TABULAR_ENVIRONMENTS,
    DeprecatedAlias,
    add_json_option,
    add_seed_option,
    algorithm_name,
    key_json,
)
from apprenticeship.cli.options import add_settings_options, changed_settings
from apprenticeship.features import PRODUCT_FEATURE_LIMIT

if TYPE_CHECKING:
    from apprenticeship.cli.common import Commands

#: ``--max-iterations`` when it is not given: on a tabular task, and on a Gymnasium
#: environment (ten iterations of the default budget are 100,000 environment steps).
TABULAR_MAX_ITERATIONS, GYMNASIUM_MAX_ITERATIONS = 30, 10

#: The tabular tasks' options: destination, flags and ``add_argument``'s keywords.
TABULAR_OPTIONS: tuple[tuple[str, tuple[str, ...], dict[str, Any]], ...] = (
    ("size", ("--size",), {"type": int, "default": 128, "help": "gridworld side (128)"}),
    ("macrocell", ("--macrocell",), {"type": int, "default": 16, "help": "macrocell side (16)"}),
    ("states", ("--states",), {"type": int, "default": 500, "help": "random MDP states (500)"}),
    ("actions", ("--actions",), {"type": int, "default": 4, "help": "random MDP actions (4)"}),
    ("random_features", ("--random-features",),
     {"type": int, "default": 16, "help": "random MDP features (16)"}),
    ("demonstrations", ("--demonstrations", "-m"),
     {"type": int, "default": 100, "help": "expert trajectories m (100)"}),
    ("task_horizon", ("--horizon",),
     {"type": int, "default": None,
      "help": "override the demonstrations' horizon (Gymnasium runs: --mu-horizon)"}),
)  # fmt: skip

#: The Gymnasium environments' options besides the generated inner-loop settings.
GYMNASIUM_OPTIONS: tuple[tuple[str, tuple[str, ...], dict[str, Any]], ...] = (
    ("demos", ("--demos",), {
        "metavar": "FILE", "default": None,
        "help": "expert demonstrations: our .npz (apprenticeship record), imitation's .npz or a "
        "local Minari dataset directory"}),
    ("demos_format", ("--demos-format",), {
        "choices": ["auto", "ours", "imitation", "minari"], "default": "auto",
        "help": "the format of --demos (default: told from its contents)"}),
    ("features", ("--features",), {
        "metavar": "SPEC", "default": deep.FEATURES_DEFAULT,
        "help": "the reward's features: auto (default: onehot on a Discrete observation, "
        "rbf:5 on a Box of up to 3 numbers, rbf-each:5 beyond, where rbf:5 would exceed "
        f"{PRODUCT_FEATURE_LIMIT} features: too many to estimate and match from a few "
        "demonstrations in about ten iterations; the choice is printed), onehot, rbf[:N] (N "
        "Gaussian centres per dimension, N^d features), rbf-each[:N] (N centres along each "
        "dimension, N*d features), tile[:TILINGS:TILES] or a named set (cartpole, acrobot, "
        "mountaincar, pendulum)"}),
    ("feature_range", ("--feature-range",), {
        "metavar": "RANGE", "default": None,
        "help": "rbf/rbf-each/tile range: LOW:HIGH for every dimension, L1:H1,L2:H2,... or a "
        "JSON list of [low, high] pairs (inf leaves a bound open); dimensions still unbounded "
        "take their range from the demonstrations (min/max plus a 5%% margin); write "
        "--feature-range=-1:1 when RANGE starts with a minus sign"}),
    ("stop_within_noise", ("--stop-within-noise",), {
        "type": float, "default": deep.STOP_WITHIN_NOISE, "metavar": "Z",
        "help": "also stop once the margin is within Z standard errors of --scaled-eps (1.96: "
        "its 95%% interval reaches eps; the errors of mu_E and of the Monte Carlo mu; later "
        "w's would point along that noise; 0: only t <= eps)"}),
    ("stop_not_improving", ("--stop-not-improving",), {
        "type": int, "default": deep.STOP_NOT_IMPROVING, "metavar": "K",
        "help": "warn (naming the likely fixes) and stop once K iterations have not lowered the "
        "best margin by 1%% (3; 0: never)"}),
    ("learner_setting", ("--learner-setting",), {
        "action": "append", "default": [], "type": key_json, "metavar": "KEY=JSON",
        "help": "one keyword of the SB3 learner's constructor, e.g. learning_rate=0.001 or "
        "'policy_kwargs={\"net_arch\": [64, 64]}' (repeatable; over --learner-kwargs)"}),
)  # fmt: skip


def add_commands(commands: Commands) -> None:
    """Add ``learn``."""
    learn = commands.add_parser(
        "learn",
        help="apprenticeship learning on a tabular task or a Gymnasium environment from "
        "demonstrations",
        description="Plan an expert for a true reward, sample m demonstrations, estimate mu_E, "
        "run projection or max-margin with exact planning, and measure the result; or, on a "
        "Gymnasium environment, learn from recorded demonstrations with a deep inner loop.",
    )
    learn.add_argument(
        "--env",
        default="gridworld",
        help="gridworld (default), random or frozenlake (tabular, with a known true reward), or "
        "a Gymnasium id (needs --demos; deep inner loop)",
    )
    tabular_group = learn.add_argument_group("tabular tasks (gridworld, random, frozenlake)")
    for dest, flags, keywords in TABULAR_OPTIONS:
        tabular_group.add_argument(*flags, dest=dest, **keywords)
    gymnasium_group = learn.add_argument_group("Gymnasium environments (the deep extra)")
    for dest, flags, keywords in GYMNASIUM_OPTIONS:
        gymnasium_group.add_argument(*flags, dest=dest, **keywords)
    add_settings_options(gymnasium_group)
    learn.add_argument("--gamma", type=float, default=0.99, help="discount (0.99)")
    learn.add_argument(
        "--algorithm",
        type=algorithm_name,
        choices=["projection", "max-margin", "gail"],
        default="projection",
        help="outer loop (projection); gail only for Gymnasium environments",
    )
    learn.add_argument(
        "--scaled-eps",
        type=float,
        default=0.01,
        metavar="EPS",
        help="stop at (1 - gamma) t <= EPS: a tolerance on the (1 - gamma)-scaled axis, "
        "(1 - gamma) times eps in units of mu; also sets the horizon (0.01)",
    )
    learn.add_argument("--eps", dest="scaled_eps", type=float, action=DeprecatedAlias,
                       replacement="--scaled-eps")  # fmt: skip
    learn.add_argument(
        "--max-iterations",
        type=int,
        default=None,
        help="cap (30 on a tabular task; 10 on a Gymnasium environment, where the noise and "
        "not-improving stops usually end a run sooner)",
    )
    add_seed_option(learn, default=0, help="random seed (0)")
    learn.add_argument(
        "--out", metavar="DIR", help="save the run there after every iteration, plus plots"
    )
    learn.add_argument("--resume", action="store_true", help="continue the run in --out")
    learn.add_argument("--no-plots", action="store_true", help="no plots in --out")
    add_json_option(learn)
    learn.set_defaults(handler=run_learn)


def run_learn(args: argparse.Namespace) -> int:
    """Run ``apprenticeship learn`` on the engine of ``--env``'s kind.

    The other kind's options, given with non-default values, are refused first.
    """
    tabular_task = args.env in TABULAR_ENVIRONMENTS
    if args.max_iterations is None:
        args.max_iterations = TABULAR_MAX_ITERATIONS if tabular_task else GYMNASIUM_MAX_ITERATIONS
    if tabular_task:
        refuse_gymnasium_options(args)
        return tabular.run_tabular_learn(args)
    refuse_tabular_options(args)
    return deep.run_learn_gymnasium(args)


def _changed(
    args: argparse.Namespace, table: tuple[tuple[str, tuple[str, ...], dict[str, Any]], ...]
) -> list[str]:
    """The first flag of each option in ``table`` whose parsed value is not its default."""
    return [
        flags[0] for dest, flags, keywords in table if getattr(args, dest) != keywords["default"]
    ]


def refuse_gymnasium_options(args: argparse.Namespace) -> None:
    """Refuse, on a tabular task, the Gymnasium options given with non-default values.

    Raises:
        ValueError: naming the first such option and what to do.
    """
    if args.algorithm == "gail":
        raise ValueError("--algorithm gail needs a Gymnasium environment (--env ENV_ID --demos)")
    if args.demos:
        raise ValueError(
            f"--demos is for Gymnasium environments, but --env {args.env} is a tabular task that "
            "samples its own expert demonstrations; drop --demos (set their number with -m N), "
            "or pass a Gymnasium id with --env"
        )
    changed = _changed(args, GYMNASIUM_OPTIONS) + changed_settings(args)
    if changed:
        raise ValueError(
            f"{changed[0]} applies to Gymnasium environments, but --env {args.env} is a tabular "
            f"task; drop {', '.join(changed)}, or pass a Gymnasium id with --env"
        )


def refuse_tabular_options(args: argparse.Namespace) -> None:
    """Refuse, on a Gymnasium environment, the tabular tasks' options given with non-default values.

    Raises:
        ValueError: naming the first such option and what to do.
    """
    changed = _changed(args, TABULAR_OPTIONS)
    if changed:
        raise ValueError(
            f"{changed[0]} applies to the tabular tasks ({', '.join(TABULAR_ENVIRONMENTS)}), but "
            f"--env {args.env} is a Gymnasium environment; drop {', '.join(changed)}"
        )
