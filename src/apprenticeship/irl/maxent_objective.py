"""The objective of MaxEnt / maximum causal entropy IRL.

The dual ``g``, its gradient, and the demonstrations' discounted log-likelihood (the mathematics is
in :mod:`apprenticeship.irl.maxent`).
"""

from __future__ import annotations

from typing import Literal

import numpy as np

from apprenticeship._validation import check_finite
from apprenticeship.data.demonstrations import Demonstrations
from apprenticeship.planning.soft import (
    SoftPlanningResult,
    SoftPolicyIterationSolver,
    soft_occupancy_measure,
    soft_value_iteration,
)
from apprenticeship.planning.tolerance import soft_value_scale
from apprenticeship.tabular.mdp import FeatureWeights, TabularMDP

#: Which soft planner solves the infinite-horizon forward problem: ``"auto"`` (soft policy
#: iteration), ``"policy_iteration"`` or ``"value_iteration"``.
SoftPlannerName = Literal["auto", "policy_iteration", "value_iteration"]

#: Default planning tolerance in units of the largest soft value
#: (:func:`apprenticeship.planning.tolerance.soft_value_scale`).
PLANNING_RELATIVE_TOLERANCE = 1e-12


class MaxEntDual:
    """The dual ``g(theta)`` of :mod:`apprenticeship.irl.maxent` and its exact gradient.

    Each evaluation plans softly for ``r = Phi theta`` (warm-started from the previous
    evaluation's values and, with soft policy iteration, its LU factor:
    :class:`~apprenticeship.planning.soft.SoftPolicyIterationSolver`) and takes ``mu(pi_theta)``
    from the soft policy's occupancy (under the tilted dynamics for the non-causal model). It
    records every evaluation's objective and gradient norm, and answers a repeated ``theta``
    from a cache.

    Args:
        mdp: the model.
        mu_expert: ``mu_E``, shape ``(k,)``.
        causal: the causal (MCE) or non-causal (MaxEnt 2008) model.
        horizon: ``H``, or ``None`` for the infinite horizon.
        l2: the strength of the ``(l2 / 2) ||theta||^2`` penalty.
        planner: the infinite-horizon soft planner.
        planning_tol: its ``tol``; default ``1e-12`` times the largest soft value.
    """

    def __init__(
        self,
        mdp: TabularMDP,
        mu_expert: np.ndarray,
        causal: bool,
        horizon: int | None,
        l2: float,
        planner: SoftPlannerName,
        planning_tol: float | None,
    ) -> None:
        self.mdp = mdp
        self.mu_expert = mu_expert
        self.causal = causal
        self.horizon = horizon
        self.l2 = l2
        self.planner = planner
        self.planning_tol = planning_tol
        self.values: np.ndarray | None = None
        self.solver: SoftPolicyIterationSolver | None = (
            None
            if horizon is not None or planner == "value_iteration"
            else SoftPolicyIterationSolver(mdp, causal=causal)
        )
        self.objectives: list[float] = []
        self.gradient_norms: list[float] = []
        self._last: tuple[np.ndarray, SoftPlanningResult, float, np.ndarray] | None = None

    def evaluate(self, theta: np.ndarray) -> tuple[SoftPlanningResult, float, np.ndarray]:
        """The soft planning for ``theta``, the regularised ``g`` and its gradient."""
        if self._last is not None and np.array_equal(self._last[0], theta):
            return self._last[1], self._last[2], self._last[3]
        check_finite(theta, "weights theta")
        mdp = self.mdp
        reward = FeatureWeights(theta)
        if self.horizon is not None:
            planning = soft_value_iteration(mdp, reward, causal=self.causal, horizon=self.horizon)
        else:
            try:
                planning = self._plan_infinite(reward)
            except RuntimeError as error:  # SuperLU's "Factor is exactly singular"
                if "singular" not in str(error).lower():
                    raise
                raise ValueError(
                    f"the {'causal' if self.causal else 'non-causal'} soft Bellman system is "
                    f"numerically singular at gamma = {mdp.gamma} (||theta|| = "
                    f"{float(np.linalg.norm(theta)):.3g}): {error}. Use causal=True, a smaller "
                    "gamma, planner='value_iteration', or l2 > 0 to keep theta bounded"
                ) from error
            self.values = np.array(planning.values)
        occupancy = self.occupancy(planning, optimistic=not self.causal)
        mu = soft_feature_expectations(mdp, occupancy, planning)
        value = float(
            theta @ self.mu_expert
            - mdp.initial @ start_values(planning)
            - 0.5 * self.l2 * (theta @ theta)
        )
        gradient = self.mu_expert - mu - self.l2 * theta
        self.objectives.append(value)
        self.gradient_norms.append(float(np.linalg.norm(gradient)))
        self._last = (theta.copy(), planning, value, gradient)
        return planning, value, gradient

    def occupancy(self, planning: SoftPlanningResult, *, optimistic: bool = False) -> np.ndarray:
        """The soft policy's state occupancy (with the held LU factor where there is one)."""
        if self.solver is None:
            return soft_occupancy_measure(self.mdp, planning, optimistic=optimistic)
        return self.solver.occupancy(planning, optimistic=optimistic)

    def _plan_infinite(self, reward: FeatureWeights) -> SoftPlanningResult:
        """The infinite-horizon soft planning for ``reward``, warm-started."""
        if self.solver is not None:
            return self.solver.plan(
                reward, tol=self.planning_tol, relative_tol=PLANNING_RELATIVE_TOLERANCE
            )
        tol = self.planning_tol
        if tol is None:
            scale = soft_value_scale(self.mdp.reward_table(reward), self.mdp.gamma)
            tol = PLANNING_RELATIVE_TOLERANCE * scale
        return soft_value_iteration(
            self.mdp, reward, causal=self.causal, tol=tol, initial_values=self.values
        )

    def negative(self, theta: np.ndarray) -> tuple[float, np.ndarray]:
        """``(-g, -grad g)`` for :func:`scipy.optimize.minimize`."""
        _, value, gradient = self.evaluate(np.asarray(theta, dtype=np.float64))
        return -value, -gradient


