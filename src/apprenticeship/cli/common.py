"""What every command group shares: argument types and options, and one way to print a result."""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Callable, Iterator, Mapping, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal

if TYPE_CHECKING:
    from typing import TypeAlias

    from apprenticeship.algorithms.driver import IterationCallback
    from apprenticeship.algorithms.result import IterationRecord
    from apprenticeship.experiments.progress import ProgressDisplay

    #: What ``add_subparsers`` returns (argparse has no public name for it): each command group
    #: adds its sub-parsers to it.
    Commands: TypeAlias = argparse._SubParsersAction[argparse.ArgumentParser]

#: The tabular environments of ``learn --env`` (with a known true reward); anything else is a
#: Gymnasium id.
TABULAR_ENVIRONMENTS = ("gridworld", "random", "frozenlake")


def seed(text: str) -> int:
    """The ``--seed`` type: a non-negative integer (what ``numpy.random.default_rng`` takes)."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a non-negative integer, got {text!r}") from None
    if value < 0:
        raise argparse.ArgumentTypeError(f"must be a non-negative integer, got {value}")
    return value


def add_seed_option(parser: Any, *, default: int | None, help: str) -> None:
    """``--seed``, validated by :func:`seed` (``parser``: a parser or an argument group)."""
    parser.add_argument("--seed", type=seed, default=default, help=help)


def algorithm_name(text: str) -> str:
    """An algorithm name as a command line spells it: ``max-margin`` (``max_margin`` too)."""
    return text.replace("_", "-")


def library_name(name: str) -> str:
    """The library's spelling of an algorithm name: ``max-margin`` becomes ``max_margin``."""
    return name.replace("-", "_")


def _outer_loop_name(name: str) -> Literal["projection", "max_margin"]:
    """``learn --algorithm`` (``projection`` or ``max-margin``) in the library's spelling."""
    if name == "projection":
        return "projection"
    if name == "max-margin":
        return "max_margin"
    raise ValueError(f"--algorithm {name} is not an outer loop (projection or max-margin)")


class DeprecatedAlias(argparse.Action):
    """An old spelling of an option: stores into the same destination and warns on stderr."""

    def __init__(self, option_strings: Sequence[str], dest: str, *, replacement: str,
                 **kwargs: Any) -> None:  # fmt: skip
        kwargs.setdefault("help", argparse.SUPPRESS)
        kwargs.setdefault("default", argparse.SUPPRESS)
        super().__init__(option_strings, dest, **kwargs)
        self.replacement = replacement

    def __call__(
        self,
        parser: argparse.ArgumentParser,
        namespace: argparse.Namespace,
        values: Any,
        option_string: str | None = None,
    ) -> None:
        """Store ``values`` under the new option's destination and warn on stderr."""
        print(
            f"{parser.prog}: warning: {option_string} is deprecated, use {self.replacement} "
            "(the same value)",
            file=sys.stderr,
        )
        setattr(namespace, self.dest, values)


def key_json(text: str) -> tuple[str, Any]:
    """``KEY=JSON`` as ``(key, value)`` (``--learner-setting gradient_steps=2``)."""
    key, sep, value = text.partition("=")
    try:
        parsed = json.loads(value)
    except json.JSONDecodeError:
        sep = ""
    if not sep or not key.isidentifier():
        raise argparse.ArgumentTypeError(
            f"{text!r}: write KEY=JSON, e.g. learning_rate=0.001 or net_arch=[64,64]"
        )
    return key, parsed


def writable_file(path: str, flag: str) -> Path:
    """``path`` for a file a command will write, checked before any work starts.

    Its folder must exist and it must not be a folder itself.
    """
    target = Path(path)
    if target.is_dir():
        raise ValueError(f"{flag} {path} is a directory; give a file name (e.g. {path}/out.npz)")
    if not target.parent.is_dir():
        raise ValueError(
            f"{flag} {path}: the folder {target.parent} does not exist; create it first "
            f"(mkdir -p {target.parent}) or choose another path"
        )
    return target


