"""Apprenticeship-learning algorithms: the outer loops (projection, max-margin, MWAL), their pure
update steps, the mixture (nearest point of the hull), LPAL and the result types."""

from apprenticeship.algorithms.learner import apprenticeship_learning, max_margin, projection
from apprenticeship.algorithms.lpal import LPALResult, lpal, lpal_constraints
from apprenticeship.algorithms.max_margin import MaxMarginStep, max_margin_step
from apprenticeship.algorithms.mixing import HullProjection, nearest_point_in_hull
from apprenticeship.algorithms.mwal import (
    MWALGuarantee,
    mwal,
    mwal_guarantee,
    mwal_iterations,
    mwal_regret,
)
from apprenticeship.algorithms.projection import ProjectionStep, projection_step
from apprenticeship.algorithms.result import ApprenticeshipResult, IterationRecord

__all__ = [
    "ApprenticeshipResult",
    "HullProjection",
    "IterationRecord",
    "LPALResult",
    "MWALGuarantee",
    "MaxMarginStep",
    "ProjectionStep",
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
]
