"""Tests of texture.knn: leave-one-out, cross-validation and hold-out errors.

Expected values come from scikit-learn's own leave-one-out, from brute-force loops written here,
or from formulas worked out by hand; never from texture.knn itself.
"""

from __future__ import annotations

import math
import re

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from sklearn.model_selection import LeaveOneOut, StratifiedKFold, cross_val_score
from sklearn.neighbors import KNeighborsClassifier

from texture.errors import ParameterError
from texture.knn import Standardiser, cross_validate, holdout_error, loo_error

Z95 = 1.959963984540054  # two-sided 95 % quantile of the standard normal, 1.959964


def brute_force_loo(X: np.ndarray, y: np.ndarray, k: int) -> float:
    """LOO error of k-NN by a plain loop: drop only sample i, vote, ties to the lowest class."""
    X = X.reshape(len(X), -1)
    n_classes = int(y.max()) + 1
    wrong = 0
    for i in range(len(X)):
        distance = np.linalg.norm(X - X[i], axis=1)
        distance[i] = np.inf
        nearest = np.argsort(distance, kind="stable")[:k]
        votes = np.bincount(y[nearest], minlength=n_classes)
        wrong += int(np.argmax(votes) != y[i])
    return wrong / len(X)


def brute_force_1nn(X_train: np.ndarray, y_train: np.ndarray, X: np.ndarray) -> np.ndarray:
    """Label of the nearest training sample of every row of X (continuous data: no ties)."""
    distance = np.linalg.norm(X[:, None, :] - X_train[None, :, :], axis=2)
    return y_train[np.argmin(distance, axis=1)]


def sklearn_loo(X: np.ndarray, y: np.ndarray, k: int) -> float:
    scores = cross_val_score(KNeighborsClassifier(n_neighbors=k), X, y, cv=LeaveOneOut())
    return 1.0 - scores.mean()


# --- loo_error ---------------------------------------------------------------------------------


@pytest.mark.parametrize("n_classes", [2, 3])
@pytest.mark.parametrize("dim", [1, 2, 5])
@pytest.mark.parametrize("k", [1, 2, 3, 4, 5])
def test_loo_error_equals_sklearn_leave_one_out(k, dim, n_classes):
    rng = np.random.default_rng(100 * k + 10 * dim + n_classes)
    n = 24
    y = np.arange(n) % n_classes
    rng.shuffle(y)
    # Overlapping classes, so that the error is neither 0 nor 1 and the vote really matters.
    X = rng.normal(size=(n, dim)) + 0.8 * y[:, None]
    scores = cross_val_score(KNeighborsClassifier(n_neighbors=k), X, y, cv=LeaveOneOut())
    # Each LOO score is 0 or 1: compare the error count exactly (1 - mean(scores) may differ
    # from count / n in the last bit).
    expected = int(np.sum(scores == 0.0)) / n
    assert expected == pytest.approx(1.0 - scores.mean(), abs=1e-15)
    given_X = X[:, 0] if dim == 1 else X  # the 1-D form (n,) is accepted as well
    assert loo_error(given_X, y, k) == expected
    assert 0.0 < expected < 1.0


def test_loo_error_k2_vote_ties_go_to_the_lowest_class():
    # Worked by hand, each sample's two other samples both vote:
    #   x=0 (class 0): votes 1, 1 -> 1, wrong
    #   x=1 (class 1): votes 0, 1 -> tie -> class 0, wrong
    #   x=3 (class 1): votes 1 (nearer), 0 -> tie -> class 0, wrong
    # A nearest-neighbour tie break would give 2/3, a highest-class one 1/3.
    X = np.array([0.0, 1.0, 3.0])
    y = np.array([0, 1, 1])
    assert loo_error(X, y, 2) == 1.0
    assert sklearn_loo(X[:, None], y, 2) == 1.0


def test_loo_error_twin_samples_with_opposite_labels_are_always_wrong():
    # Every sample has an exact copy of the other class: at distance 0 it is the only nearest
    # neighbour once the sample itself is left out.
    rng = np.random.default_rng(3)
    points = rng.normal(size=(10, 2))
    X = np.repeat(points, 2, axis=0)
    y = np.tile([0, 1], 10)
    assert loo_error(X, y, 1) == 1.0


def duplicated_data(seed: int, n_points: int, dim: int, n_classes: int):
    """Distinct random points, each copied 1 to 4 times; all copies of a point share its label."""
    rng = np.random.default_rng(seed)
    points = rng.normal(size=(n_points, dim))
    labels = rng.integers(0, n_classes, n_points)
    labels[:n_classes] = np.arange(n_classes)  # every class present
    copies = rng.integers(1, 5, n_points)
    return np.repeat(points, copies, axis=0), np.repeat(labels, copies)


