"""Reproduce Abbeel & Ng (2004) Sec. 4.2: five driving styles learned from one demonstration each.

**Experts.** Each style is what a person would be asked to do, written as a reward on the
highway's features (:data:`STYLES`); its expert is the optimal policy for that reward, and it is
demonstrated ONCE, for 1,200 steps (2 minutes at 10 Hz), from the middle lane.

**Feature expectations.** From one long trajectory the discounted sum from ``t = 0`` is a poor
estimate (it sees only the first few hundred steps), so, as the time fractions of the paper's
Table 1 suggest, ``mu_E`` is the time average: ``mu_E = Phi^T D / (1 - gamma)`` with ``D`` the
empirical state distribution of the demonstration. The learner's model starts from that same
``D``, so for a stationary expert the two agree exactly (``d = D / (1 - gamma)``).

**Learning.** Projection with the exact tabular inner loop, 30 iterations (eps = 0); the
learned policy is the mixture. Table 1 compares ``(1 - gamma)`` mu, rescaled to indicator units
(time fractions), for the collision feature and the five lateral positions.
"""

from __future__ import annotations

import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from apprenticeship.algorithms.learner import apprenticeship_learning
from apprenticeship.data.demonstrations import rollout
from apprenticeship.data.storage import holds_directory_lock
from apprenticeship.experiments.report import markdown_row, markdown_separator, total_time_line
from apprenticeship.experiments.reproductions.common import ReproductionRun, SweepOptions
from apprenticeship.experiments.sweep import Cell, Executor
from apprenticeship.feature_expectations import feature_expectations
from apprenticeship.inner_loops.tabular import TabularInnerLoop
from apprenticeship.planning import policy_iteration
from apprenticeship.tabular.policies import MixturePolicy, Policy
from apprenticeship.worlds import highway

COLUMNS = ("collision", "off-road left", "left", "middle", "right", "off-road right")


def _style(lanes: Sequence[float], collision: float) -> tuple[float, ...]:
    weights = np.zeros(highway.N_FEATURES)
    weights[: highway.N_POSITIONS] = lanes
    weights[highway.COLLISION] = collision
    return tuple(float(w) for w in weights)


#: Reward weights of the five styles: lateral positions (off-left, left, middle, right,
#: off-right), then the collision feature.
STYLES: dict[str, tuple[float, ...]] = {
    "nice": _style([-0.3, 0.1, 0.2, 0.3, -0.2], -1.0),
    "nasty": _style([-0.3, 0.0, 0.0, 0.0, -0.3], 1.0),
    "right lane nice": _style([-0.5, -0.3, -0.1, 0.3, 0.1], -1.0),
    "right lane nasty": _style([-0.5, -0.3, -0.2, 0.05, 0.3], 1.0),
    "middle lane": _style([-0.3, -0.3, 0.5, -0.3, -0.3], 0.0),
}
#: Table 1 of the paper: (1 - gamma)-scaled mu_E and learned mu, columns as :data:`COLUMNS`.
PAPER_TABLE1: dict[str, tuple[tuple[float, ...], tuple[float, ...]]] = {
    "nice": ((0, 0, .1325, .2033, .5983, .0658), (.0001, .0004, .0904, .2287, .6041, .0764)),
    "nasty": ((.1167, 0, .0633, .4667, .4700, 0), (.1332, 0, .1045, .3196, .5759, 0)),
    "right lane nice": ((0, 0, 0, .0033, .7058, .2908), (0, 0, 0, 0, .7447, .2554)),
    "right lane nasty": ((.0600, 0, 0, .0033, .2908, .7058), (.0569, 0, 0, 0, .2666, .7334)),
    "middle lane": ((.0600, 0, 0, 1, 0, 0), (.0542, 0, 0, 1, 0, 0)),
}  # fmt: skip
DEMONSTRATION_STEPS = 1200


def _table_columns(mu: np.ndarray, gamma: float) -> list[float]:
    """Collision and the five lateral positions as time fractions."""
    scaled = (1.0 - gamma) * highway.FEATURE_SCALE * np.asarray(mu)
    return [float(scaled[highway.COLLISION])] + [float(v) for v in scaled[: highway.N_POSITIONS]]


#: What a stored cell holds (checked when the store is read).
STYLE_FIELDS = {"expert": "numbers", "learned": "numbers", "expert_exact": "numbers",
                "scaled_margin": "number", "mixture": "list", "demonstration": "list",
                "seconds": "number"}  # fmt: skip


def style_cell(parameters: Mapping[str, Any]) -> dict[str, Any]:
    """Demonstrate one style once and learn it (a sweep cell)."""
    start = time.perf_counter()
    name = parameters["style"]
    weights = np.asarray(STYLES[name])
    model = highway.highway_mdp(spawn_probability=parameters["spawn_probability"])
    expert = policy_iteration(model, weights, evaluation_sweeps=20).policy
    rng = np.random.default_rng([parameters["seed"], list(STYLES).index(name)])
    demonstration = rollout(model, expert, 1, parameters["steps"] - 1, rng)
    states = demonstration.observations
    empirical = np.bincount(states, minlength=model.n_states) / states.size
    learner_model = highway.highway_mdp(
        spawn_probability=parameters["spawn_probability"], initial=empirical
    )
    mu_expert = np.asarray(learner_model.features.T @ empirical).ravel() / (1.0 - model.gamma)
    result = apprenticeship_learning(
        mu_expert,
        TabularInnerLoop(learner_model),
        algorithm="projection",
        eps=0.0,
        max_iterations=parameters["iterations"],
    )
    learned = result.mixture_feature_expectations
    return {
        "expert": _table_columns(mu_expert, model.gamma),
        "learned": _table_columns(learned, model.gamma),
        "expert_exact": _table_columns(feature_expectations(learner_model, expert), model.gamma),
        "scaled_margin": (1.0 - model.gamma) * result.margins[-1],
        # The mixture's components with positive weight: actions, or None for the uniform pi_0.
        "mixture": [
            [float(weight), None if actions is None else actions.tolist()]
            for weight, policy in zip(result.mixture_weights, result.policies, strict=True)
            if weight > 0
            for actions in [policy.deterministic_actions]
        ],
        "demonstration": states.tolist(),
        "seconds": time.perf_counter() - start,
    }


