"""The paper's driving-style experiment (Sec. 4.2) on highway-env's ``highway-fast-v0``.

The tabular reproduction (:mod:`~apprenticeship.experiments.reproductions.highway`) learns on
the paper's own small simulator; this one takes the same idea to the simulator the deep-RL
literature uses, with the deep inner loop. Per style of
:data:`~apprenticeship.envs.highway_fast.HIGHWAY_FAST_EXPERTS` (one sweep cell each, resumed
from the store):

1. the scripted expert drives ``episodes`` episodes (reset seeds ``demonstration_seed(seed)``,
   ``+ 1``, ...: another ``seed`` draws other demonstrations),
   recorded by :func:`~apprenticeship.envs.rollouts.record_demonstrations`; ``mu_E`` is their
   empirical feature expectations on
   :class:`~apprenticeship.envs.highway_fast.HighwayFastFeatures`;
2. projection (``eps = 0``, ``iterations`` best responses) with
   :class:`~apprenticeship.inner_loops.sb3.StableBaselinesInnerLoop` (reward ``w . phi``,
   warm: one model continued across the ``w``'s, ``mu`` by Monte Carlo): DQN whose replay
   buffer is kept and relabelled for every new ``w`` (the default), or PPO whose actor is
   first fitted to the demonstrations (``pretrain``: ``pi_0`` is then the cloned policy);
   saved after every iteration (:func:`learn_style`), so a killed style continues from its
   last finished one;
3. behavioural cloning of the first demonstration and of all ``episodes`` (the floor to beat);
4. every policy (the expert, uniformly random actions, the two clones, each response ``pi_i``)
   drives the same ``return_episodes`` evaluation episodes (:func:`style_mu`), so the
   normalised returns of the report
   (:func:`~apprenticeship.experiments.reproductions.driving_style_table.style_returns`)
   compare them on common starts: with ``gamma = 0.8`` the first seconds of an episode
   weigh most, and the starting lane alone moves a style's return a lot;
5. the response nearest to ``mu_E``, and the expert, each drive one episode into a GIF
   (``STYLE_learned.gif``, ``STYLE_expert.gif``; needs pillow).

Needs the ``highway`` and ``deep`` extras (and ``plots`` for the GIFs). highway-env's own
simulation dominates the cost of a step (use the numpy observation of
:func:`~apprenticeship.envs.highway_fast.make_highway_fast_env`), so the default budget (4 x
6,000 DQN steps per style) is a small one: ``docs/performance.md`` has the timings, and
``docs/measurements/highway_env_styles.md`` says how close each style gets, feature by feature,
and what each lever changed.
"""

from __future__ import annotations

import functools
import time
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from apprenticeship.data.storage import holds_directory_lock
from apprenticeship.experiments.reproductions.common import ReproductionRun, SweepOptions
from apprenticeship.experiments.sweep import Cell, cell_digest

if TYPE_CHECKING:
    from apprenticeship.algorithms.result import ApprenticeshipResult, IterationRecord
    from apprenticeship.data.storage import CommittedDirectory, DirectoryWriter
    from apprenticeship.inner_loops.sb3 import StableBaselinesInnerLoop

