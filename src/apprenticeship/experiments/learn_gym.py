"""Apprenticeship learning on a Gymnasium environment from recorded demonstrations.

The engine of ``apprenticeship learn --env ENV_ID --demos FILE --features SPEC --inner ppo``:
estimate ``mu_E`` from the demonstrations with the feature map, then run projection or
max-margin with the stable-baselines3 inner loop (the ``deep`` extra).

Feature specifications: ``onehot`` (``Discrete`` observations), ``rbf`` or ``rbf:N`` (``N``
centres per dimension, default 5), ``tile`` or ``tile:T:N`` (``T`` tilings of ``N`` tiles per
dimension, default 8 and 8). ``rbf`` and ``tile`` need a bounded ``Box``; pass ``low``/``high``
for unbounded dimensions.
"""

from __future__ import annotations

import io
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any, Literal

import numpy as np

from apprenticeship.algorithms.driver import IterationCallback
from apprenticeship.algorithms.result import ApprenticeshipResult, stage_result
from apprenticeship.demonstrations import load_demonstrations
from apprenticeship.experiments.runs import RunDirectory, RunOutcome, learn_with_checkpoints
from apprenticeship.feature_expectations import empirical_feature_expectations
from apprenticeship.features import (
    FeatureMap,
    OneHotFeatures,
    RadialBasisFeatures,
    TileCoding,
    check_feature_map,
)
from apprenticeship.storage import CommittedDirectory, DirectoryWriter

#: What a deep run's directory holds (its manifest's kind).
RUN_KIND = "deep learn run"


def parse_feature_spec(
    spec: str, observation_space: Any, low: Any = None, high: Any = None
) -> FeatureMap:
    """Build a feature map from ``onehot``, ``rbf[:N]`` or ``tile[:T:N]`` (see the module)."""
    name, *numbers = spec.split(":")
    try:
        values = [int(number) for number in numbers]
    except ValueError as error:
        raise ValueError(f"feature spec {spec!r}: numbers must be integers") from error
    if name == "onehot" and not values:
        if not hasattr(observation_space, "n"):
            raise ValueError("onehot features need a Discrete observation space")
        return OneHotFeatures(int(observation_space.n))
    if name in ("rbf", "tile"):
        lower = observation_space.low if low is None else low
        upper = observation_space.high if high is None else high
        if name == "rbf" and len(values) <= 1:
            return RadialBasisFeatures(lower, upper, *(values or [5]))
        if name == "tile" and len(values) in (0, 2):
            tilings, tiles = values or [8, 8]
            return TileCoding(lower, upper, n_tilings=tilings, tiles_per_dimension=tiles)
    raise ValueError(
        f"unknown feature spec {spec!r}: use onehot, rbf, rbf:N, tile or tile:TILINGS:TILES"
    )


@dataclass(frozen=True)
class GymLearnSummary(RunOutcome):
    """What ``apprenticeship learn --env ENV_ID`` reports (also its ``--json`` output)."""

    environment: str
    algorithm: str
    inner: str
    warm_start: bool
    features: int
    demonstrations: int
    environment_steps: int
    seconds: float


# Over 80 lines: its twenty keyword options, spelled out; the body is some sixty lines.
def learn_gymnasium(
    env_id: str,
    demonstrations_path: str | Path,
    feature_spec: str,
    *,
    algorithm: Literal["projection", "max_margin"] = "projection",
    inner: Literal["ppo", "sac", "dqn"] = "ppo",
    warm_start: bool = True,
    gamma: float = 0.99,
    eps: float = 0.01,
    max_iterations: int = 10,
    timesteps: int = 10_000,
    n_envs: int = 4,
    evaluation_episodes: int = 20,
    horizon: int = 500,
    seed: int = 0,
    low: Any = None,
    high: Any = None,
    learner_kwargs: dict[str, Any] | None = None,
    normalize: bool = False,
    patience: int | None = None,
    callback: IterationCallback | None = None,
    out: Path | None = None,
    resume: bool = False,
) -> tuple[GymLearnSummary, ApprenticeshipResult]:
    """Run one deep apprenticeship experiment; ``eps`` is on the ``(1 - gamma)``-scaled axis.

    With ``out`` the result and the inner loop's checkpoint (``out/inner``: the model's arrays
    and counters, the call count; no pickle) are saved after every iteration as one commit;
    ``resume=True`` continues the run saved there (refusing a damaged or inconsistent one)
    and repeats the history an uninterrupted run would have had.
    """
    import gymnasium

    import apprenticeship.envs  # noqa: F401 - registers the package's environments
    from apprenticeship.inner_loops.sb3 import StableBaselinesInnerLoop

    features = _feature_map(env_id, feature_spec, low, high)
    demonstrations = load_demonstrations(demonstrations_path)
    mu_expert = empirical_feature_expectations(demonstrations, features, gamma)
    inner_loop = StableBaselinesInnerLoop(
        lambda: gymnasium.make(env_id),
        features,
        learner=inner,
        gamma=gamma,
        n_envs=n_envs,
        timesteps=timesteps,
        warm_start=warm_start,
        evaluation_episodes=evaluation_episodes,
        horizon=horizon,
        seed=seed,
        learner_kwargs=learner_kwargs,
        normalize=normalize,
        patience=patience,
    )

    def save(writer: DirectoryWriter, partial: ApprenticeshipResult) -> None:
        inner_loop.stage_checkpoint(writer, "inner/")
        stage_result(writer, partial)

    def restore(committed: CommittedDirectory, previous: ApprenticeshipResult) -> None:
        inner_loop.restore_checkpoint(committed, "inner/", calls=previous.iterations)

    result = learn_with_checkpoints(
        mu_expert,
        inner_loop,
        algorithm=algorithm,
        scaled_eps=eps,
        gamma=gamma,
        max_iterations=max_iterations,
        seed=seed,
        callback=callback,
        directory=RunDirectory(out, holding=RUN_KIND, save=save, restore=restore),
        resume=resume,
    )
    summary = GymLearnSummary(
        environment=env_id,
        algorithm=algorithm,
        inner=inner,
        warm_start=warm_start,
        features=features.n_features,
        demonstrations=len(demonstrations),
        **asdict(RunOutcome.of(result, gamma)),
        environment_steps=int(
            sum(record.statistics.get("environment_steps", 0.0) for record in result.history)
        ),
        seconds=result.history[-1].wall_seconds,
    )
    if out is not None:
        writer = DirectoryWriter(out, RUN_KIND)
        save(writer, result)
        writer.add_json("summary.json", asdict(summary))
        buffer = io.BytesIO()
        np.save(buffer, np.asarray(mu_expert, np.float64), allow_pickle=False)
        writer.add_bytes("mu_expert.npy", buffer.getvalue())
        writer.commit()
    return summary, result


def _feature_map(env_id: str, spec: str, low: Any, high: Any) -> FeatureMap:
    """The feature map ``spec`` names, checked against the environment's observations."""
    import gymnasium

    probe = gymnasium.make(env_id)
    features = parse_feature_spec(spec, probe.observation_space, low, high)
    check_feature_map(features, probe.observation_space)
    probe.close()
    return features
