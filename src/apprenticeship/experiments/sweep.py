"""One sweep runner for independent experiment cells: a local process pool, or Ray.

A *cell* is a key and a JSON-serialisable dict of parameters (including its own seed); the cell
function maps the parameters to a JSON-serialisable dict of results and must depend on nothing
else, so a cell gives the same result whichever executor, process or machine runs it. Finished
cells are appended to a JSON-lines store as they complete (one checksummed line each, keyed by
the cell's key and a digest of all its parameters), so an interrupted sweep, run again with the
same store, only computes the cells still missing, and a store shared by runs of other settings
never serves a result computed under different ones. Progress over cells is shown with
rich when it is installed and the output is a terminal.

Reading a store trusts none of it: the store must be a regular file (not a link, a device or a
FIFO) of at most :data:`MAX_STORE_BYTES`; every line is checksummed; a cell stored twice is
refused (two writers, or an edit); every number must be a float (integers within 64 bits); and
with ``fields`` each stored result must hold the named fields of the named kinds
(:data:`FIELD_KINDS`), so a result a cell function could not have returned never reaches the
code that reads it. Appending never follows a link, and only one process at a time runs a sweep
into a store (:func:`~apprenticeship.data.storage.directory_lock` on its folder).

Executors:

* ``"process"`` (default): ``concurrent.futures.ProcessPoolExecutor`` over all cores;
* ``"serial"``: in this process (debugging, tiny sweeps);
* ``"ray"``: Ray tasks (the ``ray`` extra), on a local instance or a cluster at ``address``.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import stat
from collections.abc import Callable, Iterator, Mapping, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

from apprenticeship.data.storage import (
    StoredFileError,
    atomic_write,
    directory_lock,
    parse_json,
    read_regular,
)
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


def cell_digest(cell: Cell) -> str:
    """A digest of everything the cell depends on: its key and all its parameters."""
    text = json.dumps({"key": cell.key, "parameters": dict(cell.parameters)}, sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()


def _line_check(entry: Mapping[str, Any]) -> str:
    body = {name: entry.get(name) for name in ("key", "digest", "result")}
    return hashlib.sha256(json.dumps(body, sort_keys=True).encode()).hexdigest()[:16]


#: The longest store line read (a cell's results are a few kilobytes).
MAX_LINE_BYTES = 16 * 2**20
#: The largest store read.
MAX_STORE_BYTES = 2**30
#: What a stored result's field may hold (``fields`` of :func:`run_sweep`); a trailing ``?``
#: also allows ``null``.
FIELD_KINDS = {
    "number": "a finite number",
    "count": "an integer >= 0",
    "numbers": "a non-empty list of finite numbers",
    "list": "a list",
    "mapping": "a JSON object",
    "string": "a string",
    "any": "any JSON value",
}
_LARGEST_INTEGER = 2**63


def _is_number(value: Any) -> bool:
    if type(value) is int:
        return abs(value) < _LARGEST_INTEGER  # math.isfinite(10**400) would overflow
    return type(value) is float and math.isfinite(value)


def _has_kind(value: Any, kind: str) -> bool:
    if kind.endswith("?"):
        return value is None or _has_kind(value, kind[:-1])
    if kind == "number":
        return _is_number(value)
    if kind == "count":
        return type(value) is int and 0 <= value < _LARGEST_INTEGER
    if kind == "numbers":
        return isinstance(value, list) and bool(value) and all(map(_is_number, value))
    if kind == "list":
        return isinstance(value, list)
    if kind == "mapping":
        return isinstance(value, dict)
    if kind == "string":
        return isinstance(value, str)
    return kind == "any"


def check_result_fields(result: Mapping[str, Any], fields: Mapping[str, str], label: str) -> None:
    """Check that ``result`` holds every field of ``fields`` with its kind.

    Raises :class:`~apprenticeship.data.storage.StoredFileError` otherwise (the kinds:
    :data:`FIELD_KINDS`).
    """
    for name, kind in fields.items():
        if kind.rstrip("?") not in FIELD_KINDS:
            raise ValueError(f"unknown field kind {kind!r}; use one of {sorted(FIELD_KINDS)}")
        if name not in result and not kind.endswith("?"):
            raise StoredFileError(
                f"{label} has no {name!r}; remove that line (its cell runs again) or the store"
            )
        if not _has_kind(result.get(name), kind):
            raise StoredFileError(
                f"{label}: {name!r} must be {FIELD_KINDS[kind.rstrip('?')]}"
                f"{' or null' if kind.endswith('?') else ''}; remove that line (its cell runs "
                "again) or the store"
            )


def _check_numbers(value: Any, label: str) -> None:
    """Refuse integers no float holds (``10**400``) anywhere in a stored value."""
    stack = [value]
    while stack:
        item = stack.pop()
        if isinstance(item, dict):
            stack.extend(item.values())
        elif isinstance(item, list):
            stack.extend(item)
        elif type(item) is int and abs(item) >= _LARGEST_INTEGER:
            raise StoredFileError(
                f"{label} holds the integer {str(item)[:20]}... outside 64 bits; remove that "
                "line (its cell runs again) or the store"
            )


def load_store(store: Path) -> dict[str, dict[str, Any]]:
    """The finished cells in a JSON-lines store, by ``key#digest`` (see :func:`cell_digest`).

    A torn last line (an interrupted append) is ignored: that cell runs again. Any other line
    that is not an intact entry (damaged, deeper than the JSON depth cap, failing its
    checksum) raises :class:`~apprenticeship.data.storage.StoredFileError`: the store was changed
    after it was written, and mixing what is left with new cells would be unsafe.
    """
    finished: dict[str, dict[str, Any]] = {}
    first_line: dict[str, int] = {}
    if store.is_symlink():
        raise StoredFileError(
            f"{store} is a symbolic link; a sweep store is a file the sweep made: remove the link"
        )
    if not store.exists():
        return finished
    data = read_regular(store, MAX_STORE_BYTES, what="sweep store")
    lines = data.split(b"\n")
    torn = lines.pop() if lines else b""  # after the last newline: b"" unless the end is torn
    for number, line in enumerate(lines, start=1):
        if not line.strip():
            continue
        label = f"{store}, line {number}"
        entry = _entry(line, label)
        _check_numbers(entry["result"], label)
        name = f"{entry['key']}#{entry['digest']}"
        if name in first_line:
            raise StoredFileError(
                f"{label} stores cell {entry['key'][:200]!r} again (first on line "
                f"{first_line[name]}): two runs wrote the store, or it was edited; remove one "
                "of the lines"
            )
        first_line[name] = number
        finished[name] = entry["result"]
    del torn  # an interrupted append: its cell runs again
    return finished


def _entry(line: bytes, label: str) -> dict[str, Any]:
    if len(line) > MAX_LINE_BYTES:
        raise StoredFileError(f"{label} is longer than {MAX_LINE_BYTES} bytes")
    entry = parse_json(line, label)
    if (
        not isinstance(entry, dict)
        or not isinstance(entry.get("key"), str)
        or not isinstance(entry.get("digest"), str)
        or not isinstance(entry.get("result"), dict)
        or entry.get("check") != _line_check(entry)
    ):
        raise StoredFileError(
            f"{label} is not an intact cell entry (damaged, or written by an older version); "
            "remove that line (its cell runs again) or the whole store"
        )
    return entry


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
    fields: Mapping[str, str] | None = None,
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
        description: what the cells are, for the progress bar.
        fields: what every stored result must hold, field name to kind (:data:`FIELD_KINDS`);
            a stored result without them is refused (a ``StoredFileError``).

    Raises:
        DirectoryLockedError: another process is running a sweep into the same folder.
    """
    keys = [cell.key for cell in cells]
    if len(set(keys)) != len(keys):
        raise ValueError("cell keys must be unique")
    if executor not in ("process", "serial", "ray"):
        raise ValueError(f"executor must be 'process', 'serial' or 'ray', got {executor!r}")
    if store is None:
        return _run(function, cells, None, executor, workers, address, progress, description,
                    fields)  # fmt: skip
    path = Path(store)
    with directory_lock(path.parent, f"a sweep into {path.name}"):
        return _run(function, cells, path, executor, workers, address, progress, description,
                    fields)  # fmt: skip


