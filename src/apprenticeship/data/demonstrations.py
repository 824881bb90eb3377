"""Demonstrations: trajectories, datasets of them, rollouts in tabular MDPs, and file IO.

A trajectory of ``T`` steps holds ``T + 1`` observations ``o_0 .. o_T`` (the last one is the
observation after the final action), ``T`` actions, optional ``T`` rewards, and the Gymnasium flags
``terminated`` (the episode ended in a terminal state: nothing after ``o_T`` counts) and
``truncated`` (it was cut off, e.g. at a horizon: the future after ``o_T`` is unknown). For
tabular MDPs observations are state indices.

File format (``.npz``, read with ``allow_pickle=False``, so loading never executes code):

=================  ==========================  =============================================
key                dtype / shape               meaning
=================  ==========================  =============================================
``format``         str, ()                     ``"apprenticeship.demonstrations"``
``version``        int64, ()                   ``1``
``observations``   int or float, (N + m, ...)  all observations, trajectory after trajectory
``actions``        int or float, (N, ...)      all actions
``offsets``        int64, (m + 1,)             trajectory ``i`` owns actions
                                               ``offsets[i]:offsets[i+1]`` and observations
                                               ``offsets[i]+i : offsets[i+1]+i+1``
``terminated``     bool, (m,)                  per trajectory
``truncated``      bool, (m,)                  per trajectory
``rewards``        float64, (N,)               optional
``metadata``       str, ()                     optional JSON object (e.g. environment, seed)
=================  ==========================  =============================================

Any file that is not exactly this (truncated, corrupted, wrong keys, wrong dtypes or shapes,
inconsistent offsets, non-finite values) raises :class:`DemonstrationFormatError`.
"""

from __future__ import annotations

import json
import os
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from apprenticeship._validation import check_positive_int, frozen_or_shared
from apprenticeship.data.storage import (
    atomic_write,
    npz_bytes,
    parse_json,
    read_npz,
)
from apprenticeship.errors import DemonstrationFormatError as DemonstrationFormatError
from apprenticeship.tabular.mdp import TabularMDP
from apprenticeship.tabular.policies import MixturePolicy, Policy, TabularPolicy

FORMAT_NAME = "apprenticeship.demonstrations"
FORMAT_VERSION = 1
REQUIRED_KEYS = {
    "format",
    "version",
    "observations",
    "actions",
    "offsets",
    "terminated",
    "truncated",
}
OPTIONAL_KEYS = {"rewards", "metadata"}
#: The most bytes a demonstrations file's arrays may declare together (uncompressed) unless
#: the caller passes a larger ``max_bytes``: checked from the headers, before reading.
MAX_BYTES = 2**30


def _check_values(array: np.ndarray, name: str, *, allow_float: bool = True) -> None:
    kind = array.dtype.kind
    if kind not in ("i", "u") and not (allow_float and kind == "f"):
        allowed = "integer or floating" if allow_float else "integer"
        raise DemonstrationFormatError(f"{name} must have an {allowed} dtype, got {array.dtype}")
    if kind == "f" and not np.isfinite(array).all():
        raise DemonstrationFormatError(f"{name} contains NaN or infinite values")


