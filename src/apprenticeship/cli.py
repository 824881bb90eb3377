"""The ``apprenticeship`` command line.

* ``apprenticeship learn``: an apprenticeship run on a tabular task (the main job).
* ``apprenticeship demo``: the seed's worked example of the projection algorithm, exactly.
* ``apprenticeship bounds``: the paper's iteration and sample bounds and the eps-horizon.
* ``apprenticeship plot DIR``: figures from a saved ``learn --out DIR`` run (matplotlib extra).
* ``apprenticeship gridworld``: plan an expert in the paper's gridworld, sample demonstrations
  and print its feature expectations three ways (exact, Monte Carlo, empirical).
* ``apprenticeship compare``: every algorithm on the same tasks with the same metrics.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections.abc import Callable, Sequence
from contextlib import AbstractContextManager, nullcontext
from typing import Any

import numpy as np

from apprenticeship.algorithms.learner import IterationCallback
from apprenticeship.algorithms.result import IterationRecord
from apprenticeship.demonstrations import rollout, save_demonstrations
from apprenticeship.feature_expectations import (
    empirical_feature_expectations,
    expected_return,
    feature_expectations,
    monte_carlo_feature_expectations,
    truncation_horizon,
)
from apprenticeship.planning import PlanningCallback, policy_iteration
from apprenticeship.worlds.gridworld import gridworld, sample_sparse_weights


def _progress(
    enabled: bool, description: str
) -> tuple[AbstractContextManager[Any], Callable[[str], None] | None]:
    """A rich spinner line with elapsed time and a status text, when rich is installed.

    Returns the context to run the work in and a function that replaces the status text (``None``
    when no display is shown: not a terminal, ``--json``, or rich missing).
    """
    if not enabled:
        return nullcontext(), None
    try:
        from rich.progress import Progress, SpinnerColumn, TextColumn, TimeElapsedColumn
    except ImportError:
        return nullcontext(), None
    progress = Progress(
        SpinnerColumn(), TextColumn("{task.description}"), TimeElapsedColumn(), transient=True
    )
    task = progress.add_task(description, total=None)

    def update(status: str) -> None:
        progress.update(task, description=f"{description}: {status}")

    return progress, update


def _gridworld(args: argparse.Namespace) -> int:
    rng = np.random.default_rng(args.seed)
    timings: dict[str, float] = {}
    start = time.perf_counter()
    mdp = gridworld(args.size, args.macrocell, slip=args.slip, gamma=args.gamma)
    timings["build_s"] = time.perf_counter() - start
    weights = sample_sparse_weights(mdp.n_features, rng)
    show_progress = not args.json and sys.stderr.isatty()
    context, status = _progress(show_progress, "planning the expert")
    callback: PlanningCallback | None = None
    if status is not None:
        show = status

        def callback(iteration: int, bound: float) -> None:
            show(f"iteration {iteration}, bound {bound:.2e}")

    start = time.perf_counter()
    with context:
        plan = policy_iteration(mdp, weights, evaluation_sweeps=20, callback=callback)
    timings["planning_s"] = time.perf_counter() - start
    start = time.perf_counter()
    mu_exact = feature_expectations(mdp, plan.policy)
    timings["exact_mu_s"] = time.perf_counter() - start
    horizon = args.horizon or truncation_horizon(mdp.gamma, args.eps)
    start = time.perf_counter()
    demonstrations = rollout(mdp, plan.policy, args.demonstrations, horizon, rng)
    mu_empirical = empirical_feature_expectations(demonstrations, mdp.features, mdp.gamma)
    timings["demonstrations_s"] = time.perf_counter() - start
    start = time.perf_counter()
    estimate = monte_carlo_feature_expectations(mdp, plan.policy, args.monte_carlo, horizon, rng)
    timings["monte_carlo_s"] = time.perf_counter() - start
    if args.save_demonstrations:
        save_demonstrations(demonstrations, args.save_demonstrations)
    scale = 1.0 - mdp.gamma
    summary = {
        "mdp": {"states": mdp.n_states, "actions": mdp.n_actions, "features": mdp.n_features,
                "gamma": mdp.gamma, "memory_bytes": mdp.nbytes},
        "true_weights_nonzero": np.flatnonzero(weights).tolist(),
        "expert_value": expected_return(mdp, plan.policy, weights),
        "planning": {"method": plan.method, "iterations": plan.iterations,
                     "suboptimality_bound": plan.suboptimality_bound},
        "horizon": horizon,
        "demonstrations": args.demonstrations,
        "mu_exact": mu_exact.tolist(),
        "mu_empirical": mu_empirical.tolist(),
        "mu_monte_carlo": estimate.mean.tolist(),
        "mu_monte_carlo_standard_error": estimate.standard_error.tolist(),
        "empirical_error_l2_scaled": float(scale * np.linalg.norm(mu_empirical - mu_exact)),
        "timings": timings,
    }  # fmt: skip
    if args.json:
        print(json.dumps(summary))
        return 0
    _print_report(summary, weights, scale, print)
    return 0


def _print_report(
    summary: dict[str, Any], weights: np.ndarray, scale: float, emit: Callable[[str], None]
) -> None:
    info = summary["mdp"]
    emit(
        f"gridworld: {info['states']:,} states, {info['actions']} actions, {info['features']} "
        f"features, gamma {info['gamma']}, {info['memory_bytes'] / 2**20:.1f} MiB"
    )
    emit(f"true reward: non-zero weights on features {summary['true_weights_nonzero']}")
    planning = summary["planning"]
    emit(
        f"expert: {planning['method']} in {planning['iterations']} iterations "
        f"(suboptimality <= {planning['suboptimality_bound']:.1e}), "
        f"value {summary['expert_value']:.4f}"
    )
    emit(f"demonstrations: {summary['demonstrations']} trajectories of {summary['horizon']} steps")
    emit("")
    emit("(1 - gamma)-scaled feature expectations of the expert, features with true weight > 0")
    emit(
        f"{'feature':>8} {'weight':>8} {'exact':>10} {'empirical':>10} {'monte carlo':>12} "
        f"{'+- s.e.':>9}"
    )
    exact = np.asarray(summary["mu_exact"])
    empirical = np.asarray(summary["mu_empirical"])
    carlo = np.asarray(summary["mu_monte_carlo"])
    error = np.asarray(summary["mu_monte_carlo_standard_error"])
    for index in summary["true_weights_nonzero"]:
        emit(
            f"{index:>8} {weights[index]:>8.4f} {scale * exact[index]:>10.4f} "
            f"{scale * empirical[index]:>10.4f} {scale * carlo[index]:>12.4f} "
            f"{scale * error[index]:>9.4f}"
        )
    emit("")
    emit(f"||mu_empirical - mu_exact||_2 (scaled): {summary['empirical_error_l2_scaled']:.4f}")
    timings = summary["timings"]
    emit("timings: " + ", ".join(f"{key[:-2]} {value:.2f} s" for key, value in timings.items()))


SEED_EXPERT = (0.80, 0.60)
SEED_INITIAL = (0.20, 0.20)
SEED_RESPONSES = ((0.55, 0.35), (0.75, 0.52), (0.79, 0.58))


def _demo(args: argparse.Namespace) -> int:
    from apprenticeship.algorithms.learner import projection
    from apprenticeship.inner_loops.replay import ReplayInnerLoop

    result = projection(SEED_EXPERT, ReplayInnerLoop(SEED_INITIAL, SEED_RESPONSES), eps=args.eps)
    summary = {
        "mu_expert": list(SEED_EXPERT),
        "eps": args.eps,
        "margins": [round(margin, 4) for margin in result.margins],
        "weights": [np.round(weights, 4).tolist() for weights in result.weights],
        "mu_bar": [
            np.round(record.mu_bar, 4).tolist()
            for record in result.history
            if record.mu_bar is not None
        ],
        "beta": [record.beta for record in result.history],
        "iterations": result.iterations,
        "converged": result.converged,
        "guarantee": round(result.guarantee, 4),
    }
    if args.json:
        print(json.dumps(summary))
        return 0
    print(f"mu_E = {SEED_EXPERT}, eps = {args.eps}, mu_0 = {SEED_INITIAL}")
    for record in result.history:
        if record.weights is None:
            print(f"iteration 0: margin t = {record.margin:.4f}")
            continue
        w, mu, bar = record.weights, record.feature_expectations, record.mu_bar
        assert bar is not None
        print(
            f"iteration {record.iteration}: w = [{w[0]:.4f}, {w[1]:.4f}], "
            f"mu = [{mu[0]:.4f}, {mu[1]:.4f}], beta = {record.beta:.4f}, "
            f"mu_bar = [{bar[0]:.4f}, {bar[1]:.4f}], margin t = {record.margin:.4f}"
        )
    state = "converged" if result.converged else "did not converge"
    print(f"{state} after iteration {result.iterations}: margin {result.margins[-1]:.4f} <= eps")
    print(f"guarantee: |J(pi) - J(pi_E)| <= {result.guarantee:.4f} for every ||w||_2 <= 1")
    return 0


def _bounds(args: argparse.Namespace) -> int:
    from apprenticeship.bounds import bounds

    numbers = bounds(args.features, args.gamma, args.eps, args.delta)
    if args.json:
        print(json.dumps(numbers.__dict__))
        return 0
    print(f"k = {args.features} features, gamma = {args.gamma}, eps = {args.eps} (units of mu), "
          f"delta = {args.delta}")  # fmt: skip
    print(f"iterations (Theorem 1, order with constant 1): {numbers.iterations:.3g}")
    print(f"expert trajectories m (Theorem 2): {numbers.trajectories:,}")
    print(f"horizon for truncation error <= eps per feature: {numbers.horizon}")
    return 0


def _learn(args: argparse.Namespace) -> int:
    from pathlib import Path

    from apprenticeship.experiments.learn import TaskConfig, learn

    show_progress = not args.json and sys.stderr.isatty()
    context, status = _progress(show_progress, args.algorithm)
    update: IterationCallback | None = None
    if status is not None:
        show = status

        def update(record: IterationRecord) -> None:
            show(f"iteration {record.iteration}, margin {record.margin:.4g}")

    if args.env not in ("gridworld", "random", "frozenlake"):
        return _learn_gymnasium(args, context, update)
    if args.algorithm == "gail":
        raise ValueError("--algorithm gail needs a Gymnasium environment (--env ENV_ID --demos)")
    config = TaskConfig(
        environment=args.env, size=args.size, macrocell=args.macrocell, states=args.states,
        actions=args.actions, features=args.random_features, gamma=args.gamma, seed=args.seed,
    )  # fmt: skip

    with context:
        summary, _result, _ = learn(
            config,
            algorithm=args.algorithm.replace("-", "_"),
            demonstrations=args.demonstrations,
            eps=args.eps,
            max_iterations=args.max_iterations,
            horizon=args.horizon,
            callback=update,
            out=Path(args.out) if args.out else None,
            resume=args.resume,
        )
    plots = _make_plots(Path(args.out)) if args.out and not args.no_plots else []
    if args.json:
        print(json.dumps(summary.__dict__))
        return 0
    print(
        f"{summary.environment}: {summary.states:,} states, {summary.features} features; "
        f"{summary.demonstrations} expert trajectories of {summary.horizon} steps"
    )
    print(
        f"{summary.algorithm}: {summary.iterations} iterations, {summary.stop_reason}, "
        f"{summary.seconds:.2f} s"
    )
    print(f"final margin (1 - gamma) t = {summary.scaled_margins[-1]:.4f} (eps {args.eps})")
    print(
        f"guarantee: |J(mixture) - J(expert)| <= {summary.guarantee:.4f} "
        f"((1 - gamma)-scaled {summary.scaled_guarantee:.4f}) for every ||w||_2 <= 1, "
        "relative to the estimated mu_E"
    )
    print(
        f"true performance / expert: mixture {summary.performance_mixture:.4f}, "
        f"best policy in the set {summary.performance_best:.4f}"
    )
    print(
        f"mu_E estimation error (scaled): {summary.demonstration_error_scaled:.4f}; theory: "
        f"m = {summary.demonstrations} guarantees {summary.theory_accuracy_of_m:.3g} w.p. 0.95, "
        f"eps = {args.eps} needs m = {summary.theory_trajectories_needed:,}; truncation at "
        f"{summary.horizon} steps costs <= {summary.truncation_bound:.2g}"
    )
    if args.out:
        print(f"wrote {args.out}" + (f" ({len(plots)} plots)" if plots else ""))
    return 0


def _learn_gymnasium(
    args: argparse.Namespace, context: AbstractContextManager[Any], update: Any
) -> int:
    from pathlib import Path

    from apprenticeship.experiments.learn_gym import learn_gymnasium

    if not args.demos:
        raise ValueError(f"--env {args.env} is a Gymnasium environment: pass --demos FILE")
    if args.algorithm == "gail":
        return _learn_gail(args)
    with context:
        summary, _ = learn_gymnasium(
            args.env,
            args.demos,
            args.features,
            algorithm=args.algorithm.replace("-", "_"),
            inner=args.inner,
            warm_start=args.warm_start,
            gamma=args.gamma,
            eps=args.eps,
            max_iterations=args.max_iterations,
            timesteps=args.timesteps,
            n_envs=args.n_envs,
            evaluation_episodes=args.evaluation_episodes,
            seed=args.seed,
            normalize=args.normalize,
            patience=args.patience,
            callback=update,
            out=Path(args.out) if args.out else None,
            resume=args.resume,
        )
    plots = _make_plots(Path(args.out)) if args.out and not args.no_plots else []
    if args.json:
        print(json.dumps(summary.__dict__))
        return 0
    print(
        f"{summary.environment}: {summary.demonstrations} demonstrations, {summary.features} "
        f"features; {summary.algorithm} with {summary.inner} "
        f"({'warm' if summary.warm_start else 'cold'} starts)"
    )
    print(
        f"{summary.iterations} iterations ({summary.stop_reason}), {summary.environment_steps:,} "
        f"environment steps, {summary.seconds:.1f} s"
    )
    print(
        f"final margin (1 - gamma) t = {summary.scaled_margins[-1]:.4f}; guarantee "
        f"|J(mixture) - J(expert)| <= {summary.guarantee:.4f} for every ||w||_2 <= 1 "
        "(Monte Carlo mu: add its standard errors)"
    )
    if args.out:
        written = "result, summary.json, model.zip, inner/ checkpoint" + ", plots" * bool(plots)
        print(f"wrote {args.out} ({written})")
    return 0


def _learn_gail(args: argparse.Namespace) -> int:
    import gymnasium

    import apprenticeship.envs  # noqa: F401 - registers the package's environments
    from apprenticeship.baselines.gail import gail
    from apprenticeship.demonstrations import load_demonstrations

    trained = gail(
        lambda: gymnasium.make(args.env),
        load_demonstrations(args.demos),
        rounds=args.max_iterations,
        steps=args.timesteps,
        n_envs=args.n_envs,
        gamma=args.gamma,
        seed=args.seed,
    )
    model, log = trained.model, trained.log
    summary = {
        "environment": args.env,
        "algorithm": "gail",
        "iterations": len(log.environment_steps),
        "environment_steps": log.environment_steps,
        "discriminator_accuracy": log.discriminator_accuracy,
        "learner_return": log.learner_return,
    }
    if args.out:
        from pathlib import Path

        folder = Path(args.out)
        folder.mkdir(parents=True, exist_ok=True)
        model.save(folder / "model.zip")
        (folder / "summary.json").write_text(json.dumps(summary, indent=2))
    if args.json:
        print(json.dumps(summary))
        return 0
    for round_index, (steps, accuracy, value) in enumerate(
        zip(log.environment_steps, log.discriminator_accuracy, log.learner_return, strict=True)
    ):
        print(
            f"round {round_index + 1}: {steps:,} steps, discriminator accuracy {accuracy:.3f}, "
            f"learner return {value:.3f}"
        )
    return 0


def _make_plots(directory: Any) -> list[str]:
    from apprenticeship.experiments.plots import plot_run

    try:
        paths = plot_run(directory)
    except ImportError as error:
        print(f"no plots: {error}", file=sys.stderr)
        return []
    return [str(path) for path in paths]


def _plot(args: argparse.Namespace) -> int:
    from pathlib import Path

    from apprenticeship.experiments.plots import plot_run

    for path in plot_run(Path(args.directory)):
        print(path)
    return 0


def _reproduce_gridworld(args: argparse.Namespace) -> int:
    from dataclasses import replace
    from pathlib import Path

    from apprenticeship.experiments.reproductions.gridworld import (
        GridworldReproduction,
        format_report,
        reproduce_gridworld,
    )

    settings = GridworldReproduction.quick() if args.quick else GridworldReproduction()
    overrides = {
        "fig4_instances": args.instances,
        "fig3_instances": args.fig3_instances,
        "trajectories": tuple(args.trajectories) if args.trajectories else None,
        "iterations": args.iterations,
        "fig4_iterations": args.fig4_iterations,
        "seed": args.seed,
    }
    settings = replace(settings, **{k: v for k, v in overrides.items() if v is not None})
    out = Path(args.out)
    summary = reproduce_gridworld(
        settings,
        out,
        executor=args.executor,
        workers=args.workers,
        address=args.address,
        progress=not args.json,
    )
    files = "fig3.csv, fig4.csv, report.md, summary.json, plots"
    return _report(out, summary, format_report(summary), ("summary.json", "report.md"), files, args)


def _reproduce_highway(args: argparse.Namespace) -> int:
    from pathlib import Path

    from apprenticeship.experiments.reproductions.highway import format_table, reproduce_highway

    out = Path(args.out)
    summary = reproduce_highway(
        out,
        iterations=args.iterations,
        seed=args.seed,
        executor=args.executor,
        workers=args.workers,
        address=args.address,
        progress=not args.json,
    )
    files = "table1.md, highway.json, a GIF per style for expert and learner"
    return _report(out, summary, format_table(summary), ("highway.json", "table1.md"), files, args)


def _compare(args: argparse.Namespace) -> int:
    from dataclasses import replace

    from apprenticeship.experiments.compare import CompareSettings, format_table, run_compare

    settings = CompareSettings.quick() if args.quick else CompareSettings()
    overrides = {
        "tasks": tuple(args.tasks) if args.tasks else None,
        "algorithms": tuple(args.algorithms) if args.algorithms else None,
        "demonstrations": tuple(args.demonstrations) if args.demonstrations else None,
        "seeds": args.seeds,
        "objectworld_horizon": args.objectworld_horizon,
    }
    settings = replace(settings, **{k: v for k, v in overrides.items() if v is not None})
    summary = run_compare(
        settings,
        args.out,
        executor=args.executor,
        workers=args.workers,
        address=args.address,
        progress=True,
    )
    print(format_table(summary))
    print(f"wrote {args.out} (cells.jsonl, compare.csv, table.md, summary.json, plots)")
    return 0


def _report(
    out: Any,
    summary: dict[str, Any],
    text: str,
    names: tuple[str, str],
    files: str,
    args: argparse.Namespace,
) -> int:
    """Save a reproduction's summary (JSON) and report (Markdown), then print one of them."""
    (out / names[0]).write_text(json.dumps(summary, indent=2))
    (out / names[1]).write_text(text + "\n")
    if args.json:
        print(json.dumps(summary))
    else:
        print(text)
        print(f"wrote {out} ({files})")
    return 0


