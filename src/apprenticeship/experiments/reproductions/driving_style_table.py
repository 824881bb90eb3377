"""The driving-style experiment's report: normalised returns and the Table-1-style comparison.

The returns are those of every evaluated policy under each style's weights;
:mod:`~apprenticeship.experiments.reproductions.driving_styles` runs the experiment.

Example:
    >>> returns = {"expert": 3.0, "random": 1.0, "mixture": 2.5}
    >>> normalised(returns, "mixture")
    0.75
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from apprenticeship.experiments.report import markdown_row, markdown_separator, total_time_line

__all__ = [
    "format_table",
    "merge_summaries",
    "mixture_returns_by_iteration",
    "normalised",
    "style_returns",
]


def style_returns(style: str, row: Mapping[str, Any]) -> dict[str, float]:
    """The returns ``w . mu`` of every evaluated policy under the style's weights.

    The weights are :data:`~apprenticeship.envs.highway_fast.STYLE_WEIGHTS`; every policy's
    ``mu`` comes from the common evaluation episodes (``expert``, ``random``, ``bc N``;
    ``mixture``: the ``lambda``-weighted sum of the responses' returns, ``nearest``: the
    response nearest to ``mu_E``).
    """
    from apprenticeship.envs.highway_fast import STYLE_WEIGHTS

    weights = np.asarray(STYLE_WEIGHTS[style])
    evaluated = row["evaluated"]
    returns = {
        key: float(weights @ np.asarray(mu)) for key, mu in evaluated.items() if key != "responses"
    }
    responses = np.asarray(evaluated["responses"]) @ weights
    returns["mixture"] = float(np.asarray(row["mixture_weights"]) @ responses)
    returns["nearest"] = float(responses[row["nearest_iteration"]])
    return returns


def mixture_returns_by_iteration(style: str, row: Mapping[str, Any]) -> list[float]:
    """The mixture's return (:func:`style_returns`) after each iteration ``k``.

    The weights of the point nearest to ``mu_E`` in the hull of the learner's ``mu`` of
    ``pi_0 .. pi_k`` (projection's mixture, had the run stopped there), applied to the
    responses' returns on the common evaluation episodes. Empty for a row without
    ``feature_expectations``.
    """
    from apprenticeship.algorithms.mixing import nearest_point_in_hull
    from apprenticeship.envs.highway_fast import STYLE_WEIGHTS

    if "feature_expectations" not in row:
        return []
    mus = np.asarray(row["feature_expectations"])
    responses = np.asarray(row["evaluated"]["responses"]) @ np.asarray(STYLE_WEIGHTS[style])
    return [
        float(nearest_point_in_hull(row["expert"], mus[: k + 1]).weights @ responses[: k + 1])
        for k in range(len(mus))
    ]


def merge_summaries(summaries: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    """One summary of the styles of several runs, for one :func:`format_table`.

    Each style comes from one run only; ``settings`` becomes each style's run settings,
    ``seconds`` the sum.

    Raises:
        ValueError: for no summaries, a style in two of them, or runs with other features or
            discounts.
    """
    if not summaries:
        raise ValueError("merge_summaries needs at least one summary")
    first = summaries[0]
    merged: dict[str, Any] = {
        "features": first["features"],
        "gamma": first["gamma"],
        "settings": {},
        "styles": {},
        "seconds": 0.0,
    }
    for summary in summaries:
        if summary["features"] != first["features"] or summary["gamma"] != first["gamma"]:
            raise ValueError("the summaries must share their features and gamma to be merged")
        for style, row in summary["styles"].items():
            if style in merged["styles"]:
                raise ValueError(f"style {style!r} is in two summaries: merge each style once")
            merged["styles"][style] = row
            merged["settings"][style] = summary["settings"]
        merged["seconds"] += float(summary["seconds"])
    return merged


def normalised(returns: Mapping[str, float], key: str) -> float:
    """``(J - J_random) / (J_expert - J_random)``: 1 is the expert, 0 uniformly random actions."""
    span = returns["expert"] - returns["random"]
    return (returns[key] - returns["random"]) / span if span else math.nan


def format_table(summary: Mapping[str, Any]) -> str:
    """The Table-1-style comparison as Markdown.

    ``(1 - gamma) mu`` per feature (discounted time fractions), expert (the demonstrations)
    against learned (the inner loop's Monte Carlo ``mu``), then margins and the returns of
    :func:`style_returns` (also :func:`normalised`), steps and seconds.
    """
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
    cloned = sorted(_cloned(summary), key=lambda kind: int(kind.split()[1]))  # bc 5 before bc 20
    kinds = ("expert", "mixture", "nearest", *cloned, "random")
    normalised_kinds = ("mixture", "nearest", *cloned)
    lines += [
        "",
        "| style | margin t_0 -> t_n | return " + " / ".join(kinds) + " | normalised "
        + " / ".join(normalised_kinds) + " | learner steps | seconds |",
        markdown_separator(6),
    ]  # fmt: skip
    for style, row in summary["styles"].items():
        margins = " -> ".join(f"{margin:.3f}" for margin in row["margins"])
        returns = style_returns(style, row)
        lines.append(
            markdown_row([
                style,
                margins,
                # "-" where a style was not cloned from that many (a merged summary)
                " / ".join(f"{returns[kind]:.3f}" if kind in returns else "-" for kind in kinds),
                " / ".join(
                    f"{normalised(returns, kind):.2f}" if kind in returns else "-"
                    for kind in normalised_kinds
                ),
                f"{row['training_steps']:.0f}",
                f"{row['seconds']:.0f}",
            ])
        )  # fmt: skip
    by_iteration = []
    for style, row in summary["styles"].items():
        reference = style_returns(style, row)
        after = [
            normalised({**reference, "k": value}, "k")
            for value in mixture_returns_by_iteration(style, row)
        ]
        if after:
            by_iteration.append(markdown_row([style, ", ".join(f"{value:.2f}" for value in after)]))
    if by_iteration:
        lines += [
            "",
            "Normalised mixture after each iteration k (the hull of pi_0 .. pi_k):",
            "",
            "| style | k = 0, 1, ... |",
            markdown_separator(2),
            *by_iteration,
        ]
    # the cells' own seconds: a resumed run's wall time leaves out the stored cells
    lines += ["", total_time_line(sum(row["seconds"] for row in summary["styles"].values()))]
    return "\n".join(lines)


def _cloned(summary: Mapping[str, Any]) -> set[str]:
    """The cloning baselines measured (``bc N``: fitted to N demonstrations)."""
    rows = summary["styles"].values()
    return {key for row in rows for key in row["evaluated"] if key.startswith("bc ")}
