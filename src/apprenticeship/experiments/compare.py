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
  :func:`~apprenticeship.from_gymnasium` with ``terminal="sink"``, one-hot state features and
  ``gamma = 0.99``; true reward 1 in the goal state (Gymnasium pays it on the step *into* the
  goal, one discount factor earlier: the optimal policies and the ratios to the expert are the
  same). One-hot features carry no sign information, so the signs count as unknown.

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
  policy's EVD and performance are stored beside it (``evd_soft``, ``performance_soft``). In
  our runs the soft policy is far worse on the gridworld and the objectworld (with this
  ``l2`` it stays close to random) and better only on FrozenLake, where the learned reward pays
  for the lingering that the expert's cautious route needs, and a greedy planner lingers
  forever instead of reaching the goal.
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
  MCE).

**Outputs** (:func:`run_compare`): ``cells.jsonl`` (the sweep store), ``compare.csv`` (one row per
cell), ``table.md`` (per task: mean EVD, performance and misprediction with 95% confidence
intervals over the seeds, and mean wall time, one row per algorithm and one column per ``m``),
``summary.json`` and, with matplotlib (the ``plots`` extra), ``evd.png`` and
``performance.png``. The intervals are Student-t intervals, ``mean +- t_{0.975, n-1} s /
sqrt(n)`` over the ``n`` seeds (none for ``n = 1``).
"""

from __future__ import annotations

import contextlib
import csv
import functools
import hashlib
import json
import math
import statistics
import time
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np
import scipy.sparse as sp

from apprenticeship._validation import check_positive_int
from apprenticeship.algorithms.learner import apprenticeship_learning
from apprenticeship.algorithms.linear_program import lpal
from apprenticeship.algorithms.multiplicative_weights import Fold, mwal
from apprenticeship.baselines import (
    mimic_the_expert,
    parameterized_majority,
    parameterized_stochastic,
)
from apprenticeship.demonstrations import Demonstrations, rollout
from apprenticeship.experiments.sweep import Cell, Executor, load_store, run_sweep
from apprenticeship.feature_expectations import (
    empirical_feature_expectations,
    expected_return,
    truncation_horizon,
)
from apprenticeship.inner_loops.tabular import TabularInnerLoop
from apprenticeship.irl.deep_maxent import deep_maxent_irl
from apprenticeship.irl.maxent import maxent_irl
from apprenticeship.mdp import StateRewards, TabularMDP
from apprenticeship.metrics import expected_value_difference, misprediction_rate
from apprenticeship.planning import policy_iteration
from apprenticeship.policies import Policy, TabularPolicy
from apprenticeship.worlds.gridworld import gridworld, sample_sparse_weights

TASKS: tuple[str, ...] = ("gridworld", "objectworld", "frozenlake")
#: Every algorithm, in table order: the expert, our algorithms, then behavioural cloning.
ALGORITHMS: tuple[str, ...] = (
    "expert", "projection", "max_margin", "mwal", "lpal", "maxent", "mce", "deep_maxent",
    "mimic", "param_stochastic", "param_majority",
)  # fmt: skip
#: The inverse-RL / apprenticeship algorithms ("ours" in the target check).
LEARNERS: tuple[str, ...] = (
    "projection", "max_margin", "mwal", "lpal", "maxent", "mce", "deep_maxent",
)  # fmt: skip
#: The behavioural-cloning baselines.
BASELINES: tuple[str, ...] = ("mimic", "param_stochastic", "param_majority")
LABELS = {
    "expert": "expert (reference)",
    "projection": "projection (mixture)",
    "max_margin": "max-margin (mixture)",
    "mwal": "MWAL (mixture)",
    "lpal": "LPAL",
    "maxent": "MaxEnt IRL",
    "mce": "MCE IRL",
    "deep_maxent": "deep MaxEnt IRL",
    "mimic": "mimic the expert",
    "param_stochastic": "parameterized, stochastic",
    "param_majority": "parameterized, majority",
}
#: Stopping threshold of projection and max-margin on the (1 - gamma)-scaled margin (the paper's).
SCALED_EPS = 0.001
#: Demonstrations are truncated where the discounted tail is below this (per unit feature).
TRUNCATION_EPS = 0.01
#: Columns of ``compare.csv``.
CSV_COLUMNS = (
    "task", "algorithm", "m", "seed", "evd", "performance", "misprediction", "seconds", "value",
    "expert_value", "iterations", "evd_soft", "performance_soft",
)  # fmt: skip


@dataclass(frozen=True)
class CompareSettings:
    """What :func:`run_compare` runs (defaults: the full comparison, ~15 minutes on 2 cores).

    Args:
        tasks: task names, a subset of :data:`TASKS`.
        algorithms: algorithm names, a subset of :data:`ALGORITHMS`.
        demonstrations: the numbers of expert trajectories ``m``, increasing.
        seeds: instances (and demonstration draws) per ``m``: seeds ``first_seed ..
            first_seed + seeds - 1``.
        first_seed: the first seed.
        gridworld_size: the gridworld's side (a multiple of ``gridworld_macrocell``).
        gridworld_macrocell: the side of its macrocells (one feature each).
        objectworld_size: the objectworld's side.
        objectworld_horizon: the objectworld demonstrations' length; ``None`` (default) for the
            ``0.01``-truncation horizon (66 steps) like the other tasks, or e.g. 8, the length
            Levine et al. (2011) use, where MaxEnt and MCE then fit their finite-horizon model.
        iterations: projection's and max-margin's iteration cap.
        mwal_iterations: MWAL's ``T``.
        maxent_l2: the L2 penalty of MaxEnt and MCE IRL, positive.
        maxent_iterations: the L-BFGS iteration cap of MaxEnt and MCE IRL.
        deep_maxent_iterations: deep MaxEnt IRL's Adam steps.

    Example:
        >>> from apprenticeship.experiments.compare import CompareSettings
        >>> settings = CompareSettings.quick()
        >>> settings.tasks, settings.demonstrations, settings.seeds
        (('gridworld', 'objectworld', 'frozenlake'), (4, 64), 2)
        >>> CompareSettings(tasks=("maze",))
        Traceback (most recent call last):
        ...
        ValueError: unknown task 'maze'; choose from gridworld, objectworld, frozenlake
    """

    tasks: tuple[str, ...] = TASKS
    algorithms: tuple[str, ...] = ALGORITHMS
    demonstrations: tuple[int, ...] = (1, 4, 16, 64, 256)
    seeds: int = 5
    first_seed: int = 0
    gridworld_size: int = 32
    gridworld_macrocell: int = 4
    objectworld_size: int = 32
    objectworld_horizon: int | None = None
    iterations: int = 30
    mwal_iterations: int = 100
    maxent_l2: float = 0.1
    maxent_iterations: int = 200
    deep_maxent_iterations: int = 400

    def __post_init__(self) -> None:
        object.__setattr__(self, "tasks", _names(self.tasks, TASKS, "task"))
        object.__setattr__(self, "algorithms", _names(self.algorithms, ALGORITHMS, "algorithm"))
        counts = tuple(self.demonstrations)
        if not counts or any(
            isinstance(m, bool) or not isinstance(m, int | np.integer) or m < 1 for m in counts
        ):
            raise ValueError(
                f"demonstrations must be one or more positive integers (numbers of expert "
                f"trajectories), got {counts!r}"
            )
        if len(set(counts)) != len(counts):
            raise ValueError(f"demonstrations must not repeat a value, got {counts!r}")
        object.__setattr__(self, "demonstrations", tuple(sorted(int(m) for m in counts)))
        for name in ("seeds", "gridworld_size", "gridworld_macrocell", "iterations",
                     "mwal_iterations", "maxent_iterations",
                     "deep_maxent_iterations"):  # fmt: skip
            check_positive_int(getattr(self, name), name, minimum=1)
        check_positive_int(self.first_seed, "first_seed", minimum=0)
        check_positive_int(self.objectworld_size, "objectworld_size", minimum=2)
        if self.objectworld_horizon is not None:
            check_positive_int(self.objectworld_horizon, "objectworld_horizon", minimum=1)
        if self.gridworld_size % self.gridworld_macrocell:
            raise ValueError(
                f"gridworld_size ({self.gridworld_size}) must be a multiple of "
                f"gridworld_macrocell ({self.gridworld_macrocell}); e.g. 32 and 4"
            )
        if (
            isinstance(self.maxent_l2, bool)
            or not isinstance(self.maxent_l2, int | float)
            or not math.isfinite(self.maxent_l2)
            or self.maxent_l2 <= 0
        ):
            raise ValueError(
                f"maxent_l2 must be a positive number, got {self.maxent_l2!r}: without a penalty "
                "MaxEnt's dual has no maximiser for an optimal expert (theta diverges)"
            )

    @classmethod
    def quick(cls) -> CompareSettings:
        """A small preset (under a minute on 2 cores): a 16 x 16 gridworld, the 32 x 32
        objectworld, ``m`` in (4, 64), 2 seeds, lower iteration caps."""
        return cls(demonstrations=(4, 64), seeds=2, gridworld_size=16, iterations=20,
                   mwal_iterations=50, maxent_iterations=100,
                   deep_maxent_iterations=200)  # fmt: skip


def _names(values: Sequence[str], known: tuple[str, ...], kind: str) -> tuple[str, ...]:
    names = (values,) if isinstance(values, str) else tuple(values)
    if not names:
        raise ValueError(f"give at least one {kind}; choose from {', '.join(known)}")
    for name in names:
        if name not in known:
            raise ValueError(f"unknown {kind} {name!r}; choose from {', '.join(known)}")
    if len(set(names)) != len(names):
        raise ValueError(f"{kind}s must not repeat, got {names!r}")
    return tuple(name for name in known if name in names)  # canonical order


# ---------------------------------------------------------------------- tasks
@dataclass(frozen=True)
class TaskSpec:
    """One task instance: its name, size and seed (hashable: the cache key of a worker)."""

    name: str
    seed: int
    size: int = 0
    macrocell: int = 0
    horizon: int = 0

    def __post_init__(self) -> None:
        if self.name not in TASKS:
            raise ValueError(f"unknown task {self.name!r}; choose from {', '.join(TASKS)}")
        check_positive_int(self.seed, "seed", minimum=0)
        if self.name != "frozenlake":
            check_positive_int(self.size, "size", minimum=2)
        if self.name == "gridworld":
            check_positive_int(self.macrocell, "macrocell", minimum=1)
        check_positive_int(self.horizon, "horizon", minimum=0)

    @property
    def label(self) -> str:
        """The task as the tables name it, e.g. ``"gridworld 32x32"`` (``", H = 8"`` appended
        for demonstrations shorter than the default)."""
        name = (
            "frozenlake 4x4"
            if self.name == "frozenlake"
            else f"{self.name} {self.size}x{self.size}"
        )
        return f"{name}, H = {self.horizon}" if self.horizon else name


@dataclass(frozen=True, eq=False)
class Task:
    """A built task instance: the model, the true reward, its expert and what learners may use.

    Attributes:
        spec: what was built.
        mdp: the model the learners see (features, dynamics, ``D``, ``gamma``).
        true_reward: the true state reward ``r*``, shape ``(S,)``.
        expert: the optimal policy for ``r*`` (Howard's policy iteration, exact).
        expert_value: ``J(expert)`` from ``D`` under ``r*``.
        horizon: the demonstrations' length (steps).
        finite_horizon: whether ``horizon`` is shorter than the ``0.01``-truncation horizon, so
            MaxEnt and MCE IRL use their finite-horizon model (``horizon=H``) to match it.
        fold: MWAL's fold (``None`` when the feature signs are known).
        groups: the parameterized baselines' state groups (identical feature vectors), or
            ``None`` when every state is its own group.
    """

    spec: TaskSpec
    mdp: TabularMDP
    true_reward: np.ndarray
    expert: TabularPolicy
    expert_value: float
    horizon: int
    finite_horizon: bool
    fold: Fold | None
    groups: np.ndarray | None


@functools.lru_cache(maxsize=4)
def build_task(spec: TaskSpec) -> Task:
    """Build (once per process) the task instance ``spec`` names.

    Args:
        spec: the task.

    Example:
        >>> from apprenticeship.experiments.compare import TaskSpec, build_task
        >>> task = build_task(TaskSpec("gridworld", seed=0, size=8, macrocell=4))
        >>> task.mdp.n_states, task.horizon, task.fold, int(task.groups.max()) + 1
        (64, 917, None, 4)
    """
    if spec.name == "gridworld":
        mdp = gridworld(spec.size, spec.macrocell)
        weights = sample_sparse_weights(mdp.n_features, np.random.default_rng(spec.seed))
        true_reward = np.asarray(mdp.features @ weights, dtype=np.float64).ravel()
        fold: Fold | None = None
    elif spec.name == "objectworld":
        from apprenticeship.worlds.objectworld import objectworld

        world = objectworld(spec.size, seed=spec.seed)
        mdp, true_reward, fold = world.mdp, np.array(world.true_reward), "complement"
    else:
        mdp, true_reward = _frozenlake()
        fold = "complement"
    expert = policy_iteration(mdp, StateRewards(true_reward)).policy
    full = truncation_horizon(mdp.gamma, TRUNCATION_EPS)
    return Task(
        spec=spec,
        mdp=mdp,
        true_reward=true_reward,
        expert=expert,
        expert_value=expected_return(mdp, expert, StateRewards(true_reward)),
        horizon=spec.horizon or full,
        finite_horizon=0 < spec.horizon < full,
        fold=fold,
        groups=_feature_groups(mdp),
    )


def _frozenlake() -> tuple[TabularMDP, np.ndarray]:
    import gymnasium

    from apprenticeship.worlds.toy_text import from_gymnasium

    env = gymnasium.make("FrozenLake-v1")
    try:
        mdp = from_gymnasium(env, terminal="sink", gamma=0.99)
        unwrapped: Any = env.unwrapped
        goal = np.asarray(unwrapped.desc).ravel() == b"G"
    finally:
        env.close()
    true_reward = np.zeros(mdp.n_states)
    true_reward[: goal.size][goal] = 1.0
    return mdp, true_reward


def _feature_groups(mdp: TabularMDP) -> np.ndarray | None:
    """The index of every state's feature vector among the distinct ones (``None``: all differ)."""
    features = mdp.features
    dense = features.toarray() if sp.issparse(features) else np.asarray(features)
    _, groups = np.unique(dense, axis=0, return_inverse=True)
    groups = np.asarray(groups, dtype=np.int64).ravel()
    return None if int(groups.max()) + 1 == mdp.n_states else groups


@functools.lru_cache(maxsize=4)
def _demonstrations(spec: TaskSpec, m: int) -> Demonstrations:
    task = build_task(spec)
    return rollout(task.mdp, task.expert, m, task.horizon, np.random.default_rng([spec.seed, m]))


def _folded_mdp(mdp: TabularMDP) -> tuple[TabularMDP, float, float]:
    """The complement fold for LPAL: features ``[phi, c - phi] / z``; returns ``(mdp, c, z)``."""
    features = mdp.features
    dense = features.toarray() if sp.issparse(features) else np.asarray(features, np.float64)
    top = float(dense.max()) if dense.size else 0.0
    folded = np.hstack([dense, top - dense])
    scale = max(1.0, float(np.linalg.norm(folded, axis=1).max()))
    return TabularMDP(mdp.transitions, folded / scale, mdp.initial, mdp.gamma), top, scale


# ---------------------------------------------------------------------- the cell function
def compare_cell(parameters: Mapping[str, Any]) -> dict[str, Any]:
    """Learn with one algorithm on one task instance and ``m``, and score it (a sweep cell).

    Args:
        parameters: ``task``, ``seed``, ``m``, ``algorithm``, the task's ``size`` (and
            ``macrocell``) and the algorithm's settings (see :func:`compare_cells`).

    Returns:
        ``evd``, ``performance``, ``misprediction``, ``seconds``, ``value``, ``expert_value`` and
        ``iterations`` (``None`` where it does not apply).

    Example:
        >>> from apprenticeship.experiments.compare import compare_cell
        >>> result = compare_cell({"task": "gridworld", "size": 8, "macrocell": 4, "seed": 0,
        ...                        "m": 4, "algorithm": "expert"})
        >>> result["evd"], result["performance"], result["misprediction"]
        (0.0, 1.0, 0.0)
    """
    spec = TaskSpec(
        name=str(parameters["task"]),
        seed=int(parameters["seed"]),
        size=int(parameters.get("size", 0)),
        macrocell=int(parameters.get("macrocell", 0)),
        horizon=int(parameters.get("horizon", 0)),
    )
    algorithm = str(parameters["algorithm"])
    if algorithm not in ALGORITHMS:
        raise ValueError(f"unknown algorithm {algorithm!r}; choose from {', '.join(ALGORITHMS)}")
    task = build_task(spec)
    demonstrations = _demonstrations(spec, int(parameters["m"]))
    start = time.perf_counter()
    learned = _learn(task, demonstrations, algorithm, parameters)
    seconds = time.perf_counter() - start
    mdp, reward = task.mdp, StateRewards(task.true_reward)
    value = expected_return(mdp, learned.policy, reward)
    result: dict[str, Any] = {
        "evd": expected_value_difference(mdp, reward, learned.policy),
        "performance": _ratio(value, task.expert_value),
        "misprediction": misprediction_rate(mdp, reward, learned.policy),
        "seconds": seconds,
        "value": value,
        "expert_value": task.expert_value,
        "iterations": learned.iterations,
        "evd_soft": None,
        "performance_soft": None,
    }
    if learned.soft_policy is not None:
        result["evd_soft"] = expected_value_difference(mdp, reward, learned.soft_policy)
        result["performance_soft"] = _ratio(
            expected_return(mdp, learned.soft_policy, reward), task.expert_value
        )
    return result


def _ratio(value: float, expert_value: float) -> float | None:
    return value / expert_value if expert_value > 0 else None


@dataclass(frozen=True, eq=False)
class _Learned:
    """What an algorithm produced: the scored policy, its iteration count and, for MaxEnt and
    MCE, the soft policy (reported beside the scored one)."""

    policy: Policy
    iterations: int | None = None
    soft_policy: TabularPolicy | None = None


def _learn(
    task: Task, demonstrations: Demonstrations, algorithm: str, parameters: Mapping[str, Any]
) -> _Learned:
    """What ``algorithm`` learns from ``demonstrations`` (never from the true reward)."""
    mdp = task.mdp
    n_states, n_actions = mdp.n_states, mdp.n_actions
    if algorithm == "expert":
        return _Learned(task.expert)
    if algorithm == "mimic":
        return _Learned(mimic_the_expert(demonstrations, n_states, n_actions))
    if algorithm in ("param_stochastic", "param_majority"):
        # Without repeated feature vectors every state is its own group (then, for the
        # deterministic expert, both coincide with mimic).
        groups = np.arange(n_states) if task.groups is None else task.groups
        if algorithm == "param_stochastic":
            return _Learned(parameterized_stochastic(demonstrations, n_states, n_actions, groups))
        return _Learned(parameterized_majority(demonstrations, n_states, n_actions, groups))
    if algorithm in ("maxent", "mce"):
        result = maxent_irl(
            mdp,
            demonstrations,
            causal=algorithm == "mce",
            horizon=task.horizon if task.finite_horizon else None,
            l2=float(parameters["l2"]),
            max_iterations=int(parameters["max_iterations"]),
        )
        greedy = policy_iteration(mdp, StateRewards(result.rewards)).policy
        return _Learned(greedy, result.iterations, result.planning.policies[0])
    if algorithm == "deep_maxent":
        deep = deep_maxent_irl(
            mdp, demonstrations, iterations=int(parameters["iterations"]), seed=0
        )
        greedy = policy_iteration(mdp, StateRewards(deep.rewards)).policy
        return _Learned(greedy, deep.iterations, deep.policy)
    mu_expert = empirical_feature_expectations(demonstrations, mdp.features, mdp.gamma)
    if algorithm in ("projection", "max_margin"):
        run = apprenticeship_learning(
            mu_expert,
            TabularInnerLoop(mdp),
            algorithm="projection" if algorithm == "projection" else "max_margin",
            eps=SCALED_EPS / (1.0 - mdp.gamma),
            max_iterations=int(parameters["iterations"]),
        )
        return _Learned(run.mixture_policy(), run.iterations)
    if algorithm == "mwal":
        run = mwal(
            mu_expert,
            TabularInnerLoop(mdp),
            n_iterations=int(parameters["iterations"]),
            fold=task.fold,
            seed=0,
        )
        return _Learned(run.mixture_policy(), run.iterations)
    # lpal
    if task.fold is None:
        return _Learned(lpal(mdp, mu_expert).policy)
    folded, top, scale = _folded_mdp(mdp)
    complement = top / (1.0 - mdp.gamma) - mu_expert
    return _Learned(lpal(folded, np.concatenate([mu_expert, complement]) / scale).policy)


# ---------------------------------------------------------------------- cells and the run
def _task_parameters(settings: CompareSettings, name: str) -> dict[str, Any]:
    if name == "gridworld":
        return {"size": settings.gridworld_size, "macrocell": settings.gridworld_macrocell}
    if name == "objectworld":
        horizon = settings.objectworld_horizon
        return {"size": settings.objectworld_size, **({"horizon": horizon} if horizon else {})}
    return {}


def _algorithm_parameters(settings: CompareSettings, algorithm: str) -> dict[str, Any]:
    if algorithm in ("projection", "max_margin"):
        return {"iterations": settings.iterations}
    if algorithm == "mwal":
        return {"iterations": settings.mwal_iterations}
    if algorithm in ("maxent", "mce"):
        return {"l2": settings.maxent_l2, "max_iterations": settings.maxent_iterations}
    if algorithm == "deep_maxent":
        return {"iterations": settings.deep_maxent_iterations}
    return {}


def applies(task: str, algorithm: str) -> bool:
    """Whether ``algorithm`` runs on ``task`` (the parameterized baselines skip FrozenLake).

    Example:
        >>> from apprenticeship.experiments.compare import applies
        >>> applies("gridworld", "param_majority"), applies("frozenlake", "param_majority")
        (True, False)
    """
    return not (task == "frozenlake" and algorithm in ("param_stochastic", "param_majority"))


def compare_cells(settings: CompareSettings) -> list[Cell]:
    """The sweep cells of ``settings``, ordered by task, seed, ``m`` and algorithm.

    A key reads ``task/size/seed=S/m=M/algorithm#digest`` (``/H=8`` after the size for a
    custom objectworld horizon); the digest hashes the cell's parameters,
    so a store shared by runs with other settings (``--quick``, other iteration caps) never
    serves a result computed under different ones.

    Args:
        settings: what to run.

    Example:
        >>> from apprenticeship.experiments.compare import CompareSettings, compare_cells
        >>> cells = compare_cells(CompareSettings(tasks=("frozenlake",), demonstrations=(4,),
        ...                                       seeds=1, algorithms=("expert", "mimic")))
        >>> [cell.key.split("#")[0] for cell in cells]
        ['frozenlake/seed=0/m=4/expert', 'frozenlake/seed=0/m=4/mimic']
    """
    cells = []
    for name in settings.tasks:
        task_parameters = _task_parameters(settings, name)
        size = f"/{task_parameters['size']}" if "size" in task_parameters else ""
        size += f"/H={task_parameters['horizon']}" if "horizon" in task_parameters else ""
        for seed in range(settings.first_seed, settings.first_seed + settings.seeds):
            for m in settings.demonstrations:
                for algorithm in settings.algorithms:
                    if not applies(name, algorithm):
                        continue
                    parameters = {
                        "task": name, **task_parameters, "seed": seed, "m": m,
                        "algorithm": algorithm, **_algorithm_parameters(settings, algorithm),
                    }  # fmt: skip
                    digest = hashlib.sha1(
                        json.dumps(parameters, sort_keys=True).encode()
                    ).hexdigest()[:8]
                    key = f"{name}{size}/seed={seed}/m={m}/{algorithm}#{digest}"
                    cells.append(Cell(key, parameters))
    return cells


def run_compare(
    settings: CompareSettings,
    out: str | Path,
    *,
    executor: Executor = "process",
    workers: int | None = None,
    address: str | None = None,
    progress: bool = True,
    plots: bool = True,
) -> dict[str, Any]:
    """Run every cell through the sweep runner; write the CSV, table, summary and plots.

    Args:
        settings: what to run.
        out: the output directory (created; its ``cells.jsonl`` is resumed from).
        executor: ``"process"``, ``"serial"`` or ``"ray"`` (see :func:`run_sweep`).
        workers: processes for ``"process"`` (default: all cores).
        address: a Ray cluster address.
        progress: show the sweep's progress bar on a terminal.
        plots: write ``evd.png`` and ``performance.png`` (skipped without matplotlib).

    Returns:
        The summary: ``rows`` (one per cell), ``table`` (per task, algorithm and ``m``: means and
        95% intervals), ``target`` (:func:`target_check`), ``computed`` (cells run now, not
        from the store), ``seconds`` and ``settings``.
    """
    directory = Path(out)
    directory.mkdir(parents=True, exist_ok=True)
    start = time.perf_counter()
    cells = compare_cells(settings)
    store = directory / "cells.jsonl"
    before = _stored_keys(store)
    results = run_sweep(
        compare_cell, cells, store=store, executor=executor, workers=workers, address=address,
        progress=progress, description="compare cells",
    )  # fmt: skip
    rows = []
    for cell in cells:
        parameters, result = cell.parameters, results[cell.key]
        rows.append(
            {
                "task": _label(settings, parameters["task"]),
                "algorithm": parameters["algorithm"],
                "m": parameters["m"],
                "seed": parameters["seed"],
                **{column: result.get(column) for column in CSV_COLUMNS[4:]},
            }
        )
    _write_csv(directory / "compare.csv", rows)
    table = summarize(rows)
    summary: dict[str, Any] = {
        "rows": rows,
        "table": table,
        "target": target_check(table),
        "computed": sum(cell.key not in before for cell in cells),
        "seconds": time.perf_counter() - start,
        "settings": asdict(settings),
    }
    (directory / "table.md").write_text(format_table(summary) + "\n")
    (directory / "summary.json").write_text(json.dumps(summary, indent=2))
    if plots:
        with contextlib.suppress(ImportError):  # plots need the `plots` extra
            plot_compare(table, directory)
    return summary


def _label(settings: CompareSettings, name: str) -> str:
    parameters = _task_parameters(settings, name)
    return TaskSpec(
        name, 0, parameters.get("size", 0), parameters.get("macrocell", 0),
        parameters.get("horizon", 0),
    ).label  # fmt: skip


def _stored_keys(store: Path) -> set[str]:
    return set(load_store(store))


def _write_csv(path: Path, rows: list[dict[str, Any]]) -> None:
    with path.open("w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=list(CSV_COLUMNS))
        writer.writeheader()
        writer.writerows(rows)


# ---------------------------------------------------------------------- summaries
def confidence_interval(values: Sequence[float | None]) -> tuple[float, float | None]:
    """The mean and the half-width of its 95% Student-t interval (``None`` for one value).

    Args:
        values: the per-seed values (``None`` and NaN entries are dropped).

    Example:
        >>> from apprenticeship.experiments.compare import confidence_interval
        >>> mean, half = confidence_interval([1.0, 2.0, 3.0])
        >>> mean, round(half, 4)
        (2.0, 2.4841)
        >>> confidence_interval([5.0])
        (5.0, None)
    """
    from scipy.stats import t as student_t

    kept = [float(v) for v in values if v is not None and math.isfinite(float(v))]
    if not kept:
        return math.nan, None
    mean = statistics.fmean(kept)
    if len(kept) < 2:
        return mean, None
    half = (
        float(student_t.ppf(0.975, len(kept) - 1)) * statistics.stdev(kept) / math.sqrt(len(kept))
    )
    return mean, half


def summarize(rows: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    """Means and 95% intervals over seeds: ``table[task][algorithm][str(m)][metric]``.

    Each metric (``evd``, ``performance``, ``misprediction``) holds ``[mean, half_width]``;
    ``seconds`` holds the mean wall time and ``n`` the number of seeds.

    Args:
        rows: the rows of ``compare.csv`` (dicts with ``task``, ``algorithm``, ``m`` and metrics).
    """
    table: dict[str, Any] = {}
    groups: dict[tuple[str, str, int], list[Mapping[str, Any]]] = {}
    for row in rows:
        groups.setdefault((row["task"], row["algorithm"], int(row["m"])), []).append(row)
    for (task, algorithm, m), members in groups.items():
        entry: dict[str, Any] = {"n": len(members)}
        for metric in ("evd", "performance", "misprediction"):
            entry[metric] = list(confidence_interval([row[metric] for row in members]))
        entry["seconds"] = statistics.fmean(float(row["seconds"]) for row in members)
        table.setdefault(task, {}).setdefault(algorithm, {})[str(m)] = entry
    return table


def target_check(
    table: Mapping[str, Any], *, task_prefix: str = "objectworld", minimum_m: int = 64
) -> list[dict[str, Any]]:
    """Whether the best of our algorithms beats every behavioural-cloning baseline in mean EVD.

    One entry per matching task and ``m >= minimum_m`` where both kinds ran: the best learner,
    the best baseline, their mean EVDs and ``holds``.

    Args:
        table: :func:`summarize`'s table.
        task_prefix: tasks whose label starts with it.
        minimum_m: the smallest ``m`` checked.
    """
    checks = []
    for task, algorithms in table.items():
        if not task.startswith(task_prefix):
            continue
        ms = sorted({int(m) for cells in algorithms.values() for m in cells})
        for m in (m for m in ms if m >= minimum_m):
            scores = {
                name: cells[str(m)]["evd"][0]
                for name, cells in algorithms.items()
                if str(m) in cells
            }
            ours = {name: scores[name] for name in LEARNERS if name in scores}
            theirs = {name: scores[name] for name in BASELINES if name in scores}
            if not ours or not theirs:
                continue
            best = min(ours, key=ours.__getitem__)
            rival = min(theirs, key=theirs.__getitem__)
            checks.append(
                {
                    "task": task,
                    "m": m,
                    "best_learner": best,
                    "best_learner_evd": ours[best],
                    "best_baseline": rival,
                    "best_baseline_evd": theirs[rival],
                    "holds": ours[best] < theirs[rival],
                }
            )
    return checks


def format_table(summary: Mapping[str, Any]) -> str:
    """The Markdown report of :func:`run_compare`'s summary.

    Per task: EVD, performance / expert and misprediction rate (mean ± half-width of the 95%
    t-interval over seeds) and the mean wall time, one row per algorithm and one column per
    ``m``, the lowest mean EVD other than the expert's in bold; then the target check
    (:func:`target_check`) and the cell count and run time.

    Args:
        summary: the summary :func:`run_compare` returns (``table``, ``rows``, ``seconds``;
            ``target`` and ``computed`` are optional).
    """
    metrics = (
        ("evd", "EVD (lower is better)", 3),
        ("performance", "performance / expert", 3),
        ("misprediction", "misprediction rate", 3),
        ("seconds", "wall time of the algorithm (s)", 2),
    )
    lines: list[str] = []
    for task, algorithms in summary["table"].items():
        ms = sorted({int(m) for cells in algorithms.values() for m in cells})
        seeds = max(entry["n"] for cells in algorithms.values() for entry in cells.values())
        best: dict[int, str] = {}
        for m in ms:
            scores = [
                (cells[str(m)]["evd"][0], name)
                for name, cells in algorithms.items()
                if name != "expert" and str(m) in cells and math.isfinite(cells[str(m)]["evd"][0])
            ]
            if scores:
                best[m] = min(scores)[1]
        lines += [f"## {task} ({seeds} seeds; ± is the 95% t-interval's half-width)", ""]
        for metric, title, digits in metrics:
            lines += [
                f"{title}:",
                "",
                "| algorithm | " + " | ".join(f"m = {m}" for m in ms) + " |",
                "|---|" + "---|" * len(ms),
            ]
            for name in (name for name in ALGORITHMS if name in algorithms):
                entries = []
                for m in ms:
                    entry = algorithms[name].get(str(m))
                    text = "" if entry is None else _format_entry(entry[metric], digits)
                    if entry is not None and metric == "evd" and best.get(m) == name:
                        text = f"**{text}**"
                    entries.append(text)
                lines.append(f"| {LABELS[name]} | " + " | ".join(entries) + " |")
            lines.append("")
    for check in summary.get("target", []):
        verdict = "holds" if check["holds"] else "does NOT hold"
        lines.append(
            f"target ({check['task']}, m = {check['m']}): best learner {check['best_learner']} "
            f"EVD {check['best_learner_evd']:.3f} vs best baseline {check['best_baseline']} "
            f"{check['best_baseline_evd']:.3f}: {verdict}"
        )
    lines.append(
        f"{len(summary['rows'])} cells ({summary.get('computed', 0)} computed in this run), "
        f"{summary['seconds']:.0f} s"
    )
    return "\n".join(lines)


def _format_entry(value: Any, digits: int) -> str:
    if not isinstance(value, list):
        return f"{value:.{digits}f}"
    mean, half = value
    if mean is None or not math.isfinite(mean):
        return "n/a"
    return f"{mean:.{digits}f}" if half is None else f"{mean:.{digits}f} ± {half:.{digits}f}"


def plot_compare(table: Mapping[str, Any], out: Path) -> list[Path]:
    """``evd.png`` and ``performance.png``: the metric against ``m`` (log x), one panel per task
    and one line per algorithm with its 95% interval as error bars (needs matplotlib).

    Args:
        table: :func:`summarize`'s table.
        out: the directory to write to.
    """
    from apprenticeship.experiments.plots import _pyplot

    plt = _pyplot()
    paths = []
    for metric, title in (
        ("evd", "expected value difference"),
        ("performance", "performance / expert"),
    ):
        figure, axes = plt.subplots(1, len(table), figsize=(5.5 * len(table), 4.5), squeeze=False)
        for axis, (task, algorithms) in zip(axes[0], table.items(), strict=True):
            for name in ALGORITHMS:
                if name not in algorithms:
                    continue
                cells = algorithms[name]
                ms = sorted(int(m) for m in cells)
                means = [cells[str(m)][metric][0] for m in ms]
                errors = [cells[str(m)][metric][1] or 0.0 for m in ms]
                axis.errorbar(ms, means, yerr=errors, marker="o", capsize=3, label=LABELS[name],
                              linestyle="--" if name in BASELINES else "-")  # fmt: skip
            axis.set_xscale("log")
            axis.set_xlabel("number of expert trajectories m")
            axis.set_ylabel(title)
            axis.set_title(task)
        axes[0][0].legend(fontsize=7)
        figure.tight_layout()
        path = out / f"{metric}.png"
        figure.savefig(path, dpi=100)
        plt.close(figure)
        paths.append(path)
    return paths
