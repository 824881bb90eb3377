"""Maximum entropy IRL (Ziebart et al. 2008) and maximum causal entropy IRL (Ziebart 2010).

The reward is linear in the MDP's state features, ``r_theta = Phi theta``. The learner maximises
the dual

    ``g(theta) = theta . mu_E - E_{s_0 ~ D}[V_theta(s_0)] - (l2 / 2) ||theta||^2``

with ``V_theta`` the soft value of :mod:`apprenticeship.planning.soft` (infinite horizon, or
``V_0`` of horizon ``H`` with the matching finite-horizon ``mu_E = E[sum_{t<H} gamma^t
phi(s_t)]``). ``E_D[V_theta]`` is convex in ``theta`` (a maximum of affine functions in the
causal case; a composition of convex non-decreasing log-sum-exps in the non-causal one), so
``g`` is concave and L-BFGS finds its maximum when one exists.

**Gradient.** By the envelope theorem ``grad E_D[V_theta] = mu(pi_theta)``, the discounted
feature expectations of the soft-optimal policy, so ``grad g = mu_E - mu(pi_theta) - l2 theta``.
Causal: ``mu(pi_theta)`` is exact, ``Phi^T d`` with the occupancy ``d`` from one sparse solve
(infinite horizon) or an ``H``-step forward pass. Non-causal: differentiating the optimistic
backup puts the tilted dynamics ``P(s2|s,a) exp V(s2) / sum P exp V`` in place of ``P``, and that
is the gradient used (so the line search sees a consistent objective); at the optimum the
*tilted* feature expectations match ``mu_E``. Ziebart et al.'s (2008) forward pass uses ``P``,
which is not the gradient of this objective under stochastic dynamics; under deterministic
dynamics the tilted and true dynamics coincide, and so do the causal and non-causal models.
The result reports the learned policy's feature expectations under the true ``P``.

With ``gamma < 1`` the non-causal backup is the usual discounted variant of the 2008 model; only
at ``gamma = 1`` (not allowed here) is ``V`` the log-partition function of a distribution over
trajectories.

**Log-likelihood (causal).** By definition of the soft policy, ``log pi_theta(a|s) =
Q_theta(s, a) - V_theta(s) = theta . phi(s) + gamma E_{s2 ~ P(.|s,a)} V_theta(s2) -
V_theta(s)``. Summing ``gamma^t log pi_theta(a_t | s_t)`` along a trajectory telescopes:

    ``sum_{t<T} gamma^t log pi_theta(a_t|s_t) = theta . sum_{t<T} gamma^t phi(s_t)
    - V_theta(s_0) + gamma^T V_theta(s_T) + sum_{t<T} gamma^(t+1) eps_t``,

with ``eps_t = E_{s2 ~ P(.|s_t,a_t)} V_theta(s2) - V_theta(s_{t+1})``. (Finite horizon:
``pi_t``, ``V_t`` and ``T = H``, and the ``gamma^H V_H`` term is 0.) Hence:

* ``eps_t`` has mean zero given ``(s_t, a_t)`` whenever the demonstrator acts in this MDP, so
  for *any* expert policy started from ``D`` the expected discounted log-likelihood equals
  ``g(theta)`` exactly, with ``mu_E`` the expert's expected feature expectations (``l2 = 0``;
  infinite horizon as ``T -> inf``, or ``T = H``). The two are the same function of
  ``theta``, so they have the same maximiser; there is no additive constant. A constant
  appears only if the likelihood also counts the ``theta``-free dynamics terms
  ``log D(s_0) + sum_t log P(s_{t+1}|s_t,a_t)``.
* Under deterministic dynamics ``eps_t = 0``, so for ``m`` demonstrations the empirical mean
  ``L(theta) = (1/m) sum_i sum_{t<T_i} gamma^t log pi_theta(a_t^i|s_t^i)`` equals
  ``theta . mu_E - (1/m) sum_i V_theta(s_0^i)`` exactly for horizon ``H``, and up to the tail
  ``(1/m) sum_i gamma^(T_i) (V_theta(s_T^i) - theta . phi(s_T^i))`` for the infinite horizon
  (``mu_E`` here counts ``T_i + 1`` observations, as
  :func:`apprenticeship.empirical_feature_expectations` does). It differs from ``g`` (with
  the same empirical ``mu_E``) through the start states only: ``E_D V_theta`` against their
  empirical mean, a ``theta``-dependent difference that vanishes when ``D`` is a point mass or
  the demonstrations' start states follow ``D`` exactly.
* With stochastic dynamics the sample ``L(theta)`` adds the zero-mean noise ``sum gamma^(t+1)
  eps_t``. For the non-causal policy, Jensen's inequality (``log E exp V >= E V``) makes the
  expected log-likelihood at least ``g(theta)``, with equality under deterministic dynamics.

:func:`maxent_irl` reports ``g`` (``dual_objective``) and, given demonstrations, ``L(theta)``
(``log_likelihood``, with the learned time-indexed policy for a finite horizon).

**Existence and divergence.** If ``mu_E`` lies on the boundary of the achievable feature
expectations (e.g. from a deterministic optimal expert) the supremum of ``g`` is approached only
as ``||theta|| -> inf``: L-BFGS then drives ``theta`` up with ever more deterministic policies
until the gradient vanishes in round-off, and its "convergence" says nothing about ``theta``. Any
``l2 > 0`` makes the maximiser exist (``||theta|| <= ||mu_E - mu|| / l2``). :func:`maxent_irl`
with ``l2 = 0`` reports such a run as ``diverged=True`` (and ``converged=False``) and warns
(:class:`MaxEntDivergenceWarning`): the learned soft policy then gives some action a probability
below ``exp(DIVERGENCE_LOG_PROBABILITY)`` (about ``5e-32``, the square of float64's relative
precision): no ``mu_E`` known to float64 precision can ask for so small a probability, since it
changes ``mu`` by far less than round-off, so ``theta`` is no longer determined by the data.
The policy of such a run is still a usable near-deterministic policy; its ``weights`` are not a
maximiser. With ``l2 > 0`` the test is not made: the maximiser exists, and at large value
scales (absorbing states, ``gamma`` near 1) its policy can legitimately give actions
probabilities far below that threshold. The default ``l2 = 0`` is kept, because every documented
example (soft or sampled experts, whose ``mu_E`` lies inside the achievable set) converges with
it and a positive default would move their answers by ``l2 theta``; pass e.g. ``l2=1e-3`` for
optimal experts.

This module runs the L-BFGS fit; its inputs are checked in :mod:`.maxent_inputs`, the dual is
evaluated in :mod:`.maxent_objective` and the result is :mod:`.maxent_result`'s.
"""

