"""What ``apprenticeship compare`` runs: names, constants and :class:`CompareSettings`.

The task and algorithm names, the run's constants and :class:`CompareSettings` (see
:mod:`apprenticeship.experiments.compare` for what each means).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from apprenticeship._validation import check_positive_int
from apprenticeship.worlds.toy_text import TerminalMode

TASKS: tuple[str, ...] = ("gridworld", "objectworld", "frozenlake")
#: FrozenLake's models of the episode's end (:func:`~apprenticeship.from_gymnasium`'s
#: ``terminal``): absorbing terminal states (the default) or the featureless sink.
FROZENLAKE_TERMINALS: tuple[TerminalMode, ...] = ("absorbing", "sink")
#: Every algorithm, in table order: the expert, our algorithms, then behavioural cloning.
ALGORITHMS: tuple[str, ...] = (
    "expert", "projection", "max_margin", "mwal", "lpal", "maxent", "mce", "deep_maxent",
    "mimic", "param_stochastic", "param_majority",
)  # fmt: skip
#: The inverse-RL / apprenticeship algorithms ("ours" in the target check).
LEARNERS: tuple[str, ...] = (
    "projection", "max_margin", "mwal", "lpal", "maxent", "mce", "deep_maxent",
)  # fmt: skip
#: The behavioural-cloning baselines.
BASELINES: tuple[str, ...] = ("mimic", "param_stochastic", "param_majority")
LABELS = {
    "expert": "expert (reference)",
    "projection": "projection (mixture)",
    "max_margin": "max-margin (mixture)",
    "mwal": "MWAL (mixture)",
    "lpal": "LPAL",
    "maxent": "MaxEnt IRL",
    "mce": "MCE IRL",
    "deep_maxent": "deep MaxEnt IRL",
    "mimic": "mimic the expert",
    "param_stochastic": "parameterized, stochastic",
    "param_majority": "parameterized, majority",
}
#: Why a method is known to do poorly on a task: ``(task label, algorithm) -> sentence``,
#: printed under that task's tables (measurements: docs/compare.md).
NOTES: dict[tuple[str, str], str] = {
    ("frozenlake 4x4", "maxent"): (
        "non-causal MaxEnt's gradient follows the tilted dynamics, as if the agent chose where "
        "it slips (see apprenticeship.irl.maxent), so on the slippery lake its soft policy "
        "stays near the random policy's level and, once enough demonstrations pin its reward "
        "down, the optimal policy for that reward never reaches the goal; the bias is the "
        "model's (the causal model removes it), not the task's."
    ),
    ("frozenlake 4x4", "mce"): (
        "its soft policy reaches the goal about as often as the expert from m = 4, but its "
        "reward also pays for the start column, where the expert's cautious route lingers; in "
        "some seeds the optimal policy for that reward stays there and never reaches the goal "
        "(performance 0 in those seeds, about 1 in the others: hence the wide intervals)."
    ),
    ("frozenlake 4x4, sink", "mce"): (
        "in the sink model the goal and the holes count one step each in mu_E against hundreds "
        "on the ice, and the learned reward pays for staying on the ice: the optimal policy "
        "for it never reaches the goal (the default absorbing model fixes this)."
    ),
}
#: Stopping threshold of projection and max-margin on the (1 - gamma)-scaled margin (the paper's).
SCALED_EPS = 0.001
#: Demonstrations are truncated where the discounted tail is below this (per unit feature).
TRUNCATION_EPS = 0.01
#: Columns of ``compare.csv``.
CSV_COLUMNS = (
    "task", "algorithm", "m", "seed", "evd", "performance", "misprediction", "seconds", "value",
    "expert_value", "iterations", "evd_soft", "performance_soft", "converged", "diverged",
    "random_performance",
)  # fmt: skip


@dataclass(frozen=True)
class CompareSettings:
    """What :func:`run_compare` runs (defaults: the full comparison).

    Args:
        tasks: task names, a subset of :data:`TASKS`.
        algorithms: algorithm names, a subset of :data:`ALGORITHMS`.
        demonstrations: the numbers of expert trajectories ``m``, increasing.
        seeds: instances (and demonstration draws) per ``m``: seeds ``first_seed ..
            first_seed + seeds - 1``.
        first_seed: the first seed.
        gridworld_size: the gridworld's side (a multiple of ``gridworld_macrocell``).
        gridworld_macrocell: the side of its macrocells (one feature each).
        objectworld_size: the objectworld's side.
        objectworld_horizon: the objectworld demonstrations' length; ``None`` (default) for the
            ``0.01``-truncation horizon (66 steps) like the other tasks, or e.g. 8, the length
            Levine et al. (2011) use, where MaxEnt and MCE then fit their finite-horizon model.
        frozenlake_terminal: FrozenLake's episode end: ``"absorbing"`` (default: the holes and
            the goal absorb and keep their features, true reward ``1 - gamma`` per step in the
            goal) or ``"sink"`` (they move to one featureless state, true reward 1 once), the
            model whose greedy MaxEnt / MCE policies never reach the goal; every policy's value
            is ``E[gamma^T]`` (``T`` the step the goal is reached) in both.
        iterations: projection's and max-margin's iteration cap.
        mwal_iterations: MWAL's ``T``.
        maxent_l2: the L2 penalty of MaxEnt and MCE IRL, positive.
        maxent_iterations: the L-BFGS iteration cap of MaxEnt and MCE IRL.
        deep_maxent_iterations: deep MaxEnt IRL's Adam steps.

    Example:
        >>> from apprenticeship.experiments.compare import CompareSettings
        >>> settings = CompareSettings.quick()
        >>> settings.tasks, settings.demonstrations, settings.seeds
        (('gridworld', 'objectworld', 'frozenlake'), (4, 64), 2)
        >>> CompareSettings(tasks=("maze",))
        Traceback (most recent call last):
        ...
        ValueError: unknown task 'maze'; choose from gridworld, objectworld, frozenlake
    """

    tasks: tuple[str, ...] = TASKS
    algorithms: tuple[str, ...] = ALGORITHMS
    demonstrations: tuple[int, ...] = (1, 4, 16, 64, 256)
    seeds: int = 5
    first_seed: int = 0
    gridworld_size: int = 32
    gridworld_macrocell: int = 4
    objectworld_size: int = 32
    objectworld_horizon: int | None = None
    frozenlake_terminal: TerminalMode = "absorbing"
    iterations: int = 30
    mwal_iterations: int = 100
    maxent_l2: float = 0.1
    maxent_iterations: int = 200
    deep_maxent_iterations: int = 400

    def __post_init__(self) -> None:
        object.__setattr__(self, "tasks", _names(self.tasks, TASKS, "task"))
        object.__setattr__(self, "algorithms", _names(self.algorithms, ALGORITHMS, "algorithm"))
        counts = tuple(self.demonstrations)
        if not counts or any(
            isinstance(m, bool) or not isinstance(m, int | np.integer) or m < 1 for m in counts
        ):
            raise ValueError(
                f"demonstrations must be one or more positive integers (numbers of expert "
                f"trajectories), got {counts!r}"
            )
        if len(set(counts)) != len(counts):
            raise ValueError(f"demonstrations must not repeat a value, got {counts!r}")
        object.__setattr__(self, "demonstrations", tuple(sorted(int(m) for m in counts)))
        for name in ("seeds", "gridworld_size", "gridworld_macrocell", "iterations",
                     "mwal_iterations", "maxent_iterations",
                     "deep_maxent_iterations"):  # fmt: skip
            check_positive_int(getattr(self, name), name, minimum=1)
        check_positive_int(self.first_seed, "first_seed", minimum=0)
        check_positive_int(self.objectworld_size, "objectworld_size", minimum=2)
        if self.objectworld_horizon is not None:
            check_positive_int(self.objectworld_horizon, "objectworld_horizon", minimum=1)
        if self.frozenlake_terminal not in FROZENLAKE_TERMINALS:
            raise ValueError(
                f"frozenlake_terminal must be one of {', '.join(FROZENLAKE_TERMINALS)}, got "
                f"{self.frozenlake_terminal!r}"
            )
        if self.gridworld_size % self.gridworld_macrocell:
            raise ValueError(
                f"gridworld_size ({self.gridworld_size}) must be a multiple of "
                f"gridworld_macrocell ({self.gridworld_macrocell}); e.g. 32 and 4"
            )
        if (
            isinstance(self.maxent_l2, bool)
            or not isinstance(self.maxent_l2, int | float)
            or not math.isfinite(self.maxent_l2)
            or self.maxent_l2 <= 0
        ):
            raise ValueError(
                f"maxent_l2 must be a positive number, got {self.maxent_l2!r}: without a penalty "
                "MaxEnt's dual has no maximiser for an optimal expert (theta diverges)"
            )

    @classmethod
    def quick(cls) -> CompareSettings:
        """A small preset of 124 cells.

        A 16 x 16 gridworld, the 32 x 32 objectworld, ``m`` in (4, 64), 2 seeds, lower
        iteration caps.
        """
        return cls(demonstrations=(4, 64), seeds=2, gridworld_size=16, iterations=20,
                   mwal_iterations=50, maxent_iterations=100,
                   deep_maxent_iterations=200)  # fmt: skip

    def task_parameters(self, name: str) -> dict[str, Any]:
        """The parameters these settings give task ``name``.

        The gridworld's ``size`` and ``macrocell``, the objectworld's ``size`` (and
        ``horizon`` when one is set), FrozenLake's ``terminal``.

        Example:
            >>> from apprenticeship.experiments.compare import CompareSettings
            >>> CompareSettings.quick().task_parameters("gridworld")
            {'size': 16, 'macrocell': 4}
        """
        if name == "gridworld":
            return {"size": self.gridworld_size, "macrocell": self.gridworld_macrocell}
        if name == "objectworld":
            horizon = self.objectworld_horizon
            return {"size": self.objectworld_size, **({"horizon": horizon} if horizon else {})}
        return {"terminal": self.frozenlake_terminal}


def _names(values: Sequence[str], known: tuple[str, ...], kind: str) -> tuple[str, ...]:
    names = (values,) if isinstance(values, str) else tuple(values)
    if not names:
        raise ValueError(f"give at least one {kind}; choose from {', '.join(known)}")
    for name in names:
        if name not in known:
            raise ValueError(f"unknown {kind} {name!r}; choose from {', '.join(known)}")
    if len(set(names)) != len(names):
        raise ValueError(f"{kind}s must not repeat, got {names!r}")
    return tuple(name for name in known if name in names)  # canonical order
