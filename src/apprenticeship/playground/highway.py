"""The playground's highway mode: drive the paper's highway, then learn your style from it.

The model is the library's exact 6,655-state highway (:func:`apprenticeship.highway_mdp`, see
:mod:`apprenticeship.worlds.highway`). A drive starts where the model starts (middle lane,
stationary traffic: :func:`~apprenticeship.worlds.highway.start_distribution`); every step the
server draws the next state from the model's transitions with the session's generator
(:meth:`~apprenticeship.TabularMDP.sample_next_states`), so a drive in the browser is a sample
path of the same model the apprentice plans on.

Learning follows the library's reproduction of Table 1
(:mod:`apprenticeship.experiments.reproductions.highway`): ``mu_E`` is the drive's time average
``Phi^T D / (1 - gamma)`` with ``D`` its empirical state distribution, and the apprentice is
scored from that same ``D`` (the drive's own start distribution), so a stationary driver's
``mu_E`` is exactly reachable. Its standard error comes from batch means (the drive cut into
:data:`BATCHES` consecutive blocks); the run also stops once the margin is within that noise
(``stop_within_noise``). A run is the library's step iterator
(:func:`~apprenticeship.apprenticeship_learning_steps`, :func:`~apprenticeship.mwal_steps`)
with exact planning (:class:`~apprenticeship.TabularInnerLoop`), advanced by ``next()`` in the
request: one iteration per step, so stepping and one uninterrupted call agree.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from functools import cache
from typing import Any

import numpy as np

import apprenticeship as ap
from apprenticeship.experiments.reproductions.highway import (
    COLUMNS,
    DEMONSTRATION_STEPS,
    STYLES,
)
from apprenticeship.playground.limits import BadRequestError, get_choice, get_float, get_int
from apprenticeship.worlds import highway

#: Longest drive (steps) and most kept drives per session.
MAX_DRIVE_STEPS = 3000
MAX_DRIVES = 12
#: Blocks of a drive for the batch-means standard error of ``mu_E``.
BATCHES = 12
#: Shortest drive that can be learned from (a few steps per batch).
MIN_LEARN_STEPS = 5 * BATCHES
#: z of the noise floor: the run stops once ``margin - z se(margin) <= eps``.
NOISE_Z = 1.96
#: Most outer iterations of a highway run.
MAX_HIGHWAY_ITERATIONS = 200
HIGHWAY_ALGORITHMS = ("projection", "max_margin", "mwal")
#: Table 1's columns, then the time spent one cell behind a car in the own lane.
TABLE_COLUMNS = (*COLUMNS, "tailgating")
TAILGATING = highway.N_POSITIONS + (-1 - highway.REL_MIN)
FEATURE_NAMES = (
    *highway.POSITION_NAMES,
    *(
        "collision" if rel == 0 else f"car {-rel} ahead" if rel < 0 else f"car {rel} behind"
        for rel in range(highway.REL_MIN, highway.REL_MAX + 1)
    ),
)


def table_row(mu: np.ndarray, gamma: float) -> list[float]:
    """Table 1's columns (and tailgating) of ``mu``: ``(1 - gamma)`` time fractions."""
    scaled = (1.0 - gamma) * highway.FEATURE_SCALE * np.asarray(mu)[: highway.N_FEATURES]
    order = [highway.COLLISION, *range(highway.N_POSITIONS), TAILGATING]
    return [float(scaled[index]) for index in order]


def state_view(state: int) -> dict[str, Any]:
    """A state as the page draws it: own lateral position, each lane's car (``rel`` or None)."""
    position, lanes = highway.decode([state])
    rel = [None if code == highway.NO_CAR else int(code) + highway.REL_MIN for code in lanes[0]]
    return {"state": int(state), "position": int(position[0]), "cars": rel}


@cache
def _model() -> ap.TabularMDP:
    return highway.highway_mdp()


@cache
def style_expert(style: str) -> ap.TabularPolicy:
    """The planned expert of one of the paper's five styles (as in the reproduction)."""
    return ap.policy_iteration(_model(), np.asarray(STYLES[style]), evaluation_sweeps=20).policy


@dataclass(frozen=True)
class Drive:
    """A kept drive: its name, states ``s_0 .. s_T`` and the actions between them."""

    name: str
    states: np.ndarray
    actions: np.ndarray

    def __post_init__(self) -> None:
        if self.states.ndim != 1 or self.states.size != self.actions.size + 1:
            raise ValueError("a drive needs one more state than actions")

    @property
    def distribution(self) -> np.ndarray:
        """The empirical state distribution ``D`` of the drive."""
        return np.bincount(self.states, minlength=highway.N_STATES) / self.states.size

    def mu_expert(self, mdp: ap.TabularMDP) -> np.ndarray:
        """``mu_E = Phi^T D / (1 - gamma)``: the drive's time average in the units of ``mu``."""
        return np.asarray(mdp.features.T @ self.distribution).ravel() / (1.0 - mdp.gamma)

    def standard_error(self, mdp: ap.TabularMDP) -> np.ndarray:
        """The batch-means standard error of :meth:`mu_expert`, per feature."""
        blocks = np.array_split(self.states, BATCHES)
        means = np.array([np.asarray(mdp.features[block].mean(axis=0)).ravel() for block in blocks])
        return means.std(axis=0, ddof=1) / math.sqrt(BATCHES) / (1.0 - mdp.gamma)

    def summary(self, mdp: ap.TabularMDP) -> dict[str, Any]:
        """Name, length, Table 1's row and its standard errors."""
        row = table_row(self.mu_expert(mdp), mdp.gamma)
        errors = table_row(self.standard_error(mdp), mdp.gamma)
        return {"name": self.name, "steps": int(self.actions.size), "row": row, "row_se": errors}


