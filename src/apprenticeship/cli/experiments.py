"""The experiment commands: ``plot`` (a saved run), ``reproduce gridworld|highway``, ``compare``."""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

from apprenticeship._extras import extra_available, require_extra
from apprenticeship.cli.common import (
    add_executor_options,
    add_json_option,
    add_seed_option,
    algorithm_name,
    executor_options,
    library_name,
    print_summary,
)

if TYPE_CHECKING:
    from apprenticeship.cli.common import Commands


def add_commands(commands: Commands) -> None:
    """Add ``plot``, ``reproduce`` (``gridworld``, ``highway``) and ``compare``."""
    _add_plot(commands)
    reproduce = commands.add_parser(
        "reproduce",
        help="reproduce the paper's experiments",
        description="Reproductions of Abbeel & Ng (2004).",
    )
    experiments = reproduce.add_subparsers(dest="experiment", required=True)
    _add_reproduce_gridworld(experiments)
    _add_reproduce_highway(experiments)
    _add_compare(commands)


def _add_plot(commands: Commands) -> None:
    plot = commands.add_parser(
        "plot",
        help="figures from a saved run (needs matplotlib)",
        description="Write PNG figures from a `learn --out DIR` run: margin per iteration, "
        "mu_E versus the apprentice's mu, and for gridworlds heat maps of the true and learned "
        "rewards and of the expert's and apprentice's occupancy.",
    )
    plot.add_argument("directory", help="the run directory")
    plot.set_defaults(handler=run_plot)


def run_plot(args: argparse.Namespace) -> int:
    """``apprenticeship plot DIR``: print the path of each figure written."""
    require_extra("matplotlib", "apprenticeship plot")  # before reading the run
    from apprenticeship.experiments.learn import plot_run

    for path in plot_run(Path(args.directory)):
        print(path)
    return 0


def _add_reproduce_gridworld(experiments: Commands) -> None:
    grid = experiments.add_parser(
        "gridworld",
        help="Fig. 3 (convergence) and Fig. 4 (performance vs m) with the baselines",
        description="The paper's 128 x 128 gridworld: Fig. 3 (distance to mu_E per iteration, "
        "max-margin and projection) and Fig. 4 (performance against the number of expert "
        "trajectories, apprenticeship learning and three behavioural-cloning baselines). "
        "Writes CSVs, PNG plots and a table beside the paper's numbers. Finished cells are kept "
        "in OUT/cells.jsonl: an interrupted run, started again, resumes.",
    )
    grid.add_argument(
        "--preset",
        choices=["horizon", "paper", "quick"],
        default="horizon",
        help="horizon (default): the paper's settings with demonstrations of the 0.01-horizon "
        "(917 steps); paper: the same with 75-step demonstrations, with which Fig. 4's "
        "all-features points at m = 1, 2 come out as the paper's (the paper does not state its "
        "length); quick: 32 x 32, CI",
    )
    grid.add_argument("--quick", dest="preset", action="store_const", const="quick",
                      help="the quick preset (--preset quick)")  # fmt: skip
    grid.add_argument(
        "--demonstration-length",
        type=int,
        metavar="STEPS",
        help="steps of each Fig. 4 demonstration (default: the preset's)",
    )
    grid.add_argument("--instances", type=int, help="Fig. 4 instances (paper: 20)")
    grid.add_argument("--fig3-instances", type=int, help="Fig. 3 instances (paper: 40)")
    grid.add_argument(
        "--trajectories",
        type=int,
        nargs="+",
        metavar="M",
        help="values of m (default 1 2 5 10 20 50 100 1000 10000)",
    )
    grid.add_argument("--iterations", type=int, help="Fig. 3 iterations (30)")
    grid.add_argument("--fig4-iterations", type=int, help="Fig. 4 iteration cap (15)")
    add_seed_option(grid, default=None, help="first instance seed (0)")
    add_executor_options(grid)
    grid.add_argument("--out", default="results/gridworld", help="output directory")
    add_json_option(grid, help="print the summary as JSON")
    grid.set_defaults(handler=run_reproduce_gridworld)


def run_reproduce_gridworld(args: argparse.Namespace) -> int:
    """``apprenticeship reproduce gridworld``: Fig. 3 and Fig. 4 with the baselines."""
    from apprenticeship.experiments.reproductions.gridworld import (
        PRESETS,
        format_report,
        reproduce_gridworld,
    )

    settings = _override(
        PRESETS[args.preset](),
        demonstration_length=args.demonstration_length,
        fig4_instances=args.instances,
        fig3_instances=args.fig3_instances,
        trajectories=tuple(args.trajectories) if args.trajectories else None,
        iterations=args.iterations,
        fig4_iterations=args.fig4_iterations,
        seed=args.seed,
    )
    out = Path(args.out)
    summary = reproduce_gridworld(
        settings,
        out,
        **executor_options(args),
        progress=not args.json,
    )
    files = ("fig3.csv, " if summary["fig3"] else "") + "fig4.csv, report.md, summary.json, plots"
    return _save_report(out, summary, format_report(summary), ("summary.json", "report.md"),
                        files, as_json=args.json)  # fmt: skip


