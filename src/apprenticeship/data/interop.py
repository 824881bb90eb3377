"""Demonstrations in other libraries' layouts, read and written without importing them.

* imitation's ``.npz`` trajectory layout (``imitation.data.types.save`` before its move to
  HuggingFace datasets): ``obs`` (all observations, ``T_i + 1`` per trajectory), ``acts``,
  ``terminal`` (one bool per trajectory), ``indices`` (the cumulative action counts of every
  trajectory but the last) and optionally ``rews``. imitation's reader (``serialize.load`` in
  imitation 1.0.1) also requires ``infos``: one ``dict`` per action, stored as an object array,
  i.e. pickled. :func:`save_imitation_npz` writes it (an empty dict per step) so that imitation
  loads the file and its tools (``rollout_stats``) work; ``infos=False`` leaves it out for a
  pickle-free file imitation cannot load. Reading never unpickles: :func:`load_imitation_npz`
  skips ``infos`` unread and refuses any other pickled member. A trajectory that is not
  ``terminal`` is marked ``truncated`` here. imitation's newer Hugging Face ``datasets``
  directories are not read.
* Minari datasets (``minari >= 0.5``, the ``minari`` extra, imported only by
  :func:`save_minari` / :func:`load_minari`): written and read in a local dataset directory
  (``root``, else Minari's ``MINARI_DATASETS_PATH`` or ``~/.minari/datasets``), never downloaded.
  Episodes map one to one onto trajectories (``observations`` ``T_i + 1``, ``actions``,
  ``rewards``, ``terminations``/``truncations`` of the last step). Only array observations and
  actions (``Box``, ``Discrete``, ``MultiDiscrete``, ``MultiBinary``) are supported; ``Dict`` or
  ``Tuple`` spaces raise a clear error. Reading does not go through Minari (which rebuilds the
  recorded environment from the dataset's stored specification, i.e. imports and calls what the
  dataset names): :func:`load_minari` reads the metadata as JSON and the arrays with h5py.
"""

from __future__ import annotations

import contextlib
import io
import math
import os
import re
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np

from apprenticeship.data.demonstrations import (
    MAX_BYTES,
    DemonstrationFormatError,
    Demonstrations,
    read_npz_arrays,
)
from apprenticeship.data.storage import atomic_write, npz_bytes, open_regular, parse_json, read_json


def save_imitation_npz(
    demonstrations: Demonstrations, path: str | os.PathLike[str], *, infos: bool = True
) -> None:
    """Write ``demonstrations`` in imitation's ``.npz`` layout (see the module docstring).

    Args:
        demonstrations: the trajectories.
        path: the file, written atomically.
        infos: write imitation's ``infos`` member (an empty ``dict`` per action, pickled as an
            object array: imitation's ``serialize.load`` requires it); ``False`` writes a
            pickle-free file that this library reads but imitation does not.
    """
    arrays = {
        "obs": demonstrations.observations,
        "acts": demonstrations.actions,
        "terminal": demonstrations.terminated,
        "indices": demonstrations.offsets[1:-1],
    }
    if demonstrations.rewards is not None:
        arrays["rews"] = demonstrations.rewards
    if not infos:
        atomic_write(path, npz_bytes(arrays))
        return
    empty = np.empty(demonstrations.n_transitions, dtype=object)
    empty[:] = [{} for _ in range(demonstrations.n_transitions)]
    buffer = io.BytesIO()
    members: dict[str, Any] = {**arrays, "infos": empty}
    np.savez_compressed(buffer, **members)  # numpy pickles the object member
    atomic_write(path, buffer.getvalue())


def load_imitation_npz(
    path: str | os.PathLike[str], *, max_bytes: int = MAX_BYTES
) -> Demonstrations:
    """Read imitation's ``.npz`` layout; raises :class:`DemonstrationFormatError` if malformed.

    ``max_bytes`` caps the arrays' declared total size, checked before reading (as for
    :func:`~apprenticeship.data.demonstrations.load_demonstrations`).
    """
    arrays = read_npz_arrays(path, skip=("infos",), budget=max_bytes)
    missing = {"obs", "acts", "terminal", "indices"} - arrays.keys()
    if missing:
        raise DemonstrationFormatError(
            f"{os.fspath(path)!r} is not an imitation trajectory file: missing {sorted(missing)}"
        )
    indices = np.asarray(arrays["indices"])
    if indices.ndim != 1 or (indices.size and indices.dtype.kind not in "iu"):
        raise DemonstrationFormatError("indices must be a 1-D integer array")
    terminal = np.asarray(arrays["terminal"])
    if terminal.dtype != np.bool_:
        raise DemonstrationFormatError("terminal must be a bool array")
    actions = np.asarray(arrays["acts"])
    if actions.ndim < 1:
        raise DemonstrationFormatError("acts must be an array with one entry per action")
    offsets = np.concatenate(([0], indices.astype(np.int64), [actions.shape[0]]))
    return Demonstrations(
        observations=arrays["obs"],
        actions=actions,
        offsets=offsets,
        terminated=terminal,
        truncated=~terminal,
        rewards=arrays.get("rews"),
    )


