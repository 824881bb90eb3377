"""Exact planning for known tabular models: the forward-RL inner loop of apprenticeship learning.

Rewards may depend on the state, ``R(s)``, or on the state and action, ``R(s, a)`` (state-action
rewards, or weights on state-action features): anything :meth:`TabularMDP.reward_table` accepts.
The Bellman backup is ``Q(s, a) = R(s, a) + gamma sum_s2 P(s2 | s, a) V(s2)`` and evaluating a
policy uses ``R_pi(s) = sum_a pi(a | s) R(s, a)`` (:meth:`TabularMDP.policy_rewards`). A reward
that depends on the state only is kept as an ``(S,)`` vector throughout, so that case costs
nothing extra.

One loop serves three classical planners (Puterman, *Markov Decision Processes*, ch. 6):

* value iteration: ``V <- T V`` (:func:`value_iteration`);
* modified policy iteration: greedy step, then ``m`` sweeps ``V <- R + gamma P_pi V``
  (:func:`policy_iteration` with ``evaluation_sweeps=m``), the fastest on large MDPs;
* Howard's policy iteration: greedy step, then an exact linear solve for ``V^pi``
  (:func:`policy_iteration`, the default).

**Stopping** (the rule of :mod:`apprenticeship.planning.tolerance`, shared with the soft
planners). Value iteration and modified policy iteration stop when the span of the Bellman
residual ``sp(T V - V) = max(T V - V) - min(T V - V)`` falls to ``tol (1 - gamma) / gamma``. By
the MacQueen bounds, ``T V + gamma/(1-gamma) min(T V - V) <= V^greedy <= V* <= T V +
gamma/(1-gamma) max(T V - V)``, so the greedy policy is then ``tol``-optimal in every state, and
the returned values (``T V`` shifted to the middle of the bounds) are within ``tol / 2`` of ``V*``.
Howard's policy iteration stops when the greedy policy no longer changes, which makes it optimal.
The default ``tol`` is ``1e-6 * max|R| / (1 - gamma)``: one part per million of the largest value
any policy can have.

**Ties.** Each greedy step of (modified) policy iteration keeps the current action of a state
(the previous step's, or ``initial_policy``'s) whenever its Q-value is within ``tie_tolerance``
of the best; otherwise it takes the lowest-index action within ``tie_tolerance`` of the best. An
action therefore changes only when the change improves its Q-value by more than the tolerance,
so policy iteration cannot cycle between tied actions (the failure of pymdptoolbox's policy
iteration on symmetric grids). Value iteration needs greedy actions only once: its policy is the
greedy policy of its last Q by the same rule, with ``initial_policy``'s actions (if given) as the
current ones. The default tolerance is ``1e-12 * max|R| / (1 - gamma)`` plus the evaluation
error, negligible against ``tol``.

**Cost per iteration.** A backup is one pass of the sparse kernel into a ``Q`` buffer that starts
as the reward (``Q = R + P (gamma V)``), the row maximum, and ``T V - V`` for the span; value
iteration adds nothing else. Modified policy iteration's sweeps ``V <- R_pi + gamma P_pi V`` are
one kernel pass each over ``gamma P_pi``
(:class:`apprenticeship.tabular.transitions.ScaledPolicyMatrix`, rewritten only where the greedy
step changed an action).

**Warm starts.** When the reward changes a little, as between apprenticeship iterations, pass
the previous solution's ``policy`` as ``initial_policy``: it is evaluated exactly under the *new*
reward to give ``V_0``, so only the states whose best action changed still need work (on the
128 x 128 gridworld this halves the re-planning time of modified policy iteration). Passing
``initial_values`` (e.g. the previous ``values``) instead also helps, but less: value errors
only shrink geometrically, at rate ``gamma``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt
import scipy.sparse as sp

from apprenticeship._linear import SolveMethod, add_product, solve_discounted
from apprenticeship._validation import as_float_vector, check_positive_int, check_real
from apprenticeship.planning.tolerance import (
    DEFAULT_RELATIVE_TOLERANCE,
    EVALUATION_RELATIVE_TOLERANCE,
    MacQueenBounds,
    default_tolerance,
    value_scale,
)
from apprenticeship.tabular.mdp import RewardLike, TabularMDP
from apprenticeship.tabular.policies import MixturePolicy, Policy, TabularPolicy
from apprenticeship.tabular.rewards import explicit_reward
from apprenticeship.tabular.transitions import ScaledPolicyMatrix
from apprenticeship.type_aliases import PlanningCallback

__all__ = [
    "DEFAULT_RELATIVE_TOLERANCE",
    "EVALUATION_RELATIVE_TOLERANCE",
    "PlanningCallback",
    "PlanningResult",
    "policy_iteration",
    "policy_values",
    "value_iteration",
    "value_scale",
]


@dataclass(frozen=True, repr=False)
class PlanningResult:
    """What a planner returns.

    Attributes:
        values: ``V``, shape ``(S,)``: ``V*`` within ``suboptimality_bound / 2`` (value and
            modified policy iteration) or exactly ``V^policy`` (Howard's policy iteration).
        q_values: ``Q(s, a) = R(s, a) + gamma sum_s2 P(s2|s,a) V(s2)``, shape ``(S, A)``.
        policy: the deterministic greedy policy, tie-broken as documented in this module.
        iterations: greedy (improvement) steps taken.
        residual: ``max |T V - V|`` at the last step (the Bellman residual, sup norm).
        suboptimality_bound: ``gamma / (1 - gamma) * sp(T V - V)``, bounding
            ``V*(s) - V^policy(s)`` for every state (up to the tie tolerance).
        converged: whether the stopping rule was met within ``max_iterations``.
        method: ``"value_iteration"``, ``"modified_policy_iteration"`` or ``"policy_iteration"``.
        evaluation_sweeps: total partial-evaluation sweeps (modified policy iteration) or
            linear solves (policy iteration).
    """

    values: np.ndarray
    q_values: np.ndarray
    policy: TabularPolicy
    iterations: int
    residual: float
    suboptimality_bound: float
    converged: bool
    method: str
    evaluation_sweeps: int = field(default=0)

    def __repr__(self) -> str:
        return (
            f"PlanningResult(method={self.method!r}, iterations={self.iterations}, "
            f"converged={self.converged}, residual={self.residual:.3g}, "
            f"suboptimality_bound={self.suboptimality_bound:.3g})"
        )


def value_iteration(
    mdp: TabularMDP,
    reward: RewardLike,
    *,
    tol: float | None = None,
    max_iterations: int = 100_000,
    initial_values: npt.ArrayLike | None = None,
    initial_policy: TabularPolicy | None = None,
    tie_tolerance: float | None = None,
    callback: PlanningCallback | None = None,
) -> PlanningResult:
    """Value iteration with span-based stopping (see the module docstring for the guarantee).

    Args:
        mdp: the model.
        reward: state rewards ``(S,)``, state-action rewards ``(S, A)`` or feature weights
            ``(k,)`` meaning ``R = Phi w`` (``R(s, a) = phi(s, a) . w`` with state-action
            features): any form :meth:`TabularMDP.reward_table` accepts.
        tol: the greedy policy is ``tol``-optimal on return (default: relative ``1e-6``).
        max_iterations: cap on Bellman backups; ``converged`` is False if it is reached.
        initial_values: warm start ``V_0`` (default 0, or ``V^initial_policy``).
        initial_policy: warm start policy, used for tie-breaking and, without
            ``initial_values``, evaluated exactly to give ``V_0``.
        tie_tolerance: see the module docstring.
        callback: called as ``callback(iteration, suboptimality_bound)`` after each backup.

    Returns:
        The :class:`PlanningResult`.

    Example:
        >>> import apprenticeship as ap
        >>> mdp = ap.gridworld(size=8, macrocell_size=4)
        >>> result = ap.value_iteration(mdp, [1.0, 0.0, 0.0, 0.0])
        >>> result.converged, result.policy.probabilities.shape
        (True, (64, 4))
        >>> table = mdp.reward_table([1.0, 0.0, 0.0, 0.0])  # the same reward as R(s, a)
        >>> ap.value_iteration(mdp, table).policy == result.policy
        True
    """
    options = _Options(tol, max_iterations, initial_values, initial_policy, tie_tolerance, callback)
    return _plan(mdp, reward, 0, options)


def policy_iteration(
    mdp: TabularMDP,
    reward: RewardLike,
    *,
    evaluation_sweeps: int | None = None,
    tol: float | None = None,
    max_iterations: int = 10_000,
    initial_policy: TabularPolicy | None = None,
    initial_values: npt.ArrayLike | None = None,
    tie_tolerance: float | None = None,
    callback: PlanningCallback | None = None,
) -> PlanningResult:
    """Howard's policy iteration, or modified policy iteration with ``evaluation_sweeps=m``.

    With ``evaluation_sweeps=None`` (default) each policy is evaluated exactly by a sparse linear
    solve and iteration stops when the policy is stable: the result is optimal. With an integer
    ``m >= 1`` each policy is evaluated by ``m`` sweeps of ``V <- R + gamma P_pi V`` and the
    value-iteration stopping rule applies (``tol``-optimal); on large MDPs (10^5+ states) this is
    the fastest planner here (``m = 20`` is a good default).

    Args:
        mdp: the model.
        reward: any form :meth:`TabularMDP.reward_table` accepts (see :func:`value_iteration`).
        evaluation_sweeps: ``None`` for Howard's exact evaluation, else sweeps per policy.
        tol: the greedy policy is ``tol``-optimal on return (modified policy iteration).
        max_iterations: cap on greedy steps; ``converged`` is False if it is reached.
        initial_policy: warm start policy, evaluated exactly under the new reward.
        initial_values: warm start ``V_0`` (modified policy iteration only).
        tie_tolerance: see the module docstring.
        callback: called as ``callback(iteration, suboptimality_bound)`` after each step.

    Returns:
        The :class:`PlanningResult`.

    Example:
        >>> import apprenticeship as ap
        >>> mdp = ap.random_mdp(50, 3, 4, seed=0)
        >>> exact = ap.policy_iteration(mdp, [1.0, 0.0, 0.5, 0.0])
        >>> fast = ap.policy_iteration(mdp, [1.0, 0.0, 0.5, 0.0], evaluation_sweeps=20)
        >>> bool(abs(exact.values - fast.values).max() < fast.suboptimality_bound)
        True
    """
    if evaluation_sweeps is not None:
        evaluation_sweeps = check_positive_int(evaluation_sweeps, "evaluation_sweeps")
    options = _Options(tol, max_iterations, initial_values, initial_policy, tie_tolerance, callback)
    return _plan(mdp, reward, evaluation_sweeps, options)


def policy_values(
    mdp: TabularMDP,
    policy: Policy,
    reward: RewardLike,
    *,
    tol: float | None = None,
    method: SolveMethod = "auto",
) -> np.ndarray:
    """Exact policy evaluation: ``V^pi = (I - gamma P_pi)^-1 R_pi``, shape ``(S,)``.

    ``R_pi(s) = sum_a pi(a | s) R(s, a)`` (just ``R(s)`` for a reward of the state only). For a
    :class:`MixturePolicy` (one component drawn per episode) this is ``sum_i lambda_i V^{pi_i}``.

    Args:
        mdp: the model.
        policy: a :class:`TabularPolicy` or :class:`MixturePolicy`.
        reward: any form :meth:`TabularMDP.reward_table` accepts.
        tol: bounds the sup-norm error when the iterative solver is used (default:
            ``1e-12 * max|R| / (1 - gamma)``).
        method: the linear solver, ``"auto"``, ``"direct"``, ``"iterative"`` or ``"pardiso"``.

    Returns:
        ``V^pi``, shape ``(S,)``.

    Example:
        >>> import numpy as np
        >>> import apprenticeship as ap
        >>> mdp = ap.TabularMDP(np.full((2, 2, 2), 0.5), np.eye(2), [1.0, 0.0], 0.5)
        >>> policy = ap.TabularPolicy.deterministic([1, 1], n_actions=2)
        >>> ap.policy_values(mdp, policy, np.array([[0.0, 1.0], [0.0, 1.0]]))
        array([2., 2.])
    """
    rewards = mdp.resolve_reward(reward)
    if isinstance(policy, MixturePolicy):
        explicit = explicit_reward(rewards)
        return policy.expectation(
            lambda pi: policy_values(mdp, pi, explicit, tol=tol, method=method)
        )
    if tol is None:
        tol = EVALUATION_RELATIVE_TOLERANCE * value_scale(rewards, mdp.gamma)
    matrix = mdp.policy_transition_matrix(policy)
    policy_reward = mdp.policy_rewards(policy, explicit_reward(rewards))
    return solve_discounted(matrix, policy_reward, mdp.gamma, tol=tol, method=method).x


def _row_max(q_values: np.ndarray, out: np.ndarray) -> np.ndarray:
    """``q_values.max(axis=1)`` for an ``(S, A)`` array into ``out``, column by column.

    NumPy's reduction along a short inner axis is much slower than ``A - 1`` element-wise
    maxima of the columns; this is the hot spot of every Bellman backup.
    """
    np.copyto(out, q_values[:, 0])
    for action in range(1, q_values.shape[1]):
        np.maximum(out, q_values[:, action], out=out)
    return out


class _Greedy:
    """Tie-broken greedy steps: keep the current action within the tolerance, else lowest index.

    The lowest-index search runs only on the states whose current action fell out of the
    tolerance, usually few once the values settle. Index buffers are allocated once per run.
    """

    def __init__(self, n_states: int, n_actions: int, tie_tolerance: float) -> None:
        self.tie_tolerance = tie_tolerance
        self._first_entries = np.arange(n_states, dtype=np.int64) * n_actions
        self._entries = np.empty(n_states, dtype=np.int64)
        self._current_q = np.empty(n_states)
        self._threshold = np.empty(n_states)

    def step(
        self, q_values: np.ndarray, best: np.ndarray, current: np.ndarray | None
    ) -> tuple[np.ndarray, np.ndarray | None]:
        """The greedy actions, and the states whose action differs from ``current``.

        The states are None without ``current`` (every state is new). ``current`` itself is
        returned unchanged when no state moves.
        """
        threshold = np.subtract(best, self.tie_tolerance, out=self._threshold)
        if current is None:
            return _lowest_within(q_values, threshold), None
        np.add(self._first_entries, current, out=self._entries)
        q_values.ravel().take(self._entries, out=self._current_q)
        moved = np.flatnonzero(self._current_q < threshold)
        if moved.size == 0:
            return current, moved
        actions = current.copy()
        actions[moved] = _lowest_within(q_values[moved], threshold[moved])
        return actions, moved


def _backup(
    transitions: sp.csr_matrix,
    values: np.ndarray,
    flat_rewards: np.ndarray,
    gamma: float,
    scaled_values: np.ndarray,
    q_values: np.ndarray,
) -> np.ndarray:
    """``Q = R + P (gamma V)`` into ``q_values`` (``(S, A)``): one kernel pass from ``R``.

    ``flat_rewards`` is ``R(s, a)`` in the state-major order of ``Q``'s entries (a contiguous
    copy: broadcasting an ``(S,)`` reward into ``Q`` costs several times more than the copy).
    """
    np.multiply(values, gamma, out=scaled_values)
    flat_q = q_values.reshape(-1)
    np.copyto(flat_q, flat_rewards)
    add_product(transitions, scaled_values, flat_q)
    return q_values


def _lowest_within(q_values: np.ndarray, threshold: np.ndarray) -> np.ndarray:
    """Per row, the lowest action whose Q-value reaches ``threshold``."""
    lowest = np.zeros(q_values.shape[0], dtype=np.int64)
    for action in range(q_values.shape[1] - 1, -1, -1):
        lowest[q_values[:, action] >= threshold] = action
    return lowest


@dataclass(frozen=True)
class _Options:
    """The caller's options of one planning run, as given."""

    tol: float | None
    max_iterations: int
    initial_values: npt.ArrayLike | None
    initial_policy: TabularPolicy | None
    tie_tolerance: float | None
    callback: PlanningCallback | None