@dataclass(frozen=True, eq=False)
class Trajectory:
    """One episode: ``T + 1`` observations, ``T`` actions, flags and optional rewards.

    Example:
        >>> import apprenticeship as ap
        >>> trajectory = ap.Trajectory(observations=[0, 1, 1], actions=[1, 0])
        >>> len(trajectory), trajectory.truncated
        (2, True)
    """

    observations: np.ndarray
    actions: np.ndarray
    terminated: bool = False
    truncated: bool = True
    rewards: np.ndarray | None = None

    def __post_init__(self) -> None:
        observations = np.asarray(self.observations)
        actions = np.asarray(self.actions)
        _check_values(observations, "observations")
        _check_values(actions, "actions")
        if observations.ndim < 1 or actions.ndim < 1:
            raise DemonstrationFormatError("observations and actions must be arrays, not scalars")
        if observations.shape[0] != actions.shape[0] + 1:
            raise DemonstrationFormatError(
                f"a trajectory with {actions.shape[0]} actions needs {actions.shape[0] + 1} "
                f"observations (o_0 .. o_T), got {observations.shape[0]}"
            )
        # Copies of what the caller may still change; views of a frozen dataset stay views.
        object.__setattr__(self, "observations", frozen_or_shared(observations))
        object.__setattr__(self, "actions", frozen_or_shared(actions))
        object.__setattr__(self, "terminated", bool(self.terminated))
        object.__setattr__(self, "truncated", bool(self.truncated))
        if self.rewards is not None:
            try:
                rewards = np.asarray(self.rewards, dtype=np.float64)
            except (TypeError, ValueError, OverflowError) as error:  # strings, ints of 10**400
                raise DemonstrationFormatError(f"rewards must be numbers: {error}") from None
            if rewards.shape != (actions.shape[0],) or not np.isfinite(rewards).all():
                raise DemonstrationFormatError(
                    f"rewards must be {actions.shape[0]} finite numbers, one per action"
                )
            object.__setattr__(self, "rewards", frozen_or_shared(rewards))

    def __len__(self) -> int:
        return int(self.actions.shape[0])


