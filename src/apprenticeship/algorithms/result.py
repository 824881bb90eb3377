"""The outcome of an apprenticeship run: its history, policies, mixture and guarantee.

Saved as a directory holding ``result.json`` (scalars, statistics, metadata) and ``arrays.npz``
(every vector and, for tabular policies, their probabilities), committed by ``manifest.json``;
loading uses no pickle and checks every field (:class:`ResultFormatError` otherwise).
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from apprenticeship._validation import frozen, stable_norm
from apprenticeship.algorithms._result_checks import (
    ARRAY_KEYS,
    OPTIONAL_ARRAYS,
    RESULT_FORMAT,
    RESULT_VERSION,
    ResultFormatError,
    check_consistency,
    check_meta,
    distribution,
    fail,
    finite_number,
    float_array,
    stored_policies,
)
from apprenticeship.data.storage import (
    MANIFEST_NAME,
    CommittedDirectory,
    DirectoryWriter,
    read_json,
    read_npz,
)
from apprenticeship.tabular.policies import MixturePolicy, TabularPolicy

__all__ = [
    "MAX_RESULT_BYTES",
    "RESULT_FILES",
    "ApprenticeshipResult",
    "IterationRecord",
    "ResultFormatError",
    "load_committed_result",
    "load_result",
    "result_from_storable",
    "stage_result",
]

#: The files of a saved result.
RESULT_FILES = ("result.json", "arrays.npz")
#: The most bytes a result's ``arrays.npz`` may declare unless the caller allows more.
MAX_RESULT_BYTES = 2**30


def _freeze(instance: object, names: tuple[str, ...]) -> None:
    """Replace each array field (``None`` stays) by a read-only float copy.

    The record neither shares memory with what it was built from nor can be edited in place.
    """
    for name in names:
        value = getattr(instance, name)
        if value is not None:
            object.__setattr__(instance, name, frozen(value, np.float64))


@dataclass(frozen=True, eq=False)
class IterationRecord:
    """One outer iteration ``i``.

    Attributes:
        iteration: ``i`` (0 is the initial policy).
        weights: the reward weights the inner loop answered to produce ``mu_i`` (unit ``w_hat``
            for projection and max-margin, simplex weights for MWAL; ``None`` for ``i = 0``).
        feature_expectations: ``mu_i``.
        margin: ``t_i``, the distance from ``mu_E`` to what the learner can reach after this
            iteration (``||mu_E - mu_bar_i||`` for projection; the max-margin value for
            max-margin; MWAL's largest feature shortfall ``max_j (mu_E - mu_mix)_j``).
        mu_bar: projection's ``mu_bar_i`` (``None`` for max-margin).
        beta: projection's step in ``[0, 1]`` (``None`` for ``i = 0`` and max-margin).
        repeated: ``mu_i`` equals an earlier ``mu_j`` (the inner loop returned a known policy).
        statistics: the inner loop's numbers (iterations, seconds, ...) and the outer step's
            seconds (``step_seconds``).
        wall_seconds: time since the run started, at the end of this iteration.
        feature_standard_error: the standard error of each feature of ``mu_i`` where the inner
            loop estimated it (Monte Carlo); ``None`` where ``mu_i`` is exact.
        margin_standard_error: the standard error of ``t_i`` propagated from those of ``mu_E``
            and the ``mu_j`` (see
            :func:`~apprenticeship.algorithms.stopping.margin_standard_error`); ``None`` where
            everything is exact or ``t_i`` is not a distance to a combination of the ``mu_j``
            (MWAL).
    """

    iteration: int
    weights: np.ndarray | None
    feature_expectations: np.ndarray
    margin: float
    mu_bar: np.ndarray | None = None
    beta: float | None = None
    repeated: bool = False
    statistics: Mapping[str, float] = field(default_factory=dict)
    wall_seconds: float = 0.0
    feature_standard_error: np.ndarray | None = None
    margin_standard_error: float | None = None

    def __post_init__(self) -> None:
        _freeze(self, ("weights", "feature_expectations", "mu_bar", "feature_standard_error"))
        object.__setattr__(self, "statistics", dict(self.statistics))

    def margin_interval(self, z: float = 1.96) -> tuple[float, float] | None:
        """``t_i -/+ z * se(t_i)``, or ``None`` without a standard error.

        A 95% interval for the default ``z``; the lower end is clipped at 0.
        """
        if self.margin_standard_error is None:
            return None
        half = z * self.margin_standard_error
        return max(self.margin - half, 0.0), self.margin + half


@dataclass(frozen=True, eq=False)
class ApprenticeshipResult:
    """Everything a run produced. See :attr:`guarantee` for what it promises.

    Attributes:
        algorithm: ``"projection"``, ``"max_margin"`` or ``"mwal"``.
        mu_expert: the ``mu_E`` the run matched.
        eps: the stopping threshold on the margin.
        history: one :class:`IterationRecord` per iteration, starting at 0.
        policies: ``pi_0 .. pi_n`` as the inner loop returned them.
        mixture_weights: ``lambda`` minimising ``||mu_E - sum_i lambda_i mu_i||_2`` on the simplex.
        projection_weights: projection's incrementally tracked ``lambda`` (``mu_bar = lambda @
            mu``), or ``None`` for max-margin.
        converged: whether the margin reached ``eps``.
        stop_reason: ``"margin <= eps"``, ``"max_iterations"``, ``"stalled"`` (the inner loop
            returned a known ``mu`` and the margin stopped shrinking), ``"within noise"`` (the
            margin's confidence interval reached ``eps``: ``stop_within_noise``) or ``"not
            improving"`` (the margin stopped falling: ``stop_not_improving``); MWAL:
            ``"completed"`` (all ``T`` rounds) or ``"in progress"`` (a checkpoint).
        gamma: the discount, if known, for the ``(1 - gamma)``-scaled figures the paper plots.
    """

    algorithm: str
    mu_expert: np.ndarray
    eps: float
    history: tuple[IterationRecord, ...]
    policies: tuple[Any, ...]
    mixture_weights: np.ndarray
    projection_weights: np.ndarray | None
    converged: bool
    stop_reason: str
    gamma: float | None = None

    def __post_init__(self) -> None:
        _freeze(self, ("mu_expert", "mixture_weights", "projection_weights"))
        object.__setattr__(self, "history", tuple(self.history))
        object.__setattr__(self, "policies", tuple(self.policies))

    # ------------------------------------------------------------------ derived views
    @property
    def iterations(self) -> int:
        """Number of inner-loop calls (the last iteration index)."""
        return len(self.history) - 1

    @property
    def margins(self) -> list[float]:
        """``t_0, t_1, ...``: the margin after each iteration."""
        return [record.margin for record in self.history]

    @property
    def margin_standard_errors(self) -> list[float | None]:
        """The standard error of each ``t_i`` (``None`` where not known)."""
        return [record.margin_standard_error for record in self.history]

    @property
    def weights(self) -> list[np.ndarray]:
        """The unit weights given to the inner loop, for iterations 1, 2, ..."""
        return [record.weights for record in self.history if record.weights is not None]

    @property
    def feature_expectations(self) -> np.ndarray:
        """All ``mu_i`` as rows, shape ``(n + 1, k)``."""
        return np.array([record.feature_expectations for record in self.history])

    @property
    def mixture_feature_expectations(self) -> np.ndarray:
        """``sum_i lambda_i mu_i``: the mixture policy's feature expectations."""
        return np.asarray(self.mixture_weights @ self.feature_expectations)

    @property
    def guarantee(self) -> float:
        """``||mu(mixture) - mu_E||_2``, relative to the ``mu_E`` given.

        It bounds ``|J(mixture) - J(expert)|`` for every reward ``w . phi`` with
        ``||w||_2 <= 1`` (Cauchy-Schwarz).
        """
        return stable_norm(self.mixture_feature_expectations - self.mu_expert)

    @property
    def scaled_guarantee(self) -> float | None:
        """``(1 - gamma)`` times :attr:`guarantee`, the axis of the paper's plots."""
        return None if self.gamma is None else (1.0 - self.gamma) * self.guarantee

    def mixture_policy(self) -> MixturePolicy:
        """The mixture as an :class:`~apprenticeship.MixturePolicy` (tabular policies only)."""
        if not all(isinstance(policy, TabularPolicy) for policy in self.policies):
            raise TypeError(
                "mixture_policy() needs TabularPolicy components; a deep run's mixture is "
                "episode_mixture_policy() (one component drawn per episode)"
            )
        return MixturePolicy(list(self.policies), self.mixture_weights)

    def episode_mixture_policy(self) -> Any:
        """The mixture of the deep runs' batch policies, one component drawn per episode.

        The policies map ``policy(observations) -> actions``; the mixture is an
        :class:`~apprenticeship.envs.policies.EpisodeMixturePolicy` (needs Gymnasium). A
        deep run saved with ``--out`` reads back with its components by
        :func:`~apprenticeship.experiments.deep_run.load_deep_run`.

        Raises:
            TypeError: a component is not callable (a label read back from a result file).
        """
        from apprenticeship.envs.policies import EpisodeMixturePolicy

        if not all(callable(policy) for policy in self.policies):
            raise TypeError(
                "the components are labels, not policies (a result read back by load_result); "
                "read a deep run saved with --out by load_deep_run(DIR) instead"
            )
        return EpisodeMixturePolicy(self.policies, self.mixture_weights)

    def values(self, weights: npt.ArrayLike) -> np.ndarray:
        """``J(pi_i) = w . mu_i`` of every policy for the reward ``w . phi``.

        Exact when the inner loop's ``mu`` is; the mixture's is
        ``mixture_weights @ values(w)``.
        """
        return np.asarray(self.feature_expectations @ np.asarray(weights, np.float64))

    def best_policy_index(self, true_weights: npt.ArrayLike) -> int:
        """The index of the policy with the highest ``w* . mu_i`` (the paper's "inspection")."""
        return int(np.argmax(self.values(true_weights)))

    def __repr__(self) -> str:
        return (
            f"ApprenticeshipResult(algorithm={self.algorithm!r}, iterations={self.iterations}, "
            f"margin={self.margins[-1]:.4g}, guarantee={self.guarantee:.4g}, "
            f"converged={self.converged}, stop_reason={self.stop_reason!r})"
        )

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, ApprenticeshipResult):
            return NotImplemented
        meta, arrays = _to_storable(self)
        other_meta, other_arrays = _to_storable(other)
        return (
            meta == other_meta
            and arrays.keys() == other_arrays.keys()
            and all(np.array_equal(arrays[key], other_arrays[key]) for key in arrays)
        )

    __hash__ = None  # type: ignore[assignment]

    # ------------------------------------------------------------------ persistence
    def save(self, directory: str | os.PathLike[str]) -> Path:
        """Write ``result.json`` and ``arrays.npz`` into ``directory``, committed together.

        The directory is created if needed; the files are committed under ``manifest.json``
        (see :mod:`apprenticeship.data.storage`): a reader sees the previous result or this
        one, never a mix.
        """
        folder = Path(directory)
        writer = DirectoryWriter(folder, "result")
        stage_result(writer, self)
        writer.commit()
        return folder

    @classmethod
    def load(
        cls, directory: str | os.PathLike[str], *, max_bytes: int = MAX_RESULT_BYTES
    ) -> ApprenticeshipResult:
        """Read a result written by :meth:`save`, checking every field.

        With a ``manifest.json`` the files must match its digests; without one (a result
        copied as its two files) they are read as they are. Either way they are validated.

        Args:
            directory: the result's directory.
            max_bytes: the most bytes ``arrays.npz`` may declare (checked before reading).

        Raises:
            ResultFormatError: naming what is missing, damaged or inconsistent.
        """
        return load_result(directory, max_bytes=max_bytes)

    # ------------------------------------------------------------------ rich views
    def to_dataframe(self) -> Any:
        """One row per iteration as a ``pandas.DataFrame`` (needs pandas, imported here).

        Columns: ``iteration``, ``margin``, ``scaled_margin`` (``(1 - gamma) t``, NaN without
        ``gamma``), ``beta``, ``repeated``, ``mixture_weight`` (``lambda_i``), ``wall_seconds``,
        ``margin_standard_error`` (NaN where exact), then the inner loop's statistics (one
        column per key).
        """
        from apprenticeship._extras import require_extra

        pd = require_extra("pandas", "to_dataframe()")
        scale = np.nan if self.gamma is None else 1.0 - self.gamma
        rows = [
            {
                "iteration": record.iteration,
                "margin": record.margin,
                "scaled_margin": scale * record.margin,
                "beta": np.nan if record.beta is None else record.beta,
                "repeated": record.repeated,
                "mixture_weight": float(weight),
                "wall_seconds": record.wall_seconds,
                "margin_standard_error": (
                    np.nan if record.margin_standard_error is None else record.margin_standard_error
                ),
                **dict(record.statistics),
            }
            for record, weight in zip(self.history, self.mixture_weights, strict=True)
        ]
        return pd.DataFrame(rows).set_index("iteration")

    def plot(self) -> Any:
        """The run at a glance: margin per iteration, ``mu`` per feature (needs matplotlib).

        The margin per iteration (log scale) with ``eps`` and the guarantee, and ``mu_E``
        against the mixture's ``mu`` feature by feature (both ``(1 - gamma)``-scaled when
        ``gamma`` is known).

        Returns:
            The ``matplotlib.figure.Figure`` (drawn with the session's backend).
        """
        from apprenticeship._extras import require_extra

        plt = require_extra("matplotlib.pyplot", "plot()")
        scale, prefix = (1.0, "") if self.gamma is None else (1.0 - self.gamma, "(1 - gamma) ")
        figure, (left, right) = plt.subplots(1, 2, figsize=(10, 3.8), layout="constrained")
        left.semilogy(range(len(self.history)), scale * np.asarray(self.margins), marker="o",
                      label="margin t")  # fmt: skip
        if self.eps > 0:
            left.axhline(scale * self.eps, color="grey", linestyle="--", label="eps")
        left.axhline(scale * self.guarantee, color="tab:green", linestyle=":",
                     label="guarantee ||mu(mixture) - mu_E||")  # fmt: skip
        left.set_xlabel("iteration")
        left.set_ylabel(f"{prefix}margin")
        left.set_title(f"{self.algorithm}: {self.iterations} iterations (stop: {self.stop_reason})")
        left.legend(fontsize=8)
        index = np.arange(self.mu_expert.size)
        right.bar(index - 0.2, scale * self.mu_expert, width=0.4, label="expert mu_E")
        right.bar(index + 0.2, scale * self.mixture_feature_expectations, width=0.4,
                  label="mixture mu")  # fmt: skip
        right.set_xlabel("feature")
        right.set_ylabel(f"{prefix}feature expectation")
        right.legend(fontsize=8)
        return figure


