"""The command line under hypothesis-generated argv: exit 0 or one error line and exit 2.

In-process (``apprenticeship.cli.main``): a valid command exits 0, anything else exits 2 with one
error line; never a traceback, never a hang. Each example starts from a small valid command and
replaces one to three of its options by hostile values (huge, negative, NaN, infinite, tiny,
malformed, deeply nested).
"""

from __future__ import annotations

import contextlib
import io
import time

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from apprenticeship.cli import main

#: Values for integer options: out of range, unparsable, huge beyond int64, or small and valid.
HOSTILE_INTS = st.sampled_from(
    ["0", "-1", "-7", str(10**12), str(2**63), str(10**400), "1e3", "nan", "", "x", "3.5", "2"]
)
#: Values for real options.
HOSTILE_REALS = st.sampled_from(
    [
        "nan",
        "inf",
        "-inf",
        "1e308",
        "-1e308",
        "1e-308",
        "5e-324",
        "-0.5",
        "0",
        "1",
        "1.5",
        "0.9999999",
        "0.999999999999",
        "x",
        "",
        str(10**400),
        "0.5",
        "0.05",
    ]
)
HOSTILE_TEXT = st.one_of(
    st.sampled_from(["", "x", "[" * 3000 + "]" * 3000, "{}", "-", "--", "\x00", "é" * 50]),
    st.text(max_size=20),
)

#: ``learn`` on a tabular task: options and the values thrown at them.
LEARN_OPTIONS: dict[str, st.SearchStrategy[str]] = {
    "--env": st.sampled_from(["gridworld", "random", "frozenlake", "nope", "", "Gridworld"]),
    "--size": HOSTILE_INTS,
    "--macrocell": HOSTILE_INTS,
    "--states": HOSTILE_INTS,
    "--actions": HOSTILE_INTS,
    "--random-features": HOSTILE_INTS,
    "--gamma": HOSTILE_REALS,
    "--algorithm": st.sampled_from(["projection", "max-margin", "max_margin", "gail", "mwal"]),
    "--demonstrations": HOSTILE_INTS,
    "--scaled-eps": HOSTILE_REALS,
    "--max-iterations": HOSTILE_INTS,
    "--horizon": HOSTILE_INTS,
    "--seed": HOSTILE_INTS,
}
LEARN_BASE = [
    "learn",
    "--size",
    "8",
    "--macrocell",
    "4",
    "--states",
    "12",
    "--actions",
    "2",
    "--random-features",
    "4",
    "-m",
    "2",
    "--max-iterations",
    "2",
    "--horizon",
    "20",
    "--json",
]

BOUNDS_OPTIONS: dict[str, st.SearchStrategy[str]] = {
    "--features": HOSTILE_INTS,
    "--gamma": HOSTILE_REALS,
    "--eps": HOSTILE_REALS,
    "--delta": HOSTILE_REALS,
}
BOUNDS_BASE = ["bounds", "--features", "4", "--gamma", "0.9", "--eps", "0.1", "--json"]

GRIDWORLD_OPTIONS: dict[str, st.SearchStrategy[str]] = {
    "--size": HOSTILE_INTS,
    "--macrocell": HOSTILE_INTS,
    "--slip": HOSTILE_REALS,
    "--gamma": HOSTILE_REALS,
    "--demonstrations": HOSTILE_INTS,
    "--monte-carlo": HOSTILE_INTS,
    "--eps": HOSTILE_REALS,
    "--horizon": HOSTILE_INTS,
    "--seed": HOSTILE_INTS,
}
GRIDWORLD_BASE = [
    "gridworld",
    "--size",
    "8",
    "--macrocell",
    "4",
    "--demonstrations",
    "2",
    "--monte-carlo",
    "2",
    "--horizon",
    "20",
    "--json",
]

DEMO_OPTIONS: dict[str, st.SearchStrategy[str]] = {"--eps": HOSTILE_REALS}
DEMO_BASE = ["demo", "--json"]

COMMANDS = {
    "learn": (LEARN_BASE, LEARN_OPTIONS),
    "bounds": (BOUNDS_BASE, BOUNDS_OPTIONS),
    "gridworld": (GRIDWORLD_BASE, GRIDWORLD_OPTIONS),
    "demo": (DEMO_BASE, DEMO_OPTIONS),
}

#: Wall-clock bound on one command (every valid one here is a small task).
SECONDS_PER_COMMAND = 60.0


@st.composite
def hostile_argv(draw: st.DrawFn, commands: tuple[str, ...] = tuple(COMMANDS)) -> list[str]:
    base, options = COMMANDS[draw(st.sampled_from(commands))]
    names = draw(st.lists(st.sampled_from(sorted(options)), min_size=1, max_size=3, unique=True))
    argv = list(base)
    for name in names:
        value = draw(
            st.one_of(options[name], HOSTILE_TEXT) if draw(st.booleans()) else options[name]
        )
        argv.append(f"{name}={value}")  # "=" so that values starting with "-" stay values
    return argv


def run_cli(argv: list[str]) -> tuple[int, str, float]:
    """``main(argv)``: its exit status, stderr and seconds (stdout is discarded)."""
    err = io.StringIO()
    start = time.perf_counter()
    with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(err):
        try:
            status = main(argv)
        except SystemExit as exit_info:
            status = exit_info.code if isinstance(exit_info.code, int) else 1
    return status, err.getvalue(), time.perf_counter() - start


def check_outcome(argv: list[str]) -> None:
    status, err, seconds = run_cli(argv)
    assert "Traceback" not in err, (argv, err)
    assert seconds < SECONDS_PER_COMMAND, (argv, seconds)
    if status == 0:
        return
    assert status == 2, (argv, status, err)
    lines = [line for line in err.strip().splitlines() if not line.startswith("usage:")]
    last = lines[-1] if lines else ""
    assert last.startswith("apprenticeship") and ": error: " in last, (argv, err)


def test_the_fuzzers_base_commands_are_valid_and_quick() -> None:
    for base, _ in COMMANDS.values():
        status, err, seconds = run_cli(base)
        assert status == 0, (base, err)
        assert seconds < 20


@settings(
    max_examples=200,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow],
    derandomize=True,
)
@given(argv=hostile_argv())
def test_hostile_argv_ends_in_exit_0_or_one_error_line(argv: list[str]) -> None:
    check_outcome(argv)


@pytest.mark.slow
@settings(max_examples=3000, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(argv=hostile_argv())
def test_thousands_of_hostile_argv_end_in_exit_0_or_one_error_line(argv: list[str]) -> None:
    check_outcome(argv)
