"""An end-to-end apprenticeship run on a tabular task: the engine of ``apprenticeship learn``.

Build a task (the paper's gridworld, a random MDP or Gymnasium's FrozenLake) with a known true
reward, plan the expert, sample ``m`` demonstrations, estimate ``mu_E``, run projection or
max-margin with the exact tabular inner loop, and measure the result against the true reward.
A saved run (:func:`save_run`) is read back for its figures by :func:`run_tables`;
:func:`plot_run` draws them (``apprenticeship plot DIR``).
"""

from __future__ import annotations

import warnings
from dataclasses import asdict, dataclass, fields
from pathlib import Path
from typing import Any, Literal

import numpy as np

from apprenticeship._validation import check_gamma, check_positive_int, check_real
from apprenticeship.algorithms.driver import IterationCallback
from apprenticeship.algorithms.result import ApprenticeshipResult, stage_result
from apprenticeship.bounds import achieved_accuracy, sample_bound
from apprenticeship.data.demonstrations import MAX_ROLLOUT_STEPS, check_rollout_budget, rollout
from apprenticeship.data.storage import (
    MANIFEST_NAME,
    CommittedDirectory,
    DirectoryWriter,
    StoredFileError,
    holds_directory_lock,
    read_json,
    read_npz,
)
from apprenticeship.errors import ApprenticeshipDeprecationWarning
from apprenticeship.experiments import runs
from apprenticeship.experiments.plots import RunTables, log_occupancy
from apprenticeship.experiments.runs import (
    LearnOutcome,
    RunDirectory,
    RunOutcome,
    learn_with_checkpoints,
)
from apprenticeship.feature_expectations import (
    empirical_feature_expectations,
    feature_expectations,
    occupancy_measure,
    truncation_error_bound,
    truncation_horizon,
)
from apprenticeship.inner_loops.tabular import TabularInnerLoop
from apprenticeship.planning import policy_iteration
from apprenticeship.tabular.mdp import TabularMDP
from apprenticeship.tabular.policies import TabularPolicy
from apprenticeship.worlds.gridworld import gridworld, sample_sparse_weights
from apprenticeship.worlds.random_mdp import random_mdp

Environment = Literal["gridworld", "random", "frozenlake"]
#: The largest tabular task ``learn`` builds (a 1024 x 1024 gridworld), and its action cap.
MAX_TASK_STATES = 2**20
MAX_TASK_ACTIONS = 64


@dataclass(frozen=True)
class TaskConfig:
    """Which task to build. Sizes apply to the gridworld or the random MDP as relevant."""

    environment: Environment = "gridworld"
    size: int = 128
    macrocell: int = 16
    states: int = 500
    actions: int = 4
    features: int = 16
    gamma: float = 0.99
    seed: int = 0

    def __post_init__(self) -> None:
        if self.environment not in ("gridworld", "random", "frozenlake"):
            raise ValueError(
                "environment must be 'gridworld', 'random' or 'frozenlake', "
                f"got {self.environment!r}"
            )
        for name in ("size", "macrocell", "states", "actions", "features"):
            check_positive_int(getattr(self, name), name)
        check_positive_int(self.seed, "seed", minimum=0)
        check_gamma(self.gamma)
        if self.size * self.size > MAX_TASK_STATES or self.states > MAX_TASK_STATES:
            raise ValueError(
                f"a task of {max(self.size * self.size, self.states):,} states is larger than "
                f"the {MAX_TASK_STATES:,} this command builds; choose a smaller size or states"
            )
        if self.actions > MAX_TASK_ACTIONS or self.features > self.states:
            raise ValueError(
                f"actions must be at most {MAX_TASK_ACTIONS} and features at most states "
                f"({self.states}), got {self.actions} and {self.features}"
            )

    @classmethod
    def from_stored(cls, stored: Any, label: str) -> TaskConfig:
        """A configuration read back from ``task.json``, checked like user input.

        Raises:
            ValueError: naming the file and the field that is wrong.
        """
        if not isinstance(stored, dict) or not isinstance(stored.get("config"), dict):
            raise ValueError(f"{label} must hold a JSON object with a 'config' object")
        config = stored["config"]
        unknown = set(config) - {field.name for field in fields(cls)}
        if unknown:
            raise ValueError(f"{label}: unknown task settings {sorted(unknown)}")
        try:
            return cls(**config)
        except (TypeError, ValueError) as error:
            raise ValueError(f"{label} holds an invalid task: {error}") from error


