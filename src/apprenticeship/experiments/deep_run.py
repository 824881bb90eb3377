"""A saved deep run, loadable without the command that made it: every component and the mixture.

``apprenticeship learn --env ENV_ID --out DIR`` commits, beside the result and the inner
loop's checkpoint, ``components/`` (``pi_0`` and every response, as arrays:
:mod:`apprenticeship.envs.policy_files`) and ``run.json`` (the environment's id, the learner,
``gamma``, the Monte Carlo horizon, the feature specification and the demonstrations' returns
on the environment's own reward where the file has rewards). :func:`load_deep_run` rebuilds
them: :meth:`DeepRun.mixture_policy` is the mixture the guarantee is about, one component
drawn per episode.
"""

from __future__ import annotations

import dataclasses
import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from apprenticeship.algorithms.result import ApprenticeshipResult, load_committed_result
from apprenticeship.data.demonstrations import Demonstrations
from apprenticeship.data.storage import CommittedDirectory, DirectoryWriter
from apprenticeship.errors import ResultFormatError

__all__ = [
    "COMPONENTS_PREFIX",
    "RUN_KIND",
    "DeepRun",
    "RunDescription",
    "load_deep_run",
    "stage_deep_run",
]

#: What a deep run's directory holds (its manifest's kind).
RUN_KIND = "deep learn run"
#: Where a deep run's components are saved inside its directory.
COMPONENTS_PREFIX = "components/"
RUN_DESCRIPTION = "run.json"


@dataclass(frozen=True)
class RunDescription:
    """What rebuilding and evaluating a deep run needs besides its arrays (``run.json``).

    Attributes:
        environment: the Gymnasium id (``gymnasium.make(environment)``).
        learner: ``"ppo"``, ``"sac"`` or ``"dqn"`` (what :func:`export` builds).
        gamma, horizon: the run's discount and the episode cut-off of its Monte Carlo ``mu``.
        features: the feature specification (``rbf:5``, ...).
        demonstration_returns: each demonstration's undiscounted return on the environment's
            reward, ``None`` when the file has no rewards.
    """

    environment: str
    learner: str
    gamma: float
    horizon: int
    features: str
    demonstration_returns: tuple[float, ...] | None = None

    def __post_init__(self) -> None:
        if not self.environment:
            raise ValueError("a run description needs the environment's id")
        if self.learner not in ("ppo", "sac", "dqn"):
            raise ValueError(f"learner must be 'ppo', 'sac' or 'dqn', got {self.learner!r}")
        if not 0.0 <= self.gamma < 1.0 or self.horizon < 1:
            raise ValueError("gamma must be in [0, 1) and horizon >= 1")

    @classmethod
    def of(
        cls,
        environment: str,
        learner: str,
        gamma: float,
        horizon: int,
        features: str,
        demonstrations: Demonstrations,
    ) -> RunDescription:
        """The description of a run learning from ``demonstrations``."""
        returns = None
        if demonstrations.rewards is not None:
            returns = tuple(
                float(np.sum(np.asarray(trajectory.rewards))) for trajectory in demonstrations
            )
        return cls(environment, learner, float(gamma), int(horizon), features, returns)


@dataclass(frozen=True)
class DeepRun:
    """A deep run read back: its result with the rebuilt policies, and its description."""

    result: ApprenticeshipResult
    description: RunDescription

    @property
    def components(self) -> tuple[Any, ...]:
        """``pi_0 .. pi_n``: batch policies ``policy(observations) -> actions``."""
        return self.result.policies

    def mixture_policy(self) -> Any:
        """The mixture (an :class:`~apprenticeship.envs.policies.EpisodeMixturePolicy`)."""
        return self.result.episode_mixture_policy()

    def make_env(self, render_mode: str | None = None) -> Any:
        """A new environment of the run (Gymnasium's ``make``), with this package's registered."""
        import gymnasium

        import apprenticeship.envs  # noqa: F401 - registers the package's environments

        if render_mode is None:
            return gymnasium.make(self.description.environment)
        return gymnasium.make(self.description.environment, render_mode=render_mode)


def stage_deep_run(
    writer: DirectoryWriter, policies: Sequence[Any], description: RunDescription
) -> None:
    """Stage the components and ``run.json`` of a deep run (with its result and checkpoint)."""
    from apprenticeship.envs.policy_files import stage_policies

    stage_policies(writer, policies, COMPONENTS_PREFIX)
    writer.add_json(RUN_DESCRIPTION, dataclasses.asdict(description))


def load_deep_run(directory: str | os.PathLike[str]) -> DeepRun:
    """Read a deep run saved with ``--out``: its result, every component rebuilt, its description.

    No pickle; nothing from the original command is needed.

    Raises:
        ResultFormatError: the directory is not a committed deep run, or its files are damaged.
        CheckpointFormatError: a component cannot be rebuilt.
    """
    from apprenticeship.envs.policy_files import load_policies

    folder = Path(directory)
    committed = CommittedDirectory.open(folder, RUN_KIND, error=ResultFormatError)
    if RUN_DESCRIPTION not in committed:
        raise ResultFormatError(
            f"{folder} holds no {RUN_DESCRIPTION}: it was saved before deep runs kept their "
            "components; run it again to evaluate it"
        )
    stored = committed.read_json(RUN_DESCRIPTION)
    try:
        returns = stored.get("demonstration_returns")
        description = RunDescription(
            environment=str(stored["environment"]),
            learner=str(stored["learner"]),
            gamma=float(stored["gamma"]),
            horizon=int(stored["horizon"]),
            features=str(stored["features"]),
            demonstration_returns=None if returns is None else tuple(map(float, returns)),
        )
    except (KeyError, TypeError, ValueError, AttributeError) as error:
        raise ResultFormatError(f"{folder / RUN_DESCRIPTION} is malformed ({error})") from None
    result = load_committed_result(committed)
    policies = load_policies(committed, COMPONENTS_PREFIX)
    if len(policies) != len(result.history):
        raise ResultFormatError(
            f"{folder}: {len(policies)} components for {len(result.history)} iterations"
        )
    weights = np.asarray(result.mixture_weights)
    if weights.shape[0] != len(policies):
        raise ResultFormatError(f"{folder}: the mixture weights do not match the components")
    return DeepRun(dataclasses.replace(result, policies=tuple(policies)), description)
