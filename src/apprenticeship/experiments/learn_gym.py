"""Apprenticeship learning on a Gymnasium environment from recorded demonstrations.

The engine of ``apprenticeship learn --env ENV_ID --demos FILE --features SPEC --inner ppo``:
estimate ``mu_E`` from the demonstrations with the feature map, then run projection or
max-margin with the stable-baselines3 inner loop (the ``deep`` extra) and its
:class:`~apprenticeship.inner_loops.sb3_settings.StableBaselinesSettings`.

Feature specifications: :mod:`apprenticeship.experiments.feature_specs`.

Demonstration files (:func:`load_demonstrations_file`): the library's ``.npz``, imitation's
``.npz`` layout or a local Minari dataset directory, told apart by their contents or named by
``demos_format``.
"""

from __future__ import annotations

import io
import warnings
import zipfile
from collections.abc import Callable, Mapping
from dataclasses import asdict, dataclass, fields
from pathlib import Path
from typing import Any, Literal

import numpy as np

from apprenticeship._validation import check_gamma
from apprenticeship.algorithms.driver import IterationCallback
from apprenticeship.algorithms.result import ApprenticeshipResult, IterationRecord, stage_result
from apprenticeship.data.demonstrations import (
    DemonstrationFormatError,
    Demonstrations,
    load_demonstrations,
)
from apprenticeship.data.interop import load_imitation_npz, load_minari, minari_dataset_directory
from apprenticeship.data.storage import (
    CommittedDirectory,
    DirectoryWriter,
    holds_directory_lock,
    open_regular,
    read_json,
)
from apprenticeship.errors import ApprenticeshipDeprecationWarning
from apprenticeship.experiments.deep_run import (
    COMPONENTS_PREFIX,
    RUN_KIND,
    RunDescription,
    stage_deep_run,
)
from apprenticeship.experiments.feature_specs import (
    AUTO_FEATURES,
    FeatureChoice,
    feature_map_for_environment,
)
from apprenticeship.experiments.runs import (
    LearnOutcome,
    RunDirectory,
    RunOutcome,
    learn_with_checkpoints,
)
from apprenticeship.feature_expectations import (
    MonteCarloEstimate,
    discounted_feature_sums,
    empirical_feature_expectations,
)
from apprenticeship.inner_loops.sb3_settings import StableBaselinesSettings

#: The ``demos_format`` names :func:`load_demonstrations_file` accepts.
DEMONSTRATION_FORMATS = ("auto", "ours", "imitation", "minari")


def load_demonstrations_file(path: str | Path, demos_format: str = "auto") -> Demonstrations:
    """Read demonstrations in the library's ``.npz``, imitation's ``.npz`` or a Minari directory.

    ``"auto"`` tells them apart without unpickling: a directory holding ``data/metadata.json`` is
    a Minari dataset; an ``.npz`` with a ``format`` member is the library's, one with ``obs`` and
    ``indices`` is imitation's. Raises :class:`DemonstrationFormatError` naming the problem.
    """
    if demos_format not in DEMONSTRATION_FORMATS:
        raise ValueError(
            f"unknown demonstrations format {demos_format!r}: use one of "
            f"{', '.join(DEMONSTRATION_FORMATS)}"
        )
    location = Path(path)
    if demos_format == "auto":
        demos_format = _detect_format(location)
    if demos_format == "minari":
        return _load_minari_directory(location)
    if demos_format == "imitation":
        return load_imitation_npz(location)
    return load_demonstrations(location)