def _run(
    function: CellFunction,
    cells: Sequence[Cell],
    path: Path | None,
    executor: Executor,
    workers: int | None,
    address: str | None,
    progress: bool,
    description: str,
    fields: Mapping[str, str] | None,
) -> dict[str, dict[str, Any]]:
    keys = [cell.key for cell in cells]
    stored = load_store(path) if path is not None else {}
    digests = {cell.key: cell_digest(cell) for cell in cells}
    results = {
        cell.key: stored[f"{cell.key}#{digests[cell.key]}"]
        for cell in cells
        if f"{cell.key}#{digests[cell.key]}" in stored
    }
    if fields is not None:
        for key, stored_result in results.items():
            check_result_fields(stored_result, fields, f"{path}: the stored cell {key[:200]!r}")
    pending = [cell for cell in cells if cell.key not in results]
    if path is not None:
        _end_with_newline(path)
    done = len(cells) - len(pending)
    with progress_display(description, total=len(cells), completed=done, enabled=progress) as bar:
        for key, result in _execute(function, pending, executor, workers, address):
            results[key] = dict(result)
            if path is not None:
                _append(path, {"key": key, "digest": digests[key], "result": results[key]})
            bar.advance()
    return {key: results[key] for key in keys}


def _append(path: Path, entry: dict[str, Any]) -> None:
    """Append one checksummed line in a single write, flushed to disk."""
    line = json.dumps({**entry, "check": _line_check(entry)}) + "\n"
    flags = os.O_WRONLY | os.O_APPEND | os.O_CREAT | getattr(os, "O_NOFOLLOW", 0)
    try:
        descriptor = os.open(path, flags, 0o666)
    except OSError as failure:  # ELOOP: a link planted since the store was read
        raise StoredFileError(f"cannot append to {path}: {failure.strerror or failure}") from None
    with os.fdopen(descriptor, "ab") as handle:
        if not stat.S_ISREG(os.fstat(handle.fileno()).st_mode):
            raise StoredFileError(f"{path} is not a regular file; remove it")
        handle.write(line.encode())
        handle.flush()
        os.fsync(handle.fileno())


def _end_with_newline(path: Path) -> None:
    """Terminate a line cut short by an interruption, so new entries start on their own line.

    The torn line then reads as damaged: it is cut off instead.
    """
    if path.exists() and path.stat().st_size:
        with path.open("rb") as handle:
            handle.seek(-1, os.SEEK_END)
            last = handle.read(1)
        if last != b"\n":
            data = path.read_bytes()
            atomic_write(path, data[: data.rfind(b"\n") + 1])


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
