"""``apprenticeship/Highway-v0``: the paper's driving simulator as a Gymnasium environment.

Its dynamics are exactly :func:`apprenticeship.worlds.highway.highway_mdp` (the environment
samples from that model), so the tabular engine solves it exactly and apprenticeship results
on the model carry over to the environment. See :mod:`apprenticeship.worlds.highway` for the
road, the cars, the actions and the features.

* Observation (``observation_type="discrete"``, ``apprenticeship/Highway-v0``):
  ``MultiDiscrete([5, 11, 11, 11])``: own lateral position and the code of each lane's car
  (``0..9`` for relative positions ``-7..+2``, ``10`` for none).
* Observation (``observation_type="vector"``, ``apprenticeship/HighwayVector-v0``): a
  ``Box(0, 1, (7,))`` for neural learners: own position ``/ 4``, then per lane a presence flag
  and the car's code ``/ 9`` (0 without a car). The state, hence ``phi``, is a function of
  either observation: :class:`HighwayFeatures` is that feature map.
* Action: ``Discrete(5)``: left, middle, right lane; off-road left, right.
* Reward: ``reward_weights . phi(s')`` if ``reward_weights`` is given, else 0; ``info`` holds
  ``features`` (the 15 scaled features of the new state), ``state`` (its index) and
  ``collision``.
* Episodes never terminate; the registered version truncates after 1,200 steps (2 minutes at
  10 Hz, the length of the paper's demonstrations).
* ``render_mode="rgb_array"`` draws the road (green verges, grey lanes), the own car (blue) and
  the others (red), ahead at the top.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Literal

import gymnasium as gym
import numpy as np
import numpy.typing as npt
from gymnasium import spaces

from apprenticeship.planning import policy_iteration
from apprenticeship.worlds import highway

CELL = 16  # pixels per cell
VECTOR_SIZE = 1 + 2 * highway.N_LANES
ObservationType = Literal["discrete", "vector"]


def vector_observations(states: npt.ArrayLike) -> np.ndarray:
    """The ``(n, 7)`` vector observations of state indices (see the module docstring)."""
    position, lanes = highway.decode(states)
    present = lanes != highway.NO_CAR
    vectors = np.empty((position.size, VECTOR_SIZE), dtype=np.float32)
    vectors[:, 0] = position / (highway.N_POSITIONS - 1)
    vectors[:, 1::2] = present
    vectors[:, 2::2] = np.where(present, lanes / (highway.N_CODES - 2), 0.0)
    return vectors


def states_of(observations: npt.ArrayLike) -> np.ndarray:
    """State indices of a batch of observations of either type (``(n, 4)`` or ``(n, 7)``)."""
    batch = np.asarray(observations, dtype=np.float64)
    batch = batch.reshape(-1, batch.shape[-1]) if batch.ndim else batch.reshape(1, -1)
    if batch.shape[1] == 1 + highway.N_LANES:
        position, lanes = batch[:, 0], batch[:, 1:]
    elif batch.shape[1] == VECTOR_SIZE:
        position = batch[:, 0] * (highway.N_POSITIONS - 1)
        lanes = np.where(
            batch[:, 1::2] > 0.5, batch[:, 2::2] * (highway.N_CODES - 2), highway.NO_CAR
        )
    else:
        raise ValueError(
            f"highway observations have 4 (discrete) or 7 (vector) entries, got {batch.shape[1]}"
        )
    return highway.encode(np.rint(position).astype(np.int64), np.rint(lanes).astype(np.int64))


@dataclass(frozen=True)
class HighwayFeatures:
    """The highway's 15 features as a feature map of observations of either type.

    The features are :func:`~apprenticeship.worlds.highway.highway_features`, so ``mu`` from the
    environment equals the tabular model's.
    """

    n_features: int = highway.N_FEATURES

    def __call__(self, observations: np.ndarray) -> np.ndarray:
        """The features of a batch of observations, shape ``(n, 15)``."""
        return _FEATURES[states_of(observations)]


_FEATURES = highway.highway_features().toarray()


def expert_policy(
    weights: npt.ArrayLike, *, spawn_probability: float = 0.2
) -> Callable[[np.ndarray], np.ndarray | int]:
    """The optimal driver for ``R = weights . phi``, planned exactly on the model.

    A function of observations of either type: one observation gives an int, a batch an array.

    Example:
        >>> from apprenticeship.experiments.reproductions.highway import STYLES
        >>> drive = expert_policy(STYLES["right lane nice"])
        >>> drive(np.array([2, 10, 10, 10]))  # middle lane, empty road: go right
        2
    """
    model = highway.highway_mdp(spawn_probability=spawn_probability)
    actions = policy_iteration(model, np.asarray(weights, dtype=np.float64)).policy
    table = actions.deterministic_actions
    assert table is not None  # planners return deterministic policies

    def drive(observations: np.ndarray) -> np.ndarray | int:
        chosen = table[states_of(observations)]
        single = np.ndim(observations) == 1
        return int(chosen[0]) if single else chosen

    return drive


class HighwayEnv(gym.Env[np.ndarray, np.int64]):
    """The highway driving task (see the module docstring)."""

    metadata = {"render_modes": ["rgb_array", "human"], "render_fps": 10}  # noqa: RUF012

    def __init__(
        self,
        render_mode: str | None = None,
        spawn_probability: float = 0.2,
        reward_weights: npt.ArrayLike | None = None,
        observation_type: ObservationType = "discrete",
    ) -> None:
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be one of {self.metadata['render_modes']}")
        if observation_type not in ("discrete", "vector"):
            raise ValueError(
                f"observation_type must be 'discrete' or 'vector', got {observation_type!r}"
            )
        self.observation_type = observation_type
        self.render_mode = render_mode
        self.model = highway.highway_mdp(spawn_probability=spawn_probability)
        self.features = self.model.features.toarray()
        self.reward_weights = (
            None if reward_weights is None else np.asarray(reward_weights, dtype=np.float64)
        )
        if self.reward_weights is not None and self.reward_weights.shape != (highway.N_FEATURES,):
            raise ValueError(f"reward_weights must have shape ({highway.N_FEATURES},)")
        self.observation_space: spaces.Space[np.ndarray] = (
            spaces.MultiDiscrete([highway.N_POSITIONS] + [highway.N_CODES] * highway.N_LANES)
            if observation_type == "discrete"
            else spaces.Box(0.0, 1.0, (VECTOR_SIZE,), dtype=np.float32)
        )
        self.action_space = spaces.Discrete(highway.N_ACTIONS)
        self._state = 0
        self._figure: Any = None

    def _observation(self) -> np.ndarray:
        if self.observation_type == "vector":
            return vector_observations([self._state])[0]
        position, lanes = highway.decode([self._state])
        return np.concatenate([position, lanes[0]]).astype(np.int64)

    def _info(self) -> dict[str, Any]:
        features = self.features[self._state]
        return {
            "features": features.copy(),
            "state": int(self._state),
            "collision": bool(features[highway.COLLISION] > 0),
        }

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Start an episode in a state drawn from the model's initial distribution."""
        super().reset(seed=seed)
        self._state = int(self.model.sample_initial_states(1, self.np_random)[0])
        return self._observation(), self._info()

    def step(self, action: np.int64 | int) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        """Drive one step: the next state is drawn from the model.

        The reward is ``reward_weights . phi`` of the new state (0 without weights);
        ``info`` holds its features, its index and whether it is a collision. Episodes never
        end by themselves.

        Raises:
            ValueError: ``action`` is not one of the five actions.
        """
        if not self.action_space.contains(np.int64(action)):
            raise ValueError(f"action must be in 0..{highway.N_ACTIONS - 1}, got {action!r}")
        self._state = int(
            self.model.sample_next_states(
                np.array([self._state]), np.array([int(action)]), self.np_random
            )[0]
        )
        info = self._info()
        reward = (
            0.0 if self.reward_weights is None else float(self.reward_weights @ info["features"])
        )
        if self.render_mode == "human":
            self.render()
        return self._observation(), reward, False, False, info

    def render(self) -> np.ndarray | None:
        """Draw the current state: an RGB array, or in a window with ``render_mode="human"``."""
        frame = render_state(self._state)
        if self.render_mode == "human":  # pragma: no cover - needs a display
            import matplotlib.pyplot as plt

            if self._figure is None:
                self._figure = plt.figure()
            plt.imshow(frame)
            plt.pause(1.0 / self.metadata["render_fps"])
            return None
        return frame

    def close(self) -> None:
        """Close the window a human-mode render opened, if any."""
        if self._figure is not None:  # pragma: no cover - needs a display
            import matplotlib.pyplot as plt

            plt.close(self._figure)
            self._figure = None


def render_state(state: int) -> np.ndarray:
    """An RGB frame of one highway state, shape ``(10 * 16, 5 * 16, 3)``."""
    position, lanes = highway.decode([state])
    rows = highway.REL_MAX - highway.REL_MIN + 1
    frame = np.zeros((rows * CELL, highway.N_POSITIONS * CELL, 3), dtype=np.uint8)
    frame[:, :] = (60, 140, 60)  # verges
    frame[:, CELL : 4 * CELL] = (110, 110, 110)  # lanes
    for boundary in (2, 3):
        frame[::8, boundary * CELL - 1 : boundary * CELL + 1] = (230, 230, 230)
    own_row = 0 - highway.REL_MIN  # rel = 0

    def car(row: int, column: int, colour: tuple[int, int, int]) -> None:
        frame[
            row * CELL + 2 : (row + 1) * CELL - 2, column * CELL + 3 : (column + 1) * CELL - 3
        ] = colour

    for lane in range(highway.N_LANES):
        code = lanes[0, lane]
        if code != highway.NO_CAR:
            car(int(code), lane + 1, (200, 40, 40))
    car(own_row, int(position[0]), (40, 80, 220))
    return frame
