"""What the page draws of each iteration: numbers from the library, maps for the heat maps.

Margins, weights, ``mu`` and values are sent at full precision (the tests compare them with the
library's); the per-cell maps are rounded, since they only colour cells.
"""

from __future__ import annotations

from typing import Any

import numpy as np

import apprenticeship as ap
from apprenticeship.playground.world import GridWorld

#: Decimals of the per-cell maps (rewards and normalised occupancies).
MAP_DECIMALS = 5


def as_map(values: np.ndarray) -> list[float]:
    """A per-cell map, rounded for the wire."""
    return [float(x) for x in np.round(np.asarray(values, dtype=np.float64), MAP_DECIMALS)]


class Presenter:
    """Turns a run's iterations into JSON events (caches each policy's occupancy)."""

    def __init__(
        self,
        world: GridWorld,
        mdp: ap.TabularMDP,
        demonstrations: ap.Demonstrations,
        mu_expert: np.ndarray,
        algorithm: str,
        eps: float,
        expert_error: np.ndarray | None = None,
    ) -> None:
        self.world = world
        self.mdp = mdp
        self.algorithm = algorithm
        self.eps = eps
        self.mu_expert = mu_expert
        self.true_rewards = world.true_state_rewards
        self.occupancies: list[np.ndarray] = []
        self.values: list[float] = []
        self.mus: list[np.ndarray] = []
        self.policies: list[ap.TabularPolicy] = []
        #: ``(policies, mixture weights)`` after the latest iteration (replaced atomically).
        self.snapshot: tuple[tuple[ap.TabularPolicy, ...], np.ndarray] | None = None
        expert_occupancy = world.expert_occupancy(demonstrations)
        self.expert_value = float(
            ap.expected_return(self.mdp, world.expert.policy, ap.FeatureWeights(world.true_weights))
        )
        self.header = {
            "type": "start",
            "algorithm": algorithm,
            "eps": eps,
            "mu_expert": mu_expert.tolist(),
            "expert_occupancy": as_map(expert_occupancy / max(expert_occupancy.max(), 1e-300)),
            "expert_value": self.expert_value,
            "demonstrator_value": float(world.true_weights @ mu_expert),
            "n_trajectories": len(demonstrations),
            "start_cells": int(np.count_nonzero(mdp.initial)),
            # Macrocell features sum to 1 in every state: every policy's mu sums to 1/(1-gamma).
            "mu_expert_fraction": float(mu_expert.sum() * (1.0 - mdp.gamma)),
            "steps_for_95": int(np.ceil(np.log(0.05) / np.log(mdp.gamma))) if mdp.gamma > 0 else 1,
            "expert_error_norm": None
            if expert_error is None
            else float(np.linalg.norm(expert_error)),
        }

    # ------------------------------------------------------------------ helpers
    def _add_policy(self, policy: ap.TabularPolicy, mu: np.ndarray) -> None:
        occupancy = ap.occupancy_measure(self.mdp, policy)
        self.occupancies.append(occupancy)
        self.values.append(float(occupancy @ self.true_rewards))
        self.mus.append(np.asarray(mu))
        self.policies.append(policy)

    def mixture_so_far(self) -> np.ndarray:
        """The mixture weights after the iterations so far, as the finished run defines them."""
        if self.algorithm == "mwal":
            count = len(self.mus)
            if count == 1:
                return np.ones(1)
            return np.concatenate(([0.0], np.full(count - 1, 1.0 / (count - 1))))
        return ap.nearest_point_in_hull(self.mu_expert, np.array(self.mus)).weights

    def _mixture_view(self, weights: np.ndarray) -> dict[str, Any]:
        self.snapshot = (tuple(self.policies), weights)
        occupancy = sum(
            (w * d for w, d in zip(weights, self.occupancies, strict=True) if w > 0),
            np.zeros(self.mdp.n_states),
        )
        return {
            "mixture_weights": weights.tolist(),
            "occupancy": as_map(occupancy / max(float(occupancy.max()), 1e-300)),
            "mixture_value": float(weights @ np.array(self.values)),
        }

    # ------------------------------------------------------------------ outer loops
    def outer_iteration(
        self, record: ap.IterationRecord, policy: ap.TabularPolicy, seconds: float
    ) -> dict[str, Any]:
        """The event of one projection / max-margin / MWAL iteration."""
        self._add_policy(policy, record.feature_expectations)
        weights = record.weights
        event: dict[str, Any] = {
            "type": "iteration",
            "iteration": record.iteration,
            "margin": record.margin,
            "weights": None if weights is None else weights.tolist(),
            "learned_rewards": None if weights is None else as_map(weights[self.world.cells]),
            "policy_actions": policy.probabilities.argmax(axis=1).tolist(),
            "mu": record.feature_expectations.tolist(),
            "value": self.values[-1],
            "beta": record.beta,
            "margin_se": record.margin_standard_error,
            "seconds": seconds,
        }
        event.update(self._mixture_view(self.mixture_so_far()))
        return event

    def outer_done(
        self, result: ap.ApprenticeshipResult, mixture: ap.MixturePolicy
    ) -> dict[str, Any]:
        """The last event: the library's mixture and its exact true value."""
        true = ap.FeatureWeights(self.world.true_weights)
        return {
            "type": "done",
            "stop_reason": result.stop_reason,
            "converged": result.converged,
            "iterations": result.iterations,
            "margins": result.margins,
            "guarantee": result.guarantee,
            "mixture_weights": result.mixture_weights.tolist(),
            "mixture_value": float(ap.expected_return(self.mdp, mixture, true)),
            "best_value": float(max(result.values(self.world.true_weights))),
            "expert_value": self.expert_value,
        }

    # ------------------------------------------------------------------ MaxEnt
    def maxent_start(self, uniform: ap.TabularPolicy, seconds: float) -> dict[str, Any]:
        """Iteration 0 of MaxEnt: ``theta = 0``, the uniformly random policy."""
        mu = ap.feature_expectations(self.mdp, uniform)
        self._add_policy(uniform, mu)
        event: dict[str, Any] = {
            "type": "iteration",
            "iteration": 0,
            "margin": float(np.linalg.norm(self.mu_expert - mu)),
            "weights": None,
            "learned_rewards": None,
            "policy_actions": uniform.probabilities.argmax(axis=1).tolist(),
            "mu": mu.tolist(),
            "value": self.values[-1],
            "beta": None,
            "seconds": seconds,
        }
        event.update(self._mixture_view(np.ones(1)))
        return event

    def maxent_iteration(self, iterate: ap.MaxEntIterate, seconds: float) -> dict[str, Any]:
        """MaxEnt after ``iterate.iteration`` L-BFGS iterations.

        Its margin is ``||mu_E - mu(pi)||`` with ``mu`` of the soft policy under the true
        dynamics.
        """
        occupancy = ap.soft_occupancy_measure(self.mdp, iterate.planning)
        value = float(occupancy @ self.true_rewards)
        mu = self.mdp.expected_features(occupancy)
        self.values = [value]
        self.occupancies = [occupancy]
        self.snapshot = ((iterate.policy,), np.ones(1))
        rewards = self.mdp.resolve_reward(ap.FeatureWeights(iterate.weights))
        return {
            "type": "iteration",
            "iteration": iterate.iteration,
            "margin": float(np.linalg.norm(self.mu_expert - mu)),
            "weights": iterate.weights.tolist(),
            "learned_rewards": as_map(rewards),
            "policy_actions": iterate.policy.probabilities.argmax(axis=1).tolist(),
            "mu": mu.tolist(),
            "value": value,
            "beta": None,
            "seconds": seconds,
            "mixture_weights": [1.0],
            "occupancy": as_map(occupancy / max(float(occupancy.max()), 1e-300)),
            "mixture_value": value,
        }

    def maxent_done(self, fitted: ap.MaxEntResult) -> dict[str, Any]:
        """MaxEnt's last event."""
        value = float(
            ap.expected_return(self.mdp, fitted.policy, ap.FeatureWeights(self.world.true_weights))
        )
        return {
            "type": "done",
            "stop_reason": _maxent_stop_reason(fitted),
            "lbfgs_message": fitted.message,
            "converged": fitted.converged,
            "iterations": fitted.iterations,
            "margins": None,
            "guarantee": float(np.linalg.norm(fitted.feature_gap)),
            "mixture_weights": [1.0],
            "mixture_value": value,
            "best_value": value,
            "expert_value": self.expert_value,
        }


def _maxent_stop_reason(fitted: ap.MaxEntResult) -> str:
    """Why MaxEnt's L-BFGS stopped, in the page's words."""
    if fitted.converged:
        return "gradient <= gtol"
    return "diverged" if fitted.diverged else "max_iterations"
