"""Hypothesis fuzzing of every loader with mutations of valid files.

Manifests are re-signed after the change, so what is tested is the validation of the contents, not
the digests.

For each loader: a mutated file either loads into a consistent object or is refused with a
``ValueError``; no other exception, no case over ten seconds (a hang), and the process's peak
memory grows by less than 256 MiB over each loader's cases. Hypothesis shrinks a failure to
the smallest mutation that shows it. The fast tier runs a few hundred cases in all, the slow
tier thousands.
"""

from __future__ import annotations

import hashlib
import io
import json
import os
import resource
import shutil
import time
import warnings
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import apprenticeship as ap
from apprenticeship.data.interop import load_imitation_npz, save_imitation_npz
from apprenticeship.data.storage import MANIFEST_NAME, npz_bytes, read_npz
from apprenticeship.experiments import sweep
from apprenticeship.experiments.compare.runner import CELL_FIELDS

FAST, SLOW = 60, 1000
MEMORY_BUDGET = 256 * 2**20
#: A case over this is a hang (a loaded machine may take a second or two for a deep one).
CASE_SECONDS = 10.0


class Files(dict[str, bytes]):
    """A fixture's pristine files (a short repr, so a failure report stays readable)."""

    def __repr__(self) -> str:
        return f"<pristine files {sorted(self)}>"


def campaign(examples: int) -> Callable[[Any], Any]:
    return settings(max_examples=examples, deadline=None, derandomize=examples == FAST,
                    suppress_health_check=list(HealthCheck), database=None)  # fmt: skip


def peak_bytes() -> int:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024


@pytest.fixture
def memory() -> Iterator[None]:
    """The campaign's memory bound: the peak grows by less than the budget over a test's cases.

    Measured after its fixtures, so an import of torch does not count.
    """
    before = peak_bytes()
    yield
    assert peak_bytes() - before < MEMORY_BUDGET


def outcome(load: Callable[[], Any]) -> Any:
    """``load()``'s object, or None where it raised a ValueError; anything else fails."""
    start = time.perf_counter()
    try:
        loaded = load()
    except ValueError:
        loaded = None
    assert time.perf_counter() - start < CASE_SECONDS
    return loaded


# ---------------------------------------------------------------------- mutations
SPECIAL = st.sampled_from([10**400, -(10**400), 2**63, -1, 0, 1e308])
LEAVES = (st.none() | st.booleans() | st.integers(-(2**70), 2**70) | st.floats()
          | st.text(max_size=4) | SPECIAL)  # fmt: skip
JSON = st.recursive(
    LEAVES, lambda inner: st.lists(inner, max_size=3) | st.dictionaries(st.text(max_size=3), inner,
                                                                        max_size=3),
    max_leaves=6,
)  # fmt: skip


def mutate_json(data: st.DataObject, value: Any) -> Any:
    """``value`` with one place replaced, removed or deepened (drawn by hypothesis)."""
    if not isinstance(value, (dict, list)) or not value or data.draw(st.integers(0, 4)) == 0:
        kind = data.draw(st.integers(0, 9))
        if kind == 0:
            nested: Any = 0
            for _ in range(200):
                nested = [nested]
            return nested
        return data.draw(JSON)
    keys = sorted(value) if isinstance(value, dict) else list(range(len(value)))
    key = data.draw(st.sampled_from(keys))
    changed = dict(value) if isinstance(value, dict) else list(value)
    if data.draw(st.integers(0, 5)) == 0:
        del changed[key]
    else:
        changed[key] = mutate_json(data, changed[key])
    return changed


DTYPES = st.sampled_from(["bool", "int8", "uint8", "int64", "float32", "float64", "<U3"])


def mutate_array(data: st.DataObject, array: np.ndarray) -> np.ndarray:
    kind = data.draw(st.integers(0, 5))
    if kind == 0 and array.size:  # one entry changed
        changed = array.astype(np.float64) if array.dtype.kind in "biu" else array.copy()
        if changed.dtype.kind == "f":
            index = data.draw(st.integers(0, changed.size - 1))
            value = data.draw(st.sampled_from([np.nan, np.inf, -1.0, 1e300, -(2.0**62), 0.5, 7.0]))
            with np.errstate(over="ignore"):  # 1e300 in a float32 array is inf, on purpose
                changed.reshape(-1)[index] = value
            return changed.astype(array.dtype) if array.dtype.kind == "f" else changed
    if kind == 1:  # another shape
        size = data.draw(st.integers(0, 4))
        return np.resize(array, (size, *array.shape[1:])) if array.ndim else np.zeros(size)
    if kind == 2:  # another dtype
        dtype = data.draw(DTYPES)
        try:
            return array.astype(dtype)
        except (TypeError, ValueError):
            return np.zeros(array.shape, dtype)
    if kind == 3 and array.dtype.kind in "iuf":  # scaled or negated
        return array * data.draw(st.sampled_from([-1, 2, 0]))
    if kind == 4:
        return np.array(data.draw(st.integers(-5, 5)))
    if array.ndim > 1:
        return np.swapaxes(array, 0, -1).copy()
    return array[::-1].copy() if array.ndim else np.array([array, array])


