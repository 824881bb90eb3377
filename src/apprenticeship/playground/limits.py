"""The playground's caps and the validation of every value a request carries.

Every helper raises :class:`BadRequestError` (an HTTP 4xx with a message for the person at the page)
instead of letting a malformed value reach the library, so that no request can produce a 500.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

#: Largest grid side (the page draws up to 64 x 64 cells).
MAX_GRID_SIZE = 64
#: Smallest grid side.
MIN_GRID_SIZE = 2
#: Most features (macrocells) a grid may have.
MAX_FEATURES = 256
#: Most expert trajectories in one request, most steps per trajectory, and their product.
MAX_EXPERT_TRAJECTORIES = 500
MAX_HORIZON = 2000
MAX_EXPERT_TRANSITIONS = 200_000
#: Most trajectories and transitions a session may hold in total.
MAX_TRAJECTORIES = 1000
MAX_TRANSITIONS = 400_000
#: Most steps of one hand-made trajectory.
MAX_MANUAL_STEPS = 5000
#: Most outer iterations of one run (MaxEnt: L-BFGS iterations).
MAX_ITERATIONS = 300
MAX_MAXENT_ITERATIONS = 60
#: Most points of the worked example (responses).
MAX_WORKED_RESPONSES = 20
#: Largest JSON body and largest uploaded file, in bytes.
MAX_JSON_BYTES = 256 * 1024
MAX_UPLOAD_BYTES = 32 * 2**20
#: Most live sessions (browser tabs); the least recently used idle one is dropped beyond this.
MAX_SESSIONS = 32
#: Sessions created per second (a token bucket shared by all tabs), and its burst.
SESSION_CREATION_PER_SECOND = 5.0
SESSION_CREATION_BURST = 40
#: A session untouched this long may be dropped even with a run in progress.
STALE_SESSION_SECONDS = 1800.0
#: Request rate per session: a token bucket of this many requests, refilled at this rate.
RATE_BURST = 400
RATE_PER_SECOND = 120.0
#: Steps of an animated rollout.
MAX_ANIMATION_STEPS = 2000
#: Deepest nesting of a JSON body (the page sends at most lists of points, depth 3).
MAX_JSON_DEPTH = 16
#: Most bytes the arrays of an imported demonstrations file may decompress to: what a session
#: may hold (observations, actions and rewards of MAX_TRANSITIONS steps, offsets and flags of
#: MAX_TRAJECTORIES trajectories, one more observation each), with 64 KiB to spare.
MAX_DEMONSTRATION_BYTES = 8 * 3 * MAX_TRANSITIONS + 8 * 3 * MAX_TRAJECTORIES + 2**16
#: Most bytes the arrays of an imported result may decompress to: one tabular policy of the
#: largest grid (4 actions) per iteration, plus the vectors of each iteration, with 1 MiB to spare.
MAX_RESULT_ARRAY_BYTES = (MAX_ITERATIONS + 1) * 8 * (
    4 * MAX_GRID_SIZE**2 + 8 * MAX_FEATURES
) + 2**20
#: The host names the playground answers to (with its port): a page on another site that gets
#: its name resolved to this machine (DNS rebinding) sends its own name and is refused.
LOOPBACK_HOSTS = ("127.0.0.1", "localhost", "[::1]")


class BadRequestError(Exception):
    """A request the playground refuses; ``status`` is the HTTP status (4xx)."""

    def __init__(self, message: str, status: int = 400) -> None:
        super().__init__(message)
        self.message = message
        self.status = status


def check_json_depth(value: Any, limit: int = MAX_JSON_DEPTH) -> None:
    """Refuse (400) a JSON value nested deeper than ``limit`` (checked without recursion)."""
    stack: list[tuple[Any, int]] = [(value, 0)]
    while stack:
        item, depth = stack.pop()
        if depth > limit:
            raise BadRequestError(f"the JSON body nests deeper than {limit} levels")
        if isinstance(item, dict):
            stack.extend((child, depth + 1) for child in item.values())
        elif isinstance(item, list):
            stack.extend((child, depth + 1) for child in item)


def host_allowed(host: str, names: Sequence[str], port: int | None) -> bool:
    """Whether a request's ``Host`` header names one of ``names`` and, if known, ``port``.

    ``[::1]`` is written in brackets; a header without a port means 80.
    """
    if host.startswith("["):
        end = host.find("]")
        if end < 0:
            return False
        name, rest = host[: end + 1], host[end + 1 :]
    else:
        name, colon, given = host.partition(":")
        rest = colon + given
    if name.lower() not in names:
        return False
    if not rest:
        return port is None or port == 80
    if not rest.startswith(":") or not rest[1:].isdigit() or len(rest) > 6:
        return False
    return port is None or int(rest[1:]) == port


def require_mapping(body: Any) -> Mapping[str, Any]:
    """The JSON body as an object, or a 400."""
    if not isinstance(body, Mapping):
        raise BadRequestError("the request body must be a JSON object")
    return body


def get_int(body: Mapping[str, Any], name: str, default: int | None, low: int, high: int) -> int:
    """``body[name]`` as an integer in ``[low, high]`` (``default`` when absent)."""
    value = body.get(name, default)
    if value is None:
        raise BadRequestError(f"{name} is required")
    if isinstance(value, bool) or not isinstance(value, int):
        if isinstance(value, float) and value.is_integer():
            value = int(value)
        else:
            raise BadRequestError(f"{name} must be an integer, got {value!r}")
    if not low <= value <= high:
        raise BadRequestError(f"{name} must lie in [{low}, {high}], got {value}")
    return int(value)


def get_float(
    body: Mapping[str, Any],
    name: str,
    default: float | None,
    low: float,
    high: float,
    *,
    open_high: bool = False,
) -> float:
    """``body[name]`` as a finite number in ``[low, high]`` (``[low, high)`` if ``open_high``)."""
    value = body.get(name, default)
    if value is None:
        raise BadRequestError(f"{name} is required")
    number = as_number(value, name)
    if number < low or number > high or (open_high and number >= high):
        bracket = ")" if open_high else "]"
        raise BadRequestError(f"{name} must lie in [{low}, {high}{bracket}, got {number}")
    return number


def as_number(value: Any, name: str) -> float:
    """A finite JSON number (not a boolean), or a 400."""
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise BadRequestError(f"{name} must be a number, got {value!r}")
    number = float(value)
    if not math.isfinite(number):
        raise BadRequestError(f"{name} must be finite")
    return number


def get_choice(body: Mapping[str, Any], name: str, default: str, choices: Sequence[str]) -> str:
    """``body[name]`` as one of ``choices``."""
    value = body.get(name, default)
    if not isinstance(value, str) or value not in choices:
        raise BadRequestError(f"{name} must be one of {', '.join(choices)}; got {value!r}")
    return value


def get_vector(
    body: Mapping[str, Any], name: str, length: int, low: float = -1e6, high: float = 1e6
) -> list[float]:
    """``body[name]`` as a list of ``length`` finite numbers in ``[low, high]``."""
    value = body.get(name)
    if not isinstance(value, list) or len(value) != length:
        raise BadRequestError(f"{name} must be a list of {length} numbers")
    numbers = [as_number(item, f"{name}[{index}]") for index, item in enumerate(value)]
    if any(not low <= item <= high for item in numbers):
        raise BadRequestError(f"every entry of {name} must lie in [{low}, {high}]")
    return numbers


def get_points(
    body: Mapping[str, Any], name: str, low_count: int, high_count: int, dimension: int
) -> list[list[float]]:
    """``body[name]`` as a list of ``low_count .. high_count`` points of ``dimension`` numbers."""
    value = body.get(name)
    if not isinstance(value, list) or not low_count <= len(value) <= high_count:
        raise BadRequestError(f"{name} must be a list of {low_count} to {high_count} points")
    return [get_vector({"p": point}, "p", dimension, -10.0, 10.0) for point in value]
