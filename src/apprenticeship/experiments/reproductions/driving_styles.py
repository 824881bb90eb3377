"""The paper's driving-style experiment (Sec. 4.2) on highway-env's ``highway-fast-v0``.

The tabular reproduction (:mod:`~apprenticeship.experiments.reproductions.highway`) learns on
the paper's own small simulator; this one takes the same idea to the simulator the deep-RL
literature uses, with the deep inner loop. Per style of
:data:`~apprenticeship.envs.highway_fast.HIGHWAY_FAST_EXPERTS` (one sweep cell each, resumed
from the store):

1. the scripted expert drives ``episodes`` episodes (reset seeds ``seed, seed + 1, ...``),
   recorded by :func:`~apprenticeship.envs.rollouts.record_demonstrations`; ``mu_E`` is their
   empirical feature expectations on
   :class:`~apprenticeship.envs.highway_fast.HighwayFastFeatures`;
2. projection (``eps = 0``, ``iterations`` best responses) with
   :class:`~apprenticeship.inner_loops.sb3.StableBaselinesInnerLoop` (DQN, warm-started, reward
   ``w . phi``, ``mu`` by Monte Carlo);
3. the response nearest to ``mu_E``, and the expert, each drive one episode into a GIF
   (``STYLE_learned.gif``, ``STYLE_expert.gif``; needs pillow).

Needs the ``highway`` and ``deep`` extras (and ``plots`` for the GIFs). On two shared cores
highway-fast-v0 runs at about 8 steps per second, so the default budget (3 x 1,500 DQN steps
per style) is a small one: the report says how close each style gets, feature by feature.
"""

from __future__ import annotations

import time
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from apprenticeship.experiments.report import markdown_row, markdown_separator, total_time_line
from apprenticeship.experiments.reproductions.common import ReproductionRun, SweepOptions
from apprenticeship.experiments.sweep import Cell

#: DQN settings for highway-fast-v0 (the values highway-env's documentation trains DQN with,
#: a smaller buffer for the small budget); the loop's ``gamma`` is :data:`GAMMA`.
DQN_SETTINGS: Mapping[str, Any] = {
    "policy_kwargs": {"net_arch": [256, 256]},
    "learning_rate": 5e-4,
    "buffer_size": 15_000,
    "learning_starts": 200,
    "batch_size": 32,
    "train_freq": 1,
    "gradient_steps": 1,
    "target_update_interval": 50,
    "exploration_fraction": 0.7,
}
#: The discount of ``mu`` and of the learner (highway-env's DQN examples use 0.8).
GAMMA = 0.8
#: Decisions per highway-fast-v0 episode (30 s at one decision per second).
EPISODE_STEPS = 30


def style_cell(parameters: Mapping[str, Any]) -> dict[str, Any]:
    """Demonstrate one style, learn it with projection over DQN, write its GIFs (a sweep cell)."""
    from apprenticeship._extras import require_extra
    from apprenticeship.algorithms.learner import apprenticeship_learning
    from apprenticeship.envs.highway_fast import (
        HIGHWAY_FAST_EXPERTS,
        STYLE_WEIGHTS,
        HighwayFastFeatures,
        batch_expert,
        make_highway_fast_env,
    )
    from apprenticeship.envs.rollouts import record_demonstrations
    from apprenticeship.feature_expectations import empirical_feature_expectations
    from apprenticeship.inner_loops.sb3 import StableBaselinesInnerLoop

    require_extra("torch", "the driving-style experiment", "deep").set_num_threads(1)
    start = time.perf_counter()
    name, seed = parameters["style"], int(parameters["seed"])
    features = HighwayFastFeatures()
    demonstrations = record_demonstrations(
        make_highway_fast_env(),
        HIGHWAY_FAST_EXPERTS[name],
        parameters["episodes"],
        seed=seed,
        metadata={"env": "highway-fast-v0", "expert": name},
    )
    mu_expert = empirical_feature_expectations(demonstrations, features, GAMMA)
    inner = StableBaselinesInnerLoop(
        make_highway_fast_env,
        features,
        learner="dqn",
        gamma=GAMMA,
        n_envs=1,
        timesteps=parameters["timesteps"],
        evaluation_episodes=parameters["evaluation_episodes"],
        horizon=EPISODE_STEPS,
        seed=seed,
        learner_kwargs=dict(DQN_SETTINGS),
    )
    result = apprenticeship_learning(
        mu_expert,
        inner,
        algorithm="projection",
        eps=0.0,
        max_iterations=parameters["iterations"],
        seed=seed,
    )
    mus = result.feature_expectations
    nearest = int(np.argmin(np.linalg.norm(mus - mu_expert, axis=1)))
    weights = np.asarray(STYLE_WEIGHTS[name])
    steps = sum(record.statistics.get("environment_steps", 0.0) for record in result.history)
    gifs = Path(parameters["gif_dir"])
    gif = write_drive_gif(gifs / f"{name}_learned.gif", result.policies[nearest], seed)
    write_drive_gif(gifs / f"{name}_expert.gif", batch_expert(HIGHWAY_FAST_EXPERTS[name]), seed)
    return {
        "expert": mu_expert.tolist(),
        "mixture": result.mixture_feature_expectations.tolist(),
        "nearest": mus[nearest].tolist(),
        "nearest_iteration": nearest,
        "mixture_weights": result.mixture_weights.tolist(),
        "margins": result.margins,
        "return_expert": float(weights @ mu_expert),
        "return_mixture": float(weights @ result.mixture_feature_expectations),
        "return_nearest": float(weights @ mus[nearest]),
        "return_random": float(weights @ mus[0]),
        "training_steps": float(steps),
        "demonstration_steps": int(sum(len(trajectory.actions) for trajectory in demonstrations)),
        "demonstration_crashes": int(sum(t.terminated for t in demonstrations)),
        "gif": gif,
        "seconds": time.perf_counter() - start,
    }


