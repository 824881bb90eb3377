"""Demonstrations in other libraries' layouts, read and written without importing them.

* imitation's ``.npz`` trajectory layout (``imitation.data.types.save`` before its move to
  HuggingFace datasets): ``obs`` (all observations, ``T_i + 1`` per trajectory), ``acts``,
  ``terminal`` (one bool per trajectory), ``indices`` (the cumulative action counts of every
  trajectory but the last) and optionally ``rews``. Its ``infos`` member (pickled objects) is
  neither read nor written: loading never unpickles. A trajectory that is not ``terminal`` is
  marked ``truncated`` here.
"""

from __future__ import annotations

import os

import numpy as np

from apprenticeship.demonstrations import (
    DemonstrationFormatError,
    Demonstrations,
    _read_npz,
)


def save_imitation_npz(demonstrations: Demonstrations, path: str | os.PathLike[str]) -> None:
    """Write ``demonstrations`` in imitation's ``.npz`` layout (see the module docstring)."""
    arrays = {
        "obs": demonstrations.observations,
        "acts": demonstrations.actions,
        "terminal": demonstrations.terminated,
        "indices": demonstrations.offsets[1:-1],
    }
    if demonstrations.rewards is not None:
        arrays["rews"] = demonstrations.rewards
    with open(path, "wb") as handle:
        np.savez_compressed(handle, **arrays)  # type: ignore[arg-type]


def load_imitation_npz(path: str | os.PathLike[str]) -> Demonstrations:
    """Read imitation's ``.npz`` layout; raises :class:`DemonstrationFormatError` if malformed."""
    arrays = _read_npz(path, skip=("infos",))
    missing = {"obs", "acts", "terminal", "indices"} - arrays.keys()
    if missing:
        raise DemonstrationFormatError(
            f"{os.fspath(path)!r} is not an imitation trajectory file: missing {sorted(missing)}"
        )
    indices = np.asarray(arrays["indices"])
    if indices.ndim != 1 or (indices.size and indices.dtype.kind not in "iu"):
        raise DemonstrationFormatError("indices must be a 1-D integer array")
    terminal = np.asarray(arrays["terminal"])
    if terminal.dtype != np.bool_:
        raise DemonstrationFormatError("terminal must be a bool array")
    actions = np.asarray(arrays["acts"])
    offsets = np.concatenate(([0], indices.astype(np.int64), [actions.shape[0]]))
    return Demonstrations(
        observations=arrays["obs"],
        actions=actions,
        offsets=offsets,
        terminated=terminal,
        truncated=~terminal,
        rewards=arrays.get("rews"),
    )
