"""The SB3 inner loop's settings: validated when built, stored as JSON, compared on resume.

The deprecated keyword form means what it meant.
"""

from __future__ import annotations

import dataclasses
import json
import math
from typing import Any

import numpy as np
import pytest

import apprenticeship as ap
from apprenticeship.inner_loops.sb3_settings import StableBaselinesSettings


def test_the_defaults_are_the_inner_loops_former_defaults() -> None:
    settings = StableBaselinesSettings()
    assert (settings.learner, settings.timesteps, settings.n_envs, settings.warm_start) == (
        "ppo", 10_000, 4, True
    )  # fmt: skip
    assert (settings.evaluation_episodes, settings.horizon, settings.check_every) == (20, 500, 2048)
    assert not settings.pretrain and not settings.uses_demonstrations
    assert (settings.timestep_cap, settings.episode_cap) == (10_000, 20)
    with pytest.raises(dataclasses.FrozenInstanceError):
        settings.timesteps = 5  # type: ignore[misc]


@pytest.mark.parametrize(
    ("changes", "message"),
    [
        ({"timesteps": -5}, "timesteps must be an integer >= 1, got -5"),
        ({"n_envs": 0}, "n_envs must be an integer >= 1"),
        ({"horizon": 2.5}, "horizon must be an integer"),
        ({"learner": "a2c"}, "learner must be 'ppo', 'sac' or 'dqn', got 'a2c'"),
        ({"warm_start": "yes"}, "warm_start must be True or False"),
        ({"pretrain_epochs": -1}, "pretrain_epochs must be an integer >= 0"),
        ({"pretrain_learning_rate": 0.0}, "pretrain_learning_rate must be a positive number"),
        ({"patience": 0}, "patience must be an integer >= 1"),
        ({"min_improvement": -0.1}, "min_improvement must be >= 0"),
        ({"min_improvement": math.nan}, "min_improvement must be >= 0"),
        ({"timesteps": 100, "max_timesteps": 50}, r"max_timesteps \(50\) must be >= timesteps"),
        ({"evaluation_episodes": 10, "max_evaluation_episodes": 5, "mu_standard_error_target": 1},
         r"max_evaluation_episodes \(5\) must be >= evaluation_episodes \(10\)"),
        ({"max_evaluation_episodes": 40}, "needs mu_standard_error_target"),
        ({"mu_standard_error_target": -1.0}, "mu_standard_error_target must be"),
        ({"relabel_replay_buffer": True}, "PPO has none"),
        ({"learner": "dqn", "replay_demonstrations": True,
          "learner_kwargs": {"optimize_memory_usage": True}}, "drop optimize_memory_usage"),
        ({"learner_kwargs": [("n_steps", 8)]}, "learner_kwargs must be a mapping"),
    ],
)  # fmt: skip
def test_bad_settings_are_refused_by_name(changes: dict[str, Any], message: str) -> None:
    with pytest.raises(ValueError, match=message):
        StableBaselinesSettings(**changes)


def test_the_caps_and_the_learner_kwargs_copy() -> None:
    kwargs = {"n_steps": 64}
    settings = StableBaselinesSettings(
        timesteps=100, max_timesteps=300, max_evaluation_episodes=50,
        mu_standard_error_target=0.1, pretrain_epochs=3, learner_kwargs=kwargs,
    )  # fmt: skip
    assert (settings.timestep_cap, settings.episode_cap) == (300, 50)
    assert settings.pretrain and settings.uses_demonstrations
    kwargs["n_steps"] = 8  # the caller's dict is not the settings'
    assert settings.learner_kwargs == {"n_steps": 64}


def test_the_description_is_json_and_keeps_every_field() -> None:
    class Activation:
        pass

    settings = StableBaselinesSettings(
        learner="sac", learner_kwargs={"policy_kwargs": {"activation_fn": Activation}}
    )
    description = json.loads(json.dumps(settings.description()))
    assert list(description) == list(StableBaselinesSettings.field_names())
    assert description["learner"] == "sac" and description["timesteps"] == 10_000
    # What JSON cannot hold is kept as its repr, so a changed class still compares unequal.
    assert description["learner_kwargs"]["policy_kwargs"]["activation_fn"] == repr(Activation)
    plain = StableBaselinesSettings(learner_kwargs={"gamma_x": [1, 2]})
    assert StableBaselinesSettings(**plain.description()) == plain


# ---------------------------------------------------------------------- the deprecated keywords
def demonstrations() -> ap.Demonstrations:
    return ap.Demonstrations(
        observations=np.zeros((3, 4), dtype=np.float32),
        actions=np.array([0, 1]),
        offsets=np.array([0, 2]),
        terminated=np.array([False]),
        truncated=np.array([True]),
    )


def test_the_keyword_form_means_what_it_meant() -> None:
    from apprenticeship.inner_loops.sb3_settings import settings_from_keywords

    demos = demonstrations()
    # pretrain= took the demonstrations, with 30 epochs unless told otherwise.
    settings, given = settings_from_keywords({"pretrain": demos, "timesteps": 64})
    assert (settings.pretrain_epochs, settings.timesteps, given) == (30, 64, demos)
    settings, _ = settings_from_keywords({"pretrain": demos, "pretrain_epochs": 4})
    assert settings.pretrain_epochs == 4
    # Without pretrain=, pretrain_epochs did nothing (but had to be a count).
    settings, given = settings_from_keywords({"pretrain_epochs": 40})
    assert settings.pretrain_epochs == 0 and given is None
    with pytest.raises(ValueError, match="pretrain_epochs"):
        settings_from_keywords({"pretrain_epochs": 0})
    # replay_demonstrations= took the demonstrations too; learner_kwargs=None meant none.
    settings, given = settings_from_keywords(
        {"learner": "dqn", "replay_demonstrations": demos, "learner_kwargs": None}
    )
    assert settings.replay_demonstrations and given is demos and settings.learner_kwargs == {}
    settings, given = settings_from_keywords({"learner": "dqn", "replay_demonstrations": None})
    assert not settings.replay_demonstrations and given is None
    with pytest.raises(ValueError, match="different demonstrations"):
        settings_from_keywords(
            {"learner": "dqn", "pretrain": demos, "replay_demonstrations": demonstrations()}
        )
    with pytest.raises(TypeError, match="unexpected keyword arguments \\['timestep'\\]"):
        settings_from_keywords({"timestep": 5})


