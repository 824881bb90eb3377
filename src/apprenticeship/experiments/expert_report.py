"""The engine alone on the paper's gridworld: an expert and its feature expectations three ways.

:func:`expert_report` builds the gridworld, draws a sparse true reward, plans the expert, samples
demonstrations and estimates the expert's feature expectations ``mu`` exactly, by Monte Carlo and
from the demonstrations, timing each step; :func:`format_expert_report` is its text report (what
``apprenticeship gridworld`` prints; ``--json`` prints :attr:`ExpertReport.summary`).

Example:
    >>> from apprenticeship.experiments.expert_report import expert_report
    >>> report = expert_report(16, 4, demonstrations=5, monte_carlo=20, seed=0)
    >>> report.summary["mdp"]["states"], report.summary["horizon"], len(report.demonstrations)
    (256, 917, 5)
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from apprenticeship.data.demonstrations import Demonstrations, rollout
from apprenticeship.feature_expectations import (
    empirical_feature_expectations,
    expected_return,
    feature_expectations,
    monte_carlo_feature_expectations,
    truncation_horizon,
)
from apprenticeship.planning import PlanningCallback, policy_iteration
from apprenticeship.worlds.gridworld import gridworld, sample_sparse_weights


@dataclass(frozen=True)
class ExpertReport:
    """What :func:`expert_report` measured.

    Attributes:
        summary: the JSON-ready summary: the MDP's size, the true weights' support, the expert's
            value and planning, the horizon, ``mu`` exact, empirical and by Monte Carlo (with its
            standard errors, all unscaled), the scaled empirical error and the timings.
        true_weights: the true reward's weights, one per feature.
        demonstrations: the sampled expert demonstrations.
    """

    summary: dict[str, Any]
    true_weights: np.ndarray
    demonstrations: Demonstrations

    def __post_init__(self) -> None:
        features = self.summary["mdp"]["features"]
        if np.shape(self.true_weights) != (features,):
            raise ValueError(
                f"true_weights must have one weight per feature ({features}), "
                f"got shape {np.shape(self.true_weights)}"
            )


def expert_report(
    size: int = 128,
    macrocell: int = 16,
    *,
    slip: float = 0.3,
    gamma: float = 0.99,
    demonstrations: int = 100,
    monte_carlo: int = 1000,
    eps: float = 0.01,
    horizon: int | None = None,
    seed: int = 0,
    callback: PlanningCallback | None = None,
) -> ExpertReport:
    """Plan an expert in the paper's gridworld and measure its feature expectations three ways.

    Args:
        size: the grid's side.
        macrocell: the macrocells' side (one feature each).
        slip: the probability of a random move.
        gamma: the discount.
        demonstrations: expert trajectories to sample.
        monte_carlo: Monte Carlo episodes for the estimate of ``mu``.
        eps: truncation tolerance in units of ``mu`` (unscaled); it sets the horizon.
        horizon: the trajectories' length; ``None`` (or 0) for the ``eps``-truncation horizon.
        seed: seeds the true weights, the demonstrations and the Monte Carlo episodes.
        callback: called with ``(iteration, suboptimality bound)`` while the expert is planned.
    """
    rng = np.random.default_rng(seed)
    timings: dict[str, float] = {}
    start = time.perf_counter()
    mdp = gridworld(size, macrocell, slip=slip, gamma=gamma)
    timings["build_s"] = time.perf_counter() - start
    weights = sample_sparse_weights(mdp.n_features, rng)
    start = time.perf_counter()
    plan = policy_iteration(mdp, weights, evaluation_sweeps=20, callback=callback)
    timings["planning_s"] = time.perf_counter() - start
    start = time.perf_counter()
    mu_exact = feature_expectations(mdp, plan.policy)
    timings["exact_mu_s"] = time.perf_counter() - start
    horizon = horizon or truncation_horizon(mdp.gamma, eps)
    start = time.perf_counter()
    sampled = rollout(mdp, plan.policy, demonstrations, horizon, rng)
    mu_empirical = empirical_feature_expectations(sampled, mdp.features, mdp.gamma)
    timings["demonstrations_s"] = time.perf_counter() - start
    start = time.perf_counter()
    estimate = monte_carlo_feature_expectations(mdp, plan.policy, monte_carlo, horizon, rng)
    timings["monte_carlo_s"] = time.perf_counter() - start
    scale = 1.0 - mdp.gamma
    summary = {
        "mdp": {"states": mdp.n_states, "actions": mdp.n_actions, "features": mdp.n_features,
                "gamma": mdp.gamma, "memory_bytes": mdp.nbytes},
        "true_weights_nonzero": np.flatnonzero(weights).tolist(),
        "expert_value": expected_return(mdp, plan.policy, weights),
        "planning": {"method": plan.method, "iterations": plan.iterations,
                     "suboptimality_bound": plan.suboptimality_bound},
        "horizon": horizon,
        "demonstrations": demonstrations,
        "mu_exact": mu_exact.tolist(),
        "mu_empirical": mu_empirical.tolist(),
        "mu_monte_carlo": estimate.mean.tolist(),
        "mu_monte_carlo_standard_error": estimate.standard_error.tolist(),
        "empirical_error_l2_scaled": float(scale * np.linalg.norm(mu_empirical - mu_exact)),
        "timings": timings,
    }  # fmt: skip
    return ExpertReport(summary=summary, true_weights=weights, demonstrations=sampled)


def format_expert_report(report: ExpertReport) -> str:
    """The text report of the task, the expert, and its scaled ``mu`` three ways.

    ``mu`` is ``(1 - gamma)``-scaled and shown on the features with a non-zero true weight.
    """
    summary, weights = report.summary, report.true_weights
    info = summary["mdp"]
    scale = 1.0 - info["gamma"]
    planning = summary["planning"]
    lines = [
        f"gridworld: {info['states']:,} states, {info['actions']} actions, {info['features']} "
        f"features, gamma {info['gamma']}, {info['memory_bytes'] / 2**20:.1f} MiB",
        f"true reward: non-zero weights on features {summary['true_weights_nonzero']}",
        f"expert: {planning['method']} in {planning['iterations']} iterations "
        f"(suboptimality <= {planning['suboptimality_bound']:.1e}), "
        f"value {summary['expert_value']:.4f}",
        f"demonstrations: {summary['demonstrations']} trajectories of {summary['horizon']} steps",
        "",
        "(1 - gamma)-scaled feature expectations of the expert, features with true weight > 0",
        f"{'feature':>8} {'weight':>8} {'exact':>10} {'empirical':>10} {'monte carlo':>12} "
        f"{'+- s.e.':>9}",
    ]
    exact = np.asarray(summary["mu_exact"])
    empirical = np.asarray(summary["mu_empirical"])
    carlo = np.asarray(summary["mu_monte_carlo"])
    error = np.asarray(summary["mu_monte_carlo_standard_error"])
    lines.extend(
        f"{index:>8} {weights[index]:>8.4f} {scale * exact[index]:>10.4f} "
        f"{scale * empirical[index]:>10.4f} {scale * carlo[index]:>12.4f} "
        f"{scale * error[index]:>9.4f}"
        for index in summary["true_weights_nonzero"]
    )
    lines.append("")
    lines.append(
        f"||mu_empirical - mu_exact||_2 (scaled): {summary['empirical_error_l2_scaled']:.4f}"
    )
    timings = summary["timings"]
    lines.append(
        "timings: " + ", ".join(f"{key[:-2]} {value:.2f} s" for key, value in timings.items())
    )
    return "\n".join(lines)
