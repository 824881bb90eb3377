"""Trajectories, datasets, rollouts, and the file format (with a fuzz test of the loader)."""

from __future__ import annotations

import io
import tempfile
import zipfile
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import apprenticeship as ap
from apprenticeship.data.demonstrations import OPTIONAL_KEYS, REQUIRED_KEYS

MEMBERS = REQUIRED_KEYS | OPTIONAL_KEYS


def sample_dataset() -> ap.Demonstrations:
    return ap.Demonstrations.from_trajectories(
        [
            ap.Trajectory(observations=[0, 1, 2], actions=[1, 1], rewards=[0.5, 1.0]),
            ap.Trajectory(observations=[3], actions=np.zeros(0, dtype=np.int64), rewards=[]),
            ap.Trajectory(
                observations=[2, 2], actions=[0], terminated=True, truncated=False, rewards=[2.0]
            ),
        ],
        metadata={"env": "test", "seed": 3},
    )


def test_dataset_indexing_and_layout() -> None:
    dataset = sample_dataset()
    assert len(dataset) == 3 and dataset.n_transitions == 3
    np.testing.assert_array_equal(dataset.lengths, [2, 0, 1])
    np.testing.assert_array_equal(dataset[0].observations, [0, 1, 2])
    np.testing.assert_array_equal(dataset[-1].observations, [2, 2])
    assert dataset[2].terminated and not dataset[2].truncated
    assert [len(t) for t in dataset] == [2, 0, 1]
    trajectory, time = dataset.observation_trajectory_index()
    np.testing.assert_array_equal(trajectory, [0, 0, 0, 1, 2, 2])
    np.testing.assert_array_equal(time, [0, 1, 2, 0, 0, 1])
    with pytest.raises(IndexError):
        dataset[3]


def test_save_load_round_trip(tmp_path: Path) -> None:
    dataset = sample_dataset()
    path = tmp_path / "demos.npz"
    dataset.save(path)
    loaded = ap.load_demonstrations(path)
    assert loaded == dataset
    assert loaded.metadata == {"env": "test", "seed": 3}
    assert loaded.rewards is not None


def test_rollout_round_trip_and_reproducibility(tmp_path: Path) -> None:
    mdp = ap.gridworld(size=8, macrocell_size=4)
    policy = ap.TabularPolicy.uniform(mdp.n_states, mdp.n_actions)
    first = ap.rollout(mdp, policy, 7, 12, np.random.default_rng(5))
    second = ap.rollout(mdp, policy, 7, 12, np.random.default_rng(5))
    assert first == second
    assert first.truncated.all() and not first.terminated.any()
    ap.save_demonstrations(first, tmp_path / "rollout.npz")
    assert ap.load_demonstrations(tmp_path / "rollout.npz") == first


def test_rollout_transitions_follow_the_model() -> None:
    mdp = ap.random_mdp(6, 2, 2, branching=3, seed=0)
    policy = ap.TabularPolicy.deterministic(np.zeros(6, dtype=np.int64), 2)
    demos = ap.rollout(mdp, policy, 3000, 10, np.random.default_rng(0))
    observations = demos.observations.reshape(3000, 11)
    counts = np.zeros((6, 6))
    np.add.at(counts, (observations[:, :-1].ravel(), observations[:, 1:].ravel()), 1)
    frequencies = counts / counts.sum(axis=1, keepdims=True)
    expected = mdp.transition_matrix(0).toarray()
    standard_error = np.sqrt(expected * (1 - expected) / counts.sum(axis=1, keepdims=True))
    assert (np.abs(frequencies - expected) <= 4.5 * standard_error + 1e-12).all()
    # Initial states follow D.
    first_states = np.bincount(observations[:, 0], minlength=6) / 3000
    assert (np.abs(first_states - mdp.initial) <= 4.5 * np.sqrt(mdp.initial / 3000) + 1e-12).all()


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"observations": [0, 1], "actions": [0, 1]}, "needs 3 observations"),
        ({"observations": ["a", "b"], "actions": [0]}, "integer or floating"),
        ({"observations": [0.0, np.nan], "actions": [0]}, "NaN"),
        ({"observations": [0, 1], "actions": [0], "rewards": [1.0, 2.0]}, "one per action"),
    ],
)
def test_trajectory_validation(kwargs: dict, message: str) -> None:  # type: ignore[type-arg]
    with pytest.raises(ap.DemonstrationFormatError, match=message):
        ap.Trajectory(**kwargs)


def test_dataset_validation() -> None:
    good = {
        "observations": np.array([0, 1, 2]),
        "actions": np.array([0, 1]),
        "offsets": np.array([0, 2]),
        "terminated": np.array([False]),
        "truncated": np.array([True]),
    }
    ap.Demonstrations(**good)
    for key, value, message in [
        ("offsets", np.array([0, 3]), "offsets must start at 0"),
        ("offsets", np.array([1, 2]), "offsets must start at 0"),
        ("offsets", np.array([0.0, 2.0]), "integer dtype"),
        ("observations", np.array([0, 1]), "need 3 observations"),
        ("terminated", np.array([0]), "bool array"),
        ("truncated", np.array([True, False]), "bool array"),
    ]:
        with pytest.raises(ap.DemonstrationFormatError, match=message):
            ap.Demonstrations(**{**good, key: value})


