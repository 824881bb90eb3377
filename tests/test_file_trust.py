"""Only regular files are read, within a budget checked first.

Writes follow no planted link, give files the umask's mode, and one writer at a time holds an output
directory; re-signed result directories and sweep stores are checked field by field.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

import apprenticeship as ap
from apprenticeship.cli import main
from apprenticeship.data.storage import (
    CommittedDirectory,
    DirectoryLockedError,
    DirectoryWriter,
    StoredFileError,
    atomic_write,
    directory_lock,
    read_json,
    read_npz,
    read_regular,
)
from apprenticeship.experiments.sweep import Cell, load_store, run_sweep

SRC = str(Path(__file__).resolve().parent.parent / "src")
needs_fifo = pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="no FIFOs")
needs_dev_zero = pytest.mark.skipif(not Path("/dev/zero").exists(), reason="no /dev/zero")


# ---------------------------------------------------------------------- regular files only
@needs_dev_zero
@pytest.mark.parametrize(
    "read",
    [
        ap.load_demonstrations,
        lambda path: read_json(path),
        lambda path: read_npz(path),
        lambda path: read_regular(path, 10),
        lambda path: ap.ApprenticeshipResult.load(path),
    ],
)
def test_a_device_is_refused_before_a_byte_is_read(read) -> None:  # type: ignore[no-untyped-def]
    with pytest.raises(ValueError, match=r"not a regular file|no result"):
        read("/dev/zero")


@needs_fifo
def test_a_fifo_is_refused_without_blocking(tmp_path: Path) -> None:
    fifo = tmp_path / "demos.npz"
    os.mkfifo(fifo)
    start = time.perf_counter()
    with pytest.raises(ap.DemonstrationFormatError, match="not a regular file"):
        ap.load_demonstrations(fifo)
    with pytest.raises(StoredFileError, match="not a regular file"):
        read_json(fifo)
    assert time.perf_counter() - start < 5.0


def test_the_size_budget_is_checked_before_reading(tmp_path: Path) -> None:
    path = tmp_path / "big.json"
    path.write_bytes(b" " * 1000 + b"1")
    with pytest.raises(StoredFileError, match="1,001 bytes, more than the 1,000 allowed"):
        read_regular(path, 1000)
    assert read_json(path) == 1


@needs_dev_zero
def test_a_committed_file_replaced_by_a_device_is_refused(tmp_path: Path) -> None:
    writer = DirectoryWriter(tmp_path / "d", "example")
    writer.add_bytes("empty.bin", b"")
    writer.commit()
    (tmp_path / "d" / "empty.bin").unlink()
    (tmp_path / "d" / "empty.bin").symlink_to("/dev/zero")  # its declared size, 0, matches
    with pytest.raises(StoredFileError, match="missing or differs"):
        CommittedDirectory.open(tmp_path / "d", "example").read_bytes("empty.bin")


@needs_dev_zero
def test_reproduce_with_a_store_linked_to_a_device_is_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "d"
    out.mkdir()
    (out / "cells.jsonl").symlink_to("/dev/zero")
    with pytest.raises(SystemExit) as stopped:
        main(["reproduce", "gridworld", "--quick", "--out", str(out), "--executor", "serial"])
    error = capsys.readouterr().err.strip()
    assert stopped.value.code == 2 and "symbolic link" in error and len(error.splitlines()) == 1


# ---------------------------------------------------------------------- writes
def test_a_planted_store_link_receives_nothing(tmp_path: Path) -> None:
    target = tmp_path / "elsewhere.jsonl"
    target.write_text("")
    (tmp_path / "cells.jsonl").symlink_to(target)
    with pytest.raises(StoredFileError, match="symbolic link"):
        run_sweep(_double, [Cell("a", {"x": 1})], store=tmp_path / "cells.jsonl",
                  executor="serial", progress=False)  # fmt: skip
    assert target.read_text() == ""


def test_a_planted_directory_link_is_not_followed(tmp_path: Path) -> None:
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    folder = tmp_path / "run"
    folder.mkdir()
    (folder / "inner").symlink_to(elsewhere, target_is_directory=True)
    writer = DirectoryWriter(folder, "deep learn run")
    writer.add_bytes("inner/parameters.npz", b"data")
    with pytest.raises(StoredFileError, match="symbolic link"):
        writer.commit()
    assert list(elsewhere.iterdir()) == []


def test_saved_files_get_the_umasks_mode(tmp_path: Path) -> None:
    previous = os.umask(0o022)
    try:
        atomic_write(tmp_path / "a.bin", b"x")
        os.umask(0o077)
        atomic_write(tmp_path / "b.bin", b"x")
    finally:
        os.umask(previous)
    assert (tmp_path / "a.bin").stat().st_mode & 0o777 == 0o644
    assert (tmp_path / "b.bin").stat().st_mode & 0o777 == 0o600


# ---------------------------------------------------------------------- one writer at a time
HOLD = """
import sys, time
from apprenticeship.data.storage import directory_lock
with directory_lock(sys.argv[1], "a test holder"):
    print("held", flush=True)
    time.sleep(float(sys.argv[2]))
