"""Every algorithm on the same tasks with the same metrics: ``apprenticeship compare``.

For each task, number of demonstrations ``m`` and seed, the demonstrations are sampled once from
the exact optimal expert for the task's true reward and given to every algorithm; every learned
policy is then scored against the true reward by the same metrics. Each (task, seed, m,
algorithm) is one cell of the sweep runner (:mod:`apprenticeship.experiments.sweep`), so a run
resumes from its store and runs on local processes or Ray.

**Tasks** (the learners see the MDP and its features only, never the true reward):

* ``"gridworld"``: Abbeel & Ng's gridworld (:mod:`apprenticeship.worlds.gridworld`; default
  32 x 32 with 4 x 4 macrocells, so 64 macrocell features), 30% noise, ``gamma = 0.99``, true
  reward ``R = Phi w*`` with ``w* = sample_sparse_weights`` (non-negative: the feature signs
  are known, which MWAL and LPAL may use).
* ``"objectworld"``: Levine et al.'s objectworld (:mod:`apprenticeship.worlds.objectworld`;
  default 32 x 32, 2 colours, ``gamma = 0.9``); its true reward is a state reward that is *not*
  linear in the features, so the feature signs are unknown.
* ``"frozenlake"``: Gymnasium's slippery ``FrozenLake-v1`` (4 x 4) through
  :func:`~apprenticeship.from_gymnasium` with ``terminal="absorbing"`` (the holes and the goal
  keep their state and their one-hot feature for ever), ``gamma = 0.99``; true reward
  ``1 - gamma`` per step in the goal, so every policy's value is ``E[gamma^T]`` with ``T`` the
  step the goal is reached, as with a reward of 1 paid once (Gymnasium pays it on the step
  *into* the goal, one discount factor earlier: the optimal policies and the ratios to the
  expert are the same). One-hot features carry no sign information, so the signs count as
  unknown. ``frozenlake_terminal="sink"`` gives the model in which every terminal state moves
  to one featureless sink (true reward 1 once in the goal; the same value for every policy):
  there the goal and the holes weigh one step each in ``mu_E`` against the hundreds of steps
  on the ice, and the reward MaxEnt and MCE learn pays for staying on the ice, so the optimal
  policy for it never reaches the goal (MCE scored 0 in all 25 cells of the full run).

The instance seed draws the gridworld's true weights and the objectworld's layout (FrozenLake's
map is fixed); the demonstrations for ``m`` come from ``numpy.random.default_rng([seed, m])``
(independent draws for every ``m``), ``m`` trajectories of the ``0.01``-truncation horizon
(:func:`~apprenticeship.truncation_horizon`: 917 steps at ``gamma = 0.99``, 66 at 0.9) from
``s_0 ~ D``, long enough for every algorithm's infinite-horizon ``mu``. ``mu_E`` is their
empirical feature expectations. ``objectworld_horizon=8`` gives the objectworld the length that
Levine et al. (2011) sample instead; MaxEnt and MCE then fit their finite-horizon model
(``horizon=8``) to match, while the other algorithms' infinite-horizon ``mu`` cannot match a
truncated ``mu_E`` (their known limitation, kept visible rather than patched).

**Algorithms and the policy each is scored by** (none may consult the true reward):

* ``"expert"``: the optimal expert itself, a reference row (EVD 0, performance 1).
* ``"projection"``, ``"max_margin"``: Abbeel & Ng (2004) with exact planning
  (:func:`~apprenticeship.apprenticeship_learning`, stopping at ``(1 - gamma) t <= 0.001`` or
  after ``iterations``); scored by the *mixture* policy (:meth:`ApprenticeshipResult.
  mixture_policy`). The paper's "best policy in the set" is picked with the true reward, so it is
  not used here.
* ``"mwal"``: Syed & Schapire (2007) (:func:`~apprenticeship.mwal`, ``T =
  mwal_iterations``); its uniform mixture. Where the signs are unknown (objectworld,
  FrozenLake) with ``fold="complement"``, the game on ``[phi, 1 - phi]``.
* ``"lpal"``: Syed, Bowling & Schapire (2008) (:func:`~apprenticeship.lpal`);
  its stationary policy. Where the signs are unknown it is solved on the same complement fold
  as MWAL: an MDP with features ``[phi, c - phi] / z`` (``c`` the largest feature entry, ``z``
  the largest row norm, so the fold stays in the model's range; a common scale changes no LP
  optimum) and ``mu_E`` folded alike.
* ``"maxent"``, ``"mce"``: MaxEnt IRL (Ziebart et al. 2008) and maximum causal entropy IRL
  (Ziebart 2010) (:func:`~apprenticeship.irl.maxent.maxent_irl`, ``causal=False`` and
  ``True``, L2 penalty ``maxent_l2``: without one the dual has no maximiser for an optimal
  expert and ``theta`` diverges); scored, as in the objectworld literature, by the policy that
  is optimal for the learned reward ``Phi theta`` (exact policy iteration). The learned soft
  policy's EVD and performance are stored beside it (``evd_soft``, ``performance_soft``);
  ``docs/compare.md`` says how the two compare on each task.
* ``"deep_maxent"``: deep maximum causal entropy IRL (Wulfmeier et al. 2015,
  :func:`~apprenticeship.irl.deep_maxent.deep_maxent_irl`): a ReLU network of the
  features as the reward, the only nonlinear reward class here; scored like MaxEnt by the
  optimal policy for its learned reward. It fits infinite-horizon visitations (with a short
  objectworld horizon its occupancy, like projection's ``mu``, cannot match the demonstrations).
* ``"mimic"``, ``"param_stochastic"``, ``"param_majority"``: the behavioural-cloning baselines
  (:mod:`apprenticeship.baselines`). Mimic copies the expert's most frequent action per state.
  The parameterized ones pool states into groups of *identical feature vectors*: on the
  gridworld that is exactly the paper's macrocells, on the objectworld the cells the features
  cannot tell apart (about 330 groups of the 1,024 cells at 32 x 32). Where every state is its
  own group (FrozenLake's one-hot features) both coincide with mimic for a deterministic
  expert, so they are not run on FrozenLake (on tiny objectworlds without repeated feature
  vectors they run with one group per state).

**Metrics** per cell, all against the true reward:

* ``evd``: :func:`~apprenticeship.metrics.expected_value_difference`, uniform over the start
  states (the reference definition);
* ``performance``: ``J(pi) / J(pi_E)``, true values from the MDP's start distribution ``D``
  (``None`` where ``J(pi_E) <= 0``, which makes the ratio meaningless); ``value`` and
  ``expert_value`` are stored too;
* ``misprediction``: :func:`~apprenticeship.metrics.misprediction_rate`;
* ``seconds``: wall time of the algorithm, from ``mu_E`` (or the demonstrations) to the scored
  policy (including the planning for a learned reward); sampling and scoring are not counted;
* ``iterations``: best responses (projection, max-margin, MWAL) or L-BFGS iterations (MaxEnt,
  MCE);
* ``converged``, ``diverged``: MaxEnt's and MCE's fit (``None`` for the others); the tables mark
  a cell where some seed's fit diverged (†) or stopped short of its stopping rule (‡);
* ``random_performance``: the uniformly random policy's ``J / J(pi_E)``; the tables mark a
  mean performance at or below it (°).

**Outputs** (:func:`run_compare`): ``cells.jsonl`` (the sweep store), ``compare.csv`` (one row per
cell), ``table.md`` (per task: mean EVD, performance, misprediction and the soft policies'
performance with 95% confidence intervals over the seeds, and mean wall time, one row per
algorithm and one column per ``m``, marked cells and their footnotes),
``summary.json`` and, with matplotlib (the ``plots`` extra), ``evd.png`` and
``performance.png``. The intervals are Student-t intervals, ``mean +- t_{0.975, n-1} s /
sqrt(n)`` over the ``n`` seeds (none for ``n = 1``).

**Modules**: :mod:`~apprenticeship.experiments.compare.settings` (the names and
:class:`CompareSettings`), :mod:`~apprenticeship.experiments.compare.tasks` (:class:`TaskSpec`,
:func:`build_task`), :mod:`~apprenticeship.experiments.compare.learners` (the learner registry:
one entry per algorithm), :mod:`~apprenticeship.experiments.compare.runner` (the cells and the
run) and :mod:`~apprenticeship.experiments.compare.summary` (statistics and the Markdown
report); intervals, CSV and Markdown helpers come from :mod:`apprenticeship.experiments.report`
and the figures from :mod:`apprenticeship.experiments.plots`.
"""

