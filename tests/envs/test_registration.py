"""The library's Gymnasium conventions.

Registration on ``import apprenticeship`` (in either import order, without importing gymnasium
early), and Gymnasium's ``check_env`` passing for every registered environment, :class:`TabularEnv`
and :class:`FeatureRewardWrapper`.
"""

from __future__ import annotations

import subprocess
import sys
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import apprenticeship as ap
from apprenticeship._registration import ENVIRONMENTS
from apprenticeship.envs import FeatureRewardWrapper, TabularEnv

REGISTERED = [env_id for env_id, *_ in ENVIRONMENTS]


def _run(code: str) -> str:
    result = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True, timeout=60
    )
    return result.stdout.strip()


@pytest.mark.slow  # three fresh interpreters importing gymnasium
@pytest.mark.parametrize(
    "code",
    [
        "import apprenticeship, gymnasium as gym",  # apprenticeship first: the import hook
        "import gymnasium as gym, apprenticeship",  # gymnasium first: registered at once
        "import gymnasium as gym",  # Gymnasium's module:EnvId form below imports apprenticeship
    ],
)
def test_make_after_import_in_either_order(code: str) -> None:
    prefix = "apprenticeship:" if code == "import gymnasium as gym" else ""
    made = _run(
        f"{code}; import sys\n"
        f"env = gym.make('{prefix}apprenticeship/Highway-v0')\n"
        "print(env.spec.id, env.spec.max_episode_steps, 'apprenticeship.envs' in sys.modules)"
    )
    assert made == "apprenticeship/Highway-v0 1200 True"


def test_import_registers_without_importing_gymnasium() -> None:
    assert _run("import sys, apprenticeship; print('gymnasium' in sys.modules)") == "False"


def test_registered_ids_are_in_the_registry() -> None:
    assert set(REGISTERED) <= set(gym.registry)
    assert gym.spec("apprenticeship/HighwayVector-v0").kwargs == {"observation_type": "vector"}


@pytest.mark.parametrize("env_id", REGISTERED)
def test_registered_environments_pass_check_env(env_id: str) -> None:
    env = gym.make(env_id)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a checker warning is a failure here
        check_env(env.unwrapped, skip_render_check=True)
    env.close()


def test_tabular_env_passes_check_env() -> None:
    env = TabularEnv(ap.random_mdp(12, 3, 4, seed=0), max_episode_steps=20)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(env, skip_render_check=True)


def test_feature_reward_wrapper_passes_check_env() -> None:
    mdp = ap.random_mdp(12, 3, 4, seed=1)
    wrapped = FeatureRewardWrapper(
        TabularEnv(mdp, max_episode_steps=20), ap.OneHotFeatures(mdp.n_states), np.ones(12) / 12
    )
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        # the one warning a wrapper always gets ("different from the unwrapped version")
        warnings.filterwarnings("ignore", message=".*different from the unwrapped version")
        check_env(wrapped, skip_render_check=True)


def test_version_flag() -> None:
    from apprenticeship.cli import main

    with pytest.raises(SystemExit) as exit_info:
        main(["--version"])
    assert exit_info.value.code == 0
    out = _run("from apprenticeship.cli import main; main(['--version'])")
    assert out == f"apprenticeship {ap.__version__}"
