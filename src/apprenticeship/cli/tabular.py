"""The tabular commands: ``gridworld``, ``demo`` and ``bounds``, and ``learn``'s tabular run.

``learn`` itself (its parser, and which engine runs) is :mod:`apprenticeship.cli.learn`.
"""

from __future__ import annotations

import argparse
from typing import TYPE_CHECKING

import numpy as np

from apprenticeship.cli.common import (
    add_json_option,
    add_seed_option,
    algorithm_name,
    learn_run,
    print_summary,
    report_learn_run,
    writable_file,
)

if TYPE_CHECKING:
    from apprenticeship.cli.common import Commands
    from apprenticeship.experiments.learn import LearnSummary
    from apprenticeship.experiments.progress import ProgressDisplay
    from apprenticeship.planning import PlanningCallback

#: The tutorial's worked example (two features; Abbeel & Ng's algorithms by hand): ``mu_E``,
#: ``mu_0`` and the inner loop's responses.
WORKED_EXPERT = (0.80, 0.60)
WORKED_INITIAL = (0.20, 0.20)
WORKED_RESPONSES = ((0.55, 0.35), (0.75, 0.52), (0.79, 0.58))


def add_commands(commands: Commands) -> None:
    """Add ``gridworld`` and ``demo``."""
    _add_gridworld(commands)
    _add_demo(commands)


def add_theory_commands(commands: Commands) -> None:
    """Add ``bounds``."""
    _add_bounds(commands)


def _add_gridworld(commands: Commands) -> None:
    grid = commands.add_parser(
        "gridworld",
        help="plan an expert in the paper's gridworld, sample demonstrations, print mu",
        description="Build the paper's gridworld, draw a sparse true reward, plan the expert, "
        "sample demonstrations and print its feature expectations (exact, Monte Carlo, empirical).",
    )
    grid.add_argument("--size", type=int, default=128, help="grid side (default 128)")
    grid.add_argument("--macrocell", type=int, default=16, help="macrocell side (default 16)")
    grid.add_argument("--slip", type=float, default=0.3, help="random-move probability (0.3)")
    grid.add_argument("--gamma", type=float, default=0.99, help="discount (default 0.99)")
    grid.add_argument("--demonstrations", type=int, default=100, help="expert trajectories (100)")
    grid.add_argument("--monte-carlo", type=int, default=1000, help="Monte Carlo episodes (1000)")
    grid.add_argument("--eps", type=float, default=0.01,
                      help="truncation tolerance in units of mu (unscaled) that sets the horizon "
                      "(default 0.01)")  # fmt: skip
    grid.add_argument("--horizon", type=int, default=None, help="override the horizon")
    add_seed_option(grid, default=0, help="random seed (default 0)")
    grid.add_argument("--save-demonstrations", metavar="FILE", help="write the demos (.npz)")
    add_json_option(grid)
    grid.set_defaults(handler=run_gridworld)


def run_gridworld(args: argparse.Namespace) -> int:
    """``apprenticeship gridworld``: the expert report of :mod:`.experiments.expert_report`."""
    from apprenticeship.data.demonstrations import save_demonstrations
    from apprenticeship.experiments.expert_report import expert_report, format_expert_report
    from apprenticeship.experiments.progress import progress_display

    if args.save_demonstrations:  # before the planning, not after it
        writable_file(args.save_demonstrations, "--save-demonstrations")
    with progress_display("planning the expert", enabled=not args.json) as display:
        report = expert_report(
            args.size,
            args.macrocell,
            slip=args.slip,
            gamma=args.gamma,
            demonstrations=args.demonstrations,
            monte_carlo=args.monte_carlo,
            eps=args.eps,
            horizon=args.horizon,
            seed=args.seed,
            callback=_planning_status(display) if display.shown else None,
        )
    if args.save_demonstrations:
        save_demonstrations(report.demonstrations, args.save_demonstrations)
    return print_summary(report.summary, format_expert_report(report), as_json=args.json)


