"""Files the library writes and reads back: atomic, committed as a set, read within a budget.

Writing. :func:`atomic_write` puts bytes at a path so that a reader (or a crash) sees the old
file or the new one, never part of one: the bytes go to a temporary name in the same folder,
are flushed to disk (``fsync``), and the temporary file is renamed over the target
(``os.replace``). :class:`DirectoryWriter` commits a *set* of files in one folder the same way:
every file is first written complete under a ``.pending`` name, then ``manifest.json`` (each
file's size and SHA-256 digest) is replaced atomically -- the commit point -- and only then are
the pending files renamed into place. A reader (:class:`CommittedDirectory`) takes the files the
manifest names, from their final name or, after a crash between the commit and the renames,
from their pending one, and checks every digest: it sees the old set or the new one, never a
mix.

Reading. :func:`read_npz` reads an ``.npz`` (a zip of ``.npy`` members) without pickle and
without trusting it: every member's ``.npy`` header is read first and its declared shape and
dtype are checked against a total byte budget before anything is allocated; only booleans,
integers, floats and (short) unicode strings load; the declared sizes must agree with the zip's
(and a member cannot claim to decompress further than deflate can reach); each member is read
once, straight into its array. :func:`read_json` caps a JSON text's size and nesting depth.
Every path is opened through :func:`open_regular`: only a regular file is read (a device, a FIFO
or a directory is refused before a byte is read, and opening never blocks), and
:func:`read_regular` checks its size against the budget before reading. Every failure is a
:class:`StoredFileError` (a ``ValueError``) or the subclass the caller names.

Trust. Writes never follow a symbolic link they did not make: a committed file's folders below
the directory written must be real directories, and a link planted where a file goes is
replaced, not written through. Saved files get the mode the process's umask gives new files.
A commit holds the folder's :func:`directory_lock` (one writer at a time). The guards live in
:mod:`apprenticeship.data.files` and are re-exported here.
"""

from __future__ import annotations

import contextlib
import hashlib
import io
import json
import math
import os
import tempfile
import zipfile
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import IO, Any

import numpy as np

from apprenticeship.data.files import (
    check_no_links_below,
    current_umask,
    directory_lock,
    holds_directory_lock,
    open_regular,
    read_regular,
)
from apprenticeship.errors import DirectoryLockedError, StoredFileError

__all__ = [
    "MANIFEST_NAME",
    "CommittedDirectory",
    "DirectoryLockedError",
    "DirectoryWriter",
    "StoredFileError",
    "atomic_write",
    "check_json_depth",
    "check_no_links_below",
    "directory_lock",
    "holds_directory_lock",
    "npz_bytes",
    "open_regular",
    "parse_json",
    "read_json",
    "read_npz",
    "read_regular",
]

MANIFEST_NAME = "manifest.json"
MANIFEST_FORMAT = "apprenticeship.manifest"
PENDING_SUFFIX = ".pending"
#: Default total budget for the arrays of one ``.npz`` (declared, uncompressed bytes).
DEFAULT_ARRAY_BUDGET = 2**30
#: Default cap on a JSON file's size, and on the nesting depth of any JSON we read.
DEFAULT_JSON_BYTES = 64 * 2**20
MAX_JSON_DEPTH = 64
#: Deflate cannot expand data by more than about 1032:1; a member claiming more is forged.
MAX_DEFLATE_RATIO = 1100
_ALLOWED_KINDS = "biuf"
_MAX_STRING_CHARS = 2**24
_CHUNK = 16 * 2**20


