"""The tabular model: :class:`TabularMDP`, its reward forms and its policies.

* :mod:`apprenticeship.tabular.mdp`: the model (transitions, start distribution ``D``,
  ``gamma``, features; sampling; memory report);
* :mod:`apprenticeship.tabular.rewards`: :class:`StateRewards`, :class:`StateActionRewards`,
  :class:`FeatureWeights` and the one resolver;
* :mod:`apprenticeship.tabular.policies`: :class:`TabularPolicy` and :class:`MixturePolicy`;
* :mod:`apprenticeship.tabular.transitions`: the stacked ``(S*A) x S`` transition layout, its
  validation, a policy's ``P_pi`` (the planners' building blocks).

The features ``phi(s)`` / ``phi(s, a)`` (:class:`TabularFeatures`) live in the package-private
``_features`` module; the model builds and validates them.
"""

from apprenticeship.tabular._features import TabularFeatures
from apprenticeship.tabular.mdp import TabularMDP, normalize_features
from apprenticeship.tabular.policies import MixturePolicy, TabularPolicy
from apprenticeship.tabular.rewards import FeatureWeights, StateActionRewards, StateRewards

__all__ = [
    "FeatureWeights",
    "MixturePolicy",
    "StateActionRewards",
    "StateRewards",
    "TabularFeatures",
    "TabularMDP",
    "TabularPolicy",
    "normalize_features",
]