@contextlib.contextmanager
def _minari_root(root: str | os.PathLike[str] | None) -> Iterator[None]:
    """Point Minari at ``root`` (its ``MINARI_DATASETS_PATH``) for the duration of a call."""
    if root is None:
        yield
        return
    previous = os.environ.get("MINARI_DATASETS_PATH")
    os.environ["MINARI_DATASETS_PATH"] = os.fspath(Path(root).absolute())
    try:
        yield
    finally:
        if previous is None:
            del os.environ["MINARI_DATASETS_PATH"]
        else:
            os.environ["MINARI_DATASETS_PATH"] = previous


def _import_minari() -> Any:
    from apprenticeship._extras import require_extra

    return require_extra("minari", "Minari import/export")


def save_minari(
    demonstrations: Demonstrations,
    dataset_id: str,
    *,
    env: Any = None,
    observation_space: Any = None,
    action_space: Any = None,
    root: str | os.PathLike[str] | None = None,
    algorithm_name: str = "apprenticeship demonstrations",
    description: str = "Demonstrations exported by the apprenticeship library",
) -> Path:
    """Write ``demonstrations`` as a local Minari dataset; returns its directory.

    Args:
        demonstrations: the trajectories (rewards are stored as 0 where absent).
        dataset_id: Minari's ``"namespace/name-v0"`` form, e.g. ``"highway/nice-v0"``.
        env: the environment (an id, ``EnvSpec`` or ``gym.Env``) recorded in the metadata;
            or give ``observation_space`` and ``action_space`` instead.
        observation_space: the observation space, when ``env`` is not given.
        action_space: the action space, when ``env`` is not given.
        root: the datasets directory (default: Minari's).
        algorithm_name: stored in the dataset's metadata.
        description: stored in the dataset's metadata.

    Example:
        >>> import tempfile, gymnasium as gym
        >>> from apprenticeship.envs.rollouts import record_demonstrations
        >>> env = gym.make("CartPole-v1")
        >>> demos = record_demonstrations(env, lambda o: int(o[2] > 0), 3, seed=0)
        >>> root = tempfile.mkdtemp()
        >>> _ = save_minari(demos, "cartpole/lean-v0", env="CartPole-v1", root=root)
        >>> load_minari("cartpole/lean-v0", root=root) == demos
        True
    """
    minari = _import_minari()
    from minari.data_collector.episode_buffer import EpisodeBuffer

    if env is None and (observation_space is None or action_space is None):
        raise ValueError("save_minari needs env=, or both observation_space= and action_space=")
    buffers = []
    for index, trajectory in enumerate(demonstrations):
        steps = len(trajectory.actions)
        if steps == 0:
            raise ValueError(
                f"trajectory {index} has no actions; Minari episodes need at least one step"
            )
        rewards = np.zeros(steps) if trajectory.rewards is None else trajectory.rewards
        terminations = np.zeros(steps, dtype=bool)
        truncations = np.zeros(steps, dtype=bool)
        terminations[-1] = trajectory.terminated
        truncations[-1] = trajectory.truncated or not trajectory.terminated
        buffers.append(
            EpisodeBuffer(
                id=index,
                observations=list(trajectory.observations),
                actions=list(trajectory.actions),
                rewards=[float(r) for r in rewards],
                terminations=[bool(t) for t in terminations],
                truncations=[bool(t) for t in truncations],
            )
        )
    with _minari_root(root):
        dataset = minari.create_dataset_from_buffers(
            dataset_id,
            buffers,
            env=env,
            eval_env=env,
            observation_space=observation_space,
            action_space=action_space,
            algorithm_name=algorithm_name,
            description=description,
            data_format="hdf5",
        )
        return Path(dataset.spec.data_path).parent


#: What a dataset id may look like: ``namespace/.../name-vN``, at most eight parts, each of
#: letters, digits, ``_``, ``-``, ``.`` and ``:`` (not starting with a dot).
_DATASET_ID = re.compile(r"(?:[\w:-][\w:.-]*/){0,7}[\w:-][\w:.-]*-v[0-9]+")
#: The spaces whose samples are plain arrays (the ones stored as one HDF5 dataset).
_ARRAY_SPACES = ("Box", "Discrete", "MultiDiscrete", "MultiBinary")
_EPISODE_KEYS = ("observations", "actions", "rewards", "terminations", "truncations")


