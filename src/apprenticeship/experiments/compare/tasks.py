"""The tasks of ``apprenticeship compare``: their specs and built instances.

Which instance (:class:`TaskSpec`), and the built instance with its true reward, expert and what the
learners may use (:class:`Task`).
"""

from __future__ import annotations

import functools
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, cast

import numpy as np
import scipy.sparse as sp

from apprenticeship._validation import check_positive_int
from apprenticeship.algorithms.multiplicative_weights import Fold
from apprenticeship.data.demonstrations import Demonstrations, rollout
from apprenticeship.experiments.compare.settings import (
    FROZENLAKE_TERMINALS,
    TASKS,
    TRUNCATION_EPS,
)
from apprenticeship.feature_expectations import expected_return, truncation_horizon
from apprenticeship.planning import policy_iteration
from apprenticeship.tabular.mdp import StateRewards, TabularMDP
from apprenticeship.tabular.policies import TabularPolicy
from apprenticeship.worlds.gridworld import gridworld, sample_sparse_weights
from apprenticeship.worlds.toy_text import TerminalMode


@dataclass(frozen=True)
class TaskSpec:
    """One task instance: its name, size and seed (hashable: the cache key of a worker)."""

    name: str
    seed: int
    size: int = 0
    macrocell: int = 0
    horizon: int = 0
    terminal: TerminalMode = "absorbing"

    def __post_init__(self) -> None:
        if self.name not in TASKS:
            raise ValueError(f"unknown task {self.name!r}; choose from {', '.join(TASKS)}")
        if self.terminal not in FROZENLAKE_TERMINALS:
            raise ValueError(
                f"terminal must be one of {', '.join(FROZENLAKE_TERMINALS)}, got {self.terminal!r}"
            )
        check_positive_int(self.seed, "seed", minimum=0)
        if self.name != "frozenlake":
            check_positive_int(self.size, "size", minimum=2)
        if self.name == "gridworld":
            check_positive_int(self.macrocell, "macrocell", minimum=1)
        check_positive_int(self.horizon, "horizon", minimum=0)

    @property
    def label(self) -> str:
        """The task as the tables name it, e.g. ``"gridworld 32x32"``.

        ``", H = 8"`` is appended for demonstrations shorter than the default, ``", sink"``
        for FrozenLake's sink model.
        """
        if self.name == "frozenlake":
            return "frozenlake 4x4" + (", sink" if self.terminal == "sink" else "")
        name = f"{self.name} {self.size}x{self.size}"
        return f"{name}, H = {self.horizon}" if self.horizon else name

    @classmethod
    def from_parameters(cls, parameters: Mapping[str, Any]) -> TaskSpec:
        """The task a sweep cell's parameters name.

        ``task`` and ``seed``, and ``size``, ``macrocell``, ``horizon`` and ``terminal``
        where the task has them (see :meth:`CompareSettings.task_parameters`).

        Example:
            >>> from apprenticeship.experiments.compare import TaskSpec
            >>> TaskSpec.from_parameters({"task": "gridworld", "seed": 1, "size": 8,
            ...                           "macrocell": 4, "m": 4}).label
            'gridworld 8x8'
        """
        return cls(
            name=str(parameters["task"]),
            seed=int(parameters["seed"]),
            size=int(parameters.get("size", 0)),
            macrocell=int(parameters.get("macrocell", 0)),
            horizon=int(parameters.get("horizon", 0)),
            terminal=cast(TerminalMode, str(parameters.get("terminal", "absorbing"))),
        )


@dataclass(frozen=True, eq=False)
class Task:
    """A built task instance: the model, the true reward, its expert and what learners may use.

    Attributes:
        spec: what was built.
        mdp: the model the learners see (features, dynamics, ``D``, ``gamma``).
        true_reward: the true state reward ``r*``, shape ``(S,)``.
        expert: the optimal policy for ``r*`` (Howard's policy iteration, exact).
        expert_value: ``J(expert)`` from ``D`` under ``r*``.
        random_value: ``J`` of the uniformly random policy, the level a learner must beat.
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
    random_value: float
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
        mdp, true_reward = _frozenlake(spec.terminal)
        fold = "complement"
    expert = policy_iteration(mdp, StateRewards(true_reward)).policy
    full = truncation_horizon(mdp.gamma, TRUNCATION_EPS)
    uniform = TabularPolicy(np.full((mdp.n_states, mdp.n_actions), 1.0 / mdp.n_actions))
    return Task(
        spec=spec,
        mdp=mdp,
        true_reward=true_reward,
        expert=expert,
        expert_value=expected_return(mdp, expert, StateRewards(true_reward)),
        random_value=expected_return(mdp, uniform, StateRewards(true_reward)),
        horizon=spec.horizon or full,
        finite_horizon=0 < spec.horizon < full,
        fold=fold,
        groups=feature_groups(mdp),
    )


def _frozenlake(terminal: TerminalMode) -> tuple[TabularMDP, np.ndarray]:
    """FrozenLake 4 x 4 with absorbing terminal states or with the sink.

    The true reward is ``1 - gamma`` per step in the goal (absorbing) or ``1`` once in the goal
    (sink): the value of every policy is ``E[gamma^T]``, ``T`` the step the goal is reached, in
    both.
    """
    import gymnasium

    from apprenticeship.worlds.toy_text import from_gymnasium

    env = gymnasium.make("FrozenLake-v1")
    try:
        mdp = from_gymnasium(env, terminal=terminal, gamma=0.99)
        unwrapped: Any = env.unwrapped
        goal = np.asarray(unwrapped.desc).ravel() == b"G"
    finally:
        env.close()
    true_reward = np.zeros(mdp.n_states)
    true_reward[: goal.size][goal] = 1.0 - mdp.gamma if terminal == "absorbing" else 1.0
    return mdp, true_reward


def feature_groups(mdp: TabularMDP) -> np.ndarray | None:
    """The index of every state's feature vector among the distinct ones (``None``: all differ).

    Args:
        mdp: the model whose feature rows are grouped.
    """
    features = mdp.features
    dense = features.toarray() if sp.issparse(features) else np.asarray(features)
    _, groups = np.unique(dense, axis=0, return_inverse=True)
    groups = np.asarray(groups, dtype=np.int64).ravel()
    return None if int(groups.max()) + 1 == mdp.n_states else groups


@functools.lru_cache(maxsize=4)
def task_demonstrations(spec: TaskSpec, m: int) -> Demonstrations:
    """The ``m`` expert demonstrations of task ``spec``, once per process.

    ``m`` trajectories of the task's horizon, drawn from
    ``numpy.random.default_rng([seed, m])``.

    Args:
        spec: the task.
        m: the number of trajectories.
    """
    task = build_task(spec)
    return rollout(task.mdp, task.expert, m, task.horizon, np.random.default_rng([spec.seed, m]))
