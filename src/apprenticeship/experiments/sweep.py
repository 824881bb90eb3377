"""One sweep runner for independent experiment cells: a local process pool, or Ray.

A *cell* is a key and a JSON-serialisable dict of parameters (including its own seed); the cell
function maps the parameters to a JSON-serialisable dict of results and must depend on nothing
else, so a cell gives the same result whichever executor, process or machine runs it. Finished
cells are appended to a JSON-lines store as they complete, so an interrupted sweep, run again
with the same store, only computes the cells still missing. Progress over cells is shown with
rich when it is installed and the output is a terminal.

Executors:

* ``"process"`` (default): ``concurrent.futures.ProcessPoolExecutor`` over all cores;
* ``"serial"``: in this process (debugging, tiny sweeps);
* ``"ray"``: Ray tasks (the ``ray`` extra), on a local instance or a cluster at ``address``.
"""

from __future__ import annotations

import json
import os
from collections.abc import Callable, Iterator, Mapping, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

from apprenticeship.experiments.progress import progress_display

Executor = Literal["process", "serial", "ray"]
CellFunction = Callable[[Mapping[str, Any]], Mapping[str, Any]]


@dataclass(frozen=True)
class Cell:
    """One independent unit of work: a unique key and its parameters."""

    key: str
    parameters: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        try:
            json.dumps(dict(self.parameters))
        except TypeError as error:
            raise ValueError(f"cell {self.key!r}: parameters must be JSON-serialisable") from error


def load_store(store: Path) -> dict[str, dict[str, Any]]:
    """The finished cells in a JSON-lines store (a truncated last line is ignored)."""
    finished: dict[str, dict[str, Any]] = {}
    if not store.exists():
        return finished
    for line in store.read_text().splitlines():
        try:
            entry = json.loads(line)
        except ValueError:
            continue  # an interrupted write: that cell runs again
        if isinstance(entry, dict) and "key" in entry and "result" in entry:
            finished[str(entry["key"])] = entry["result"]
    return finished


def run_sweep(
    function: CellFunction,
    cells: Sequence[Cell],
    *,
    store: str | os.PathLike[str] | None = None,
    executor: Executor = "process",
    workers: int | None = None,
    address: str | None = None,
    progress: bool = True,
    description: str = "cells",
) -> dict[str, dict[str, Any]]:
    """Run every cell not already in ``store``; return all results by key.

    Args:
        function: a module-level function (so worker processes can import it).
        cells: the cells, with unique keys.
        store: JSON-lines file of finished cells (created if missing); ``None`` keeps nothing.
        executor: ``"process"``, ``"serial"`` or ``"ray"``.
        workers: process count (default: all cores).
        address: a Ray cluster address (default: start or join a local instance).
        progress: show a progress bar when standard error is a terminal (and rich is installed).
    """
    keys = [cell.key for cell in cells]
    if len(set(keys)) != len(keys):
        raise ValueError("cell keys must be unique")
    if executor not in ("process", "serial", "ray"):
        raise ValueError(f"executor must be 'process', 'serial' or 'ray', got {executor!r}")
    path = Path(store) if store is not None else None
    results = load_store(path) if path is not None else {}
    pending = [cell for cell in cells if cell.key not in results]
    if path is not None:
        path.parent.mkdir(parents=True, exist_ok=True)
        _end_with_newline(path)
    done = len(cells) - len(pending)
    with progress_display(description, total=len(cells), completed=done, enabled=progress) as bar:
        for key, result in _execute(function, pending, executor, workers, address):
            results[key] = dict(result)
            if path is not None:
                with path.open("a") as handle:
                    handle.write(json.dumps({"key": key, "result": results[key]}) + "\n")
            bar.advance()
    return {key: results[key] for key in keys}


def _end_with_newline(path: Path) -> None:
    """Terminate a line cut short by an interruption, so new entries start on their own line."""
    if path.exists() and path.stat().st_size:
        with path.open("rb") as handle:
            handle.seek(-1, os.SEEK_END)
            last = handle.read(1)
        if last != b"\n":
            with path.open("a") as handle:
                handle.write("\n")


def _execute(
    function: CellFunction,
    cells: Sequence[Cell],
    executor: Executor,
    workers: int | None,
    address: str | None,
) -> Iterator[tuple[str, Mapping[str, Any]]]:
    if not cells:
        return
    if executor == "serial":
        for cell in cells:
            yield cell.key, function(cell.parameters)
    elif executor == "process":
        with ProcessPoolExecutor(max_workers=workers or os.cpu_count()) as pool:
            futures = {pool.submit(function, dict(cell.parameters)): cell.key for cell in cells}
            for future in as_completed(futures):
                yield futures[future], future.result()
    else:
        yield from _execute_ray(function, cells, address)


def _execute_ray(
    function: CellFunction, cells: Sequence[Cell], address: str | None
) -> Iterator[tuple[str, Mapping[str, Any]]]:
    from apprenticeship._extras import require_extra

    ray = require_extra("ray", "executor='ray'")
    if not ray.is_initialized():
        ray.init(address=address, ignore_reinit_error=True, log_to_driver=False)
    remote = ray.remote(function)
    pending = {remote.remote(dict(cell.parameters)): cell.key for cell in cells}
    while pending:
        done, _ = ray.wait(list(pending), num_returns=1)
        for reference in done:
            yield pending.pop(reference), ray.get(reference)