from __future__ import annotations

import time
import warnings
from collections.abc import Callable

import numpy as np
import numpy.typing as npt
from scipy.optimize import OptimizeResult, minimize

from apprenticeship._validation import (
    as_float_vector,
    callback_stops,
    check_real,
)
from apprenticeship.data.demonstrations import Demonstrations
from apprenticeship.errors import MaxEntDivergenceWarning, MaxEntShiftWarning
from apprenticeship.irl.maxent_inputs import (
    GRADIENT_RELATIVE_TOLERANCE,
    checked_horizon,
    checked_options,
    expert_and_start,
    matchable_part,
)
from apprenticeship.irl.maxent_objective import (
    PLANNING_RELATIVE_TOLERANCE,
    MaxEntDual,
    SoftPlannerName,
    discounted_log_likelihood,
    soft_feature_expectations,
    start_values,
)
from apprenticeship.irl.maxent_result import MaxEntIterate, MaxEntResult
from apprenticeship.planning.soft import SoftPlanningResult
from apprenticeship.tabular.mdp import FeatureWeights, TabularMDP

#: The former name of :data:`~apprenticeship.irl.maxent_objective.SoftPlannerName`, kept
#: importable.
Planner = SoftPlannerName

__all__ = [
    "DIVERGENCE_LOG_PROBABILITY",
    "FTOL",
    "GRADIENT_RELATIVE_TOLERANCE",
    "LBFGS_MEMORY",
    "PLANNING_RELATIVE_TOLERANCE",
    "MaxEntCallback",
    "MaxEntDivergenceWarning",
    "MaxEntIterate",
    "MaxEntResult",
    "MaxEntShiftWarning",
    "Planner",
    "SoftPlannerName",
    "maxent_dual",
    "maxent_irl",
]