def _to_storable(result: ApprenticeshipResult) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    history = result.history
    n_features = result.mu_expert.shape[0]
    arrays: dict[str, np.ndarray] = {
        "mu_expert": result.mu_expert,
        "feature_expectations": result.feature_expectations,
        "weights": np.array([r.weights for r in history[1:]]).reshape(-1, n_features),
        "mixture_weights": result.mixture_weights,
    }
    if result.projection_weights is not None:
        arrays["projection_weights"] = result.projection_weights
        arrays["mu_bar"] = np.array([r.mu_bar for r in history])
    if all(record.feature_standard_error is not None for record in history):
        arrays["feature_standard_errors"] = np.array(
            [record.feature_standard_error for record in history]
        )
    if all(isinstance(policy, TabularPolicy) for policy in result.policies):
        policy_kind = "tabular"
        arrays["policy_probabilities"] = np.array([p.probabilities for p in result.policies])
        labels: list[Any] = []
    else:
        policy_kind = "label"
        labels = [p if isinstance(p, (int, float, str)) else repr(p) for p in result.policies]
    meta = {
        "format": RESULT_FORMAT,
        "version": RESULT_VERSION,
        "algorithm": result.algorithm,
        "eps": result.eps,
        "converged": result.converged,
        "stop_reason": result.stop_reason,
        "gamma": result.gamma,
        "policy_kind": policy_kind,
        "policy_labels": labels,
        "margins": [r.margin for r in history],
        "betas": [r.beta for r in history],
        "repeated": [r.repeated for r in history],
        "statistics": [dict(r.statistics) for r in history],
        "wall_seconds": [r.wall_seconds for r in history],
        "guarantee": result.guarantee,
    }
    if any(record.margin_standard_error is not None for record in history):
        meta["margin_standard_errors"] = [record.margin_standard_error for record in history]
    return meta, arrays


