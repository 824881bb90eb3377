"""The file system under the stored files: only regular files read, modes, links, one writer.

:func:`open_regular` opens a path for reading only if it is a regular file (a device such as
``/dev/zero``, a FIFO, a socket or a directory is refused before a byte is read, and the open
never blocks on a FIFO); :func:`read_regular` also checks the file's size against a budget
before reading it. Every loader of the library reads through them.

Writes never follow a symbolic link they did not make (:func:`check_no_links_below`: the
folders between an output directory and a file written into it must be real directories), and
saved files get the mode the process's umask gives new files (:func:`current_umask`).

One writer at a time: :func:`directory_lock` holds an ``flock`` on a lock file in an output
directory (reentrant within a process); a second writer is refused with a
:class:`~apprenticeship.errors.DirectoryLockedError` naming the holder (process id, host, start
time), and a lock left by a process that died is taken over, since the kernel releases an
``flock`` when its holder exits. :func:`holds_directory_lock` wraps a function that writes into
the directory one of its arguments names.
"""

from __future__ import annotations

import contextlib
import functools
import inspect
import json
import os
import socket
import stat
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import IO, ParamSpec, TypeVar

from apprenticeship.errors import DirectoryLockedError, StoredFileError

__all__ = [
    "LOCK_NAME",
    "check_no_links_below",
    "current_umask",
    "directory_lock",
    "holds_directory_lock",
    "open_regular",
    "read_regular",
]


# ---------------------------------------------------------------------- regular files
def open_regular(
    path: str | os.PathLike[str],
    *,
    error: type[StoredFileError] = StoredFileError,
    what: str = "file",
) -> IO[bytes]:
    """``path`` opened for binary reading, if it is a regular file.

    The file is opened without blocking (a FIFO with no writer would otherwise hang the open)
    and checked with ``fstat`` on the open descriptor, so a device (``/dev/zero``), a FIFO, a
    socket or a directory is refused before anything is read.

    Raises:
        StoredFileError: (or ``error``) if it is missing, unreadable or not a regular file.
    """
    name = os.fspath(path)
    try:
        descriptor = os.open(name, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0))
    except FileNotFoundError as failure:
        raise error(f"no {what} at {name!r}") from failure
    except OSError as failure:
        raise error(f"cannot read {name}: {failure.strerror or failure}") from failure
    try:
        if not stat.S_ISREG(os.fstat(descriptor).st_mode):
            raise error(
                f"{name} is not a regular file (a device, FIFO, socket or directory); only "
                "regular files are read"
            )
        if hasattr(os, "set_blocking"):
            os.set_blocking(descriptor, True)
        return os.fdopen(descriptor, "rb")
    except BaseException:
        os.close(descriptor)
        raise


def read_regular(
    path: str | os.PathLike[str],
    max_bytes: int,
    *,
    error: type[StoredFileError] = StoredFileError,
    what: str = "file",
) -> bytes:
    """The bytes of the regular file ``path``, refused before reading if over ``max_bytes``."""
    with open_regular(path, error=error, what=what) as handle:
        size = os.fstat(handle.fileno()).st_size
        if size > max_bytes:
            raise error(
                f"{os.fspath(path)} holds {size:,} bytes, more than the {max_bytes:,} allowed"
            )
        # What the file holds (read(n) allocates n bytes first), one more to see it grow.
        data = handle.read(min(size, max_bytes) + 1)
    if len(data) > max_bytes:
        raise error(f"{os.fspath(path)} is larger than {max_bytes:,} bytes")
    if len(data) > size:
        raise error(f"{os.fspath(path)} grew while it was read; read it again once it is written")
    return data