"""


def hold(folder: Path, seconds: float) -> subprocess.Popen[str]:
    process = subprocess.Popen([sys.executable, "-c", HOLD, str(folder), str(seconds)],
                               env={**os.environ, "PYTHONPATH": SRC}, stdout=subprocess.PIPE,
                               text=True)  # fmt: skip
    assert process.stdout is not None and process.stdout.readline().strip() == "held"
    return process


def test_a_second_writer_is_refused_naming_the_holder(tmp_path: Path) -> None:
    holder = hold(tmp_path, 30)
    try:
        with (
            pytest.raises(DirectoryLockedError, match=f"pid {holder.pid} on .*a test holder"),
            directory_lock(tmp_path),
        ):
            pass
        writer = DirectoryWriter(tmp_path, "example")
        writer.add_json("x.json", 1)
        with pytest.raises(DirectoryLockedError):
            writer.commit()
    finally:
        holder.kill()
        holder.wait()
    # The holder died (SIGKILL, nothing cleaned up): its lock is taken over.
    with directory_lock(tmp_path):
        pass
    assert not (tmp_path / ".apprenticeship.lock").exists()


def test_two_learn_runs_into_one_directory_one_refused(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "run"
    holder = hold(out, 30)
    try:
        with pytest.raises(SystemExit) as stopped:
            main(["learn", "--size", "16", "--macrocell", "4", "--demonstrations", "2",
                  "--max-iterations", "2", "--out", str(out), "--no-plots", "--json"])  # fmt: skip
    finally:
        holder.kill()
        holder.wait()
    error = capsys.readouterr().err.strip()
    assert stopped.value.code == 2 and f"pid {holder.pid}" in error
    assert len(error.splitlines()) == 1
    assert not (out / "manifest.json").exists()


def test_the_same_process_may_nest_locks(tmp_path: Path) -> None:
    with directory_lock(tmp_path), directory_lock(tmp_path / "."):
        writer = DirectoryWriter(tmp_path, "example")
        writer.add_json("x.json", [1])
        writer.commit()
    assert CommittedDirectory.open(tmp_path, "example").read_json("x.json") == [1]


# ---------------------------------------------------------------------- sweep stores
def _double(parameters: dict[str, int]) -> dict[str, object]:
    return {"value": 2 * parameters["x"], "curve": [1.0, 0.5]}


def _store_with(tmp_path: Path, change) -> Path:  # type: ignore[no-untyped-def]
    """A store of two cells whose lines ``change`` edits, each re-checksummed."""
    from apprenticeship.experiments import sweep

    store = tmp_path / "cells.jsonl"
    run_sweep(_double, [Cell("a", {"x": 1}), Cell("b", {"x": 2})], store=store,
              executor="serial", progress=False)  # fmt: skip
    entries = [json.loads(line) for line in store.read_text().splitlines()]
    entries = change(entries)
    lines = []
    for entry in entries:
        body = {key: entry[key] for key in ("key", "digest", "result")}
        lines.append(json.dumps({**body, "check": sweep._line_check(body)}))
    store.write_text("\n".join(lines) + "\n")
    return store


FIELDS = {"value": "number", "curve": "numbers"}


def test_a_duplicate_cell_line_is_refused(tmp_path: Path) -> None:
    def repeat(entries):  # type: ignore[no-untyped-def]
        return [*entries, {**entries[0], "result": {"value": 99}}]

    store = _store_with(tmp_path, repeat)
    with pytest.raises(StoredFileError, match=r"line 3 stores cell 'a' again \(first on line 1"):
        load_store(store)


def test_an_integer_past_64_bits_is_refused(tmp_path: Path) -> None:
    def huge(entries):  # type: ignore[no-untyped-def]
        entries[1]["result"]["value"] = 10**400
        return entries

    with pytest.raises(StoredFileError, match="line 2 holds the integer 1000"):
        load_store(_store_with(tmp_path, huge))


@pytest.mark.parametrize(
    ("result", "match"),
    [({"curve": [1.0]}, "has no 'value'"), ({"value": "1", "curve": [1.0]}, "finite number"),
     ({"value": 1.0, "curve": []}, "non-empty list"), ({"value": True, "curve": [1]}, "finite")],
)  # fmt: skip
def test_a_stored_result_without_its_fields_is_refused(tmp_path: Path, result, match) -> None:  # type: ignore[no-untyped-def]
    def replace(entries):  # type: ignore[no-untyped-def]
        entries[0]["result"] = result
        return entries

    store = _store_with(tmp_path, replace)
    with pytest.raises(StoredFileError, match=match):
        run_sweep(_double, [Cell("a", {"x": 1})], store=store, executor="serial",
                  progress=False, fields=FIELDS)  # fmt: skip


def test_a_fig3_line_without_its_margins_is_one_line_in_reproduce(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "grid"
    arguments = ["reproduce", "gridworld", "--quick", "--instances", "1", "--fig3-instances", "1",
                 "--trajectories", "1", "--iterations", "3", "--fig4-iterations", "3",
                 "--out", str(out), "--executor", "serial", "--json"]  # fmt: skip
    assert main(arguments) == 0
    capsys.readouterr()
    from apprenticeship.experiments import sweep

    lines = (out / "cells.jsonl").read_text().splitlines()
    for index, line in enumerate(lines):
        entry = json.loads(line)
        if entry["key"].startswith("fig3/"):
            body = {"key": entry["key"], "digest": entry["digest"], "result": {}}
            lines[index] = json.dumps({**body, "check": sweep._line_check(body)})
            break
    (out / "cells.jsonl").write_text("\n".join(lines) + "\n")
    with pytest.raises(SystemExit) as stopped:
        main(arguments)
    error = capsys.readouterr().err.strip()
    assert stopped.value.code == 2 and "has no 'scaled_margins'" in error
    assert len(error.splitlines()) == 1


# ---------------------------------------------------------------------- result directories
@pytest.fixture
def saved_result(tmp_path: Path) -> Path:
    mdp = ap.gridworld(8, 4, gamma=0.9)
    expert = ap.policy_iteration(mdp, np.linspace(-1, 1, mdp.n_features)).policy
    result = ap.projection(ap.feature_expectations(mdp, expert), ap.TabularInnerLoop(mdp),
                           eps=1e-6, max_iterations=6, seed=0)  # fmt: skip
    return result.save(tmp_path / "result")


def resign_result(folder: Path, meta_change=None, arrays_change=None) -> None:  # type: ignore[no-untyped-def]
    committed = CommittedDirectory.open(folder, "result")
    meta = committed.read_json("result.json")
    arrays = committed.read_npz("arrays.npz")
    if meta_change is not None:
        meta_change(meta)
    if arrays_change is not None:
        arrays_change(arrays)
    writer = DirectoryWriter(folder, "result")
    writer.add_json("result.json", meta)
    writer.add_npz("arrays.npz", arrays)
    writer.commit()


def _set(key, value):  # type: ignore[no-untyped-def]
    return lambda meta: meta.__setitem__(key, value)


def _reverse_projection_weights(arrays):  # type: ignore[no-untyped-def]
    arrays["projection_weights"] = arrays["projection_weights"][::-1].copy()


def _margins_up(meta):  # type: ignore[no-untyped-def]
    meta["margins"][-1] = meta["margins"][0] * 2


def _beta_out(meta):  # type: ignore[no-untyped-def]
    meta["betas"][1] = 1.5


@pytest.mark.parametrize(
    ("meta_change", "arrays_change", "match"),
    [
        (_set("eps", 10**400), None, "eps must be a finite number"),
        (lambda meta: meta.pop("gamma"), None, "no 'gamma'"),
        (_set("converged", True), None, "converged is True but the last margin"),
        (_margins_up, None, "never grow|distances"),
        (_beta_out, None, "beta"),
        (None, lambda arrays: arrays.__setitem__("mu_bar", arrays["mu_bar"] * 0.5), "distances"),
        (None, _reverse_projection_weights, "projection_weights @"),
    ],
)  # fmt: skip
def test_an_inconsistent_resigned_result_is_refused(  # type: ignore[no-untyped-def]
    saved_result: Path, meta_change, arrays_change, match
) -> None:
    ap.ApprenticeshipResult.load(saved_result)  # the original loads
    resign_result(saved_result, meta_change, arrays_change)
    with pytest.raises(ap.ResultFormatError, match=match):
        ap.ApprenticeshipResult.load(saved_result)


def test_an_unknown_array_member_is_refused_before_it_is_read(saved_result: Path) -> None:
    import resource

    def plant(arrays):  # type: ignore[no-untyped-def]
        arrays["bomb"] = np.zeros(2**24)  # 128 MiB declared, 130 kB compressed

    resign_result(saved_result, arrays_change=plant)
    before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    start = time.perf_counter()
    with pytest.raises(ap.ResultFormatError, match=r"unexpected members \['bomb.npy'\]"):
        ap.ApprenticeshipResult.load(saved_result)
    assert time.perf_counter() - start < 1.0
    assert (resource.getrusage(resource.RUSAGE_SELF).ru_maxrss - before) * 1024 < 64 * 2**20


@pytest.mark.parametrize("command", ["plot", "resume"])
def test_a_resigned_result_is_one_line_in_plot_and_resume(  # type: ignore[no-untyped-def]
    tmp_path: Path, capsys: pytest.CaptureFixture[str], command: str
) -> None:
    out = tmp_path / "run"
    learn = ["learn", "--size", "16", "--macrocell", "4", "--demonstrations", "2",
             "--max-iterations", "2", "--out", str(out), "--no-plots", "--json"]  # fmt: skip
    assert main(learn) == 0
    capsys.readouterr()
    committed = CommittedDirectory.open(out, "learn run")
    writer = DirectoryWriter(out, "learn run")
    for name in committed.files:
        data = committed.read_bytes(name)
        if name == "result.json":
            meta = json.loads(data)
            meta["eps"] = 10**400
            data = json.dumps(meta).encode()
        writer.add_bytes(name, data)
    writer.commit()
    arguments = ["plot", str(out)] if command == "plot" else [*learn, "--resume"]
    with pytest.raises(SystemExit) as stopped:
        main(arguments)
    error = capsys.readouterr().err.strip()
    assert stopped.value.code == 2 and "eps must be a finite number" in error
    assert len(error.splitlines()) == 1
