"""The settings of the stable-baselines3 inner loop, spelled once.

:class:`StableBaselinesSettings` is what
:class:`~apprenticeship.inner_loops.sb3.StableBaselinesInnerLoop` trains and measures with:
the learner, its budget, the warm-start levers, the pretraining and the Monte Carlo estimate of
``mu``. It is validated when it is built, stored in the inner loop's checkpoints (a resumed run
must use the same settings), and each field's metadata (:func:`setting`) carries its
command-line flags and help, from which ``apprenticeship learn`` generates its Gymnasium option
group. The run's ``gamma`` and ``seed`` are not settings of the learner: the outer loop shares
them, and the inner loop takes them beside the settings.

Nothing here imports stable-baselines3, torch or gymnasium.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import MISSING, Field, asdict, dataclass, field, fields
from typing import Any

from apprenticeship._validation import check_positive_int, check_real
from apprenticeship.data.demonstrations import Demonstrations
from apprenticeship.type_aliases import SB3Algorithm

__all__ = [
    "LEARNERS",
    "StableBaselinesSettings",
    "check_replay_options",
    "setting",
    "setting_flags",
    "settings_from_keywords",
]

#: The learners :class:`StableBaselinesSettings` accepts.
LEARNERS: tuple[SB3Algorithm, ...] = ("ppo", "sac", "dqn")


def setting(
    default: Any = MISSING,
    *,
    flags: tuple[str, ...],
    help: str,
    default_factory: Any = MISSING,
    metavar: str | None = None,
    scaled: bool = False,
    command_line_default: Any = MISSING,
) -> Any:
    """A settings field with its command-line spelling.

    Args:
        default: the field's default (or ``default_factory`` for a mutable one).
        flags: the command-line option strings (the first is the one messages name).
        help: the option's help text.
        default_factory: builds the default of a field with a mutable one.
        metavar: the option's value name in the help.
        scaled: the command line gives the value on the ``(1 - gamma)``-scaled axis (like
            ``--scaled-eps``); the field holds it in the units of ``mu``.
        command_line_default: the option's default where it differs from the field's: what a
            first ``learn --env`` run should do (the library's default stays the plain one).
    """
    metadata = {"flags": flags, "help": help, "metavar": metavar, "scaled": scaled}
    if command_line_default is not MISSING:
        metadata["command_line_default"] = command_line_default
    if default_factory is not MISSING:
        return field(default_factory=default_factory, metadata=metadata)
    return field(default=default, metadata=metadata)


def setting_flags(item: Field[Any]) -> tuple[str, ...]:
    """The command-line option strings of a settings field."""
    return tuple(item.metadata["flags"])


@dataclass(frozen=True)
class StableBaselinesSettings:
    """How the stable-baselines3 inner loop trains each best response and measures its ``mu``.

    Attributes:
        learner: ``"ppo"`` (discrete or continuous actions), ``"sac"`` (continuous) or
            ``"dqn"`` (discrete).
        timesteps: environment steps of training per outer iteration (PPO's rollout length
            ``n_steps`` defaults to the largest length of at most 2,048 such that whole
            rollouts fill ``timesteps // n_envs`` steps per environment).
        warm_start: continue the previous iteration's model; ``False`` trains every response
            from scratch.
        n_envs: parallel environments for training and for the Monte Carlo estimate.
        normalize: wrap the training environments in SB3's ``VecNormalize`` (observations and
            rewards; the reward statistics are reset for every new ``w``).
        reset_critic: on warm starts, give the critic fresh weights and restart the optimiser.
        patience: stop an iteration's training once the mean training reward under ``w`` has
            not improved by ``min_improvement`` over ``patience`` windows of ``check_every``
            steps (``None``: off).
        check_every: the window of that check, and the chunk of an extended budget.
        min_improvement: the relative improvement a window must make to count.
        max_timesteps: let an iteration still climbing after ``timesteps`` steps go on in
            chunks of ``check_every`` steps up to this cap (``None``: exactly ``timesteps``).
        pretrain_epochs: fit every new model's policy to the demonstrations for this many
            passes before the first ``w`` (PPO's and SAC's actor by maximum likelihood, DQN's
            Q-network by a large margin for the demonstrated actions); ``0``: no pretraining.
        pretrain_learning_rate: that fit's Adam step size (a fresh optimiser).
        pretrain_batch_size: that fit's minibatch size.
        relabel_replay_buffer: on warm starts of SAC or DQN, keep the replay buffer and
            recompute its rewards for the new ``w`` instead of emptying it.
        replay_demonstrations: put the demonstrated transitions into every new replay buffer
            of SAC or DQN, rewarded ``w . phi`` for each ``w``.
        evaluation_episodes: Monte Carlo episodes for each ``mu``.
        horizon: the longest Monte Carlo episode, in steps.
        max_evaluation_episodes: run more episodes, up to this many, until the standard error
            of the return ``w . mu`` reaches ``mu_standard_error_target`` (``None``: exactly
            ``evaluation_episodes``).
        mu_standard_error_target: that standard error, in the units of ``mu`` (for ``pi_0``,
            which answers no ``w``, the Euclidean norm of the per-feature standard errors).
        learner_kwargs: passed to the SB3 constructor (e.g. ``n_steps``, ``learning_rate``).
    """

    learner: SB3Algorithm = setting("ppo", flags=("--inner",), help="forward RL learner (ppo)")
    timesteps: int = setting(
        10_000, flags=("--timesteps",), help="environment steps per iteration (10000)"
    )
    warm_start: bool = setting(
        True,
        flags=("--warm-start",),
        help="continue the previous iteration's model (default); --no-warm-start trains each "
        "iteration from scratch",
    )
    n_envs: int = setting(4, flags=("--n-envs",), help="training environments (4)")
    normalize: bool = setting(
        False,
        flags=("--normalize",),
        help="VecNormalize observations and rewards, reward statistics reset per w (on by "
        "default on the command line; --no-normalize: raw)",
        command_line_default=True,
    )
    reset_critic: bool = setting(
        False,
        flags=("--reset-critic",),
        help="on warm starts, give the critic fresh weights and restart the optimiser",
    )
    patience: int | None = setting(
        None,
        flags=("--patience",),
        help="stop an iteration's training after N windows without improvement",
    )
    check_every: int = setting(
        2_048,
        flags=("--check-every",),
        help="the window of --patience and the chunk of --max-timesteps, in steps (2048)",
    )
    min_improvement: float = setting(
        0.01,
        flags=("--min-improvement",),
        help="the relative improvement of the training reward a window must make (0.01)",
    )
    max_timesteps: int | None = setting(
        None,
        flags=("--max-timesteps",),
        help="let an iteration still climbing (its last window of training reward improved) "
        "go on past --timesteps, in chunks, up to this many steps (default: --timesteps)",
    )
    pretrain_epochs: int = setting(
        0,
        flags=("--pretrain-epochs",),
        help="fit the policy to the demonstrations (behavioural cloning) for N epochs before "
        "the first w; pi_0 is then the fitted policy (ppo, sac: the actor's likelihood; dqn: "
        "a large margin for the demonstrated actions; command line default 30; 0: random pi_0)",
        command_line_default=30,
    )
    pretrain_learning_rate: float = setting(
        3e-3, flags=("--pretrain-learning-rate",), help="that fit's Adam step size (0.003)"
    )
    pretrain_batch_size: int = setting(
        256, flags=("--pretrain-batch-size",), help="that fit's minibatch size (256)"
    )
    relabel_replay_buffer: bool = setting(
        False,
        flags=("--relabel-replay-buffer",),
        help="keep an off-policy learner's replay buffer across w's, its rewards recomputed "
        "as w . phi for each new w (sac, dqn; default: emptied for each w)",
    )
    replay_demonstrations: bool = setting(
        False,
        flags=("--replay-demonstrations",),
        help="put the demonstrated transitions into the replay buffer, rewarded w . phi for "
        "each w (sac, dqn)",
    )
    evaluation_episodes: int = setting(
        20,
        flags=("--mu-episodes", "--evaluation-episodes"),
        help="Monte Carlo episodes for each mu (20)",
    )
    horizon: int = setting(
        500, flags=("--mu-horizon",), help="the longest Monte Carlo episode, in steps (500)"
    )
    max_evaluation_episodes: int | None = setting(
        None,
        flags=("--mu-max-episodes",),
        help="run more episodes until the standard error of w . mu reaches --mu-target, up to "
        "this many (default: exactly --mu-episodes)",
    )
    mu_standard_error_target: float | None = setting(
        None,
        flags=("--mu-target",),
        scaled=True,
        help="that standard error on the (1 - gamma)-scaled axis, like --scaled-eps (default: "
        "half of --scaled-eps)",
    )
    learner_kwargs: dict[str, Any] = setting(
        default_factory=dict,
        flags=("--learner-kwargs",),
        metavar="JSON",
        help="a JSON object passed to the SB3 constructor, e.g. '{\"learning_rate\": 0.001}'",
    )

    def __post_init__(self) -> None:
        if self.learner not in LEARNERS:
            raise ValueError(f"learner must be 'ppo', 'sac' or 'dqn', got {self.learner!r}")
        for name in ("timesteps", "n_envs", "check_every", "pretrain_batch_size",
                     "evaluation_episodes", "horizon"):  # fmt: skip
            check_positive_int(getattr(self, name), name)
        for name in ("warm_start", "normalize", "reset_critic", "relabel_replay_buffer",
                     "replay_demonstrations"):  # fmt: skip
            if not isinstance(getattr(self, name), bool):
                raise ValueError(f"{name} must be True or False, got {getattr(self, name)!r}")
        check_positive_int(self.pretrain_epochs, "pretrain_epochs", minimum=0)
        check_real(self.pretrain_learning_rate, "pretrain_learning_rate", minimum=0, strict=True)
        if self.patience is not None:
            check_positive_int(self.patience, "patience")
        check_real(self.min_improvement, "min_improvement", minimum=0, wording=">= 0")
        if self.max_timesteps is not None:
            check_positive_int(self.max_timesteps, "max_timesteps")
            if self.max_timesteps < self.timesteps:
                raise ValueError(
                    f"max_timesteps ({self.max_timesteps}) must be >= timesteps "
                    f"({self.timesteps}): it caps the extended budget"
                )
        if self.max_evaluation_episodes is not None:
            check_positive_int(self.max_evaluation_episodes, "max_evaluation_episodes")
            if self.max_evaluation_episodes < self.evaluation_episodes:
                raise ValueError(
                    f"max_evaluation_episodes ({self.max_evaluation_episodes}) must be >= "
                    f"evaluation_episodes ({self.evaluation_episodes})"
                )
            if self.mu_standard_error_target is None:
                raise ValueError(
                    "max_evaluation_episodes needs mu_standard_error_target (the standard error "
                    "of w . mu to reach, in the units of mu; e.g. eps / 2)"
                )
        if self.mu_standard_error_target is not None:
            check_real(self.mu_standard_error_target, "mu_standard_error_target", minimum=0)
        if not isinstance(self.learner_kwargs, Mapping) or not all(
            isinstance(key, str) for key in self.learner_kwargs
        ):
            raise ValueError(
                "learner_kwargs must be a mapping of SB3 keyword names to values, got "
                f"{self.learner_kwargs!r}"
            )
        object.__setattr__(self, "learner_kwargs", dict(self.learner_kwargs))
        check_replay_options(
            self.learner,
            self.learner_kwargs,
            relabel=self.relabel_replay_buffer,
            replay_demonstrations=self.replay_demonstrations,
        )

    @property
    def pretrain(self) -> bool:
        """Whether every new model is fitted to the demonstrations first."""
        return self.pretrain_epochs > 0

    @property
    def timestep_cap(self) -> int:
        """The most training steps of one iteration: ``max_timesteps``, else ``timesteps``."""
        return self.timesteps if self.max_timesteps is None else self.max_timesteps

    @property
    def episode_cap(self) -> int:
        """The most Monte Carlo episodes of one ``mu``.

        ``max_evaluation_episodes``, else ``evaluation_episodes``.
        """
        if self.max_evaluation_episodes is None:
            return self.evaluation_episodes
        return self.max_evaluation_episodes

    @property
    def uses_demonstrations(self) -> bool:
        """Whether the inner loop needs the demonstrations (to pretrain or to replay them)."""
        return self.pretrain or self.replay_demonstrations

    def description(self) -> dict[str, Any]:
        """The settings as JSON values (what a checkpoint stores).

        ``learner_kwargs`` values that JSON cannot hold (a class, a function) are kept as
        their ``repr``.
        """
        return {key: _plain(value) for key, value in asdict(self).items()}

    @classmethod
    def field_names(cls) -> tuple[str, ...]:
        """The fields, in the order the command line lists them."""
        return tuple(item.name for item in fields(cls))


def _plain(value: Any) -> Any:
    """``value`` as JSON (nested mappings and lists kept, anything else JSON lacks as repr)."""
    if value is None or isinstance(value, (bool, int, float, str)):
        return value
    if isinstance(value, Mapping):
        return {str(key): _plain(item) for key, item in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain(item) for item in value]
    return repr(value)


def check_replay_options(
    learner: str,
    learner_kwargs: Mapping[str, Any] | None,
    *,
    relabel: bool,
    replay_demonstrations: bool,
) -> None:
    """Refuse, with the fix, the replay-buffer options a learner cannot honour.

    Both need an off-policy learner's buffer (PPO has none) with stored next observations (no
    ``optimize_memory_usage``). ``relabel`` and ``replay_demonstrations`` say whether each
    option is asked for, so a caller can refuse before it records any demonstrations.

    Raises:
        ValueError: naming the option and what to change.
    """
    options = {
        "relabel_replay_buffer": (relabel, "keeps", "drop relabel_replay_buffer"),
        "replay_demonstrations": (
            replay_demonstrations,
            "fills",
            "pretrain_epochs to fit PPO's actor",
        ),
    }
    for name, (given, verb, ppo_fix) in options.items():
        if not given:
            continue
        if learner == "ppo":
            raise ValueError(
                f"{name} {verb} an off-policy learner's replay buffer and PPO has none: use "
                f"learner='sac' or 'dqn', or {ppo_fix}"
            )
        if (learner_kwargs or {}).get("optimize_memory_usage"):
            raise ValueError(
                f"{name} needs the stored next observations: drop optimize_memory_usage from "
                "learner_kwargs"
            )


#: How many pretraining epochs ``pretrain=`` meant when ``pretrain_epochs`` was not given.
_KEYWORD_PRETRAIN_EPOCHS = 30


def settings_from_keywords(
    keywords: Mapping[str, Any],
) -> tuple[StableBaselinesSettings, Demonstrations | None]:
    """The settings and demonstrations that the deprecated keyword form meant.

    The keyword form is that of :class:`StableBaselinesInnerLoop`'s constructor.

    There, ``pretrain=`` and ``replay_demonstrations=`` took the demonstrations themselves,
    ``pretrain_epochs`` (default 30) counted only with ``pretrain``, and
    ``learner_kwargs=None`` meant none.

    Raises:
        TypeError: for a keyword that is no setting.
        ValueError: for pretraining and replayed demonstrations that differ.
    """
    options = dict(keywords)
    pretrain = options.pop("pretrain", None)
    replayed = options.pop("replay_demonstrations", None)
    if isinstance(replayed, bool):
        raise TypeError("replay_demonstrations= took the demonstrations themselves")
    if pretrain is not None and replayed is not None and pretrain is not replayed:
        raise ValueError(
            "pretrain= and replay_demonstrations= give different demonstrations; the settings "
            "take one set: pass settings=StableBaselinesSettings(...) and demonstrations="
        )
    if pretrain is None:
        epochs = options.pop("pretrain_epochs", None)
        if epochs is not None:
            check_positive_int(epochs, "pretrain_epochs")
    else:
        options["pretrain_epochs"] = check_positive_int(
            options.get("pretrain_epochs", _KEYWORD_PRETRAIN_EPOCHS), "pretrain_epochs"
        )
    if options.get("learner_kwargs", {}) is None:
        options["learner_kwargs"] = {}
    unknown = sorted(set(options) - set(StableBaselinesSettings.field_names()))
    if unknown:
        raise TypeError(f"StableBaselinesInnerLoop got unexpected keyword arguments {unknown}")
    settings = StableBaselinesSettings(**options, replay_demonstrations=replayed is not None)
    return settings, pretrain if pretrain is not None else replayed
