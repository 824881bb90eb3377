"""Driving styles on highway-env's ``highway-fast-v0``: readable features and scripted experts.

`highway-env <https://github.com/Farama-Foundation/HighwayEnv>`_ (the ``highway`` extra) is the
driving simulator much of the RL literature uses. Its ``highway-fast-v0`` observes the
``Kinematics`` of the ego vehicle and its 4 nearest neighbours (a ``(5, 5)`` array of
``presence, x, y, vx, vy`` per vehicle; the ego row in road coordinates, the others relative to
the ego; ``x`` scaled by 200 m, ``y`` by the road's width, speeds by 80 m/s, clipped to
``[-1, 1]``) and acts through ``DiscreteMetaAction`` (:data:`LANE_LEFT`, :data:`IDLE`,
:data:`LANE_RIGHT`, :data:`FASTER`, :data:`SLOWER`; target speeds 20, 25 and 30 m/s).

**Features** (:class:`HighwayFastFeatures`, all indicators, so ``(1 - gamma) mu`` reads as the
discounted fraction of time), in this order (:attr:`HighwayFastFeatures.names`):

* ``lane 0 (left)`` ... ``lane L-1 (right)``: the ego's lane (its centre is nearest);
* ``slow`` (< 22.5 m/s), ``medium`` (22.5 to 27.5), ``fast`` (>= 27.5): the ego's speed;
* ``tailgating`` (< 15 m), ``close`` (15 to 30 m), ``free`` (>= 30 m or nobody seen): the
  centre-to-centre distance to the nearest vehicle ahead in the ego's lane (vehicles are 5 m
  long, so 15 m is a 10 m gap, 0.4 s at 25 m/s);
* ``collision``: a vehicle touches the ego (``|dx| <= 5.5 m`` and ``|dy| <= 2.2 m``). The
  observation has no crash flag; highway-env separates crashed vehicles until they just touch
  (``dx`` = 5 m behind one another), which this detects; the episode ends there.

**Experts** (:data:`HIGHWAY_FAST_EXPERTS`, each ``policy(observation) -> action`` of one
observation, and :data:`STYLE_WEIGHTS`, the reward each style means, for reporting returns):

* ``nice``: keeps a free road ahead, overtakes slower traffic through a safe gap, drives fast;
* ``tailgating``: the nasty style: closes in on the vehicle ahead and stays within 15 m of it
  (changing to a lane with someone to follow), accepting the collisions that follow;
* ``right-lane``: moves to the rightmost lane and stays there at medium speed, a safe distance
  behind the vehicle ahead, never overtaking.

Everything here but :func:`make_highway_fast_env` is numpy only; that function imports
highway-env (which registers ``highway-fast-v0`` with Gymnasium) or raises
:class:`~apprenticeship._extras.MissingExtraError` naming the extra.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from apprenticeship._validation import check_positive_int

__all__ = [
    "FASTER",
    "HIGHWAY_FAST_EXPERTS",
    "IDLE",
    "LANE_LEFT",
    "LANE_RIGHT",
    "SLOWER",
    "STYLE_WEIGHTS",
    "HighwayFastFeatures",
    "TrafficView",
    "batch_expert",
    "make_highway_fast_env",
    "read_traffic",
]

#: ``DiscreteMetaAction``'s actions (highway-env's numbering).
LANE_LEFT, IDLE, LANE_RIGHT, FASTER, SLOWER = 0, 1, 2, 3, 4

#: The Kinematics observation's scales (highway-env's defaults): ``x`` over +-5 * 40 m/s,
#: speeds over +-2 * 40 m/s; ``y`` over +-(lane width * lanes).
X_SCALE = 200.0
SPEED_SCALE = 80.0
LANE_WIDTH = 4.0
VEHICLE_LENGTH = 5.0
VEHICLE_WIDTH = 2.0
#: The vehicles' row layout in the default Kinematics observation.
PRESENCE, X, Y, VX, VY = range(5)


@dataclass(frozen=True)
class HighwayFastFeatures:
    """Readable indicator features of highway-env's default Kinematics observation.

    Maps ``(n, vehicles, 5)`` observations to ``(n, lanes + 7)`` indicators (see the module
    docstring for each one).

    Attributes:
        lanes: the road's lanes (highway-fast-v0: 3); also fixes the ``y`` scale.
        speed_edges: m/s between ``slow`` / ``medium`` and ``medium`` / ``fast``.
        distance_edges: m between ``tailgating`` / ``close`` and ``close`` / ``free``.

    Example:
        >>> import numpy as np
        >>> ego = [1.0, 1.0, 8.0 / 12.0, 25.0 / 80.0, 0.0]  # right lane (y = 8 m), 25 m/s
        >>> ahead = [1.0, 12.0 / 200.0, 0.0, 0.0, 0.0]  # 12 m ahead in the same lane
        >>> observation = np.array([ego, ahead, [0.0] * 5, [0.0] * 5, [0.0] * 5])
        >>> features = HighwayFastFeatures()
        >>> dict(zip(features.names, features(observation[None])[0].tolist()))  # doctest: +NORMALIZE_WHITESPACE
        {'lane 0 (left)': 0.0, 'lane 1': 0.0, 'lane 2 (right)': 1.0, 'slow': 0.0, 'medium': 1.0,
         'fast': 0.0, 'tailgating': 1.0, 'close': 0.0, 'free': 0.0, 'collision': 0.0}
    """  # noqa: E501

    lanes: int = 3
    speed_edges: tuple[float, float] = (22.5, 27.5)
    distance_edges: tuple[float, float] = (15.0, 30.0)

    def __post_init__(self) -> None:
        check_positive_int(self.lanes, "lanes")
        for name in ("speed_edges", "distance_edges"):
            low, high = getattr(self, name)
            if not (math.isfinite(low) and math.isfinite(high) and 0 <= low < high):
                raise ValueError(
                    f"{name} must be two increasing finite numbers >= 0, got {getattr(self, name)}"
                )

    @property
    def n_features(self) -> int:
        """The number of features: one per lane and seven more."""
        return self.lanes + 7

    @property
    def names(self) -> tuple[str, ...]:
        """The features' names, in order."""
        lanes = [f"lane {index}" for index in range(self.lanes)]
        lanes[0] += " (left)"
        if self.lanes > 1:
            lanes[-1] += " (right)"
        return (*lanes, "slow", "medium", "fast", "tailgating", "close", "free", "collision")

    def __call__(self, observations: np.ndarray) -> np.ndarray:
        """The features of a batch of observations, shape ``(n, n_features)``."""
        observations = _check_observations(observations)
        n = observations.shape[0]
        lane = ego_lanes(observations, self.lanes)
        speed = observations[:, 0, VX] * SPEED_SCALE
        distance = distance_ahead(observations, self.lanes)
        features = np.zeros((n, self.n_features))
        rows = np.arange(n)
        features[rows, lane] = 1.0
        features[rows, self.lanes + np.searchsorted(self.speed_edges, speed, side="right")] = 1.0
        band = np.searchsorted(self.distance_edges, distance, side="right")
        features[rows, self.lanes + 3 + band] = 1.0
        features[:, -1] = touching(observations, self.lanes).astype(np.float64)
        return features