def _add_executor_options(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--executor",
        choices=["process", "serial", "ray"],
        default="process",
        help="where cells run: local processes (default), here, or Ray",
    )
    parser.add_argument("--workers", type=int, help="processes (default: all cores)")
    parser.add_argument("--address", help="Ray cluster address (default: local Ray)")  # fmt: skip


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="apprenticeship",
        description="Apprenticeship learning via inverse RL (Abbeel & Ng 2004).",
    )
    commands = parser.add_subparsers(dest="command", required=True)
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
                      help="truncation tolerance that sets the horizon (default 0.01)")  # fmt: skip
    grid.add_argument("--horizon", type=int, default=None, help="override the horizon")
    grid.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    grid.add_argument("--save-demonstrations", metavar="FILE", help="write the demos (.npz)")
    grid.add_argument("--json", action="store_true", help="print one JSON object")
    grid.set_defaults(handler=_gridworld)

    demo = commands.add_parser(
        "demo",
        help="the seed's worked example of the projection algorithm",
        description="Replay the seed's worked example: mu_E = (0.80, 0.60), mu_0 = (0.20, 0.20), "
        "responses (0.55, 0.35), (0.75, 0.52), (0.79, 0.58).",
    )
    demo.add_argument("--eps", type=float, default=0.10, help="stopping margin (default 0.10)")
    demo.add_argument("--json", action="store_true", help="print one JSON object")
    demo.set_defaults(handler=_demo)

    learn_parser = commands.add_parser(
        "learn",
        help="apprenticeship learning on a tabular task with a known true reward",
        description="Plan an expert for a true reward, sample m demonstrations, estimate mu_E, "
        "run projection or max-margin with exact planning, and measure the result.",
    )
    learn_parser.add_argument(
        "--env",
        default="gridworld",
        help="gridworld (default), random or frozenlake (tabular, with a known true reward), or "
        "a Gymnasium id (needs --demos and --features; deep inner loop)",
    )
    learn_parser.add_argument("--size", type=int, default=128, help="gridworld side (128)")
    learn_parser.add_argument("--macrocell", type=int, default=16, help="macrocell side (16)")
    learn_parser.add_argument("--states", type=int, default=500, help="random MDP states (500)")
    learn_parser.add_argument("--actions", type=int, default=4, help="random MDP actions (4)")
    learn_parser.add_argument(
        "--random-features", type=int, default=16, help="random MDP features (16)"
    )
    deep = learn_parser.add_argument_group("Gymnasium environments (the deep extra)")
    deep.add_argument("--demos", metavar="FILE", help="expert demonstrations (.npz)")
    deep.add_argument(
        "--features",
        metavar="SPEC",
        default="onehot",
        help="onehot (default), rbf[:N] or tile[:TILINGS:TILES]",
    )
    deep.add_argument(
        "--inner", choices=["ppo", "sac", "dqn"], default="ppo", help="forward RL learner (ppo)"
    )
    deep.add_argument(
        "--timesteps", type=int, default=10_000, help="environment steps per iteration (10000)"
    )
    deep.add_argument(
        "--warm-start",
        action=argparse.BooleanOptionalAction,
        default=True,
        help="continue the previous iteration's model (default); --no-warm-start trains each "
        "iteration from scratch",
    )
    deep.add_argument("--n-envs", type=int, default=4, help="training environments (4)")
    deep.add_argument(
        "--normalize",
        action="store_true",
        help="VecNormalize observations and rewards (reward statistics reset per w)",
    )
    deep.add_argument(
        "--patience",
        type=int,
        default=None,
        help="stop an iteration's training after N windows without improvement",
    )
    deep.add_argument("--evaluation-episodes", type=int, default=20,
                      help="Monte Carlo episodes for each mu (20)")  # fmt: skip
    learn_parser.add_argument("--gamma", type=float, default=0.99, help="discount (0.99)")
    learn_parser.add_argument(
        "--algorithm",
        choices=["projection", "max-margin", "gail"],
        default="projection",
        help="outer loop (projection); gail only for Gymnasium environments",
    )
    learn_parser.add_argument(
        "--demonstrations", "-m", type=int, default=100, help="expert trajectories m (100)"
    )
    learn_parser.add_argument(
        "--eps",
        type=float,
        default=0.01,
        help="stop at (1 - gamma) t <= eps; also sets the horizon (0.01)",
    )
    learn_parser.add_argument("--max-iterations", type=int, default=30, help="cap (30)")
    learn_parser.add_argument("--horizon", type=int, default=None, help="override the horizon")
    learn_parser.add_argument("--seed", type=int, default=0, help="random seed (0)")
    learn_parser.add_argument(
        "--out", metavar="DIR", help="save the run there after every iteration, plus plots"
    )
    learn_parser.add_argument("--resume", action="store_true", help="continue the run in --out")
    learn_parser.add_argument("--no-plots", action="store_true", help="no plots in --out")
    learn_parser.add_argument("--json", action="store_true", help="print one JSON object")
    learn_parser.set_defaults(handler=_learn)  # fmt: skip

    theory = commands.add_parser(
        "bounds",
        help="the paper's iteration and sample bounds",
        description="Abbeel & Ng's iteration bound (Theorem 1), the number of expert "
        "trajectories of Theorem 2, and the eps-horizon for truncating demonstrations.",
    )
    theory.add_argument("--features", type=int, required=True, help="k")
    theory.add_argument("--gamma", type=float, required=True, help="discount")
    theory.add_argument("--eps", type=float, required=True, help="accuracy, in units of mu")
    theory.add_argument("--delta", type=float, default=0.05, help="failure probability (0.05)")
    theory.add_argument("--json", action="store_true", help="print one JSON object")
    theory.set_defaults(handler=_bounds)

    plot = commands.add_parser(
        "plot",
        help="figures from a saved run (needs matplotlib)",
        description="Write PNG figures from a `learn --out DIR` run: margin per iteration, "
        "mu_E versus the apprentice's mu, and for gridworlds heat maps of the true and learned "
        "rewards and of the expert's and apprentice's occupancy.",
    )
    plot.add_argument("directory", help="the run directory")
    plot.set_defaults(handler=_plot)

    reproduce = commands.add_parser(
        "reproduce",
        help="reproduce the paper's experiments",
        description="Reproductions of Abbeel & Ng (2004).",
    )
    experiments = reproduce.add_subparsers(dest="experiment", required=True)
    grid_repro = experiments.add_parser(
        "gridworld",
        help="Fig. 3 (convergence) and Fig. 4 (performance vs m) with the baselines",
        description="The paper's 128 x 128 gridworld: Fig. 3 (distance to mu_E per iteration, "
        "max-margin and projection) and Fig. 4 (performance against the number of expert "
        "trajectories, apprenticeship learning and three behavioural-cloning baselines). "
        "Writes CSVs, PNG plots and a table beside the paper's numbers. Finished cells are kept "
        "in OUT/cells.jsonl: an interrupted run, started again, resumes.",
    )
    grid_repro.add_argument("--quick", action="store_true", help="small preset (32 x 32, CI)")
    grid_repro.add_argument("--instances", type=int, help="Fig. 4 instances (paper: 20)")
    grid_repro.add_argument("--fig3-instances", type=int, help="Fig. 3 instances (paper: 40)")
    grid_repro.add_argument(
        "--trajectories",
        type=int,
        nargs="+",
        metavar="M",
        help="values of m (default 1 2 5 10 20 50 100 1000 10000)",
    )
    grid_repro.add_argument("--iterations", type=int, help="Fig. 3 iterations (30)")
    grid_repro.add_argument("--fig4-iterations", type=int, help="Fig. 4 iteration cap (15)")
    grid_repro.add_argument("--seed", type=int, help="first instance seed (0)")
    _add_executor_options(grid_repro)
    grid_repro.add_argument("--out", default="results/gridworld", help="output directory")
    grid_repro.add_argument("--json", action="store_true", help="print the summary as JSON")
    grid_repro.set_defaults(handler=_reproduce_gridworld)
    road = experiments.add_parser(
        "highway",
        help="Table 1: five driving styles, each learned from one demonstration",
        description="The paper's highway: demonstrate each of five driving styles once "
        "(1,200 steps), learn it with projection (30 iterations), print Table 1 beside the "
        "paper's and write animated GIFs of the expert and the learned driver.",
    )
    road.add_argument("--iterations", type=int, default=30, help="iterations per style (30)")
    road.add_argument("--seed", type=int, default=0, help="demonstration seed (0)")
    _add_executor_options(road)
    road.add_argument("--out", default="results/highway", help="output directory")
    road.add_argument("--json", action="store_true", help="print the summary as JSON")
    road.set_defaults(handler=_reproduce_highway)

    versus = commands.add_parser(
        "compare",
        help="every algorithm on the same tasks with the same metrics",
        description="Projection, max-margin, MWAL, LPAL, MaxEnt and MCE IRL and the "
        "behavioural-cloning baselines on the gridworld, the objectworld and FrozenLake, from the "
        "same demonstrations of the optimal expert; EVD, performance / expert, misprediction "
        "rate and wall time per (task, algorithm, m, seed). Writes cells.jsonl (resumed on a "
        "rerun), compare.csv, table.md (means with 95% t-intervals over seeds), summary.json "
        "and plots, and prints the table.",
    )
    versus.add_argument(
        "--tasks", nargs="+", metavar="TASK",
        help="gridworld, objectworld, frozenlake (default: all)",
    )  # fmt: skip
    versus.add_argument(
        "--algorithms", nargs="+", metavar="NAME",
        help="expert, projection, max_margin, mwal, lpal, maxent, mce, mimic, param_stochastic, "
        "param_majority (default: all)",
    )  # fmt: skip
    versus.add_argument(
        "--demonstrations", type=int, nargs="+", metavar="M",
        help="numbers of expert trajectories (default 1 4 16 64 256; quick 4 64)",
    )  # fmt: skip
    versus.add_argument("--seeds", type=int, help="seeds per m (default 5; quick 2)")
    versus.add_argument(
        "--objectworld-horizon", type=int, metavar="H",
        help="objectworld demonstration length (default: the 0.01-horizon, 66; Levine et al.: 8)",
    )  # fmt: skip
    versus.add_argument("--quick", action="store_true", help="small preset (about a minute)")
    _add_executor_options(versus)
    versus.add_argument("--out", default="results/compare", help="output directory")
    versus.set_defaults(handler=_compare)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.handler(args))
    except ValueError as error:
        parser.exit(2, f"apprenticeship: error: {error}\n")


if __name__ == "__main__":
    raise SystemExit(main())