class HighwayLearning:
    """One learning run on one drive, advanced synchronously by :meth:`advance`."""

    def __init__(self, drive: Drive, algorithm: str, eps: float, max_iterations: int) -> None:
        self.drive = drive
        self.algorithm = algorithm
        self.eps = eps
        self.max_iterations = max_iterations
        base = _model()
        self.mdp = highway.highway_mdp(initial=drive.distribution)
        self.mu_expert = drive.mu_expert(base)
        self.expert_error = drive.standard_error(base)
        inner = ap.TabularInnerLoop(self.mdp)
        if algorithm == "mwal":  # signs unknown: the folded game on [phi, -phi]
            self.steps = ap.mwal_steps(
                self.mu_expert, inner, eps=eps, n_iterations=max_iterations, fold="negate", seed=0
            )
        else:
            self.steps = ap.apprenticeship_learning_steps(
                self.mu_expert,
                inner,
                algorithm="projection" if algorithm == "projection" else "max_margin",
                eps=eps,
                max_iterations=max_iterations,
                seed=0,
                expert_standard_error=self.expert_error,
                stop_within_noise=NOISE_Z,
            )
        self.result: ap.ApprenticeshipResult | None = None
        self.finished = False

    def advance(self, to_end: bool) -> list[dict[str, Any]]:
        """Take the next iteration (or all the rest) with ``next()``; their events."""
        if self.finished:
            raise BadRequestError("the run is over: start another", 409)
        events = []
        for step in self.steps:
            events.append(self._event(step.record))
            if step.last or not to_end:
                break
        self.finished = self.steps.finished
        self.result = self.steps.result()
        return events

    def _event(self, record: ap.IterationRecord) -> dict[str, Any]:
        k = highway.N_FEATURES
        weights = None
        if record.weights is not None:
            raw = np.asarray(record.weights)
            weights = (raw[:k] - raw[k:] if raw.size == 2 * k else raw).tolist()
        se = record.margin_standard_error
        if self.algorithm == "mwal":  # its margin is a largest shortfall: one feature's noise
            se = float(self.expert_error.max())
        return {
            "iteration": record.iteration,
            "margin": record.margin,
            "margin_se": se,
            "weights": weights,
            "row": table_row(record.feature_expectations, self.mdp.gamma),
        }

    def status(self) -> dict[str, Any]:
        """The run's state, the mixture's Table 1 row and the library's stop reason."""
        assert self.result is not None
        result = self.result
        mixture_mu = np.asarray(result.mixture_feature_expectations)[: highway.N_FEATURES]
        gap = mixture_mu - self.mu_expert
        return {
            "algorithm": self.algorithm,
            "eps": self.eps,
            "z": NOISE_Z,
            "max_iterations": self.max_iterations,
            "finished": self.finished,
            "iterations": result.iterations,
            "stop_reason": result.stop_reason if self.finished else None,
            "drive": self.drive.name,
            "expert_row": table_row(self.mu_expert, self.mdp.gamma),
            "expert_row_se": table_row(self.expert_error, self.mdp.gamma),
            "mixture_row": table_row(mixture_mu, self.mdp.gamma),
            "mixture_weights": result.mixture_weights.tolist(),
            "mixture_distance": float(np.linalg.norm(gap)),
            "expert_error_norm": float(np.linalg.norm(self.expert_error)),
        }

    def mixture(self) -> ap.MixturePolicy:
        """The mixture policy so far."""
        assert self.result is not None
        return self.result.mixture_policy()


