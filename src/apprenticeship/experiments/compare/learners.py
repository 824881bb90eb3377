"""The algorithms of ``apprenticeship compare``, one registry entry each.

How it learns from the demonstrations (never from the true reward), which settings it reads and
which tasks it skips.

To add an algorithm: name it in :data:`~apprenticeship.experiments.compare.settings.ALGORITHMS`
(and ``LABELS``, ``LEARNERS`` or ``BASELINES``), write a function ``(task, demonstrations,
parameters) -> Learned`` and register it in :data:`LEARNER_REGISTRY`.
"""

from __future__ import annotations

import functools
import warnings
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any, Literal, Protocol

import numpy as np
import scipy.sparse as sp

from apprenticeship.algorithms.learner import apprenticeship_learning
from apprenticeship.algorithms.linear_program import lpal
from apprenticeship.algorithms.multiplicative_weights import mwal
from apprenticeship.baselines import (
    mimic_the_expert,
    parameterized_majority,
    parameterized_stochastic,
)
from apprenticeship.data.demonstrations import Demonstrations
from apprenticeship.errors import ApprenticeshipDeprecationWarning
from apprenticeship.experiments.compare.settings import ALGORITHMS, SCALED_EPS, CompareSettings
from apprenticeship.experiments.compare.tasks import Task
from apprenticeship.feature_expectations import empirical_feature_expectations
from apprenticeship.inner_loops.tabular import TabularInnerLoop
from apprenticeship.irl.deep_maxent import deep_maxent_irl
from apprenticeship.irl.maxent import maxent_irl
from apprenticeship.planning import policy_iteration
from apprenticeship.tabular.mdp import StateRewards, TabularMDP
from apprenticeship.tabular.policies import Policy, TabularPolicy


@dataclass(frozen=True, eq=False)
class Learned:
    """What an algorithm produced: the scored policy and its iteration count.

    For MaxEnt, MCE and deep MaxEnt also the soft policy (reported beside the scored one).

    Attributes:
        policy: the policy the metrics score.
        iterations: best responses or optimiser iterations (``None`` where none apply).
        soft_policy: the learned soft policy of the entropy methods, else ``None``.
        converged: whether the optimiser met its stopping rule (MaxEnt, MCE; ``None`` where
            the algorithm has none).
        diverged: whether its weights ran off to infinity (MaxEnt, MCE; else ``None``).
    """

    policy: Policy
    iterations: int | None = None
    soft_policy: TabularPolicy | None = None
    converged: bool | None = None
    diverged: bool | None = None


class LearnFunction(Protocol):
    """How one algorithm learns from the task's model and the demonstrations.

    With its cell parameters (those :attr:`ComparedAlgorithm.settings` names).
    """

    def __call__(
        self, task: Task, demonstrations: Demonstrations, parameters: Mapping[str, Any]
    ) -> Learned:
        """Learn from ``demonstrations`` on ``task`` with the cell's ``parameters``."""


@dataclass(frozen=True, eq=False)
class ComparedAlgorithm:
    """One algorithm of the comparison.

    Attributes:
        learn: how it learns.
        settings: its cell parameters, each named after the :class:`CompareSettings` field
            that gives it (``{"iterations": "mwal_iterations"}``).
        skips: the tasks it does not run on.
    """

    learn: LearnFunction
    settings: Mapping[str, str] = field(default_factory=dict)
    skips: frozenset[str] = frozenset()

    def parameters(self, settings: CompareSettings) -> dict[str, Any]:
        """Its cell parameters under ``settings``."""
        return {name: getattr(settings, source) for name, source in self.settings.items()}


# ---------------------------------------------------------------------- the learn functions
def _learn_expert(
    task: Task, demonstrations: Demonstrations, parameters: Mapping[str, Any]
) -> Learned:
    return Learned(task.expert)


def _learn_mimic(
    task: Task, demonstrations: Demonstrations, parameters: Mapping[str, Any]
) -> Learned:
    return Learned(mimic_the_expert(demonstrations, task.mdp.n_states, task.mdp.n_actions))


GroupedCloner = Callable[[Demonstrations, int, int, np.ndarray], TabularPolicy]


def _learn_grouped(
    task: Task,
    demonstrations: Demonstrations,
    parameters: Mapping[str, Any],
    *,
    cloner: GroupedCloner,
) -> Learned:
    n_states, n_actions = task.mdp.n_states, task.mdp.n_actions
    # Without repeated feature vectors every state is its own group (then, for the
    # deterministic expert, both parameterized baselines coincide with mimic).
    groups = np.arange(n_states) if task.groups is None else task.groups
    return Learned(cloner(demonstrations, n_states, n_actions, groups))


def _learn_maxent(
    task: Task, demonstrations: Demonstrations, parameters: Mapping[str, Any], *, causal: bool
) -> Learned:
    result = maxent_irl(
        task.mdp,
        demonstrations,
        causal=causal,
        horizon=task.horizon if task.finite_horizon else None,
        l2=float(parameters["l2"]),
        max_iterations=int(parameters["max_iterations"]),
    )
    greedy = policy_iteration(task.mdp, StateRewards(result.rewards)).policy
    return Learned(
        greedy,
        result.iterations,
        result.planning.policies[0],
        converged=result.converged,
        diverged=result.diverged,
    )


def _learn_deep_maxent(
    task: Task, demonstrations: Demonstrations, parameters: Mapping[str, Any]
) -> Learned:
    deep = deep_maxent_irl(
        task.mdp, demonstrations, iterations=int(parameters["iterations"]), seed=0
    )
    greedy = policy_iteration(task.mdp, StateRewards(deep.rewards)).policy
    return Learned(greedy, deep.iterations, deep.policy)


