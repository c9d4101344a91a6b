"""Tests of texture.selection: Bhattacharyya ranking of features and pairs, forward selection.

Expected distances come from the closed forms written out here with plain numpy (thesis eq.
5.2 with np.linalg.inv and np.linalg.det, and its 1-D special case), not from texture.
"""

from __future__ import annotations

from itertools import combinations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from texture.selection import forward_select, rank_pairs, rank_singles


def bd_1d(a: np.ndarray, b: np.ndarray) -> float:
    """BD of two 1-D Gaussians: (m1-m2)^2 / (4 (v1+v2)) + 1/2 ln((v1+v2) / (2 sqrt(v1 v2)))."""
    v1, v2 = a.var(ddof=1), b.var(ddof=1)
    return float(
        (a.mean() - b.mean()) ** 2 / (4 * (v1 + v2))
        + 0.5 * np.log((v1 + v2) / (2 * np.sqrt(v1 * v2)))
    )


def bd_gauss(A: np.ndarray, B: np.ndarray) -> float:
    """BD of two multivariate Gaussians fitted to samples A, B (n, k) by eq. 5.2."""
    S1 = np.atleast_2d(np.cov(A, rowvar=False))
    S2 = np.atleast_2d(np.cov(B, rowvar=False))
    S = (S1 + S2) / 2
    d = A.mean(axis=0) - B.mean(axis=0)
    mahal = d @ np.linalg.inv(S) @ d
    return float(
        mahal / 8 + 0.5 * np.log(np.linalg.det(S) / np.sqrt(np.linalg.det(S1) * np.linalg.det(S2)))
    )


def subset_bd(X: np.ndarray, y: np.ndarray, subset) -> float:
    """Smallest BD over the pairs of classes, on the columns ``subset``."""
    cols = list(subset)
    classes = range(int(y.max()) + 1)
    return min(
        bd_gauss(X[y == a][:, cols], X[y == b][:, cols]) for a, b in combinations(classes, 2)
    )


def gaussian_classes(seed: int, d: int, n_classes: int, n_per_class: int = 40):
    """Correlated Gaussian classes with different means and covariances."""
    rng = np.random.default_rng(seed)
    X, y = [], []
    for c in range(n_classes):
        # a well-conditioned mixing (rotation times scales 0.5..2): the closed form and the
        # brute force agree to 1e-9 only away from singular covariances
        q, _ = np.linalg.qr(rng.normal(size=(d, d)))
        mixing = q * rng.uniform(0.5, 2.0, d)
        X.append(rng.normal(size=(n_per_class, d)) @ mixing + rng.normal(0, 1.5, d))
        y.append(np.full(n_per_class, c))
    return np.vstack(X), np.concatenate(y)


# --- rank_singles ------------------------------------------------------------------------------


def test_rank_singles_informative_first_ordered_by_closed_form():
    rng = np.random.default_rng(1)
    n, d = 50, 6
    y = np.repeat([0, 1], n)
    scale = rng.uniform(0.5, 3.0, d)
    X = rng.normal(size=(2 * n, d)) * scale
    X[:, :4] += 0.2 * np.arange(1, 5) * scale[:4] * y[:, None]  # weakly informative
    X[:, 4] += 4.0 * scale[4] * y  # strongly informative
    X[y == 1, 5] *= 2.0  # same mean, other spread: only the log term separates
    expected = np.array([bd_1d(X[y == 0, f], X[y == 1, f]) for f in range(d)])

    ranked = rank_singles(X, y)
    assert ranked[0].features == (4,)
    assert [r.features for r in ranked] == [(int(f),) for f in np.argsort(-expected)]
    np.testing.assert_allclose([r.bd for r in ranked], np.sort(expected)[::-1], rtol=1e-10)
    assert not any(r.regularised for r in ranked)


def test_rank_singles_three_classes_scores_the_worst_pair():
    rng = np.random.default_rng(2)
    y = np.repeat([0, 1, 2], 30)
    noise = rng.normal(size=(90, 2))
    # Feature 0 sets class 0 far from classes 1 and 2, which it does not tell apart;
    # feature 1 puts the three classes at 0, 2, 4: moderate for every pair.
    X = noise + np.column_stack([np.where(y == 0, 0.0, 10.0) + 0.3 * (y == 2), 2.0 * y])
    ranked = rank_singles(X, y)
    assert [r.features for r in ranked] == [(1,), (0,)]
    pairs = list(combinations(range(3), 2))
    for r in ranked:
        f = r.features[0]
        expected = min(bd_1d(X[y == a, f], X[y == b, f]) for a, b in pairs)
        assert r.bd == pytest.approx(expected, rel=1e-10)
    assert ranked[1].bd == pytest.approx(bd_1d(X[y == 1, 0], X[y == 2, 0]), rel=1e-10)