def stage_result(writer: DirectoryWriter, result: ApprenticeshipResult) -> None:
    """Stage ``result``'s two files in ``writer`` (committed with whatever else it holds)."""
    meta, arrays = _to_storable(result)
    writer.add_npz("arrays.npz", arrays)
    writer.add_json("result.json", meta)


def load_result(
    directory: str | os.PathLike[str], *, max_bytes: int = MAX_RESULT_BYTES
) -> ApprenticeshipResult:
    """Read and validate a saved result (see :meth:`ApprenticeshipResult.load`)."""
    folder = Path(directory)
    if (folder / MANIFEST_NAME).exists():
        return load_committed_result(
            CommittedDirectory.open(folder, "result", error=ResultFormatError), max_bytes
        )
    if not (folder / "result.json").exists():
        raise ResultFormatError(f"{folder} does not hold a readable result (no result.json)")
    meta = read_json(folder / "result.json", error=ResultFormatError)
    arrays = read_npz(
        folder / "arrays.npz", budget=max_bytes, error=ResultFormatError,
        what="result arrays file", allowed=ARRAY_KEYS | OPTIONAL_ARRAYS,
    )  # fmt: skip
    return result_from_storable(meta, arrays, str(folder))


def load_committed_result(
    committed: CommittedDirectory, max_bytes: int = MAX_RESULT_BYTES
) -> ApprenticeshipResult:
    """The result among a committed directory's files (their digests checked)."""
    meta = committed.read_json("result.json")
    arrays = committed.read_npz(
        "arrays.npz", budget=max_bytes, allowed=ARRAY_KEYS | OPTIONAL_ARRAYS
    )
    return result_from_storable(meta, arrays, str(committed.folder))


