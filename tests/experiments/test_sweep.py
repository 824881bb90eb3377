"""The sweep runner: executors agree, finished cells are stored, interrupted sweeps resume."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from apprenticeship.experiments.reproductions.gridworld import fig3_cell, fig4_cell
from apprenticeship.experiments.sweep import Cell, load_store, run_sweep


def tiny_cells() -> list[Cell]:
    common = {"size": 8, "macrocell": 4, "iterations": 4, "eps": 0.001}
    cells = [
        Cell(f"fig4/{seed}/{m}/{method}", {**common, "seed": seed, "m": m, "method": method})
        for seed in range(2)
        for m in (1, 5)
        for method in ("irl_all", "mimic")
    ]
    cells += [
        Cell(f"fig3/{seed}/{algorithm}", {**common, "seed": seed, "algorithm": algorithm})
        for seed in range(2)
        for algorithm in ("projection", "max_margin")
    ]
    return cells


def dispatch(parameters: dict) -> dict:  # type: ignore[type-arg]
    return fig3_cell(parameters) if "algorithm" in parameters else fig4_cell(parameters)


def comparable(results: dict) -> dict:  # type: ignore[type-arg]
    """Results without wall-clock timings."""
    return {
        key: {k: v for k, v in value.items() if k != "seconds"} for key, value in results.items()
    }


def test_process_pool_matches_serial(tmp_path: Path) -> None:
    cells = tiny_cells()
    serial = run_sweep(dispatch, cells, executor="serial", progress=False)
    pooled = run_sweep(dispatch, cells, executor="process", workers=2, progress=False)
    assert comparable(serial) == comparable(pooled)
    assert list(pooled) == [cell.key for cell in cells]


def test_store_resumes_an_interrupted_sweep(tmp_path: Path) -> None:
    cells = tiny_cells()
    store = tmp_path / "cells.jsonl"
    first = run_sweep(dispatch, cells[:5], store=store, executor="serial", progress=False)
    # Simulate an interruption in the middle of writing the next line.
    with store.open("a") as handle:
        handle.write('{"key": "fig4/1/5/mim')
    assert {key.split("#")[0] for key in load_store(store)} == set(first)
    computed: list[str] = []

    def recording(parameters: dict) -> dict:  # type: ignore[type-arg]
        computed.append(json.dumps(parameters, sort_keys=True))
        return dispatch(parameters)

    everything = run_sweep(recording, cells, store=store, executor="serial", progress=False)
    assert len(computed) == len(cells) - 5  # finished cells were not run again
    assert comparable({k: everything[k] for k in first}) == comparable(first)
    assert {key.split("#")[0] for key in load_store(store)} == {cell.key for cell in cells}


def test_sweep_errors() -> None:
    with pytest.raises(ValueError, match="unique"):
        run_sweep(dispatch, [Cell("a"), Cell("a")], executor="serial")
    with pytest.raises(ValueError, match="executor"):
        run_sweep(dispatch, [Cell("a")], executor="threads")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="JSON"):
        Cell("a", {"x": object()})


@pytest.mark.slow
def test_ray_matches_serial() -> None:
    ray = pytest.importorskip("ray")
    cells = tiny_cells()[:6]
    serial = run_sweep(dispatch, cells, executor="serial", progress=False)
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    try:
        on_ray = run_sweep(fig4_cell, cells, executor="ray", progress=False)
    finally:
        ray.shutdown()
    assert comparable(serial) == comparable(on_ray)


def test_the_progress_bar_counts_stored_and_new_cells(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    from contextlib import contextmanager

    import apprenticeship.experiments.sweep as sweep

    shown: list[dict] = []  # type: ignore[type-arg]

    class Display:
        def __init__(self, record: dict) -> None:  # type: ignore[type-arg]
            self.record = record

        def advance(self) -> None:
            self.record["advanced"] += 1

    @contextmanager
    def recording_display(description: str, **options):  # type: ignore[no-untyped-def]
        record = {"description": description, **options, "advanced": 0}
        shown.append(record)
        yield Display(record)

    monkeypatch.setattr(sweep, "progress_display", recording_display)
    cells = tiny_cells()[:4]
    store = tmp_path / "cells.jsonl"
    run_sweep(dispatch, cells[:1], store=store, executor="serial", progress=False)
    run_sweep(dispatch, cells, store=store, executor="serial", description="fig4")
    assert shown == [
        {"description": "cells", "total": 1, "completed": 0, "enabled": False, "advanced": 1},
        {"description": "fig4", "total": 4, "completed": 1, "enabled": True, "advanced": 3},
    ]