def minari_dataset_directory(dataset_id: str, root: str | os.PathLike[str] | None = None) -> Path:
    """Where the local Minari dataset ``dataset_id`` lies: ``root/dataset_id``.

    The default root is ``MINARI_DATASETS_PATH``, else ``~/.minari/datasets``, as Minari places
    it.

    Raises:
        DemonstrationFormatError: if ``dataset_id`` is not of the form ``namespace/name-vN``.
    """
    if not isinstance(dataset_id, str) or not _DATASET_ID.fullmatch(dataset_id):
        raise DemonstrationFormatError(
            f"{str(dataset_id)[:200]!r} is not a Minari dataset id: use 'namespace/name-vN' "
            "(at most eight '/'-separated parts of letters, digits, '_', '-', '.' and ':')"
        )
    if root is None:
        root = os.environ.get("MINARI_DATASETS_PATH") or Path.home() / ".minari" / "datasets"
    return Path(root).joinpath(*dataset_id.split("/"))


def load_minari(
    dataset_id: str,
    *,
    root: str | os.PathLike[str] | None = None,
    max_bytes: int = MAX_BYTES,
) -> Demonstrations:
    """Read a local Minari dataset as :class:`Demonstrations` (never downloads, runs no code).

    The dataset is read here, not by Minari: ``data/metadata.json`` (its episode count and its
    observation and action spaces, parsed as plain JSON) and the episodes' arrays in
    ``data/main_data.hdf5`` (with h5py). The stored environment specification is never used,
    so nothing in the dataset names code that is imported or called. The spaces must be given
    and be array spaces (``Box``, ``Discrete``, ``MultiDiscrete``, ``MultiBinary``); the shapes
    and dtypes the HDF5 file declares are checked against ``max_bytes`` before anything is
    read, and every episode's arrays against each other.

    Raises:
        DemonstrationFormatError: if the dataset is missing, damaged, too large, has no or
            non-array spaces, or its episodes are inconsistent.
    """
    directory = minari_dataset_directory(dataset_id, root)
    data = directory / "data"
    if not data.is_dir():
        raise DemonstrationFormatError(
            f"no local Minari dataset {dataset_id!r} at {directory} (no data/ directory)"
        )
    metadata = read_json(data / "metadata.json", error=DemonstrationFormatError)
    if not isinstance(metadata, dict):
        raise DemonstrationFormatError(f"{data / 'metadata.json'} must hold a JSON object")
    if metadata.get("data_format", "hdf5") != "hdf5":
        raise DemonstrationFormatError(
            f"Minari dataset {dataset_id!r} is stored as {str(metadata.get('data_format'))[:40]!r}"
            "; only hdf5 datasets are read"
        )
    for key in ("observation_space", "action_space"):
        _check_array_space(metadata.get(key), key, dataset_id)
    episodes = metadata.get("total_episodes")
    if type(episodes) is not int or not 0 < episodes <= 10**7:
        raise DemonstrationFormatError(
            f"Minari dataset {dataset_id!r}: metadata.json's total_episodes must be a positive "
            f"count, got {str(episodes)[:40]}"
        )
    try:
        return _read_minari_hdf5(data / "main_data.hdf5", dataset_id, episodes, max_bytes)
    except DemonstrationFormatError:
        raise
    except Exception as error:  # h5py raises OSError, KeyError, ValueError, RuntimeError
        raise DemonstrationFormatError(
            f"local Minari dataset {dataset_id!r} is not readable ({type(error).__name__}: "
            f"{str(error)[:200]})"
        ) from error


def _check_array_space(value: Any, key: str, dataset_id: str) -> None:
    """A space as Minari serialises it (a JSON text of a dict with a ``type``), of an array type."""
    space = parse_json(value, f"{dataset_id}: {key}", DemonstrationFormatError) if isinstance(
        value, str) else value  # fmt: skip
    kind = space.get("type") if isinstance(space, dict) else None
    if kind is None:
        raise DemonstrationFormatError(
            f"Minari dataset {dataset_id!r} has no {key} in its metadata.json; a dataset must "
            "name its spaces (they are never rebuilt from its environment specification)"
        )
    if kind not in _ARRAY_SPACES:
        raise DemonstrationFormatError(
            f"Minari dataset {dataset_id!r} has a {str(kind)[:40]} {key}; only array spaces "
            f"({', '.join(_ARRAY_SPACES)}) convert to Demonstrations"
        )