def write_drive_gif(path: Path, policy: Any, seed: int) -> str | None:
    """One episode (reset seed ``seed + 10_000``) of the batch ``policy`` as an animated GIF
    at ``path`` (64 colours, 4 frames a second); None without pillow (the plots extra)."""
    try:
        from PIL import Image
    except ImportError:
        return None
    from apprenticeship.envs.highway_fast import make_highway_fast_env

    env = make_highway_fast_env(render=True)
    observation, _ = env.reset(seed=seed + 10_000)
    frames = [env.render()]
    done = False
    while not done:
        action = int(np.asarray(policy(np.asarray(observation)[None])).reshape(-1)[0])
        observation, _, terminated, truncated, _ = env.step(action)
        frames.append(env.render())
        done = terminated or truncated
    env.close()
    images = [Image.fromarray(frame).quantize(64) for frame in frames]
    path.parent.mkdir(parents=True, exist_ok=True)
    images[0].save(path, save_all=True, append_images=images[1:], duration=250, loop=0)
    return str(path)


def reproduce_driving_styles(
    out: Path,
    *,
    gif_dir: Path | None = None,
    iterations: int = 3,
    timesteps: int = 1_500,
    episodes: int = 10,
    evaluation_episodes: int = 6,
    seed: int = 0,
    styles: tuple[str, ...] | None = None,
    progress: bool = True,
) -> dict[str, Any]:
    """Learn each style (one cell each, one at a time); return the summary (``styles``: per
    style the expert's, the mixture's and the nearest response's ``mu``, returns, margins,
    steps and seconds; ``features``: the column names; ``seconds``).

    Args:
        out: the output directory (its ``cells.jsonl`` is resumed from).
        gif_dir: where the GIFs go (default ``out``).
        iterations: projection's best responses per style.
        timesteps: DQN steps per best response.
        episodes: the expert's demonstrations.
        evaluation_episodes: Monte Carlo episodes per ``mu``.
        seed: demonstrations, learner and GIF drives.
        styles: a subset of the styles (default all).
        progress: show the sweep's progress bar on a terminal.
    """
    from apprenticeship.envs.highway_fast import HIGHWAY_FAST_EXPERTS, HighwayFastFeatures

    chosen = tuple(HIGHWAY_FAST_EXPERTS) if styles is None else styles
    unknown = [name for name in chosen if name not in HIGHWAY_FAST_EXPERTS]
    if unknown:
        raise ValueError(f"unknown styles {unknown}: use {', '.join(HIGHWAY_FAST_EXPERTS)}")
    run = ReproductionRun(out, SweepOptions("serial", None, None, progress))
    settings = {
        "iterations": iterations,
        "timesteps": timesteps,
        "episodes": episodes,
        "evaluation_episodes": evaluation_episodes,
        "seed": seed,
        "gif_dir": str(out if gif_dir is None else gif_dir),
    }
    cells = [Cell(f"highway-fast/{name}", {"style": name, **settings}) for name in chosen]
    results = run.sweep(style_cell, cells, "driving styles on highway-fast-v0")
    return {
        "features": list(HighwayFastFeatures().names),
        "gamma": GAMMA,
        "settings": {key: value for key, value in settings.items() if key != "gif_dir"},
        "styles": {cell.parameters["style"]: results[cell.key] for cell in cells},
        "seconds": run.seconds(),
    }


def format_table(summary: Mapping[str, Any]) -> str:
    """The Table-1-style comparison as Markdown: ``(1 - gamma) mu`` per feature (discounted
    time fractions), expert against learned, then margins, returns under the style's
    :data:`~apprenticeship.envs.highway_fast.STYLE_WEIGHTS` (also normalised,
    ``(J - J_random) / (J_expert - J_random)``: 1 is the expert, 0 the random ``pi_0``),
    steps and seconds."""
    scale = 1.0 - float(summary["gamma"])
    names = summary["features"]
    lines = [
        f"(1 - gamma) feature expectations (discounted time fractions), gamma = {summary['gamma']}",
        "",
        "| style | policy | " + " | ".join(names) + " |",
        markdown_separator(2 + len(names)),
    ]
    for style, row in summary["styles"].items():
        for label, key in (
            ("expert", "expert"),
            ("mixture", "mixture"),
            (f"nearest (pi_{row['nearest_iteration']})", "nearest"),
        ):
            values = [f"{scale * value:.3f}" for value in row[key]]
            lines.append(markdown_row([style, label, *values]))
    lines += [
        "",
        "| style | margin t_0 -> t_n | return expert / mixture / nearest / random | "
        "normalised mixture / nearest | DQN steps | seconds |",
        markdown_separator(6),
    ]
    for style, row in summary["styles"].items():
        margins = " -> ".join(f"{margin:.3f}" for margin in row["margins"])
        returns = " / ".join(
            f"{row[f'return_{kind}']:.3f}" for kind in ("expert", "mixture", "nearest", "random")
        )
        span = row["return_expert"] - row["return_random"]
        normalised = " / ".join(
            f"{(row[f'return_{kind}'] - row['return_random']) / span:.2f}" if span else "n/a"
            for kind in ("mixture", "nearest")
        )
        lines.append(
            markdown_row([style, margins, returns, normalised, f"{row['training_steps']:.0f}",
                          f"{row['seconds']:.0f}"])
        )  # fmt: skip
    lines += ["", total_time_line(summary["seconds"])]
    return "\n".join(lines)
