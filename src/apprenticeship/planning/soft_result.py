"""What the soft planners return, and the checks on their arguments.

:class:`SoftPlanningResult`; the checks are shared by :mod:`apprenticeship.planning.soft` and
:mod:`apprenticeship.planning.soft_newton`.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from typing import Literal

import numpy as np
import scipy.sparse as sp

from apprenticeship._validation import check_finite, check_positive_int
from apprenticeship.planning.soft_backups import soft_policy_transitions, softmax_rows
from apprenticeship.tabular.mdp import TabularMDP
from apprenticeship.tabular.policies import TabularPolicy

SoftMethod = Literal["value_iteration", "policy_iteration", "backward_induction"]


@dataclass(frozen=True, eq=False, repr=False)
class SoftPlanningResult:
    """What a soft planner returns.

    Attributes:
        values: ``V``, shape ``(S,)`` for the infinite horizon; ``(H + 1, S)`` for horizon
            ``H``, row ``t`` holding ``V_t`` and the last row ``V_H = 0``.
        q_values: ``Q``, shape ``(S, A)``; or ``(H, S, A)`` with ``q_values[t] = Q_t``.
        causal: whether the causal (MCE) or the non-causal (MaxEnt 2008) backup was used.
        horizon: ``H``, or ``None`` for the discounted infinite horizon.
        iterations: backups (value iteration, backward induction) or Newton steps.
        converged: whether the stopping rule was met (always True for a finite horizon).
        error_bound: a bound on ``||V - V*||_inf`` and ``||Q - Q*||_inf`` (0 for a finite
            horizon, exact up to round-off); see the module docstring.
        method: ``"value_iteration"``, ``"policy_iteration"`` or ``"backward_induction"``.
    """

    values: np.ndarray
    q_values: np.ndarray
    causal: bool
    horizon: int | None
    iterations: int
    converged: bool
    error_bound: float
    method: SoftMethod

    def __post_init__(self) -> None:
        values = np.array(self.values, dtype=np.float64)
        q_values = np.array(self.q_values, dtype=np.float64)
        if self.horizon is None:
            if values.ndim != 1 or q_values.shape[:1] != values.shape or q_values.ndim != 2:
                raise ValueError(
                    f"an infinite-horizon result needs values (S,) and q_values (S, A), got "
                    f"{values.shape} and {q_values.shape}"
                )
        else:
            horizon = check_positive_int(self.horizon, "horizon")
            if (
                values.ndim != 2
                or q_values.ndim != 3
                or values.shape[0] != horizon + 1
                or q_values.shape[:2] != (horizon, values.shape[1])
            ):
                raise ValueError(
                    f"a horizon-{horizon} result needs values (H + 1, S) and q_values "
                    f"(H, S, A), got {values.shape} and {q_values.shape}"
                )
        check_finite(values, "soft values")
        check_finite(q_values, "soft Q-values")
        if not np.isfinite(self.error_bound) and self.converged:
            raise ValueError("a converged result needs a finite error_bound")
        if self.method not in ("value_iteration", "policy_iteration", "backward_induction"):
            raise ValueError(f"unknown soft planning method {self.method!r}")
        values.setflags(write=False)
        q_values.setflags(write=False)
        object.__setattr__(self, "values", values)
        object.__setattr__(self, "q_values", q_values)
        object.__setattr__(self, "causal", bool(self.causal))
        object.__setattr__(self, "converged", bool(self.converged))
        object.__setattr__(self, "error_bound", float(self.error_bound))

    @property
    def log_probabilities(self) -> np.ndarray:
        """``log pi(a | s) = Q - V`` (finite even where ``pi`` underflows to 0).

        Shape ``(S, A)``, or ``(H, S, A)`` for a finite horizon.
        """
        if self.horizon is None:
            return self.q_values - self.values[:, None]
        return self.q_values - self.values[:-1, :, None]

    @cached_property
    def policies(self) -> tuple[TabularPolicy, ...]:
        """The soft-optimal policies: ``(pi,)`` for the infinite horizon, ``(pi_0 .. pi_{H-1})``."""
        log_probabilities = self.log_probabilities
        tables = [log_probabilities] if self.horizon is None else list(log_probabilities)
        return tuple(TabularPolicy(softmax_rows(table)) for table in tables)

    @property
    def policy(self) -> TabularPolicy:
        """The stationary soft-optimal policy (infinite horizon only; else see ``policies``)."""
        if self.horizon is not None:
            raise ValueError(
                f"a horizon-{self.horizon} soft policy is time-indexed; use result.policies[t] "
                "for step t"
            )
        return self.policies[0]

    def __repr__(self) -> str:
        return (
            f"SoftPlanningResult(method={self.method!r}, causal={self.causal}, "
            f"horizon={self.horizon}, iterations={self.iterations}, "
            f"converged={self.converged}, error_bound={self.error_bound:.3g})"
        )


def result_policy_transitions(
    transitions: sp.csr_matrix, result: SoftPlanningResult, optimistic: bool
) -> sp.csr_matrix:
    """The transition matrix a soft result's occupancy follows (tilted if ``optimistic``)."""
    tilt = result.values if optimistic else None
    return soft_policy_transitions(transitions, result.log_probabilities, tilt)


def check_causal(causal: object) -> bool:
    """``causal`` as a bool.

    Raises:
        ValueError: ``causal`` is not a bool.
    """
    if not isinstance(causal, bool | np.bool_):
        raise ValueError(
            f"causal must be True (maximum causal entropy) or False (MaxEnt 2008), got {causal!r}"
        )
    return bool(causal)


def check_result(mdp: TabularMDP, result: SoftPlanningResult) -> None:
    """Check that ``result`` is a soft planning result of ``mdp``'s shape.

    Raises:
        TypeError: ``result`` is not a :class:`SoftPlanningResult`.
        ValueError: its ``(S, A)`` differs from the model's.
    """
    if not isinstance(result, SoftPlanningResult):
        raise TypeError(
            f"result must be a SoftPlanningResult, got {type(result).__name__}; get one from "
            "soft_value_iteration or soft_policy_iteration"
        )
    shape = result.q_values.shape[-2:]
    if shape != (mdp.n_states, mdp.n_actions):
        raise ValueError(
            f"the soft planning result has (S, A) = {shape} but the MDP has "
            f"({mdp.n_states}, {mdp.n_actions}); plan in this MDP"
        )