@dataclass(frozen=True)
class _Settings:
    """The resolved inputs of one planning run."""

    rewards: np.ndarray  # (S,) for a reward of the state only, else (S, A)
    sweeps: int | None  # 0: value iteration, m: modified PI, None: Howard's PI
    tol: float
    evaluation_tol: float
    tie_tolerance: float
    max_iterations: int

    @property
    def method(self) -> str:
        return {0: "value_iteration", None: "policy_iteration"}.get(
            self.sweeps, "modified_policy_iteration"
        )


def _settings(
    mdp: TabularMDP,
    reward: RewardLike,
    sweeps: int | None,
    tol: float | None,
    max_iterations: int,
    tie_tolerance: float | None,
) -> _Settings:
    rewards = mdp.resolve_reward(reward)
    max_iterations = check_positive_int(max_iterations, "max_iterations")
    scale = value_scale(rewards, mdp.gamma)
    tol = default_tolerance(tol, DEFAULT_RELATIVE_TOLERANCE, scale)
    evaluation_tol = EVALUATION_RELATIVE_TOLERANCE * scale
    if tie_tolerance is None:
        tie_tolerance = 1e-12 * scale + (2 * evaluation_tol if sweeps is None else 0.0)
    else:
        tie_tolerance = check_real(tie_tolerance, "tie_tolerance", minimum=0)
    return _Settings(rewards, sweeps, tol, evaluation_tol, tie_tolerance, max_iterations)