@pytest.mark.parametrize("k", [1, 2, 3, 4, 5])
def test_loo_error_with_duplicate_samples_equals_brute_force(k):
    X, y = duplicated_data(seed=k, n_points=15, dim=2, n_classes=2)
    assert len(np.unique(X, axis=0)) < len(X)
    assert loo_error(X, y, k) == brute_force_loo(X, y, k)


@settings(max_examples=40, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    n_points=st.integers(6, 14),
    dim=st.integers(1, 4),
    n_classes=st.integers(2, 3),
    k=st.integers(1, 5),
)
def test_loo_error_property_matches_brute_force(seed, n_points, dim, n_classes, k):
    X, y = duplicated_data(seed, n_points, dim, n_classes)
    assert loo_error(X, y, k) == brute_force_loo(X, y, k)


@pytest.mark.parametrize(
    ("X", "y"),
    [
        (np.zeros((5, 2)), np.zeros(4, dtype=int)),  # one label short
        (np.zeros((5, 2, 2)), np.zeros(5, dtype=int)),  # not a table of samples
    ],
)
def test_loo_error_rejects_mismatched_shapes(X, y):
    with pytest.raises(ValueError, match=re.escape(str(X.shape))):
        loo_error(X, y, 1)


@pytest.mark.parametrize("k", [0, 6])
def test_loo_error_rejects_k_outside_1_to_n_minus_1(k):
    X = np.arange(6.0)
    y = np.array([0, 0, 0, 1, 1, 1])
    with pytest.raises(ValueError, match=rf"k = {k} .* 6 samples"):
        loo_error(X, y, k)


@pytest.mark.parametrize("bad", [np.nan, np.inf])
def test_loo_error_rejects_non_finite_samples(bad):
    X = np.arange(6.0)
    X[2] = bad
    y = np.array([0, 0, 0, 1, 1, 1])
    with pytest.raises(ValueError, match="NaN or infinite"):
        loo_error(X, y, 1)


# --- Standardiser ------------------------------------------------------------------------------


def test_standardiser_constant_feature_keeps_scale_one():
    X = np.array([[1.0, 5.0], [3.0, 5.0], [5.0, 5.0]])
    scaler = Standardiser.fit(X)
    np.testing.assert_allclose(scaler.mean, [3.0, 5.0])
    np.testing.assert_allclose(scaler.scale, [math.sqrt(8 / 3), 1.0])
    out = scaler.apply(X)  # a RuntimeWarning (0 / 0) would fail the test
    r = math.sqrt(3 / 2)
    np.testing.assert_allclose(out, [[-r, 0.0], [0.0, 0.0], [r, 0.0]])


# --- cross_validate ----------------------------------------------------------------------------


class Recorder:
    """A feature selector that remembers what it was given and picks fixed columns."""

    def __init__(self, columns):
        self.columns = columns
        self.calls: list[tuple[np.ndarray, np.ndarray]] = []

    def __call__(self, X, y):
        self.calls.append((X.copy(), y.copy()))
        return [np.int64(c) for c in self.columns]


def image_copies(n_images: int = 40, copies: int = 8, dim: int = 3, seed: int = 7):
    """Every image's blocks are identical copies of one random point; image labels are random.

    The label says nothing about where the point is, so only a leak (a copy of the test block
    in the training folds) lets 1-NN classify it.
    """
    rng = np.random.default_rng(seed)
    points = rng.normal(size=(n_images, dim))
    labels = rng.permutation(np.arange(n_images) % 2)
    X = np.repeat(points, copies, axis=0)
    y = np.repeat(labels, copies)
    groups = np.repeat(np.arange(n_images), copies)
    return X, y, groups


def test_grouped_folds_keep_images_whole_and_stop_the_leak():
    X, y, groups = image_copies()
    spy = Recorder([0, 1, 2])
    grouped = cross_validate(X, y, groups, k=1, folds=5, seed=0, select=spy)
    assert grouped.grouped is True
    assert grouped.pooled.n == len(y)
    assert len(grouped.fold_errors) == 5
    # Every image lies wholly inside or wholly outside each training part: each distinct
    # (standardised) point appears 8 times, so none of its copies is in the test part.
    for Xtr, _ in spy.calls:
        _, counts = np.unique(Xtr, axis=0, return_counts=True)
        assert set(counts) == {8}
    assert sum(len(X) - len(Xtr) for Xtr, _ in spy.calls) == len(X)
    # Labels are random with respect to the points: grouped CV sees chance.
    assert 0.25 <= grouped.pooled.error <= 0.75

    spy_ungrouped = Recorder([0, 1, 2])
    leaky = cross_validate(X, y, None, k=1, folds=5, seed=0, select=spy_ungrouped)
    assert leaky.grouped is False
    assert leaky.pooled.error == 0.0  # every test block has a copy in its training part
    split = [
        counts
        for Xtr, _ in spy_ungrouped.calls
        for counts in np.unique(Xtr, axis=0, return_counts=True)[1]
    ]
    assert min(split) < 8