#: L-BFGS-B's relative function-decrease tolerance: tiny, so ``gtol`` decides convergence.
FTOL = 1e-15

#: Called after every L-BFGS iteration of :func:`maxent_irl`; ``True`` stops the run.
MaxEntCallback = Callable[[MaxEntIterate], bool | None]

#: L-BFGS-B's memory (``maxcor``, curvature pairs kept): the dual has as many dimensions as
#: features, and a memory that covers the gridworlds' 64 macrocells lets the inverse-Hessian
#: model span them. scipy's default of 10 takes 70 % more evaluations to the same optimum on
#: the 128 x 128 gridworld (88 against 53 with 100 demonstrations and ``l2=0.1``).
LBFGS_MEMORY = 64

#: A run has diverged when its soft policy gives an action a log-probability below this:
#: ``2 log(float64 eps)``, about ``-72`` (probability ``5e-32``); see the module docstring.
DIVERGENCE_LOG_PROBABILITY = 2.0 * float(np.log(np.finfo(np.float64).eps))


# Over 80 lines: its docstring is some fifty (the model, every option); the body is under fifty.
def maxent_irl(
    mdp: TabularMDP,
    expert: Demonstrations | npt.ArrayLike,
    *,
    causal: bool = True,
    horizon: int | None = None,
    l2: float = 0.0,
    initial_weights: npt.ArrayLike | None = None,
    max_iterations: int = 500,
    gtol: float | None = None,
    planner: SoftPlannerName = "auto",
    planning_tol: float | None = None,
    callback: MaxEntCallback | None = None,
) -> MaxEntResult:
    """Maximum (causal) entropy IRL: maximise the concave dual ``g`` by L-BFGS-B.

    See the module docstring for the objective, its exact gradient and its relation to the
    demonstrations' log-likelihood.

    Args:
        mdp: the model (its features ``Phi``, ``D`` and ``gamma`` define ``r``, ``g`` and ``mu``).
        expert: :class:`Demonstrations` (state-index observations, integer actions; ``mu_E`` is
            :func:`apprenticeship.empirical_feature_expectations` with the MDP's ``gamma``, over
            the first ``H`` observations of each trajectory for ``horizon=H``), or ``mu_E`` itself,
            shape ``(k,)``, over the same steps as the model (``t >= 0``, or ``t < H``).
        causal: maximum causal entropy (Ziebart 2010; default) or the non-causal MaxEnt model
            (Ziebart et al. 2008).
        horizon: ``H`` for time-indexed soft policies and the finite-horizon ``mu_E``, or
            ``None`` (default) for the discounted infinite horizon.
        l2: strength of the ``(l2 / 2) ||theta||^2`` penalty (default 0).
        initial_weights: ``theta`` to start from (default 0: the uniform policy).
        max_iterations: cap on L-BFGS iterations.
        gtol: L-BFGS-B stops once every gradient component is at most ``gtol`` (default
            ``1e-8 sum_t gamma^t``, relative to the largest possible ``mu`` component: ``1e-6``
            at ``gamma = 0.99``). Round-off in ``g`` limits how far below that one can go.
        planner: infinite horizon only: ``"policy_iteration"`` (Newton, the ``"auto"`` choice)
            or ``"value_iteration"``, both warm-started from the previous evaluation's values
            (Newton also from its last LU factor).
        planning_tol: the soft planner's ``tol`` (default: ``1e-12`` times the largest soft
            value, so the gradient is exact to far below ``gtol``).
        callback: called after every L-BFGS iteration with its :class:`MaxEntIterate`;
            returning ``True`` stops the run there (the result then holds that iterate's
            ``theta``, ``converged`` only if its gradient meets ``gtol``). It observes without
            changing the run: the iterates are those of a run without it.

    Example:
        >>> import numpy as np
        >>> import apprenticeship as ap
        >>> from apprenticeship.irl.maxent import maxent_irl
        >>> from apprenticeship.planning.soft import soft_policy_iteration
        >>> mdp = ap.random_mdp(20, 3, 4, seed=0)
        >>> expert = soft_policy_iteration(mdp, [2.0, -1.0, 0.5, 0.0]).policy
        >>> mu_expert = ap.feature_expectations(mdp, expert)
        >>> result = maxent_irl(mdp, mu_expert)
        >>> result.converged, bool(np.abs(result.feature_gap).max() < 1e-6)
        (True, True)
        >>> seen = []  # a callback that keeps every iterate and stops after the third
        >>> stop_at_3 = lambda iterate: seen.append(iterate) or len(seen) == 3
        >>> stopped = maxent_irl(mdp, mu_expert, callback=stop_at_3)
        >>> stopped.iterations, bool((stopped.weights == seen[-1].weights).all())
        (3, True)
    """
    start = time.perf_counter()
    causal, horizon, l2, max_iterations, gtol, planning_tol = checked_options(
        mdp, causal, horizon, l2, max_iterations, gtol, planner, planning_tol
    )
    demonstrations, mu_expert, theta0 = expert_and_start(mdp, expert, horizon, initial_weights)
    project = matchable_part(mdp, mu_expert, horizon, l2, gtol)
    dual = MaxEntDual(mdp, mu_expert, causal, horizon, l2, planner, planning_tol)
    watcher = _IterationWatcher(dual, callback, start)

    def objective(theta: np.ndarray) -> tuple[float, np.ndarray]:
        # theta stays orthogonal to what project removes: it starts there and moves along
        # projected gradients only.
        value, gradient = dual.negative(theta)
        return value, project(gradient)

    optimum = minimize(
        objective,
        project(theta0),
        jac=True,
        method="L-BFGS-B",
        options={"maxiter": max_iterations, "gtol": gtol, "ftol": FTOL, "maxcor": LBFGS_MEMORY},
        callback=watcher,
    )
    theta = np.asarray(optimum.x, dtype=np.float64)
    planning, _, gradient = dual.evaluate(theta)
    gradient = project(gradient)
    diverged = _diverged(planning, theta, l2)
    feature_expectations = soft_feature_expectations(mdp, dual.occupancy(planning), planning)
    log_likelihood = (
        None
        if demonstrations is None
        else discounted_log_likelihood(demonstrations, planning, mdp.gamma)
    )
    return MaxEntResult(
        weights=theta,
        rewards=mdp.resolve_reward(FeatureWeights(theta)),  # (S,), or (S, A) if phi(s, a)
        planning=planning,
        expert_feature_expectations=mu_expert,
        feature_expectations=feature_expectations,
        feature_gap=mu_expert - feature_expectations,
        dual_objective=float(theta @ mu_expert - mdp.initial @ start_values(planning)),
        log_likelihood=log_likelihood,
        iterations=int(optimum.nit),
        evaluations=len(dual.objectives),
        # A line search may stop on round-off at a point that meets the criterion anyway.
        converged=not diverged and (bool(optimum.success) or float(np.abs(gradient).max()) <= gtol),
        message=(
            f"stopped by the callback at iteration {watcher.iterations}"
            if watcher.stopped
            else str(optimum.message)
        ),
        seconds=time.perf_counter() - start,
        causal=causal,
        horizon=horizon,
        l2=l2,
        objective_history=np.array(dual.objectives),
        gradient_norm_history=np.array(dual.gradient_norms),
        diverged=diverged,
    )


