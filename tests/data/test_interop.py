"""Demonstrations in other libraries' layouts: imitation's ``.npz`` and Minari datasets."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import apprenticeship as ap
from apprenticeship.data.interop import load_imitation_npz, save_imitation_npz


def sample_dataset() -> ap.Demonstrations:
    return ap.Demonstrations.from_trajectories(
        [
            ap.Trajectory(observations=[0, 1, 2], actions=[1, 1], rewards=[0.5, 1.0]),
            ap.Trajectory(observations=[3], actions=np.zeros(0, dtype=np.int64), rewards=[]),
            ap.Trajectory(
                observations=[2, 2], actions=[0], terminated=True, truncated=False, rewards=[2.0]
            ),
        ],
    )


def test_imitation_npz_round_trip_and_layout(tmp_path: Path) -> None:
    dataset = sample_dataset()
    path = tmp_path / "imitation.npz"
    save_imitation_npz(dataset, path)
    with np.load(path, allow_pickle=False) as archive:
        assert sorted(archive.files) == ["acts", "indices", "infos", "obs", "rews", "terminal"]
        np.testing.assert_array_equal(archive["indices"], [2, 2])  # cumulative lengths 2, 0, 1
    loaded = load_imitation_npz(path)
    np.testing.assert_array_equal(loaded.offsets, dataset.offsets)
    np.testing.assert_array_equal(loaded.observations, dataset.observations)
    np.testing.assert_array_equal(loaded.terminated, dataset.terminated)
    np.testing.assert_array_equal(loaded.truncated, ~dataset.terminated)
    # A file with a pickled `infos` member still loads (infos are skipped, never unpickled).
    arrays = {
        "obs": np.arange(3),
        "acts": np.zeros(2, dtype=int),
        "terminal": np.array([True]),
        "indices": np.zeros(0, dtype=np.int64),
        "infos": np.array([{}, {}], dtype=object),
    }
    with_infos = tmp_path / "infos.npz"
    np.savez(with_infos, **arrays)
    assert len(load_imitation_npz(with_infos)) == 1
    np.savez(tmp_path / "bad.npz", obs=np.arange(3))
    with pytest.raises(ap.DemonstrationFormatError, match="missing"):
        load_imitation_npz(tmp_path / "bad.npz")


@pytest.mark.parametrize("environment", ["CartPole-v1", "FrozenLake-v1"])
def test_minari_round_trip(tmp_path: Path, environment: str) -> None:
    pytest.importorskip("minari")
    gymnasium = pytest.importorskip("gymnasium")
    from apprenticeship.data.interop import load_minari, save_minari
    from apprenticeship.envs.rollouts import record_demonstrations

    env = gymnasium.make(environment)
    rng = np.random.default_rng(0)
    demos = record_demonstrations(
        env, lambda _: int(rng.integers(env.action_space.n)), 4, seed=0, max_steps=30
    )
    assert demos.truncated.any() or demos.terminated.all()
    directory = save_minari(demos, "test/round-trip-v0", env=environment, root=tmp_path)
    assert directory.is_relative_to(tmp_path)
    loaded = load_minari("test/round-trip-v0", root=tmp_path)
    assert loaded == demos
    np.testing.assert_array_equal(loaded.terminated, demos.terminated)
    np.testing.assert_array_equal(loaded.truncated, demos.truncated)


def test_minari_missing_dataset_is_a_clear_error(tmp_path: Path) -> None:
    pytest.importorskip("minari")
    from apprenticeship.data.interop import load_minari

    with pytest.raises(ap.DemonstrationFormatError, match="no local Minari dataset"):
        load_minari("nothing/here-v0", root=tmp_path)


def test_a_hand_written_imitation_file_reads_as_its_trajectories(tmp_path: Path) -> None:
    # Written by hand in imitation's layout: two trajectories of 2 and 1 actions, the second
    # terminal; `indices` holds the cumulative action count of every trajectory but the last.
    path = tmp_path / "by_hand.npz"
    np.savez(
        path,
        obs=np.array([[0.0, 1.0], [0.5, 1.5], [1.0, 2.0], [9.0, 9.0], [8.0, 8.0]]),
        acts=np.array([1, 0, 2]),
        terminal=np.array([False, True]),
        indices=np.array([2]),
        rews=np.array([1.0, 2.0, 3.0]),
    )
    loaded = load_imitation_npz(path)
    assert len(loaded) == 2
    first, second = loaded
    np.testing.assert_array_equal(first.observations, [[0.0, 1.0], [0.5, 1.5], [1.0, 2.0]])
    np.testing.assert_array_equal(first.actions, [1, 0])
    np.testing.assert_array_equal(second.observations, [[9.0, 9.0], [8.0, 8.0]])
    np.testing.assert_array_equal(second.actions, [2])
    assert (first.terminated, first.truncated) == (False, True)
    assert (second.terminated, second.truncated) == (True, False)
    np.testing.assert_array_equal(second.rewards, [3.0])


def test_saving_and_loading_keeps_every_array(tmp_path: Path) -> None:
    dataset = sample_dataset()
    path = tmp_path / "round_trip.npz"
    save_imitation_npz(dataset, path)
    loaded = load_imitation_npz(path)
    np.testing.assert_array_equal(loaded.actions, dataset.actions)
    np.testing.assert_array_equal(loaded.rewards, dataset.rewards)
    assert loaded.lengths.tolist() == [2, 0, 1]
    # Without rewards, no `rews` member is written and none comes back.
    bare = ap.Demonstrations.from_trajectories([ap.Trajectory([0, 1], [0])])
    save_imitation_npz(bare, path)
    with np.load(path, allow_pickle=False) as archive:
        assert "rews" not in archive.files
    assert load_imitation_npz(path).rewards is None


def test_malformed_imitation_files_are_refused(tmp_path: Path) -> None:
    base = {"obs": np.arange(3), "acts": np.zeros(2, dtype=int), "terminal": np.array([True])}
    np.savez(tmp_path / "float_indices.npz", indices=np.array([0.5]), **base)
    with pytest.raises(ap.DemonstrationFormatError, match="indices must be a 1-D integer array"):
        load_imitation_npz(tmp_path / "float_indices.npz")
    np.savez(
        tmp_path / "int_terminal.npz",
        obs=base["obs"],
        acts=base["acts"],
        terminal=np.array([1]),
        indices=np.zeros(0, dtype=np.int64),
    )
    with pytest.raises(ap.DemonstrationFormatError, match="terminal must be a bool array"):
        load_imitation_npz(tmp_path / "int_terminal.npz")
    with pytest.raises(ap.DemonstrationFormatError, match="no demonstrations file"):
        load_imitation_npz(tmp_path / "absent.npz")


def test_infos_are_what_imitation_reads_and_our_reader_never_loads_them(tmp_path: Path) -> None:
    # imitation's reader splits `infos` at `indices` next to `acts` and its Trajectory wants
    # one dict per action; rollout_stats calls infos[-1].get(...).
    dataset = sample_dataset()
    path = tmp_path / "imitation.npz"
    save_imitation_npz(dataset, path)
    with np.load(path, allow_pickle=True) as archive:  # our own file: the test may unpickle
        infos = archive["infos"]
        pieces = np.split(infos, archive["indices"])
        acts = np.split(archive["acts"], archive["indices"])
    assert infos.dtype == object and len(infos) == dataset.n_transitions == 3
    assert all(info == {} for info in infos)
    assert [len(piece) for piece in pieces] == [len(act) for act in acts] == [2, 0, 1]
    with np.load(path, allow_pickle=False) as archive, pytest.raises(ValueError, match="pickle"):
        archive["infos"]  # the member is pickled: a pickle-free reader must skip it
    assert load_imitation_npz(path) == load_imitation_npz(path)
    np.testing.assert_array_equal(load_imitation_npz(path).actions, dataset.actions)
    # infos=False: a pickle-free file, read back the same, without the member.
    plain = tmp_path / "plain.npz"
    save_imitation_npz(dataset, plain, infos=False)
    with np.load(plain, allow_pickle=False) as archive:
        assert "infos" not in archive.files
    assert load_imitation_npz(plain) == load_imitation_npz(path)
    # Any other pickled member is still refused.
    np.savez(tmp_path / "evil.npz", obs=np.arange(2), acts=np.zeros(1, dtype=int),
             terminal=np.array([True]), indices=np.zeros(0, dtype=np.int64),
             rews=np.array([{}], dtype=object))  # fmt: skip
    with pytest.raises(ap.DemonstrationFormatError):
        load_imitation_npz(tmp_path / "evil.npz")


def test_demonstration_files_are_told_apart(tmp_path: Path) -> None:
    from apprenticeship.experiments.learn_gym import load_demonstrations_file

    dataset = sample_dataset()
    ours, theirs = tmp_path / "ours.npz", tmp_path / "theirs.npz"
    ap.save_demonstrations(dataset, ours)
    save_imitation_npz(dataset, theirs)
    assert load_demonstrations_file(ours) == dataset
    assert load_demonstrations_file(theirs) == load_imitation_npz(theirs)
    assert load_demonstrations_file(theirs, "imitation") == load_imitation_npz(theirs)
    with pytest.raises(ap.DemonstrationFormatError, match="dtype object"):
        load_demonstrations_file(theirs, "ours")
    np.savez(tmp_path / "other.npz", x=np.arange(3))
    with pytest.raises(ap.DemonstrationFormatError, match="--demos-format"):
        load_demonstrations_file(tmp_path / "other.npz")
    (tmp_path / "text.npz").write_text("hello")
    with pytest.raises(ap.DemonstrationFormatError, match="cannot read"):
        load_demonstrations_file(tmp_path / "text.npz")
    hugging_face = tmp_path / "hf"
    hugging_face.mkdir()
    (hugging_face / "dataset_info.json").write_text("{}")
    with pytest.raises(ap.DemonstrationFormatError, match="Hugging Face"):
        load_demonstrations_file(hugging_face)
    with pytest.raises(ap.DemonstrationFormatError, match="not a Minari"):
        load_demonstrations_file(tmp_path)
    with pytest.raises(ValueError, match="unknown demonstrations format"):
        load_demonstrations_file(ours, "pickle")


def test_a_minari_directory_is_detected(tmp_path: Path) -> None:
    pytest.importorskip("minari")
    from apprenticeship.data.interop import load_minari, save_minari
    from apprenticeship.experiments.learn_gym import load_demonstrations_file

    dataset = sample_dataset()
    demos = ap.Demonstrations.from_trajectories([t for t in dataset if len(t.actions)])
    directory = save_minari(demos, "test/detect-v0", env="FrozenLake-v1", root=tmp_path)
    expected = load_minari("test/detect-v0", root=tmp_path)
    assert load_demonstrations_file(directory) == expected
    assert load_demonstrations_file(directory, "minari") == expected