#: PPO settings for highway-fast-v0: SB3's defaults (a [64, 64] actor and critic,
#: the network behavioural cloning fits; rollouts as long as the inner loop's budget allows)
#: with a lower step size and no entropy bonus, so that training continues the pretrained
#: (cloned) actor instead of unlearning it; the loop's ``gamma`` is :data:`GAMMA`.
PPO_SETTINGS: Mapping[str, Any] = {
    "batch_size": 64,
    "n_epochs": 10,
    "learning_rate": 3e-4,
    "ent_coef": 0.0,
}
#: DQN settings for highway-fast-v0 (the values highway-env's documentation trains DQN with;
#: with ``relabel_replay_buffer`` every stored transition serves every later ``w``: the
#: 15,000-transition buffer holds 4 x 3,000 steps, the last 2.5 responses of 4 x 6,000).
DQN_SETTINGS: Mapping[str, Any] = {
    "policy_kwargs": {"net_arch": [256, 256]},
    "learning_rate": 5e-4,
    "buffer_size": 15_000,
    "learning_starts": 200,
    "batch_size": 32,
    "train_freq": 1,
    "gradient_steps": 1,
    "target_update_interval": 50,
    "exploration_fraction": 0.7,
}
#: The learner settings by ``learner`` name.
LEARNER_SETTINGS: Mapping[str, Mapping[str, Any]] = {"ppo": PPO_SETTINGS, "dqn": DQN_SETTINGS}
#: The discount of ``mu`` and of the learner (highway-env's DQN examples use 0.8).
GAMMA = 0.8
#: Decisions per highway-fast-v0 episode (30 s at one decision per second).
EPISODE_STEPS = 30
#: Reset seeds of the common evaluation episodes start here (the demonstrations use
#: :func:`demonstration_seed` onwards; the inner loop's Monte Carlo episodes their own seeds).
RETURN_SEED = 50_000
#: Seed ``s``'s demonstrations are reset with seeds ``s * DEMONSTRATION_SEED_STRIDE + i``, so
#: runs of different seeds learn from disjoint episodes (up to this many each).
DEMONSTRATION_SEED_STRIDE = 1_000
#: The folder of ``out`` where each style's learning is saved after every iteration.
CHECKPOINTS = "checkpoints"
#: The file of a style's checkpoint holding its responses' common-evaluation ``mu``.
MEASURED_FILE = "measured.json"


def demonstration_seed(seed: int) -> int:
    """The reset seed of seed ``seed``'s first demonstration (0 for seed 0)."""
    return seed * DEMONSTRATION_SEED_STRIDE


def style_key(style: str) -> str:
    """The sweep key of ``style``'s cell."""
    return f"highway-fast/{style}"


#: What a stored cell holds (checked when the store is read).
STYLE_FIELDS = {
    **dict.fromkeys(("expert", "mixture", "nearest", "mixture_weights", "margins"), "numbers"),
    **dict.fromkeys(("feature_expectations", "margin_standard_errors", "iterations"), "list"),
    **dict.fromkeys(("nearest_iteration", "demonstration_steps", "demonstration_crashes"), "count"),
    **dict.fromkeys(("training_steps", "evaluation_seconds", "learning_seconds"), "number"),
    "seconds": "number",
    "evaluated": "mapping",
    "gif": "string?",
}