def test_rank_singles_equal_distances_keep_feature_order():
    rng = np.random.default_rng(3)
    y = np.repeat([0, 1], 20)
    X = rng.normal(size=(40, 3))
    X[:, 0] += 3.0 * y
    X[:, 2] = X[:, 0]  # an exact copy: the same distance
    ranked = rank_singles(X, y)
    assert [r.features for r in ranked] == [(0,), (2,), (1,)]
    assert ranked[0].bd == ranked[1].bd


def test_rank_singles_constant_features_are_finite_and_flagged():
    rng = np.random.default_rng(4)
    y = np.repeat([0, 1], 20)
    X = np.column_stack(
        [
            rng.normal(size=40) + 2.0 * y,  # informative, ordinary
            np.full(40, 3.0),  # the same constant in both classes
            y.astype(float),  # constant within each class, different between them
        ]
    )
    ranked = {r.features[0]: r for r in rank_singles(X, y)}
    assert ranked[1].bd == 0.0
    assert ranked[1].regularised is True
    assert ranked[2].regularised is True
    assert np.isfinite(ranked[2].bd)
    assert ranked[2].bd > ranked[0].bd  # classes that really differ stay far apart
    assert ranked[0].regularised is False
    assert ranked[0].bd == pytest.approx(bd_1d(X[y == 0, 0], X[y == 1, 0]), rel=1e-10)


# --- rank_pairs --------------------------------------------------------------------------------


@pytest.mark.parametrize(("d", "n_classes"), [(2, 2), (5, 2), (4, 3)])
def test_rank_pairs_every_pair_by_closed_form(d, n_classes):
    X, y = gaussian_classes(seed=d, d=d, n_classes=n_classes)
    ranked = rank_pairs(X, y)
    assert len(ranked) == d * (d - 1) // 2
    assert sorted(r.features for r in ranked) == list(combinations(range(d), 2))
    bds = [r.bd for r in ranked]
    assert bds == sorted(bds, reverse=True)
    for r in ranked:
        assert r.bd == pytest.approx(subset_bd(X, y, r.features), rel=1e-9)


def test_rank_pairs_of_a_single_feature_is_empty():
    # d (d - 1) / 2 = 0 pairs for d = 1.
    X = np.arange(10.0)[:, None]
    y = np.repeat([0, 1], 5)
    assert rank_pairs(X, y) == []


# --- forward_select ----------------------------------------------------------------------------


def check_forward_steps(X, y, steps, start=()):
    """Each step adds the candidate with the largest brute-force BD, and reports that BD."""
    chosen = list(start)
    for step in steps:
        candidates = [f for f in range(X.shape[1]) if f not in chosen]
        scores = [subset_bd(X, y, [*chosen, f]) for f in candidates]
        best = int(np.argmax(scores))
        chosen.append(candidates[best])
        assert step.features == tuple(chosen)
        assert step.bd == pytest.approx(scores[best], rel=1e-9)
        assert step.regularised is False


def test_forward_select_starts_with_the_best_single_feature():
    X, y = gaussian_classes(seed=10, d=5, n_classes=2)
    steps = forward_select(X, y, 3)
    assert [len(s.features) for s in steps] == [1, 2, 3]
    best_single = max(range(5), key=lambda f: bd_1d(X[y == 0, f], X[y == 1, f]))
    assert steps[0].features == (best_single,)
    assert steps[0].bd == pytest.approx(bd_1d(X[y == 0, best_single], X[y == 1, best_single]))
    check_forward_steps(X, y, steps)


@settings(max_examples=25, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    d=st.integers(2, 5),
    n_classes=st.integers(2, 3),
    max_features=st.integers(1, 5),
)
def test_forward_select_each_step_is_the_brute_force_best(seed, d, n_classes, max_features):
    X, y = gaussian_classes(seed, d, n_classes, n_per_class=25)
    steps = forward_select(X, y, max_features)
    assert len(steps) == min(max_features, d)
    check_forward_steps(X, y, steps)


def test_forward_select_clips_max_features_to_the_number_of_features():
    X, y = gaussian_classes(seed=11, d=3, n_classes=2)
    steps = forward_select(X, y, 10)
    assert [len(s.features) for s in steps] == [1, 2, 3]
    assert sorted(steps[-1].features) == [0, 1, 2]
    check_forward_steps(X, y, steps)


def test_forward_select_grows_from_the_start_features():
    X, y = gaussian_classes(seed=12, d=5, n_classes=2)
    steps = forward_select(X, y, 4, start=(3, 1))
    assert [len(s.features) for s in steps] == [3, 4]
    assert all(s.features[:2] == (3, 1) for s in steps)
    check_forward_steps(X, y, steps, start=(3, 1))
    assert forward_select(X, y, 2, start=(3, 1)) == []