def build_task(config: TaskConfig) -> tuple[TabularMDP, np.ndarray]:
    """The MDP and its true reward weights (paper's sparse sampler; FrozenLake: the goal)."""
    rng = np.random.default_rng(config.seed)
    if config.environment == "gridworld":
        mdp = gridworld(config.size, config.macrocell, gamma=config.gamma)
        return mdp, sample_sparse_weights(mdp.n_features, rng)
    if config.environment == "random":
        mdp = random_mdp(
            config.states, config.actions, config.features, gamma=config.gamma, seed=rng
        )
        return mdp, sample_sparse_weights(mdp.n_features, rng)
    import gymnasium

    from apprenticeship.worlds.toy_text import from_gymnasium

    mdp = from_gymnasium(gymnasium.make("FrozenLake-v1"), gamma=config.gamma, terminal="sink")
    weights = np.zeros(mdp.n_features)
    weights[mdp.n_features - 1] = 1.0  # the goal, bottom-right: the environment's own reward
    return mdp, weights


@dataclass(frozen=True)
class LearnSummary(RunOutcome):
    """What ``apprenticeship learn`` reports (also its ``--json`` output)."""

    environment: str
    algorithm: str
    states: int
    features: int
    demonstrations: int
    horizon: int
    performance_mixture: float
    performance_best: float
    expert_value: float
    demonstration_error_scaled: float
    theory_trajectories_needed: int
    theory_accuracy_of_m: float
    truncation_bound: float
    seconds: float


@holds_directory_lock("out", "a learn run")
def learn(
    config: TaskConfig,
    *,
    algorithm: Literal["projection", "max_margin"] = "projection",
    demonstrations: int = 100,
    scaled_eps: float = 0.01,
    max_iterations: int = 30,
    horizon: int | None = None,
    delta: float = 0.05,
    callback: IterationCallback | None = None,
    out: Path | None = None,
    resume: bool = False,
    eps: float | None = None,
) -> LearnOutcome[LearnSummary]:
    """Run one apprenticeship experiment.

    ``scaled_eps`` is on the ``(1 - gamma)``-scaled axis (``eps``: its deprecated name).

    With ``out``, the run is saved there after every iteration (so an interrupted run keeps its
    finished iterations), and with ``resume=True`` a run saved in ``out`` is continued.
    Returns the summary, the full result and the artefacts needed for plots (the MDP, the true
    weights and the expert policy), as a :class:`~apprenticeship.experiments.runs.LearnOutcome`
    (it unpacks as ``summary, result, artefacts``).
    """
    if eps is not None:
        warnings.warn(
            "learn(eps=) is deprecated: it is on the (1 - gamma)-scaled axis, pass scaled_eps=",
            ApprenticeshipDeprecationWarning,
            stacklevel=2,
        )
        scaled_eps = eps
    demonstrations = check_positive_int(demonstrations, "demonstrations")
    scaled_eps = check_real(scaled_eps, "scaled_eps (--scaled-eps)", minimum=0, strict=True)
    if horizon is None:
        horizon = truncation_horizon(config.gamma, scaled_eps)
        if demonstrations * (horizon + 1) > MAX_ROLLOUT_STEPS:
            raise ValueError(
                f"gamma = {config.gamma} and scaled eps = {scaled_eps} truncate each demonstration "
                f"at {horizon:,} steps: {demonstrations:,} of them exceed the budget of "
                f"{MAX_ROLLOUT_STEPS:,} sampled states; choose a smaller gamma, a larger "
                "--scaled-eps, fewer demonstrations or a --horizon"
            )
    check_rollout_budget(demonstrations, horizon)  # before the task is built
    mdp, true_weights = build_task(config)
    rng = np.random.default_rng(config.seed + 1)
    expert = policy_iteration(mdp, true_weights, evaluation_sweeps=20).policy
    exact_expert_mu = feature_expectations(mdp, expert)
    expert_value = float(exact_expert_mu @ true_weights)
    if not expert_value > 0.0:  # performance is reported relative to it
        raise ValueError(
            f"the expert's value under the true reward is {expert_value:.3g} at gamma = "
            f"{mdp.gamma}, so performance relative to it is undefined (the reward lies beyond "
            "what this discount sees); use a larger --gamma"
        )
    demos = rollout(mdp, expert, demonstrations, horizon, rng)
    mu_expert = empirical_feature_expectations(demos, mdp.features, mdp.gamma)
    scale = 1.0 - mdp.gamma
    artefacts = {"mdp": mdp, "true_weights": true_weights, "expert": expert, "config": config}
    result = learn_with_checkpoints(
        mu_expert,
        TabularInnerLoop(mdp),
        algorithm=algorithm,
        scaled_eps=scaled_eps,
        gamma=mdp.gamma,
        max_iterations=max_iterations,
        seed=rng,
        callback=callback,
        directory=RunDirectory(
            out,
            holding="learn run",
            save=lambda writer, partial: stage_run(writer, None, partial, artefacts),
        ),
        resume=resume,
    )
    # The inner loop's mu_i are exact, so J(pi_i) = w* . mu_i needs no further solves.
    values = result.values(true_weights)
    mixture_value = float(result.mixture_weights @ values)
    best_value = float(values.max())
    summary = LearnSummary(
        environment=config.environment,
        algorithm=algorithm,
        states=mdp.n_states,
        features=mdp.n_features,
        demonstrations=demonstrations,
        horizon=horizon,
        **asdict(RunOutcome.of(result, mdp.gamma)),
        performance_mixture=mixture_value / expert_value,
        performance_best=best_value / expert_value,
        expert_value=expert_value,
        demonstration_error_scaled=float(scale * np.linalg.norm(mu_expert - exact_expert_mu)),
        theory_trajectories_needed=sample_bound(
            mdp.n_features, mdp.gamma, scaled_eps / scale, delta
        ),
        theory_accuracy_of_m=scale
        * achieved_accuracy(mdp.n_features, mdp.gamma, demonstrations, delta),
        truncation_bound=scale * truncation_error_bound(mdp.gamma, horizon),
        seconds=result.history[-1].wall_seconds,
    )
    if out is not None:
        save_run(out, summary, result, artefacts)
    return LearnOutcome(summary, result, artefacts)


