"""Deep maximum (causal) entropy IRL (Wulfmeier, Ondruska & Posner 2015): a nonlinear reward.

The reward is a small neural network of the state features, ``r(s) = f_theta(phi(s))`` (ReLU
hidden layers, a linear output), and the objective is the maximum causal entropy dual of
:mod:`apprenticeship.irl.maxent` with ``r`` in place of ``Phi theta``:

    g(r) = r . rho_E - E_{s0 ~ D}[V_r(s0)],   dg / dr(s) = rho_E(s) - d_r(s),

where ``rho_E`` is the demonstrations' empirical discounted state visitation and ``d_r`` the
exact discounted state occupancy of the soft-optimal policy for ``r`` (soft policy iteration
and one sparse solve per step). The gradient is back-propagated through the network and the
weights take Adam steps (with L2 weight decay). Linear rewards cannot express objectworld's
published reward (an AND of two distance indicators); this one can.

The network is written here in numpy (two matrix products and a ReLU per layer, Adam in a few
lines) so that the algorithm needs no torch; it is small (``S`` inputs at most a few thousand
rows of ``k`` features). State features only.
"""

from __future__ import annotations

import itertools
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt
import scipy.sparse as sp

from apprenticeship._validation import (
    as_generator,
    callback_stops,
    check_positive_int,
    check_real,
)
from apprenticeship.data.demonstrations import Demonstrations
from apprenticeship.feature_expectations import empirical_feature_expectations
from apprenticeship.planning.soft import (
    SoftPlanningResult,
    soft_occupancy_measure,
    soft_policy_iteration,
)
from apprenticeship.tabular.mdp import StateRewards, TabularMDP
from apprenticeship.tabular.policies import TabularPolicy
from apprenticeship.type_aliases import SeedLike


@dataclass(frozen=True, eq=False)
class DeepMaxEntResult:
    """The learned reward network's output and the soft-optimal policy for it.

    Attributes:
        rewards: the learned state rewards ``r(s)``, shape ``(S,)``.
        planning: the soft planning result for ``rewards`` (its ``policy`` is soft-optimal).
        objective: ``g(r)`` after each step (it should rise).
        gradient_norms: ``||rho_E - d_r||_1`` after each step (0 at a perfect fit).
        iterations: Adam steps taken.
        seconds: wall time.
    """

    rewards: np.ndarray
    planning: SoftPlanningResult
    objective: list[float] = field(default_factory=list)
    gradient_norms: list[float] = field(default_factory=list)
    iterations: int = 0
    seconds: float = 0.0

    @property
    def policy(self) -> TabularPolicy:
        """The soft-optimal policy for the learned reward."""
        return self.planning.policy


@dataclass(frozen=True, eq=False)
class DeepMaxEntStep:
    """One Adam step of :func:`deep_maxent_irl`, as its ``callback`` sees it.

    Attributes:
        iteration: the step's number (1 for the first).
        rewards: the network's rewards ``r(s)`` the step started from (those planned for).
        planning: the soft planning result for ``rewards``.
        objective: ``g(r)`` at ``rewards`` (``result.objective[iteration - 1]``).
        gradient_norm: ``||rho_E - d_r||_1`` at ``rewards``.
    """

    iteration: int
    rewards: np.ndarray
    planning: SoftPlanningResult
    objective: float
    gradient_norm: float


#: Called after every Adam step of :func:`deep_maxent_irl`; returning ``True`` stops it.
DeepMaxEntCallback = Callable[[DeepMaxEntStep], bool | None]


class _Network:
    """A ReLU multilayer perceptron ``(S, k) -> (S,)`` with Adam, in numpy."""

    def __init__(self, sizes: Sequence[int], rng: np.random.Generator) -> None:
        self.weights = [
            rng.normal(0.0, np.sqrt(2.0 / fan_in), (fan_in, fan_out))
            for fan_in, fan_out in itertools.pairwise(sizes)
        ]
        self.biases = [np.zeros(fan_out) for fan_out in sizes[1:]]
        self._moments = [
            (np.zeros_like(p), np.zeros_like(p)) for p in [*self.weights, *self.biases]
        ]
        self._step = 0

    def forward(self, inputs: np.ndarray) -> tuple[np.ndarray, list[np.ndarray]]:
        """The outputs ``(S,)`` and every layer's input (for the backward pass)."""
        layers = [inputs]
        hidden = inputs
        for weight, bias in zip(self.weights[:-1], self.biases[:-1], strict=True):
            hidden = np.maximum(hidden @ weight + bias, 0.0)
            layers.append(hidden)
        return (hidden @ self.weights[-1] + self.biases[-1]).ravel(), layers

    def backward(self, layers: list[np.ndarray], output_gradient: np.ndarray) -> list[np.ndarray]:
        """Gradients of ``output_gradient . outputs`` for the weights, then the biases."""
        delta = output_gradient[:, None]
        weight_gradients: list[np.ndarray] = [np.empty(0)] * len(self.weights)
        bias_gradients: list[np.ndarray] = [np.empty(0)] * len(self.biases)
        for index in range(len(self.weights) - 1, -1, -1):
            weight_gradients[index] = layers[index].T @ delta
            bias_gradients[index] = delta.sum(axis=0)
            if index:
                delta = (delta @ self.weights[index].T) * (layers[index] > 0)
        return [*weight_gradients, *bias_gradients]

    def ascend(self, gradients: list[np.ndarray], learning_rate: float, decay: float) -> None:
        """One Adam step up ``gradients`` (minus ``decay`` times each weight matrix)."""
        self._step += 1
        parameters = [*self.weights, *self.biases]
        for index, (parameter, gradient) in enumerate(zip(parameters, gradients, strict=True)):
            if index < len(self.weights):
                gradient = gradient - decay * parameter
            first, second = self._moments[index]
            first *= 0.9
            first += 0.1 * gradient
            second *= 0.999
            second += 0.001 * gradient**2
            corrected = first / (1 - 0.9**self._step)
            scale = np.sqrt(second / (1 - 0.999**self._step)) + 1e-8
            parameter += learning_rate * corrected / scale


