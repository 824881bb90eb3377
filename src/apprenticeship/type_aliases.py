"""The type aliases of the public signatures, in one place.

* :data:`SeedLike`: what entry points that start something take as ``seed``;
* :data:`FeatureFunction`: observation features for Monte Carlo ``mu`` and rollouts;
* :data:`PlanningCallback`: the exact planners' progress callback;
* :data:`SB3Algorithm`: the stable-baselines3 algorithm of the deep inner loop.

The outer loops' callback, ``IterationCallback`` (``callback(record)`` with an
:class:`~apprenticeship.IterationRecord`), names a type of :mod:`apprenticeship.algorithms`
and lives there (:mod:`apprenticeship.algorithms.driver`): this module imports nothing of the
package, so every module may import it.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Literal, TypeAlias

import numpy as np
import numpy.typing as npt

__all__ = ["FeatureFunction", "PlanningCallback", "SB3Algorithm", "SeedLike"]

#: A seed for something that starts a run: an ``int``, a ``numpy.random.Generator`` (used as
#: is) or ``None`` (fresh entropy). Functions called repeatedly inside a run take a ``Generator``.
SeedLike: TypeAlias = int | np.random.Generator | None

#: Any function from ``(n, ...)`` observations to ``(n, k)`` features (e.g. a FeatureMap).
FeatureFunction: TypeAlias = Callable[[np.ndarray], npt.ArrayLike]

#: Progress callback: ``callback(iteration, suboptimality_bound)`` after every greedy step.
PlanningCallback: TypeAlias = Callable[[int, float], None]

#: The stable-baselines3 algorithm the deep inner loop trains.
SB3Algorithm: TypeAlias = Literal["ppo", "sac", "dqn"]
