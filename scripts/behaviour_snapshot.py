"""Record, or compare, the outputs that a behaviour-preserving change must leave unchanged.

Record a snapshot of the checkout on ``PYTHONPATH`` (or the installed package)::

    python scripts/behaviour_snapshot.py record SNAPSHOT_DIR

Compare two snapshots (exit 1 and list the differences if any)::

    python scripts/behaviour_snapshot.py diff BEFORE_DIR AFTER_DIR

A snapshot holds ``apprenticeship demo --json``, ``learn --json`` (the summary ``make run`` prints,
as JSON), the tables and CSVs of ``reproduce gridworld --quick`` and the CSV of
``compare --quick``, all with their default seeds. Wall-clock fields (names with ``seconds``,
``_s``, ``time`` or ``wall``) are dropped before comparing: they are the only thing allowed to
change. ``diff --rtol 1e-12`` allows last-bit differences in numbers (``compare``'s process pool
can change the last bits of a few objectworld values from one run to the next, with the same code)
and prints the largest relative difference of each file that differs.
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import re
import shutil
import subprocess
import sys
from pathlib import Path
from typing import Any

TIMING = re.compile(r"(seconds|_s$|^time|time_|wall|timings)")

COMMANDS: dict[str, list[str]] = {
    "demo": ["demo", "--json"],
    "learn": ["learn", "--json"],
    "reproduce": ["reproduce", "gridworld", "--quick", "--json", "--out", "{dir}/reproduce"],
    "compare": ["compare", "--quick", "--out", "{dir}/compare"],
}


def _run(name: str, out: Path) -> None:
    arguments = [part.replace("{dir}", str(out)) for part in COMMANDS[name]]
    code = "import sys; from apprenticeship.cli import main; sys.exit(main(sys.argv[1:]))"
    completed = subprocess.run(
        [sys.executable, "-c", code, *arguments], capture_output=True, text=True, check=False
    )
    (out / f"{name}.stdout").write_text(completed.stdout)
    if completed.returncode != 0:
        raise SystemExit(f"{name} failed ({completed.returncode}):\n{completed.stderr}")


def record(out: Path) -> None:
    """Run every snapshot command and store its outputs under ``out`` (replaced)."""
    if out.exists():
        shutil.rmtree(out)
    out.mkdir(parents=True)
    for name in COMMANDS:
        print(f"recording {name}", flush=True)
        _run(name, out)


def _strip(value: Any) -> Any:
    if isinstance(value, dict):
        return {k: _strip(v) for k, v in value.items() if not TIMING.search(str(k))}
    if isinstance(value, list):
        return [_strip(v) for v in value]
    if isinstance(value, float) and math.isnan(value):
        return "nan"
    return value


def _csv_rows(path: Path) -> list[dict[str, str]]:
    with path.open(newline="") as handle:
        return [_strip(dict(row)) for row in csv.DictReader(handle)]


def _comparable(path: Path) -> Any:
    if path.suffix == ".csv":
        return _csv_rows(path)
    if path.suffix in (".json", ".stdout") and path.name != "compare.stdout":
        text = path.read_text().strip()
        try:
            return _strip(json.loads(text))
        except json.JSONDecodeError:
            return text
    if path.suffix == ".jsonl":
        # a line's ``check`` is a checksum over the whole entry, timings included, so it
        # changes on every run: drop it, and line the rows up by their cell key
        rows = [_strip(json.loads(line)) for line in path.read_text().splitlines() if line]
        for row in rows:
            if isinstance(row, dict):
                row.pop("check", None)
        return sorted(rows, key=lambda row: json.dumps(row.get("key", row), sort_keys=True))
    return None


def _as_number(value: Any) -> float | None:
    if isinstance(value, bool):
        return None
    if isinstance(value, (int, float)):
        return float(value)
    if isinstance(value, str):
        try:
            return float(value)
        except ValueError:
            return None
    return None


def _largest_difference(old: Any, new: Any) -> float:
    """The largest relative difference between matching numbers.

    inf where the structure or a non-number differs.
    """
    if isinstance(old, dict) and isinstance(new, dict):
        if old.keys() != new.keys():
            return math.inf
        return max((_largest_difference(old[k], new[k]) for k in old), default=0.0)
    if isinstance(old, list) and isinstance(new, list):
        if len(old) != len(new):
            return math.inf
        return max((_largest_difference(a, b) for a, b in zip(old, new, strict=True)), default=0.0)
    first, second = _as_number(old), _as_number(new)
    if first is None or second is None:
        return 0.0 if old == new else math.inf
    if first == second:
        return 0.0
    return abs(first - second) / max(abs(first), abs(second))


def diff(before: Path, after: Path, rtol: float = 0.0) -> int:
    """Compare two snapshots file by file within ``rtol``; 1 if any file differs, else 0."""
    names = sorted(
        str(path.relative_to(before))
        for path in before.rglob("*")
        if path.is_file() and path.suffix in (".csv", ".json", ".jsonl", ".stdout")
    )
    problems = []
    for name in names:
        old = _comparable(before / name)
        if old is None:
            continue
        if not (after / name).exists():
            problems.append(f"{name}: missing after")
        else:
            largest = _largest_difference(old, _comparable(after / name))
            if largest > rtol:
                problems.append(f"{name}: differs (largest relative difference {largest:.3g})")
    for line in problems:
        print(line)
    print(f"{len(names)} files compared, {len(problems)} differ")
    return 1 if problems else 0


def main() -> int:
    """Parse the command line and record or compare snapshots; the exit status."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    commands = parser.add_subparsers(dest="command", required=True)
    commands.add_parser("record").add_argument("out", type=Path)
    compare = commands.add_parser("diff")
    compare.add_argument("before", type=Path)
    compare.add_argument("after", type=Path)
    compare.add_argument(
        "--rtol", type=float, default=0.0, help="relative tolerance for numbers (default 0: exact)"
    )
    args = parser.parse_args()
    if args.command == "record":
        record(args.out)
        return 0
    return diff(args.before, args.after, args.rtol)


if __name__ == "__main__":
    sys.exit(main())