def state_visitation(demonstrations: Demonstrations, n_states: int, gamma: float) -> np.ndarray:
    """The demonstrations' empirical discounted state visitation ``rho_E``, shape ``(S,)``.

    The mean over trajectories of ``sum_t gamma^t [s_t = s]``.
    """
    identity = sp.identity(n_states, format="csr")
    return empirical_feature_expectations(demonstrations, identity, gamma)


def deep_maxent_irl(
    mdp: TabularMDP,
    demonstrations: Demonstrations | npt.ArrayLike,
    *,
    hidden: Sequence[int] = (64, 64),
    iterations: int = 400,
    learning_rate: float = 3e-3,
    weight_decay: float = 1e-3,
    seed: SeedLike = None,
    callback: DeepMaxEntCallback | None = None,
) -> DeepMaxEntResult:
    """Learn a nonlinear state reward ``r = f(phi(s))`` by deep maximum causal entropy IRL.

    Args:
        mdp: the model; its state features are the network's inputs (rescaled so the largest
            entry is 1).
        demonstrations: the expert's trajectories, or their discounted state visitation
            ``rho_E`` (shape ``(S,)``, see :func:`state_visitation`); trajectories start from
            ``D = mdp.initial``.
        hidden: the widths of the ReLU hidden layers.
        iterations: Adam steps (each one soft policy iteration and one occupancy solve).
        learning_rate: Adam's step size.
        weight_decay: the L2 penalty on the weight matrices.
        seed: initialises the network.
        callback: called after every Adam step with its :class:`DeepMaxEntStep`; returning
            ``True`` stops the run after that step (the result is then that of a run with
            ``iterations`` equal to the steps taken).

    Example:
        >>> import numpy as np
        >>> import apprenticeship as ap
        >>> world = ap.objectworld(8, seed=0)
        >>> expert = ap.policy_iteration(world.mdp, ap.StateRewards(world.true_reward)).policy
        >>> demos = ap.rollout(world.mdp, expert, 32, 40, np.random.default_rng(0))
        >>> result = deep_maxent_irl(world.mdp, demos, iterations=30, seed=0)
        >>> result.rewards.shape, bool(result.objective[-1] > result.objective[0])
        ((64,), True)
    """
    if not isinstance(mdp, TabularMDP):
        raise TypeError(f"mdp must be an ap.TabularMDP, got {type(mdp).__name__}")
    if mdp.state_action_features:
        raise ValueError("deep MaxEnt IRL takes state features phi(s); this MDP has phi(s, a)")
    iterations = check_positive_int(iterations, "iterations")
    widths = [check_positive_int(width, "hidden layer width") for width in hidden]
    learning_rate = check_real(learning_rate, "learning_rate", minimum=0, strict=True)
    weight_decay = check_real(weight_decay, "weight_decay", minimum=0)
    if isinstance(demonstrations, Demonstrations):
        visitation = state_visitation(demonstrations, mdp.n_states, mdp.gamma)
    else:
        visitation = np.asarray(demonstrations, dtype=np.float64)
        if visitation.shape != (mdp.n_states,) or not np.isfinite(visitation).all():
            raise ValueError(
                f"rho_E must be {mdp.n_states} finite numbers (one per state), got shape "
                f"{visitation.shape}; pass Demonstrations to compute it"
            )
    start = time.perf_counter()
    features = mdp.features
    inputs = np.asarray(features.toarray() if sp.issparse(features) else features, np.float64)
    inputs = inputs / max(float(inputs.max()), 1e-12)
    network = _Network([inputs.shape[1], *widths, 1], as_generator(seed))
    values: np.ndarray | None = None
    objective: list[float] = []
    gradient_norms: list[float] = []
    for step in range(1, iterations + 1):
        rewards, layers = network.forward(inputs)
        planning = soft_policy_iteration(mdp, StateRewards(rewards), initial_values=values)
        values = np.asarray(planning.values)
        occupancy = soft_occupancy_measure(mdp, planning)
        gradient = visitation - occupancy
        objective.append(float(rewards @ visitation - mdp.initial @ values))
        gradient_norms.append(float(np.abs(gradient).sum()))
        network.ascend(network.backward(layers, gradient), learning_rate, weight_decay)
        if callback is None:
            continue
        shown = DeepMaxEntStep(step, rewards, planning, objective[-1], gradient_norms[-1])
        if callback_stops(callback(shown)):
            break
    rewards, _ = network.forward(inputs)
    planning = soft_policy_iteration(mdp, StateRewards(rewards), initial_values=values)
    return DeepMaxEntResult(
        rewards=rewards,
        planning=planning,
        objective=objective,
        gradient_norms=gradient_norms,
        iterations=len(objective),
        seconds=time.perf_counter() - start,
    )