# ---------------------------------------------------------------------- modes and links
def current_umask() -> int:
    """The process's umask (read without changing it where ``/proc`` says it)."""
    with contextlib.suppress(OSError, ValueError):
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("Umask:"):
                return int(line.split()[1], 8)
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def check_no_links_below(
    folder: Path, name: str, error: type[StoredFileError] = StoredFileError
) -> None:
    """Refuse to write ``folder/name`` through a symbolic link someone planted.

    None of the folders between ``folder`` and the file may be a link (``folder`` itself is the
    caller's).
    """
    current = folder
    for part in name.split("/")[:-1]:
        current = current / part
        if current.is_symlink() or (current.exists() and not current.is_dir()):
            raise error(
                f"{current} is a symbolic link or not a directory; files are written only into "
                "directories the library made: remove it"
            )


# ---------------------------------------------------------------------- one writer at a time
LOCK_NAME = ".apprenticeship.lock"
_held: dict[str, int] = {}


@contextlib.contextmanager
def directory_lock(folder: str | os.PathLike[str], purpose: str = "writing") -> Iterator[None]:
    """Hold ``folder``'s lock file while the block runs (one writer per output directory).

    The lock is an ``fcntl`` lock on ``folder/.apprenticeship.lock``, which records the
    holder's process id, host and start time; the kernel releases it when the holder exits,
    however it ends, so a lock left by a dead process is simply taken over. The same process
    may nest locks on one folder. Where ``fcntl`` is missing (Windows) nothing is locked.

    Raises:
        DirectoryLockedError: another process holds the lock; the message names it.
    """
    try:
        import fcntl
    except ImportError:  # pragma: no cover - Windows
        yield
        return
    directory = Path(folder)
    directory.mkdir(parents=True, exist_ok=True)
    key = os.path.realpath(directory)
    if key in _held:
        _held[key] += 1
        try:
            yield
        finally:
            _held[key] -= 1
        return
    path = directory / LOCK_NAME
    while True:
        descriptor = os.open(path, os.O_RDWR | os.O_CREAT | getattr(os, "O_NOFOLLOW", 0), 0o666)
        try:
            fcntl.flock(descriptor, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            holder = _describe_holder(descriptor)
            os.close(descriptor)
            raise DirectoryLockedError(
                f"{directory} is being written by another process ({holder}); wait for it to "
                "finish or stop it, or choose another output directory"
            ) from None
        try:  # the file may have been removed by its last holder between our open and lock
            same = os.fstat(descriptor).st_ino == os.lstat(path).st_ino
        except OSError:
            same = False
        if same:
            break
        os.close(descriptor)
    record = {
        "pid": os.getpid(),
        "host": socket.gethostname(),
        "started": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
        "purpose": purpose,
    }
    os.ftruncate(descriptor, 0)
    os.write(descriptor, json.dumps(record).encode())
    _held[key] = 1
    try:
        yield
    finally:
        del _held[key]
        with contextlib.suppress(OSError):
            os.unlink(path)
        os.close(descriptor)


_P = ParamSpec("_P")
_R = TypeVar("_R")


def holds_directory_lock(
    parameter: str, purpose: str
) -> Callable[[Callable[_P, _R]], Callable[_P, _R]]:
    """Make a function that writes into a directory run holding :func:`directory_lock` on it.

    The directory is the decorated function's argument ``parameter`` (``None``: it writes
    nothing, and no lock is taken).
    """

    def decorate(function: Callable[_P, _R]) -> Callable[_P, _R]:
        signature = inspect.signature(function)

        @functools.wraps(function)
        def locked(*args: _P.args, **kwargs: _P.kwargs) -> _R:
            folder = signature.bind(*args, **kwargs).arguments.get(parameter)
            if folder is None:
                return function(*args, **kwargs)
            with directory_lock(folder, purpose):
                return function(*args, **kwargs)

        return locked

    return decorate


def _describe_holder(descriptor: int) -> str:
    try:
        holder = json.loads(os.pread(descriptor, 4096, 0).decode())
        return (
            f"pid {int(holder['pid'])} on {str(holder['host'])[:100]}, started "
            f"{str(holder['started'])[:40]}, {str(holder.get('purpose', 'writing'))[:60]}"
        )
    except (OSError, ValueError, KeyError, TypeError):
        return "a process that has not yet recorded itself"
