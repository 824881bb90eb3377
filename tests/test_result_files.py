"""Saved results: one commit per save, every field validated, only ValueError on load."""

from __future__ import annotations

import json
import resource
import time
import warnings
import zipfile
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import apprenticeship as ap
from apprenticeship.data.storage import npz_bytes


@pytest.fixture(scope="module")
def saved(tmp_path_factory: pytest.TempPathFactory) -> tuple[ap.ApprenticeshipResult, Path]:
    mdp = ap.gridworld(size=8, macrocell_size=4)
    expert = ap.policy_iteration(
        mdp, ap.sample_sparse_weights(mdp.n_features, np.random.default_rng(0))
    ).policy
    result = ap.projection(ap.feature_expectations(mdp, expert), ap.TabularInnerLoop(mdp),
                           eps=0.0, max_iterations=5, seed=0)  # fmt: skip
    folder = result.save(tmp_path_factory.mktemp("result"))
    return result, folder


def rewrite(folder: Path, meta: Any = None, arrays: dict[str, np.ndarray] | None = None) -> Path:
    """Replace the loose files of a result (no manifest: read as they are)."""
    (folder / "manifest.json").unlink(missing_ok=True)
    if meta is not None:
        (folder / "result.json").write_text(json.dumps(meta))
    if arrays is not None:
        (folder / "arrays.npz").write_bytes(npz_bytes(arrays))
    return folder


def parts(folder: Path) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    meta = json.loads((folder / "result.json").read_text())
    with np.load(folder / "arrays.npz") as archive:
        return meta, {key: archive[key] for key in archive.files}


def copy(saved_folder: Path, target: Path) -> Path:
    target.mkdir(parents=True, exist_ok=True)
    for name in ("result.json", "arrays.npz", "manifest.json"):
        (target / name).write_bytes((saved_folder / name).read_bytes())
    return target


