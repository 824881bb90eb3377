"""Demonstrations and the files of the library.

* :mod:`apprenticeship.data.demonstrations`: :class:`Trajectory`, :class:`Demonstrations`, their
  ``.npz`` file format, the check that they fit a tabular model, :func:`rollout`;
* :mod:`apprenticeship.data.interop`: other libraries' layouts (imitation's ``.npz``, Minari;
  imported from there);
* :mod:`apprenticeship.data.storage`: atomic writes, committed run directories, and reading
  JSON and ``.npz`` files without pickle;
* :mod:`apprenticeship.data.files`: only regular files read, within a size budget; file modes;
  no planted links followed; one writer per output directory.
"""

from apprenticeship.data.demonstrations import (
    DemonstrationFormatError,
    Demonstrations,
    Trajectory,
    load_demonstrations,
    rollout,
    save_demonstrations,
)

__all__ = [
    "DemonstrationFormatError",
    "Demonstrations",
    "Trajectory",
    "load_demonstrations",
    "rollout",
    "save_demonstrations",
]