def save_run(
    directory: Path,
    summary: LearnSummary | None,
    result: ApprenticeshipResult,
    artefacts: dict[str, Any],
) -> None:
    """Write the result directory plus ``task.json`` and ``expert.npz`` (what the plots need).

    All are committed together under one manifest.
    """
    writer = DirectoryWriter(directory, "learn run")
    stage_run(writer, summary, result, artefacts)
    writer.commit()


def stage_run(
    writer: DirectoryWriter,
    summary: LearnSummary | None,
    result: ApprenticeshipResult,
    artefacts: dict[str, Any],
) -> None:
    """Stage the files of :func:`save_run` in ``writer``."""
    stage_result(writer, result)
    config: TaskConfig = artefacts["config"]
    task: dict[str, Any] = {"config": asdict(config)}
    if summary is not None:
        task["summary"] = asdict(summary)
    writer.add_json("task.json", task)
    expert: TabularPolicy = artefacts["expert"]
    writer.add_npz(
        "expert.npz",
        {"true_weights": artefacts["true_weights"],
         "expert_probabilities": expert.probabilities},
    )  # fmt: skip


def run_tables(directory: str | Path) -> RunTables:
    """The figures' numbers of a run saved in ``directory`` (by ``learn`` or ``learn_gym``).

    Margins, ``eps`` and feature expectations are ``(1 - gamma)``-scaled when the run knows
    its ``gamma``. A tabular gridworld run (its ``task.json`` and ``expert.npz``) also gets the
    heatmaps: the task is rebuilt from its configuration for the true reward and the occupancies.

    Args:
        directory: a run directory.
    """
    return runs.run_tables(directory, _gridworld_heatmaps)


def _gridworld_heatmaps(folder: Path, result: ApprenticeshipResult) -> dict[str, np.ndarray]:
    stored = _read_task_files(folder)
    if stored is None:
        return {}
    config = TaskConfig.from_stored(stored[0], f"{folder / 'task.json'}")
    if config.environment != "gridworld":
        return {}
    mdp, true_weights = build_task(config)
    probabilities = stored[1].get("expert_probabilities")
    if probabilities is None or probabilities.shape != (mdp.n_states, mdp.n_actions):
        raise ValueError(f"{folder / 'expert.npz'} does not hold the task's expert policy")
    expert = TabularPolicy(probabilities)
    learned = result.weights[-1] if result.weights else np.zeros(mdp.n_features)
    panels = {
        "true reward": mdp.features @ true_weights,
        "learned reward w . phi (last w)": mdp.features @ learned,
        "expert occupancy (log10)": log_occupancy(occupancy_measure(mdp, expert)),
        "apprentice occupancy, mixture (log10)": log_occupancy(
            occupancy_measure(mdp, result.mixture_policy())
        ),
    }
    return {
        title: np.asarray(values).reshape(config.size, config.size)
        for title, values in panels.items()
    }


def _read_task_files(folder: Path) -> tuple[Any, dict[str, np.ndarray]] | None:
    """``task.json`` and ``expert.npz`` of a run, or ``None`` when the run has none.

    The committed ones when there is a manifest.
    """
    try:
        if (folder / MANIFEST_NAME).exists():
            committed = CommittedDirectory.open(folder, "learn run")
            if "task.json" not in committed or "expert.npz" not in committed:
                return None
            return committed.read_json("task.json"), committed.read_npz("expert.npz")
        if not (folder / "task.json").exists():
            return None
        return read_json(folder / "task.json"), read_npz(folder / "expert.npz")
    except StoredFileError as error:
        raise ValueError(f"cannot read the task of {folder}: {error}") from error


def plot_run(directory: str | Path) -> list[Path]:
    """Write the run's figures into ``directory`` and return their paths (needs matplotlib).

    ``margins.png``, ``feature_expectations.png`` and, for gridworld runs, ``heatmaps.png``.

    Args:
        directory: a run directory (see :func:`run_tables`).
    """
    return runs.plot_run(directory, _gridworld_heatmaps)