def _planning_status(display: ProgressDisplay) -> PlanningCallback:
    def show(iteration: int, bound: float) -> None:
        display.status(f"iteration {iteration}, bound {bound:.2e}")

    return show


def _add_demo(commands: Commands) -> None:
    demo = commands.add_parser(
        "demo",
        help="the tutorial's worked example, replayed with projection or max-margin",
        description="Replay the tutorial's worked example of Abbeel & Ng's algorithms: "
        "mu_E = (0.80, 0.60), mu_0 = (0.20, 0.20), the inner loop's responses (0.55, 0.35), "
        "(0.75, 0.52), (0.79, 0.58); both algorithms reach the margins 0.7211, 0.3536, 0.0943.",
    )
    demo.add_argument(
        "--algorithm",
        type=algorithm_name,
        choices=["projection", "max-margin"],
        default="projection",
        help="outer loop (projection)",
    )
    demo.add_argument("--eps", type=float, default=0.10,
                      help="stopping margin in units of mu (default 0.10)")  # fmt: skip
    add_json_option(demo)
    demo.set_defaults(handler=run_demo)


def run_demo(args: argparse.Namespace) -> int:
    """``apprenticeship demo``: projection or max-margin on the worked example's responses."""
    from apprenticeship.algorithms.learner import max_margin, projection
    from apprenticeship.inner_loops.replay import ReplayInnerLoop

    run = projection if args.algorithm == "projection" else max_margin
    inner = ReplayInnerLoop(WORKED_INITIAL, WORKED_RESPONSES)
    # As many iterations as there are responses: an eps below the last margin stops there.
    result = run(WORKED_EXPERT, inner, eps=args.eps, max_iterations=len(WORKED_RESPONSES))
    summary: dict[str, object] = {
        "algorithm": args.algorithm,
        "mu_expert": list(WORKED_EXPERT),
        "eps": args.eps,
        "margins": [round(margin, 4) for margin in result.margins],
        "weights": [np.round(weights, 4).tolist() for weights in result.weights],
    }
    if args.algorithm == "projection":  # projection's own iterate mu_bar and step beta
        summary["mu_bar"] = [
            np.round(record.mu_bar, 4).tolist()
            for record in result.history
            if record.mu_bar is not None
        ]
        summary["beta"] = [record.beta for record in result.history]
    summary |= {
        "iterations": result.iterations,
        "converged": result.converged,
        "guarantee": round(result.guarantee, 4),
    }
    lines = [f"{args.algorithm}: mu_E = {WORKED_EXPERT}, eps = {args.eps}, mu_0 = {WORKED_INITIAL}"]
    for record in result.history:
        if record.weights is None:
            lines.append(f"iteration 0: margin t = {record.margin:.4f}")
            continue
        w, mu, bar = record.weights, record.feature_expectations, record.mu_bar
        line = f"iteration {record.iteration}: w = [{w[0]:.4f}, {w[1]:.4f}], "
        line += f"mu = [{mu[0]:.4f}, {mu[1]:.4f}], "
        if bar is not None and record.beta is not None:
            line += f"beta = {record.beta:.4f}, mu_bar = [{bar[0]:.4f}, {bar[1]:.4f}], "
        lines.append(line + f"margin t = {record.margin:.4f}")
    state = "converged" if result.converged else "did not converge"
    lines.append(
        f"{state} after iteration {result.iterations}: margin {result.margins[-1]:.4f} "
        f"{'<=' if result.converged else '>'} eps"
    )
    lines.append(f"guarantee: |J(pi) - J(pi_E)| <= {result.guarantee:.4f} for every ||w||_2 <= 1")
    return print_summary(summary, "\n".join(lines), as_json=args.json)


