"""The deep group: ``learn --env ENV_ID`` on a Gymnasium environment, and GAIL.

Its options join the ``learn`` parser (:func:`add_gymnasium_options`); ``learn`` hands a
non-tabular ``--env`` to :func:`run_learn_gymnasium`. The deep extra (gymnasium,
stable-baselines3, torch) is imported only when such a run starts.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import TYPE_CHECKING

from apprenticeship._extras import require_extra
from apprenticeship.cli.common import (
    TABULAR_ENVIRONMENTS,
    learn_run,
    print_summary,
    readable_file,
    report_learn_run,
)

if TYPE_CHECKING:
    from apprenticeship.experiments.learn_gym import GymLearnSummary


def add_gymnasium_options(learn: argparse.ArgumentParser) -> None:
    """The ``learn`` options for Gymnasium environments, as their own help group."""
    deep = learn.add_argument_group("Gymnasium environments (the deep extra)")
    deep.add_argument(
        "--demos",
        metavar="FILE",
        help="expert demonstrations: our .npz (apprenticeship record), imitation's .npz or a "
        "local Minari dataset directory",
    )
    deep.add_argument(
        "--demos-format",
        choices=["auto", "ours", "imitation", "minari"],
        default="auto",
        help="the format of --demos (default: told from its contents)",
    )
    deep.add_argument(
        "--features",
        metavar="SPEC",
        default="onehot",
        help="onehot (default), rbf[:N] or tile[:TILINGS:TILES]",
    )
    deep.add_argument(
        "--feature-range",
        metavar="RANGE",
        help="rbf/tile range: LOW:HIGH for every dimension, L1:H1,L2:H2,... or a JSON list of "
        "[low, high] pairs (inf leaves a bound open); dimensions still unbounded take their "
        "range from the demonstrations (min/max plus a 5%% margin); write --feature-range=-1:1 "
        "when RANGE starts with a minus sign",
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
    deep.add_argument(
        "--max-timesteps",
        type=int,
        default=None,
        help="let an iteration still climbing (its last window of training reward improved) "
        "go on past --timesteps, in chunks, up to this many steps (default: --timesteps)",
    )
    deep.add_argument(
        "--pretrain-epochs",
        type=int,
        default=0,
        help="fit the policy to the demonstrations (behavioural cloning) for N epochs before "
        "the first w; pi_0 is then the fitted policy (ppo, sac: the actor's likelihood; dqn: "
        "a large margin for the demonstrated actions; default 0: off)",
    )
    deep.add_argument(
        "--relabel-replay-buffer",
        action="store_true",
        help="keep an off-policy learner's replay buffer across w's, its rewards recomputed "
        "as w . phi for each new w (sac, dqn; default: emptied for each w)",
    )
    deep.add_argument(
        "--replay-demonstrations",
        action="store_true",
        help="put the demonstrated transitions into the replay buffer, rewarded w . phi for "
        "each w (sac, dqn)",
    )
    deep.add_argument(
        "--mu-episodes",
        "--evaluation-episodes",
        dest="evaluation_episodes",
        type=int,
        default=20,
        help="Monte Carlo episodes for each mu (20)",
    )
    deep.add_argument(
        "--mu-max-episodes",
        type=int,
        default=None,
        help="run more episodes until the standard error of w . mu reaches --mu-target, up to "
        "this many (default: exactly --mu-episodes)",
    )
    deep.add_argument(
        "--mu-target",
        type=float,
        default=None,
        help="that standard error on the (1 - gamma)-scaled axis, like --scaled-eps (default: "
        "half of --scaled-eps)",
    )
    deep.add_argument(
        "--stop-within-noise",
        type=float,
        default=None,
        metavar="Z",
        help="also stop once the margin is within Z standard errors of --scaled-eps (e.g. "
        "1.96: its 95%% interval reaches eps; the errors of mu_E and of the Monte Carlo mu)",
    )


def run_learn_gymnasium(args: argparse.Namespace) -> int:
    """``learn --env ENV_ID --demos FILE``: projection or max-margin with an SB3 inner loop,
    or GAIL."""
    if not args.demos:
        raise ValueError(f"--env {args.env} is a Gymnasium environment: pass --demos FILE")
    check_gymnasium_run(args)
    from apprenticeship.experiments.learn_gym import learn_gymnasium

    if args.algorithm == "gail":
        return run_gail(args)
    from apprenticeship.features import parse_feature_range

    low, high = parse_feature_range(args.feature_range) if args.feature_range else (None, None)
    with learn_run(args) as options:
        summary, _ = learn_gymnasium(
            args.env,
            args.demos,
            args.features,
            low=low,
            high=high,
            demos_format=args.demos_format,
            inner=args.inner,
            warm_start=args.warm_start,
            gamma=args.gamma,
            timesteps=args.timesteps,
            n_envs=args.n_envs,
            evaluation_episodes=args.evaluation_episodes,
            seed=args.seed,
            normalize=args.normalize,
            patience=args.patience,
            max_timesteps=args.max_timesteps,
            pretrain_epochs=args.pretrain_epochs,
            relabel_replay_buffer=args.relabel_replay_buffer,
            replay_demonstrations=args.replay_demonstrations,
            max_evaluation_episodes=args.mu_max_episodes,
            mu_target=args.mu_target,
            stop_within_noise=args.stop_within_noise,
            **options,
        )
    return report_learn_run(
        args,
        summary,
        _learn_lines(summary),
        lambda plots: (
            f"wrote {args.out} (result, summary.json, inner/ checkpoint"
            + ", plots" * bool(plots)
            + ")"
        ),
    )


def check_gymnasium_run(args: argparse.Namespace) -> None:
    """Before any work: the deep extra is installed, ``--env`` is a registered Gymnasium id
    and ``--demos`` an existing file (and ``--out`` can be created)."""
    import gymnasium

    require_extra("torch", f"learn --env {args.env} (the deep inner loop)", "deep")
    require_extra("stable_baselines3", f"learn --env {args.env} (the deep inner loop)", "deep")
    import apprenticeship.envs  # noqa: F401 - registers the package's environments

    try:
        gymnasium.spec(args.env)
    except gymnasium.error.Error as error:
        raise ValueError(
            f"--env {args.env} is neither a tabular task ({', '.join(TABULAR_ENVIRONMENTS)}) nor a "
            f"registered Gymnasium environment ({error}); check the id (e.g. CartPole-v1)"
        ) from None
    if not Path(args.demos).is_dir():  # a Minari dataset is a directory
        readable_file(args.demos, "--demos")


def _learn_lines(summary: GymLearnSummary) -> list[str]:
    return [
        f"{summary.environment}: {summary.demonstrations} demonstrations, {summary.features} "
        f"features; {summary.algorithm} with {summary.inner} "
        f"({'warm' if summary.warm_start else 'cold'} starts)",
        f"{summary.iterations} iterations ({summary.stop_reason}), {summary.environment_steps:,} "
        f"environment steps, {summary.seconds:.1f} s",
        f"final margin (1 - gamma) t = {summary.scaled_margins[-1]:.4f}"
        + _interval(summary)
        + f"; guarantee |J(mixture) - J(expert)| <= {summary.guarantee:.4f} for every "
        "||w||_2 <= 1 (Monte Carlo mu: add its standard errors)",
    ]


def _interval(summary: GymLearnSummary) -> str:
    """`` +/- 1.96 (1 - gamma) se(t)`` where the margin's standard error is known."""
    if summary.margin_standard_error is None or not summary.margins[-1]:
        return ""
    scale = summary.scaled_margins[-1] / summary.margins[-1]
    return f" +/- {1.96 * scale * summary.margin_standard_error:.4f} (95%)"


