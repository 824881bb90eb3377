"""What :func:`~apprenticeship.irl.maxent.maxent_irl` returns and shows its callback.

:class:`MaxEntResult` is the result; :class:`MaxEntIterate` what the callback sees after every
L-BFGS iteration.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from apprenticeship.planning.soft import SoftPlanningResult
from apprenticeship.tabular.policies import TabularPolicy


@dataclass(frozen=True, eq=False, repr=False)
class MaxEntIterate:
    """One L-BFGS iteration of :func:`~apprenticeship.irl.maxent.maxent_irl`.

    As its ``callback`` sees it.

    Attributes:
        iteration: L-BFGS iterations done (1 for the first iterate after ``theta_0``).
        weights: ``theta`` after this iteration (a run stopped here returns it).
        objective: the maximised (regularised) objective at ``weights``.
        gradient: its gradient there (``mu_E - mu(pi_theta) - l2 theta``; for the causal
            model ``mu`` is the soft policy's feature expectations).
        planning: the soft planning result for ``weights`` (``planning.policy`` acts).
        evaluations: objective evaluations so far (line-search steps included).
        seconds: wall-clock time since the run started.
    """

    iteration: int
    weights: np.ndarray
    objective: float
    gradient: np.ndarray
    planning: SoftPlanningResult
    evaluations: int
    seconds: float

    def __post_init__(self) -> None:
        for name in ("weights", "gradient"):
            array = np.array(getattr(self, name), dtype=np.float64)
            array.setflags(write=False)
            object.__setattr__(self, name, array)

    @property
    def policy(self) -> TabularPolicy:
        """The soft policy for ``weights`` (infinite horizon; else ``planning.policies``)."""
        return self.planning.policy

    def __repr__(self) -> str:
        return (
            f"MaxEntIterate(iteration={self.iteration}, objective={self.objective:.6g}, "
            f"gradient_norm={float(np.linalg.norm(self.gradient)):.3g})"
        )


@dataclass(frozen=True, eq=False, repr=False)
class MaxEntResult:
    """The outcome of :func:`maxent_irl`.

    Attributes:
        weights: the learned ``theta``, shape ``(k,)``.
        rewards: ``r = Phi theta``, shape ``(S,)`` (``(S, A)`` with state-action features).
        planning: the soft planning result for ``theta`` (values, Q-values, policies).
        expert_feature_expectations: ``mu_E`` as used (finite-horizon for ``horizon=H``).
        feature_expectations: ``mu(pi_theta)`` of the learned soft policy under the true
            dynamics, over the same steps as ``mu_E``.
        feature_gap: ``mu_E - mu(pi_theta)``: the dual's gradient for the causal model and
            ``l2 = 0``, ~0 at its maximum.
        dual_objective: ``g(theta) = theta . mu_E - E_D[V_theta(s_0)]`` without the regulariser
            (the expected discounted log-likelihood for the causal model; module docstring).
        log_likelihood: the demonstrations' mean discounted log-likelihood ``(1/m) sum_i
            sum_t gamma^t log pi(a_t|s_t)`` (``t < H`` for a horizon), or ``None`` when
            ``mu_E`` was given directly.
        iterations: L-BFGS iterations.
        evaluations: objective evaluations (one soft planning and one occupancy each).
        converged: every component of the gradient at ``weights`` is at most ``gtol`` (or
            L-BFGS-B reported success), and the run did not diverge.
        message: L-BFGS-B's message.
        seconds: wall-clock time of the whole run.
        causal: the maximum causal entropy (True) or the non-causal MaxEnt 2008 model.
        horizon: ``H``, or ``None`` for the discounted infinite horizon.
        l2: the regularisation strength.
        objective_history: the maximised (regularised) objective at every evaluation.
        gradient_norm_history: the Euclidean norm of its gradient at every evaluation; the
            last entry is at the returned ``weights``.
        diverged: ``theta`` grew without bound (the dual has no maximiser: ``mu_E`` on the
            boundary of the achievable set, e.g. an optimal deterministic expert, with
            ``l2 = 0``); detected by the policy's smallest log-probability falling below
            :data:`DIVERGENCE_LOG_PROBABILITY`. ``converged`` is then False.
    """

    weights: np.ndarray
    rewards: np.ndarray
    planning: SoftPlanningResult
    expert_feature_expectations: np.ndarray
    feature_expectations: np.ndarray
    feature_gap: np.ndarray
    dual_objective: float
    log_likelihood: float | None
    iterations: int
    evaluations: int
    converged: bool
    message: str
    seconds: float
    causal: bool
    horizon: int | None
    l2: float
    objective_history: np.ndarray
    gradient_norm_history: np.ndarray
    diverged: bool = False

    def __post_init__(self) -> None:
        k = np.asarray(self.weights).shape
        for name in ("expert_feature_expectations", "feature_expectations", "feature_gap"):
            if np.asarray(getattr(self, name)).shape != k:
                raise ValueError(f"{name} must have the weights' shape {k}")
        if np.asarray(self.objective_history).shape != np.asarray(self.gradient_norm_history).shape:
            raise ValueError("objective_history and gradient_norm_history must align")
        if self.iterations < 0 or self.evaluations < 0 or self.seconds < 0:
            raise ValueError("iterations, evaluations and seconds must be non-negative")
        if self.diverged and self.converged:
            raise ValueError("a diverged run cannot be converged")
        for name in (
            "weights",
            "rewards",
            "expert_feature_expectations",
            "feature_expectations",
            "feature_gap",
            "objective_history",
            "gradient_norm_history",
        ):
            array = np.array(getattr(self, name), dtype=np.float64)
            array.setflags(write=False)
            object.__setattr__(self, name, array)

    @property
    def policy(self) -> TabularPolicy:
        """The learned stationary soft policy (infinite horizon; else use ``policies``)."""
        return self.planning.policy

    @property
    def policies(self) -> tuple[TabularPolicy, ...]:
        """The learned soft policies: one stationary, or ``pi_0 .. pi_{H-1}``."""
        return self.planning.policies

    def __repr__(self) -> str:
        return (
            f"MaxEntResult(causal={self.causal}, horizon={self.horizon}, "
            f"iterations={self.iterations}, converged={self.converged}, "
            f"{'diverged=True, ' if self.diverged else ''}"
            f"gap={float(np.linalg.norm(self.feature_gap)):.3g}, seconds={self.seconds:.3g})"
        )
