"""Every error and warning the library raises on purpose, in one place.

One base, :class:`ApprenticeshipError`, catches them all (``except ap.ApprenticeshipError``);
each failure has its own class beneath it. Each also keeps the builtin base it had before, so
handlers written for those keep working: a bad file is still a ``ValueError``, a missing
optional dependency an ``ImportError``, a solve that cannot reach its tolerance a
``RuntimeError``. Warnings derive from :class:`ApprenticeshipWarning` (and keep their builtin
category) so that one filter can silence or escalate them all.

* :class:`StoredFileError` (``ValueError``): a file the library reads is missing, damaged, too
  large or not in its format; beneath it :class:`DemonstrationFormatError` (demonstrations),
  :class:`ResultFormatError` (a saved result), :class:`CheckpointFormatError` (an inner-loop
  checkpoint) and :class:`DirectoryLockedError` (an output directory another process writes);
* :class:`SolverConvergenceError` (``RuntimeError``): a discounted linear solve stalls at its
  round-off floor above the requested tolerance;
* :class:`MissingExtraError` (``ImportError``): an optional dependency is not installed (the
  message names the extra to install);
* :class:`MaxEntDivergenceWarning` (``RuntimeWarning``): MaxEnt IRL's weights grow without
  bound (``mu_E`` on the boundary of the achievable feature expectations);
* :class:`NotImprovingWarning` (``RuntimeWarning``): an outer loop's margin stopped falling
  (``stop_not_improving``).
* :class:`MaxEntShiftWarning` (``RuntimeWarning``): MaxEnt IRL fits ``mu_E`` up to a constant
  shift of every feature that no policy can make (truncated demonstrations, features with a
  constant sum);
* :class:`ApprenticeshipDeprecationWarning` (``DeprecationWarning``): a deprecated spelling
  (an old module path, keyword or name) was used; the message names its replacement.

Bad arguments (a wrong shape, a negative count) raise a plain ``ValueError`` naming the problem
and the fix. This module imports nothing, so every other module may import it.
"""

from __future__ import annotations

__all__ = [
    "ApprenticeshipDeprecationWarning",
    "ApprenticeshipError",
    "ApprenticeshipWarning",
    "CheckpointFormatError",
    "DemonstrationFormatError",
    "DirectoryLockedError",
    "MaxEntDivergenceWarning",
    "MaxEntShiftWarning",
    "MissingExtraError",
    "NotImprovingWarning",
    "ResultFormatError",
    "SolverConvergenceError",
    "StoredFileError",
]


class ApprenticeshipError(Exception):
    """The base of every error the library raises on purpose."""


class ApprenticeshipWarning(Warning):
    """The base of every warning the library issues."""


# ---------------------------------------------------------------------- files
class StoredFileError(ApprenticeshipError, ValueError):
    """A file the library reads is missing, damaged, too large or not in its format."""


class DemonstrationFormatError(StoredFileError):
    """A demonstration file or array set does not follow the documented format."""


class ResultFormatError(StoredFileError):
    """A saved result is missing, damaged, too large or inconsistent (a ``ValueError``)."""


class CheckpointFormatError(StoredFileError):
    """An inner-loop checkpoint is missing, damaged or does not fit the inner loop."""


class DirectoryLockedError(StoredFileError):
    """Another process is writing an output directory (the message names it)."""


# ---------------------------------------------------------------------- computation
class SolverConvergenceError(ApprenticeshipError, RuntimeError):
    """The fixed-point solver could not reach the requested tolerance (round-off floor)."""


class MaxEntDivergenceWarning(ApprenticeshipWarning, RuntimeWarning):
    """``theta`` grew without bound: ``g`` has no maximiser; pass ``l2 > 0``.

    ``mu_E`` is (within round-off) on the boundary of the achievable feature expectations.
    """


class MaxEntShiftWarning(ApprenticeshipWarning, RuntimeWarning):
    """``mu_E``'s features sum to another constant than every policy's; MaxEnt fits up to a shift.

    The features sum to a constant in every state, the demonstrations to something else, so no
    policy matches ``mu_E`` along that direction (which changes no policy); ``maxent_irl`` fits
    it up to that constant shift of every feature.
    """


# ---------------------------------------------------------------------- environment
class NotImprovingWarning(ApprenticeshipWarning, RuntimeWarning):
    """An outer loop's margin stopped falling (or ``pi_0`` already met ``eps``).

    The features, the inner loop's budget or ``pi_0`` need changing (``stop_not_improving``).
    """


class MissingExtraError(ApprenticeshipError, ImportError):
    """An optional dependency is not installed; the message says which extra to install."""


# ---------------------------------------------------------------------- the interface
class ApprenticeshipDeprecationWarning(ApprenticeshipWarning, DeprecationWarning):
    """A deprecated spelling was used; the message names the one to use instead.

    Old module paths, keywords and names keep working for a release with this warning. Like
    every ``DeprecationWarning`` it is shown by default only where ``__main__`` triggers it;
    ``warnings.simplefilter("error", ApprenticeshipDeprecationWarning)``, or pytest's
    ``filterwarnings = ["error::apprenticeship.ApprenticeshipDeprecationWarning"]``, turns it
    into an error.
    """
