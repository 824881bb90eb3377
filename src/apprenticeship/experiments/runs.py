"""What the ``learn`` runs share: the headline numbers and the resumable, checkpointed outer loop.

``apprenticeship learn`` runs on a tabular task (:mod:`apprenticeship.experiments.learn`) or on
a Gymnasium environment (:mod:`apprenticeship.experiments.learn_gym`); both take ``eps`` on the
``(1 - gamma)``-scaled axis, save the run after every iteration when given a directory, resume
one saved there, and return a :class:`LearnOutcome`: a summary that starts with
:class:`RunOutcome`, the result, and what the run's reports need. A saved run's figures
(:func:`run_tables`, :func:`plot_run`) need only its result; an engine adds its own panels.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Generic, Literal, TypeVar

import numpy as np
import numpy.typing as npt

from apprenticeship.algorithms.driver import IterationCallback
from apprenticeship.algorithms.learner import apprenticeship_learning
from apprenticeship.algorithms.result import (
    ApprenticeshipResult,
    ResultFormatError,
    load_committed_result,
    load_result,
)
from apprenticeship.data.storage import MANIFEST_NAME, CommittedDirectory, DirectoryWriter
from apprenticeship.experiments.plots import RunTables, plot_run_figures, pyplot
from apprenticeship.inner_loops.base import InnerLoop
from apprenticeship.type_aliases import SeedLike


@dataclass(frozen=True)
class RunOutcome:
    """The headline numbers of a run, shared by the command line's summaries."""

    iterations: int
    margins: list[float]
    scaled_margins: list[float]
    converged: bool
    stop_reason: str
    guarantee: float
    scaled_guarantee: float

    @classmethod
    def of(cls, result: ApprenticeshipResult, gamma: float) -> RunOutcome:
        """The outcome of ``result``; ``gamma`` gives the ``(1 - gamma)``-scaled figures."""
        scale = 1.0 - gamma
        return cls(
            iterations=result.iterations,
            margins=result.margins,
            scaled_margins=[scale * margin for margin in result.margins],
            converged=result.converged,
            stop_reason=result.stop_reason,
            guarantee=result.guarantee,
            scaled_guarantee=scale * result.guarantee,
        )


SummaryT = TypeVar("SummaryT", bound=RunOutcome)


@dataclass(frozen=True)
class LearnOutcome(Generic[SummaryT]):
    """What both ``learn`` engines return (it also unpacks as ``summary, result, artefacts``).

    Attributes:
        summary: the run's summary (the command line's ``--json`` output).
        result: the outer loop's result.
        artefacts: what the engine's plots and reports need besides (the tabular task, its
            expert; the Gymnasium run's feature map and settings).
    """

    summary: SummaryT
    result: ApprenticeshipResult
    artefacts: dict[str, Any] = field(default_factory=dict)

    def __iter__(self) -> Iterator[Any]:
        return iter((self.summary, self.result, self.artefacts))


#: An engine's extra panels of a saved run: the heatmaps' values by title, given the folder
#: and its result.
Heatmaps = Callable[[Path, ApprenticeshipResult], dict[str, np.ndarray]]


def run_tables(directory: str | Path, heatmaps: Heatmaps | None = None) -> RunTables:
    """The figures' numbers of a run saved in ``directory``.

    Margins, ``eps`` and feature expectations are ``(1 - gamma)``-scaled when the run knows
    its ``gamma``.

    Args:
        directory: a run directory.
        heatmaps: the engine's heatmap panels (``None``: none).
    """
    folder = Path(directory)
    result = load_result(folder)
    scale = 1.0 - result.gamma if result.gamma is not None else 1.0
    return RunTables(
        algorithm=result.algorithm,
        margins=scale * np.asarray(result.margins),
        eps=scale * result.eps,
        scale_label="(1 - gamma) " if result.gamma is not None else "",
        mu_expert=scale * result.mu_expert,
        mu_apprentice=scale * result.mixture_feature_expectations,
        heatmaps={} if heatmaps is None else heatmaps(folder, result),
    )


def plot_run(directory: str | Path, heatmaps: Heatmaps | None = None) -> list[Path]:
    """Write the run's figures into ``directory`` and return their paths (needs matplotlib).

    ``margins.png``, ``feature_expectations.png`` and, with ``heatmaps``, ``heatmaps.png``.
    """
    pyplot()  # without matplotlib, fail before any other work
    return plot_run_figures(run_tables(directory, heatmaps), Path(directory))