@dataclass(frozen=True, eq=False)
class Demonstrations(Sequence[Trajectory]):
    """A dataset of trajectories, stored column-wise (concatenated arrays plus offsets).

    Build one with :meth:`from_trajectories` or :func:`rollout`; index it to get
    :class:`Trajectory` views. The constructor validates the layout documented in this module and
    raises :class:`DemonstrationFormatError` on any inconsistency.
    """

    observations: np.ndarray
    actions: np.ndarray
    offsets: np.ndarray
    terminated: np.ndarray
    truncated: np.ndarray
    rewards: np.ndarray | None = None
    metadata: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        observations = np.asarray(self.observations)
        actions = np.asarray(self.actions)
        offsets = np.asarray(self.offsets)
        _check_values(observations, "observations")
        _check_values(actions, "actions")
        _check_values(offsets, "offsets", allow_float=False)
        if observations.ndim < 1 or actions.ndim < 1 or offsets.ndim != 1 or offsets.size < 1:
            raise DemonstrationFormatError(
                "observations and actions must be arrays and offsets a non-empty 1-D array"
            )
        offsets = offsets.astype(np.int64)
        n_trajectories = offsets.shape[0] - 1
        if offsets[0] != 0 or (np.diff(offsets) < 0).any() or offsets[-1] != actions.shape[0]:
            raise DemonstrationFormatError(
                f"offsets must start at 0, never decrease and end at the number of actions "
                f"({actions.shape[0]})"
            )
        if observations.shape[0] != actions.shape[0] + n_trajectories:
            raise DemonstrationFormatError(
                f"{n_trajectories} trajectories with {actions.shape[0]} actions need "
                f"{actions.shape[0] + n_trajectories} observations, got {observations.shape[0]}"
            )
        flags = {}
        for name in ("terminated", "truncated"):
            flag = np.asarray(getattr(self, name))
            if flag.dtype != np.bool_ or flag.shape != (n_trajectories,):
                raise DemonstrationFormatError(
                    f"{name} must be a bool array with one entry per trajectory "
                    f"({n_trajectories}), got {flag.dtype} {flag.shape}"
                )
            flags[name] = flag
        rewards = self.rewards
        if rewards is not None:
            rewards = np.asarray(rewards)
            if rewards.dtype.kind != "f" or rewards.shape != (actions.shape[0],):
                raise DemonstrationFormatError(
                    f"rewards must be a float array with one entry per action ({actions.shape[0]})"
                )
            if not np.isfinite(rewards).all():
                raise DemonstrationFormatError("rewards contain NaN or infinite values")
            rewards = rewards.astype(np.float64)
        if not isinstance(self.metadata, Mapping):
            raise DemonstrationFormatError("metadata must be a mapping")
        for name, value in (
            ("observations", observations),
            ("actions", actions),
            ("offsets", offsets),
            ("terminated", flags["terminated"]),
            ("truncated", flags["truncated"]),
            ("rewards", rewards),
        ):
            if value is not None:
                # Copy what the caller may still change; a read-only array that owns its data
                # (what the loader passes) is kept as it is, so a file is not held twice.
                if value.flags.writeable or value.base is not None:
                    value = np.array(value)
                value.setflags(write=False)
            object.__setattr__(self, name, value)
        object.__setattr__(self, "metadata", dict(self.metadata))

    @classmethod
    def from_trajectories(
        cls, trajectories: Sequence[Trajectory], metadata: Mapping[str, Any] | None = None
    ) -> Demonstrations:
        """Concatenate trajectories into a dataset (rewards kept only if every one has them)."""
        items = list(trajectories)
        if not items:
            raise DemonstrationFormatError("a dataset needs at least one trajectory")
        lengths = np.array([len(item) for item in items], dtype=np.int64)
        have_rewards = all(item.rewards is not None for item in items)
        return cls(
            observations=np.concatenate([item.observations for item in items]),
            actions=np.concatenate([item.actions for item in items]),
            offsets=np.concatenate(([0], np.cumsum(lengths))),
            terminated=np.array([item.terminated for item in items], dtype=bool),
            truncated=np.array([item.truncated for item in items], dtype=bool),
            rewards=np.concatenate([item.rewards for item in items if item.rewards is not None])
            if have_rewards
            else None,
            metadata=metadata or {},
        )

    # ------------------------------------------------------------------ sequence protocol
    def __len__(self) -> int:
        return int(self.offsets.shape[0] - 1)

    def __getitem__(self, index: int) -> Trajectory:  # type: ignore[override]
        if not -len(self) <= index < len(self):
            raise IndexError(f"trajectory index {index} out of range for {len(self)} trajectories")
        index %= len(self)
        start, stop = int(self.offsets[index]), int(self.offsets[index + 1])
        return Trajectory(
            observations=self.observations[start + index : stop + index + 1],
            actions=self.actions[start:stop],
            terminated=bool(self.terminated[index]),
            truncated=bool(self.truncated[index]),
            rewards=None if self.rewards is None else self.rewards[start:stop],
        )

    def __iter__(self) -> Iterator[Trajectory]:
        return (self[index] for index in range(len(self)))

    @property
    def n_transitions(self) -> int:
        """The number of (observation, action) steps over all trajectories."""
        return int(self.actions.shape[0])

    @property
    def lengths(self) -> np.ndarray:
        """Number of actions in each trajectory."""
        return np.diff(self.offsets)

    def observation_trajectory_index(self) -> tuple[np.ndarray, np.ndarray]:
        """For every observation: the trajectory it belongs to and its time step ``t``."""
        counts = self.lengths + 1
        trajectory = np.repeat(np.arange(len(self)), counts)
        starts = np.concatenate(([0], np.cumsum(counts)[:-1]))
        time = np.arange(self.observations.shape[0]) - np.repeat(starts, counts)
        return trajectory, time

    @property
    def acting_observations(self) -> np.ndarray:
        """The observation each action was taken in, aligned with :attr:`actions`.

        Each trajectory's observations but its last.
        """
        trajectory, time = self.observation_trajectory_index()
        return self.observations[time != self.lengths[trajectory]]

    def tabular_indices(
        self, n_states: int, n_actions: int | None = None
    ) -> tuple[np.ndarray, np.ndarray | None]:
        """The observations as state indices and the actions as action indices (both int64).

        The one check that demonstrations fit a tabular model: observations must be a 1-D
        integer array in ``[0, n_states)``; with ``n_actions`` given, the actions too, in
        ``[0, n_actions)`` (else they are not checked and ``None`` is returned for them).

        Raises:
            ValueError: naming what is out of place.

        Example:
            >>> import apprenticeship as ap
            >>> demos = ap.Demonstrations.from_trajectories([ap.Trajectory([0, 2], [1])])
            >>> demos.tabular_indices(3, 2)
            (array([0, 2]), array([1]))
        """
        observations = self.observations
        if observations.ndim != 1 or observations.dtype.kind not in "iu":
            raise ValueError(
                "observations must be integer state indices (1-D) for a tabular model, got "
                f"dtype {observations.dtype} and shape {observations.shape}; for other "
                "observations use a feature map callable or a non-tabular method"
            )
        _check_index_range(observations, n_states, "observations must be state", "states")
        if n_actions is None:
            return observations.astype(np.int64), None
        actions = self.actions
        if actions.ndim != 1 or actions.dtype.kind not in "iu":
            raise ValueError(
                f"a tabular model needs the demonstrations' actions as integer indices (1-D), "
                f"got dtype {actions.dtype} and shape {actions.shape}; record the actions as "
                "action indices"
            )
        _check_index_range(actions, n_actions, "actions must be action", "actions")
        return observations.astype(np.int64), actions.astype(np.int64)

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Demonstrations):
            return NotImplemented
        arrays = ("observations", "actions", "offsets", "terminated", "truncated")
        same = all(np.array_equal(getattr(self, name), getattr(other, name)) for name in arrays)
        rewards_same = (self.rewards is None and other.rewards is None) or (
            self.rewards is not None
            and other.rewards is not None
            and np.array_equal(self.rewards, other.rewards)
        )
        return same and rewards_same and dict(self.metadata) == dict(other.metadata)

    __hash__ = None  # type: ignore[assignment]

    def __repr__(self) -> str:
        return (
            f"Demonstrations(n_trajectories={len(self)}, n_transitions={self.n_transitions}, "
            f"observation_shape={self.observations.shape[1:]})"
        )

    # ------------------------------------------------------------------ file IO
    def save(self, path: str | os.PathLike[str]) -> None:
        """Write the dataset as a compressed ``.npz`` file (see the module docstring)."""
        save_demonstrations(self, path)

    @classmethod
    def load(cls, path: str | os.PathLike[str]) -> Demonstrations:
        """Read a dataset written by :meth:`save`; raises :class:`DemonstrationFormatError`."""
        return load_demonstrations(path)


