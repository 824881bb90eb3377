"""ARCHITECTURE.md's worked examples (a new outer loop, a new inner loop) run as written."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

ARCHITECTURE = Path(__file__).resolve().parents[1] / "ARCHITECTURE.md"
BLOCKS = re.findall(r"```python\n(.*?)```", ARCHITECTURE.read_text(), flags=re.DOTALL)


def test_architecture_has_both_worked_examples() -> None:
    assert len(BLOCKS) == 2
    assert "run_outer_loop" in BLOCKS[0] and "best_response" in BLOCKS[1]


@pytest.mark.parametrize("index", range(len(BLOCKS)), ids=["outer_loop", "inner_loop"])
def test_worked_example_runs(index: int) -> None:
    exec(compile(BLOCKS[index], f"{ARCHITECTURE}:block{index}", "exec"), {"__name__": "example"})
