"""apprenticeship: apprenticeship learning via inverse reinforcement learning (Abbeel & Ng 2004).

The public API is re-exported here; only ``__version__`` (read from the installed package's
metadata) is defined in this module, besides the deprecated old module paths
(``apprenticeship.mdp`` is ``apprenticeship.tabular.mdp``, with a ``DeprecationWarning``). Only
numpy and scipy are imported on ``import apprenticeship``.
``DIRECT_SOLVER_MAX_STATES`` and ``PROBABILITY_ATOL`` stay importable here as attributes but are
tuning constants of the engine, not listed in ``__all__``.
"""

from importlib.metadata import PackageNotFoundError as _PackageNotFoundError
from importlib.metadata import version as _distribution_version
from types import ModuleType as _ModuleType

# Re-exported as attributes only (the ``as`` says so to ruff and mypy), not part of ``__all__``.
from apprenticeship._linear import DIRECT_SOLVER_MAX_STATES as DIRECT_SOLVER_MAX_STATES
from apprenticeship._moved_modules import moved_module as _moved_module
from apprenticeship._moved_modules import register_moved_modules as _register_moved_modules
from apprenticeship._registration import register_when_gymnasium_loads as _register_environments
from apprenticeship._validation import PROBABILITY_ATOL as PROBABILITY_ATOL
from apprenticeship.algorithms import (
    ApprenticeshipResult,
    HullProjection,
    IterationRecord,
    IterationStep,
    LPALResult,
    MaxMarginStep,
    MWALGuarantee,
    ProjectionStep,
    apprenticeship_learning,
    apprenticeship_learning_steps,
    lpal,
    max_margin,
    max_margin_step,
    mwal,
    mwal_guarantee,
    mwal_steps,
    nearest_point_in_hull,
    projection,
    projection_step,
)
from apprenticeship.baselines import (
    behavioral_cloning,
    mimic_the_expert,
    parameterized_majority,
    parameterized_stochastic,
)
from apprenticeship.bounds import Bounds, achieved_accuracy, bounds, iteration_bound, sample_bound
from apprenticeship.data.demonstrations import (
    Demonstrations,
    Trajectory,
    load_demonstrations,
    rollout,
    save_demonstrations,
)
from apprenticeship.errors import (
    ApprenticeshipDeprecationWarning,
    ApprenticeshipError,
    ApprenticeshipWarning,
    CheckpointFormatError,
    DemonstrationFormatError,
    DirectoryLockedError,
    MaxEntDivergenceWarning,
    MaxEntShiftWarning,
    MissingExtraError,
    NotImprovingWarning,
    ResultFormatError,
    SolverConvergenceError,
    StoredFileError,
)
from apprenticeship.feature_expectations import (
    MonteCarloEstimate,
    discounted_feature_sums,
    empirical_feature_expectations,
    expected_return,
    feature_expectations,
    monte_carlo_feature_expectations,
    occupancy_measure,
    state_action_occupancy,
    truncation_error_bound,
    truncation_horizon,
)
from apprenticeship.features import (
    CallableFeatures,
    FeatureMap,
    OneHotFeatures,
    PerDimensionRadialBasisFeatures,
    RadialBasisFeatures,
    TileCoding,
    check_feature_map,
    features_for_space,
)
from apprenticeship.inner_loops import (
    InnerLoop,
    InnerLoopResponse,
    ReplayInnerLoop,
    TabularInnerLoop,
)
from apprenticeship.irl import MaxEntIterate, MaxEntResult, maxent_dual, maxent_irl
from apprenticeship.metrics import (
    expected_value_difference,
    expected_value_difference_of_reward,
    misprediction_rate,
)
from apprenticeship.planning import PlanningResult, policy_iteration, policy_values, value_iteration
from apprenticeship.planning.soft import (
    SoftPlanningResult,
    soft_occupancy_measure,
    soft_policy_iteration,
    soft_value_iteration,
)
from apprenticeship.tabular.mdp import (
    FeatureWeights,
    StateActionRewards,
    StateRewards,
    TabularMDP,
    normalize_features,
)
from apprenticeship.tabular.policies import MixturePolicy, TabularPolicy
from apprenticeship.worlds import (
    Objectworld,
    from_gymnasium,
    gridworld,
    highway_mdp,
    macrocell_features,
    macrocell_of_states,
    objectworld,
    random_mdp,
    sample_sparse_weights,
)

_register_environments()  # gym.make("apprenticeship/Highway-v0"), gymnasium imported or not
_register_moved_modules()  # ``apprenticeship.mdp`` and the other old paths, with a warning


def __getattr__(name: str) -> _ModuleType:
    """``apprenticeship.mdp`` and the other old module paths as attributes (deprecated)."""
    return _moved_module(name)


try:
    __version__ = _distribution_version("apprenticeship")
except _PackageNotFoundError:  # run from a source tree that was never installed
    __version__ = "0+unknown"

__all__ = [
    "ApprenticeshipDeprecationWarning",
    "ApprenticeshipError",
    "ApprenticeshipResult",
    "ApprenticeshipWarning",
    "Bounds",
    "CallableFeatures",
    "CheckpointFormatError",
    "DemonstrationFormatError",
    "Demonstrations",
    "DirectoryLockedError",
    "FeatureMap",
    "FeatureWeights",
    "HullProjection",
    "InnerLoop",
    "InnerLoopResponse",
    "IterationRecord",
    "IterationStep",
    "LPALResult",
    "MWALGuarantee",
    "MaxEntDivergenceWarning",
    "MaxEntIterate",
    "MaxEntResult",
    "MaxEntShiftWarning",
    "MaxMarginStep",
    "MissingExtraError",
    "MixturePolicy",
    "MonteCarloEstimate",
    "NotImprovingWarning",
    "Objectworld",
    "OneHotFeatures",
    "PerDimensionRadialBasisFeatures",
    "PlanningResult",
    "ProjectionStep",
    "RadialBasisFeatures",
    "ReplayInnerLoop",
    "ResultFormatError",
    "SoftPlanningResult",
    "SolverConvergenceError",
    "StateActionRewards",
    "StateRewards",
    "StoredFileError",
    "TabularInnerLoop",
    "TabularMDP",
    "TabularPolicy",
    "TileCoding",
    "Trajectory",
    "__version__",
    "achieved_accuracy",
    "apprenticeship_learning",
    "apprenticeship_learning_steps",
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
    "mwal_steps",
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
]
