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
  actions (``Box``, ``Discrete``, ``MultiDiscrete``) are supported; ``Dict`` or ``Tuple`` spaces
  raise a clear error.
"""

from __future__ import annotations

import contextlib
import io
import os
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
from apprenticeship.data.storage import atomic_write, npz_bytes, read_json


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
        root: the datasets directory (default: Minari's).
        algorithm_name, description: stored in the dataset's metadata.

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


def load_minari(
    dataset_id: str,
    *,
    root: str | os.PathLike[str] | None = None,
    max_bytes: int = MAX_BYTES,
) -> Demonstrations:
    """Read a local Minari dataset as :class:`Demonstrations` (never downloads).

    The shapes and dtypes its HDF5 files declare are checked against ``max_bytes`` before
    Minari reads anything. Raises :class:`DemonstrationFormatError` if the dataset is missing,
    damaged, too large or its episodes are not array-valued.
    """
    minari = _import_minari()
    with _minari_root(root):
        _check_minari_arrays(minari.storage.get_dataset_path(dataset_id), dataset_id, max_bytes)
        try:
            dataset = minari.load_dataset(dataset_id, download=False)
        except FileNotFoundError as error:
            raise DemonstrationFormatError(
                f"no local Minari dataset {dataset_id!r} under "
                f"{os.fspath(root) if root is not None else 'the Minari datasets path'}"
            ) from error
        except Exception as error:  # a damaged dataset: h5py, JSON and space errors
            raise DemonstrationFormatError(
                f"local Minari dataset {dataset_id!r} is not readable ({type(error).__name__}: "
                f"{error})"
            ) from error
        try:
            return _from_minari_episodes(dataset_id, list(dataset.iterate_episodes()))
        except DemonstrationFormatError:
            raise
        except Exception as error:  # damaged episodes: missing keys, wrong lengths or types
            raise DemonstrationFormatError(
                f"local Minari dataset {dataset_id!r} has unreadable episodes "
                f"({type(error).__name__}: {error})"
            ) from error


def _from_minari_episodes(dataset_id: str, episodes: list[Any]) -> Demonstrations:
    """Minari's episodes as one dataset (raises on non-array spaces or no episodes)."""
    if not episodes:
        raise DemonstrationFormatError(f"Minari dataset {dataset_id!r} has no episodes")
    for episode in episodes:
        if not isinstance(episode.observations, np.ndarray) or not isinstance(
            episode.actions, np.ndarray
        ):
            raise DemonstrationFormatError(
                f"Minari dataset {dataset_id!r} has Dict or Tuple observations or actions; "
                "only array spaces convert to Demonstrations"
            )
    lengths = np.array([len(episode.actions) for episode in episodes])
    return Demonstrations(
        observations=np.concatenate([episode.observations for episode in episodes]),
        actions=np.concatenate([episode.actions for episode in episodes]),
        offsets=np.concatenate(([0], np.cumsum(lengths))),
        terminated=np.array([bool(episode.terminations[-1]) for episode in episodes]),
        truncated=np.array(
            [
                bool(episode.truncations[-1]) and not bool(episode.terminations[-1])
                for episode in episodes
            ]
        ),
        rewards=np.concatenate([np.asarray(episode.rewards, np.float64) for episode in episodes]),
    )


def _check_minari_arrays(directory: Path, dataset_id: str, max_bytes: int) -> None:
    """Refuse a dataset whose HDF5 files declare non-numeric data or more than ``max_bytes`` in
    all (read from the files' metadata only: nothing is allocated for the data), or whose
    ``metadata.json`` counts other episodes than the file holds (Minari allocates by it)."""
    total, episodes = 0, 0
    for path in sorted(Path(directory).glob("data/*.hdf5")):
        try:
            size, count = _declared_bytes(path, dataset_id)
            total, episodes = total + size, episodes + count
        except DemonstrationFormatError:
            raise
        except Exception as error:  # h5py raises OSError, KeyError, ValueError, RuntimeError
            raise DemonstrationFormatError(
                f"local Minari dataset {dataset_id!r} is not readable ({type(error).__name__}: "
                f"{error})"
            ) from error
        if total > max_bytes:
            raise DemonstrationFormatError(
                f"local Minari dataset {dataset_id!r} declares {total:,} bytes of arrays, more "
                f"than max_bytes={max_bytes:,}; pass a larger max_bytes if it is genuine"
            )
    metadata_path = Path(directory) / "data" / "metadata.json"
    if metadata_path.exists():
        metadata = read_json(metadata_path, error=DemonstrationFormatError)
        declared = metadata.get("total_episodes") if isinstance(metadata, dict) else None
        if type(declared) is not int or declared != episodes:
            raise DemonstrationFormatError(
                f"local Minari dataset {dataset_id!r}: metadata.json's total_episodes is "
                f"{declared!r} but its data holds {episodes} episodes"
            )


def _declared_bytes(path: Path, dataset_id: str) -> tuple[int, int]:
    """The bytes the numeric datasets of one HDF5 file declare (shapes times item sizes), and
    its number of top-level groups (Minari's episodes)."""
    import h5py

    sizes: list[int] = []

    def visit(name: str, item: Any) -> None:
        if not isinstance(item, h5py.Dataset):
            return
        if item.dtype.kind not in "biuf":
            raise DemonstrationFormatError(
                f"local Minari dataset {dataset_id!r} holds {item.dtype} data in {name}; only "
                "numeric arrays convert to Demonstrations"
            )
        sizes.append(int(np.prod(item.shape, dtype=np.float64)) * item.dtype.itemsize)

    with h5py.File(path, "r") as file:
        file.visititems(visit)
        episodes = sum(isinstance(item, h5py.Group) for item in file.values())
    return sum(sizes), episodes