from __future__ import annotations

import warnings
from typing import Any

from apprenticeship.errors import ApprenticeshipDeprecationWarning
from apprenticeship.experiments.compare.learners import (
    LEARNER_REGISTRY,
    ComparedAlgorithm,
    Learned,
    LearnFunction,
    applies,
    folded_mdp,
    learner,
)
from apprenticeship.experiments.compare.runner import compare_cell, compare_cells, run_compare
from apprenticeship.experiments.compare.settings import (
    ALGORITHMS,
    BASELINES,
    CSV_COLUMNS,
    LABELS,
    LEARNERS,
    SCALED_EPS,
    TASKS,
    TRUNCATION_EPS,
    CompareSettings,
)
from apprenticeship.experiments.compare.summary import (
    CompareSummary,
    bootstrap_interval,
    format_table,
    summarize,
    target_check,
)
from apprenticeship.experiments.compare.tasks import (
    Task,
    TaskSpec,
    build_task,
    feature_groups,
    task_demonstrations,
)
from apprenticeship.experiments.report import confidence_interval

__all__ = [
    "ALGORITHMS",
    "BASELINES",
    "CSV_COLUMNS",
    "LABELS",
    "LEARNERS",
    "LEARNER_REGISTRY",
    "SCALED_EPS",
    "TASKS",
    "TRUNCATION_EPS",
    "CompareSettings",
    "CompareSummary",
    "ComparedAlgorithm",
    "LearnFunction",
    "Learned",
    "Task",
    "TaskSpec",
    "applies",
    "bootstrap_interval",
    "build_task",
    "compare_cell",
    "compare_cells",
    "confidence_interval",
    "feature_groups",
    "folded_mdp",
    "format_table",
    "learner",
    "run_compare",
    "summarize",
    "target_check",
    "task_demonstrations",
]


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