# ---------------------------------------------------------------------- the loop and its files
def test_the_inner_loop_takes_the_settings_and_refuses_a_resume_that_changes_one(
    tmp_path: Any,
) -> None:
    pytest.importorskip("stable_baselines3")
    pytest.importorskip("torch")
    from apprenticeship.envs import TabularEnv
    from apprenticeship.inner_loops.sb3 import StableBaselinesInnerLoop
    from apprenticeship.inner_loops.sb3_checkpoint import CheckpointFormatError

    mdp = ap.random_mdp(6, 2, 6, gamma=0.9, seed=0)

    def loop(settings: StableBaselinesSettings, **options: Any) -> StableBaselinesInnerLoop:
        return StableBaselinesInnerLoop(
            lambda: TabularEnv(mdp, max_episode_steps=10), ap.OneHotFeatures(6), settings,
            **{"gamma": 0.9, "seed": 3, **options},
        )  # fmt: skip

    settings = StableBaselinesSettings(n_envs=2, timesteps=64, evaluation_episodes=2)
    inner = loop(settings)
    assert inner.settings is settings and inner.training_envs.num_envs == 2
    inner.save_checkpoint(tmp_path / "inner")
    stored = json.loads((tmp_path / "inner" / "inner_loop.json").read_text())
    assert stored["settings"] == {**settings.description(), "gamma": 0.9, "seed": 3}
    loop(settings).load_checkpoint(tmp_path / "inner")  # the same settings: accepted
    changed = dataclasses.replace(settings, timesteps=128)
    with pytest.raises(CheckpointFormatError, match="saved with timesteps=64, not 128"):
        loop(changed).load_checkpoint(tmp_path / "inner")
    with pytest.raises(CheckpointFormatError, match=r"saved with gamma=0\.9, not 0\.8"):
        loop(settings, gamma=0.8).load_checkpoint(tmp_path / "inner")
    with pytest.raises(ValueError, match="need the demonstrations: pass demonstrations="):
        loop(dataclasses.replace(settings, pretrain_epochs=2))
    with pytest.raises(TypeError, match="not both"):
        StableBaselinesInnerLoop(lambda: TabularEnv(mdp), ap.OneHotFeatures(6), settings,
                                 timesteps=64)  # fmt: skip


# ---------------------------------------------------------------------- the deprecated forms
# The only tests that use them: anywhere else the ApprenticeshipDeprecationWarning is an error
# (pyproject.toml's filterwarnings).
def test_the_deprecated_keyword_form_builds_the_same_loop_and_warns() -> None:
    pytest.importorskip("stable_baselines3")
    pytest.importorskip("torch")
    from apprenticeship.envs import TabularEnv
    from apprenticeship.inner_loops.sb3 import StableBaselinesInnerLoop

    mdp = ap.random_mdp(6, 2, 6, gamma=0.9, seed=0)
    demos = ap.Demonstrations.from_trajectories([ap.Trajectory([0, 1, 2], [0, 1])])
    with pytest.warns(
        ap.ApprenticeshipDeprecationWarning, match="settings=StableBaselinesSettings"
    ):
        legacy = StableBaselinesInnerLoop(
            lambda: TabularEnv(mdp), ap.OneHotFeatures(6), learner="dqn", n_envs=2, timesteps=64,
            evaluation_episodes=2, gamma=0.9, seed=3, pretrain=demos,
        )  # fmt: skip
    assert legacy.settings == StableBaselinesSettings(
        learner="dqn", n_envs=2, timesteps=64, evaluation_episodes=2, pretrain_epochs=30
    )
    assert legacy.pretrain_demonstrations is demos and (legacy.gamma, legacy.seed) == (0.9, 3)


def test_the_deprecated_attributes_read_and_replace_the_settings_and_warn() -> None:
    pytest.importorskip("stable_baselines3")
    pytest.importorskip("torch")
    from apprenticeship.envs import TabularEnv
    from apprenticeship.inner_loops.sb3 import StableBaselinesInnerLoop

    mdp = ap.random_mdp(6, 2, 6, gamma=0.9, seed=0)
    settings = StableBaselinesSettings(n_envs=2, timesteps=64, evaluation_episodes=2)
    inner = StableBaselinesInnerLoop(lambda: TabularEnv(mdp), ap.OneHotFeatures(6), settings)
    with pytest.warns(ap.ApprenticeshipDeprecationWarning, match=r"use \.settings\.timesteps"):
        assert inner.timesteps == 64  # type: ignore[attr-defined]
    with pytest.warns(ap.ApprenticeshipDeprecationWarning, match=r"replace\(inner\.settings"):
        inner.reset_critic = True  # type: ignore[attr-defined]
    assert inner.settings == dataclasses.replace(settings, reset_critic=True)
    # A write is validated like the settings it replaces.
    with pytest.warns(ap.ApprenticeshipDeprecationWarning), pytest.raises(ValueError, match=">= 1"):
        inner.timesteps = 0  # type: ignore[attr-defined]
    assert inner.settings.timesteps == 64
