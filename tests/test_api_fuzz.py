"""The public API under hostile arguments.

Each example takes one entry point's valid call and replaces one argument by a hostile value (NaN,
infinities, huge and tiny scales, wrong shapes, wrong types, huge counts). The call may succeed; if
it raises, the exception is a ValueError (the library's messages) or a TypeError (a wrong Python
type), never anything else, and it comes quickly (budgets are checked before work).
"""

from __future__ import annotations

import time
import warnings
from collections.abc import Callable
from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import apprenticeship as ap

MDP = ap.random_mdp(5, 2, 3, seed=0)
POLICY = ap.TabularPolicy.uniform(5, 2)
MU = np.asarray(ap.feature_expectations(MDP, POLICY))
DEMOS = ap.rollout(MDP, POLICY, 3, 6, np.random.default_rng(0))
WORKED = ([0.8, 0.6], [0.2, 0.2], [[0.55, 0.35], [0.75, 0.52], [0.79, 0.58]])


def rng() -> np.random.Generator:
    return np.random.default_rng(0)


def replay(initial: Any = WORKED[1], responses: Any = WORKED[2]) -> ap.ReplayInnerLoop:
    return ap.ReplayInnerLoop(initial, responses)


#: Each entry point: a function of keyword arguments and the valid value of each.
ENTRY_POINTS: dict[str, tuple[Callable[..., Any], dict[str, Any]]] = {
    "TabularMDP": (
        lambda P, features, initial, gamma: ap.TabularMDP(P, features, initial, gamma),
        {
            "P": np.full((2, 3, 3), 1 / 3),
            "features": np.eye(3),
            "initial": [1.0, 0, 0],
            "gamma": 0.9,
        },
    ),
    "TabularPolicy": (lambda table: ap.TabularPolicy(table), {"table": np.full((5, 2), 0.5)}),
    "MixturePolicy": (
        lambda weights: ap.MixturePolicy([POLICY, POLICY], weights),
        {"weights": [0.5, 0.5]},
    ),
    "feature_expectations": (
        lambda policy, tol: ap.feature_expectations(MDP, policy, tol=tol),
        {"policy": POLICY, "tol": 1e-10},
    ),
    "policy_values": (lambda reward: ap.policy_values(MDP, POLICY, reward), {"reward": np.ones(3)}),
    "value_iteration": (
        lambda reward, tol, max_iterations: ap.value_iteration(
            MDP, reward, tol=tol, max_iterations=max_iterations
        ),
        {"reward": np.ones(5), "tol": None, "max_iterations": 1000},
    ),
    "policy_iteration": (
        lambda reward, initial_values: ap.policy_iteration(
            MDP, reward, initial_values=initial_values
        ),
        {"reward": ap.FeatureWeights([1.0, 0.0, -1.0]), "initial_values": None},
    ),
    "soft_value_iteration": (
        lambda reward, horizon, causal: ap.soft_value_iteration(
            MDP, reward, horizon=horizon, causal=causal
        ),
        {"reward": np.ones(5), "horizon": 4, "causal": True},
    ),
    "soft_policy_iteration": (
        lambda reward, tol: ap.soft_policy_iteration(MDP, reward, tol=tol),
        {"reward": ap.StateActionRewards(np.ones((5, 2))), "tol": None},
    ),
    "projection": (
        lambda mu_expert, initial, responses, eps, max_iterations: ap.projection(
            mu_expert, replay(initial, responses), eps=eps, max_iterations=max_iterations
        ),
        {
            "mu_expert": WORKED[0],
            "initial": WORKED[1],
            "responses": WORKED[2],
            "eps": 0.1,
            "max_iterations": 3,
        },
    ),
    "max_margin": (
        lambda mu_expert, eps, seed: ap.max_margin(
            mu_expert, replay(), eps=eps, max_iterations=3, seed=seed
        ),
        {"mu_expert": WORKED[0], "eps": 0.1, "seed": 0},
    ),
    "projection_step": (
        lambda mu_expert, mu_bar, mu_new: ap.projection_step(mu_expert, mu_bar, mu_new),
        {"mu_expert": WORKED[0], "mu_bar": WORKED[1], "mu_new": WORKED[2][0]},
    ),
    "max_margin_step": (
        lambda mu_expert, points: ap.max_margin_step(mu_expert, points),
        {"mu_expert": WORKED[0], "points": WORKED[2]},
    ),
    "nearest_point_in_hull": (
        lambda target, points, tol: ap.nearest_point_in_hull(target, points, tol=tol),
        {"target": WORKED[0], "points": WORKED[2], "tol": 1e-12},
    ),
    "mwal": (
        lambda mu_expert, n_iterations: ap.mwal(
            mu_expert, ap.TabularInnerLoop(MDP), n_iterations=n_iterations, seed=0
        ),
        {"mu_expert": MU, "n_iterations": 3},
    ),
    "lpal": (
        lambda mu_expert, tol: ap.lpal(MDP, mu_expert, tol=tol),
        {"mu_expert": MU, "tol": 1e-9},
    ),
    "maxent_irl": (
        lambda expert, l2, horizon, max_iterations: ap.maxent_irl(
            MDP, expert, l2=l2, horizon=horizon, max_iterations=max_iterations
        ),
        {"expert": MU, "l2": 0.1, "horizon": None, "max_iterations": 5},
    ),
    "rollout": (
        lambda n_episodes, horizon: ap.rollout(MDP, POLICY, n_episodes, horizon, rng()),
        {"n_episodes": 2, "horizon": 3},
    ),
    "monte_carlo_feature_expectations": (
        lambda n_episodes, horizon: ap.monte_carlo_feature_expectations(
            MDP, POLICY, n_episodes, horizon, rng()
        ),
        {"n_episodes": 2, "horizon": 3},
    ),
    "empirical_feature_expectations": (
        lambda features, gamma: ap.empirical_feature_expectations(DEMOS, features, gamma),
        {"features": np.eye(5, 3), "gamma": 0.9},
    ),
    "Trajectory": (
        lambda observations, actions, rewards: ap.Trajectory(
            observations, actions, rewards=rewards
        ),
        {"observations": [0, 1, 2], "actions": [1, 0], "rewards": None},
    ),
    "bounds": (
        lambda n_features, gamma, eps, delta: ap.bounds(n_features, gamma, eps, delta),
        {"n_features": 4, "gamma": 0.9, "eps": 0.1, "delta": 0.05},
    ),
    "truncation_horizon": (
        lambda gamma, eps: ap.truncation_horizon(gamma, eps),
        {"gamma": 0.9, "eps": 0.1},
    ),
    "truncation_error_bound": (
        lambda gamma, horizon: ap.truncation_error_bound(gamma, horizon),
        {"gamma": 0.9, "horizon": 10},
    ),
    "gridworld": (
        lambda size, macrocell_size, slip, gamma: ap.gridworld(
            size, macrocell_size, slip=slip, gamma=gamma
        ),
        {"size": 4, "macrocell_size": 2, "slip": 0.3, "gamma": 0.9},
    ),
    "random_mdp": (
        lambda n_states, n_actions, n_features, branching: ap.random_mdp(
            n_states, n_actions, n_features, branching=branching, seed=0
        ),
        {"n_states": 4, "n_actions": 2, "n_features": 2, "branching": 2},
    ),
    "normalize_features": (
        lambda features: ap.normalize_features(features),
        {"features": np.arange(6.0).reshape(3, 2)},
    ),
    "expected_value_difference": (
        lambda true_reward, policy: ap.expected_value_difference(MDP, true_reward, policy),
        {"true_reward": np.ones(5), "policy": POLICY},
    ),
    "behavioral_cloning": (
        lambda n_states, n_actions: ap.behavioral_cloning(DEMOS, n_states, n_actions),
        {"n_states": 5, "n_actions": 2},
    ),
    "sample_sparse_weights": (
        lambda n_features, zero_probability: ap.sample_sparse_weights(
            n_features, rng(), zero_probability=zero_probability
        ),
        {"n_features": 4, "zero_probability": 0.5},
    ),
}