def _detect_format(location: Path) -> str:
    if location.is_dir():
        if (location / "data" / "metadata.json").is_file():
            return "minari"
        if (location / "dataset_info.json").is_file():
            raise DemonstrationFormatError(
                f"{str(location)!r} looks like a Hugging Face datasets directory (imitation's "
                "current format), which is not read here; save it with imitation's npz layout "
                "or export it to Minari"
            )
        raise DemonstrationFormatError(
            f"{str(location)!r} is a directory but not a Minari dataset (no data/metadata.json)"
        )
    try:
        with (
            open_regular(location, error=DemonstrationFormatError) as handle,
            zipfile.ZipFile(handle) as archive,
        ):
            names = {name.removesuffix(".npy") for name in archive.namelist()}
    # ValueError: a bad member name (UnicodeDecodeError); NotImplementedError: a zip of an
    # unsupported version (e.g. 10.9) or compression.
    except (OSError, ValueError, zipfile.BadZipFile, NotImplementedError, EOFError) as error:
        raise DemonstrationFormatError(
            f"cannot read demonstrations {str(location)!r} ({type(error).__name__}: "
            f"{str(error)[:200]}); pass an .npz file (ours or imitation's) or a Minari dataset "
            "directory"
        ) from None
    if "format" in names:
        return "ours"
    if {"obs", "acts", "indices"} <= names:
        return "imitation"
    raise DemonstrationFormatError(
        f"{str(location)!r} is an .npz file of neither this library's demonstrations nor "
        "imitation's layout; name the format with --demos-format ours|imitation|minari"
    )


def _load_minari_directory(location: Path) -> Demonstrations:
    """A Minari dataset directory (``ROOT/NAMESPACE/NAME-vN``) read through :func:`load_minari`."""
    metadata = read_json(location / "data" / "metadata.json", error=DemonstrationFormatError)
    dataset_id = metadata.get("dataset_id") if isinstance(metadata, dict) else None
    if not isinstance(dataset_id, str):
        raise DemonstrationFormatError(
            f"{str(location)!r} is not a readable Minari dataset directory (its "
            "data/metadata.json names no dataset_id)"
        )
    minari_dataset_directory(dataset_id)  # a well-formed id (at most eight parts)
    parents = location.absolute().parents
    depth = len(dataset_id.split("/"))
    if depth > len(parents):
        raise DemonstrationFormatError(
            f"Minari dataset {dataset_id!r} must sit at ROOT/{dataset_id}, not {str(location)!r}"
        )
    root = parents[depth - 1]
    if root.joinpath(*dataset_id.split("/")).resolve() != location.resolve():
        raise DemonstrationFormatError(
            f"Minari dataset {dataset_id!r} must sit at ROOT/{dataset_id}, not {str(location)!r}"
        )
    return load_minari(dataset_id, root=root)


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
    margin_standard_error: float | None = None
    feature_spec: str = ""
    pretrain_epochs: int = 0
    relabel_replay_buffer: bool = False
    replay_demonstrations: bool = False


#: The deprecated keywords of :func:`learn_gymnasium` that are not settings fields, and the
#: settings field each one meant.
_KEYWORD_NAMES = {"inner": "learner", "mu_target": "mu_standard_error_target"}


def settings_on_scaled_axis(
    values: Mapping[str, Any], *, gamma: float, scaled_eps: float
) -> StableBaselinesSettings:
    """The inner loop's settings from ``values`` given as the command line gives them.

    The fields marked ``scaled`` (``mu_standard_error_target``) are on the
    ``(1 - gamma)``-scaled axis like ``scaled_eps``, and ``mu_standard_error_target`` is half of
    ``scaled_eps`` where ``max_evaluation_episodes`` is set without it.

    Args:
        values: settings fields by name (any left out keep their defaults).
        gamma: the run's discount (unscales the scaled fields).
        scaled_eps: the run's stopping threshold on the scaled axis.

    Raises:
        ValueError: from the settings' validation, naming the field.
    """
    check_gamma(gamma)
    options = dict(values)
    if (
        options.get("max_evaluation_episodes") is not None
        and options.get("mu_standard_error_target") is None
    ):
        options["mu_standard_error_target"] = scaled_eps / 2
    for item in fields(StableBaselinesSettings):
        if item.metadata["scaled"] and options.get(item.name) is not None:
            options[item.name] = options[item.name] / (1.0 - gamma)
    return StableBaselinesSettings(**options)


