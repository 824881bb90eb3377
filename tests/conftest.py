"""Shared fixtures and brute-force references used across the test suite."""

from __future__ import annotations

import importlib.util
import itertools
import sys
from pathlib import Path
from types import ModuleType

import numpy as np
import pytest

import apprenticeship as ap

BENCHMARKS = Path(__file__).resolve().parents[1] / "benchmarks"


def load_benchmark_script(name: str) -> ModuleType:
    """``benchmarks/<name>.py`` imported as module ``name``.

    It is registered in ``sys.modules``: dataclasses look their module up by name.
    """
    spec = importlib.util.spec_from_file_location(name, BENCHMARKS / f"{name}.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    spec.loader.exec_module(module)
    return module


def dense_transitions(mdp: ap.TabularMDP) -> np.ndarray:
    """The (A, S, S) dense transition array of a small MDP."""
    stacked = mdp.transitions.toarray().reshape(mdp.n_states, mdp.n_actions, mdp.n_states)
    return stacked.transpose(1, 0, 2)


def dense_features(mdp: ap.TabularMDP) -> np.ndarray:
    features = mdp.features
    return features.toarray() if hasattr(features, "toarray") else np.asarray(features)


def brute_force_policy_values(
    mdp: ap.TabularMDP, probabilities: np.ndarray, rewards: np.ndarray
) -> np.ndarray:
    """V^pi by a dense inverse (I - gamma P_pi)^-1 R."""
    P = dense_transitions(mdp)
    P_pi = np.einsum("sa,ast->st", probabilities, P)
    return np.linalg.solve(np.eye(mdp.n_states) - mdp.gamma * P_pi, rewards)


def brute_force_feature_expectations(mdp: ap.TabularMDP, probabilities: np.ndarray) -> np.ndarray:
    """Mu = Phi^T (I - gamma P_pi^T)^-1 D with a dense inverse."""
    P = dense_transitions(mdp)
    P_pi = np.einsum("sa,ast->st", probabilities, P)
    occupancy = np.linalg.inv(np.eye(mdp.n_states) - mdp.gamma * P_pi.T) @ mdp.initial
    return dense_features(mdp).T @ occupancy


def brute_force_optimum(
    mdp: ap.TabularMDP, rewards: np.ndarray
) -> tuple[np.ndarray, list[tuple[int, ...]]]:
    """V* by enumerating every deterministic policy (tiny MDPs only), and the optimal ones."""
    best = None
    optimal: list[tuple[int, ...]] = []
    for actions in itertools.product(range(mdp.n_actions), repeat=mdp.n_states):
        probabilities = np.eye(mdp.n_actions)[list(actions)]
        values = brute_force_policy_values(mdp, probabilities, rewards)
        if best is None or values.sum() > best.sum() + 1e-9:
            best, optimal = values, [actions]
        elif abs(values.sum() - best.sum()) <= 1e-9:
            optimal.append(actions)
    assert best is not None
    return best, optimal


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(12345)


def cli_user_error(capsys: pytest.CaptureFixture[str], argv: list[str]) -> str:
    """Run the command line on ``argv``: exit status 2 and one ``apprenticeship: error:`` line.

    Returns that line (no traceback, nothing else on stderr).
    """
    from apprenticeship.cli import main

    with pytest.raises(SystemExit) as stop:
        main(argv)
    assert stop.value.code == 2
    error = capsys.readouterr().err.strip()
    assert error.startswith("apprenticeship: error: ") and "\n" not in error, error
    assert "Traceback" not in error
    return error