def run_gail(args: argparse.Namespace) -> int:
    """``learn --env ENV_ID --demos FILE --algorithm gail``: GAIL's rounds, one line each."""
    import gymnasium

    import apprenticeship.envs  # noqa: F401 - registers the package's environments
    from apprenticeship.baselines.gail import gail
    from apprenticeship.experiments.learn_gym import load_demonstrations_file

    trained = gail(
        lambda: gymnasium.make(args.env),
        load_demonstrations_file(args.demos, args.demos_format),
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
        from apprenticeship.data.storage import DirectoryWriter

        # The policy's parameters as plain arrays (no SB3 zip: loading one unpickles), committed
        # with the summary under one manifest.
        writer = DirectoryWriter(args.out, "gail run")
        state = model.policy.state_dict()
        writer.add_npz("policy.npz", {name: tensor.cpu().numpy() for name, tensor in state.items()})
        writer.add_json("summary.json", summary)
        writer.commit()
    lines = [
        f"round {index + 1}: {steps:,} steps, discriminator accuracy {accuracy:.3f}, "
        f"learner return {value:.3f}"
        for index, (steps, accuracy, value) in enumerate(
            zip(log.environment_steps, log.discriminator_accuracy, log.learner_return, strict=True)
        )
    ]
    return print_summary(summary, "\n".join(lines), as_json=args.json)