def save_demonstrations(demonstrations: Demonstrations, path: str | os.PathLike[str]) -> None:
    """Write ``demonstrations`` to ``path`` in the documented ``.npz`` format."""
    arrays: dict[str, np.ndarray] = {
        "format": np.array(FORMAT_NAME),
        "version": np.array(FORMAT_VERSION, dtype=np.int64),
        "observations": demonstrations.observations,
        "actions": demonstrations.actions,
        "offsets": demonstrations.offsets,
        "terminated": demonstrations.terminated,
        "truncated": demonstrations.truncated,
    }
    if demonstrations.rewards is not None:
        arrays["rewards"] = demonstrations.rewards
    if demonstrations.metadata:
        try:
            arrays["metadata"] = np.array(json.dumps(dict(demonstrations.metadata)))
        except TypeError as error:
            raise ValueError(f"metadata must be JSON-serialisable: {error}") from error
    atomic_write(path, npz_bytes(arrays))


def load_demonstrations(
    path: str | os.PathLike[str], *, max_bytes: int = MAX_BYTES
) -> Demonstrations:
    """Read a dataset in the documented format without pickle.

    Args:
        path: the ``.npz`` file.
        max_bytes: the most bytes its arrays may declare together (checked before reading).

    Raises:
        DemonstrationFormatError: the file is missing, not a zip of ``.npy`` arrays, corrupted,
            truncated, too large, or its arrays do not follow the format.
    """
    arrays = read_npz_arrays(path, budget=max_bytes)
    missing = REQUIRED_KEYS - arrays.keys()
    unknown = arrays.keys() - REQUIRED_KEYS - OPTIONAL_KEYS
    if missing or unknown:
        raise DemonstrationFormatError(
            f"{os.fspath(path)!r} is not an apprenticeship demonstrations file: "
            + (f"missing {sorted(missing)}" if missing else "")
            + (" " if missing and unknown else "")
            + (f"unexpected {sorted(unknown)}" if unknown else "")
        )
    _check_scalar(arrays["format"], "format", "U")
    if str(arrays["format"]) != FORMAT_NAME:
        raise DemonstrationFormatError(f"format must be {FORMAT_NAME!r}, got {arrays['format']!s}")
    _check_scalar(arrays["version"], "version", "i")
    if int(arrays["version"]) != FORMAT_VERSION:
        raise DemonstrationFormatError(
            f"unsupported format version {int(arrays['version'])}; this library reads version "
            f"{FORMAT_VERSION}"
        )
    metadata: dict[str, Any] = {}
    if "metadata" in arrays:
        _check_scalar(arrays["metadata"], "metadata", "U")
        decoded = parse_json(str(arrays["metadata"]), "metadata", DemonstrationFormatError)
        if not isinstance(decoded, dict):
            raise DemonstrationFormatError("metadata must be a JSON object")
        metadata = decoded
    for array in arrays.values():
        array.setflags(write=False)  # fresh arrays no one else holds: the dataset keeps them
    return Demonstrations(
        observations=arrays["observations"],
        actions=arrays["actions"],
        offsets=arrays["offsets"],
        terminated=arrays["terminated"],
        truncated=arrays["truncated"],
        rewards=arrays.get("rewards"),
        metadata=metadata,
    )