def test_fewer_images_than_folds_keeps_images_whole_with_fewer_folds():
    X, y, groups = image_copies(n_images=8, copies=8)  # 4 images per class
    assert min(len(np.unique(groups[y == c])) for c in (0, 1)) == 4
    result = cross_validate(X, y, groups, k=1, folds=10, seed=0)
    assert result.grouped is True and result.folds == 4
    assert len(result.fold_errors) == 4
    # an image bootstrap interval comes with grouped folds, and it contains the error
    low, high = result.image_ci
    assert low <= result.pooled.error <= high


def test_a_class_with_a_single_image_falls_back_to_ungrouped_folds():
    X, y, groups = image_copies(n_images=8, copies=8)
    groups = groups.copy()
    groups[y == 0] = groups[y == 0][0]  # every class-0 block from one photograph
    result = cross_validate(X, y, groups, k=1, folds=5, seed=0)
    assert result.grouped is False and result.image_ci is None
    # ungrouped folds split the images, so the copies leak and 1-NN is always right
    assert result.pooled.error == 0.0


def test_select_gets_the_training_part_standardised_and_its_choice_is_reported():
    rng = np.random.default_rng(11)
    n = 60
    y = np.arange(n) % 2
    X = rng.normal(size=(n, 8)) * [1.0, 50.0, 0.01, 7.0, 1.0, 1.0, 1.0, 1.0] + 10.0
    # Feature 0 separates the classes with a gap; the seven noise features hide it.
    X[:, 0] = rng.uniform(0.0, 1.0, n) + 2.0 * y
    spy = Recorder([0])
    result = cross_validate(X, y, k=1, folds=4, seed=3, select=spy)
    assert len(spy.calls) == 4
    for Xtr, ytr in spy.calls:
        np.testing.assert_allclose(Xtr.mean(axis=0), 0.0, atol=1e-12)
        np.testing.assert_allclose(Xtr.std(axis=0), 1.0, rtol=1e-12)
        assert len(Xtr) == len(ytr) == 45
    assert result.selected == ((0,), (0,), (0,), (0,))
    assert all(type(c) is int for fold in result.selected for c in fold)
    # The chosen column is the one classified on: on feature 0 alone the classes are apart.
    assert result.pooled.error == 0.0
    assert cross_validate(X, y, k=1, folds=4, seed=3).pooled.error > 0.0


def test_test_part_is_standardised_with_the_training_part_statistics():
    # Feature 1 holds a few huge outliers; whether they count towards the scale decides which
    # feature dominates the distance, so a scaler fitted on all data gives other predictions.
    rng = np.random.default_rng(5)
    n = 40
    y = np.arange(n) % 2
    X = np.column_stack([rng.normal(size=n) + 1.2 * y, rng.normal(size=n) + 1.2 * (1 - y)])
    X[[0, 1, 2, 3], 1] *= 40.0
    folds, seed = 4, 2
    result = cross_validate(X, y, k=1, folds=folds, seed=seed)

    def fold_errors(fit_on_train: bool) -> list[float]:
        errors = []
        for train, test in StratifiedKFold(folds, shuffle=True, random_state=seed).split(X, y):
            fit = X[train] if fit_on_train else X
            mean, std = fit.mean(axis=0), fit.std(axis=0)
            predicted = brute_force_1nn((X[train] - mean) / std, y[train], (X[test] - mean) / std)
            errors.append(float(np.mean(predicted != y[test])))
        return errors

    expected = fold_errors(fit_on_train=True)
    assert list(result.fold_errors) == expected
    assert fold_errors(fit_on_train=False) != expected  # the construction does show a leak
    assert result.pooled.error == pytest.approx(np.mean(expected))  # equal folds of 10


def test_cross_validate_pooled_confusion_and_interval():
    X, y, _ = image_copies(n_images=10, copies=3)
    result = cross_validate(X, y, k=1, folds=3, seed=0)
    confusion = result.pooled.confusion
    assert confusion.sum() == 30
    np.testing.assert_array_equal(confusion.sum(axis=1), np.bincount(y))
    errors = confusion[0, 1] + confusion[1, 0]
    assert result.pooled.error == errors / 30
    z2 = Z95**2
    p = errors / 30
    centre = (p + z2 / 60) / (1 + z2 / 30)
    assert (result.pooled.ci_low + result.pooled.ci_high) / 2 == pytest.approx(centre, rel=1e-6)
    assert result.pooled.confidence == 0.95