def mutate_arrays(data: st.DataObject, arrays: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    changed = dict(arrays)
    key = data.draw(st.sampled_from(sorted(changed)))
    action = data.draw(st.integers(0, 7))
    if action == 0:
        del changed[key]
    elif action == 1:
        changed["extra"] = np.zeros(3)
    else:
        changed[key] = mutate_array(data, changed[key])
    return changed


def mutate_bytes(data: st.DataObject, blob: bytes) -> bytes:
    if data.draw(st.booleans()):
        return blob[: data.draw(st.integers(0, len(blob)))]
    buffer = bytearray(blob)
    for _ in range(data.draw(st.integers(1, 4))):
        buffer[data.draw(st.integers(0, len(buffer) - 1))] ^= 1 << data.draw(st.integers(0, 7))
    return bytes(buffer)


def write_signed(folder: Path, kind: str, files: dict[str, bytes]) -> None:
    """The files and a manifest committing them (digests recomputed: a re-signed directory)."""
    if folder.exists():
        shutil.rmtree(folder)
    folder.mkdir(parents=True)
    entries = {}
    for name, blob in files.items():
        (folder / name).parent.mkdir(parents=True, exist_ok=True)
        (folder / name).write_bytes(blob)
        entries[name] = {"size": len(blob), "sha256": hashlib.sha256(blob).hexdigest()}
    manifest = {"format": "apprenticeship.manifest", "version": 1, "kind": kind, "files": entries}
    (folder / MANIFEST_NAME).write_text(json.dumps(manifest))


def npz(arrays: dict[str, np.ndarray]) -> bytes:
    try:
        return npz_bytes(arrays, compress=False)
    except (TypeError, ValueError):
        return npz_bytes({}, compress=False)


# ---------------------------------------------------------------------- results
@pytest.fixture(scope="module")
def result_files(tmp_path_factory: pytest.TempPathFactory) -> dict[str, bytes]:
    mdp = ap.gridworld(size=8, macrocell_size=4)
    expert = ap.policy_iteration(
        mdp, ap.sample_sparse_weights(mdp.n_features, np.random.default_rng(0))).policy  # fmt: skip
    result = ap.projection(ap.feature_expectations(mdp, expert), ap.TabularInnerLoop(mdp),
                           eps=1e-3, max_iterations=5, seed=0)  # fmt: skip
    folder = result.save(tmp_path_factory.mktemp("result") / "r")
    return Files({name: (folder / name).read_bytes() for name in ("result.json", "arrays.npz")})


def check_result(loaded: ap.ApprenticeshipResult) -> None:
    """What a loaded result promises."""
    assert np.isfinite(loaded.margins).all() and loaded.iterations + 1 == len(loaded.history)
    assert len(loaded.policies) == len(loaded.history)
    assert abs(loaded.mixture_weights.sum() - 1) < 1e-6 and (loaded.mixture_weights >= -1e-9).all()
    assert loaded.converged == (loaded.margins[-1] <= loaded.eps)
    assert np.isfinite(loaded.guarantee)


def result_case(data: st.DataObject, files: dict[str, bytes], folder: Path) -> None:
    meta = json.loads(files["result.json"])
    arrays = read_npz(io.BytesIO(files["arrays.npz"]), label="arrays")
    target = data.draw(st.integers(0, 2))
    changed = dict(files)
    if target == 0:
        changed["result.json"] = json.dumps(mutate_json(data, meta)).encode()
    elif target == 1:
        changed["arrays.npz"] = npz(mutate_arrays(data, arrays))
    else:
        name = data.draw(st.sampled_from(sorted(files)))
        changed[name] = mutate_bytes(data, files[name])
    write_signed(folder, "result", changed)
    loaded = outcome(lambda: ap.ApprenticeshipResult.load(folder))
    if loaded is not None:
        check_result(loaded)


@given(data=st.data())
@campaign(FAST)
def test_results(data: st.DataObject, result_files, tmp_path: Path, memory) -> None:  # type: ignore[no-untyped-def]
    result_case(data, result_files, tmp_path / "case")


@pytest.mark.slow
@given(data=st.data())
@campaign(SLOW)
def test_results_many(data: st.DataObject, result_files, tmp_path: Path, memory) -> None:  # type: ignore[no-untyped-def]
    result_case(data, result_files, tmp_path / "case")


# ---------------------------------------------------------------------- demonstration files
def demonstrations() -> ap.Demonstrations:
    trajectories = [ap.Trajectory(np.arange(t + 1) % 5, np.arange(t) % 2, rewards=np.ones(t))
                    for t in (3, 4, 2)]  # fmt: skip
    return ap.Demonstrations.from_trajectories(trajectories, metadata={"env": "x", "seed": 1})


@pytest.fixture(scope="module")
def demonstration_files(tmp_path_factory: pytest.TempPathFactory) -> dict[str, bytes]:
    folder = tmp_path_factory.mktemp("demos")
    ap.save_demonstrations(demonstrations(), folder / "ours.npz")
    save_imitation_npz(demonstrations(), folder / "imitation.npz", infos=False)
    return Files({name: (folder / f"{name}.npz").read_bytes() for name in ("ours", "imitation")})


LOADERS = {"ours": ap.load_demonstrations, "imitation": load_imitation_npz}


def demonstrations_case(data: st.DataObject, files: dict[str, bytes], path: Path) -> None:
    name = data.draw(st.sampled_from(sorted(files)))
    if data.draw(st.booleans()):
        blob = npz(mutate_arrays(data, read_npz(io.BytesIO(files[name]), label=name)))
    else:
        blob = mutate_bytes(data, files[name])
    path.write_bytes(blob)
    loaded = outcome(lambda: LOADERS[name](path))
    if loaded is not None:
        assert isinstance(loaded, ap.Demonstrations) and loaded.offsets[-1] == len(loaded.actions)


@given(data=st.data())
@campaign(FAST)
def test_demonstration_files(
    data: st.DataObject, demonstration_files, tmp_path: Path, memory
) -> None:  # type: ignore[no-untyped-def]
    demonstrations_case(data, demonstration_files, tmp_path / "case.npz")


@pytest.mark.slow
@given(data=st.data())
@campaign(SLOW)
def test_demonstration_files_many(
    data: st.DataObject, demonstration_files, tmp_path: Path, memory
) -> None:  # type: ignore[no-untyped-def]
    demonstrations_case(data, demonstration_files, tmp_path / "case.npz")


# ---------------------------------------------------------------------- Minari directories
MINARI_ID = "fuzz/lake-v0"


@pytest.fixture(scope="module")
def minari_root(tmp_path_factory: pytest.TempPathFactory) -> Path:
    pytest.importorskip("minari")
    from apprenticeship.data.interop import save_minari

    root = tmp_path_factory.mktemp("minari")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        save_minari(demonstrations(), MINARI_ID, observation_space=_space(5),
                    action_space=_space(2), root=root)  # fmt: skip
    return root


def _space(n: int) -> Any:
    import gymnasium

    return gymnasium.spaces.Discrete(n)


def minari_case(data: st.DataObject, pristine: Path, work: Path) -> None:
    import h5py

    from apprenticeship.experiments.learn_gym import load_demonstrations_file

    if work.exists():
        shutil.rmtree(work)
    shutil.copytree(pristine, work)
    folder = work.joinpath(*MINARI_ID.split("/"))
    metadata_path = folder / "data" / "metadata.json"
    hdf5 = folder / "data" / "main_data.hdf5"
    target = data.draw(st.integers(0, 2))
    if target == 0:
        metadata = json.loads(metadata_path.read_text())
        metadata_path.write_text(json.dumps(mutate_json(data, metadata)))
    elif target == 1:
        with h5py.File(hdf5, "a") as file:
            episode = file[data.draw(st.sampled_from(sorted(file)))]
            key = data.draw(st.sampled_from(sorted(episode)))
            value = mutate_array(data, np.asarray(episode[key][()]))
            del episode[key]
            if data.draw(st.integers(0, 5)):
                episode.create_dataset(key, data=value if value.dtype.kind != "U" else
                                       value.astype("S"))  # fmt: skip
    else:
        hdf5.write_bytes(mutate_bytes(data, hdf5.read_bytes()))
    loaded = outcome(lambda: load_demonstrations_file(folder))
    if loaded is not None:
        assert isinstance(loaded, ap.Demonstrations) and len(loaded) == 3


@given(data=st.data())
@campaign(FAST)
def test_minari_directories(data: st.DataObject, minari_root: Path, tmp_path: Path, memory) -> None:  # type: ignore[no-untyped-def]
    minari_case(data, minari_root, tmp_path / "work")


@pytest.mark.slow
@given(data=st.data())
@campaign(SLOW)
def test_minari_directories_many(
    data: st.DataObject, minari_root: Path, tmp_path: Path, memory
) -> None:  # type: ignore[no-untyped-def]
    minari_case(data, minari_root, tmp_path / "work")


# ---------------------------------------------------------------------- sweep stores
@pytest.fixture(scope="module")
def store_lines() -> list[dict[str, Any]]:
    from apprenticeship.experiments.compare import compare_cell

    cells = [{"task": "gridworld", "size": 8, "macrocell": 4, "seed": 0, "m": m,
              "algorithm": "expert"} for m in (1, 2)]  # fmt: skip
    return [{"key": f"c{index}", "digest": "d", "result": compare_cell(parameters)}
            for index, parameters in enumerate(cells)]  # fmt: skip


def store_case(data: st.DataObject, lines: list[dict[str, Any]], store: Path) -> None:
    entries = [dict(entry) for entry in lines]
    index = data.draw(st.integers(0, len(entries) - 1))
    action = data.draw(st.integers(0, 5))
    if action == 0:
        entries.append(dict(entries[index]))  # a duplicate
    else:
        entries[index] = {**entries[index], "result": mutate_json(data, entries[index]["result"])}
    text = "".join(json.dumps({**entry, "check": sweep._line_check(entry)}) + "\n"
                   for entry in entries)  # fmt: skip
    store.write_text(text if action != 1 else text[: data.draw(st.integers(0, len(text)))])

    def load() -> dict[str, Any]:
        stored = sweep.load_store(store)
        for key, result in stored.items():
            sweep.check_result_fields(result, CELL_FIELDS, key)
        return stored

    loaded = outcome(load)
    if loaded is not None:
        for result in loaded.values():
            assert all(result.get(name) is None or np.isfinite(float(result[name]))
                       for name in CELL_FIELDS)  # fmt: skip


@given(data=st.data())
@campaign(FAST)
def test_sweep_stores(data: st.DataObject, store_lines, tmp_path: Path, memory) -> None:  # type: ignore[no-untyped-def]
    store_case(data, store_lines, tmp_path / "cells.jsonl")


@pytest.mark.slow
@given(data=st.data())
@campaign(SLOW)
def test_sweep_stores_many(data: st.DataObject, store_lines, tmp_path: Path, memory) -> None:  # type: ignore[no-untyped-def]
    store_case(data, store_lines, tmp_path / "cells.jsonl")


# ---------------------------------------------------------------------- deep checkpoints
def make_inner() -> Any:
    from apprenticeship.envs import TabularEnv
    from apprenticeship.inner_loops.sb3 import StableBaselinesInnerLoop, StableBaselinesSettings

    mdp = ap.random_mdp(6, 2, 6, gamma=0.9, seed=0)
    settings = StableBaselinesSettings(
        learner="dqn", n_envs=1, timesteps=64, evaluation_episodes=1, horizon=10,
        learner_kwargs={"learning_starts": 16, "buffer_size": 200}, relabel_replay_buffer=True,
    )  # fmt: skip
    return StableBaselinesInnerLoop(lambda: TabularEnv(mdp, max_episode_steps=20),
                                    ap.OneHotFeatures(6), settings, gamma=0.9, seed=0)  # fmt: skip


@pytest.fixture(scope="module")
def checkpoint_files(tmp_path_factory: pytest.TempPathFactory) -> dict[str, bytes]:
    pytest.importorskip("stable_baselines3")
    inner = make_inner()
    inner.best_response(np.full(6, 0.3), np.random.default_rng(0))
    folder = tmp_path_factory.mktemp("checkpoint") / "c"
    inner.save_checkpoint(folder)
    return Files({name: (folder / name).read_bytes() for name in sorted(os.listdir(folder))
                  if name != MANIFEST_NAME})  # fmt: skip


def checkpoint_case(data: st.DataObject, files: dict[str, bytes], folder: Path) -> None:
    changed = dict(files)
    name = data.draw(st.sampled_from(sorted(files)))
    if name.endswith(".json"):
        changed[name] = json.dumps(mutate_json(data, json.loads(files[name]))).encode()
    elif data.draw(st.integers(0, 3)):
        changed[name] = npz(mutate_arrays(data, read_npz(io.BytesIO(files[name]), label=name)))
    else:
        changed[name] = mutate_bytes(data, files[name])
    write_signed(folder, "sb3 checkpoint", changed)
    inner = make_inner()
    if outcome(lambda: inner.load_checkpoint(folder) or True):
        # What loads trains on: a best response runs without an exception.
        inner.best_response(np.full(6, -0.2), np.random.default_rng(1))


@given(data=st.data())
@campaign(FAST // 6)
def test_deep_checkpoints(data: st.DataObject, checkpoint_files, tmp_path: Path, memory) -> None:  # type: ignore[no-untyped-def]
    checkpoint_case(data, checkpoint_files, tmp_path / "c")


@pytest.mark.slow
@given(data=st.data())
@campaign(SLOW // 4)
def test_deep_checkpoints_many(
    data: st.DataObject, checkpoint_files, tmp_path: Path, memory
) -> None:  # type: ignore[no-untyped-def]
    checkpoint_case(data, checkpoint_files, tmp_path / "c")