HOSTILE_SCALARS = st.sampled_from(
    [
        float("nan"),
        float("inf"),
        -float("inf"),
        -1,
        0,
        -1e-300,
        1e-320,
        1e308,
        10**400,
        2**63,
        -(2**63),
        10**12,
        True,
        None,
        "x",
        "1",
        b"1",
        1j,
        [],
        {},
        object(),
        0.5,
        3,
    ]
)


@st.composite
def hostile_arrays(draw: st.DrawFn) -> Any:
    kind = draw(st.sampled_from(["scaled", "shape", "special", "type"]))
    base = np.array(draw(st.lists(st.floats(0, 1), min_size=1, max_size=6)))
    if kind == "scaled":
        return base * 10.0 ** draw(st.integers(-320, 308)) * draw(st.sampled_from([1, -1]))
    if kind == "shape":
        shape = draw(st.sampled_from([(0,), (0, 3), (2, 0), (1, 1, 1), (7,), (3, 7), (2, 2, 2, 2)]))
        return np.full(shape, draw(st.sampled_from([0.0, 0.5, 1.0])))
    if kind == "special":
        special = base.copy()
        special[draw(st.integers(0, special.size - 1))] = draw(
            st.sampled_from([np.nan, np.inf, -np.inf])
        )
        return special
    return draw(
        st.sampled_from(
            [
                ["a", "b"],
                [1, [2, 3]],
                [[1, 2], [3]],
                np.array([1 + 1j, 2]),
                [None, 1.0],
                np.array(["0.5", "0.5"]),
                np.zeros(3, dtype="datetime64[s]"),
                [True, False],
                (),
            ]
        )
    )