def test_malformed_files_raise_the_documented_error(tmp_path: Path) -> None:
    missing = tmp_path / "missing.npz"
    with pytest.raises(ap.DemonstrationFormatError, match="no demonstrations file"):
        ap.load_demonstrations(missing)
    not_zip = tmp_path / "text.npz"
    not_zip.write_text("hello")
    with pytest.raises(ap.DemonstrationFormatError, match="not a readable demonstrations file"):
        ap.load_demonstrations(not_zip)
    wrong_keys = tmp_path / "keys.npz"
    np.savez(wrong_keys, something=np.arange(3))
    with pytest.raises(ap.DemonstrationFormatError, match="missing"):
        ap.load_demonstrations(wrong_keys)
    pickled = tmp_path / "pickled.npz"
    arrays = _arrays_of(sample_dataset())
    arrays["observations"] = np.array([object()], dtype=object)
    np.savez(pickled, **arrays)
    with pytest.raises(ap.DemonstrationFormatError):
        ap.load_demonstrations(pickled)
    version = tmp_path / "version.npz"
    np.savez(version, **{**_arrays_of(sample_dataset()), "version": np.array(2)})
    with pytest.raises(ap.DemonstrationFormatError, match="unsupported format version 2"):
        ap.load_demonstrations(version)


def _saved_bytes(dataset: ap.Demonstrations) -> bytes:
    with tempfile.TemporaryDirectory() as folder:
        target = Path(folder) / "d.npz"
        dataset.save(target)
        return target.read_bytes()


def _arrays_of(dataset: ap.Demonstrations) -> dict[str, np.ndarray]:
    with np.load(io.BytesIO(_saved_bytes(dataset)), allow_pickle=False) as archive:
        return {key: archive[key] for key in archive.files}


VALID_BYTES = _saved_bytes(sample_dataset())


def _check_loader_on(payload: bytes, folder: Path) -> None:
    target = folder / "fuzz.npz"
    target.write_bytes(payload)
    try:
        loaded = ap.load_demonstrations(target)
    except ap.DemonstrationFormatError:
        return
    # Anything that loads must be a fully valid dataset (never garbage).
    assert isinstance(loaded, ap.Demonstrations)
    assert loaded.offsets[0] == 0 and loaded.offsets[-1] == loaded.n_transitions
    assert loaded.observations.shape[0] == loaded.n_transitions + len(loaded)


@settings(
    max_examples=150, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(cut=st.integers(min_value=0, max_value=len(VALID_BYTES) - 1))
def test_fuzz_truncated_files(tmp_path: Path, cut: int) -> None:
    _check_loader_on(VALID_BYTES[:cut], tmp_path)


@settings(
    max_examples=300, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(
    flips=st.lists(
        st.tuples(st.integers(min_value=0, max_value=len(VALID_BYTES) - 1), st.integers(1, 255)),
        min_size=1,
        max_size=8,
    )
)
def test_fuzz_corrupted_bytes(tmp_path: Path, flips: list[tuple[int, int]]) -> None:
    payload = bytearray(VALID_BYTES)
    for position, mask in flips:
        payload[position] ^= mask
    _check_loader_on(bytes(payload), tmp_path)


ARRAY_VALUES = st.one_of(
    st.just(np.array([0, 1, 2])),
    st.just(np.array([0.5, np.nan])),
    st.just(np.array(["x", "y"])),
    st.just(np.array([True, False])),
    st.just(np.array(3)),
    st.just(np.array([[0, 1], [2, 3]])),
    st.just(np.array([-1, 5])),
    st.just(np.array([], dtype=np.int64)),
    st.just(np.array("apprenticeship.demonstrations")),
    st.just(np.array([1 + 2j])),
)


@settings(
    max_examples=300, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(
    replacements=st.dictionaries(
        st.sampled_from(sorted(MEMBERS)),
        ARRAY_VALUES,
        min_size=1,
        max_size=4,
    ),
    drop=st.sets(
        st.sampled_from(["observations", "actions", "offsets", "terminated", "truncated"]),
        max_size=2,
    ),
)
def test_fuzz_wrong_typed_members(tmp_path: Path, replacements: dict, drop: set) -> None:  # type: ignore[type-arg]
    arrays = _arrays_of(sample_dataset())
    arrays.update(replacements)
    for key in drop:
        arrays.pop(key, None)
    buffer = io.BytesIO()
    np.savez(buffer, **arrays)
    _check_loader_on(buffer.getvalue(), tmp_path)


def test_non_npy_members_are_refused(tmp_path: Path) -> None:
    target = tmp_path / "extra.npz"
    with zipfile.ZipFile(target, "w") as archive:
        archive.writestr("payload.pkl", b"\x80\x04K\x01.")
    with pytest.raises(ap.DemonstrationFormatError, match="unexpected member"):
        ap.load_demonstrations(target)
