"""Atomic, manifest-committed files and budgeted reading (:mod:`apprenticeship.data.storage`)."""

from __future__ import annotations

import io
import json
import os
import resource
import struct
import zipfile
from pathlib import Path

import numpy as np
import pytest

from apprenticeship.data import storage
from apprenticeship.data.storage import (
    CommittedDirectory,
    DirectoryWriter,
    StoredFileError,
    atomic_write,
    npz_bytes,
    parse_json,
    read_npz,
)


def forged_npy(shape: tuple[int, ...], dtype: str = "<f8", payload: bytes = b"") -> bytes:
    """An .npy member whose header declares ``shape`` but which holds only ``payload``."""
    header = repr({"descr": dtype, "fortran_order": False, "shape": shape}).encode()
    header += b" " * (-(len(header) + 11) % 64) + b"\n"
    return b"\x93NUMPY\x01\x00" + struct.pack("<H", len(header)) + header + payload


def zipped(members: dict[str, bytes]) -> bytes:
    buffer = io.BytesIO()
    with zipfile.ZipFile(buffer, "w", zipfile.ZIP_DEFLATED) as archive:
        for name, data in members.items():
            archive.writestr(name, data)
    return buffer.getvalue()


def test_round_trip_of_every_allowed_kind() -> None:
    arrays = {"f": np.arange(6.0).reshape(2, 3),
              "F": np.asfortranarray(np.arange(6).reshape(2, 3)),
              "b": np.array([True, False]), "s": np.array("text"),
              "e": np.zeros((0, 4))}  # fmt: skip
    loaded = read_npz(io.BytesIO(npz_bytes(arrays)), label="x")
    assert loaded.keys() == arrays.keys()
    for key, array in arrays.items():
        np.testing.assert_array_equal(loaded[key], array)
        assert loaded[key].dtype == array.dtype


def test_a_huge_declared_shape_is_refused_before_anything_is_allocated() -> None:
    # 10**12 float64 (8 TB) declared in a file of a few hundred bytes.
    bomb = zipped({"x.npy": forged_npy((10**6, 10**6))})
    before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    with pytest.raises(StoredFileError, match="declares"):
        read_npz(io.BytesIO(bomb), label="bomb")
    assert resource.getrusage(resource.RUSAGE_SELF).ru_maxrss - before < 64 * 1024  # KiB


def test_the_budget_is_a_total_over_members() -> None:
    arrays = {f"a{i}": np.zeros(1000) for i in range(4)}  # 32,000 bytes in all
    data = npz_bytes(arrays)
    assert len(read_npz(io.BytesIO(data), budget=32_000, label="x")) == 4
    with pytest.raises(StoredFileError, match="more than the 31,999 allowed"):
        read_npz(io.BytesIO(data), budget=31_999, label="x")


@pytest.mark.parametrize(
    ("member", "match"),
    [
        (forged_npy((2,), "|O", b"\x00" * 16), "dtype"),
        (forged_npy((2,), "<c16", b"\x00" * 32), "dtype"),
        (forged_npy((3,), "<f8", b"\x00" * 16), "declares 24 bytes but its member holds 16"),
        (b"not an npy file at all", "readable"),
    ],
)
def test_members_that_are_not_plain_arrays_are_refused(member: bytes, match: str) -> None:
    with pytest.raises(StoredFileError, match=match):
        read_npz(io.BytesIO(zipped({"x.npy": member})), label="x")


def test_a_member_claiming_more_than_deflate_can_expand_is_refused() -> None:
    data = bytearray(zipped({"x.npy": forged_npy((4,), payload=b"\x00" * 32)}))
    # Patch the declared uncompressed size (local header and central directory) upwards.
    real = 128 + 32
    forged = struct.pack("<I", 10**8)
    for offset in range(len(data) - 4):
        if data[offset : offset + 4] == struct.pack("<I", real):
            data[offset : offset + 4] = forged
    with pytest.raises(StoredFileError, match="compression ratio"):
        read_npz(io.BytesIO(bytes(data)), label="x")


def test_json_nesting_is_capped_without_recursion_errors() -> None:
    with pytest.raises(StoredFileError, match=r"not valid JSON|deeper"):
        parse_json("[" * 100_000 + "]" * 100_000, "deep")
    with pytest.raises(StoredFileError, match="deeper than 64"):
        parse_json("[" * 70 + "]" * 70, "deep")
    assert parse_json("[" * 10 + "]" * 10, "shallow") == json.loads("[" * 10 + "]" * 10)


def test_atomic_write_leaves_no_temporary_files(tmp_path: Path) -> None:
    atomic_write(tmp_path / "a.bin", b"one")
    atomic_write(tmp_path / "a.bin", b"two")
    assert (tmp_path / "a.bin").read_bytes() == b"two"
    assert os.listdir(tmp_path) == ["a.bin"]


def commit(folder: Path, value: int) -> None:
    writer = DirectoryWriter(folder, "test")
    writer.add_json("a.json", {"value": value})
    writer.add_npz("sub/b.npz", {"x": np.full(3, float(value))})
    writer.commit()


def test_a_reader_sees_the_old_set_or_the_new_one(tmp_path: Path, monkeypatch) -> None:  # type: ignore[no-untyped-def]
    commit(tmp_path, 1)
    # A crash after the manifest was replaced but before the pending files were renamed.
    monkeypatch.setattr(storage, "_roll_forward", lambda folder: None)
    commit(tmp_path, 2)
    monkeypatch.undo()
    assert json.loads((tmp_path / "a.json").read_text()) == {"value": 1}  # old file in place
    committed = CommittedDirectory.open(tmp_path, "test")
    assert committed.read_json("a.json") == {"value": 2}  # ...but the commit is the new one
    np.testing.assert_array_equal(committed.read_npz("sub/b.npz")["x"], np.full(3, 2.0))
    commit(tmp_path, 3)  # the next commit rolls the pending files forward first
    assert CommittedDirectory.open(tmp_path, "test").read_json("a.json") == {"value": 3}
    assert not list(tmp_path.rglob("*.pending"))


def test_a_file_changed_after_its_commit_is_refused(tmp_path: Path) -> None:
    commit(tmp_path, 1)
    (tmp_path / "a.json").write_text('{"value": 9}')
    with pytest.raises(StoredFileError, match=r"differs from what manifest.json committed"):
        CommittedDirectory.open(tmp_path, "test").read_json("a.json")
    with pytest.raises(StoredFileError, match=r"no manifest.json"):
        CommittedDirectory.open(tmp_path / "sub", "test")
