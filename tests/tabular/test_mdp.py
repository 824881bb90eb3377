"""TabularMDP construction, conversion and every validation error."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp

import apprenticeship as ap


def two_state_dense() -> np.ndarray:
    return np.array([[[0.9, 0.1], [0.0, 1.0]], [[0.5, 0.5], [1.0, 0.0]]])


def test_dense_sequence_and_stacked_inputs_give_the_same_model() -> None:
    dense = two_state_dense()
    from_dense = ap.TabularMDP(dense, np.eye(2), [0.5, 0.5], 0.9)
    from_sequence = ap.TabularMDP([sp.csr_matrix(m) for m in dense], np.eye(2), [0.5, 0.5], 0.9)
    stacked = sp.csr_matrix(dense.transpose(1, 0, 2).reshape(4, 2))
    from_stacked = ap.TabularMDP(stacked, np.eye(2), [0.5, 0.5], 0.9)
    for mdp in (from_dense, from_sequence, from_stacked):
        assert (mdp.n_states, mdp.n_actions, mdp.n_features) == (2, 2, 2)
        for action in range(2):
            np.testing.assert_array_equal(mdp.transition_matrix(action).toarray(), dense[action])
    # Row s * A + a of the stacked matrix is P(. | s, a).
    np.testing.assert_array_equal(from_dense.transitions.toarray()[1], dense[1, 0])


def test_rows_within_tolerance_are_rescaled_exactly() -> None:
    dense = two_state_dense()
    dense[0, 0] = [0.9 + 4e-7, 0.1]
    mdp = ap.TabularMDP(dense, np.eye(2), [0.5, 0.5], 0.9)
    np.testing.assert_allclose(np.asarray(mdp.transitions.sum(axis=1)).ravel(), 1.0, atol=1e-15)


def test_memory_report_counts_sparse_storage() -> None:
    mdp = ap.gridworld(size=16, macrocell_size=4)
    report = mdp.memory_report()
    P = mdp.transitions
    assert report["transitions"] == P.data.nbytes + P.indices.nbytes + P.indptr.nbytes
    assert mdp.nbytes == sum(report.values())
    assert "MiB" in repr(mdp)


@pytest.mark.parametrize(
    ("mutate", "message"),
    [
        (lambda P, F, D, g: (P[:, :, :1], F, D, g), "shape"),
        (lambda P, F, D, g: (P[0], F, D, g), r"\(A, S, S\)"),
        (lambda P, F, D, g: (np.where(P == 0.9, np.nan, P), F, D, g), "NaN"),
        (lambda P, F, D, g: (np.where(P == 0.9, np.inf, P), F, D, g), "NaN or infinite"),
        (lambda P, F, D, g: (np.where(P == 0.1, -0.1, P), F, D, g), "negative"),
        (lambda P, F, D, g: (P * 0.5, F, D, g), "do not sum to 1"),
        (
            lambda P, F, D, g: (np.where(P > 0, 0, P) + np.eye(2)[None] * [[[1], [0]]], F, D, g),
            "no outgoing",
        ),
        (lambda P, F, D, g: (P, F, D, 1.0), r"gamma must lie in \[0, 1\)"),
        (lambda P, F, D, g: (P, F, D, -0.1), r"gamma must lie in \[0, 1\)"),
        (lambda P, F, D, g: (P, F, D, float("nan")), "gamma"),
        (lambda P, F, D, g: (P, F, [0.7, 0.7], g), "initial distribution D must sum to 1"),
        (lambda P, F, D, g: (P, F, [1.5, -0.5], g), "negative"),
        (lambda P, F, D, g: (P, F, [1.0], g), "length 2"),
        (lambda P, F, D, g: (P, F, [np.nan, 1.0], g), "NaN"),
        (lambda P, F, D, g: (P, F * 2.0, D, g), r"\[0, 1\].*normalize_features"),
        (lambda P, F, D, g: (P, F - 0.5, D, g), r"\[0, 1\].*normalize_features"),
        (
            lambda P, F, D, g: (P, np.ones((2, 2)), D, g),
            r"\|\|phi\(s\)\|\|_2 <= 1.*normalize_features",
        ),
        (lambda P, F, D, g: (P, np.ones((3, 2)) / 2, D, g), "features have 3 rows"),
        (lambda P, F, D, g: (P, np.ones(2) / 2, D, g), r"shape \(S, k\)"),
        (lambda P, F, D, g: (P, np.array([[np.nan, 0], [0, 1]]), D, g), "features contains NaN"),
    ],
)
def test_validation_errors_name_the_problem(mutate, message) -> None:  # type: ignore[no-untyped-def]
    args = mutate(two_state_dense(), np.eye(2), np.array([0.5, 0.5]), 0.9)
    with pytest.raises(ValueError, match=message):
        ap.TabularMDP(*args)


def test_non_stochastic_error_names_state_and_action() -> None:
    dense = two_state_dense()
    dense[1, 0] = [0.3, 0.3]
    with pytest.raises(ValueError, match=r"state 0, action 1"):
        ap.TabularMDP(dense, np.eye(2), [0.5, 0.5], 0.9)


def test_negative_error_names_state_action_and_next_state() -> None:
    dense = two_state_dense()
    dense[0, 1] = [1.2, -0.2]
    with pytest.raises(ValueError, match=r"state 1, action 0, next state 1"):
        ap.TabularMDP(dense, np.eye(2), [0.5, 0.5], 0.9)


def test_sparse_input_errors() -> None:
    with pytest.raises(ValueError, match=r"\(S \* A, S\)"):
        ap.TabularMDP(sp.csr_matrix(np.ones((3, 2)) / 2), np.eye(2), [0.5, 0.5], 0.9)
    with pytest.raises(ValueError, match="square"):
        ap.TabularMDP(
            [sp.identity(2), sp.csr_matrix(np.ones((2, 3)) / 3)], np.eye(2), [0.5, 0.5], 0.9
        )
    sparse_features = sp.csr_matrix(np.array([[2.0, 0.0], [0.0, 1.0]]))
    with pytest.raises(ValueError, match="normalize_features"):
        ap.TabularMDP(two_state_dense(), sparse_features, [0.5, 0.5], 0.9)


def test_validation_stays_sparse_on_a_large_model() -> None:
    # 262,144 states: a single dense S x S float64 temporary would need 512 GiB, so finishing
    # at all shows validation is O(nnz).
    mdp = ap.gridworld(size=512, macrocell_size=64)
    assert mdp.n_states == 262_144
    assert mdp.transitions.nnz < 20 * mdp.n_states


def test_normalize_features_brings_features_into_range(rng: np.random.Generator) -> None:
    raw = rng.normal(size=(30, 5)) * 10
    normalised = ap.normalize_features(raw)
    assert normalised.min() >= 0 and normalised.max() <= 1
    assert np.linalg.norm(normalised, axis=1).max() <= 1 + 1e-12
    # Affine per column and one common scale: the columns stay perfectly correlated.
    for column in range(5):
        assert np.corrcoef(raw[:, column], normalised[:, column])[0, 1] == pytest.approx(1.0)
    ap.TabularMDP(np.ones((2, 30, 30)) / 30, normalised, np.ones(30) / 30, 0.9)
    sparse = ap.normalize_features(sp.csr_matrix(np.abs(raw)))
    assert sp.issparse(sparse)
    assert np.sqrt(np.asarray(sparse.multiply(sparse).sum(axis=1))).max() <= 1 + 1e-12


def test_reward_resolution_and_ambiguity() -> None:
    mdp = ap.random_mdp(4, 2, 4, seed=0)
    with pytest.raises(ValueError, match=r"ap.StateRewards\(r\) or ap.FeatureWeights\(w\)"):
        mdp.state_rewards(np.ones(4))
    weights = np.array([0.1, 0.2, 0.3, 0.4])
    np.testing.assert_allclose(
        mdp.state_rewards(ap.FeatureWeights(weights)), mdp.features @ weights
    )
    np.testing.assert_array_equal(mdp.state_rewards(ap.StateRewards(weights)), weights)
    one_hot = ap.TabularMDP(np.ones((2, 3, 3)) / 3, np.eye(3), np.ones(3) / 3, 0.5)
    np.testing.assert_array_equal(one_hot.state_rewards([1.0, 2.0, 3.0]), [1.0, 2.0, 3.0])
    with pytest.raises(ValueError, match="length 3 or feature weights of length 3, got length 2"):
        one_hot.state_rewards([1.0, 2.0])