def _mu_expert(task: Task, demonstrations: Demonstrations) -> np.ndarray:
    return empirical_feature_expectations(demonstrations, task.mdp.features, task.mdp.gamma)


def _learn_abbeel_ng(
    task: Task,
    demonstrations: Demonstrations,
    parameters: Mapping[str, Any],
    *,
    algorithm: Literal["projection", "max_margin"],
) -> Learned:
    run = apprenticeship_learning(
        _mu_expert(task, demonstrations),
        TabularInnerLoop(task.mdp),
        algorithm=algorithm,
        eps=SCALED_EPS / (1.0 - task.mdp.gamma),
        max_iterations=int(parameters["iterations"]),
    )
    return Learned(run.mixture_policy(), run.iterations)


def _learn_mwal(
    task: Task, demonstrations: Demonstrations, parameters: Mapping[str, Any]
) -> Learned:
    run = mwal(
        _mu_expert(task, demonstrations),
        TabularInnerLoop(task.mdp),
        n_iterations=int(parameters["iterations"]),
        fold=task.fold,
        seed=0,
    )
    return Learned(run.mixture_policy(), run.iterations)


def _learn_lpal(
    task: Task, demonstrations: Demonstrations, parameters: Mapping[str, Any]
) -> Learned:
    mdp, mu_expert = task.mdp, _mu_expert(task, demonstrations)
    if task.fold is None:
        return Learned(lpal(mdp, mu_expert).policy)
    folded, top, scale = folded_mdp(mdp)
    complement = top / (1.0 - mdp.gamma) - mu_expert
    return Learned(lpal(folded, np.concatenate([mu_expert, complement]) / scale).policy)


def folded_mdp(mdp: TabularMDP) -> tuple[TabularMDP, float, float]:
    """The complement fold for LPAL: features ``[phi, c - phi] / z``; returns ``(mdp, c, z)``.

    ``c`` is the largest feature entry and ``z`` the largest row norm of the folded features
    (at least 1), so the fold stays in the model's range.

    Args:
        mdp: the model to fold.
    """
    features = mdp.features
    dense = features.toarray() if sp.issparse(features) else np.asarray(features, np.float64)
    top = float(dense.max()) if dense.size else 0.0
    folded = np.hstack([dense, top - dense])
    scale = max(1.0, float(np.linalg.norm(folded, axis=1).max()))
    return TabularMDP(mdp.transitions, folded / scale, mdp.initial, mdp.gamma), top, scale


# ---------------------------------------------------------------------- the registry
_GROUPED_SKIPS = frozenset({"frozenlake"})  # one-hot features: every state is its own group

#: Every algorithm of :data:`ALGORITHMS` by name.
LEARNER_REGISTRY: Mapping[str, ComparedAlgorithm] = {
    "expert": ComparedAlgorithm(_learn_expert),
    "projection": ComparedAlgorithm(
        functools.partial(_learn_abbeel_ng, algorithm="projection"),
        {"iterations": "iterations"},
    ),
    "max_margin": ComparedAlgorithm(
        functools.partial(_learn_abbeel_ng, algorithm="max_margin"),
        {"iterations": "iterations"},
    ),
    "mwal": ComparedAlgorithm(_learn_mwal, {"iterations": "mwal_iterations"}),
    "lpal": ComparedAlgorithm(_learn_lpal),
    "maxent": ComparedAlgorithm(
        functools.partial(_learn_maxent, causal=False),
        {"l2": "maxent_l2", "max_iterations": "maxent_iterations"},
    ),
    "mce": ComparedAlgorithm(
        functools.partial(_learn_maxent, causal=True),
        {"l2": "maxent_l2", "max_iterations": "maxent_iterations"},
    ),
    "deep_maxent": ComparedAlgorithm(_learn_deep_maxent, {"iterations": "deep_maxent_iterations"}),
    "mimic": ComparedAlgorithm(_learn_mimic),
    "param_stochastic": ComparedAlgorithm(
        functools.partial(_learn_grouped, cloner=parameterized_stochastic), skips=_GROUPED_SKIPS
    ),
    "param_majority": ComparedAlgorithm(
        functools.partial(_learn_grouped, cloner=parameterized_majority), skips=_GROUPED_SKIPS
    ),
}


def __getattr__(name: str) -> Any:
    """``Learner``, the old name of :class:`ComparedAlgorithm` (deprecated)."""
    if name == "Learner":
        warnings.warn(
            "Learner is deprecated: use ComparedAlgorithm (the same class)",
            ApprenticeshipDeprecationWarning,
            stacklevel=2,
        )
        return ComparedAlgorithm
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def learner(algorithm: str) -> ComparedAlgorithm:
    """The registry entry of ``algorithm``.

    Raises:
        ValueError: for a name not in :data:`ALGORITHMS`.
    """
    if algorithm not in LEARNER_REGISTRY:
        raise ValueError(f"unknown algorithm {algorithm!r}; choose from {', '.join(ALGORITHMS)}")
    return LEARNER_REGISTRY[algorithm]


def applies(task: str, algorithm: str) -> bool:
    """Whether ``algorithm`` runs on ``task`` (the parameterized baselines skip FrozenLake).

    Example:
        >>> from apprenticeship.experiments.compare import applies
        >>> applies("gridworld", "param_majority"), applies("frozenlake", "param_majority")
        (True, False)
    """
    return task not in learner(algorithm).skips