def style_cell(
    parameters: Mapping[str, Any],
    *,
    gif_dir: str,
    checkpoint_dir: str | None = None,
    report: Callable[[str], None] | None = None,
) -> dict[str, Any]:
    """Demonstrate one style, learn it with projection over the deep inner loop, draw GIFs.

    Every policy is evaluated on common evaluation episodes and the GIFs are written into
    ``gif_dir``. This is a sweep cell; where the GIFs go is not one of its parameters, so a
    store resumes wherever they are written, and its ``gif`` is the learned GIF's file name, or
    None without pillow.

    With ``checkpoint_dir`` the learning is saved there after every iteration (the result and
    the inner loop's model and replay buffer, in ``STYLE-DIGEST/``, the digest of all of the
    cell's parameters, as in the store), and a cell started again with the same parameters
    continues from its last finished iteration, repeating the history an uninterrupted run
    would have had. ``report`` is given one line per iteration (the margin with its interval,
    the steps so far, the return on ``w``).
    """
    from apprenticeship._extras import require_extra
    from apprenticeship.baselines.cloning import behavioral_cloning_network
    from apprenticeship.data.demonstrations import Demonstrations
    from apprenticeship.envs.highway_fast import (
        HIGHWAY_FAST_EXPERTS,
        HighwayFastFeatures,
        batch_expert,
        make_highway_fast_env,
    )
    from apprenticeship.envs.policies import RandomPolicy
    from apprenticeship.envs.rollouts import record_demonstrations
    from apprenticeship.feature_expectations import empirical_feature_expectations
    from apprenticeship.inner_loops.sb3 import StableBaselinesInnerLoop, StableBaselinesSettings

    require_extra("torch", "the driving-style experiment", "deep").set_num_threads(1)
    start = time.perf_counter()
    name, seed = parameters["style"], int(parameters["seed"])
    learner, pretrain = parameters["learner"], bool(parameters["pretrain"])
    features = HighwayFastFeatures()
    env = make_highway_fast_env()
    demonstrations = record_demonstrations(
        env,
        HIGHWAY_FAST_EXPERTS[name],
        parameters["episodes"],
        seed=demonstration_seed(seed),
        metadata={"env": "highway-fast-v0", "expert": name},
    )
    mu_expert = empirical_feature_expectations(demonstrations, features, GAMMA)
    inner = StableBaselinesInnerLoop(
        make_highway_fast_env,
        features,
        StableBaselinesSettings(
            learner=learner,
            n_envs=1,
            timesteps=parameters["timesteps"],
            evaluation_episodes=parameters["evaluation_episodes"],
            horizon=EPISODE_STEPS,
            learner_kwargs={
                **LEARNER_SETTINGS[learner],
                **parameters.get("learner_overrides", {}),
            },
            pretrain_epochs=parameters["bc_epochs"] if pretrain else 0,
            relabel_replay_buffer=learner == "dqn",
            replay_demonstrations=bool(parameters.get("replay_demonstrations", False)),
        ),
        gamma=GAMMA,
        seed=seed,
        demonstrations=demonstrations,
    )
    folder = None
    if checkpoint_dir is not None:
        digest = cell_digest(Cell(style_key(name), dict(parameters)))[:16]
        folder = Path(checkpoint_dir) / f"{name}-{digest}"
    gifs = Path(gif_dir)
    result, responses, gif, earlier_seconds = learn_style(
        name,
        mu_expert,
        inner,
        parameters,
        folder=folder,
        gif=gifs / f"{name}_learned.gif",
        report=report,
    )
    start -= earlier_seconds  # a continued run counts the earlier processes' learning too
    learning_seconds = time.perf_counter() - start
    mus = result.feature_expectations
    nearest = int(np.argmin(np.linalg.norm(mus - mu_expert, axis=1)))
    steps = sum(record.statistics.get("environment_steps", 0.0) for record in result.history)
    cloned = {
        count: behavioral_cloning_network(
            Demonstrations.from_trajectories([demonstrations[i] for i in range(count)]),
            env.observation_space,
            env.action_space,
            epochs=parameters["bc_epochs"],
            standardize=False,  # the stored style tables' cloning: raw inputs, fixed epochs
            validation_fraction=None,
            seed=seed,
        ).policy
        for count in sorted({1, int(parameters["episodes"])})
    }
    references = {
        "expert": batch_expert(HIGHWAY_FAST_EXPERTS[name]),
        "random": RandomPolicy(env.action_space, seed),
        **{f"bc {count}": policy for count, policy in cloned.items()},
    }
    episodes = parameters["return_episodes"]
    measured = {
        key: style_mu(policy, episodes, seed).tolist() for key, policy in references.items()
    }
    evaluation_seconds = time.perf_counter() - start - learning_seconds  # with the cloning
    write_drive_gif(gifs / f"{name}_expert.gif", references["expert"], seed)
    return {
        "expert": mu_expert.tolist(),
        "mixture": result.mixture_feature_expectations.tolist(),
        "nearest": mus[nearest].tolist(),
        "nearest_iteration": nearest,
        "mixture_weights": result.mixture_weights.tolist(),
        "margins": result.margins,
        # every response's mu as the learner measured it, so the report can rebuild the
        # mixture after each iteration (projection's hull of the first k + 1 responses)
        "feature_expectations": mus.tolist(),
        "margin_standard_errors": [record.margin_standard_error for record in result.history],
        "evaluated": {**measured, "responses": responses},
        "training_steps": float(steps),
        "iterations": [
            {
                key: record.statistics[key]
                for key in ("environment_steps", "training_seconds", "mu_seconds", "return_on_w")
                if key in record.statistics
            }
            for record in result.history
        ],
        "evaluation_seconds": evaluation_seconds,
        "demonstration_steps": int(sum(len(trajectory.actions) for trajectory in demonstrations)),
        "demonstration_crashes": int(sum(t.terminated for t in demonstrations)),
        "gif": gif,
        "learning_seconds": learning_seconds,
        "seconds": time.perf_counter() - start,
    }


