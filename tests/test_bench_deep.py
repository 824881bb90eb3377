"""The deep benchmark's task construction, normalisation and summaries (tiny budgets, seconds)."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from conftest import load_benchmark_script

pytest.importorskip("stable_baselines3")


bench = load_benchmark_script("bench_deep")
TASKS = bench.make_tasks()


def test_normalised_return_is_one_for_the_expert_and_zero_for_random() -> None:
    assert bench.normalised_return(-100.0, -100.0, -500.0) == 1.0
    assert bench.normalised_return(-500.0, -100.0, -500.0) == 0.0
    assert bench.normalised_return(-300.0, -100.0, -500.0) == 0.5
    assert bench.normalised_return(600.0, 500.0, 0.0) == pytest.approx(1.2)
    with pytest.raises(ValueError, match="must exceed"):
        bench.normalised_return(1.0, 0.0, 0.0)


def test_every_task_of_the_table_is_built_with_its_budget() -> None:
    assert set(TASKS) == set(bench.TASK_NAMES)
    for name, task in TASKS.items():
        assert task.budget == bench.BUDGETS[name.removesuffix("-noisy")]
        # the whole benchmark fits a 2-core machine: at most 100,000 steps per run
        assert task.budget.total <= 100_000
        assert task.budget.quick().total < task.budget.total
    assert TASKS["pendulum"].learner == "sac"
    # projection also learns from 20 highway episodes, where 5 cap even exact responses
    assert TASKS["highway"].warm_budgets == {20: bench.Budget(6_000, 10)}
    ten = bench.Budget(6_000, 10)
    assert TASKS["highway-long"].warm_budgets == {5: ten, 20: ten}
    assert TASKS["cartpole"].warm_budgets == {}
    for task in TASKS.values():
        assert all(budget.total <= 100_000 for budget in task.warm_budgets.values())


@pytest.mark.parametrize("name", [n for n in bench.TASK_NAMES if n != "highway-long"])
def test_features_lie_in_range_on_expert_data_and_the_expert_beats_random(name: str) -> None:
    task = TASKS[name]
    demos = bench.demonstrations(task, 2, seed=0)
    features = task.features(np.asarray(demos.acting_observations))
    assert features.shape == (len(demos.actions), task.features.n_features)
    assert np.isfinite(features).all()
    assert features.min() >= 0.0 and features.max() <= 1.0
    assert features.std(axis=0).max() > 0.01  # the expert's data moves some feature
    settings = bench.Settings(bench.Budget(256, 1), 2, 3, 1)
    reference = bench.reference_returns(task, settings, seed=0)
    expert, random = reference["expert_return"], reference["random_return"]
    assert expert - random > 0.2 * max(abs(expert), abs(random))
    assert bench.normalised_return(expert, expert, random) == 1.0


def test_readable_features_by_hand() -> None:
    # acrobot hanging down at rest: tip height -2 -> 0; upright: +2 -> 1
    down = bench.acrobot_features(np.array([[1.0, 0.0, 1.0, 0.0, 0.0, 0.0]]))
    up = bench.acrobot_features(np.array([[-1.0, 0.0, 1.0, 0.0, 4 * math.pi, -9 * math.pi]]))
    np.testing.assert_allclose(down, [[1.0, 0.0, 0.0, 0.0]])
    np.testing.assert_allclose(up, [[1.0, 1.0, 1.0, 1.0]])
    # mountaincar at the flag (x = 0.5) at full speed; pendulum hanging (theta = pi) at speed 8
    np.testing.assert_allclose(
        bench.mountaincar_features(np.array([[0.5, -0.07]])), [[1.0, (np.sin(1.5) + 1) / 2, 1.0]]
    )
    np.testing.assert_allclose(bench.pendulum_features(np.array([[-1.0, 0.0, 8.0]])), [[1, 1]])


@pytest.mark.slow  # four SB3 models: ~5 s alone, 30 s on a loaded machine
def test_learner_settings_build_sb3_models() -> None:
    from apprenticeship.inner_loops.sb3 import StableBaselinesInnerLoop

    for name in ("cartpole", "acrobot", "mountaincar", "pendulum", "highway"):
        task = TASKS[name]
        settings = bench.inner_settings(task, task.budget.timesteps, evaluation_episodes=3)
        assert (settings.learner, settings.n_envs, settings.normalize, settings.horizon) == (
            task.learner, task.n_envs, task.normalize, task.horizon
        )  # fmt: skip
        assert (settings.timesteps, settings.evaluation_episodes) == (task.budget.timesteps, 3)
        inner = StableBaselinesInnerLoop(task.make, task.features, settings, gamma=task.gamma)
        for option, value in task.inner_options.items():
            assert getattr(inner, option) == value
        model = inner.new_model(0)
        assert model.gamma == task.gamma
        for option, value in task.learner_kwargs.items():
            actual = getattr(model, option)  # PPO turns clip_range into a schedule
            if option == "train_freq":  # DQN keeps a TrainFreq(frequency, unit)
                actual = actual.frequency
            assert (actual(1.0) if callable(actual) else actual) == value


def test_replayed_demonstrations_are_skipped_where_the_learner_has_no_replay_buffer() -> None:
    highway, cartpole = TASKS["highway"], TASKS["cartpole"]
    assert highway.learner == "dqn" and highway.inner_options["relabel_replay_buffer"]
    assert cartpole.learner == "ppo"
    assert bench.applies("projection warm + replayed demonstrations", highway)
    assert not bench.applies("projection warm + replayed demonstrations", cartpole)
    for method in ("projection warm + BC pretraining", "projection warm, all levers", "BC"):
        assert bench.applies(method, highway) and bench.applies(method, cartpole)


def run(margins: list[float], steps: list[float], returns: list[float]) -> dict[str, Any]:
    return {
        "margins": margins,
        "environment_steps": steps,
        "wall_seconds": [s / 100 for s in steps],
        "returns": returns,
        "mixture_returns": returns,
        "seconds": steps[-1] / 100,
        "budget": [100, 3],
    }


def test_summaries_steps_to_expert_level_and_warm_vs_cold() -> None:
    steps = [0.0, 100.0, 200.0, 300.0]
    store = {
        "reference": {
            "0": {"expert_return": 10.0, "random_return": 0.0},
            "1": {"expert_return": 20.0, "random_return": 10.0},
        },
        "runs": {
            bench.run_key("projection warm", 5, 0): run([5, 2, 1, 0.5], steps, [0, 9.6, 9.0, 9.9]),
            bench.run_key("projection cold", 5, 0): run([5, 4, 3, 2], steps, [0, 5, 6, 7]),
            bench.run_key("projection warm", 5, 1): run([5, 4, 4, 4], steps, [10, 11, 19, 20]),
            bench.run_key("projection cold", 5, 1): run([5, 3, 3, 3], steps, [10, 12, 12, 12]),
            bench.run_key("BC", 1, 0): {"final_return": 5.0, "seconds": 1.0},
            bench.run_key("BC", 1, 1): {"final_return": 16.0, "seconds": 1.0},
        },
    }
    rows = {(r["method"], r["demonstrations"]): r for r in bench.summarise(store)}
    warm = rows[("projection warm", 5)]
    assert warm["final"][0] == pytest.approx((0.99 + 1.0) / 2)
    assert warm["reached"] == 2  # seed 0 at 100 steps (0.96), seed 1 at 300 steps (1.0)
    assert warm["initial"][0] == pytest.approx((0.0 + 0.0) / 2)  # pi_0: 0 and 10 (random)
    assert warm["gain"][0] == pytest.approx((0.99 + 1.0) / 2)
    assert warm["steps_to_level"][0] == pytest.approx(200.0)
    assert warm["seconds_to_level"][0] == pytest.approx(2.0)
    assert rows[("projection cold", 5)]["reached"] == 0
    assert rows[("BC", 1)]["final"][0] == pytest.approx((0.5 + 0.6) / 2)
    assert rows[("BC", 1)]["initial"] is None

    # warm reaches cold's final margin 2 after 100 of cold's 300 steps (seed 0), never (seed 1)
    fractions = bench.warm_vs_cold(store)
    assert fractions[0] == (0, 5, pytest.approx(1 / 3))
    assert fractions[1] == (1, 5, None)
    # the shared random start (iteration 0) never counts as reaching cold's margin, but a
    # pretrained pi_0 (the cloned policy) does, at no environment steps
    assert (
        bench.warm_fraction_of_cold(run([5, 6], [0, 10], [0, 0]), run([5, 5], [0, 10], [0, 0]))
        is None
    )
    cloned, cold = run([2, 6], [0, 10], [0, 0]), run([5, 3], [0, 10], [0, 0])
    assert bench.warm_fraction_of_cold(cloned, cold, pretrained=True) == 0.0
    assert bench.warm_fraction_of_cold(cloned, cold) is None
    store["runs"][bench.run_key("projection warm + BC pretraining", 5, 0)] = cloned
    assert bench.warm_vs_cold(store, "projection warm + BC pretraining") == [(0, 5, 0.0)]
    assert "pretraining: reached cold's final margin after 0.00 of cold's steps" in bench.table(
        {"cartpole": store}, TASKS, quick=False
    )
    del store["runs"][bench.run_key("projection warm + BC pretraining", 5, 0)]
    text = bench.table({"cartpole": store}, TASKS, quick=False)
    assert "<= 1/2 in 1/2 seeds" in text
    assert "| acrobot (PPO) | not run | 16,384 x 3 |" in text
    assert "| cartpole (PPO) | projection warm | 100 x 3 | 5 | 2 |" in text


def test_the_noise_stop_is_replayed_at_the_first_margin_within_its_interval() -> None:
    steps = [0.0, 100.0, 200.0, 300.0]
    # t - 1.96 se: 5 - 1.96 = 3.04, 2 - 1.176 > 0, 1 - 1.176 <= 0 (stop at 2), 0.5 - 1.96 < 0
    noisy = {
        **run([5, 2, 1, 0.5], steps, [0, 6, 9, 9.9]),
        "margin_standard_errors": [1, 0.6, 0.6, 1],
    }
    assert bench.noise_stop(noisy) == 2
    assert bench.noise_stop(noisy, z=0.0) is None  # no margin is 0
    assert bench.noise_stop(run([5, 2, 1, 0.5], steps, [0, 6, 9, 9.9])) is None  # exact mu
    exact_start = {**noisy, "margin_standard_errors": [None, 0.6, 0.6, 1]}
    assert bench.noise_stop(exact_start) == 2
    store = {
        "reference": {"0": {"expert_return": 10.0, "random_return": 0.0}},
        "runs": {bench.run_key("projection warm", 5, 0): noisy},
    }
    lines = bench.noise_stop_lines({"cartpole": store})
    stopped = "| cartpole | projection warm | 100 x 3 | 5 | 1/1 | 2 | 200 / 300 | 0.90 | 0.99 |"
    assert stopped in lines
    # a store that mixes budgets under one method and count keeps them apart, as summarise does
    store["runs"][bench.run_key("projection warm", 5, 1)] = {
        **run([5, 4, 3, 2], steps, [0, 1, 2, 3]),
        "margin_standard_errors": [0.1, 0.1, 0.1, 0.1],
        "budget": [100, 4],
    }
    store["reference"]["1"] = {"expert_return": 10.0, "random_return": 0.0}
    lines = bench.noise_stop_lines({"cartpole": store})
    assert stopped in lines
    assert "| cartpole | projection warm | 100 x 4 | 5 | 0/1 | - | - | - | - |" in lines


def test_store_resumes_by_key(tmp_path: Path) -> None:
    bench.save_entry(tmp_path, "cartpole", "runs", "a", {"x": 1})
    bench.save_entry(tmp_path, "cartpole", "runs", "b", {"x": 2})
    assert bench.load_store(tmp_path, "cartpole")["runs"] == {"a": {"x": 1}, "b": {"x": 2}}
    assert bench.parse_key(bench.run_key("projection warm", 5, 2)) == ("projection warm", 5, 2)


def test_a_cloned_pi_0_at_the_expert_level_does_not_count_as_reaching_it() -> None:
    store = {
        "reference": {"0": {"expert_return": 10.0, "random_return": 0.0}},
        "runs": {
            # pi_0 (the clone) at 1.0, the mixture falls to 0.9 and recovers to 0.96 at 200 steps
            bench.run_key("projection warm + BC pretraining", 5, 0): run(
                [1, 2, 1, 0.5], [0.0, 100.0, 200.0, 300.0], [10, 9.0, 9.6, 9.7]
            ),
        },
    }
    (row,) = bench.summarise(store)
    assert row["initial"][0] == pytest.approx(1.0)
    assert row["gain"][0] == pytest.approx(-0.03)
    assert row["reached"] == 1
    assert row["steps_to_level"][0] == pytest.approx(200.0)


def test_noisy_tasks_demonstrate_nominally_and_perturb_everything_else() -> None:
    from apprenticeship.envs.perturbations import ExecutionNoise, StartBounds

    task = TASKS["mountaincar-noisy"]
    nominal, perturbed = task.make(nominal=True), task.make()
    assert not isinstance(nominal, ExecutionNoise)
    assert isinstance(perturbed, ExecutionNoise) and perturbed.probability == 0.25
    assert isinstance(perturbed.env, StartBounds) and (perturbed.env.low, perturbed.env.high) == (
        -1.0,
        0.0,
    )
    demos = bench.demonstrations(task, 3, seed=0)
    plain = bench.demonstrations(TASKS["mountaincar"], 3, seed=0)  # the same nominal episodes
    np.testing.assert_array_equal(demos.actions, plain.actions)
    starts = [perturbed.reset(seed=s)[0][0] for s in range(30)]
    assert min(starts) < -0.6 or max(starts) > -0.4  # outside the nominal start range
    assert TASKS["highway-noisy"].start_bounds is None  # the highway has no start options


def test_the_mixture_that_keeps_pi_0_is_replayed_from_the_stored_mus() -> None:
    # mu_E midway between two responses; pi_0 far off: t_0 = 1, the hull reaches mu_E
    base = {
        "margins": [1.0, 0.5],
        "returns": [9.0, 1.0],
        "mixture_returns": [9.0, 5.0],
        "environment_steps": [0.0, 100.0],
        "feature_expectations": [[0.0, 0.0], [2.0, 0.0]],
        "feature_expectation_standard_errors": [[0.1, 0.1], [0.1, 0.1]],
        "expert_feature_expectations": [1.0, 0.0],
        "margin_standard_errors": [0.1, 0.1],
        "budget": [100, 1],
    }
    assert bench.replayed_mixture(base) == (1, pytest.approx(5.0))  # hull weights 1/2, 1/2
    # 1 - 0 > 1.96 * 0.1: the mixture beats pi_0 beyond the noise and is kept
    assert bench.replayed_mixture(base, keep_z=1.96) == (1, pytest.approx(5.0))
    noisy = {**base, "margin_standard_errors": [0.6, 0.6]}
    assert bench.replayed_mixture(noisy, keep_z=1.96) == (1, 9.0)  # 1 < 1.96 * 0.6
    # mu_E's own error (0.6 on the first feature, which u = (1, 0) reads) widens se(t_0) to
    # sqrt(0.1^2 + 0.6^2) = 0.608 (independent estimates): 1 < 1.96 * 0.608
    assert bench.replayed_mixture(base, keep_z=1.96, expert_error=np.array([0.6, 0.0]))[1] == 9.0
    assert bench.replayed_mixture(base, keep_z=1.96, expert_error=np.array([0.0, 5.0]))[1] == (
        pytest.approx(5.0)
    )
    # a run stored without mu's compares projection's own t_0 - t_last instead
    old = {k: v for k, v in noisy.items() if "feature" not in k}
    assert bench.replayed_mixture(old, keep_z=1.96) == (1, 9.0)
    assert bench.replayed_mixture(old) == (1, 5.0)
    store = {
        "reference": {"0": {"expert_return": 10.0, "random_return": 0.0}},
        "runs": {bench.run_key("projection warm", 5, 0): noisy},
    }
    lines = bench.guard_lines({"cartpole": store})
    assert lines[2].startswith(
        "| cartpole | projection warm | 100 x 1 | 5 | 1 | 0.90 | -0.40 (1) |"
    )
    assert "| 0.00 (0) |" in lines[2]