def maxent_dual(
    mdp: TabularMDP,
    mu_expert: npt.ArrayLike,
    weights: npt.ArrayLike,
    *,
    causal: bool = True,
    horizon: int | None = None,
    l2: float = 0.0,
    planning_tol: float | None = None,
) -> tuple[float, np.ndarray]:
    """The dual ``g(theta)`` that :func:`maxent_irl` maximises, and its exact gradient.

    Args:
        mdp: the model.
        mu_expert: ``mu_E``, shape ``(k,)`` (finite-horizon for ``horizon=H``).
        weights: ``theta``, shape ``(k,)``.
        causal: the causal (default) or non-causal model.
        horizon: ``H``, or ``None`` for the infinite horizon.
        l2: the penalty ``(l2 / 2) ||theta||^2`` subtracted from ``g``.
        planning_tol: as for :func:`maxent_irl`.

    Example:
        >>> import numpy as np
        >>> import apprenticeship as ap
        >>> from apprenticeship.irl.maxent import maxent_dual
        >>> mdp = ap.random_mdp(10, 2, 3, seed=1)
        >>> value, gradient = maxent_dual(mdp, np.ones(3), np.zeros(3))
        >>> bool(np.isclose(value, -np.log(2) / (1 - mdp.gamma))), gradient.shape  # theta = 0
        (True, (3,))
    """
    horizon = checked_horizon(mdp, horizon)
    mu = as_float_vector(mu_expert, "expert feature expectations mu_E", mdp.n_features)
    theta = as_float_vector(weights, "weights theta", mdp.n_features)
    tolerance = (
        None
        if planning_tol is None
        else check_real(planning_tol, "planning_tol", minimum=0, strict=True)
    )
    dual = MaxEntDual(
        mdp, mu, bool(causal), horizon, check_real(l2, "l2", minimum=0), "auto", tolerance
    )
    _, value, gradient = dual.evaluate(theta)
    return value, gradient


