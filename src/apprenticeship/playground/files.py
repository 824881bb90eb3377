"""Export and import in the library's own formats, through bytes only.

Demonstrations travel as the ``.npz`` of :func:`apprenticeship.save_demonstrations`; a result as a
zip of the directory :meth:`apprenticeship.ApprenticeshipResult.save` writes (``result.json`` and
``arrays.npz``: unzip it and the CLI's ``--resume`` or ``ApprenticeshipResult.load`` read it).
Uploads are written to a fresh temporary directory under names chosen here and read back with
the library's loaders; no path the browser names is ever opened.
"""

from __future__ import annotations

import io
import tempfile
import zipfile
from pathlib import Path

import apprenticeship as ap
from apprenticeship.playground.limits import (
    MAX_DEMONSTRATION_BYTES,
    MAX_RESULT_ARRAY_BYTES,
    MAX_UPLOAD_BYTES,
    BadRequestError,
)

#: The files of a saved result, the only members a result zip may hold.
RESULT_MEMBERS = ("result.json", "arrays.npz")


def demonstrations_to_bytes(demonstrations: ap.Demonstrations) -> bytes:
    """The demonstrations as the library's ``.npz`` file."""
    with tempfile.TemporaryDirectory(prefix="playground-") as folder:
        path = Path(folder) / "demonstrations.npz"
        ap.save_demonstrations(demonstrations, path)
        return path.read_bytes()


def demonstrations_from_bytes(payload: bytes) -> ap.Demonstrations:
    """Read an uploaded ``.npz`` with :func:`apprenticeship.load_demonstrations` (400 if bad)."""
    _check_size(payload)
    with tempfile.TemporaryDirectory(prefix="playground-") as folder:
        path = Path(folder) / "upload.npz"
        path.write_bytes(payload)
        try:
            # The page's budget, not the loader's 1 GiB: a small zip bomb is refused before
            # anything is decompressed.
            return ap.load_demonstrations(path, max_bytes=MAX_DEMONSTRATION_BYTES)
        except ap.DemonstrationFormatError as error:
            message = str(error).replace(str(path), "the uploaded file")
            raise BadRequestError(f"not a demonstrations file: {message}") from error


def result_to_bytes(result: ap.ApprenticeshipResult) -> bytes:
    """The result directory of :meth:`ApprenticeshipResult.save`, zipped."""
    with tempfile.TemporaryDirectory(prefix="playground-") as folder:
        directory = result.save(Path(folder) / "result")
        buffer = io.BytesIO()
        with zipfile.ZipFile(buffer, "w", zipfile.ZIP_DEFLATED) as archive:
            for name in RESULT_MEMBERS:
                archive.write(directory / name, arcname=name)
        return buffer.getvalue()


def result_from_bytes(payload: bytes) -> ap.ApprenticeshipResult:
    """Read an uploaded result zip with :meth:`ApprenticeshipResult.load` (400 if bad).

    The zip must hold exactly ``result.json`` and ``arrays.npz``, at its top level or in one
    folder; their contents are copied (size-capped) into files named here.
    """
    _check_size(payload)
    try:
        archive = zipfile.ZipFile(io.BytesIO(payload))
    except zipfile.BadZipFile as error:
        raise BadRequestError(f"not a zip file: {error}") from error
    with archive, tempfile.TemporaryDirectory(prefix="playground-") as folder:
        members = {}
        for info in archive.infolist():
            if info.is_dir():
                continue
            parts = info.filename.split("/")
            name = parts[-1]
            folder_ok = len(parts) == 1 or (len(parts) == 2 and parts[0] not in ("", ".", ".."))
            if name not in RESULT_MEMBERS or name in members or not folder_ok or "\\" in name:
                raise BadRequestError(
                    f"unexpected member {info.filename!r}: a result zip holds only "
                    "result.json and arrays.npz"
                )
            if info.file_size > MAX_UPLOAD_BYTES:
                raise BadRequestError(f"member {name} is too large")
            members[name] = info
        if set(members) != set(RESULT_MEMBERS):
            raise BadRequestError("a result zip must hold result.json and arrays.npz")
        target = Path(folder)
        for name, info in members.items():
            try:
                data = archive.read(info)
            except Exception as error:  # corrupted member: CRC, zlib or header errors
                raise BadRequestError(f"cannot read {name} from the zip: {error}") from error
            (target / name).write_bytes(data)
        try:
            return ap.ApprenticeshipResult.load(target, max_bytes=MAX_RESULT_ARRAY_BYTES)
        except Exception as error:  # the loader's ValueError, or KeyError/TypeError on odd JSON
            message = str(error).replace(str(target), "the uploaded result")
            raise BadRequestError(
                f"not a saved result: {type(error).__name__}: {message}"
            ) from error


def _check_size(payload: bytes) -> None:
    if not payload:
        raise BadRequestError("the upload is empty")
    if len(payload) > MAX_UPLOAD_BYTES:
        raise BadRequestError(f"uploads are limited to {MAX_UPLOAD_BYTES // 2**20} MiB", 413)