HOSTILE = st.one_of(HOSTILE_SCALARS, hostile_arrays())
#: The call must answer (succeed or refuse) within this many seconds.
SECONDS_PER_CALL = 30.0


@st.composite
def hostile_calls(draw: st.DrawFn) -> tuple[str, dict[str, Any]]:
    name = draw(st.sampled_from(sorted(ENTRY_POINTS)))
    _, valid = ENTRY_POINTS[name]
    arguments = dict(valid)
    for key in draw(st.lists(st.sampled_from(sorted(valid)), min_size=1, max_size=2, unique=True)):
        arguments[key] = draw(HOSTILE)
    return name, arguments


def check_call(name: str, arguments: dict[str, Any]) -> None:
    function, _ = ENTRY_POINTS[name]
    start = time.perf_counter()
    with warnings.catch_warnings(), np.errstate(all="ignore"):
        warnings.simplefilter("ignore")
        try:
            function(**arguments)
        except (ValueError, TypeError):
            pass
        except Exception as error:  # pragma: no cover - the failure this test looks for
            raise AssertionError(
                f"{name}({arguments!r}) raised {type(error).__name__}: {error}"
            ) from error
    assert time.perf_counter() - start < SECONDS_PER_CALL, (name, arguments)


@pytest.mark.parametrize("name", sorted(ENTRY_POINTS))
def test_every_entry_point_s_valid_call_succeeds(name: str) -> None:
    function, valid = ENTRY_POINTS[name]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        function(**valid)


@settings(
    max_examples=400,
    deadline=None,
    derandomize=True,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much],
)
@given(call=hostile_calls())
def test_hostile_arguments_raise_only_value_or_type_errors(
    call: tuple[str, dict[str, Any]],
) -> None:
    check_call(*call)


@pytest.mark.slow
@settings(
    max_examples=5000,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much],
)
@given(call=hostile_calls())
def test_thousands_of_hostile_arguments_raise_only_value_or_type_errors(
    call: tuple[str, dict[str, Any]],
) -> None:
    check_call(*call)
