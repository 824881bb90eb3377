"""Apprenticeship-learning algorithms: the outer loops (projection, max-margin, MWAL) over one
driver (:mod:`.driver`), their pure update steps (:mod:`.projection_step`,
:mod:`.max_margin_step`), the mixture (nearest point of the hull), LPAL and the result types."""

from apprenticeship.algorithms.driver import (
    IterationCallback,
    RuleUpdate,
    UpdateRule,
    run_outer_loop,
)
from apprenticeship.algorithms.learner import (
    MaxMarginRule,
    ProjectionRule,
    apprenticeship_learning,
    max_margin,
    projection,
)
from apprenticeship.algorithms.lpal import LPALResult, lpal, lpal_constraints
from apprenticeship.algorithms.max_margin_step import MaxMarginStep, max_margin_step
from apprenticeship.algorithms.mixing import HullProjection, nearest_point_in_hull
from apprenticeship.algorithms.mwal import (
    MWALGuarantee,
    MWALRule,
    mwal,
    mwal_guarantee,
    mwal_iterations,
    mwal_regret,
)
from apprenticeship.algorithms.projection_step import ProjectionStep, projection_step
from apprenticeship.algorithms.result import ApprenticeshipResult, IterationRecord

__all__ = [
    "ApprenticeshipResult",
    "HullProjection",
    "IterationCallback",
    "IterationRecord",
    "LPALResult",
    "MWALGuarantee",
    "MWALRule",
    "MaxMarginRule",
    "MaxMarginStep",
    "ProjectionRule",
    "ProjectionStep",
    "RuleUpdate",
    "UpdateRule",
    "apprenticeship_learning",
    "lpal",
    "lpal_constraints",
    "max_margin",
    "max_margin_step",
    "mwal",
    "mwal_guarantee",
    "mwal_iterations",
    "mwal_regret",
    "nearest_point_in_hull",
    "projection",
    "projection_step",
    "run_outer_loop",
]