def readable_file(path: str, flag: str) -> Path:
    """``path`` for a file a command will read, checked before any work starts."""
    source = Path(path)
    if not source.is_file():
        what = "is a directory" if source.is_dir() else "does not exist"
        raise ValueError(f"{flag} {path} {what}; give the path of an existing file")
    return source


def add_json_option(parser: argparse.ArgumentParser, help: str = "print one JSON object") -> None:
    """``--json``: print the summary as one JSON object (and no progress display)."""
    parser.add_argument("--json", action="store_true", help=help)


def add_executor_options(parser: argparse.ArgumentParser) -> None:
    """``--executor``, ``--workers`` and ``--address``: where a sweep's cells run."""
    parser.add_argument(
        "--executor",
        choices=["process", "serial", "ray"],
        default="process",
        help="where cells run: local processes (default), here, or Ray",
    )
    parser.add_argument("--workers", type=int, help="processes (default: all cores)")
    parser.add_argument("--address", help="Ray cluster address (default: local Ray)")  # fmt: skip


def executor_options(args: argparse.Namespace) -> dict[str, Any]:
    """The keyword arguments of :func:`add_executor_options` for a sweep function."""
    return {"executor": args.executor, "workers": args.workers, "address": args.address}


def print_summary(summary: Mapping[str, Any], text: str, *, as_json: bool) -> int:
    """Print ``summary`` as one JSON object with ``--json``, else the text report; exit 0."""
    print(json.dumps(summary) if as_json else text)
    return 0


def _iteration_status(display: ProgressDisplay) -> IterationCallback | None:
    """An outer-loop callback that shows each iteration's margin, or ``None`` when not shown."""
    if not display.shown:
        return None

    from apprenticeship.experiments.progress import iteration_status

    steps = [0.0]

    def show(record: IterationRecord) -> None:
        display.status(iteration_status(record, steps))

    return show


@contextmanager
def learn_run(args: argparse.Namespace) -> Iterator[dict[str, Any]]:
    """What both learn commands share while their run lasts.

    The progress display and the keyword arguments taken from the command line (``algorithm``,
    ``scaled_eps``, ``max_iterations``, ``callback``, ``out``, ``resume``).

    The experiments' learn functions take ``scaled_eps`` on the ``(1 - gamma)``-scaled axis,
    the command line's ``--scaled-eps``.
    """
    from apprenticeship.experiments.progress import progress_display

    with progress_display(args.algorithm, enabled=not args.json, lines=True) as display:
        yield {
            "algorithm": _outer_loop_name(args.algorithm),
            "scaled_eps": args.scaled_eps,
            "max_iterations": args.max_iterations,
            "callback": _iteration_status(display),
            "out": Path(args.out) if args.out else None,
            "resume": args.resume,
        }


def report_learn_run(
    args: argparse.Namespace,
    summary: Any,
    lines: list[str],
    wrote: Callable[[list[str]], str],
    *,
    plot: Callable[[Path], list[Path]],
) -> int:
    """The one printer of both learn commands: plots into ``--out``, then JSON or the text.

    Args:
        args: the parsed ``learn`` arguments (``out``, ``no_plots``, ``json``).
        summary: the run's summary dataclass (printed as JSON from its fields).
        lines: the text report.
        wrote: the closing line for a run saved in ``--out``, given the plots' paths.
        plot: the engine's plots of a saved run (they need matplotlib).
    """
    plots = _make_plots(Path(args.out), plot) if args.out and not args.no_plots else []
    text = [*lines, wrote(plots)] if args.out else lines
    return print_summary(summary.__dict__, "\n".join(text), as_json=args.json)


def _make_plots(directory: Path, plot: Callable[[Path], list[Path]]) -> list[str]:
    """Plot a saved run; without matplotlib say why on stderr and plot nothing."""
    try:
        paths = plot(directory)
    except ImportError as error:
        print(f"no plots: {error}", file=sys.stderr)
        return []
    return [str(path) for path in paths]