def _check_index_range(values: np.ndarray, upper: int, must: str, plural: str) -> None:
    """Raise unless every entry of ``values`` lies in ``[0, upper)``."""
    if values.size and (values.min() < 0 or values.max() >= upper):
        raise ValueError(
            f"{must} indices in [0, {upper}) (demonstrated {plural} must lie among the "
            f"model's {upper} {plural}), got values in [{values.min()}, {values.max()}], "
            "outside that range"
        )


def _check_scalar(array: np.ndarray, name: str, kind: str) -> None:
    if array.shape != () or array.dtype.kind != kind:
        raise DemonstrationFormatError(f"{name} must be a scalar of kind {kind!r}")


def read_npz_arrays(
    path: str | os.PathLike[str], skip: tuple[str, ...] = (), *, budget: int = MAX_BYTES
) -> dict[str, np.ndarray]:
    """Read every ``.npy`` member of a zip into memory, refusing anything unexpected.

    Never unpickles. The members' headers are read first: object or structured dtypes are
    refused, and the arrays' declared sizes together must fit ``budget`` bytes (default
    :data:`MAX_BYTES`) before any is allocated; each member is then read once (see
    :func:`apprenticeship.data.storage.read_npz`). Members named in ``skip`` (without ``.npy``) are
    passed over unread. Shared by :func:`load_demonstrations` and
    :func:`apprenticeship.data.interop.load_imitation_npz`.

    Raises:
        DemonstrationFormatError: if the file is missing, not a zip of ``.npy`` members, too
            large, or holds anything unexpected.
    """
    return read_npz(
        path, budget=budget, error=DemonstrationFormatError, skip=skip, what="demonstrations file"
    )


# ---------------------------------------------------------------------- rollouts
#: The most states (``n_episodes * (horizon + 1)``) :func:`rollout` samples unless told
#: otherwise: 2**27, about 4 GiB at its peak (states, actions and the dataset's copies).
MAX_ROLLOUT_STEPS = 2**27


