"""The outcome of an apprenticeship run: its history, policies, mixture and guarantee.

Saved as a directory holding ``result.json`` (scalars, statistics, metadata) and ``arrays.npz``
(every vector and, for tabular policies, their probabilities); loading uses no pickle.
"""

from __future__ import annotations

import json
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from apprenticeship.policies import MixturePolicy, TabularPolicy

RESULT_FORMAT = "apprenticeship.result"
RESULT_VERSION = 1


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
        stop_reason: ``"margin <= eps"``, ``"max_iterations"`` or ``"stalled"`` (the inner loop
            returned a known ``mu`` and the margin stopped shrinking); MWAL: ``"completed"`` (all
            ``T`` rounds) or ``"in progress"`` (a checkpoint).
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
        """``||mu(mixture) - mu_E||_2``: it bounds ``|J(mixture) - J(expert)|`` for every reward
        ``w . phi`` with ``||w||_2 <= 1`` (Cauchy-Schwarz), relative to the ``mu_E`` given."""
        return float(np.linalg.norm(self.mixture_feature_expectations - self.mu_expert))

    @property
    def scaled_guarantee(self) -> float | None:
        """``(1 - gamma)`` times :attr:`guarantee`, the axis of the paper's plots."""
        return None if self.gamma is None else (1.0 - self.gamma) * self.guarantee

    def mixture_policy(self) -> MixturePolicy:
        """The mixture as an :class:`~apprenticeship.MixturePolicy` (tabular policies only)."""
        if not all(isinstance(policy, TabularPolicy) for policy in self.policies):
            raise TypeError("mixture_policy() needs TabularPolicy components; use mixture_weights")
        return MixturePolicy(list(self.policies), self.mixture_weights)

    def values(self, weights: npt.ArrayLike) -> np.ndarray:
        """``J(pi_i) = w . mu_i`` of every policy for the reward ``w . phi`` (exact when the
        inner loop's ``mu`` is); the mixture's is ``mixture_weights @ values(w)``."""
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
        """Write ``result.json`` and ``arrays.npz`` into ``directory`` (created if needed)."""
        folder = Path(directory)
        folder.mkdir(parents=True, exist_ok=True)
        meta, arrays = _to_storable(self)
        np.savez_compressed(folder / "arrays.npz", **arrays)  # type: ignore[arg-type]
        (folder / "result.json").write_text(json.dumps(meta, indent=2))
        return folder

    @classmethod
    def load(cls, directory: str | os.PathLike[str]) -> ApprenticeshipResult:
        """Read a result written by :meth:`save`."""
        folder = Path(directory)
        try:
            meta = json.loads((folder / "result.json").read_text())
            with np.load(folder / "arrays.npz", allow_pickle=False) as archive:
                arrays = {key: archive[key] for key in archive.files}
        except (OSError, ValueError) as error:
            raise ValueError(f"{folder} does not hold a readable result: {error}") from error
        if meta.get("format") != RESULT_FORMAT or meta.get("version") != RESULT_VERSION:
            raise ValueError(f"{folder}/result.json is not an apprenticeship result (version 1)")
        return _from_storable(meta, arrays)

    # ------------------------------------------------------------------ rich views
    def to_dataframe(self) -> Any:
        """One row per iteration as a ``pandas.DataFrame`` (needs pandas, imported here).

        Columns: ``iteration``, ``margin``, ``scaled_margin`` (``(1 - gamma) t``, NaN without
        ``gamma``), ``beta``, ``repeated``, ``mixture_weight`` (``lambda_i``), ``wall_seconds``,
        then the inner loop's statistics (one column per key).
        """
        try:
            import pandas as pd
        except ImportError as error:
            raise ImportError("to_dataframe() needs pandas: pip install pandas") from error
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
                **dict(record.statistics),
            }
            for record, weight in zip(self.history, self.mixture_weights, strict=True)
        ]
        return pd.DataFrame(rows).set_index("iteration")

    def plot(self) -> Any:
        """The run at a glance (needs matplotlib): the margin per iteration (log scale) with
        ``eps`` and the guarantee, and ``mu_E`` against the mixture's ``mu`` feature by feature
        (both ``(1 - gamma)``-scaled when ``gamma`` is known).

        Returns:
            The ``matplotlib.figure.Figure`` (drawn with the session's backend).
        """
        try:
            import matplotlib.pyplot as plt
        except ImportError as error:
            raise ImportError(
                "plot() needs matplotlib: pip install 'apprenticeship[plots]'"
            ) from error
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
    return meta, arrays


def _from_storable(
    meta: Mapping[str, Any], arrays: Mapping[str, np.ndarray]
) -> ApprenticeshipResult:
    mus = arrays["feature_expectations"]
    weights: Sequence[np.ndarray | None] = [None, *arrays["weights"]]
    mu_bars = arrays.get("mu_bar")
    history = tuple(
        IterationRecord(
            iteration=index,
            weights=weights[index],
            feature_expectations=mus[index],
            margin=float(meta["margins"][index]),
            mu_bar=None if mu_bars is None else mu_bars[index],
            beta=meta["betas"][index],
            repeated=bool(meta["repeated"][index]),
            statistics=meta["statistics"][index],
            wall_seconds=float(meta["wall_seconds"][index]),
        )
        for index in range(mus.shape[0])
    )
    if meta["policy_kind"] == "tabular":
        policies: tuple[Any, ...] = tuple(TabularPolicy(p) for p in arrays["policy_probabilities"])
    else:
        policies = tuple(meta["policy_labels"])
    return ApprenticeshipResult(
        algorithm=meta["algorithm"],
        mu_expert=arrays["mu_expert"],
        eps=float(meta["eps"]),
        history=history,
        policies=policies,
        mixture_weights=arrays["mixture_weights"],
        projection_weights=arrays.get("projection_weights"),
        converged=bool(meta["converged"]),
        stop_reason=meta["stop_reason"],
        gamma=meta["gamma"],
    )