def _read_minari_hdf5(path: Path, dataset_id: str, episodes: int, max_bytes: int) -> Demonstrations:
    """The episodes of Minari's HDF5 file, their declared sizes and dtypes checked first."""
    from apprenticeship._extras import require_extra

    h5py = require_extra("h5py", "reading a Minari dataset", extra="minari")

    with (
        open_regular(path, error=DemonstrationFormatError) as handle,
        h5py.File(handle, "r") as file,
    ):
        names = [f"episode_{index}" for index in range(episodes)]
        if len(file) != episodes or not all(
            isinstance(file.get(name), h5py.Group) for name in names
        ):
            raise DemonstrationFormatError(
                f"local Minari dataset {dataset_id!r}: metadata.json's total_episodes is "
                f"{episodes} but its data holds {len(file)} entries, not episode_0 ... "
                f"episode_{episodes - 1}"
            )
        groups = [file[name] for name in names]
        total = 0
        for group in groups:
            for key, item in group.items():
                if not isinstance(item, h5py.Dataset) and key not in _EPISODE_KEYS:
                    continue  # an unread extra group
                if not isinstance(item, h5py.Dataset):
                    raise DemonstrationFormatError(
                        f"Minari dataset {dataset_id!r}: {item.name} is a group, not an array "
                        "(Dict or Tuple spaces do not convert to Demonstrations)"
                    )
                if item.dtype.kind not in "biuf" or item.dtype.fields is not None:
                    raise DemonstrationFormatError(
                        f"local Minari dataset {dataset_id!r} holds {item.dtype} data in "
                        f"{item.name}; only numeric arrays convert to Demonstrations"
                    )
                total += math.prod(item.shape) * item.dtype.itemsize
        if total > max_bytes:
            raise DemonstrationFormatError(
                f"local Minari dataset {dataset_id!r} declares {total:,} bytes of arrays, more "
                f"than max_bytes={max_bytes:,}; pass a larger max_bytes if it is genuine"
            )
        for group in groups:
            missing = [key for key in _EPISODE_KEYS if key not in group]
            if missing:
                raise DemonstrationFormatError(
                    f"Minari dataset {dataset_id!r}: {group.name} has no {', '.join(missing)}"
                )
        for group in groups:
            for key in _EPISODE_KEYS:
                _check_stored(group[key], dataset_id)
        read = [{key: np.asarray(group[key][()]) for key in _EPISODE_KEYS} for group in groups]
    return _from_minari_episodes(dataset_id, read)


def _check_stored(item: Any, dataset_id: str) -> None:
    """Refuse an unfiltered array that stores fewer bytes than its shape declares.

    HDF5 returns fill values for the part of a dataset that was never written, so a damaged
    header (a dimension grown by a flipped bit) would otherwise make a file of kilobytes read as
    up to ``max_bytes`` of zeros. A compressed dataset may store fewer bytes; its declared size
    is still bounded by ``max_bytes``.
    """
    declared = math.prod(item.shape) * item.dtype.itemsize
    if not declared or item.id.get_create_plist().get_nfilters():
        return
    stored = int(item.id.get_storage_size())
    if stored < declared:
        raise DemonstrationFormatError(
            f"local Minari dataset {dataset_id!r}: {item.name} declares {declared:,} bytes but "
            f"the file stores {stored:,} of them; the file is truncated or damaged (write it "
            "again with save_minari or Minari)"
        )


def _from_minari_episodes(dataset_id: str, episodes: list[dict[str, np.ndarray]]) -> Demonstrations:
    """The episodes' arrays as one dataset, checked against each other."""
    for index, episode in enumerate(episodes):
        steps = episode["actions"].shape[0] if episode["actions"].ndim else -1
        if (
            steps < 1
            or episode["observations"].ndim < 1
            or episode["observations"].shape[0] != steps + 1
            or any(episode[key].shape != (steps,) for key in _EPISODE_KEYS[2:])
        ):
            raise DemonstrationFormatError(
                f"Minari dataset {dataset_id!r}: episode {index} needs T actions, T + 1 "
                "observations and T rewards, terminations and truncations"
            )
    return Demonstrations(
        observations=np.concatenate([episode["observations"] for episode in episodes]),
        actions=np.concatenate([episode["actions"] for episode in episodes]),
        offsets=np.concatenate(
            ([0], np.cumsum([episode["actions"].shape[0] for episode in episodes]))
        ),
        terminated=np.array([bool(episode["terminations"][-1]) for episode in episodes]),
        truncated=np.array(
            [
                bool(episode["truncations"][-1]) and not bool(episode["terminations"][-1])
                for episode in episodes
            ]
        ),
        rewards=np.concatenate([episode["rewards"].astype(np.float64) for episode in episodes]),
    )