def test_save_commits_a_manifest_and_round_trips(saved, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    result, folder = saved
    manifest = json.loads((folder / "manifest.json").read_text())
    assert set(manifest["files"]) == {"result.json", "arrays.npz"}
    assert ap.ApprenticeshipResult.load(folder) == result
    assert issubclass(ap.ResultFormatError, ValueError)


def test_a_file_changed_after_the_save_is_refused(saved, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    folder = copy(saved[1], tmp_path / "r")
    meta, _ = parts(folder)
    meta["margins"][2] = 0.0
    (folder / "result.json").write_text(json.dumps(meta))
    with pytest.raises(ap.ResultFormatError, match=r"differs from what manifest.json committed"):
        ap.ApprenticeshipResult.load(folder)


@pytest.mark.parametrize(
    ("change", "match"),
    [
        (lambda m, a: m["margins"].__setitem__(1, float("nan")), "margins\\[1\\] must be a finite"),
        (lambda m, a: m.__setitem__("algorithm", "gradient"), "unknown algorithm"),
        (
            lambda m, a: a.__setitem__("mixture_weights", a["mixture_weights"] * 2),
            "mixture_weights must be non-negative and sum to 1",
        ),
        (
            lambda m, a: a.__setitem__("policy_probabilities", a["policy_probabilities"][:0]),
            "policy_probabilities must hold 6 tabular policies",
        ),
        (lambda m, a: a.__setitem__("weights", a["weights"][:, :3]), "weights must be a float"),
        (lambda m, a: m.__setitem__("guarantee", 12.5), "guarantee 12.5 is not that of"),
        (lambda m, a: m.__setitem__("gamma", 1.5), "gamma must lie in"),
        (lambda m, a: m["repeated"].pop(), "repeated must be a list of 6"),
        (lambda m, a: a.__setitem__("mu_expert", a["mu_expert"].astype(np.int64)), "float array"),
    ],
)
def test_inconsistent_results_are_refused(saved, tmp_path: Path, change, match) -> None:  # type: ignore[no-untyped-def]
    folder = copy(saved[1], tmp_path / "r")
    meta, arrays = parts(folder)
    change(meta, arrays)
    with pytest.raises(ap.ResultFormatError, match=match):
        ap.ApprenticeshipResult.load(rewrite(folder, meta, arrays))


def test_a_huge_mu_bar_is_refused_without_a_numpy_warning(saved, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    folder = copy(saved[1], tmp_path / "r")
    meta, arrays = parts(folder)
    arrays["mu_bar"][-1, 0] = 1e300  # finite, but its distance to mu_E overflows
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)
        with pytest.raises(ap.ResultFormatError, match="margins are not the distances"):
            ap.ApprenticeshipResult.load(rewrite(folder, meta, arrays))


def test_a_small_arrays_file_cannot_ask_for_more_than_the_budget(saved, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    folder = copy(saved[1], tmp_path / "r")
    _, arrays = parts(folder)
    arrays["policy_probabilities"] = np.zeros((6, 2**10, 2**9))  # 25 MiB of zeros, 25 kB zipped
    rewrite(folder, arrays=arrays)
    assert (folder / "arrays.npz").stat().st_size < 100_000
    before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    with pytest.raises(ap.ResultFormatError, match="more than the 16,777,216 allowed"):
        ap.ApprenticeshipResult.load(folder, max_bytes=2**24)
    assert resource.getrusage(resource.RUSAGE_SELF).ru_maxrss - before < 16 * 1024  # KiB


# ---------------------------------------------------------------------- fuzzing
def mutations(data: bytes, rng: np.random.Generator) -> bytes:
    """Truncation, bit flips, byte runs or splices of ``data``."""
    choice = rng.integers(4)
    if choice == 0:
        return data[: rng.integers(len(data))]
    buffer = bytearray(data)
    if choice == 1:
        for _ in range(rng.integers(1, 8)):
            buffer[rng.integers(len(buffer))] ^= 1 << int(rng.integers(8))
    elif choice == 2:
        start = int(rng.integers(len(buffer)))
        buffer[start : start + int(rng.integers(1, 64))] = bytes([int(rng.integers(256))]) * 8
    else:
        start = int(rng.integers(len(buffer)))
        buffer[start:start] = bytes(rng.integers(0, 256, int(rng.integers(1, 32)), dtype=np.uint8))
    return bytes(buffer)


def json_mutation(meta: dict[str, Any], rng: np.random.Generator) -> str:
    """``result.json`` with a field replaced by a value of another type, NaN or deep nesting."""
    values: list[Any] = [None, True, -1, 1e308, float("nan"), "x", [], {}, [[[[1]]]], 5]
    key = list(meta)[int(rng.integers(len(meta)))]
    changed = dict(meta)
    if rng.random() < 0.1:
        changed[key] = "DEEP"
        return json.dumps(changed).replace('"DEEP"', "[" * 5000 + "]" * 5000)
    if isinstance(changed[key], list) and changed[key] and rng.random() < 0.5:
        items = list(changed[key])
        items[int(rng.integers(len(items)))] = values[int(rng.integers(len(values)))]
        changed[key] = items
    else:
        changed[key] = values[int(rng.integers(len(values)))]
    return json.dumps(changed)


def check_case(folder: Path) -> str:
    start = time.perf_counter()
    try:
        ap.ApprenticeshipResult.load(folder)
        outcome = "loaded"
    except ValueError:
        outcome = "refused"
    assert time.perf_counter() - start < 1.0
    return outcome


def run_fuzz(saved_folder: Path, tmp_path: Path, cases: int, seed: int) -> dict[str, int]:
    rng = np.random.default_rng(seed)
    meta, _ = parts(saved_folder)
    files = {name: (saved_folder / name).read_bytes() for name in ("result.json", "arrays.npz")}
    counts = {"loaded": 0, "refused": 0}
    before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    for case in range(cases):
        folder = copy(saved_folder, tmp_path / f"case{case % 8}")
        rewrite(folder)
        kind = case % 3
        if kind == 0:
            (folder / "arrays.npz").write_bytes(mutations(files["arrays.npz"], rng))
        elif kind == 1:
            (folder / "result.json").write_bytes(mutations(files["result.json"], rng))
        else:
            (folder / "result.json").write_text(json_mutation(meta, rng))
        counts[check_case(folder)] += 1
    assert resource.getrusage(resource.RUSAGE_SELF).ru_maxrss - before < 256 * 1024  # KiB
    return counts


def test_fuzzed_results_raise_only_value_errors(saved, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    counts = run_fuzz(saved[1], tmp_path, 150, seed=0)
    assert counts["refused"] > 100  # nearly every mutation is caught


@pytest.mark.slow
def test_fuzzed_results_raise_only_value_errors_many(saved, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    counts = run_fuzz(saved[1], tmp_path, 3000, seed=1)
    assert counts["refused"] > 2000


def test_every_loaded_fuzz_case_is_consistent(saved, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    # What still loads after a mutation passes every invariant a result promises.
    rng = np.random.default_rng(2)
    meta, _ = parts(saved[1])
    for case in range(100):
        folder = rewrite(copy(saved[1], tmp_path / f"c{case % 4}"))
        (folder / "result.json").write_text(json_mutation(meta, rng))
        try:
            result = ap.ApprenticeshipResult.load(folder)
        except ValueError:
            continue
        assert np.isfinite(result.margins).all() and result.algorithm in (
            "projection",
            "max_margin",
            "mwal",
        )
        assert len(result.policies) == len(result.history)
        assert abs(result.mixture_weights.sum() - 1) < 1e-6


def test_a_zip_member_that_is_not_npy_is_refused(saved, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    folder = rewrite(copy(saved[1], tmp_path / "r"))
    with zipfile.ZipFile(folder / "arrays.npz", "a") as archive:
        archive.writestr("evil.pkl", b"\x80\x04N.")
    with pytest.raises(ap.ResultFormatError, match="unexpected member"):
        ap.ApprenticeshipResult.load(folder)