@holds_directory_lock("out", "a deep learn run")
def learn_gymnasium(
    env_id: str,
    demonstrations_path: str | Path,
    feature_spec: str = AUTO_FEATURES,
    settings: StableBaselinesSettings | None = None,
    *,
    algorithm: Literal["projection", "max_margin"] = "projection",
    gamma: float = 0.99,
    scaled_eps: float = 0.01,
    max_iterations: int = 10,
    seed: int = 0,
    low: Any = None,
    high: Any = None,
    demos_format: str = "auto",
    stop_within_noise: float | None = None,
    stop_not_improving: int | None = None,
    callback: IterationCallback | None = None,
    out: Path | None = None,
    resume: bool = False,
    on_auto_features: Callable[[FeatureChoice], None] | None = None,
    **keywords: Any,
) -> LearnOutcome[GymLearnSummary]:
    """Run one deep apprenticeship experiment; ``scaled_eps`` is on the ``(1 - gamma)``-scaled axis.

    ``settings`` (:class:`~apprenticeship.inner_loops.sb3_settings.StableBaselinesSettings`)
    is what the inner loop (:class:`~apprenticeship.inner_loops.sb3.StableBaselinesInnerLoop`)
    trains and measures with; the demonstrations are its ``demonstrations`` (to pretrain on
    with ``pretrain_epochs > 0``, to replay with ``replay_demonstrations``). Settings given as
    the command line gives them (a standard-error target on the scaled axis):
    :func:`settings_on_scaled_axis`. ``mu_E``'s standard error (from the per-demonstration
    sums) and the inner loop's go into each record's ``margin_standard_error``; with
    ``stop_within_noise`` (a z-score) the run also stops once the margin is within that many
    standard errors of ``eps``; with ``stop_not_improving`` (``k``) it warns and stops once
    ``k`` iterations have not lowered the best margin by 1% (the features, the budget or the
    cloning need changing).

    With ``out`` the result and the inner loop's checkpoint (``out/inner``: the model's arrays
    and counters, the call count, the settings; no pickle) are saved after every iteration as
    one commit, with every component (``out/components``) and ``out/run.json``, so that
    :func:`~apprenticeship.experiments.deep_run.load_deep_run` rebuilds the mixture;
    ``resume=True`` continues the run saved there (refusing a damaged or
    inconsistent one, or one saved with other settings) and repeats the history an
    uninterrupted run would have had.

    ``**keywords`` is deprecated: the settings as keywords (``inner=``, ``timesteps=``,
    ``mu_target=`` on the scaled axis, ...) and ``eps=`` for ``scaled_eps``.

    ``feature_spec`` ``auto`` (the default) is resolved for the environment's observation space
    by :func:`auto_feature_spec` (``on_auto_features`` is then told the choice, once the run has
    started: at its first iteration's record); the summary and ``run.json`` hold the resolved
    specification.

    Returns:
        The summary, the result and the artefacts (``features``, ``settings``, ``mu_expert``).
    """
    import gymnasium

    import apprenticeship.envs  # noqa: F401 - registers the package's environments
    from apprenticeship.envs.policy_files import load_policies
    from apprenticeship.inner_loops.sb3 import StableBaselinesInnerLoop

    if keywords:
        settings, scaled_eps = _settings_from_keywords(keywords, settings, gamma, scaled_eps)
    settings = StableBaselinesSettings() if settings is None else settings
    demonstrations = load_demonstrations_file(demonstrations_path, demos_format)
    features, choice = feature_map_for_environment(
        env_id, feature_spec, low, high, demonstrations.observations
    )
    announce = _Announcement(choice, on_auto_features)
    feature_spec = feature_spec if choice is None else choice.spec
    expert = MonteCarloEstimate.from_episode_sums(
        discounted_feature_sums(demonstrations, features, gamma), 0, 0.0
    )
    mu_expert = empirical_feature_expectations(demonstrations, features, gamma)
    inner_loop = StableBaselinesInnerLoop(
        lambda: gymnasium.make(env_id),
        features,
        settings,
        gamma=gamma,
        seed=seed,
        demonstrations=demonstrations,
    )

    description = RunDescription.of(
        env_id, settings.learner, gamma, settings.horizon, feature_spec, demonstrations
    )
    restored: list[Any] = []  # a resumed run's earlier components (its result holds labels)

    def save(writer: DirectoryWriter, partial: ApprenticeshipResult) -> None:
        inner_loop.stage_checkpoint(writer, "inner/")
        stage_result(writer, partial)
        components = [
            restored[index] if index < len(restored) else policy
            for index, policy in enumerate(partial.policies)
        ]
        stage_deep_run(writer, components, description)

    def restore(committed: CommittedDirectory, previous: ApprenticeshipResult) -> None:
        inner_loop.restore_checkpoint(committed, "inner/", calls=previous.iterations)
        restored[:] = load_policies(committed, COMPONENTS_PREFIX)

    result = learn_with_checkpoints(
        mu_expert,
        inner_loop,
        algorithm=algorithm,
        scaled_eps=scaled_eps,
        gamma=gamma,
        max_iterations=max_iterations,
        seed=seed,
        callback=announce.before(callback),
        directory=RunDirectory(out, holding=RUN_KIND, save=save, restore=restore),
        resume=resume,
        expert_standard_error=expert.standard_error if len(demonstrations) > 1 else None,
        stop_within_noise=stop_within_noise,
        stop_not_improving=stop_not_improving,
    )
    announce()
    summary = GymLearnSummary(
        environment=env_id,
        algorithm=algorithm,
        inner=settings.learner,
        warm_start=settings.warm_start,
        features=features.n_features,
        demonstrations=len(demonstrations),
        **asdict(RunOutcome.of(result, gamma)),
        environment_steps=int(
            sum(record.statistics.get("environment_steps", 0.0) for record in result.history)
        ),
        seconds=result.history[-1].wall_seconds,
        margin_standard_error=result.history[-1].margin_standard_error,
        pretrain_epochs=settings.pretrain_epochs,
        relabel_replay_buffer=settings.relabel_replay_buffer,
        replay_demonstrations=settings.replay_demonstrations,
        feature_spec=feature_spec,
    )
    if out is not None:
        writer = DirectoryWriter(out, RUN_KIND)
        save(writer, result)
        writer.add_json("summary.json", asdict(summary))
        buffer = io.BytesIO()
        np.save(buffer, np.asarray(mu_expert, np.float64), allow_pickle=False)
        writer.add_bytes("mu_expert.npy", buffer.getvalue())
        writer.commit()
    artefacts = {"features": features, "settings": settings, "mu_expert": mu_expert}
    return LearnOutcome(summary, result, artefacts)