def learn_style(
    name: str,
    mu_expert: np.ndarray,
    inner: StableBaselinesInnerLoop,
    parameters: Mapping[str, Any],
    *,
    folder: Path | None,
    gif: Path,
    report: Callable[[str], None] | None,
) -> tuple[ApprenticeshipResult, list[list[float]], str | None, float]:
    """Run projection for style ``name`` over ``inner``, continuing the run in ``folder``.

    Projection runs with ``eps = 0`` for ``parameters["iterations"]`` responses. Returns the
    result, every response's ``mu`` on the common evaluation episodes (:func:`style_mu`), the
    file name of the nearest response's GIF (None without pillow) and the seconds earlier
    processes spent on the run continued from ``folder`` (0 for a new one).

    Each response is measured, and the GIF redrawn when the nearest response changes, as the
    iteration is saved into ``folder`` (with the result and ``inner``'s checkpoint, as one
    commit), so a run continued from ``folder`` needs none of the earlier policies.
    """
    from apprenticeship.algorithms.result import stage_result
    from apprenticeship.data.storage import MANIFEST_NAME
    from apprenticeship.experiments.progress import iteration_status
    from apprenticeship.experiments.runs import RunDirectory, learn_with_checkpoints

    seed, episodes = int(parameters["seed"]), int(parameters["return_episodes"])
    responses: list[list[float]] = []
    drawn: int | None = None  # the response in the GIF
    gif_name: str | None = None
    steps_so_far = [0.0]  # iteration_status keeps the running total here
    earlier_seconds = 0.0

    def measure(partial: ApprenticeshipResult) -> None:
        nonlocal drawn, gif_name
        for policy in partial.policies[len(responses) :]:
            responses.append(style_mu(policy, episodes, seed).tolist())
        distances = np.linalg.norm(partial.feature_expectations - mu_expert, axis=1)
        nearest = int(np.argmin(distances))
        if nearest != drawn and not isinstance(partial.policies[nearest], (int, float, str)):
            written = write_drive_gif(gif, partial.policies[nearest], seed)
            drawn, gif_name = nearest, None if written is None else Path(written).name

    def save(writer: DirectoryWriter, partial: ApprenticeshipResult) -> None:
        measure(partial)
        inner.stage_checkpoint(writer, "inner/")
        stage_result(writer, partial)
        writer.add_json(MEASURED_FILE, {"responses": responses, "drawn": drawn, "gif": gif_name})

    def restore(committed: CommittedDirectory, previous: ApprenticeshipResult) -> None:
        nonlocal drawn, gif_name, earlier_seconds
        inner.restore_checkpoint(committed, "inner/", calls=previous.iterations)
        stored = committed.read_json(MEASURED_FILE)
        measured = stored.get("responses") if isinstance(stored, dict) else None
        if not (
            isinstance(measured, list)
            and len(measured) == len(previous.policies)
            and np.isfinite(np.asarray(measured, dtype=float)).all()
        ):
            raise ValueError(
                f"{MEASURED_FILE} must hold {len(previous.policies)} measured responses"
            )
        responses[:] = measured
        drawn, gif_name = stored["drawn"], stored["gif"]
        earlier_seconds = previous.history[-1].wall_seconds
        steps_so_far[0] = sum(r.statistics.get("environment_steps", 0.0) for r in previous.history)
        if report is not None:
            report(f"{name}: resumed after iteration {previous.iterations}")

    def show(record: IterationRecord) -> None:
        if report is not None:
            report(f"{name}: {iteration_status(record, steps_so_far)}")

    resume = folder is not None and (folder / MANIFEST_NAME).exists()
    try:
        result = learn_with_checkpoints(
            mu_expert,
            inner,
            algorithm="projection",
            scaled_eps=0.0,
            gamma=GAMMA,
            max_iterations=parameters["iterations"],
            seed=seed,
            callback=show,
            directory=RunDirectory(folder, "driving-style run", save=save, restore=restore),
            resume=resume,
        )
    except (ValueError, TypeError, KeyError, OSError) as error:
        if not resume:
            raise
        raise ValueError(
            f"{folder}: cannot continue the saved run ({error}); delete that directory to "
            f"learn the {name} style from its start"
        ) from error
    measure(result)  # without a folder nothing was saved, so nothing was measured yet
    return result, responses, gif_name, earlier_seconds


