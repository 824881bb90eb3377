"""The deep run: ``learn --env ENV_ID`` on a Gymnasium environment, and GAIL.

:mod:`apprenticeship.cli.learn` parses ``learn`` (the inner loop's options generated from its
settings) and hands a non-tabular ``--env`` to :func:`run_learn_gymnasium`. The deep extra
(gymnasium, stable-baselines3, torch) is imported only when such a run starts.
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import asdict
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
from apprenticeship.cli.options import changed_settings, settings_values, with_flags

if TYPE_CHECKING:
    from apprenticeship.experiments.feature_specs import FeatureChoice
    from apprenticeship.experiments.learn_gym import GymLearnSummary
    from apprenticeship.inner_loops.sb3_settings import StableBaselinesSettings


def run_learn_gymnasium(args: argparse.Namespace) -> int:
    """Run ``learn --env ENV_ID --demos FILE``: projection or max-margin over SB3, or GAIL.

    Projection and max-margin run with an SB3 inner loop.
    """
    if not args.demos:
        raise ValueError(f"--env {args.env} is a Gymnasium environment: pass --demos FILE")
    check_gymnasium_run(args)
    if args.algorithm == "gail":
        return run_gail(args)
    from apprenticeship.experiments.learn_gym import learn_gymnasium
    from apprenticeship.experiments.runs import plot_run
    from apprenticeship.features import parse_feature_range

    settings = command_line_settings(args)
    low, high = parse_feature_range(args.feature_range) if args.feature_range else (None, None)
    with learn_run(args) as options:
        outcome = learn_gymnasium(
            args.env,
            args.demos,
            args.features,
            settings,
            low=low,
            high=high,
            demos_format=args.demos_format,
            gamma=args.gamma,
            seed=args.seed,
            stop_within_noise=args.stop_within_noise or None,
            stop_not_improving=args.stop_not_improving or None,
            on_auto_features=say_feature_choice,
            **options,
        )
    return report_learn_run(
        args,
        outcome.summary,
        _learn_lines(outcome.summary),
        lambda plots: (
            f"wrote {args.out} (result, summary.json, inner/ checkpoint, components/"
            + ", plots" * bool(plots)
            + ")"
        ),
        plot=plot_run,
    )


def say_feature_choice(choice: FeatureChoice) -> None:
    """Say on stderr what ``--features auto`` chose, and why (once the demonstrations are read)."""
    print(f"--features auto: {choice.spec} ({choice.reason})", file=sys.stderr)


def command_line_settings(args: argparse.Namespace) -> StableBaselinesSettings:
    """The inner loop's settings from the generated options; a refused value names its flag.

    The standard-error target is on the scaled axis, like ``--scaled-eps``.

    Raises:
        ValueError: from the settings' validation, with the fields spelled as flags.
    """
    from apprenticeship.experiments.learn_gym import settings_on_scaled_axis

    values = settings_values(args)
    if args.learner_setting:  # --learner-setting KEY=JSON over --learner-kwargs
        values["learner_kwargs"] = {**values["learner_kwargs"], **dict(args.learner_setting)}
    try:
        return settings_on_scaled_axis(values, gamma=args.gamma, scaled_eps=args.scaled_eps)
    except ValueError as error:
        raise ValueError(with_flags(str(error))) from None


def check_gymnasium_run(args: argparse.Namespace) -> None:
    """Check the deep run's inputs before any work.

    The deep extra is installed, ``--env`` is a registered Gymnasium id (``module:EnvId`` imports
    ``module`` first, as ``gymnasium.make`` does) and ``--demos`` an existing file (and ``--out``
    can be created).
    """
    import gymnasium

    if args.stop_not_improving < 0:
        raise ValueError("--stop-not-improving must be >= 0 (0: never)")
    require_extra("torch", f"learn --env {args.env} (the deep inner loop)", "deep")
    require_extra("stable_baselines3", f"learn --env {args.env} (the deep inner loop)", "deep")
    import apprenticeship.envs  # noqa: F401 - registers the package's environments

    module, _, env_name = args.env.rpartition(":")  # Gymnasium's module:EnvId form
    if module:
        import importlib

        try:
            importlib.import_module(module)
        except ImportError as error:
            raise ValueError(
                f"--env {args.env}: cannot import {module!r} ({error}); install the package "
                "that registers the environment"
            ) from None
    try:
        gymnasium.spec(env_name)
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
        f"features ({summary.feature_spec}); {summary.algorithm} with {summary.inner} "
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


#: The inner-loop options GAIL uses (its PPO's steps per round and environments); the others
#: are refused with ``--algorithm gail``.
GAIL_OPTIONS = ("--timesteps", "--n-envs")

#: ``learn --features`` when it is not given: the observation space chooses
#: (:func:`~apprenticeship.experiments.feature_specs.auto_feature_spec`).
FEATURES_DEFAULT = "auto"

#: The command line's defaults of the outer loop's stops for Gymnasium runs (``learn``'s
#: ``--stop-within-noise`` and ``--stop-not-improving``; 0 turns either off).
STOP_WITHIN_NOISE = 1.96
STOP_NOT_IMPROVING = 3


def run_gail(args: argparse.Namespace) -> int:
    """``learn --env ENV_ID --demos FILE --algorithm gail``: GAIL's rounds, one line each."""
    from apprenticeship.experiments.learn_gail import learn_gail

    ignored = {
        "--features": args.features != FEATURES_DEFAULT,
        "--feature-range": args.feature_range is not None,
        "--stop-within-noise": args.stop_within_noise not in (0.0, STOP_WITHIN_NOISE),
        "--stop-not-improving": args.stop_not_improving not in (0, STOP_NOT_IMPROVING),
    }
    unused = [flag for flag in changed_settings(args) if flag not in GAIL_OPTIONS]
    unused += [flag for flag, given in ignored.items() if given]
    if unused:
        raise ValueError(
            f"{unused[0]} does not apply to --algorithm gail (it trains PPO for --timesteps "
            f"steps per round with --n-envs environments); drop {', '.join(unused)}"
        )
    settings = command_line_settings(args)
    summary = learn_gail(
        args.env,
        args.demos,
        rounds=args.max_iterations,
        steps=settings.timesteps,
        n_envs=settings.n_envs,
        gamma=args.gamma,
        seed=args.seed,
        demos_format=args.demos_format,
        out=Path(args.out) if args.out else None,
    )
    lines = [
        f"round {index + 1}: {steps:,} steps, discriminator accuracy {accuracy:.3f}, "
        f"learner return {value:.3f}"
        for index, (steps, accuracy, value) in enumerate(
            zip(
                summary.environment_steps,
                summary.discriminator_accuracy,
                summary.learner_return,
                strict=True,
            )
        )
    ]
    return print_summary(asdict(summary), "\n".join(lines), as_json=args.json)
