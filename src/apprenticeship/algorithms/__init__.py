"""Apprenticeship-learning algorithms: the outer loops, their steps, the mixture and LPAL.

The outer loops (projection, max-margin, MWAL) run over one driver (:mod:`.driver`, which also steps
them one iteration at a time; projection and max-margin in :mod:`.learner`, MWAL in
:mod:`.multiplicative_weights` with its game's state in :mod:`.mwal_rule`), with their pure update
steps (:mod:`.steps`), the mixture (nearest point of the hull, :mod:`.mixing`), LPAL
(:mod:`.linear_program`) and the result types.

No submodule shares its name with a function, so ``apprenticeship.algorithms.<module>`` is
always the module.
"""

from apprenticeship.algorithms.driver import (
    IterationCallback,
    IterationStep,
    OuterLoopSteps,
    RuleUpdate,
    UpdateRule,
    iterate_outer_loop,
    run_outer_loop,
)
from apprenticeship.algorithms.learner import (
    MaxMarginRule,
    ProjectionRule,
    apprenticeship_learning,
    apprenticeship_learning_steps,
    max_margin,
    projection,
)
from apprenticeship.algorithms.linear_program import LPALResult, lpal, lpal_constraints
from apprenticeship.algorithms.mixing import HullProjection, nearest_point_in_hull
from apprenticeship.algorithms.multiplicative_weights import (
    MWALGuarantee,
    mwal,
    mwal_guarantee,
    mwal_iterations,
    mwal_regret,
    mwal_steps,
)
from apprenticeship.algorithms.mwal_rule import MWALRule
from apprenticeship.algorithms.result import (
    ApprenticeshipResult,
    IterationRecord,
    ResultFormatError,
)
from apprenticeship.algorithms.steps import (
    MaxMarginStep,
    ProjectionStep,
    max_margin_step,
    projection_step,
)

__all__ = [
    "ApprenticeshipResult",
    "HullProjection",
    "IterationCallback",
    "IterationRecord",
    "IterationStep",
    "LPALResult",
    "MWALGuarantee",
    "MWALRule",
    "MaxMarginRule",
    "MaxMarginStep",
    "OuterLoopSteps",
    "ProjectionRule",
    "ProjectionStep",
    "ResultFormatError",
    "RuleUpdate",
    "UpdateRule",
    "apprenticeship_learning",
    "apprenticeship_learning_steps",
    "iterate_outer_loop",
    "lpal",
    "lpal_constraints",
    "max_margin",
    "max_margin_step",
    "mwal",
    "mwal_guarantee",
    "mwal_iterations",
    "mwal_regret",
    "mwal_steps",
    "nearest_point_in_hull",
    "projection",
    "projection_step",
    "run_outer_loop",
]
