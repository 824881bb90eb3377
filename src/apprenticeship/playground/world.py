"""A session's gridworld: the model, the hidden true reward and the demonstrations.

Everything is the library's: :func:`apprenticeship.gridworld` builds the model (the paper's noisy
compass moves), :func:`apprenticeship.sample_sparse_weights` the paper's sparse reward,
:meth:`apprenticeship.TabularMDP.sample_next_states` (with the session's seeded generator) each
step a person demonstrates, :func:`apprenticeship.rollout` the optimal expert's trajectories and
:func:`apprenticeship.empirical_feature_expectations` ``mu_E``.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from functools import cached_property
from typing import Any

import numpy as np
import scipy.sparse as sp

import apprenticeship as ap
from apprenticeship.playground.limits import (
    MAX_EXPERT_TRAJECTORIES,
    MAX_EXPERT_TRANSITIONS,
    MAX_FEATURES,
    MAX_GRID_SIZE,
    MAX_HORIZON,
    MAX_MANUAL_STEPS,
    MAX_TRAJECTORIES,
    MAX_TRANSITIONS,
    MIN_GRID_SIZE,
    BadRequestError,
    get_choice,
    get_float,
    get_int,
    get_vector,
)

#: Action names, indexed like the library's gridworld: north, east, south, west.
ACTIONS = ("north", "east", "south", "west")


@dataclass(frozen=True)
class GridConfig:
    """A gridworld's parameters, as validated from a request."""

    size: int = 16
    macrocell: int = 4
    gamma: float = 0.95
    slip: float = 0.3
    seed: int = 0

    @classmethod
    def from_request(cls, body: Mapping[str, Any]) -> GridConfig:
        """The grid the request asks for, validated.

        ``size`` is up to 64, ``macrocell`` divides it; ``gamma``, ``slip`` and ``seed`` are
        checked too.
        """
        size = get_int(body, "size", 16, MIN_GRID_SIZE, MAX_GRID_SIZE)
        macrocell = get_int(body, "macrocell", 4, 1, size)
        if size % macrocell:
            raise BadRequestError(f"macrocell ({macrocell}) must divide the grid size ({size})")
        if (size // macrocell) ** 2 > MAX_FEATURES:
            raise BadRequestError(
                f"{(size // macrocell) ** 2} macrocells is too many (at most {MAX_FEATURES}); "
                "choose larger macrocells"
            )
        gamma = get_float(body, "gamma", 0.95, 0.0, 0.995)
        slip = get_float(body, "slip", 0.3, 0.0, 1.0)
        seed = get_int(body, "seed", 0, 0, 2**31 - 1)
        return cls(size, macrocell, gamma, slip, seed)


class GridWorld:
    """The gridworld of one session (not thread-safe: the session serialises access)."""

    def __init__(self, config: GridConfig) -> None:
        self.config = config
        self.mdp = ap.gridworld(config.size, config.macrocell, slip=config.slip, gamma=config.gamma)
        self.cells = ap.macrocell_of_states(config.size, config.macrocell)
        self.rng = np.random.default_rng(config.seed)
        self.true_weights = ap.sample_sparse_weights(self.mdp.n_features, self.rng)
        self.trajectories: list[ap.Trajectory] = []
        self.current: tuple[list[int], list[int]] | None = None

    # ------------------------------------------------------------------ true reward
    def set_reward(self, body: Mapping[str, Any]) -> None:
        """Set the true reward weights as the request's ``mode`` says.

        ``mode`` is ``random`` (the paper's sparse draw), ``cell`` (one macrocell's weight)
        or ``weights`` (all of them).
        """
        mode = get_choice(body, "mode", "random", ("random", "cell", "weights"))
        k = self.mdp.n_features
        if mode == "random":
            zero = get_float(body, "zero_probability", 0.9, 0.0, 0.99)
            weights = ap.sample_sparse_weights(k, self.rng, zero_probability=zero)
        elif mode == "cell":
            cell = get_int(body, "cell", None, 0, k - 1)
            weights = self.true_weights.copy()
            weights[cell] = get_float(body, "value", None, -1.0, 1.0)
        else:
            weights = np.array(get_vector(body, "weights", k, -1.0, 1.0))
        self.true_weights = np.asarray(weights, dtype=np.float64)
        self.__dict__.pop("expert", None)

    @cached_property
    def expert(self) -> ap.PlanningResult:
        """The optimal policy for the true reward (Howard's policy iteration: exact)."""
        return ap.policy_iteration(self.mdp, ap.FeatureWeights(self.true_weights))

    @property
    def true_state_rewards(self) -> np.ndarray:
        """``R*(s) = w* . phi(s)``."""
        return np.asarray(self.true_weights[self.cells])

    # ------------------------------------------------------------------ demonstrations
    def start(self, body: Mapping[str, Any]) -> int:
        """Begin a hand-made trajectory at ``state`` (or a draw from ``D`` when absent)."""
        if body.get("state") is None:
            state = int(self.mdp.sample_initial_states(1, self.rng)[0])
        else:
            state = get_int(body, "state", None, 0, self.mdp.n_states - 1)
        self._check_capacity(1, 0)
        self.current = ([state], [])
        return state

    def step(self, body: Mapping[str, Any]) -> dict[str, Any]:
        """One demonstrated action: the next state is drawn from ``P(. | s, a)``."""
        if self.current is None:
            raise BadRequestError("start a trajectory first (click a cell or press Space)", 409)
        action = body.get("action")
        if isinstance(action, str) and action in ACTIONS:
            action = ACTIONS.index(action)
        action = get_int({"action": action}, "action", None, 0, len(ACTIONS) - 1)
        states, actions = self.current
        if len(actions) >= MAX_MANUAL_STEPS:
            raise BadRequestError(f"a trajectory may have at most {MAX_MANUAL_STEPS} steps", 409)
        self._check_capacity(0, 1)
        following = self.mdp.sample_next_states(
            np.array([states[-1]]), np.array([action]), self.rng
        )
        states.append(int(following[0]))
        actions.append(action)
        return {"state": states[-1], "action": action, "steps": len(actions)}

    def finish(self) -> int:
        """Keep the hand-made trajectory (if it has a step); returns the number kept."""
        if self.current is not None and self.current[1]:
            states, actions = self.current
            self.trajectories.append(
                ap.Trajectory(observations=np.array(states), actions=np.array(actions))
            )
        self.current = None
        return len(self.trajectories)

    def discard(self) -> None:
        """Drop the hand-made trajectory in progress."""
        self.current = None

    def expert_demonstrations(self, body: Mapping[str, Any]) -> int:
        """``m`` trajectories of ``horizon`` steps of the optimal policy (noisy dynamics).

        Without a ``horizon``, the trajectories are :func:`apprenticeship.truncation_horizon`
        long for a truncation error of at most 0.01 per feature (917 steps at gamma 0.99), so
        that ``mu_E`` is reachable by the (infinite-horizon) apprentice.
        """
        m = get_int(body, "m", 10, 1, MAX_EXPERT_TRAJECTORIES)
        automatic = min(ap.truncation_horizon(self.mdp.gamma, 0.01), MAX_HORIZON)
        horizon = get_int(body, "horizon", automatic, 1, MAX_HORIZON)
        if m * horizon > MAX_EXPERT_TRANSITIONS:
            raise BadRequestError(
                f"m * horizon = {m} * {horizon} must be at most {MAX_EXPERT_TRANSITIONS}"
            )
        self._check_capacity(m, m * horizon)
        demos = ap.rollout(self.mdp, self.expert.policy, m, horizon, self.rng)
        self.trajectories.extend(demos)
        return m

    def add(self, demos: ap.Demonstrations) -> None:
        """Add loaded demonstrations after checking they are states and actions of this grid."""
        observations = np.asarray(demos.observations)
        actions = np.asarray(demos.actions)
        if observations.ndim != 1 or observations.dtype.kind not in "iu":
            raise BadRequestError("the demonstrations' observations must be integer state indices")
        if actions.ndim != 1 or actions.dtype.kind not in "iu":
            raise BadRequestError("the demonstrations' actions must be integer action indices")
        n = self.mdp.n_states
        if observations.size and (observations.min() < 0 or observations.max() >= n):
            raise BadRequestError(
                f"the observations must be states 0 .. {n - 1} of this {n}-cell grid"
            )
        if actions.size and (actions.min() < 0 or actions.max() >= len(ACTIONS)):
            raise BadRequestError("the actions must be 0 .. 3 (north, east, south, west)")
        self._check_capacity(len(demos), demos.n_transitions)
        self.trajectories.extend(demos)

    def _check_capacity(self, trajectories: int, transitions: int) -> None:
        if len(self.trajectories) + trajectories > MAX_TRAJECTORIES:
            raise BadRequestError(f"a session holds at most {MAX_TRAJECTORIES} trajectories", 409)
        if self.n_transitions + transitions > MAX_TRANSITIONS:
            raise BadRequestError(f"a session holds at most {MAX_TRANSITIONS} transitions", 409)

    @property
    def n_transitions(self) -> int:
        """Transitions held (the trajectory in progress included)."""
        held = sum(len(trajectory) for trajectory in self.trajectories)
        return held + (len(self.current[1]) if self.current is not None else 0)

    def demonstrations(self) -> ap.Demonstrations:
        """The kept trajectories as the library's dataset, or a 409 when there are none."""
        if not self.trajectories:
            raise BadRequestError("no demonstrations yet: demonstrate or let the expert do it", 409)
        return ap.Demonstrations.from_trajectories(
            self.trajectories, metadata={"source": "apprenticeship playground", **self.metadata}
        )

    @property
    def metadata(self) -> dict[str, Any]:
        """The grid's parameters, stored with exported demonstrations."""
        c = self.config
        return {"size": c.size, "macrocell": c.macrocell, "gamma": c.gamma, "slip": c.slip}

    def learner_mdp(self, demos: ap.Demonstrations) -> ap.TabularMDP:
        """The model the apprentice is scored on.

        This grid's dynamics started from the demonstrations' own start distribution (the
        empirical law of their first states), so that ``mu_E`` and the apprentice's ``mu``
        count the same starts wherever a person clicked.
        """
        firsts = np.array([int(trajectory.observations[0]) for trajectory in demos])
        starts = np.bincount(firsts, minlength=self.mdp.n_states) / firsts.size
        return ap.TabularMDP(self.mdp.transitions, self.mdp.features, starts, self.mdp.gamma)

    def expert_standard_error(self, demos: ap.Demonstrations) -> np.ndarray | None:
        """The standard error of each feature of ``mu_E``; ``None`` for a single trajectory.

        The per-trajectory discounted sums' standard deviation over ``sqrt(m)``.
        """
        if len(demos) < 2:
            return None
        sums = ap.discounted_feature_sums(demos, self.mdp, self.mdp.gamma)
        return np.asarray(sums.std(axis=0, ddof=1) / np.sqrt(len(demos)))

    def mu_expert(self, demos: ap.Demonstrations) -> np.ndarray:
        """``mu_E`` of the demonstrations (the library's estimator)."""
        return ap.empirical_feature_expectations(demos, self.mdp, self.mdp.gamma)

    def expert_occupancy(self, demos: ap.Demonstrations) -> np.ndarray:
        """The demonstrations' discounted state visits ``(1/m) sum_i sum_t gamma^t 1[s_t = s]``."""
        identity = sp.identity(self.mdp.n_states, format="csr")
        return ap.empirical_feature_expectations(demos, identity, self.mdp.gamma)

    # ------------------------------------------------------------------ views
    def summary(self) -> dict[str, Any]:
        """What the page draws of the world."""
        c = self.config
        current = None
        if self.current is not None:
            current = {"states": self.current[0], "actions": self.current[1]}
        recent = [t.observations.tolist() for t in self.trajectories[-20:]]
        return {
            "size": c.size,
            "macrocell": c.macrocell,
            "gamma": c.gamma,
            "slip": c.slip,
            "seed": c.seed,
            "n_features": self.mdp.n_features,
            "true_weights": self.true_weights.tolist(),
            "true_rewards": self.true_state_rewards.tolist(),
            "n_trajectories": len(self.trajectories),
            "n_transitions": self.n_transitions,
            "current": current,
            "recent_trajectories": recent,
        }

    def clear(self) -> None:
        """Forget every demonstration."""
        self.trajectories.clear()
        self.current = None