@dataclass(frozen=True)
class RunDirectory:
    """Where a run is saved after every iteration, and how it is resumed.

    Every checkpoint is one commit (:class:`~apprenticeship.data.storage.DirectoryWriter`): the
    result and whatever else the run stages land together under one ``manifest.json``, so a
    run killed at any moment leaves the previous checkpoint or the new one, never a mix.

    Attributes:
        path: the directory; ``None`` saves nothing (and cannot resume).
        holding: what the directory holds (``"learn run"``, ...), named in messages.
        save: stages a partial (or final) result's files in a writer.
        restore: reloads from the committed files what besides the result a resumed run needs
            (an inner loop's checkpoint), given the result read back; or ``None``.
    """

    path: Path | None
    holding: str
    save: Callable[[DirectoryWriter, ApprenticeshipResult], None]
    restore: Callable[[CommittedDirectory, ApprenticeshipResult], None] | None = None

    def resume(self) -> ApprenticeshipResult:
        """The run saved in ``path``, after restoring the rest.

        Raises:
            ValueError: without ``path`` or a committed run there; a
                :class:`~apprenticeship.ResultFormatError` if its files are damaged.
        """
        if self.path is None:
            raise ValueError(f"resume needs --out DIR holding an earlier run's {self.holding}")
        if not (self.path / MANIFEST_NAME).exists():
            raise ValueError(
                f"resume needs --out DIR holding an earlier run's {self.holding}, and {self.path} "
                f"holds none (no {MANIFEST_NAME}: the run was stopped before its first "
                "iteration was saved); run again without --resume"
            )
        committed = CommittedDirectory.open(self.path, self.holding, error=ResultFormatError)
        previous = load_committed_result(committed)
        if self.restore is not None:
            self.restore(committed, previous)
        return previous

    def checkpoint(self, partial: ApprenticeshipResult) -> None:
        """Save ``partial`` as one commit (a no-op without ``path``)."""
        if self.path is not None:
            writer = DirectoryWriter(self.path, self.holding)
            self.save(writer, partial)
            writer.commit()


def learn_with_checkpoints(
    mu_expert: npt.ArrayLike,
    inner_loop: InnerLoop[Any],
    *,
    algorithm: Literal["projection", "max_margin"],
    scaled_eps: float,
    gamma: float,
    max_iterations: int,
    seed: SeedLike,
    callback: IterationCallback | None,
    directory: RunDirectory,
    resume: bool,
    expert_standard_error: npt.ArrayLike | None = None,
    stop_within_noise: float | None = None,
    stop_not_improving: int | None = None,
) -> ApprenticeshipResult:
    """Projection or max-margin from ``mu_expert``, checkpointed into ``directory``.

    A checkpoint is written after every iteration; with ``resume=True`` the run saved there
    continues.

    Args:
        mu_expert: the expert's feature expectations.
        inner_loop: the best-response oracle.
        algorithm: the outer loop.
        scaled_eps: the stopping threshold on the ``(1 - gamma)``-scaled axis.
        gamma: the discount (unscales ``scaled_eps``).
        max_iterations: the iteration cap.
        seed: the outer loop's random source.
        callback: called after every iteration.
        directory: where the run is saved and resumed from.
        resume: continue the run saved in ``directory``.
        expert_standard_error: the standard error of each feature of ``mu_expert`` where it is
            an estimate (the records then carry the margin's standard error).
        stop_within_noise: ``z``: also stop once the margin is within ``z`` standard errors
            of ``eps`` (:func:`~apprenticeship.apprenticeship_learning`).
        stop_not_improving: ``k``: warn and stop once ``k`` iterations have not lowered the
            best margin by 1% (:func:`~apprenticeship.apprenticeship_learning`).
    """
    previous = directory.resume() if resume else None
    return apprenticeship_learning(
        mu_expert,
        inner_loop,
        algorithm=algorithm,
        eps=scaled_eps / (1.0 - gamma),
        max_iterations=max_iterations,
        seed=seed,
        callback=callback,
        resume=previous,
        checkpoint=directory.checkpoint,
        expert_standard_error=expert_standard_error,
        stop_within_noise=stop_within_noise,
        stop_not_improving=stop_not_improving,
    )
