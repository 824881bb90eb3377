"""highway-fast-v0 driving styles.

Readable features and scripted experts on hand-built Kinematics observations (closed forms), the
lazy import of highway-env, and a short drive.
"""

from __future__ import annotations

import math
import subprocess
import sys

import numpy as np
import pytest

from apprenticeship._extras import MissingExtraError
from apprenticeship.envs.highway_fast import (
    FASTER,
    HIGHWAY_FAST_EXPERTS,
    IDLE,
    LANE_LEFT,
    LANE_RIGHT,
    SLOWER,
    STYLE_WEIGHTS,
    HighwayFastFeatures,
    batch_expert,
    make_highway_fast_env,
    read_traffic,
)

NAMES = HighwayFastFeatures().names


def observation(
    lane: int, speed: float, others: list[tuple[float, float, float]] = (), lanes: int = 3
) -> np.ndarray:
    """A normalised Kinematics observation of the ego and the other vehicles.

    The ego is in ``lane`` at ``speed`` m/s; each other vehicle at ``(dx, dy, dvx)`` (m, m, m/s)
    relative to it; absent rows are zeros.
    """
    rows = np.zeros((5, 5))
    rows[0] = [1.0, 1.0, lane * 4.0 / (4.0 * lanes), speed / 80.0, 0.0]
    for index, (dx, dy, dvx) in enumerate(others, start=1):
        rows[index] = [1.0, dx / 200.0, dy / (4.0 * lanes), dvx / 80.0, 0.0]
    return rows


def on(observation_: np.ndarray, lanes: int = 3) -> set[str]:
    """The names of the features that are on."""
    features = HighwayFastFeatures(lanes=lanes)
    values = features(observation_[None])[0]
    assert set(np.unique(values)) <= {0.0, 1.0}
    return {name for name, value in zip(features.names, values, strict=True) if value}


def test_names_and_sizes() -> None:
    assert NAMES == (
        "lane 0 (left)", "lane 1", "lane 2 (right)", "slow", "medium", "fast",
        "tailgating", "close", "free", "collision",
    )  # fmt: skip
    four = HighwayFastFeatures(lanes=4)
    assert four.n_features == len(four.names) == 11
    assert all(len(weights) == len(NAMES) for weights in STYLE_WEIGHTS.values())
    assert set(STYLE_WEIGHTS) == set(HIGHWAY_FAST_EXPERTS) == {"nice", "tailgating", "right-lane"}


@pytest.mark.parametrize(
    ("speed", "band"), [(20.0, "slow"), (22.4, "slow"), (22.5, "medium"), (25.0, "medium"),
                        (27.5, "fast"), (30.0, "fast")],
)  # fmt: skip
def test_lane_and_speed_bands(speed: float, band: str) -> None:
    for lane in range(3):
        assert on(observation(lane, speed)) == {NAMES[lane], band, "free"}


@pytest.mark.parametrize(
    ("others", "expected"),
    [
        ([], {"free"}),
        ([(10.0, 0.0, 0.0)], {"tailgating"}),
        ([(20.0, 0.0, 0.0)], {"close"}),
        ([(40.0, 0.0, 0.0)], {"free"}),
        ([(40.0, 0.0, 0.0), (12.0, 0.0, 0.0)], {"tailgating"}),  # the nearest one counts
        ([(10.0, 4.0, 0.0), (10.0, -4.0, 0.0)], {"free"}),  # ahead in the other lanes
        ([(-10.0, 0.0, 0.0)], {"free"}),  # behind
        ([(5.0, 0.0, 0.0)], {"tailgating", "collision"}),  # rear-ended: just touching
        ([(-5.0, 0.0, 0.0)], {"free", "collision"}),  # hit from behind
        ([(3.0, 2.1, 0.0)], {"free", "collision"}),  # side to side during a lane change
        ([(0.0, 4.0, 0.0)], {"free"}),  # side by side, one lane apart
    ],
)
def test_distance_ahead_and_collision(
    others: list[tuple[float, float, float]], expected: set[str]
) -> None:
    assert on(observation(1, 25.0, others)) == {"lane 1", "medium", *expected}


