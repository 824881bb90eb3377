"""Shared input checks: every public entry point validates through these helpers.

Each check raises :class:`ValueError` whose message names the offending argument, what is wrong
with it and how to fix it. All checks are O(size of the input); none builds dense S x S arrays.
"""

from __future__ import annotations

import numbers
from typing import Any

import numpy as np
import numpy.typing as npt

# Defined in type_aliases; importable from here as before.
from apprenticeship.type_aliases import SeedLike as SeedLike

#: Absolute tolerance on ``sum(row) - 1`` for probability vectors (transition rows, policy rows,
#: initial distributions, mixture weights). Inputs within it are rescaled to sum to 1 exactly.
PROBABILITY_ATOL = 1e-6

#: Largest magnitude accepted where squares and dot products are formed (feature expectations in
#: the outer-loop steps and the hull projection): ``(1e150)^2 = 1e300`` leaves room for sums over
#: millions of features before float64 (max ~1.8e308) overflows.
SQUARE_SAFE_MAGNITUDE = 1e150

#: Slack allowed on feature bounds (``0 <= phi <= 1`` and ``||phi(s)||_2 <= 1``) for round-off.
FEATURE_ATOL = 1e-9

#: The most entries an array sized by a count the caller gives (horizon x states x actions,
#: features) may have: 2**28, 2 GiB of float64. Larger requests are refused before allocating.
MAX_ARRAY_ENTRIES = 2**28


def check_entries(count: int, what: str, fix: str) -> None:
    """Refuse an allocation of more than :data:`MAX_ARRAY_ENTRIES` entries, before making it.

    ``count`` is a Python int: no overflow.
    """
    if count > MAX_ARRAY_ENTRIES:
        raise ValueError(
            f"{what} would hold {count:,} entries, more than the {MAX_ARRAY_ENTRIES:,} "
            f"(2 GiB of float64) allowed; {fix}"
        )


def as_generator(seed: object) -> np.random.Generator:
    """Return ``seed`` if it is a Generator, else a new ``numpy.random.default_rng(seed)``.

    ``None`` gives fresh OS entropy (not reproducible); pass an int or a Generator for
    reproducible results. The global NumPy RNG is never used.
    """
    if isinstance(seed, np.random.Generator):
        return seed
    if seed is None:
        return np.random.default_rng()
    if isinstance(seed, (int, np.integer)) and not isinstance(seed, bool):
        return np.random.default_rng(int(seed))
    raise TypeError(
        f"expected a numpy.random.Generator, an int seed or None, got {type(seed).__name__}; "
        "pass e.g. numpy.random.default_rng(0)"
    )


def check_gamma(gamma: object) -> float:
    """Validate a discount factor in [0, 1)."""
    if isinstance(gamma, bool) or not isinstance(gamma, numbers.Real):
        raise ValueError(f"gamma must be a real number in [0, 1), got {gamma!r}")
    try:
        value = float(gamma)
    except OverflowError:  # an int beyond float64 (10**400)
        value = float("inf")
    if not np.isfinite(value) or not 0.0 <= value < 1.0:
        raise ValueError(
            f"gamma must lie in [0, 1), got {value}; the discounted sums this library computes "
            "diverge at gamma >= 1 (use e.g. gamma=0.99 for a long effective horizon)"
        )
    return value


def check_positive_int(value: object, name: str, *, minimum: int = 1) -> int:
    """Validate an integer count such as a horizon or a number of episodes."""
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise ValueError(f"{name} must be an integer >= {minimum}, got {value!r}")
    if int(value) < minimum:
        raise ValueError(f"{name} must be an integer >= {minimum}, got {value}")
    return int(value)


def check_real(
    value: object,
    name: str,
    *,
    minimum: float | None = None,
    maximum: float | None = None,
    strict: bool = False,
    wording: str | None = None,
) -> float:
    """Validate a finite real scalar in ``[minimum, maximum]``.

    ``minimum`` is excluded when ``strict``; the error says ``{name} must be {wording}``.
    """
    if wording is None:
        if minimum == 0 and strict:
            wording = "a positive number"
        elif minimum is not None and maximum is not None:
            wording = f"a number in [{minimum:g}, {maximum:g}]"
        elif minimum is not None:
            wording = f"a finite number {'>' if strict else '>='} {minimum:g}"
        else:
            wording = "a finite number"
    valid = isinstance(value, numbers.Real) and not isinstance(value, bool)
    try:
        number = float(value) if valid else float("nan")  # type: ignore[arg-type]
    except OverflowError:  # an int beyond float64 (10**400)
        number = float("inf")
    valid = valid and np.isfinite(number)
    if valid and minimum is not None:
        valid = number > minimum if strict else number >= minimum
    if valid and maximum is not None:
        valid = number <= maximum
    if not valid:
        raise ValueError(f"{name} must be {wording}, got {value!r}")
    return number


