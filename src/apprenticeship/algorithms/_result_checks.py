"""The checks of a saved result's fields (``result.json`` and ``arrays.npz``).

They serve :func:`~apprenticeship.algorithms.result.result_from_storable`: each raises
:class:`ResultFormatError` naming the first field that is missing, of the wrong type or shape, not
finite, or inconsistent with the others.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from apprenticeship.errors import ResultFormatError as ResultFormatError
from apprenticeship.tabular.policies import TabularPolicy

RESULT_FORMAT = "apprenticeship.result"
RESULT_VERSION = 1


#: The outer loops a saved result may come from, and the stop reasons they give.
ALGORITHMS = ("projection", "max_margin", "mwal")
STOP_REASONS = (
    "margin <= eps",
    "max_iterations",
    "stalled",
    "within noise",
    "not improving",
    "completed",
    "in progress",
)
META_LISTS = ("margins", "betas", "repeated", "statistics", "wall_seconds")
ARRAY_KEYS = {"mu_expert", "feature_expectations", "weights", "mixture_weights"}
OPTIONAL_ARRAYS = {
    "projection_weights",
    "mu_bar",
    "policy_probabilities",
    "feature_standard_errors",
}


def fail(label: str, message: str) -> ResultFormatError:
    return ResultFormatError(f"{label} is not a consistent saved result: {message}")


def finite_number(value: Any, name: str, label: str, *, optional: bool = False) -> float | None:
    if value is None and optional:
        return None
    try:  # float(10**400) overflows: no float holds it
        number = float(value) if type(value) in (int, float) else math.nan
    except OverflowError:
        number = math.inf
    if not math.isfinite(number):
        raise fail(label, f"{name} must be a finite number, got {str(value)[:40]}")
    return number


def float_array(
    arrays: Mapping[str, np.ndarray], key: str, shape: tuple[int, ...], label: str
) -> np.ndarray:
    array = arrays[key]
    if array.dtype.kind != "f" or array.shape != shape:
        raise fail(label, f"{key} must be a float array of shape {shape}, got "
                           f"{array.dtype} {array.shape}")  # fmt: skip
    if not np.isfinite(array).all():
        raise fail(label, f"{key} holds NaN or infinite values")
    return array.astype(np.float64)


def distribution(array: np.ndarray, key: str, label: str) -> None:
    if (array < -1e-9).any() or abs(float(array.sum()) - 1.0) > 1e-6:
        raise fail(label, f"{key} must be non-negative and sum to 1")


def check_meta(meta: Any, label: str, n_records: int) -> None:
    """The scalars and per-iteration lists of ``result.json``."""
    if not isinstance(meta, dict):
        raise fail(label, "result.json must hold a JSON object")
    if meta.get("format") != RESULT_FORMAT or meta.get("version") != RESULT_VERSION:
        raise fail(label, f"result.json is not an {RESULT_FORMAT} of version {RESULT_VERSION}")
    if meta.get("algorithm") not in ALGORITHMS:
        raise fail(label, f"unknown algorithm {meta.get('algorithm')!r}; known: {ALGORITHMS}")
    if meta.get("stop_reason") not in STOP_REASONS:
        raise fail(label, f"unknown stop_reason {meta.get('stop_reason')!r}")
    if not isinstance(meta.get("converged"), bool):
        raise fail(label, "converged must be true or false")
    for key in ("eps", "gamma", "guarantee"):
        if key not in meta:
            raise fail(label, f"result.json has no {key!r} (null where unknown, for gamma)")
    if finite_number(meta.get("eps"), "eps", label) < 0:  # type: ignore[operator]
        raise fail(label, "eps must be >= 0")
    gamma = finite_number(meta.get("gamma"), "gamma", label, optional=True)
    if gamma is not None and not 0.0 <= gamma < 1.0:
        raise fail(label, f"gamma must lie in [0, 1), got {gamma}")
    for key in META_LISTS:
        if not isinstance(meta.get(key), list) or len(meta[key]) != n_records:
            raise fail(label, f"{key} must be a list of {n_records} entries, one per iteration")
    for index in range(n_records):
        finite_number(meta["margins"][index], f"margins[{index}]", label)
        finite_number(meta["betas"][index], f"betas[{index}]", label, optional=True)
        if finite_number(meta["wall_seconds"][index], "wall_seconds", label) < 0:  # type: ignore[operator]
            raise fail(label, "wall_seconds must be >= 0")
        if not isinstance(meta["repeated"][index], bool):
            raise fail(label, f"repeated[{index}] must be true or false")
        statistics = meta["statistics"][index]
        if not isinstance(statistics, dict) or not all(
            isinstance(value, (int, float)) and not isinstance(value, bool)
            for value in statistics.values()
        ):
            raise fail(label, f"statistics[{index}] must map names to numbers")
    # Optional (results saved before standard errors were recorded have none).
    errors = meta.get("margin_standard_errors")
    if errors is not None:
        if not isinstance(errors, list) or len(errors) != n_records:
            raise fail(label, f"margin_standard_errors must be a list of {n_records} entries")
        for index, value in enumerate(errors):
            number = finite_number(value, f"margin_standard_errors[{index}]", label, optional=True)
            if number is not None and number < 0:
                raise fail(label, "margin_standard_errors must be >= 0")
    if meta.get("policy_kind") not in ("tabular", "label"):
        raise fail(label, "policy_kind must be 'tabular' or 'label'")


def stored_policies(
    meta: Mapping[str, Any], arrays: Mapping[str, np.ndarray], label: str, n_records: int
) -> tuple[Any, ...]:
    """Exactly one policy per iteration: tabular probabilities or stored labels."""
    if meta["policy_kind"] == "label":
        labels = meta.get("policy_labels")
        if "policy_probabilities" in arrays or not isinstance(labels, list):
            raise fail(label, "a result of policy labels holds a policy_labels list only")
        if len(labels) != n_records or not all(
            isinstance(item, (int, float, str)) and not isinstance(item, bool) for item in labels
        ):
            raise fail(label, f"policy_labels must hold {n_records} numbers or strings")
        return tuple(labels)
    probabilities = arrays.get("policy_probabilities")
    if probabilities is None or probabilities.ndim != 3 or probabilities.shape[0] != n_records:
        raise fail(label, f"policy_probabilities must hold {n_records} tabular policies")
    if probabilities.dtype.kind != "f":
        raise fail(label, "policy_probabilities must be a float array")
    try:
        return tuple(TabularPolicy(p) for p in probabilities)
    except (ValueError, TypeError) as error:
        raise fail(label, f"a stored policy is invalid: {error}") from error


def check_consistency(
    meta: Mapping[str, Any],
    mu_expert: np.ndarray,
    mus: np.ndarray,
    mu_bars: np.ndarray | None,
    projection: np.ndarray | None,
    guarantee: float,
    label: str,
) -> None:
    """The fields against each other, as the outer loops produce them.

    Every algorithm: ``converged`` is ``margin <= eps`` at the last iteration, and a
    ``"margin <= eps"`` stop is a converged run. Projection and max-margin: the margins never
    grow (projection's ``mu_bar`` moves to the nearest point of a segment holding it, max-margin's
    margin is the distance to a growing hull) and the mixture's guarantee is at most the last
    margin (the mixture is the hull's nearest point) or is ``pi_0``'s margin ``t_0`` (the mixture
    kept on ``pi_0`` within the noise); projection: ``margin_i`` is
    ``||mu_E - mu_bar_i||``, the last ``mu_bar`` is ``projection_weights @ mu``, ``beta`` is
    unset at iteration 0 and in ``[0, 1]`` after; max-margin records no ``beta``.
    """
    margins = np.array(meta["margins"], dtype=np.float64)
    scale = 1.0 + float(np.abs(mu_expert).max()) + float(np.abs(mus).max())
    tolerance = 1e-7 * scale
    eps = float(meta["eps"])
    if meta["converged"] != bool(margins[-1] <= eps):
        relation = "<=" if margins[-1] <= eps else ">"
        raise fail(label, f"converged is {meta['converged']} but the last margin {margins[-1]} "
                          f"is {relation} eps {eps}")  # fmt: skip
    if meta["stop_reason"] == "margin <= eps" and not meta["converged"]:
        raise fail(label, "a run stopped by 'margin <= eps' must have converged")
    algorithm = meta["algorithm"]
    if algorithm not in ("projection", "max_margin"):
        return
    if (margins < -tolerance).any() or (np.diff(margins) > tolerance).any():
        raise fail(label, f"{algorithm}'s margins must be >= 0 and never grow")
    # the mixture is the hull's nearest point, or pi_0 alone where it did not beat pi_0 beyond
    # the noise (``keep_initial_within_noise``): then the guarantee is pi_0's margin t_0
    if guarantee > margins[-1] + tolerance and abs(guarantee - margins[0]) > tolerance:
        raise fail(
            label,
            f"the guarantee {guarantee} exceeds the last margin {margins[-1]} and is not "
            f"pi_0's margin {margins[0]}",
        )
    betas = meta["betas"]
    if algorithm == "max_margin":
        if projection is not None or any(beta is not None for beta in betas):
            raise fail(label, "a max_margin result records no projection weights or betas")
        return
    if projection is None or mu_bars is None:
        raise fail(label, "a projection result records projection_weights and mu_bar")
    if betas[0] is not None or any(beta is None or not 0.0 <= beta <= 1.0 for beta in betas[1:]):
        raise fail(label, "projection's beta is null at iteration 0 and in [0, 1] after")
    with np.errstate(over="ignore"):  # a damaged file's huge values give inf: refused below
        distances = np.linalg.norm(mu_expert - mu_bars, axis=1)
    if not np.allclose(distances, margins, rtol=1e-7, atol=tolerance):
        raise fail(label, "projection's margins are not the distances ||mu_E - mu_bar||")
    if not np.allclose(projection @ mus, mu_bars[-1], rtol=1e-7, atol=tolerance):
        raise fail(label, "the last mu_bar is not projection_weights @ feature_expectations")