# ---------------------------------------------------------------------- internals
class _IterationWatcher:
    """L-BFGS-B's callback: show each iterate, and stop when asked or on divergence.

    Each iterate goes to the caller's callback; it stops (by scipy's ``StopIteration``) when
    that asks to or once the policy shows divergence (no point in going on, and ``theta`` would
    otherwise grow until the planners overflow).
    """

    def __init__(self, dual: MaxEntDual, callback: MaxEntCallback | None, start: float) -> None:
        self.dual = dual
        self.callback = callback
        self.start = start
        self.iterations = 0
        self.stopped = False

    def __call__(self, intermediate_result: OptimizeResult) -> None:
        theta = np.asarray(intermediate_result.x, dtype=np.float64)
        planning, value, gradient = self.dual.evaluate(theta)  # the cached last evaluation
        self.iterations += 1
        if self.callback is not None:
            iterate = MaxEntIterate(
                iteration=self.iterations,
                weights=theta,
                objective=value,
                gradient=gradient,
                planning=planning,
                evaluations=len(self.dual.objectives),
                seconds=time.perf_counter() - self.start,
            )
            if callback_stops(self.callback(iterate)):
                self.stopped = True
                raise StopIteration
        if self.dual.l2 == 0 and (
            float(planning.log_probabilities.min()) < DIVERGENCE_LOG_PROBABILITY
        ):
            raise StopIteration


def _diverged(planning: SoftPlanningResult, theta: np.ndarray, l2: float) -> bool:
    """Whether ``theta`` ran off to infinity; warns if so.

    See the module docstring; never with ``l2 > 0``.
    """
    smallest = float(planning.log_probabilities.min())
    if l2 > 0 or smallest >= DIVERGENCE_LOG_PROBABILITY:
        return False
    warnings.warn(
        MaxEntDivergenceWarning(
            f"maxent_irl diverged: ||theta|| = {float(np.linalg.norm(theta)):.3g} and the "
            f"learned policy gives an action probability exp({smallest:.3g}), so mu_E lies on "
            "the boundary of the achievable feature expectations (e.g. an optimal deterministic "
            f"expert) and the dual has no maximiser with l2 = {l2:g}; pass l2 > 0 (e.g. "
            "l2=1e-3) for weights that mean something (the policy is still usable)"
        ),
        stacklevel=3,
    )
    return True
