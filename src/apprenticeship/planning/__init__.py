"""Forward planning on a :class:`~apprenticeship.tabular.mdp.TabularMDP`.

* :mod:`apprenticeship.planning.exact`: value iteration, (modified) policy iteration and exact
  policy evaluation for ``max`` Bellman backups.
* :mod:`apprenticeship.planning.soft`: soft (log-sum-exp) value and policy iteration and the soft
  policy's occupancy, the forward problem of MaxEnt / maximum causal entropy IRL (over
  :mod:`~apprenticeship.planning.soft_backups`, :mod:`~apprenticeship.planning.soft_newton`
  and :mod:`~apprenticeship.planning.soft_result`).
* :mod:`apprenticeship.planning.tolerance`: the value scales, default tolerances and the
  MacQueen stopping rule both share.
"""

from apprenticeship.planning.exact import (
    PlanningCallback,
    PlanningResult,
    policy_iteration,
    policy_values,
    value_iteration,
)
from apprenticeship.planning.soft import (
    SoftPlanningResult,
    soft_occupancy_measure,
    soft_policy_iteration,
    soft_value_iteration,
)
from apprenticeship.planning.tolerance import MacQueenBounds, soft_value_scale, value_scale

__all__ = [
    "MacQueenBounds",
    "PlanningCallback",
    "PlanningResult",
    "SoftPlanningResult",
    "policy_iteration",
    "policy_values",
    "soft_occupancy_measure",
    "soft_policy_iteration",
    "soft_value_iteration",
    "soft_value_scale",
    "value_iteration",
    "value_scale",
]