def _start(
    mdp: TabularMDP,
    settings: _Settings,
    initial_values: npt.ArrayLike | None,
    initial_policy: TabularPolicy | None,
) -> tuple[np.ndarray, np.ndarray | None, bool]:
    """``V_0``, the current actions (or None) and whether ``V_0`` is exactly ``V^current``."""
    current: np.ndarray | None = None
    # Howard's stopping rule needs V to be exactly V^current.
    values_are_exact = False
    if initial_policy is not None:
        mdp.check_policy(initial_policy)
        current = initial_policy.probabilities.argmax(axis=1)
    if initial_values is not None:
        values = as_float_vector(initial_values, "initial_values", mdp.n_states)
    elif initial_policy is not None:
        # Howard's rule needs V^pi exactly; the span-stopped planners only need a start within
        # their own tolerance (a much cheaper solve on large models).
        start_tol = settings.evaluation_tol if settings.sweeps is None else settings.tol
        explicit = explicit_reward(settings.rewards)
        values = policy_values(mdp, initial_policy, explicit, tol=start_tol)
        values_are_exact = initial_policy.deterministic_actions is not None
    else:
        values = np.zeros(mdp.n_states)
    return values, current, values_are_exact


def _plan(
    mdp: TabularMDP, reward: RewardLike, sweeps: int | None, options: _Options
) -> PlanningResult:
    """The shared loop: ``sweeps=0`` is VI, ``m`` is modified PI, ``None`` is Howard's PI."""
    settings = _settings(
        mdp, reward, sweeps, options.tol, options.max_iterations, options.tie_tolerance
    )
    values, current, values_are_exact = _start(
        mdp, settings, options.initial_values, options.initial_policy
    )
    values = np.array(values, dtype=np.float64)  # the loop's own buffer
    callback = options.callback
    rewards = settings.rewards
    n_states, n_actions, gamma = mdp.n_states, mdp.n_actions, mdp.gamma
    # R(s, a) flat, in the order of Q's entries ((S,) rewards repeated over the actions).
    if rewards.ndim == 1:
        flat_rewards = np.repeat(rewards, n_actions)
    else:
        flat_rewards = np.ascontiguousarray(rewards).reshape(-1)
    transitions = mdp.transitions
    greedy = _Greedy(n_states, n_actions, settings.tie_tolerance)
    # Work buffers, reused by every iteration: gamma V, Q, the backed-up values, T V - V.
    scaled_values = np.empty(n_states)
    q_values = np.empty((n_states, n_actions))
    backed_up = np.empty(n_states)
    change = np.empty(n_states)
    # gamma P_pi of the current policy, rewritten where actions change (modified PI), and R_pi.
    swept: ScaledPolicyMatrix | None = None
    policy_reward = rewards if rewards.ndim == 1 else np.empty(n_states)
    policy_reward_written = False  # whether policy_reward holds R_pi of the current actions
    all_states = np.arange(n_states)
    evaluation_count = 0
    converged = False
    residual = bound = np.inf
    actions = np.zeros(n_states, dtype=np.int64) if current is None else current
    iteration = 0
    for iteration in range(1, settings.max_iterations + 1):
        _backup(transitions, values, flat_rewards, gamma, scaled_values, q_values)
        _row_max(q_values, backed_up)
        bounds = MacQueenBounds.of(np.subtract(backed_up, values, out=change), gamma)
        residual = max(abs(bounds.high), abs(bounds.low))  # max |T V - V|, no extra pass
        bound = bounds.greedy_loss_bound
        if callback is not None:
            callback(iteration, bound)
        if sweeps == 0:
            # Value iteration needs greedy actions only once, from the final Q.
            if bounds.greedy_within(settings.tol):
                converged = True
                actions = greedy.step(q_values, backed_up, current)[0]
                values, q_values = _centred(bounds, backed_up, q_values, gamma)
                break
            values, backed_up = backed_up, values
            continue
        actions, moved = greedy.step(q_values, backed_up, current)
        if sweeps is None:
            if values_are_exact and moved is not None and moved.size == 0:
                converged = True
                break
        elif bounds.greedy_within(settings.tol):
            converged = True
            values, q_values = _centred(bounds, backed_up, q_values, gamma)
            break
        if rewards.ndim == 2:  # R_pi(s) = R(s, pi(s)), rewritten where the action changed
            states = moved if policy_reward_written and moved is not None else all_states
            policy_reward[states] = rewards[states, actions[states]]
            policy_reward_written = True
        current = actions
        if sweeps is None:
            matrix = mdp.transitions_for_actions(actions)
            values = solve_discounted(
                matrix, policy_reward, gamma, tol=settings.evaluation_tol, x0=values
            ).x
            values_are_exact = True
            evaluation_count += 1
            continue
        if swept is None:
            swept = ScaledPolicyMatrix(transitions, n_actions, actions, scale=gamma)
        else:
            swept.set_actions(actions, moved)
        # m sweeps V <- R_pi + gamma P_pi V, from V = T V, alternating two buffers.
        values, backed_up = backed_up, values
        for _ in range(sweeps):
            np.copyto(backed_up, policy_reward)
            add_product(swept.matrix, values, backed_up)
            values, backed_up = backed_up, values
        evaluation_count += sweeps
    else:
        if sweeps == 0:  # not converged: the greedy policy of the last backup
            actions = greedy.step(q_values, values, current)[0]
    return PlanningResult(
        values=values,
        q_values=q_values,
        policy=TabularPolicy.deterministic(actions, n_actions),
        iterations=iteration,
        residual=residual,
        suboptimality_bound=float(bound),
        converged=converged,
        method=settings.method,
        evaluation_sweeps=evaluation_count,
    )


def _centred(
    bounds: MacQueenBounds, backed_up: np.ndarray, q_values: np.ndarray, gamma: float
) -> tuple[np.ndarray, np.ndarray]:
    """``T V`` moved to the middle of the MacQueen bounds, and ``Q`` moved to match.

    ``Q`` moves by ``gamma`` times that shift.
    """
    shift = bounds.centre_shift
    return backed_up + shift, q_values + gamma * shift