def check_finite(array: npt.NDArray[np.floating], name: str) -> None:
    """Raise if ``array`` holds NaN or infinite entries, naming the first bad index."""
    bad = ~np.isfinite(array)
    if bad.any():
        first = np.unravel_index(int(np.argmax(bad)), array.shape) if array.ndim else ()
        index = tuple(int(i) for i in first)
        raise ValueError(
            f"{name} contains NaN or infinite values (first at index {index}); replace or drop them"
        )


def check_real_dtype(array: Any, name: str) -> None:
    """Raise unless ``array`` holds real numbers (bool, integer or float).

    ``array`` is a numpy array or a scipy sparse matrix.

    NumPy would otherwise parse strings (``"0.5"``) and silently drop imaginary parts.
    """
    dtype = np.dtype(array.dtype)
    if dtype.kind not in "biuf":
        raise ValueError(
            f"{name} must hold real numbers (bool, integer or float), got dtype {dtype} "
            f"({_KIND_NAMES.get(dtype.kind, 'non-numeric')}); convert the values to float first"
        )


_KIND_NAMES = {
    "c": "complex numbers",
    "U": "strings",
    "S": "bytes",
    "O": "Python objects",
    "M": "dates",
    "m": "time deltas",
    "V": "raw records",
}


def as_real_array(values: object, name: str, *, copy: bool = False) -> np.ndarray:
    """Convert to a float64 array, refusing strings, complex numbers and other non-reals.

    An object array (e.g. a ragged or mixed list) is accepted only when every entry is a real
    number. ``copy=True`` always returns a new array (never a view of the caller's data).
    """
    try:
        raw = np.asarray(values)
    except (TypeError, ValueError) as error:
        raise ValueError(f"{name} must be an array of numbers: {error}") from error
    if raw.dtype.kind == "O":
        missing = object()
        bad = next((item for item in raw.ravel() if not isinstance(item, numbers.Real)), missing)
        if bad is not missing:
            raise ValueError(
                f"{name} must hold real numbers only, got {type(bad).__name__} {bad!r}; convert "
                "the values to float first"
            )
    else:
        check_real_dtype(raw, name)
    try:
        return np.array(raw, dtype=np.float64) if copy else raw.astype(np.float64, copy=False)
    except (TypeError, ValueError, OverflowError) as error:  # OverflowError: ints of 10**400
        raise ValueError(f"{name} must be an array of numbers: {error}") from error


def frozen(values: npt.ArrayLike, dtype: npt.DTypeLike | None = None) -> np.ndarray:
    """A read-only copy of ``values``.

    What an object keeps or hands out this way neither changes when the caller edits the array
    it came from nor can be edited in place.

    The caller's array is left as it was (still writable). Use it for every array a public
    object stores: copy on the way in, read-only on the way out.
    """
    try:
        array = np.array(values, dtype=dtype, copy=True)
    except OverflowError as error:  # ints beyond float64 (10**400)
        raise ValueError(f"cannot store {type(values).__name__} as {dtype}: {error}") from None
    array.setflags(write=False)
    return array


def frozen_or_shared(array: np.ndarray) -> np.ndarray:
    """``array`` itself when nothing can write to its memory, else :func:`frozen`.

    Nothing can write to it when it and every array it is a view of are read-only, e.g. a slice
    of another frozen object's array.

    This keeps views into frozen datasets cheap while caller-owned arrays are still copied.
    """
    base: object = array
    while isinstance(base, np.ndarray):
        if base.flags.writeable:
            return frozen(array)
        base = base.base
    if base is None or isinstance(base, bytes):
        return array
    return frozen(array)  # a buffer someone else may write to (mmap, bytearray, ...)