@holds_directory_lock("out", "reproduce highway")
def reproduce_highway(
    out: Path,
    *,
    iterations: int = 30,
    steps: int = DEMONSTRATION_STEPS,
    spawn_probability: float = 0.2,
    seed: int = 0,
    gif_steps: int = 150,
    executor: Executor = "process",
    workers: int | None = None,
    address: str | None = None,
    progress: bool = True,
) -> dict[str, Any]:
    """Learn every style (one sweep cell each) and return the summary.

    Writes a GIF per style of the expert and of the learner (with pillow). The summary holds
    ``styles`` (Table 1's rows, ours and the paper's) and ``seconds``.

    Args:
        out: the output directory (created; its ``cells.jsonl`` is resumed from).
        iterations: projection's iterations per style.
        steps: the demonstration's length.
        spawn_probability: the highway's traffic density.
        seed: the demonstrations' and the GIF drives' seed.
        gif_steps: the length of each GIF.
        executor: ``"process"``, ``"serial"`` or ``"ray"``.
        workers: processes for ``"process"`` (default: all cores).
        address: a Ray cluster address.
        progress: show the sweep's progress bar on a terminal.
    """
    run = ReproductionRun(out, SweepOptions(executor, workers, address, progress))
    cells = [
        Cell(
            f"highway/{name}",
            {
                "style": name,
                "iterations": iterations,
                "steps": steps,
                "spawn_probability": spawn_probability,
                "seed": seed,
            },
        )
        for name in STYLES
    ]
    results = run.sweep(style_cell, cells, "driving styles", STYLE_FIELDS)
    summary: dict[str, Any] = {"styles": {}, "seconds": 0.0}
    model = highway.highway_mdp(spawn_probability=spawn_probability)
    for cell in cells:
        name = cell.parameters["style"]
        result = results[cell.key]
        summary["styles"][name] = {
            key: result[key] for key in ("expert", "learned", "expert_exact", "scaled_margin")
        }
        summary["styles"][name]["paper_expert"] = list(PAPER_TABLE1[name][0])
        summary["styles"][name]["paper_learned"] = list(PAPER_TABLE1[name][1])
        _write_gifs(out, name, model, result, gif_steps, seed)
    summary["seconds"] = run.seconds()
    return summary


def _write_gifs(
    out: Path, name: str, model: Any, result: Mapping[str, Any], steps: int, seed: int
) -> None:
    """An animated GIF of the expert's demonstration and of the learned mixture driving."""
    try:
        from PIL import Image
    except ImportError:  # pillow comes with the plots extra (matplotlib)
        return
    from apprenticeship.envs.highway import render_state
    from apprenticeship.tabular.policies import TabularPolicy

    slug = name.replace(" ", "_")
    policies = [
        TabularPolicy.uniform(highway.N_STATES, highway.N_ACTIONS)
        if actions is None
        else TabularPolicy.deterministic(np.asarray(actions), highway.N_ACTIONS)
        for _, actions in result["mixture"]
    ]
    weights = np.array([weight for weight, _ in result["mixture"]])
    learned: Policy = MixturePolicy(policies, weights / weights.sum())
    drive = rollout(model, learned, 1, steps, np.random.default_rng(seed))
    for label, states in (
        ("expert", result["demonstration"][: steps + 1]),
        ("learned", drive.observations),
    ):
        frames = [
            Image.fromarray(render_state(int(state))).resize((160, 320), Image.Resampling.NEAREST)
            for state in states
        ]
        frames[0].save(
            out / f"{slug}_{label}.gif",
            save_all=True,
            append_images=frames[1:],
            duration=100,
            loop=0,
        )


def format_table(summary: Mapping[str, Any]) -> str:
    """Table 1 side by side with the paper's, as Markdown.

    Args:
        summary: what :func:`reproduce_highway` returns.
    """
    lines = [
        "Table 1: (1 - gamma) feature expectations as time fractions (the paper's in brackets)",
        "",
        "| style | | " + " | ".join(COLUMNS) + " |",  # the unnamed column: mu_E or learned
        markdown_separator(2 + len(COLUMNS)),
    ]
    for name, row in summary["styles"].items():
        for kind in ("expert", "learned"):
            cells = [
                f"{ours:.4f} ({paper:.4f})"
                for ours, paper in zip(row[kind], row[f"paper_{kind}"], strict=True)
            ]
            lines.append(markdown_row([name, "mu_E" if kind == "expert" else "learned", *cells]))
    lines += ["", total_time_line(summary["seconds"])]
    return "\n".join(lines)