def style_mu(policy: Any, episodes: int, seed: int) -> np.ndarray:
    """``mu`` of the batch ``policy`` from ``episodes`` common evaluation episodes.

    Episode ``i`` is reset with seed ``RETURN_SEED + 100 seed + i``, as every policy of a style
    is.
    """
    from apprenticeship.envs.highway_fast import HighwayFastFeatures, make_highway_fast_env
    from apprenticeship.envs.rollouts import record_demonstrations
    from apprenticeship.feature_expectations import empirical_feature_expectations

    episodes_driven = record_demonstrations(
        make_highway_fast_env(), one_observation(policy), episodes, seed=RETURN_SEED + 100 * seed
    )
    return empirical_feature_expectations(episodes_driven, HighwayFastFeatures(), GAMMA)


def one_observation(policy: Any) -> Callable[[Any], int]:
    """The one-observation form ``policy(observation) -> action`` of a batch policy."""
    return lambda observation: int(np.asarray(policy(np.asarray(observation)[None])).reshape(-1)[0])


def write_drive_gif(path: Path, policy: Any, seed: int) -> str | None:
    """Write one episode of the batch ``policy`` as an animated GIF at ``path``.

    The episode is reset with seed ``seed + 10_000``; 64 colours, 4 frames a second. None
    without pillow (the plots extra).
    """
    try:
        from PIL import Image
    except ImportError:
        return None
    from apprenticeship.envs.highway_fast import make_highway_fast_env

    env = make_highway_fast_env(render=True)
    observation, _ = env.reset(seed=seed + 10_000)
    frames = [env.render()]
    done = False
    act = one_observation(policy)
    while not done:
        action = act(observation)
        observation, _, terminated, truncated, _ = env.step(action)
        frames.append(env.render())
        done = terminated or truncated
    env.close()
    images = [Image.fromarray(frame).quantize(64) for frame in frames]
    path.parent.mkdir(parents=True, exist_ok=True)
    images[0].save(path, save_all=True, append_images=images[1:], duration=250, loop=0)
    return str(path)