class HighwayWorld:
    """A session's highway: the drive in progress, the kept drives and the learning run."""

    def __init__(self, seed: int = 0) -> None:
        self.mdp = _model()
        self.rng = np.random.default_rng(seed)
        self.drives: list[Drive] = []
        self.current: tuple[list[int], list[int]] | None = None
        self.learning: HighwayLearning | None = None

    # ------------------------------------------------------------------ driving
    def start(self) -> dict[str, Any]:
        """A new drive from the model's start distribution (the drive in progress is dropped)."""
        state = int(self.mdp.sample_initial_states(1, self.rng)[0])
        self.current = ([state], [])
        return {**state_view(state), "t": 0}

    def step(self, body: Mapping[str, Any]) -> dict[str, Any]:
        """Take one step of the drive; the next state is drawn from the model.

        ``action`` is 0..4: left, middle, right lane; off-road left, right.
        """
        if self.current is None:
            raise BadRequestError("start a drive first", 409)
        action = get_int(body, "action", None, 0, highway.N_ACTIONS - 1)
        states, actions = self.current
        if len(actions) >= MAX_DRIVE_STEPS:
            raise BadRequestError(f"a drive has at most {MAX_DRIVE_STEPS} steps: keep it", 409)
        following = self.mdp.sample_next_states(
            np.array([states[-1]]), np.array([action]), self.rng
        )
        states.append(int(following[0]))
        actions.append(action)
        return {**state_view(states[-1]), "t": len(actions)}

    def keep(self, name: str | None = None) -> Drive:
        """Keep the drive in progress (at least :data:`MIN_LEARN_STEPS` steps)."""
        if self.current is None or len(self.current[1]) < MIN_LEARN_STEPS:
            raise BadRequestError(f"drive at least {MIN_LEARN_STEPS} steps before keeping it", 409)
        states, actions = self.current
        self.current = None
        count = sum(drive.name.startswith("your drive") for drive in self.drives)
        return self._add(
            Drive(name or f"your drive {count + 1}", np.array(states), np.array(actions))
        )

    def discard(self) -> None:
        """Drop the drive in progress."""
        self.current = None

    def preset(self, body: Mapping[str, Any]) -> Drive:
        """One of the paper's five styles demonstrated by its planned expert (``steps`` long)."""
        style = get_choice(body, "style", "nice", tuple(STYLES))
        steps = get_int(body, "steps", DEMONSTRATION_STEPS, MIN_LEARN_STEPS, MAX_DRIVE_STEPS)
        demo = ap.rollout(self.mdp, style_expert(style), 1, steps, self.rng)
        return self._add(Drive(f"{style} (scripted)", demo.observations, demo.actions))

    def _add(self, drive: Drive) -> Drive:
        if len(self.drives) >= MAX_DRIVES:
            self.drives.pop(0)
        self.drives.append(drive)
        return drive

    def drive(self, index: int | None) -> Drive:
        """A kept drive by index (default the latest)."""
        if not self.drives:
            raise BadRequestError("no drive yet: drive, or let a preset style drive", 409)
        return self.drives[-1 if index is None else index]

    def replay(self, index: int | None) -> dict[str, Any]:
        """A kept drive's states (decoded) for the replay."""
        drive = self.drive(index)
        return {"name": drive.name, "frames": [state_view(int(s)) for s in drive.states]}

    # ------------------------------------------------------------------ learning
    def learn(self, body: Mapping[str, Any]) -> HighwayLearning:
        """Start a run on a kept drive.

        The request gives ``drive`` (index), ``algorithm``, ``eps`` and ``max_iterations``.
        """
        self.drive(None)  # a 409 without any drive
        count = len(self.drives)
        index = get_int(body, "drive", count - 1, -count, count - 1)
        algorithm = get_choice(body, "algorithm", "projection", HIGHWAY_ALGORITHMS)
        eps = get_float(body, "eps", 0.5, 0.0, 1e3)
        if algorithm == "mwal" and eps == 0.0:
            raise BadRequestError("MWAL needs eps > 0")
        cap = get_int(body, "max_iterations", 50, 1, MAX_HIGHWAY_ITERATIONS)
        self.learning = HighwayLearning(self.drive(index), algorithm, eps, cap)
        return self.learning

    def learned_drive(self, steps: int) -> dict[str, Any]:
        """The learned mixture driving from the drive's first state, with its Table 1 row.

        A component is drawn at ``t = 0``; the row is that episode's.
        """
        if self.learning is None or self.learning.result is None:
            raise BadRequestError("learn first", 409)
        start = np.zeros(highway.N_STATES)
        start[int(self.learning.drive.states[0])] = 1.0
        model = highway.highway_mdp(initial=start)
        demo = ap.rollout(model, self.learning.mixture(), 1, steps, self.rng)
        states = demo.observations
        episode = Drive("learned", states, demo.actions)
        return {
            "frames": [state_view(int(s)) for s in states],
            "component": demo.metadata.get("components", [0])[0],
            "row": table_row(episode.mu_expert(self.mdp), self.mdp.gamma),
        }

    def summary(self) -> dict[str, Any]:
        """The kept drives with their Table 1 rows, and the drive in progress."""
        return {
            "columns": list(TABLE_COLUMNS),
            "features": list(FEATURE_NAMES),
            "styles": list(STYLES),
            "default_steps": DEMONSTRATION_STEPS,
            "min_steps": MIN_LEARN_STEPS,
            "drives": [drive.summary(self.mdp) for drive in self.drives],
            "driving": None if self.current is None else len(self.current[1]),
        }