def result_from_storable(
    meta: Any, arrays: Mapping[str, np.ndarray], label: str = "the result"
) -> ApprenticeshipResult:
    """Rebuild a result from ``result.json`` and ``arrays.npz``, checking every field.

    Raises:
        ResultFormatError: naming the first field that is missing, of the wrong type or shape,
            not finite, or inconsistent with the others.
    """
    missing, unknown = ARRAY_KEYS - arrays.keys(), arrays.keys() - ARRAY_KEYS - OPTIONAL_ARRAYS
    if missing or unknown:
        raise fail(label, f"arrays.npz: missing {sorted(missing)}, unexpected {sorted(unknown)}")
    mus_raw, mu_raw = arrays["feature_expectations"], arrays["mu_expert"]
    if mu_raw.ndim != 1 or mu_raw.shape[0] < 1 or mus_raw.ndim != 2 or mus_raw.shape[0] < 1:
        raise fail(label, "mu_expert must be a vector and feature_expectations a matrix")
    n_records, k = mus_raw.shape[0], mu_raw.shape[0]
    check_meta(meta, label, n_records)
    mu_expert = float_array(arrays, "mu_expert", (k,), label)
    mus = float_array(arrays, "feature_expectations", (n_records, k), label)
    weights = float_array(arrays, "weights", (n_records - 1, k), label)
    mixture = float_array(arrays, "mixture_weights", (n_records,), label)
    distribution(mixture, "mixture_weights", label)
    if ("projection_weights" in arrays) != ("mu_bar" in arrays):
        raise fail(label, "projection_weights and mu_bar come together")
    projection = mu_bars = None
    if "projection_weights" in arrays:
        projection = float_array(arrays, "projection_weights", (n_records,), label)
        distribution(projection, "projection_weights", label)
        mu_bars = float_array(arrays, "mu_bar", (n_records, k), label)
    feature_errors = None
    if "feature_standard_errors" in arrays:
        feature_errors = float_array(arrays, "feature_standard_errors", (n_records, k), label)
        if (feature_errors < 0).any():
            raise fail(label, "feature_standard_errors must be >= 0")
    margin_errors = meta.get("margin_standard_errors") or [None] * n_records
    policies = stored_policies(meta, arrays, label, n_records)
    history = tuple(
        IterationRecord(
            iteration=index,
            weights=None if index == 0 else weights[index - 1],
            feature_expectations=mus[index],
            margin=float(meta["margins"][index]),
            mu_bar=None if mu_bars is None else mu_bars[index],
            beta=None if meta["betas"][index] is None else float(meta["betas"][index]),
            repeated=meta["repeated"][index],
            statistics={str(key): value for key, value in meta["statistics"][index].items()},
            wall_seconds=float(meta["wall_seconds"][index]),
            feature_standard_error=None if feature_errors is None else feature_errors[index],
            margin_standard_error=(
                None if margin_errors[index] is None else float(margin_errors[index])
            ),
        )
        for index in range(n_records)
    )
    result = ApprenticeshipResult(
        algorithm=meta["algorithm"],
        mu_expert=mu_expert,
        eps=float(meta["eps"]),
        history=history,
        policies=policies,
        mixture_weights=mixture,
        projection_weights=projection,
        converged=meta["converged"],
        stop_reason=meta["stop_reason"],
        gamma=None if meta["gamma"] is None else float(meta["gamma"]),
    )
    stored = finite_number(meta.get("guarantee"), "guarantee", label)
    if not np.isclose(result.guarantee, stored, rtol=1e-6, atol=1e-12):  # type: ignore[arg-type]
        raise fail(label, f"its guarantee {stored} is not that of its arrays")
    check_consistency(meta, mu_expert, mus, mu_bars, projection, result.guarantee, label)
    return result