def run_tabular_learn(args: argparse.Namespace) -> int:
    """Run ``apprenticeship learn`` on a tabular task.

    :mod:`apprenticeship.cli.learn` parses it and has refused the Gymnasium options.
    """
    from apprenticeship.experiments.learn import TaskConfig, learn, plot_run

    config = TaskConfig(
        environment=args.env, size=args.size, macrocell=args.macrocell, states=args.states,
        actions=args.actions, features=args.random_features, gamma=args.gamma, seed=args.seed,
    )  # fmt: skip
    with learn_run(args) as options:
        outcome = learn(
            config, demonstrations=args.demonstrations, horizon=args.task_horizon, **options
        )
    return report_learn_run(
        args,
        outcome.summary,
        _learn_lines(outcome.summary, args.scaled_eps),
        lambda plots: f"wrote {args.out}" + (f" ({len(plots)} plots)" if plots else ""),
        plot=plot_run,
    )


def _learn_lines(summary: LearnSummary, scaled_eps: float) -> list[str]:
    return [
        f"{summary.environment}: {summary.states:,} states, {summary.features} features; "
        f"{summary.demonstrations} expert trajectories of {summary.horizon} steps",
        f"{summary.algorithm}: {summary.iterations} iterations, {summary.stop_reason}, "
        f"{summary.seconds:.2f} s",
        f"final margin (1 - gamma) t = {summary.scaled_margins[-1]:.4f} (eps {scaled_eps})",
        f"guarantee: |J(mixture) - J(expert)| <= {summary.guarantee:.4f} "
        f"((1 - gamma)-scaled {summary.scaled_guarantee:.4f}) for every ||w||_2 <= 1, "
        "relative to the estimated mu_E",
        f"true performance / expert: mixture {summary.performance_mixture:.4f}, "
        f"best policy in the set {summary.performance_best:.4f}",
        f"mu_E estimation error (scaled): {summary.demonstration_error_scaled:.4f}; theory: "
        f"m = {summary.demonstrations} guarantees {summary.theory_accuracy_of_m:.3g} w.p. 0.95, "
        f"eps = {scaled_eps} needs m = {summary.theory_trajectories_needed:,}; truncation at "
        f"{summary.horizon} steps costs <= {summary.truncation_bound:.2g}",
    ]


def _add_bounds(commands: Commands) -> None:
    theory = commands.add_parser(
        "bounds",
        help="the paper's iteration and sample bounds",
        description="Abbeel & Ng's iteration bound (Theorem 1), the number of expert "
        "trajectories of Theorem 2, and the eps-horizon for truncating demonstrations. Give the "
        "accuracy in units of mu (--eps, as in the theorems and the library) or on the "
        "(1 - gamma)-scaled axis (--scaled-eps, as learn takes it; "
        "eps = scaled-eps / (1 - gamma)).",
    )
    theory.add_argument("--features", type=int, required=True, help="k")
    theory.add_argument("--gamma", type=float, required=True, help="discount")
    accuracy = theory.add_mutually_exclusive_group(required=True)
    accuracy.add_argument("--eps", type=float, help="accuracy, in units of mu (unscaled)")
    accuracy.add_argument("--scaled-eps", type=float, metavar="EPS",
                          help="accuracy on the (1 - gamma)-scaled axis")  # fmt: skip
    theory.add_argument("--delta", type=float, default=0.05, help="failure probability (0.05)")
    add_json_option(theory)
    theory.set_defaults(handler=run_bounds)


def run_bounds(args: argparse.Namespace) -> int:
    """``apprenticeship bounds``: :func:`apprenticeship.bounds.bounds` for one setting."""
    from apprenticeship.bounds import bounds

    eps = args.eps
    if eps is None:
        # A gamma outside [0, 1) is left to bounds() to reject with its message.
        eps = args.scaled_eps / (1.0 - args.gamma) if 0 <= args.gamma < 1 else args.scaled_eps
    numbers = bounds(args.features, args.gamma, eps, args.delta)
    text = (
        f"k = {args.features} features, gamma = {args.gamma}, eps = {eps} (units of mu), "
        f"delta = {args.delta}\n"
        f"iterations (Theorem 1, order with constant 1): {numbers.iterations:.3g}\n"
        f"expert trajectories m (Theorem 2): {numbers.trajectories:,}\n"
        f"horizon for truncation error <= eps per feature: {numbers.horizon}"
    )
    return print_summary(numbers.__dict__, text, as_json=args.json)
