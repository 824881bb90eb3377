"""What the paper reproductions share: where their cells run and the store they resume from.

Each reproduction is a set of independent sweep cells (:mod:`apprenticeship.experiments.sweep`)
stored in ``OUT/cells.jsonl``, so an interrupted run, started again with the same output
directory, only computes the cells still missing. Its report helpers (intervals, CSV, Markdown
tables) come from :mod:`apprenticeship.experiments.report` and its figures from
:mod:`apprenticeship.experiments.plots`.
"""

from __future__ import annotations

import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from apprenticeship.experiments.sweep import Cell, CellFunction, Executor, run_sweep

#: The sweep store's file name inside a reproduction's output directory.
STORE_NAME = "cells.jsonl"


@dataclass(frozen=True)
class SweepOptions:
    """Where a reproduction's cells run (see :func:`~apprenticeship.experiments.sweep.run_sweep`).

    Attributes:
        executor: ``"process"``, ``"serial"`` or ``"ray"``.
        workers: processes for ``"process"`` (default: all cores).
        address: a Ray cluster address.
        progress: show the sweep's progress bar on a terminal.
    """

    executor: Executor = "process"
    workers: int | None = None
    address: str | None = None
    progress: bool = True


@dataclass(frozen=True)
class ReproductionRun:
    """One reproduction run into ``out``.

    It creates the directory, runs sweeps through its store and times the whole run.

    Attributes:
        out: the output directory (created).
        options: where the cells run.
    """

    out: Path
    options: SweepOptions = field(default_factory=SweepOptions)
    started: float = field(default_factory=time.perf_counter)

    def __post_init__(self) -> None:
        self.out.mkdir(parents=True, exist_ok=True)

    def sweep(
        self,
        function: CellFunction,
        cells: Sequence[Cell],
        description: str,
        fields: Mapping[str, str] | None = None,
    ) -> dict[str, dict[str, Any]]:
        """Run every cell not already in the store and return all results by key.

        A stored result must hold ``fields``: see
        :func:`~apprenticeship.experiments.sweep.run_sweep`.
        """
        return run_sweep(
            function,
            cells,
            store=self.out / STORE_NAME,
            executor=self.options.executor,
            workers=self.options.workers,
            address=self.options.address,
            progress=self.options.progress,
            description=description,
            fields=fields,
        )

    def seconds(self) -> float:
        """Wall time since the run started."""
        return time.perf_counter() - self.started