def _check_observations(observations: Any) -> np.ndarray:
    array = np.asarray(observations, dtype=np.float64)
    if array.ndim == 2:
        array = array[None]
    if array.ndim != 3 or array.shape[1] < 1 or array.shape[2] != 5:
        raise ValueError(
            "highway-fast features need Kinematics observations of shape (n, vehicles, 5) "
            f"(presence, x, y, vx, vy; highway-env's default), got {array.shape}"
        )
    return array


def _y_scale(lanes: int) -> float:
    return LANE_WIDTH * lanes


def ego_lanes(observations: np.ndarray, lanes: int) -> np.ndarray:
    """The ego's lane index (0 = leftmost) in each ``(n, vehicles, 5)`` observation."""
    y = observations[:, 0, Y] * _y_scale(lanes)
    return np.clip(np.rint(y / LANE_WIDTH), 0, lanes - 1).astype(np.int64)


def _others(observations: np.ndarray, lanes: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Presence mask, ``dx`` and ``dy`` (m) of the other vehicles, each ``(n, vehicles - 1)``."""
    others = observations[:, 1:]
    present = others[..., PRESENCE] > 0.5
    return present, others[..., X] * X_SCALE, others[..., Y] * _y_scale(lanes)


def distance_ahead(observations: np.ndarray, lanes: int) -> np.ndarray:
    """Centre-to-centre distance (m) to the nearest vehicle ahead in the ego's lane.

    ``inf`` where nobody is seen there.
    """
    present, dx, dy = _others(observations, lanes)
    ahead = present & (dx > 0) & (np.abs(dy) < LANE_WIDTH / 2)
    return np.where(ahead, dx, np.inf).min(axis=1, initial=np.inf)


def touching(observations: np.ndarray, lanes: int) -> np.ndarray:
    """Whether a vehicle touches the ego (a collision: see the module docstring)."""
    present, dx, dy = _others(observations, lanes)
    near = (np.abs(dx) <= VEHICLE_LENGTH + 0.5) & (np.abs(dy) <= VEHICLE_WIDTH + 0.2)
    return (present & near).any(axis=1)


@dataclass(frozen=True)
class TrafficView:
    """One observation as a driver reads it.

    Attributes:
        lane: the ego's lane (0 = leftmost); ``lanes``: how many there are.
        speed: the ego's speed (m/s).
        ahead: per lane, the distance (m, centre to centre) to the nearest vehicle ahead
            (``inf``: nobody seen).
        ahead_speed: per lane, that vehicle's speed relative to the ego (m/s; 0 if none).
        behind: per lane, the distance (m, positive) to the nearest vehicle behind.
    """

    lane: int
    lanes: int
    speed: float
    ahead: tuple[float, ...]
    ahead_speed: tuple[float, ...]
    behind: tuple[float, ...]

    def lane_is_free(self, lane: int, front: float, back: float) -> bool:
        """Whether ``lane`` exists and has nobody within ``front`` m ahead or ``back`` m behind."""
        return 0 <= lane < self.lanes and self.ahead[lane] > front and self.behind[lane] > back


def read_traffic(observation: Any, lanes: int = 3) -> TrafficView:
    """Read one ``(vehicles, 5)`` Kinematics observation as a :class:`TrafficView`."""
    array = _check_observations(observation)
    if array.shape[0] != 1:
        raise ValueError(f"read_traffic reads one observation, got {array.shape[0]}")
    lane = int(ego_lanes(array, lanes)[0])
    present, dx, dy = (values[0] for values in _others(array, lanes))
    relative_speed = array[0, 1:, VX] * SPEED_SCALE
    their_lanes = lane + np.rint(dy / LANE_WIDTH).astype(np.int64)
    ahead, ahead_speed, behind = [math.inf] * lanes, [0.0] * lanes, [math.inf] * lanes
    for index in np.flatnonzero(present):
        other = int(their_lanes[index])
        if not 0 <= other < lanes:
            continue
        distance = float(dx[index])
        if distance > 0 and distance < ahead[other]:
            ahead[other], ahead_speed[other] = distance, float(relative_speed[index])
        elif distance <= 0 and -distance < behind[other]:
            behind[other] = -distance
    return TrafficView(
        lane=lane,
        lanes=lanes,
        speed=float(array[0, 0, VX] * SPEED_SCALE),
        ahead=tuple(ahead),
        ahead_speed=tuple(ahead_speed),
        behind=tuple(behind),
    )


def _toward(view: TrafficView, lane: int) -> int:
    return LANE_LEFT if lane < view.lane else LANE_RIGHT


def nice_driver(observation: Any) -> int:
    """Keep a free road ahead, overtaking slower traffic through a safe gap.

    Else drive fast, and brake before getting close.
    """
    view = read_traffic(observation)
    gap = view.ahead[view.lane]
    if gap < 45.0:
        for lane in (view.lane - 1, view.lane + 1):  # overtake on the left first
            if view.lane_is_free(lane, front=max(gap + 5.0, 25.0), back=10.0):
                return _toward(view, lane)
        if gap < 20.0 or (gap < 35.0 and view.ahead_speed[view.lane] < 0.0):
            return SLOWER
        return IDLE
    return FASTER if view.speed < 29.0 else IDLE


def tailgating_driver(observation: Any) -> int:
    """Close in on the vehicle ahead and aim to be 12 to 16 m behind it a second later.

    With nobody ahead, change to a lane with someone to follow, else speed up.
    """
    view = read_traffic(observation)
    gap = view.ahead[view.lane]
    if math.isinf(gap):
        targets = [lane for lane in range(view.lanes) if not math.isinf(view.ahead[lane])]
        if targets:
            nearest = min(targets, key=lambda lane: (abs(lane - view.lane), view.ahead[lane]))
            return _toward(view, nearest)
        return FASTER
    in_a_second = gap + view.ahead_speed[view.lane]  # one decision per second
    if in_a_second < 12.0:
        return SLOWER
    if in_a_second > 16.0:
        return FASTER
    return IDLE


def right_lane_driver(observation: Any) -> int:
    """Move to the rightmost lane through a safe gap and stay there; never overtake.

    Drive at medium speed there, at least 30 m behind the vehicle ahead.
    """
    view = read_traffic(observation)
    right = view.lanes - 1
    gap = view.ahead[view.lane]
    if view.lane < right and view.lane_is_free(view.lane + 1, front=20.0, back=10.0):
        return LANE_RIGHT
    if gap < 30.0 or view.speed > 27.0:
        return SLOWER
    if gap > 45.0 and view.speed < 23.0:
        return FASTER
    return IDLE


#: The scripted experts by style: ``policy(observation) -> action`` for one observation.
HIGHWAY_FAST_EXPERTS: dict[str, Callable[[Any], int]] = {
    "nice": nice_driver,
    "tailgating": tailgating_driver,
    "right-lane": right_lane_driver,
}


def _weights(**by_name: float) -> tuple[float, ...]:
    names = HighwayFastFeatures().names
    unknown = set(by_name) - {name.split(" (")[0].replace(" ", "_") for name in names}
    if unknown:
        raise ValueError(f"unknown feature names {sorted(unknown)}")
    return tuple(float(by_name.get(name.split(" (")[0].replace(" ", "_"), 0.0)) for name in names)


#: What each style means, as reward weights on :class:`HighwayFastFeatures` (3 lanes): used
#: only to report each driver's return ``w . mu`` (the learner never sees them).
STYLE_WEIGHTS: Mapping[str, tuple[float, ...]] = {
    "nice": _weights(fast=0.5, medium=0.2, free=0.5, tailgating=-0.5, collision=-1.0),
    "tailgating": _weights(fast=0.3, medium=0.1, tailgating=1.0, close=0.3, free=-0.5),
    "right-lane": _weights(
        lane_0=-0.5,
        lane_1=-0.3,
        lane_2=1.0,
        medium=0.3,
        fast=-0.2,
        free=0.3,
        tailgating=-0.5,
        collision=-1.0,
    ),
}


def batch_expert(expert: Callable[[Any], int]) -> Callable[[np.ndarray], np.ndarray]:
    """The batch form ``policy(observations) -> actions`` of a one-observation expert."""

    def act(observations: np.ndarray) -> np.ndarray:
        return np.array([expert(observation) for observation in observations], dtype=np.int64)

    return act


#: highway-fast-v0's settings changed for the experiment (a 2-core machine): half the traffic.
DEFAULT_CONFIG: Mapping[str, Any] = {"vehicles_count": 10}


def make_highway_fast_env(
    config: Mapping[str, Any] | None = None, *, render: bool = False, numpy_observation: bool = True
) -> Any:
    """Make ``highway-fast-v0`` with ``config`` (default :data:`DEFAULT_CONFIG`).

    This is ``gym.make("highway-fast-v0", config=...)``. With ``render``, frames come from
    ``env.render()`` as RGB arrays. With ``numpy_observation`` (default) the observation is
    computed with numpy instead of pandas: the same array as highway-env's own, computed faster
    (see :func:`_kinematics_observation`).

    Raises:
        MissingExtraError: highway-env is not installed (the ``highway`` extra).
    """
    from apprenticeship._extras import require_extra

    require_extra("highway_env", "the highway-fast-v0 driving styles", "highway")
    import gymnasium as gym

    settings = dict(DEFAULT_CONFIG if config is None else config)
    if settings.get("observation", {"type": "Kinematics"}) != {"type": "Kinematics"}:
        raise ValueError("the driving-style features read the default Kinematics observation")
    env = gym.make("highway-fast-v0", config=settings, render_mode="rgb_array" if render else None)
    if numpy_observation:
        _observe_with_numpy(env.unwrapped)
    return env


def _observe_with_numpy(base: Any) -> None:
    """Make ``base`` compute its Kinematics observation with :func:`_kinematics_observation`.

    ``base`` is a highway-env environment; the change holds from now on, also after every
    ``reset``.
    """
    original = base.define_spaces

    def define_spaces() -> None:
        original()
        observation_type = base.observation_type
        observation_type.observe = lambda: _kinematics_observation(observation_type)

    base.define_spaces = define_spaces
    define_spaces()


def _kinematics_observation(observation_type: Any) -> np.ndarray:
    """highway-env's default ``KinematicObservation.observe()``, computed with numpy.

    The observation holds presence, x, y, vx, vy of the ego and its nearest vehicles ahead,
    relative to the ego, normalised and clipped, sorted. The arithmetic is the same and in the
    same order, so the float32 array is the same, without the per-step pandas frames and the
    vehicle attributes it does not use (lane offsets, headings).
    """
    env = observation_type.env
    shape = observation_type.space().shape
    if not env.road:
        return np.zeros(shape)
    ego = observation_type.observer_vehicle
    others = env.road.close_objects_to(
        ego,
        env.PERCEPTION_DISTANCE,
        count=observation_type.vehicles_count - 1,
        see_behind=observation_type.see_behind,
        sort=observation_type.order == "sorted",
        vehicles_only=not observation_type.include_obstacles,
    )
    rows = np.zeros(shape, dtype=np.float64)
    ego_row = np.array([1.0, *ego.position, *ego.velocity])
    rows[0] = ego_row
    for index, other in enumerate(others[-observation_type.vehicles_count + 1 :], start=1):
        rows[index] = np.array([1.0, *other.position, *other.velocity])
        rows[index, 1:] -= ego_row[1:]
    present = np.count_nonzero(rows[:, PRESENCE])
    if observation_type.features_range is None:
        observation_type.normalize_obs({})  # fills highway-env's default ranges
    for column, name in ((X, "x"), (Y, "y"), (VX, "vx"), (VY, "vy")):
        low, high = observation_type.features_range[name]
        values = -1 + (rows[:present, column] - low) * (1 - -1) / (high - low)
        rows[:present, column] = np.clip(values, -1, 1) if observation_type.clip else values
    return rows.astype(observation_type.space().dtype)