def test_batches_and_bad_shapes() -> None:
    features = HighwayFastFeatures()
    batch = np.stack([observation(0, 20.0), observation(2, 30.0, [(20.0, 0.0, 0.0)])])
    expected = np.zeros((2, 10))
    expected[0, [0, 3, 8]] = 1.0
    expected[1, [2, 5, 7]] = 1.0
    np.testing.assert_array_equal(features(batch), expected)
    np.testing.assert_array_equal(features(batch[1]), expected[1:])  # one observation
    with pytest.raises(ValueError, match=r"\(n, vehicles, 5\)"):
        features(np.zeros((2, 5, 4)))
    with pytest.raises(ValueError, match="speed_edges"):
        HighwayFastFeatures(speed_edges=(25.0, 20.0))
    with pytest.raises(ValueError, match="lanes"):
        HighwayFastFeatures(lanes=0)


def test_read_traffic_per_lane() -> None:
    others = [(20.0, 0.0, -5.0), (-8.0, 4.0, 0.0), (30.0, -4.0, 1.0), (50.0, -4.0, 0.0)]
    view = read_traffic(observation(1, 25.0, others))
    assert (view.lane, view.speed) == (1, 25.0)
    assert view.ahead == (30.0, 20.0, math.inf)
    assert view.ahead_speed == (1.0, -5.0, 0.0)
    assert view.behind == (math.inf, math.inf, 8.0)
    assert view.lane_is_free(0, front=25.0, back=10.0)
    assert not view.lane_is_free(2, front=25.0, back=10.0)  # someone 8 m behind
    assert not view.lane_is_free(3, front=0.0, back=0.0)  # no such lane
    with pytest.raises(ValueError, match="one observation"):
        read_traffic(np.stack([observation(0, 20.0)] * 2))


@pytest.mark.parametrize(
    ("style", "lane", "speed", "others", "action"),
    [
        # nice: fast on a free road, overtakes on the left first, brakes when boxed in
        ("nice", 1, 25.0, [], FASTER),
        ("nice", 1, 30.0, [], IDLE),
        ("nice", 1, 30.0, [(20.0, 0.0, -5.0)], LANE_LEFT),
        ("nice", 1, 30.0, [(20.0, 0.0, -5.0), (0.0, -4.0, 0.0)], LANE_RIGHT),
        ("nice", 1, 30.0, [(15.0, 0.0, -5.0), (0.0, -4.0, 0.0), (0.0, 4.0, 0.0)], SLOWER),
        ("nice", 0, 30.0, [(40.0, 0.0, 0.0), (0.0, 4.0, 0.0)], IDLE),  # boxed in, gap kept
        # tailgating: closes in, holds 12-16 m a second ahead, looks for someone to follow
        ("tailgating", 1, 25.0, [(40.0, 0.0, 0.0)], FASTER),
        ("tailgating", 1, 25.0, [(14.0, 0.0, 0.0)], IDLE),
        ("tailgating", 1, 30.0, [(11.0, 0.0, -5.0)], SLOWER),
        ("tailgating", 1, 25.0, [(30.0, 4.0, 0.0)], LANE_RIGHT),
        ("tailgating", 1, 25.0, [(30.0, -4.0, 0.0), (60.0, 4.0, 0.0)], LANE_LEFT),
        ("tailgating", 1, 25.0, [], FASTER),
        # right-lane: moves right through a safe gap, keeps 30 m and medium speed there
        ("right-lane", 0, 25.0, [], LANE_RIGHT),
        ("right-lane", 1, 25.0, [(0.0, 4.0, 0.0)], IDLE),  # blocked: stays, gap is free
        ("right-lane", 1, 25.0, [(0.0, 4.0, 0.0), (20.0, 0.0, 0.0)], SLOWER),
        ("right-lane", 2, 25.0, [(20.0, 0.0, 0.0)], SLOWER),
        ("right-lane", 2, 30.0, [], SLOWER),
        ("right-lane", 2, 20.0, [], FASTER),
        ("right-lane", 2, 25.0, [], IDLE),
    ],
)
def test_expert_decisions(
    style: str, lane: int, speed: float, others: list[tuple[float, float, float]], action: int
) -> None:
    expert = HIGHWAY_FAST_EXPERTS[style]
    assert expert(observation(lane, speed, others)) == action
    batch = np.stack([observation(lane, speed, others)] * 2)
    np.testing.assert_array_equal(batch_expert(expert)(batch), [action, action])


