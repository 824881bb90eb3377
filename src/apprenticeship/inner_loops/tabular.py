"""The exact tabular inner loop: plan for ``R = w . phi`` and compute ``mu`` exactly.

State features ``phi(s)`` and state-action features ``phi(s, a)`` work alike: the reward is
``R(s) = w . phi(s)`` or ``R(s, a) = w . phi(s, a)``, and ``mu`` is computed from the state or
state-action occupancy accordingly.
"""

from __future__ import annotations

import time
from typing import Literal

import numpy as np

from apprenticeship._linear import DiscountedSystem, PardisoFactor
from apprenticeship._validation import check_positive_int
from apprenticeship.inner_loops.base import InnerLoopResponse
from apprenticeship.planning import policy_iteration, value_iteration
from apprenticeship.planning.tolerance import DEFAULT_RELATIVE_TOLERANCE, value_scale
from apprenticeship.tabular.mdp import FeatureWeights, TabularMDP
from apprenticeship.tabular.policies import TabularPolicy
from apprenticeship.tabular.rewards import explicit_reward

#: Which exact planner computes the best response: ``"modified_policy_iteration"``,
#: ``"policy_iteration"`` (Howard) or ``"value_iteration"``.
ExactPlannerName = Literal["modified_policy_iteration", "policy_iteration", "value_iteration"]
#: The former name of :data:`ExactPlannerName`, kept importable.
Planner = ExactPlannerName


class TabularInnerLoop:
    """Best responses by exact planning on a known :class:`TabularMDP`, with exact ``mu``.

    Args:
        mdp: the model (its features, state or state-action ones, define ``mu``).
        planner: ``"modified_policy_iteration"`` (default, ``evaluation_sweeps`` per policy),
            ``"policy_iteration"`` (Howard, exact) or ``"value_iteration"``.
        evaluation_sweeps: sweeps per policy for modified policy iteration.
        warm_start: start each plan from the previous response's policy, evaluated under the
            new reward. The linear system of each response's policy is kept, so its
            factorisation serves both that policy's ``mu`` and the next call's warm start (and,
            with PARDISO, each new policy's factorisation reuses the previous one's analysis).
        tol: planning tolerance (default: the planners' relative ``1e-6``).
        initial: the default ``pi_0``; the uniformly random policy unless given.

    Example:
        >>> import apprenticeship as ap
        >>> mdp = ap.gridworld(size=16, macrocell_size=4)
        >>> inner = ap.TabularInnerLoop(mdp)
        >>> response = inner.best_response([1.0] + [0.0] * 15, np.random.default_rng(0))
        >>> response.feature_expectations.shape
        (16,)
    """

    def __init__(
        self,
        mdp: TabularMDP,
        *,
        planner: ExactPlannerName = "modified_policy_iteration",
        evaluation_sweeps: int = 20,
        warm_start: bool = True,
        tol: float | None = None,
        initial: TabularPolicy | None = None,
    ) -> None:
        if planner not in ("modified_policy_iteration", "policy_iteration", "value_iteration"):
            raise ValueError(f"unknown planner {planner!r}")
        self.mdp = mdp
        self.planner = planner
        self.evaluation_sweeps = check_positive_int(evaluation_sweeps, "evaluation_sweeps")
        self.warm_start = warm_start
        self.tol = tol
        if initial is not None:
            mdp.check_policy(initial)
        self._initial = initial
        self._previous: tuple[TabularPolicy, DiscountedSystem] | None = None
        self._factor = PardisoFactor()  # MKL is loaded only if a system factorises with it

    @property
    def n_features(self) -> int:
        """The number of features of the model."""
        return self.mdp.n_features

    @property
    def gamma(self) -> float:
        """The model's discount."""
        return self.mdp.gamma

    def initial_policy(self) -> TabularPolicy:
        """``pi_0``: the policy given as ``initial``, else the uniformly random policy."""
        if self._initial is None:
            self._initial = TabularPolicy.uniform(self.mdp.n_states, self.mdp.n_actions)
        return self._initial

    def evaluate(
        self, policy: TabularPolicy, rng: np.random.Generator
    ) -> InnerLoopResponse[TabularPolicy]:
        """``policy`` with its exact feature expectations (``rng`` is not used)."""
        start = time.perf_counter()
        system = DiscountedSystem(self.mdp.policy_transition_matrix(policy), self.mdp.gamma)
        mu = self._mu(system, policy)
        return InnerLoopResponse(policy, mu, {"mu_seconds": time.perf_counter() - start})

    def best_response(
        self, weights: np.ndarray, rng: np.random.Generator
    ) -> InnerLoopResponse[TabularPolicy]:
        """The exact optimal policy for ``R = weights . phi`` with its exact ``mu``.

        With ``warm_start`` planning starts from the previous response's policy and values.
        ``rng`` is not used; ``info`` holds the planning iterations and the seconds of
        planning and of ``mu``.
        """
        reward = FeatureWeights(weights)
        start = time.perf_counter()
        initial_policy = initial_values = None
        if self.warm_start and self._previous is not None:
            initial_policy, previous_system = self._previous
            rewards = self.mdp.resolve_reward(reward)
            policy_reward = self.mdp.policy_rewards(initial_policy, explicit_reward(rewards))
            initial_values = previous_system.solve(
                policy_reward, tol=self._value_tolerance(rewards)
            ).x
        if self.planner == "value_iteration":
            plan = value_iteration(
                self.mdp, reward, tol=self.tol,
                initial_values=initial_values, initial_policy=initial_policy,
            )  # fmt: skip
        else:
            sweeps = self.evaluation_sweeps if self.planner == "modified_policy_iteration" else None
            plan = policy_iteration(
                self.mdp, reward, evaluation_sweeps=sweeps, tol=self.tol,
                initial_values=initial_values if sweeps is not None else None,
                initial_policy=initial_policy,
            )  # fmt: skip
        planning_seconds = time.perf_counter() - start
        start = time.perf_counter()
        # One PARDISO factor is shared by the responses' systems (used above
        # PARDISO_CHAIN_MIN_STATES with the fast extra): the previous system's warm start is
        # done, so its factor can be refactorised here, and its analysis is reused.
        system = DiscountedSystem(
            self.mdp.policy_transition_matrix(plan.policy), self.mdp.gamma, factor=self._factor
        )
        mu = self._mu(system, plan.policy)
        self._previous = (plan.policy, system)
        return InnerLoopResponse(
            plan.policy,
            mu,
            {
                "planning_iterations": float(plan.iterations),
                "planning_seconds": planning_seconds,
                "mu_seconds": time.perf_counter() - start,
                "suboptimality_bound": plan.suboptimality_bound,
            },
        )

    def _mu(self, system: DiscountedSystem, policy: TabularPolicy) -> np.ndarray:
        """``mu`` of ``policy`` from the occupancy solve of its ``system``."""
        occupancy = system.solve(self.mdp.initial, transpose=True).x
        return self.mdp.feature_table.expected_under_policy(occupancy, policy.probabilities)

    def _value_tolerance(self, rewards: np.ndarray) -> float:
        """The warm start's evaluation tolerance: ``tol``, else the planners' default."""
        if self.tol is not None:
            return self.tol
        return DEFAULT_RELATIVE_TOLERANCE * value_scale(rewards, self.mdp.gamma)