def as_index_array(values: object, name: str, size: int) -> np.ndarray:
    """Validate indices into ``range(size)`` (states or actions) as an int64 array.

    Integers, or floats holding whole numbers (e.g. tabular observations stored as float), are
    accepted; fractions, negatives (which numpy would silently wrap around) and indices
    ``>= size`` are refused.
    """
    raw = np.asarray(values)
    if raw.dtype.kind not in "iuf" or (raw.dtype.kind == "f" and not np.isfinite(raw).all()):
        raise ValueError(f"{name} must be integer indices in [0, {size}), got dtype {raw.dtype}")
    index = raw.astype(np.int64)
    if raw.dtype.kind == "f" and not np.array_equal(index, raw):
        raise ValueError(f"{name} must be whole-number indices in [0, {size}), got fractions")
    if index.size and (int(index.min()) < 0 or int(index.max()) >= size):
        raise ValueError(
            f"{name} must lie in [0, {size}), got values in [{index.min()}, {index.max()}]"
        )
    return index


def check_squarable(array: np.ndarray, name: str) -> None:
    """Raise if ``array`` is too large in magnitude to square and sum in float64."""
    largest = float(np.abs(array).max()) if array.size else 0.0
    if largest > SQUARE_SAFE_MAGNITUDE:
        raise ValueError(
            f"{name} has an entry of magnitude {largest:.3g}, above {SQUARE_SAFE_MAGNITUDE:g}: "
            "its squares overflow float64; rescale the inputs (feature expectations are at most "
            "1 / (1 - gamma) for features in [0, 1])"
        )


def stable_norm(values: npt.ArrayLike) -> float:
    """``||x||_2`` computed after scaling by the largest magnitude.

    So vectors of entries near ``1e-160`` (whose squares underflow) or ``1e160`` (whose squares
    overflow) keep their norm. ``numpy.linalg.norm`` squares first.
    """
    vector = np.asarray(values, dtype=np.float64)
    largest = float(np.abs(vector).max()) if vector.size else 0.0
    if largest == 0.0 or not np.isfinite(largest):
        return largest
    return largest * float(np.linalg.norm(vector / largest))


def as_float_vector(
    values: npt.ArrayLike, name: str, length: int | None = None, *, copy: bool = False
) -> np.ndarray:
    """Convert to a finite 1-D float64 array, optionally of a given length.

    With ``copy=True`` it is a new array, never a view of the caller's.
    """
    array = as_real_array(values, name, copy=copy)
    if array.ndim != 1:
        raise ValueError(f"{name} must be 1-D, got shape {array.shape}; flatten it or pass one row")
    if length is not None and array.shape[0] != length:
        raise ValueError(f"{name} must have length {length}, got {array.shape[0]}")
    check_finite(array, name)
    return array


def check_probability_rows(
    row_sums: np.ndarray, name: str, *, row_label: str = "row", fix: str = ""
) -> None:
    """Raise unless every entry of ``row_sums`` is within :data:`PROBABILITY_ATOL` of 1."""
    error = np.abs(row_sums - 1.0)
    if row_sums.size and error.max() > PROBABILITY_ATOL:
        worst = int(np.argmax(error))
        count = int((error > PROBABILITY_ATOL).sum())
        raise ValueError(
            f"{name}: {count} {row_label}(s) do not sum to 1 (tolerance {PROBABILITY_ATOL:g}); "
            f"the worst is {row_label} {worst} with sum {row_sums[worst]:.12g}. "
            + (fix or "Normalise each row by its sum.")
        )


def as_distribution(values: npt.ArrayLike, name: str, length: int) -> np.ndarray:
    """Validate a probability vector of the given length and rescale it to sum to exactly 1."""
    array = as_float_vector(values, name, length)
    if (array < 0).any():
        raise ValueError(
            f"{name} has negative entries (first at index {int(np.argmax(array < 0))}); "
            "a probability distribution must be non-negative"
        )
    total = float(array.sum())
    if abs(total - 1.0) > PROBABILITY_ATOL:
        raise ValueError(
            f"{name} must sum to 1 (tolerance {PROBABILITY_ATOL:g}), got {total:.12g}; "
            f"divide it by its sum"
        )
    return array / total


def callback_stops(answer: object) -> bool:
    """Whether a learner's callback asked it to stop.

    The one convention of every callback in the package: returning ``True`` (or numpy's
    ``True``) stops the learner after the step it was shown, and anything else (``None``,
    ``False``, a count that ``list.append`` or ``file.write`` happens to return) lets it go on.

    Example:
        >>> callback_stops(True), callback_stops(None), callback_stops(1)
        (True, False, False)
    """
    return answer is True or (isinstance(answer, np.bool_) and bool(answer))