def test_each_style_prefers_its_own_driving() -> None:
    """Under each style's weights, its own textbook state scores highest of the three."""
    textbook = {
        "nice": observation(0, 30.0, [(60.0, 0.0, 0.0)]),
        "tailgating": observation(1, 30.0, [(10.0, 0.0, 0.0)]),
        "right-lane": observation(2, 25.0, [(40.0, 0.0, 0.0)]),
    }
    phi = {style: HighwayFastFeatures()(state[None])[0] for style, state in textbook.items()}
    for style, weights in STYLE_WEIGHTS.items():
        scores = {other: float(np.dot(weights, phi[other])) for other in phi}
        assert max(scores, key=scores.__getitem__) == style, scores


def test_missing_highway_env_names_the_extra(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(sys.modules, "highway_env", None)
    with pytest.raises(MissingExtraError, match=r"pip install 'apprenticeship\[highway\]'"):
        make_highway_fast_env()


def test_module_does_not_import_highway_env() -> None:
    code = (
        "import sys, apprenticeship.envs.highway_fast, "
        "apprenticeship.experiments.reproductions.driving_styles; "
        "print([m for m in ('highway_env', 'pygame', 'torch') if m in sys.modules])"
    )
    result = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True, timeout=60
    )
    assert result.stdout.strip() == "[]"


def test_collision_feature_fires_exactly_when_highway_env_reports_a_crash() -> None:
    """Driving IDLE into traffic ends in a crash.

    The collision feature is on at that last observation and nowhere before (and the features
    match the environment's own lane).
    """
    pytest.importorskip("highway_env")
    env = make_highway_fast_env()
    features = HighwayFastFeatures()
    observation_, _ = env.reset(seed=0)
    crashed = False
    for _ in range(30):
        phi = features(observation_[None])[0]
        assert phi[-1] == float(crashed)
        assert phi[env.unwrapped.vehicle.lane_index[2]] == 1.0
        if crashed:
            break
        observation_, _, terminated, _, info = env.step(IDLE)
        crashed = bool(info["crashed"])
        assert terminated == crashed
    env.close()
    assert crashed, "IDLE from seed 0 is expected to run into the car ahead"


def test_numpy_observation_equals_highway_envs_own() -> None:
    """The numpy Kinematics observation is highway-env's pandas one, bit for bit.

    Along episodes of random and expert actions, through resets, also with fewer vehicles than
    rows.
    """
    pytest.importorskip("highway_env")
    rng = np.random.default_rng(0)
    for config in (None, {"vehicles_count": 2}):
        theirs = make_highway_fast_env(config, numpy_observation=False)
        ours = make_highway_fast_env(config)
        for episode in range(2):
            expected, _ = theirs.reset(seed=episode)
            got, _ = ours.reset(seed=episode)
            done = False
            for _ in range(5):
                assert got.dtype == expected.dtype and np.array_equal(got, expected)
                if done:
                    break
                action = int(rng.integers(5)) if episode else HIGHWAY_FAST_EXPERTS["nice"](got)
                expected, _, terminated, truncated, _ = theirs.step(action)
                got, *_ = ours.step(action)
                done = terminated or truncated
        assert config is None or not got[-1].any()  # the unseen rows are zeros
