"""MWAL: multiplicative weights for apprenticeship learning (Syed & Schapire 2007).

Apprenticeship learning as a zero-sum game: the learner picks a (mixed) policy ``psi``, an
adversary picks reward weights ``w`` on the simplex ``S_k`` (the signs of the features are known:
more of every feature is better), and the learner is paid ``w . (mu(psi) - mu_E)``. Its value is

    ``v* = max_psi min_{w in S_k} w . (mu(psi) - mu_E) = max_psi min_j (mu(psi) - mu_E)_j``.

MWAL plays the adversary with Freund & Schapire's multiplicative weights and the learner with
best responses from any :class:`~apprenticeship.InnerLoop` (exact planning, a replay, deep RL:
the outer loop sees vectors only). Starting from ``W = 1``, for ``t = 1 .. T``:

1. ``w_t = W / sum(W)`` (on the simplex);
2. ``pi_t, mu_t`` = the inner loop's best response to ``R = w_t . phi``;
3. ``W <- W * beta ** X_t`` with ``X_t = ((1 - gamma)(mu_t - mu_E) + 2) / 4`` per feature and
   ``beta = 1 / (1 + sqrt(2 ln k / T))``.

The output is the uniform mixture of ``pi_1 .. pi_T`` (one policy drawn at ``t = 0`` and followed
for the episode). The weights are kept as logarithms (``log W += X log beta``), the same update
without the underflow of ``beta ** (T / 2)`` for long runs.

**Guarantee.** With features in ``[0, 1]`` (so ``(1 - gamma) mu`` in ``[0, 1]^k`` and
``X`` in ``[1/4, 3/4]``), Freund & Schapire's regret bound and the best-response property give,
for every ``w`` on the simplex (every reward with non-negative weights summing to 1),

    ``w . mu(mixture) >= w . mu_E + v* - eps_T - eps_P``,
    ``eps_T = 4 (sqrt(2 ln k / T) + ln k / T) / (1 - gamma)``,

where ``eps_P`` is the inner loop's planning error (:func:`mwal_regret`, :func:`mwal_guarantee`).
Equivalently the achieved worst-case gap ``min_j (mu(mixture) - mu_E)_j >= v* - eps_T - eps_P``.
Since ``v* >= 0`` whenever the expert's own ``mu_E`` is achievable, the mixture is then at most
``eps_T + eps_P`` worse than the expert for every such reward, and *better* by about ``v*`` when
the learner can beat the expert on every feature at once. ``eps_T`` is in the units of ``mu``
(multiply by ``1 - gamma`` for the scaled axis); it shrinks like ``1 / sqrt(T)``, so the default
``T`` for a small ``eps`` is large: in practice the gap usually closes much sooner.

**Margin.** Each :class:`~apprenticeship.IterationRecord` holds ``margin_t = max_j (mu_E -
bar_mu_t)_j``, the largest shortfall against the expert over all simplex rewards of the mixture
``bar_mu_t = mean(mu_1 .. mu_t)`` so far (``mu_0`` at ``t = 0``): the simplex analogue of Abbeel
& Ng's ``t = max_{||w||_2 <= 1} w . (mu_E - mu_bar)``. It is ``minus`` the game value estimate
and is negative when the mixture beats the expert on every feature. ``converged`` means the final
``margin <= eps``, which the theorem implies when ``v* >= 0`` and planning is exact.

**Unknown signs (folding).** With ``fold="complement"`` the game is played on ``2k`` features
``[phi, 1 - phi]``, with ``fold="negate"`` on ``[phi, -phi]``. Folding is done on ``mu`` and ``w``
only: ``mu_folded = [mu, 1 / (1 - gamma) - mu]`` (or ``[mu, -mu]``), and the inner loop is asked
for a best response to the real weights ``w_+ - w_-`` of length ``k``, so its MDP is untouched
(``w_+ . phi + w_- . (1 - phi) = (w_+ - w_-) . phi + sum(w_-)``, and a constant reward does not
change the optimal policy). The folded game's margin is ``max_j |mu_E - bar_mu|_j`` (an
``l_inf`` match) and both folds give identical iterates, since ``X`` depends on differences
only. The result then lives in the folded space: its ``mu_expert``, ``feature_expectations`` and
``weights`` have ``2k`` entries, the first ``k`` being the real ones.

The game's state (the weights, the payoffs, the folding) is :class:`~.mwal_rule.MWALRule`, in
:mod:`.mwal_rule`; this module holds the bound and the functions that run the game.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy.typing as npt

from apprenticeship._validation import (
    as_generator,
    check_gamma,
    check_positive_int,
    check_real,
)
from apprenticeship.algorithms.driver import (
    Checkpoint,
    IterationCallback,
    OuterLoopSteps,
    check_mu_expert,
    iterate_outer_loop,
)
from apprenticeship.algorithms.mwal_rule import (
    COMPLETED,
    IN_PROGRESS,
    RANGE_TOLERANCE,
    Fold,
    MWALRule,
    check_range,
)
from apprenticeship.algorithms.result import ApprenticeshipResult
from apprenticeship.inner_loops.base import InnerLoop
from apprenticeship.type_aliases import SeedLike

__all__ = [
    "COMPLETED",
    "IN_PROGRESS",
    "MAX_MWAL_ROUNDS",
    "RANGE_TOLERANCE",
    "Fold",
    "MWALGuarantee",
    "MWALRule",
    "mwal",
    "mwal_guarantee",
    "mwal_iterations",
    "mwal_regret",
    "mwal_steps",
]


def mwal_regret(n_features: int, gamma: float, n_iterations: int) -> float:
    """MWAL's regret term ``eps_T = 4 (sqrt(2 ln k / T) + ln k / T) / (1 - gamma)``.

    It is Freund & Schapire's average regret ``sqrt(2 ln k / T) + ln k / T`` of multiplicative
    weights with ``beta = 1 / (1 + sqrt(2 ln k / T))``, in the units of ``mu`` (the payoff ``X``
    is ``(1 - gamma) / 4`` times the gap). ``k`` is the number of features of the game (``2k``
    after folding).

    Args:
        n_features: ``k``, at least 1 (one feature gives ``eps_T = 0``: ``w = [1]``).
        gamma: the discount in ``[0, 1)``.
        n_iterations: ``T``, at least 1.

    Example:
        >>> from apprenticeship.algorithms.multiplicative_weights import mwal_regret
        >>> round(mwal_regret(4, 0.9, 1000), 4)
        2.1617
        >>> mwal_regret(1, 0.9, 10)
        0.0
    """
    k = check_positive_int(n_features, "n_features")
    gamma = check_gamma(gamma)
    T = _check_rounds(n_iterations)
    log_k = math.log(k)
    return 4.0 * (math.sqrt(2.0 * log_k / T) + log_k / T) / (1.0 - gamma)


def mwal_iterations(n_features: int, gamma: float, eps: float) -> int:
    """The smallest ``T`` whose regret term :func:`mwal_regret` is at most ``eps``.

    Solving ``sqrt(2) u + u^2 <= eps (1 - gamma) / 4`` for ``u = sqrt(ln k / T)``; about
    ``32 ln k / (eps (1 - gamma))^2`` for small ``eps``. The paper's sufficient (looser) count,
    ``9 ln k / (2 (eps' (1 - gamma))^2)`` with ``eps' = eps / 3`` when estimation, planning and
    representation errors are zero, is about 27% larger.

    Args:
        n_features: ``k`` (``2k`` after folding).
        gamma: the discount in ``[0, 1)``.
        eps: the target regret, positive, in the units of ``mu``.

    Example:
        >>> from apprenticeship.algorithms.multiplicative_weights import (
        ...     mwal_iterations, mwal_regret)
        >>> T = mwal_iterations(4, 0.9, 2.0)
        >>> T, mwal_regret(4, 0.9, T) <= 2.0 < mwal_regret(4, 0.9, T - 1)
        (1164, True)
    """
    k = check_positive_int(n_features, "n_features")
    gamma = check_gamma(gamma)
    eps = _check_eps(eps)
    if k == 1:
        return 1
    c = eps * (1.0 - gamma) / 4.0
    u = (math.sqrt(2.0 + 4.0 * c) - math.sqrt(2.0)) / 2.0
    T = max(1, math.ceil(math.log(k) / (u * u)))
    while T > 1 and mwal_regret(k, gamma, T - 1) <= eps:  # round-off in the closed form
        T -= 1
    while mwal_regret(k, gamma, T) > eps:
        T += 1
    return T


@dataclass(frozen=True)
class MWALGuarantee:
    """What an MWAL run promises, from :func:`mwal_guarantee`.

    For every ``w`` on the simplex: ``w . mu(mixture) >= w . mu_E + v* - regret -
    planning_error``, i.e. ``worst_case_gap >= v* - regret - planning_error``.

    Attributes:
        n_iterations: ``T``, the number of mixed policies.
        n_features: ``k`` of the game (``2k`` after folding).
        gamma: the discount.
        regret: ``eps_T`` of :func:`mwal_regret`, in the units of ``mu``.
        planning_error: the largest ``suboptimality_bound`` the inner loop reported
            (``V*(s) - V^pi(s)`` for its reward), or ``None`` if it reported none (the bound
            then assumes exact best responses). Estimated ``mu`` would add ``2 eps_F`` (paper).
        worst_case_gap: ``min_j (mu(mixture) - mu_E)_j = min_{w in S_k} w . (mu(mixture) -
            mu_E)``; ``>= 0`` when the mixture beats or ties the expert on every feature.
    """

    n_iterations: int
    n_features: int
    gamma: float
    regret: float
    planning_error: float | None
    worst_case_gap: float

    def __post_init__(self) -> None:
        check_positive_int(self.n_iterations, "n_iterations")
        check_positive_int(self.n_features, "n_features")
        check_gamma(self.gamma)
        if not math.isfinite(self.regret) or self.regret < 0:
            raise ValueError(f"regret must be a non-negative number, got {self.regret}")
        if self.planning_error is not None and not (
            math.isfinite(self.planning_error) and self.planning_error >= 0
        ):
            raise ValueError(
                f"planning_error must be a non-negative number or None, got {self.planning_error}"
            )
        if not math.isfinite(self.worst_case_gap):
            raise ValueError(f"worst_case_gap must be finite, got {self.worst_case_gap}")

    @property
    def slack(self) -> float:
        """``regret + planning_error`` (0 for an unreported planning error)."""
        return self.regret + (self.planning_error or 0.0)

    @property
    def game_value_bounds(self) -> tuple[float, float]:
        """``(worst_case_gap, worst_case_gap + slack)``, a bracket of ``v*`` for exact ``mu``.

        It brackets ``v*`` when the ``mu`` are exact: the mixture is one of the policies
        ``v*`` maximises over.
        """
        return self.worst_case_gap, self.worst_case_gap + self.slack

    def holds_for(self, game_value: float, *, atol: float = 1e-9) -> bool:
        """Whether ``worst_case_gap >= game_value - slack`` (e.g. ``v*`` from :func:`lpal`)."""
        return self.worst_case_gap >= game_value - self.slack - atol


def mwal_guarantee(result: ApprenticeshipResult) -> MWALGuarantee:
    """MWAL's guarantee for a finished (or checkpointed) :func:`mwal` result.

    Args:
        result: a result with ``algorithm == "mwal"`` and a known ``gamma``.

    Example:
        >>> import apprenticeship as ap
        >>> from apprenticeship.algorithms.multiplicative_weights import mwal, mwal_guarantee
        >>> inner = ap.ReplayInnerLoop([0.5, 0.5], [[2.0, 1.0], [1.0, 2.0]] * 50)
        >>> result = mwal([1.0, 1.0], inner, n_iterations=100, gamma=0.5)
        >>> guarantee = mwal_guarantee(result)
        >>> round(guarantee.worst_case_gap, 2), round(guarantee.regret, 3)
        (0.5, 0.997)
    """
    if not isinstance(result, ApprenticeshipResult) or result.algorithm != "mwal":
        raise ValueError("mwal_guarantee needs the ApprenticeshipResult of an ap.mwal run")
    if result.gamma is None:
        raise ValueError("the result has no gamma; MWAL's bound is in units of 1 / (1 - gamma)")
    if result.iterations < 1:
        raise ValueError("the result has no MWAL iterations yet (T = 0)")
    bounds = [
        float(record.statistics["suboptimality_bound"])
        for record in result.history[1:]
        if "suboptimality_bound" in record.statistics
    ]
    gap = result.mixture_feature_expectations - result.mu_expert
    return MWALGuarantee(
        n_iterations=result.iterations,
        n_features=int(result.mu_expert.shape[0]),
        gamma=float(result.gamma),
        regret=mwal_regret(int(result.mu_expert.shape[0]), result.gamma, result.iterations),
        planning_error=max(bounds) if bounds else None,
        worst_case_gap=float(gap.min()),
    )


def mwal(
    mu_expert: npt.ArrayLike,
    inner_loop: InnerLoop[Any],
    *,
    eps: float | None = None,
    n_iterations: int | None = None,
    fold: Fold | None = None,
    gamma: float | None = None,
    initial_policy: Any = None,
    seed: SeedLike = None,
    callback: IterationCallback | None = None,
    resume: ApprenticeshipResult | None = None,
    checkpoint: Checkpoint | None = None,
) -> ApprenticeshipResult:
    """Run MWAL against any inner loop (see the module docstring for the algorithm and bound).

    Args:
        mu_expert: ``mu_E`` (length ``k``), with ``(1 - gamma) mu_E`` in ``[0, 1]^k``.
        inner_loop: any :class:`~apprenticeship.InnerLoop`; it is asked for best responses to
            weights on the simplex (or, folded, to real weights with ``||w||_1 <= 1``).
        eps: the target regret ``eps_T`` in the units of ``mu``; ``T`` defaults to
            :func:`mwal_iterations` of it. Also the threshold of ``converged``
            (``margin <= eps``); default :func:`mwal_regret` of the given ``T``.
        n_iterations: ``T``, the number of best responses mixed; give it or ``eps`` (or both).
        fold: ``None`` (feature signs known: more is better), ``"complement"`` for
            ``[phi, 1 - phi]`` or ``"negate"`` for ``[phi, -phi]`` when signs are unknown.
        gamma: the discount; default the inner loop's ``gamma`` attribute. Required.
        initial_policy: ``pi_0``, evaluated for ``history[0]`` only (mixture weight 0); default
            the inner loop's.
        seed: int or ``numpy.random.Generator`` passed on to inner loops that sample.
        callback: called with each iteration's record; returning ``True`` stops the run
            after that iteration (the result a checkpoint of it would hold).
        resume: an interrupted earlier ``mwal`` result on the same ``mu_E`` and fold, continued
            to the same ``T`` (its weights are rebuilt from its ``mu_t``).
        checkpoint: called after every iteration with the result so far (stop reason
            ``"in progress"``; its mixture is uniform over the responses so far).

    Returns:
        An :class:`~apprenticeship.ApprenticeshipResult` with ``algorithm="mwal"``, the simplex
        weights ``w_t`` in ``history[t].weights``, ``mixture_weights = [0, 1/T, ..., 1/T]``
        and ``stop_reason="completed"``. :func:`mwal_guarantee` gives its bound.

    Example:
        >>> import numpy as np
        >>> import apprenticeship as ap
        >>> from apprenticeship.algorithms.multiplicative_weights import mwal
        >>> mdp = ap.gridworld(size=8, macrocell_size=4, gamma=0.9)
        >>> expert = ap.policy_iteration(mdp, [0.7, 0.3, 0.0, 0.0]).policy
        >>> mu_expert = ap.feature_expectations(mdp, expert)
        >>> result = mwal(mu_expert, ap.TabularInnerLoop(mdp), n_iterations=200, seed=0)
        >>> result.iterations, result.stop_reason, round(float(result.mixture_weights.sum()), 12)
        (200, 'completed', 1.0)
        >>> bool(result.margins[-1] < 0.05 * result.margins[0])
        True
    """
    steps = mwal_steps(
        mu_expert,
        inner_loop,
        eps=eps,
        n_iterations=n_iterations,
        fold=fold,
        gamma=gamma,
        initial_policy=initial_policy,
        seed=seed,
        resume=resume,
    )
    result = steps.run(callback=callback, checkpoint=checkpoint)
    if (
        checkpoint is not None
        and resume is not None
        and resume.iterations == steps.rule.last_iteration
    ):
        checkpoint(result)  # nothing was left to run: the last checkpoint is still the result
    return result


def mwal_steps(
    mu_expert: npt.ArrayLike,
    inner_loop: InnerLoop[Any],
    *,
    eps: float | None = None,
    n_iterations: int | None = None,
    fold: Fold | None = None,
    gamma: float | None = None,
    initial_policy: Any = None,
    seed: SeedLike = None,
    resume: ApprenticeshipResult | None = None,
) -> OuterLoopSteps:
    """:func:`mwal` one iteration at a time.

    The same arguments (checked at once) but ``callback`` and ``checkpoint``; returns an
    iterator of its :class:`~apprenticeship.algorithms.driver.IterationStep` s
    (:func:`~apprenticeship.algorithms.driver.iterate_outer_loop`; ``T`` is
    ``steps.rule.last_iteration``).

    Example:
        >>> import apprenticeship as ap
        >>> inner = ap.ReplayInnerLoop([0.5, 0.5], [[2.0, 1.0]] * 3, gamma=0.5)
        >>> steps = mwal_steps([1.0, 1.0], inner, n_iterations=3)
        >>> steps.rule.last_iteration, [step.stop_reason for step in steps]
        (3, [None, None, None, 'completed'])
    """
    expert_raw = check_mu_expert(mu_expert, inner_loop)
    if fold not in (None, "complement", "negate"):
        raise ValueError(f"fold must be None, 'complement' or 'negate', got {fold!r}")
    if gamma is None:
        gamma = inner_loop.gamma
    if gamma is None:
        raise ValueError("MWAL needs the discount: pass gamma=... (the inner loop's gamma is None)")
    gamma = check_gamma(gamma)
    check_range(expert_raw, gamma, "mu_expert")
    n_game = expert_raw.shape[0] * (1 if fold is None else 2)
    T, eps = _rounds_and_eps(n_game, gamma, n_iterations, eps)
    return iterate_outer_loop(
        MWALRule(expert_raw, gamma=gamma, fold=fold, n_iterations=T, eps=eps),
        inner_loop,
        rng=as_generator(seed),
        gamma=gamma,
        initial_policy=initial_policy,
        resume=resume,
    )


def _rounds_and_eps(
    n_game: int, gamma: float, n_iterations: int | None, eps: float | None
) -> tuple[int, float]:
    """``T`` and ``eps`` of a run from those given (see :func:`mwal`)."""
    if n_iterations is None:
        if eps is None:
            raise ValueError(
                "give n_iterations (T) or eps (the target regret, from which T follows)"
            )
        eps = _check_eps(eps)
        return mwal_iterations(n_game, gamma, eps), eps
    T = _check_rounds(n_iterations)
    return T, mwal_regret(n_game, gamma, T) if eps is None else _check_eps(eps)


#: The most rounds MWAL plays (each calls the inner loop once).
MAX_MWAL_ROUNDS = 10**9


def _check_rounds(n_iterations: object) -> int:
    """``T`` in ``[1, MAX_MWAL_ROUNDS]``."""
    T = check_positive_int(n_iterations, "n_iterations")
    if T > MAX_MWAL_ROUNDS:
        raise ValueError(
            f"n_iterations must be at most {MAX_MWAL_ROUNDS:,} (one best response each), got a "
            f"{len(str(T))}-digit number"
        )
    return T


def _check_eps(eps: float) -> float:
    wording = "a positive number (the regret in units of mu)"
    return check_real(eps, "eps", minimum=0, strict=True, wording=wording)
