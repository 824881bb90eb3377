"""The top-level API of ``import apprenticeship as ap``: its version and the names it exports.

That the import stays light, numpy and scipy only, is tests/cli/test_cli.py's
``test_import_stays_light``.
"""

from __future__ import annotations

import importlib.metadata
import re
from pathlib import Path

import pytest

import apprenticeship as ap

PYPROJECT = Path(__file__).resolve().parent.parent / "pyproject.toml"

#: The names users call as ``ap.<name>`` (the top level's ``__all__`` before the redesign): every
#: one keeps working, whatever module it comes to live in.
PUBLIC_NAMES = (
    "ApprenticeshipResult",
    "Bounds",
    "CallableFeatures",
    "DemonstrationFormatError",
    "Demonstrations",
    "FeatureMap",
    "FeatureWeights",
    "HullProjection",
    "InnerLoop",
    "InnerLoopResponse",
    "IterationRecord",
    "LPALResult",
    "MWALGuarantee",
    "MaxEntResult",
    "MaxMarginStep",
    "MixturePolicy",
    "MonteCarloEstimate",
    "Objectworld",
    "OneHotFeatures",
    "PlanningResult",
    "ProjectionStep",
    "RadialBasisFeatures",
    "ReplayInnerLoop",
    "SoftPlanningResult",
    "StateActionRewards",
    "StateRewards",
    "TabularInnerLoop",
    "TabularMDP",
    "TabularPolicy",
    "TileCoding",
    "Trajectory",
    "__version__",
    "achieved_accuracy",
    "apprenticeship_learning",
    "behavioral_cloning",
    "bounds",
    "check_feature_map",
    "discounted_feature_sums",
    "empirical_feature_expectations",
    "expected_return",
    "expected_value_difference",
    "expected_value_difference_of_reward",
    "feature_expectations",
    "features_for_space",
    "from_gymnasium",
    "gridworld",
    "highway_mdp",
    "iteration_bound",
    "load_demonstrations",
    "lpal",
    "macrocell_features",
    "macrocell_of_states",
    "max_margin",
    "max_margin_step",
    "maxent_dual",
    "maxent_irl",
    "mimic_the_expert",
    "misprediction_rate",
    "monte_carlo_feature_expectations",
    "mwal",
    "mwal_guarantee",
    "nearest_point_in_hull",
    "normalize_features",
    "objectworld",
    "occupancy_measure",
    "parameterized_majority",
    "parameterized_stochastic",
    "policy_iteration",
    "policy_values",
    "projection",
    "projection_step",
    "random_mdp",
    "rollout",
    "sample_bound",
    "sample_sparse_weights",
    "save_demonstrations",
    "soft_occupancy_measure",
    "soft_policy_iteration",
    "soft_value_iteration",
    "state_action_occupancy",
    "truncation_error_bound",
    "truncation_horizon",
    "value_iteration",
)

#: Engine tuning constants: attributes of the top level (users may read them), not in ``__all__``.
CONSTANTS = ("DIRECT_SOLVER_MAX_STATES", "PROBABILITY_ATOL")


def pyproject_version() -> str:
    """``version`` of the ``[project]`` table (a regex: tomllib is Python 3.11+)."""
    project = re.search(r"^\[project\]\n(.*?)(?=^\[)", PYPROJECT.read_text(), re.S | re.M)
    assert project is not None
    version = re.search(r'^version\s*=\s*"([^"]+)"', project.group(1), re.M)
    assert version is not None
    return version.group(1)


def test_version_comes_from_the_package_metadata() -> None:
    assert ap.__version__ == importlib.metadata.version("apprenticeship") == pyproject_version()


def test_every_exported_name_resolves() -> None:
    missing = [name for name in ap.__all__ if not hasattr(ap, name)]
    assert not missing
    assert len(set(ap.__all__)) == len(ap.__all__)


def test_all_lists_public_names_only() -> None:
    private = [name for name in ap.__all__ if name.startswith("_") and name != "__version__"]
    assert not private
    assert not set(CONSTANTS) & set(ap.__all__)


@pytest.mark.parametrize("name", PUBLIC_NAMES + CONSTANTS)
def test_public_name_keeps_working(name: str) -> None:
    assert getattr(ap, name) is not None
    if name not in CONSTANTS:
        assert name in ap.__all__


def test_star_import_gives_the_public_api() -> None:
    namespace: dict[str, object] = {}
    exec("from apprenticeship import *", namespace)
    assert set(PUBLIC_NAMES) <= namespace.keys()
    assert not set(CONSTANTS) & namespace.keys()