def _add_reproduce_highway(experiments: Commands) -> None:
    road = experiments.add_parser(
        "highway",
        help="Table 1: five driving styles, each learned from one demonstration",
        description="The paper's highway: demonstrate each of five driving styles once "
        "(1,200 steps), learn it with projection (30 iterations), print Table 1 beside the "
        "paper's and write animated GIFs of the expert and the learned driver.",
    )
    road.add_argument("--iterations", type=int, default=30, help="iterations per style (30)")
    add_seed_option(road, default=0, help="demonstration seed (0)")
    add_executor_options(road)
    road.add_argument("--out", default="results/highway", help="output directory")
    add_json_option(road, help="print the summary as JSON")
    road.set_defaults(handler=run_reproduce_highway)


def run_reproduce_highway(args: argparse.Namespace) -> int:
    """``apprenticeship reproduce highway``: Table 1 and a GIF per style."""
    from apprenticeship.experiments.reproductions.highway import format_table, reproduce_highway

    gifs = extra_available("PIL")
    if not gifs:  # the reproduction skips its GIFs without Pillow: say so, and do not claim them
        print(
            "apprenticeship: warning: no GIFs: Pillow is not installed; install the 'plots' "
            "extra: pip install 'apprenticeship[plots]'",
            file=sys.stderr,
        )
    out = Path(args.out)
    summary = reproduce_highway(
        out,
        iterations=args.iterations,
        seed=args.seed,
        **executor_options(args),
        progress=not args.json,
    )
    files = "table1.md, highway.json" + (", a GIF per style for expert and learner" * gifs)
    return _save_report(out, summary, format_table(summary), ("highway.json", "table1.md"),
                        files, as_json=args.json)  # fmt: skip


def _save_report(
    out: Path,
    summary: dict[str, Any],
    text: str,
    names: tuple[str, str],
    files: str,
    *,
    as_json: bool,
) -> int:
    """Save a reproduction's summary (JSON) and report (Markdown), then print one of them."""
    (out / names[0]).write_text(json.dumps(summary, indent=2))
    (out / names[1]).write_text(text + "\n")
    return print_summary(summary, f"{text}\nwrote {out} ({files})", as_json=as_json)


def _add_compare(commands: Commands) -> None:
    versus = commands.add_parser(
        "compare",
        help="every algorithm on the same tasks with the same metrics",
        description="Projection, max-margin, MWAL, LPAL, MaxEnt, MCE and deep MaxEnt IRL and "
        "the behavioural-cloning baselines on the gridworld, the objectworld and FrozenLake, "
        "from the same demonstrations of the optimal expert; EVD, performance / expert, "
        "misprediction rate and wall time per (task, algorithm, m, seed). Writes cells.jsonl "
        "(resumed on a rerun), compare.csv, table.md (means with 95% t-intervals over seeds), "
        "summary.json and plots, and prints the table.",
    )
    versus.add_argument(
        "--tasks", nargs="+", metavar="TASK",
        help="gridworld, objectworld, frozenlake (default: all)",
    )  # fmt: skip
    versus.add_argument(
        "--algorithms", nargs="+", metavar="NAME", type=algorithm_name,
        help="expert, projection, max-margin, mwal, lpal, maxent, mce, deep-maxent, mimic, "
        "param-stochastic, param-majority (default: all; max_margin and the other underscore "
        "spellings work too)",
    )  # fmt: skip
    versus.add_argument(
        "--demonstrations", type=int, nargs="+", metavar="M",
        help="numbers of expert trajectories (default 1 4 16 64 256; quick 4 64)",
    )  # fmt: skip
    versus.add_argument("--seeds", type=int, help="seeds per m (default 5; quick 2)")
    add_seed_option(versus, default=None, help="the first seed (default 0): seeds SEED .. "
                    "SEED + seeds - 1")  # fmt: skip
    versus.add_argument(
        "--objectworld-horizon", type=int, metavar="H",
        help="objectworld demonstration length (default: the 0.01-horizon, 66; Levine et al.: 8)",
    )  # fmt: skip
    versus.add_argument(
        "--quick", action="store_true", help="small preset (124 cells: minutes on 2 cores)"
    )
    add_executor_options(versus)
    versus.add_argument("--out", default="results/compare", help="output directory")
    add_json_option(versus, help="print the summary as JSON (and no progress display)")
    versus.set_defaults(handler=run_compare)


def run_compare(args: argparse.Namespace) -> int:
    """``apprenticeship compare``: the table of every algorithm, and the files it wrote."""
    from apprenticeship.experiments.compare import CompareSettings, format_table
    from apprenticeship.experiments.compare import run_compare as run

    settings = CompareSettings.quick() if args.quick else CompareSettings()
    settings = _override(
        settings,
        tasks=tuple(args.tasks) if args.tasks else None,
        algorithms=tuple(library_name(name) for name in args.algorithms)
        if args.algorithms
        else None,
        demonstrations=tuple(args.demonstrations) if args.demonstrations else None,
        seeds=args.seeds,
        first_seed=args.seed,
        objectworld_horizon=args.objectworld_horizon,
    )
    summary = run(
        settings,
        args.out,
        **executor_options(args),
        progress=not args.json,
    )
    files = "cells.jsonl, compare.csv, table.md, summary.json, plots"
    text = f"{format_table(summary)}\nwrote {args.out} ({files})"
    return print_summary(summary, text, as_json=args.json)


def _override(settings: Any, **overrides: Any) -> Any:
    """``settings`` with the options the command line gave (those not ``None``) replaced."""
    return replace(settings, **{k: v for k, v in overrides.items() if v is not None})