class _Announcement:
    """Tell ``listener`` the automatic feature choice once, when the run has started.

    That is at the first iteration's record (or at the end of a resumed run that had none to
    add), so a run refused before it starts (a resume that does not match, a damaged
    checkpoint) still ends in its one error line.
    """

    def __init__(
        self, choice: FeatureChoice | None, listener: Callable[[FeatureChoice], None] | None
    ) -> None:
        self._pending = choice if listener is not None else None
        self._listener = listener

    def __call__(self) -> None:
        if self._pending is not None and self._listener is not None:
            choice, self._pending = self._pending, None
            self._listener(choice)

    def before(self, callback: IterationCallback | None) -> IterationCallback:
        """``callback`` (or nothing) after the announcement."""

        def announced(record: IterationRecord) -> bool | None:
            self()
            return None if callback is None else callback(record)

        return announced


def _settings_from_keywords(
    keywords: Mapping[str, Any],
    settings: StableBaselinesSettings | None,
    gamma: float,
    scaled_eps: float,
) -> tuple[StableBaselinesSettings, float]:
    """The settings and ``scaled_eps`` the deprecated keywords of :func:`learn_gymnasium` meant."""
    if settings is not None:
        raise TypeError(
            f"give settings= or the deprecated keyword settings ({', '.join(sorted(keywords))}), "
            "not both"
        )
    warnings.warn(
        "learn_gymnasium's keyword settings are deprecated: pass "
        "settings=StableBaselinesSettings(...) (or settings_on_scaled_axis(...)) and scaled_eps=",
        ApprenticeshipDeprecationWarning,
        stacklevel=3,
    )
    options = {_KEYWORD_NAMES.get(name, name): value for name, value in keywords.items()}
    if "eps" in options:
        scaled_eps = options.pop("eps")
    if options.get("learner_kwargs", {}) is None:
        options["learner_kwargs"] = {}
    unknown = sorted(set(options) - set(StableBaselinesSettings.field_names()))
    if unknown:
        raise TypeError(f"learn_gymnasium got unexpected keyword arguments {unknown}")
    return settings_on_scaled_axis(options, gamma=gamma, scaled_eps=scaled_eps), scaled_eps
