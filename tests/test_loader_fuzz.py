"""Fuzzing the demonstration loaders.

Every damaged file is refused with a ValueError (``DemonstrationFormatError``), within a second and
without exhausting memory.
"""

from __future__ import annotations

import io
import resource
import struct
import time
import zipfile
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

import apprenticeship as ap
from apprenticeship.data.interop import load_imitation_npz, save_imitation_npz


def demonstrations() -> ap.Demonstrations:
    trajectories = [ap.Trajectory(np.arange(t + 1) % 5, np.arange(t) % 2, rewards=np.ones(t))
                    for t in (3, 4, 2)]  # fmt: skip
    return ap.Demonstrations.from_trajectories(trajectories, metadata={"env": "x", "seed": 1})


def npz_members(data: bytes) -> dict[str, np.ndarray]:
    # Our own freshly written files; the imitation layout's `infos` member is pickled.
    with np.load(io.BytesIO(data), allow_pickle=True) as archive:
        return {key: archive[key] for key in archive.files}


def rezip(arrays: dict[str, np.ndarray]) -> bytes:
    buffer = io.BytesIO()
    np.savez_compressed(buffer, **arrays)  # type: ignore[arg-type]
    return buffer.getvalue()


def byte_mutation(data: bytes, rng: np.random.Generator) -> bytes:
    if rng.random() < 0.3:
        return data[: rng.integers(len(data))]
    buffer = bytearray(data)
    for _ in range(rng.integers(1, 6)):
        buffer[rng.integers(len(buffer))] ^= 1 << int(rng.integers(8))
    return bytes(buffer)


def array_mutation(arrays: dict[str, np.ndarray], rng: np.random.Generator) -> bytes:
    """A member replaced by the wrong dtype, shape, NaN, an empty or 0-d array, or removed."""
    changed = dict(arrays)
    key = sorted(changed)[int(rng.integers(len(changed)))]
    value = changed[key]
    choice = int(rng.integers(7))
    if choice == 0:
        changed[key] = np.full(value.shape, np.nan)
    elif choice == 1:
        changed[key] = np.array(3)
    elif choice == 2:
        changed[key] = np.zeros((2, 2, 2))
    elif choice == 3:
        changed[key] = np.array(["a", "b"])
    elif choice == 4:
        del changed[key]
    elif choice == 5:
        changed[key] = np.zeros(value.shape, np.complex128)
    else:
        changed[key] = np.array("[" * 10_000 + "]" * 10_000)
    try:
        return rezip(changed)
    except (TypeError, ValueError):
        return rezip(arrays)


def forged_bomb() -> bytes:
    """A zip whose observations member declares 10**11 floats."""
    header = repr({"descr": "<f8", "fortran_order": False, "shape": (10**11,)}).encode()
    header += b" " * (-(len(header) + 11) % 64) + b"\n"
    buffer = io.BytesIO()
    with zipfile.ZipFile(buffer, "w", zipfile.ZIP_DEFLATED) as archive:
        archive.writestr("observations.npy", b"\x93NUMPY\x01\x00" + struct.pack("<H", len(header))
                         + header)  # fmt: skip
    return buffer.getvalue()


def fuzz(
    load: Callable[[Path], object], good: bytes, tmp_path: Path, cases: int, seed: int
) -> dict[str, int]:
    rng = np.random.default_rng(seed)
    arrays = npz_members(good)
    counts = {"loaded": 0, "refused": 0}
    before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    path = tmp_path / "case.npz"
    for case in range(cases):
        data = byte_mutation(good, rng) if case % 2 else array_mutation(arrays, rng)
        path.write_bytes(forged_bomb() if case % 97 == 0 else data)
        start = time.perf_counter()
        try:
            load(path)
            counts["loaded"] += 1
        except ap.DemonstrationFormatError:
            counts["refused"] += 1
        assert time.perf_counter() - start < 1.0
    assert resource.getrusage(resource.RUSAGE_SELF).ru_maxrss - before < 256 * 1024  # KiB
    return counts


def saved_bytes(save: Callable[[ap.Demonstrations, Path], None], tmp_path: Path) -> bytes:
    save(demonstrations(), tmp_path / "good.npz")
    return (tmp_path / "good.npz").read_bytes()


LOADERS = {
    "demonstrations": (ap.save_demonstrations, ap.load_demonstrations),
    "imitation": (save_imitation_npz, load_imitation_npz),
}


@pytest.mark.parametrize("name", sorted(LOADERS))
def test_fuzzed_files_are_refused_with_the_format_error(name: str, tmp_path: Path) -> None:
    save, load = LOADERS[name]
    counts = fuzz(load, saved_bytes(save, tmp_path), tmp_path, 300, seed=0)
    assert counts["refused"] > 200


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(LOADERS))
def test_fuzzed_files_are_refused_with_the_format_error_many(name: str, tmp_path: Path) -> None:
    save, load = LOADERS[name]
    counts = fuzz(load, saved_bytes(save, tmp_path), tmp_path, 3000, seed=1)
    assert counts["refused"] > 2000


def test_deeply_nested_metadata_is_a_format_error(tmp_path: Path) -> None:
    arrays = npz_members(saved_bytes(ap.save_demonstrations, tmp_path))
    arrays["metadata"] = np.array('{"a": ' + "[" * 100_000 + "]" * 100_000 + "}")
    (tmp_path / "deep.npz").write_bytes(rezip(arrays))
    with pytest.raises(ap.DemonstrationFormatError, match="metadata"):
        ap.load_demonstrations(tmp_path / "deep.npz")


def test_a_scalar_acts_member_is_a_format_error(tmp_path: Path) -> None:
    arrays = npz_members(saved_bytes(save_imitation_npz, tmp_path))
    arrays["acts"] = np.array(1)
    (tmp_path / "scalar.npz").write_bytes(rezip(arrays))
    with pytest.raises(ap.DemonstrationFormatError, match="acts must be an array"):
        load_imitation_npz(tmp_path / "scalar.npz")


def test_a_small_file_declaring_gigabytes_is_refused_before_reading(tmp_path: Path) -> None:
    arrays = npz_members(saved_bytes(ap.save_demonstrations, tmp_path))
    arrays["observations"] = np.zeros(2**22 + 12)  # 32 MiB of zeros: a ~32 kB member
    (tmp_path / "big.npz").write_bytes(rezip(arrays))
    before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    with pytest.raises(ap.DemonstrationFormatError, match="more than the 1,048,576 allowed"):
        ap.load_demonstrations(tmp_path / "big.npz", max_bytes=2**20)
    assert resource.getrusage(resource.RUSAGE_SELF).ru_maxrss - before < 16 * 1024  # KiB
    (tmp_path / "bomb.npz").write_bytes(forged_bomb())
    with pytest.raises(ap.DemonstrationFormatError, match=r"compression ratio|declares"):
        ap.load_demonstrations(tmp_path / "bomb.npz")


def test_a_loaded_dataset_holds_each_array_once(tmp_path: Path) -> None:
    demos = ap.Demonstrations.from_trajectories(
        [ap.Trajectory(np.zeros((2**16 + 1, 8)), np.zeros(2**16, dtype=np.int64))]
    )  # 4 MiB of observations
    demos.save(tmp_path / "d.npz")
    loaded = ap.load_demonstrations(tmp_path / "d.npz")
    assert loaded == demos and loaded.observations.base is None  # not a copy of a copy
