"""Fuzzing the Minari loader.

Every damaged local dataset is refused with a ValueError (``DemonstrationFormatError``), within a
second and without exhausting memory; a dataset whose HDF5 file declares more data than the budget
is refused before anything is read.
"""

from __future__ import annotations

import json
import resource
import shutil
import time
import warnings
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

import apprenticeship as ap

minari = pytest.importorskip("minari")
h5py = pytest.importorskip("h5py")

from apprenticeship.data.interop import load_minari, save_minari  # noqa: E402

DATASET = "fuzz/frozen-v0"


@pytest.fixture(scope="module")
def pristine(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Path]:
    root = tmp_path_factory.mktemp("minari")
    trajectories = [ap.Trajectory(np.arange(t + 1) % 16, np.arange(t) % 4, rewards=np.zeros(t))
                    for t in (3, 5, 2)]  # fmt: skip
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # Minari's advice to name an author
        save_minari(ap.Demonstrations.from_trajectories(trajectories), DATASET,
                    env="FrozenLake-v1", root=root)  # fmt: skip
    yield root


def mutate_bytes(path: Path, rng: np.random.Generator) -> None:
    data = bytearray(path.read_bytes())
    if rng.random() < 0.3:
        path.write_bytes(bytes(data[: rng.integers(len(data))]))
        return
    for _ in range(rng.integers(1, 8)):
        data[rng.integers(len(data))] ^= 1 << int(rng.integers(8))
    path.write_bytes(bytes(data))


def mutate_metadata(path: Path, rng: np.random.Generator) -> None:
    metadata = json.loads(path.read_text())
    key = sorted(metadata)[int(rng.integers(len(metadata)))]
    choice = int(rng.integers(4))
    if choice == 0:
        del metadata[key]
    elif choice == 1:
        metadata[key] = [[[["deep"]]]] if rng.random() < 0.5 else None
    elif choice == 2:
        metadata[key] = 10 ** int(rng.integers(1, 30))
    else:
        path.write_text("[" * 100_000 + "]" * 100_000)  # nesting past Python's recursion limit
        return
    path.write_text(json.dumps(metadata))


def one_case(pristine: Path, work: Path, seed: int) -> None:
    rng = np.random.default_rng(seed)
    shutil.rmtree(work, ignore_errors=True)
    shutil.copytree(pristine, work)
    data = work / DATASET / "data"
    if rng.random() < 0.6:
        mutate_bytes(data / "main_data.hdf5", rng)
    else:
        mutate_metadata(data / "metadata.json", rng)
    start = time.perf_counter()
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            loaded = load_minari(DATASET, root=work)
    except ValueError:
        pass
    else:
        assert isinstance(loaded, ap.Demonstrations)
    assert time.perf_counter() - start < 1.0, f"case {seed} took over a second"


def peak_rss_bytes() -> int:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024


def run_cases(pristine: Path, work: Path, seeds: range) -> None:
    before = peak_rss_bytes()
    for seed in seeds:
        one_case(pristine, work, seed)
    assert peak_rss_bytes() - before < 256 * 2**20


def test_damaged_minari_datasets_raise_only_value_errors(pristine: Path, tmp_path: Path) -> None:
    run_cases(pristine, tmp_path / "work", range(150))


@pytest.mark.slow
def test_damaged_minari_datasets_many_cases(pristine: Path, tmp_path: Path) -> None:
    run_cases(pristine, tmp_path / "work", range(150, 1150))


def test_a_huge_declared_dataset_is_refused_before_reading(pristine: Path, tmp_path: Path) -> None:
    work = tmp_path / "work"
    shutil.copytree(pristine, work)
    with h5py.File(work / DATASET / "data" / "main_data.hdf5", "a") as file:
        # 8 TB declared, nothing written: chunked storage allocates nothing up front.
        file["episode_0"].create_dataset("bomb", shape=(10**12,), dtype="f8", chunks=(1024,))
    before = peak_rss_bytes()
    with pytest.raises(ap.DemonstrationFormatError, match="max_bytes"):
        load_minari(DATASET, root=work)
    assert peak_rss_bytes() - before < 64 * 2**20


def test_object_data_is_refused(pristine: Path, tmp_path: Path) -> None:
    work = tmp_path / "work"
    shutil.copytree(pristine, work)
    with h5py.File(work / DATASET / "data" / "main_data.hdf5", "a") as file:
        file["episode_0"].create_dataset("notes", data=np.array([b"a", b"bc"], dtype=object),
                                         dtype=h5py.string_dtype())  # fmt: skip
    with pytest.raises(ap.DemonstrationFormatError, match="only numeric arrays"):
        load_minari(DATASET, root=work)


def test_the_budget_is_the_callers(pristine: Path) -> None:
    with pytest.raises(ap.DemonstrationFormatError, match="max_bytes"):
        load_minari(DATASET, root=pristine, max_bytes=16)
    assert load_minari(DATASET, root=pristine).n_transitions == 10
