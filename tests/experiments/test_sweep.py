"""The sweep runner: executors agree, finished cells are stored, interrupted sweeps resume."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from apprenticeship.experiments.reproductions.gridworld import fig3_cell, fig4_cell
from apprenticeship.experiments.sweep import Cell, load_store, run_sweep


def tiny_cells() -> list[Cell]:
    common = {"size": 8, "macrocell": 4, "iterations": 4, "eps": 0.001, "length": 917}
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


def test_a_store_never_serves_a_cell_computed_with_other_parameters(tmp_path: Path) -> None:
    # The same key under another seed (what reproduce --seed 7 on a seed-0 directory did).
    store = tmp_path / "cells.jsonl"
    first = run_sweep(dispatch, tiny_cells()[:1], store=store, executor="serial", progress=False)
    other = [Cell(cell.key, {**cell.parameters, "seed": 7}) for cell in tiny_cells()[:1]]
    again = run_sweep(dispatch, other, store=store, executor="serial", progress=False)
    key = other[0].key
    assert (
        comparable(again)[key]
        == comparable(run_sweep(dispatch, other, executor="serial", progress=False))[key]
    )
    assert comparable(again)[key] != comparable(first)[key]


def test_a_damaged_store_line_is_refused_and_a_torn_last_line_re_run(tmp_path: Path) -> None:
    store = tmp_path / "cells.jsonl"
    cells = tiny_cells()[:3]
    run_sweep(dispatch, cells, store=store, executor="serial", progress=False)
    lines = store.read_text().splitlines()
    store.write_text("\n".join(lines) + "\n" + lines[0][:20])  # torn last line: tolerated
    assert len(load_store(store)) == 3
    damaged = lines[1].replace('"result": {', '"result": {"evil": 1, ', 1)
    store.write_text("\n".join([lines[0], damaged, lines[2]]) + "\n")
    with pytest.raises(ValueError, match="line 2 is not an intact cell entry"):
        run_sweep(dispatch, cells, store=store, executor="serial", progress=False)
    store.write_text('{"a": ' + "[" * 100_000 + "]" * 100_000 + "}\n")
    with pytest.raises(ValueError, match="line 1"):
        load_store(store)