def check_rollout_budget(
    n_episodes: int, horizon: int, max_steps: int = MAX_ROLLOUT_STEPS
) -> tuple[int, int]:
    """``(n_episodes, horizon)``, checked before anything is allocated.

    Both must be counts whose rollout stays within ``max_steps`` sampled states.

    Example:
        >>> from apprenticeship.data.demonstrations import check_rollout_budget
        >>> check_rollout_budget(100, 917)
        (100, 917)
    """
    n_episodes = check_positive_int(n_episodes, "n_episodes")
    horizon = check_positive_int(horizon, "horizon", minimum=0)
    max_steps = check_positive_int(max_steps, "max_steps")
    steps = n_episodes * (horizon + 1)
    if steps > max_steps:
        raise ValueError(
            f"{n_episodes:,} episodes of {horizon:,} steps sample {steps:,} states, more than "
            f"the budget of {max_steps:,} (about {-(-32 * steps // 2**30):,} GiB); ask for fewer "
            "episodes or a shorter horizon (a smaller gamma or a larger eps shortens the "
            "truncation horizon), or pass a larger max_steps"
        )
    return n_episodes, horizon


def rollout(
    mdp: TabularMDP,
    policy: Policy,
    n_episodes: int,
    horizon: int,
    rng: np.random.Generator,
    *,
    max_steps: int = MAX_ROLLOUT_STEPS,
) -> Demonstrations:
    """Sample ``n_episodes`` trajectories of ``horizon`` steps from ``s_0 ~ D`` (vectorised).

    Every trajectory has ``horizon`` actions and ``horizon + 1`` states, and is marked
    ``truncated`` (tabular MDPs have no terminal states; absorbing states simply repeat). A
    :class:`MixturePolicy` draws one component per episode at ``t = 0``; the component of each
    episode is stored in ``metadata["components"]``.

    Example:
        >>> import numpy as np
        >>> import apprenticeship as ap
        >>> mdp = ap.gridworld(size=8, macrocell_size=4)
        >>> policy = ap.TabularPolicy.uniform(mdp.n_states, mdp.n_actions)
        >>> demos = ap.rollout(mdp, policy, n_episodes=3, horizon=5, rng=np.random.default_rng(0))
        >>> len(demos), demos.n_transitions
        (3, 15)

    ``max_steps`` caps ``n_episodes * (horizon + 1)`` (:data:`MAX_ROLLOUT_STEPS` by default):
    a larger request is refused before anything is allocated.
    """
    n_episodes, horizon = check_rollout_budget(n_episodes, horizon, max_steps)
    if not isinstance(rng, np.random.Generator):
        raise TypeError("rng must be a numpy.random.Generator, e.g. numpy.random.default_rng(0)")
    if isinstance(policy, MixturePolicy):
        components = policy.sample_components(n_episodes, rng)
        groups = [
            (np.flatnonzero(components == index), component)
            for index, component in enumerate(policy.policies)
            if (components == index).any()
        ]
        metadata: dict[str, Any] = {"components": components.tolist()}
    elif isinstance(policy, TabularPolicy):
        groups = [(np.arange(n_episodes), policy)]
        metadata = {}
    else:
        raise TypeError(f"policy must be a TabularPolicy or MixturePolicy, got {type(policy)}")
    for _, component in groups:
        mdp.check_policy(component)
    states = np.empty((n_episodes, horizon + 1), dtype=np.int64)
    actions = np.empty((n_episodes, horizon), dtype=np.int64)
    states[:, 0] = mdp.sample_initial_states(n_episodes, rng)
    for t in range(horizon):
        for episodes, component in groups:
            actions[episodes, t] = component.sample_actions(states[episodes, t], rng)
        states[:, t + 1] = mdp.sample_next_states(states[:, t], actions[:, t], rng)
    return Demonstrations(
        observations=states.ravel(),
        actions=actions.ravel(),
        offsets=np.arange(n_episodes + 1, dtype=np.int64) * horizon,
        terminated=np.zeros(n_episodes, dtype=bool),
        truncated=np.ones(n_episodes, dtype=bool),
        metadata=metadata,
    )
