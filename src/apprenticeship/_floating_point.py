"""Subnormal numbers flushed to zero while the sparse factorisations run.

The LU factors of ``I - gamma P_pi`` for a near-deterministic policy hold products of many
transition probabilities along the policy's paths, and on large models those products fall
below the smallest normal double (about 2.2e-308). Arithmetic on such subnormal numbers runs
in microcode, tens of times slower than on normal ones, and makes PARDISO's numeric
factorisation of a large gridworld's system under a planned policy several times slower than
with the processor's flush-to-zero and denormals-are-zero modes on (timings:
``docs/performance.md``). A flushed entry is below 2.2e-308 in absolute
value, while the factors' other entries and every solution the library needs are of order
``1e-16`` relative to 1 or larger, so the solutions do not change beyond their round-off (the
tests compare them).

:func:`subnormals_flushed` turns both modes on for the calling thread and restores its previous
floating-point environment afterwards; other threads are untouched, and Intel's OpenMP runtime
(which MKL's PARDISO runs on) copies the calling thread's modes to its workers at every
parallel region (its ``KMP_INHERIT_FP_CONTROL``, on by default). It acts on x86-64 Linux with
glibc, where the two modes are bits 6 and 15 of the SSE control register that glibc's
``fenv_t`` holds at byte 28, and checks once that flushing then happens; elsewhere it does
nothing (the results are the same, only slower). Written here rather than taken from a package:
the one on PyPI that sets these modes (``daz``) is a C extension last released in 2018.
:data:`FLUSH_SUBNORMALS` set to ``False`` turns it off (benchmarks compare the two).
"""

from __future__ import annotations

import contextlib
import ctypes
import functools
import platform
import sys
from collections.abc import Iterator
from typing import Any

import numpy as np

#: Whether :func:`subnormals_flushed` sets the flush-to-zero modes (``False``: it does nothing).
FLUSH_SUBNORMALS = True

_FENV_SIZE = 32  # sizeof(fenv_t) in glibc on x86-64
_MXCSR_OFFSET = 28  # fenv_t.__mxcsr
_FLUSH_TO_ZERO = 1 << 15
_DENORMALS_ARE_ZERO = 1 << 6


@contextlib.contextmanager
def subnormals_flushed(*, when: bool = True) -> Iterator[None]:
    """Run the block with subnormal results and operands taken as zero (see the module).

    ``when=False`` runs it unchanged (setting and restoring the modes has a fixed cost per
    call, which only pays on large systems).

    Example:
        >>> import numpy as np
        >>> from apprenticeship._floating_point import subnormals_flushed
        >>> tiny = np.finfo(np.float64).tiny
        >>> with subnormals_flushed():
        ...     inside = np.multiply(tiny, 0.5)
        >>> outside = np.multiply(tiny, 0.5)
        >>> bool(outside > 0), bool(inside == 0 or not flushing_supported())
        (True, True)
    """
    libm = _libm() if FLUSH_SUBNORMALS and when else None
    if libm is None:
        yield
        return
    saved = _environment(libm)
    _set_environment(libm, _with_flushing(saved))
    try:
        yield
    finally:
        _set_environment(libm, saved)


def flushing_supported() -> bool:
    """Whether :func:`subnormals_flushed` can flush on this platform (x86-64 Linux, glibc)."""
    return _libm() is not None


@functools.cache
def _libm() -> Any:
    """Glibc's libm with ``fegetenv``/``fesetenv`` where the modes can be set, else None."""
    if not sys.platform.startswith("linux") or platform.machine() not in ("x86_64", "AMD64"):
        return None
    if platform.libc_ver()[0] != "glibc":
        return None
    try:
        libm = ctypes.CDLL("libm.so.6")
    except OSError:
        return None
    saved = _environment(libm)
    tiny = np.finfo(np.float64).tiny
    try:
        _set_environment(libm, _with_flushing(saved))
        flushed = np.multiply(tiny, 0.5) == 0.0
    finally:
        _set_environment(libm, saved)
    return libm if flushed and np.multiply(tiny, 0.5) > 0.0 else None


def _environment(libm: Any) -> bytes:
    environment = (ctypes.c_ubyte * _FENV_SIZE)()
    if libm.fegetenv(environment) != 0:
        raise OSError("fegetenv failed")
    return bytes(environment)


def _set_environment(libm: Any, environment: bytes) -> None:
    if libm.fesetenv((ctypes.c_ubyte * _FENV_SIZE).from_buffer_copy(environment)) != 0:
        raise OSError("fesetenv failed")


def _with_flushing(environment: bytes) -> bytes:
    control = int.from_bytes(environment[_MXCSR_OFFSET : _MXCSR_OFFSET + 4], "little")
    control |= _FLUSH_TO_ZERO | _DENORMALS_ARE_ZERO
    return (
        environment[:_MXCSR_OFFSET]
        + control.to_bytes(4, "little")
        + environment[_MXCSR_OFFSET + 4 :]
    )