def start_values(planning: SoftPlanningResult) -> np.ndarray:
    """``V`` at the start: the infinite-horizon ``V``, or ``V_0`` of a finite horizon."""
    return planning.values if planning.horizon is None else planning.values[0]


def soft_feature_expectations(
    mdp: TabularMDP, occupancy: np.ndarray, planning: SoftPlanningResult
) -> np.ndarray:
    """``mu`` of the soft policy from its state occupancy ``d``.

    Stationary with state-action features; finite-horizon MaxEnt takes state features only.
    """
    if not mdp.state_action_features:
        return mdp.expected_features(occupancy)
    return mdp.feature_table.expected_under_policy(occupancy, planning.policy.probabilities)


def feature_sum_bound(gamma: float, horizon: int | None) -> float:
    """``sum_t gamma^t`` over ``t >= 0`` or ``t < H``: the largest possible ``mu`` component."""
    return 1.0 / (1.0 - gamma) if horizon is None else float(np.sum(gamma ** np.arange(horizon)))


def discounted_log_likelihood(
    demonstrations: Demonstrations, planning: SoftPlanningResult, gamma: float
) -> float:
    """``(1/m) sum_i sum_t gamma^t log pi(a_t | s_t)`` (``t < H`` with ``pi_t`` for a horizon)."""
    _, time_index = demonstrations.observation_trajectory_index()
    lengths = demonstrations.lengths
    acting = time_index < np.repeat(lengths, lengths + 1)
    states = demonstrations.observations[acting].astype(np.int64)
    steps = time_index[acting]
    actions = demonstrations.actions.astype(np.int64)
    log_probabilities = planning.log_probabilities
    if planning.horizon is None:
        terms = log_probabilities[states, actions]
    else:
        keep = steps < planning.horizon
        states, steps, actions = states[keep], steps[keep], actions[keep]
        terms = log_probabilities[steps, states, actions]
    return float(np.sum(gamma**steps * terms) / len(demonstrations))