@holds_directory_lock("out", "reproduce driving-styles")
def reproduce_driving_styles(
    out: Path,
    *,
    gif_dir: Path | None = None,
    iterations: int = 4,
    timesteps: int = 6_000,
    episodes: int = 5,
    evaluation_episodes: int = 10,
    return_episodes: int = 16,
    learner: str = "dqn",
    pretrain: bool = False,
    bc_epochs: int = 300,
    seed: int = 0,
    styles: tuple[str, ...] | None = None,
    learner_overrides: Mapping[str, Any] | None = None,
    replay_demonstrations: bool = False,
    progress: bool = True,
    report: Callable[[str], None] | None = None,
) -> dict[str, Any]:
    """Learn each style (one cell each, one at a time) and return the summary.

    ``styles``: per style the expert's, the mixture's and the nearest response's ``mu``, the
    common evaluation's ``mu`` of every policy, margins, steps and seconds; ``features``: the
    column names; ``seconds``.

    Args:
        out: the output directory (its ``cells.jsonl`` is resumed from).
        gif_dir: where the GIFs go (default ``out``).
        iterations: projection's best responses per style.
        timesteps: learner steps per best response.
        episodes: the expert's demonstrations (behavioural cloning is also fitted to the
            first one alone).
        evaluation_episodes: the inner loop's Monte Carlo episodes per ``mu``.
        return_episodes: the common evaluation episodes every policy's return is measured on.
        learner: ``"dqn"`` (its replay buffer relabelled for every ``w``) or ``"ppo"``
            (:data:`LEARNER_SETTINGS`).
        pretrain: fit the learner's policy to the demonstrations before the first ``w`` (so
            ``pi_0`` is the cloned policy: PPO's actor by maximum likelihood, DQN's Q-network by
            DQfD's large-margin loss).
        bc_epochs: passes over the demonstrated pairs of that fit and of the cloning baseline.
        seed: demonstrations, learner and GIF drives.
        styles: a subset of the styles (default all).
        learner_overrides: SB3 keyword arguments that replace or add to the learner's
            :data:`LEARNER_SETTINGS` (e.g. ``{"gradient_steps": 2}``; JSON values).
        replay_demonstrations: DQN only: the demonstrated transitions also go into the
            replay buffer, relabelled with every ``w`` like the learner's own
            (``StableBaselinesSettings(replay_demonstrations=True)``).
        progress: show the sweep's progress bar on a terminal.
        report: given one line per projection iteration (:func:`style_cell`).

    A style killed part way continues from its last finished iteration: each iteration is
    saved under ``out/checkpoints/`` (:func:`style_cell`; a finished style's folder may be
    deleted once ``cells.jsonl`` holds it).
    """
    from apprenticeship.envs.highway_fast import HIGHWAY_FAST_EXPERTS, HighwayFastFeatures
    from apprenticeship.inner_loops.sb3_settings import check_replay_options

    chosen = tuple(HIGHWAY_FAST_EXPERTS) if styles is None else styles
    unknown = [name for name in chosen if name not in HIGHWAY_FAST_EXPERTS]
    if unknown:
        raise ValueError(f"unknown styles {unknown}: use {', '.join(HIGHWAY_FAST_EXPERTS)}")
    if learner not in LEARNER_SETTINGS:
        raise ValueError(f"learner must be one of {', '.join(LEARNER_SETTINGS)}, got {learner!r}")
    if not 1 <= episodes <= DEMONSTRATION_SEED_STRIDE:
        raise ValueError(
            f"episodes must be between 1 and {DEMONSTRATION_SEED_STRIDE} (each seed's "
            f"demonstrations are reset seeds seed * {DEMONSTRATION_SEED_STRIDE} onwards), "
            f"got {episodes}"
        )
    if seed < 0:
        raise ValueError(f"seed must be >= 0, got {seed}")
    overrides = dict(learner_overrides or {})
    bad = [key for key in overrides if not key.isidentifier()]
    if bad:
        raise ValueError(f"learner_overrides keys must be SB3 keyword names, got {bad}")
    # the inner loop's own refusals, before any demonstrations are recorded
    check_replay_options(
        learner,
        {**LEARNER_SETTINGS[learner], **overrides},
        relabel=learner == "dqn",
        replay_demonstrations=replay_demonstrations,
    )
    run = ReproductionRun(out, SweepOptions("serial", None, None, progress))
    settings: dict[str, Any] = {
        "iterations": iterations,
        "timesteps": timesteps,
        "episodes": episodes,
        "evaluation_episodes": evaluation_episodes,
        "return_episodes": return_episodes,
        "learner": learner,
        "pretrain": pretrain,
        "bc_epochs": bc_epochs,
        "seed": seed,
    }
    if overrides:  # only then: stores of runs with the plain settings keep resuming
        settings["learner_overrides"] = overrides
    if replay_demonstrations:  # the same
        settings["replay_demonstrations"] = True
    cells = [Cell(style_key(name), {"style": name, **settings}) for name in chosen]
    cell_function = functools.partial(
        style_cell,
        gif_dir=str(out if gif_dir is None else gif_dir),
        checkpoint_dir=str(out / CHECKPOINTS),
        report=report,
    )
    results = run.sweep(cell_function, cells, "driving styles on highway-fast-v0", STYLE_FIELDS)
    return {
        "features": list(HighwayFastFeatures().names),
        "gamma": GAMMA,
        "settings": settings,
        "styles": {cell.parameters["style"]: results[cell.key] for cell in cells},
        "seconds": run.seconds(),
    }
