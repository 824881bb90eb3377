"""A local Minari dataset runs no code.

Its spaces and arrays are read here, never rebuilt from the environment specification it stores; the
directory reader refuses malformed metadata.
"""

from __future__ import annotations

import io
import json
import os
import warnings
import zipfile
from pathlib import Path

import numpy as np
import pytest

import apprenticeship as ap

pytest.importorskip("minari")
pytest.importorskip("h5py")

from apprenticeship.cli import main
from apprenticeship.data.interop import load_minari, save_minari
from apprenticeship.experiments.learn_gym import load_demonstrations_file

DATASET = "trust/lake-v0"


@pytest.fixture
def dataset(tmp_path: Path) -> Path:
    states, actions = np.array([0, 4, 8, 9, 13, 14, 15]), np.array([1, 1, 2, 1, 2, 2])
    trajectories = [ap.Trajectory(states, actions, rewards=np.array([0, 0, 0, 0, 0, 1.0]),
                                  terminated=True)]  # fmt: skip
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # Minari's advice to name an author
        return save_minari(ap.Demonstrations.from_trajectories(trajectories * 3), DATASET,
                           env="FrozenLake-v1", root=tmp_path / "root")  # fmt: skip


def plant_payload(directory: Path, marker: Path) -> None:
    """A dataset whose environment's entry point is ``subprocess.run(["touch", marker])``.

    It drops its observation space, so that a reader rebuilding the environment calls it.
    """
    path = directory / "data" / "metadata.json"
    metadata = json.loads(path.read_text())
    for key in ("env_spec", "eval_env_spec"):
        spec = json.loads(metadata[key])
        spec["entry_point"] = "subprocess:run"
        spec["kwargs"] = {"args": ["touch", str(marker)]}
        metadata[key] = json.dumps(spec)
    del metadata["observation_space"]
    path.write_text(json.dumps(metadata))


def test_the_planted_entry_point_is_never_called_by_load_minari(
    dataset: Path, tmp_path: Path
) -> None:
    marker = tmp_path / "M"
    plant_payload(dataset, marker)
    with pytest.raises(ap.DemonstrationFormatError, match="has no observation_space"):
        load_minari(DATASET, root=tmp_path / "root")
    assert not marker.exists()


def test_the_planted_entry_point_is_never_called_by_learn(
    dataset: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    pytest.importorskip("stable_baselines3")
    marker = tmp_path / "M"
    plant_payload(dataset, marker)
    with pytest.raises(SystemExit) as stopped:
        main(["learn", "--env", "FrozenLake-v1", "--demos", str(dataset), "--features", "onehot",
              "--inner", "dqn", "--timesteps", "64", "--max-iterations", "1"])  # fmt: skip
    assert stopped.value.code == 2
    assert "observation_space" in capsys.readouterr().err
    assert not marker.exists()


def test_the_environment_specification_is_not_read_at_all(dataset: Path, tmp_path: Path) -> None:
    # With its spaces intact the dataset loads although its specification names the payload.
    marker = tmp_path / "M"
    plant_payload(dataset, marker)
    path = dataset / "data" / "metadata.json"
    metadata = json.loads(path.read_text())
    metadata["observation_space"] = metadata["action_space"]
    path.write_text(json.dumps(metadata))
    loaded = load_minari(DATASET, root=tmp_path / "root")
    assert loaded.n_transitions == 18 and loaded.terminated.all()
    np.testing.assert_array_equal(loaded[0].observations, [0, 4, 8, 9, 13, 14, 15])
    assert not marker.exists()


@pytest.mark.parametrize("space", [{"type": "Dict", "spaces": {}}, {"type": "Tuple"}, "[1]"])
def test_non_array_spaces_are_refused(dataset: Path, tmp_path: Path, space: object) -> None:
    path = dataset / "data" / "metadata.json"
    metadata = json.loads(path.read_text())
    metadata["action_space"] = space if isinstance(space, str) else json.dumps(space)
    path.write_text(json.dumps(metadata))
    with pytest.raises(ap.DemonstrationFormatError, match="action_space"):
        load_minari(DATASET, root=tmp_path / "root")


def test_deep_metadata_is_a_format_error(dataset: Path) -> None:
    (dataset / "data" / "metadata.json").write_text("[" * 100_000 + "]" * 100_000)
    with pytest.raises(ap.DemonstrationFormatError, match=r"RecursionError|deeper"):
        load_demonstrations_file(dataset)


def test_a_dataset_id_of_sixty_parts_is_a_format_error(dataset: Path) -> None:
    path = dataset / "data" / "metadata.json"
    metadata = json.loads(path.read_text())
    metadata["dataset_id"] = "/".join(["a"] * 59 + ["b-v0"])
    path.write_text(json.dumps(metadata))
    with pytest.raises(ap.DemonstrationFormatError, match="not a Minari dataset id"):
        load_demonstrations_file(dataset)
    with pytest.raises(ap.DemonstrationFormatError, match="not a Minari dataset id"):
        load_minari("../../etc-v0")


def test_a_zip_member_name_that_is_not_utf8_is_a_format_error(tmp_path: Path) -> None:
    buffer = io.BytesIO()
    with zipfile.ZipFile(buffer, "w") as archive:
        archive.writestr("obs.npy", b"x")
    data = buffer.getvalue()
    # Set the UTF-8 flag (bit 11) on the member and give it an invalid UTF-8 name of the same
    # length, in the local header and in the central directory.
    data = data.replace(b"obs.npy", b"\xff\xfe\xfd.npy")
    central = data.rfind(b"PK\x01\x02")
    local = data.find(b"PK\x03\x04")
    flags = bytearray(data)
    for offset in (local + 6, central + 8):
        flags[offset] |= 0x08
        flags[offset + 1] |= 0x08  # bit 11 of the little-endian flag word
    path = tmp_path / "bad.npz"
    path.write_bytes(bytes(flags))
    with pytest.raises(ap.DemonstrationFormatError):
        load_demonstrations_file(path)
    with pytest.raises(ap.DemonstrationFormatError):
        ap.load_demonstrations(path)


def test_a_fifo_in_place_of_the_hdf5_file_is_refused_without_blocking(dataset: Path) -> None:
    if not hasattr(os, "mkfifo"):
        pytest.skip("no FIFOs here")
    data = dataset / "data" / "main_data.hdf5"
    data.unlink()
    os.mkfifo(data)
    with pytest.raises(ap.DemonstrationFormatError, match="not a regular file"):
        load_minari(DATASET, root=dataset.parent.parent)


def test_an_array_larger_than_its_stored_bytes_is_refused_before_reading(dataset: Path) -> None:
    """A header that declares more rows than the file holds would read as fill values."""
    import h5py

    path = dataset / "data" / "main_data.hdf5"
    with h5py.File(path, "a") as file:
        episode = file["episode_0"]
        del episode["rewards"]
        # declared, never written: 64 MiB of fill values from a file of kilobytes
        episode.create_dataset("rewards", shape=(2**23,), dtype="f8")
    assert path.stat().st_size < 2**20
    with pytest.raises(ap.DemonstrationFormatError, match=r"declares 67,108,864 bytes but the "
                       r"file stores 0 of them; the file is truncated or damaged"):  # fmt: skip
        load_minari(DATASET, root=dataset.parents[1])
    # a genuine file (every array written in full) still reads
    with h5py.File(path, "a") as file:
        del file["episode_0"]["rewards"]
        file["episode_0"].create_dataset("rewards", data=np.array([0, 0, 0, 0, 0, 1.0]))
    assert len(load_minari(DATASET, root=dataset.parents[1])) == 3