def test_cross_validate_rejects_fewer_than_two_folds():
    X = np.arange(11.0)
    y = np.array([0] * 6 + [1] * 5)
    with pytest.raises(ParameterError, match="folds = 1: cross-validation needs at least 2"):
        cross_validate(X, y, folds=1)


def test_cross_validate_uses_at_most_as_many_folds_as_the_smallest_class():
    X = np.arange(11.0)
    y = np.array([0] * 6 + [1] * 5)  # smallest class: 5
    assert cross_validate(X, y, folds=6).folds == 5


def test_cross_validate_rejects_a_class_of_one_sample():
    X = np.arange(6.0)
    y = np.array([0] * 5 + [1])
    with pytest.raises(ParameterError, match="a class has 1 sample"):
        cross_validate(X, y, folds=3)


def test_cross_validate_rejects_k_as_large_as_the_data():
    X = np.arange(10.0)
    y = np.array([0, 1] * 5)
    with pytest.raises(ValueError, match=r"k = 10 .* 10 samples"):
        cross_validate(X, y, k=10, folds=2)


def test_cross_validate_rejects_nan():
    X = np.arange(20.0).reshape(10, 2)
    X[4, 1] = np.nan
    y = np.array([0, 1] * 5)
    with pytest.raises(ValueError, match="NaN"):
        cross_validate(X, y, folds=2)


def test_cross_validate_rejects_mismatched_shapes():
    with pytest.raises(ValueError, match=r"\(10, 2\).*\(9,\)"):
        cross_validate(np.zeros((10, 2)), np.zeros(9, dtype=int), folds=2)


# --- holdout_error -----------------------------------------------------------------------------


def test_holdout_error_separable_data():
    rng = np.random.default_rng(2)
    X_train = np.vstack([rng.normal(0, 0.1, (10, 2)), rng.normal(5, 0.1, (10, 2))])
    y_train = np.repeat([0, 1], 10)
    X_test = np.vstack([rng.normal(0, 0.1, (3, 2)), rng.normal(5, 0.1, (4, 2))])
    y_test = np.array([0, 0, 0, 1, 1, 1, 1])
    result = holdout_error(X_train, y_train, X_test, y_test, k=3)
    assert result.error == 0.0
    assert result.n == 7
    np.testing.assert_array_equal(result.confusion, [[3, 0], [0, 4]])
    assert result.ci_low == pytest.approx(0.0, abs=1e-15)
    assert result.ci_high == pytest.approx(Z95**2 / (7 + Z95**2), rel=1e-6)


def test_holdout_error_scales_a_shifted_test_set_with_the_training_statistics():
    X_train = np.array([0.0, 1.0, 2.0, 10.0, 11.0, 12.0])[:, None]
    y_train = np.array([0, 0, 0, 1, 1, 1])
    X_test = np.array([10.2, 11.5, 12.9])[:, None]  # all class 1, mean far from the training one
    y_test = np.array([1, 1, 1])
    result = holdout_error(X_train, y_train, X_test, y_test)
    assert result.error == 0.0
    np.testing.assert_array_equal(result.confusion, [[0, 0], [0, 3]])
    # Scaled with its own statistics the test set would sit across both classes.
    own = (X_test - X_test.mean()) / X_test.std()
    train = (X_train - X_train.mean()) / X_train.std()
    assert (brute_force_1nn(train, y_train, own) != y_test).any()


def test_holdout_error_2d_matches_brute_force_with_training_scaler():
    rng = np.random.default_rng(9)
    X_train = rng.normal(size=(30, 2)) * [100.0, 1.0]
    y_train = (X_train[:, 1] > 0).astype(int)
    X_test = rng.normal(size=(20, 2)) * [100.0, 1.0] + [80.0, 0.3]
    y_test = (X_test[:, 1] > 0.3).astype(int)
    mean, std = X_train.mean(axis=0), X_train.std(axis=0)
    predicted = brute_force_1nn((X_train - mean) / std, y_train, (X_test - mean) / std)
    expected = np.zeros((2, 2), dtype=int)
    np.add.at(expected, (y_test, predicted), 1)
    result = holdout_error(X_train, y_train, X_test, y_test)
    np.testing.assert_array_equal(result.confusion, expected)
    assert result.error == np.mean(predicted != y_test)
    # Unscaled, feature 0 (scale 100) would decide alone and give other predictions.
    assert (brute_force_1nn(X_train, y_train, X_test) != predicted).any()


def test_holdout_error_rejects_k_as_large_as_the_training_set():
    X = np.arange(4.0)
    y = np.array([0, 0, 1, 1])
    with pytest.raises(ValueError, match=r"k = 4 .* 4 samples"):
        holdout_error(X, y, X, y, k=4)