# ---------------------------------------------------------------------- writing
def atomic_write(path: str | os.PathLike[str], data: bytes) -> None:
    """Write ``data`` to ``path`` atomically (temporary file, ``fsync``, ``os.replace``)."""
    target = Path(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    descriptor, temporary = tempfile.mkstemp(prefix=f".{target.name}.", dir=target.parent)
    try:
        with os.fdopen(descriptor, "wb") as handle:
            if hasattr(os, "fchmod"):  # mkstemp makes 0600; a saved file gets the umask's mode
                os.fchmod(handle.fileno(), 0o666 & ~current_umask())
            handle.write(data)
            handle.flush()
            os.fsync(handle.fileno())
        os.replace(temporary, target)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(temporary)
        raise
    _fsync_directory(target.parent)


def npz_bytes(arrays: Mapping[str, np.ndarray], *, compress: bool = True) -> bytes:
    """``arrays`` as the bytes of an ``.npz`` file (no object arrays: nothing needs pickle)."""
    for name, array in arrays.items():
        if np.asarray(array).dtype.hasobject:
            raise ValueError(f"array {name!r} holds Python objects; only numeric arrays are stored")
    buffer = io.BytesIO()
    save = np.savez_compressed if compress else np.savez
    save(buffer, **arrays)  # type: ignore[arg-type]
    return buffer.getvalue()


def _digest(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


class DirectoryWriter:
    """Stage files for one folder, then :meth:`commit` them together under one manifest.

    Args:
        folder: the directory (created if needed).
        kind: what the set is (``"result"``, ``"learn run"``, ...), recorded in the manifest.

    Example:
        >>> import tempfile
        >>> folder = tempfile.mkdtemp()
        >>> writer = DirectoryWriter(folder, "example")
        >>> writer.add_json("numbers.json", [1, 2])
        >>> writer.commit()
        >>> CommittedDirectory.open(folder, "example").read_json("numbers.json")
        [1, 2]
    """

    def __init__(self, folder: str | os.PathLike[str], kind: str) -> None:
        self.folder = Path(folder)
        self.kind = kind
        self._staged: dict[str, bytes] = {}

    def add_bytes(self, name: str, data: bytes) -> None:
        """Stage ``data`` under the relative path ``name`` (``/``-separated, no ``..``)."""
        _check_member_name(name)
        self._staged[name] = bytes(data)

    def add_json(self, name: str, value: Any) -> None:
        """Stage ``value`` as indented JSON."""
        self.add_bytes(name, json.dumps(value, indent=2).encode())

    def add_npz(self, name: str, arrays: Mapping[str, np.ndarray]) -> None:
        """Stage ``arrays`` as a compressed ``.npz``."""
        self.add_bytes(name, npz_bytes(arrays))

    def commit(self) -> None:
        """Write every staged file as pending, replace the manifest, then rename into place.

        All of it holding the folder's :func:`directory_lock`.

        Raises:
            DirectoryLockedError: another process is writing the folder.
            StoredFileError: a folder on the way to a staged file is a symbolic link.
        """
        with directory_lock(self.folder, f"committing a {self.kind}"):
            self._commit()

    def _commit(self) -> None:
        _roll_forward(self.folder)
        entries = {}
        for name in self._staged:
            check_no_links_below(self.folder, name)
        for name, data in self._staged.items():
            atomic_write(self.folder / (name + PENDING_SUFFIX), data)
            entries[name] = {"size": len(data), "sha256": _digest(data)}
        manifest = {
            "format": MANIFEST_FORMAT,
            "version": 1,
            "kind": self.kind,
            "files": entries,
        }
        atomic_write(self.folder / MANIFEST_NAME, json.dumps(manifest, indent=2).encode())
        _roll_forward(self.folder)


def _roll_forward(folder: Path) -> None:
    """Rename the pending files a committed manifest names into place (after a crash)."""
    try:
        manifest = _read_manifest(folder, "files", StoredFileError)
    except StoredFileError:
        return
    for name, entry in manifest["files"].items():
        pending = folder / (name + PENDING_SUFFIX)
        if pending.exists() and _matches(pending, entry):
            os.replace(pending, folder / name)
    _fsync_directory(folder)


def _matches(path: Path, entry: Mapping[str, Any]) -> bool:
    try:
        return _digest(read_regular(path, entry["size"])) == entry["sha256"]
    except (OSError, StoredFileError):
        return False


# ---------------------------------------------------------------------- committed reading
class CommittedDirectory:
    """The files of a folder as its manifest commits them, each checked against its digest."""

    def __init__(
        self, folder: Path, manifest: Mapping[str, Any], error: type[StoredFileError]
    ) -> None:
        self.folder = folder
        self.files: dict[str, dict[str, Any]] = dict(manifest["files"])
        self.error = error

    @classmethod
    def open(
        cls,
        folder: str | os.PathLike[str],
        kind: str,
        *,
        error: type[StoredFileError] = StoredFileError,
    ) -> CommittedDirectory:
        """Read and check ``folder``'s manifest.

        Raises:
            StoredFileError: (or ``error``) without a manifest, or with a damaged one.
        """
        path = Path(folder)
        return cls(path, _read_manifest(path, kind, error), error)

    def __contains__(self, name: object) -> bool:
        return name in self.files

    def read_bytes(self, name: str) -> bytes:
        """The committed bytes of ``name``, from its final or its pending file."""
        if name not in self.files:
            raise self.error(f"{self.folder} does not commit a file {name!r}")
        entry = self.files[name]
        for candidate in (self.folder / name, self.folder / (name + PENDING_SUFFIX)):
            try:
                data = read_regular(candidate, entry["size"])
            except (OSError, StoredFileError):
                continue
            if len(data) == entry["size"] and _digest(data) == entry["sha256"]:
                return data
        raise self.error(
            f"{self.folder / name} is missing or differs from what {MANIFEST_NAME} committed "
            "(the directory was changed after it was saved); save it again or restore the file"
        )

    def read_json(self, name: str) -> Any:
        """The committed JSON file ``name`` (depth-capped)."""
        return parse_json(self.read_bytes(name), f"{self.folder / name}", self.error)

    def read_npz(
        self, name: str, *, budget: int = DEFAULT_ARRAY_BUDGET, allowed: Iterable[str] | None = None
    ) -> dict[str, np.ndarray]:
        """The committed ``.npz`` file ``name`` (see :func:`read_npz`)."""
        return read_npz(
            io.BytesIO(self.read_bytes(name)), budget=budget, error=self.error,
            label=str(self.folder / name), allowed=allowed,
        )  # fmt: skip


def _read_manifest(folder: Path, kind: str, error: type[StoredFileError]) -> dict[str, Any]:
    path = folder / MANIFEST_NAME
    if not path.exists():
        raise error(f"{folder} has no {MANIFEST_NAME}: it holds no committed {kind}")
    manifest = read_json(path, max_bytes=DEFAULT_JSON_BYTES, error=error)
    files = manifest.get("files") if isinstance(manifest, dict) else None
    if (
        not isinstance(manifest, dict)
        or manifest.get("format") != MANIFEST_FORMAT
        or manifest.get("version") != 1
        or not isinstance(files, dict)
    ):
        raise error(f"{path} is not an apprenticeship manifest")
    for name, entry in files.items():
        _check_member_name(name, error)
        if (
            not isinstance(entry, dict)
            or type(entry.get("size")) is not int
            or entry["size"] < 0
            or not isinstance(entry.get("sha256"), str)
        ):
            raise error(f"{path}: the entry of {name!r} needs a size and a sha256 digest")
    return manifest


def _check_member_name(name: str, error: type[ValueError] = ValueError) -> None:
    parts = name.split("/") if isinstance(name, str) else [""]
    if any(part in ("", ".", "..") for part in parts) or "\\" in name or name == MANIFEST_NAME:
        raise error(f"{name!r} is not a file name inside the directory")


# ---------------------------------------------------------------------- JSON
def read_json(
    path: str | os.PathLike[str],
    *,
    max_bytes: int = DEFAULT_JSON_BYTES,
    error: type[StoredFileError] = StoredFileError,
) -> Any:
    """A JSON file (a regular one) of at most ``max_bytes`` and :data:`MAX_JSON_DEPTH` levels."""
    try:
        data = read_regular(path, max_bytes, error=error, what="JSON file")
    except OSError as failure:
        raise error(f"cannot read {os.fspath(path)}: {failure.strerror or failure}") from failure
    return parse_json(data, os.fspath(path), error)


def parse_json(
    data: bytes | str, label: str, error: type[StoredFileError] = StoredFileError
) -> Any:
    """Decode JSON, refusing invalid text and anything nested deeper than the cap."""
    try:
        text = data.decode() if isinstance(data, bytes) else data
        value = json.loads(text)
    except (ValueError, RecursionError) as failure:  # UnicodeDecodeError is a ValueError
        raise error(f"{label} is not valid JSON ({type(failure).__name__})") from failure
    check_json_depth(value, label, error)
    return value


def check_json_depth(
    value: Any, label: str, error: type[StoredFileError] = StoredFileError
) -> None:
    """Raise if ``value`` nests lists or objects deeper than :data:`MAX_JSON_DEPTH`."""
    stack: list[tuple[Any, int]] = [(value, 0)]
    while stack:
        item, depth = stack.pop()
        if depth > MAX_JSON_DEPTH:
            raise error(f"{label} nests deeper than {MAX_JSON_DEPTH} levels")
        if isinstance(item, dict):
            stack.extend((child, depth + 1) for child in item.values())
        elif isinstance(item, list):
            stack.extend((child, depth + 1) for child in item)


# ---------------------------------------------------------------------- npz
def read_npz(
    source: str | os.PathLike[str] | io.BytesIO,
    *,
    budget: int = DEFAULT_ARRAY_BUDGET,
    error: type[StoredFileError] = StoredFileError,
    label: str | None = None,
    skip: Iterable[str] = (),
    what: str = ".npz file",
    allowed: Iterable[str] | None = None,
) -> dict[str, np.ndarray]:
    """Every array of an ``.npz`` file, within ``budget`` bytes in all (see the module).

    Args:
        source: a path or the file's bytes.
        budget: the most bytes all arrays may declare together.
        error: the exception class raised (a :class:`StoredFileError`).
        label: how the file is named in messages (default: its path).
        skip: member names (without ``.npy``) passed over unread.
        what: what the file is, for messages.
        allowed: the only member names (without ``.npy``) the file may hold; any other is
            refused from the zip's directory, before a member is opened.

    Raises:
        StoredFileError: (or ``error``) naming what is wrong.
    """
    name = label if label is not None else os.fspath(source)  # type: ignore[arg-type]
    skipped = set(skip)
    try:
        with contextlib.ExitStack() as stack:
            handle: IO[bytes] = (
                source
                if isinstance(source, io.BytesIO)
                else stack.enter_context(open_regular(source, error=error, what=what))
            )
            archive = stack.enter_context(zipfile.ZipFile(handle))
            if allowed is not None:
                known = set(allowed) | skipped
                unknown = sorted(
                    info.filename for info in archive.infolist()
                    if info.filename.removesuffix(".npy") not in known
                )  # fmt: skip
                if unknown:
                    raise error(f"{name}: unexpected members {unknown[:5]}")
            plan = [
                _plan_member(archive, info, name, error)
                for info in archive.infolist()
                if info.filename.removesuffix(".npy") not in skipped
            ]
            total = sum(entry[3] for entry in plan)
            if total > budget:
                raise error(
                    f"{name} declares {total:,} bytes of arrays, more than the {budget:,} "
                    "allowed; pass a larger budget if the file is trusted"
                )
            return {key: _read_member(archive, info, header, name, error)
                    for key, info, header, _ in plan}  # fmt: skip
    except StoredFileError:
        raise
    except FileNotFoundError as failure:
        raise error(f"no {what} at {name!r}") from failure
    except Exception as failure:  # zip, zlib, npy header, CRC and short-read errors of every kind
        raise error(
            f"{name!r} is not a readable {what} ({type(failure).__name__}: {failure})"
        ) from failure


_Header = tuple[tuple[int, ...], bool, np.dtype[Any], int]


def _plan_member(
    archive: zipfile.ZipFile, info: zipfile.ZipInfo, name: str, error: type[StoredFileError]
) -> tuple[str, zipfile.ZipInfo, _Header, int]:
    """A member's key, header and declared size, checked before any array is allocated."""
    if not info.filename.endswith(".npy") or info.is_dir():
        raise error(f"{name}: unexpected member {info.filename!r}")
    if info.compress_type not in (zipfile.ZIP_STORED, zipfile.ZIP_DEFLATED):
        raise error(f"{name}: member {info.filename!r} uses an unsupported compression")
    ratio = MAX_DEFLATE_RATIO if info.compress_type == zipfile.ZIP_DEFLATED else 1
    limit = max(info.compress_size, 1) * ratio
    if info.file_size > limit:
        raise error(f"{name}: member {info.filename!r} claims an impossible compression ratio")
    with archive.open(info) as handle:
        version = np.lib.format.read_magic(handle)
        if version == (1, 0):
            shape, fortran, dtype = np.lib.format.read_array_header_1_0(handle)
        elif version in ((2, 0), (3, 0)):
            shape, fortran, dtype = np.lib.format.read_array_header_2_0(handle)
        else:
            raise error(f"{name}: member {info.filename!r} has npy version {version}")
        offset = handle.tell()
    key = info.filename[: -len(".npy")]
    if dtype.kind not in _ALLOWED_KINDS + "U" or dtype.hasobject or dtype.fields is not None:
        raise error(f"{name}: array {key!r} has dtype {dtype}; only numbers and strings load")
    if dtype.kind == "U" and (shape != () or dtype.itemsize > 4 * _MAX_STRING_CHARS):
        raise error(f"{name}: array {key!r} must be one short string")
    if any(type(size) is not int or size < 0 for size in shape):
        raise error(f"{name}: array {key!r} declares an invalid shape {shape}")
    nbytes = math.prod(shape) * dtype.itemsize
    if info.file_size != offset + nbytes:
        raise error(
            f"{name}: array {key!r} declares {nbytes:,} bytes but its member holds "
            f"{info.file_size - offset:,}"
        )
    return key, info, (shape, fortran, dtype, offset), nbytes


def _read_member(
    archive: zipfile.ZipFile,
    info: zipfile.ZipInfo,
    header: _Header,
    name: str,
    error: type[StoredFileError],
) -> np.ndarray:
    """Read one member once, straight into its array (chunked; the zip's CRC is checked)."""
    shape, fortran, dtype, offset = header
    array = np.empty(shape, dtype=dtype, order="F" if fortran else "C")
    flat: Any = array.reshape(-1, order="A").view(np.uint8)
    view = memoryview(flat) if array.size else None
    with archive.open(info) as handle:
        handle.read(offset)
        position = 0
        total = array.nbytes
        while view is not None and position < total:
            count = handle.readinto(view[position : position + _CHUNK])  # type: ignore[attr-defined]
            if not count:
                raise error(f"{name}: member {info.filename!r} ends early")
            position += count
        if handle.read(1):
            raise error(f"{name}: member {info.filename!r} holds data after its array")
    return array


def _fsync_directory(folder: Path) -> None:
    """Flush a directory's entries (the renames) to disk where the platform allows it."""
    try:
        descriptor = os.open(folder, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(descriptor)
    except OSError:
        pass
    finally:
        os.close(descriptor)
