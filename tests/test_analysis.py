"""Tests of texture.analysis.analyse on small synthetic data sets built directly from arrays.

Reference values: Bhattacharyya distances from the 1-D closed form, leave-one-out and hold-out
errors from brute-force nearest-neighbour searches written here with numpy.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from texture.analysis import AnalysisSettings, analyse
from texture.dataset import TextureDataset, TextureParams
from texture.errors import DatasetError

FEATURES = ("asm_0", "con_0", "cor_0", "ent_0")
PARAMS = TextureParams(features=FEATURES)
IMAGES_PER_CLASS = 6
BLOCKS_PER_IMAGE = 5
N = 2 * IMAGES_PER_CLASS * BLOCKS_PER_IMAGE
SETTINGS = AnalysisSettings(k=1, top_1d=2, top_2d=2, sfs_max=3, select_features=2, folds=3)
SFS_KEY = "forward selection of 2 by BD inside each training fold"


def make_dataset(
    seed: int, classes=("a", "b"), params: TextureParams = PARAMS, flip: bool = False
) -> TextureDataset:
    """Two classes of image blocks: feature 0 separates them with a gap, feature 1 a little,
    features 2 and 3 are noise. ``flip`` swaps which label each class name gets."""
    rng = np.random.default_rng(seed)
    n_images = 2 * IMAGES_PER_CLASS
    image_class = np.arange(n_images) % 2  # 0 = first kind ("a"-like), 1 = second kind
    kind = np.repeat(image_class, BLOCKS_PER_IMAGE)
    X = np.column_stack(
        [
            rng.uniform(0.0, 1.0, len(kind)) + 3.0 * kind,
            rng.normal(size=len(kind)) + 1.0 * kind,
            rng.normal(size=len(kind)) * 5.0 + 20.0,
            rng.normal(size=len(kind)) * 0.1,
        ]
    )
    return TextureDataset(
        X=X,
        y=(1 - kind) if flip else kind,
        groups=np.repeat(np.arange(n_images), BLOCKS_PER_IMAGE),
        origins_xy=np.zeros((len(kind), 2), dtype=int),
        classes=tuple(classes),
        images=tuple(Path(f"{seed}/image{i}.png") for i in range(n_images)),
        params=params,
    )


def bd_1d(a: np.ndarray, b: np.ndarray) -> float:
    v1, v2 = a.var(ddof=1), b.var(ddof=1)
    return float(
        (a.mean() - b.mean()) ** 2 / (4 * (v1 + v2))
        + 0.5 * np.log((v1 + v2) / (2 * np.sqrt(v1 * v2)))
    )


def loo_1nn_errors(X: np.ndarray, y: np.ndarray, features) -> int:
    """Misclassified samples of 1-NN leave-one-out on the standardised columns ``features``."""
    Xs = ((X - X.mean(axis=0)) / X.std(axis=0))[:, list(features)]
    distance = np.linalg.norm(Xs[:, None, :] - Xs[None, :, :], axis=2)
    np.fill_diagonal(distance, np.inf)  # leave the sample itself out
    return int(np.sum(y[np.argmin(distance, axis=1)] != y))


def brute_force_1nn(X_train, y_train, X):
    distance = np.linalg.norm(X[:, None, :] - X_train[None, :, :], axis=2)
    return y_train[np.argmin(distance, axis=1)]


@pytest.fixture(scope="module")
def data() -> TextureDataset:
    return make_dataset(seed=1)


@pytest.fixture(scope="module")
def analysis(data):
    return analyse(data, SETTINGS)


def test_single_features_ranked_best_first_by_closed_form(data, analysis):
    assert len(analysis.bd_1d) == 4
    bds = [r.bd for r in analysis.bd_1d]
    assert bds == sorted(bds, reverse=True)
    assert analysis.bd_1d[0].features == (0,)
    # The distance does not change under a per-feature affine map, so the raw columns give the
    # same values as the standardised ones analyse ranks.
    X, y = data.X, data.y
    for r in analysis.bd_1d:
        f = r.features[0]
        assert r.bd == pytest.approx(bd_1d(X[y == 0, f], X[y == 1, f]), rel=1e-9)


def test_pairs_ranked_best_first(analysis):
    assert len(analysis.bd_2d) == 6
    assert sorted(r.features for r in analysis.bd_2d) == [
        (0, 1),
        (0, 2),
        (0, 3),
        (1, 2),
        (1, 3),
        (2, 3),
    ]
    bds = [r.bd for r in analysis.bd_2d]
    assert bds == sorted(bds, reverse=True)


def test_loo_candidates_sorted_by_error_and_checked_by_brute_force(data, analysis):
    loo = analysis.loo
    keys = [(r.error, len(r.features)) for r in loo]
    assert keys == sorted(keys)
    subsets = {r.features for r in loo}
    assert {r.features for r in analysis.bd_1d[:2]} <= subsets
    assert {r.features for r in analysis.bd_2d[:2]} <= subsets
    assert (0, 1, 2, 3) in subsets
    assert {"best 1-D by BD", "best 2-D by BD", "all features"} <= {r.source for r in loo}
    for r in loo:
        wrong = loo_1nn_errors(data.X, data.y, r.features)
        assert (r.errors, r.n) == (wrong, N)
        assert r.error == wrong / N


def test_selected_is_the_best_loo_subset_with_fewest_features(analysis):
    assert analysis.selected == analysis.loo[0].features
    # Feature 0 alone separates the classes with a gap: LOO error 0, and no subset is smaller.
    assert analysis.selected == (0,)
    assert analysis.loo[0].error == 0.0


def test_forward_selection_steps_carry_their_loo_error(data, analysis):
    steps = analysis.sfs
    assert [len(s.features) for s in steps] == [1, 2, 3]
    assert steps[0].features == analysis.bd_1d[0].features
    for s in steps:
        assert s.loo_error == loo_1nn_errors(data.X, data.y, s.features) / N


def test_loo_candidates_are_distinct_subsets(data):
    # Forward selection up to every feature ends on a reordering of "all features": the same
    # subset must be evaluated, and listed, once.
    result = analyse(data, AnalysisSettings(sfs_max=4, folds=3))
    subsets = [frozenset(r.features) for r in result.loo]
    assert len(subsets) == len(set(subsets)), [r.features for r in result.loo]


def test_cross_validation_results(analysis):
    assert set(analysis.cv) == {"all features", SFS_KEY}
    everything, selection = analysis.cv["all features"], analysis.cv[SFS_KEY]
    for cv in (everything, selection):
        assert cv.grouped is True  # 6 images per class, 3 folds
        assert cv.pooled.n == N
        assert len(cv.fold_errors) == 3
    assert everything.selected == ()
    assert len(selection.selected) == 3
    assert all(len(fold) == 2 and len(set(fold)) == 2 for fold in selection.selected)
    assert analysis.test == {}
    assert analysis.settings == SETTINGS


def test_test_set_is_evaluated_with_class_names_mapped(data):
    # The test set numbers its classes the other way round: its label 0 is "b".
    test = make_dataset(seed=2, classes=("b", "a"), flip=True)
    result = analyse(data, SETTINGS, test)
    assert set(result.test) == {"all features", "selected subset"}
    y_test = 1 - test.y  # mapped to the training labels by hand
    mean, std = data.X.mean(axis=0), data.X.std(axis=0)
    for name, cols in (("all features", [0, 1, 2, 3]), ("selected subset", list(result.selected))):
        train = (data.X[:, cols] - mean[cols]) / std[cols]
        test_x = (test.X[:, cols] - mean[cols]) / std[cols]
        predicted = brute_force_1nn(train, data.y, test_x)
        expected = np.zeros((2, 2), dtype=int)
        np.add.at(expected, (y_test, predicted), 1)
        evaluation = result.test[name]
        assert evaluation.n == N
        np.testing.assert_array_equal(evaluation.confusion, expected)
        assert evaluation.error == np.mean(predicted != y_test)
    assert result.test["selected subset"].error == 0.0


@pytest.mark.parametrize(
    ("test_set", "offender"),
    [
        (make_dataset(3, params=TextureParams(features=(*FEATURES[:3], "ent_90"))), "ent_90"),
        (make_dataset(3, classes=("a", "c")), "c"),
    ],
    ids=["other features", "unknown class"],
)
def test_test_set_that_does_not_match_is_refused(data, test_set, offender):
    with pytest.raises(DatasetError) as info:
        analyse(data, SETTINGS, test_set)
    assert "differ" in str(info.value)
    assert repr(offender) in str(info.value), f"the message should name {offender!r}"


@pytest.mark.parametrize("k", [0, N])
def test_k_outside_the_data_is_refused(data, k):
    with pytest.raises(DatasetError, match=rf"k = {k} .* {N} samples"):
        analyse(data, AnalysisSettings(k=k))


def test_folds_are_at_most_the_images_of_the_smallest_class(data):
    result = analyse(data, AnalysisSettings(folds=50))
    images = min(len(np.unique(data.groups[data.y == c])) for c in range(len(data.classes)))
    assert all(cv.folds == min(50, images) for cv in result.cv.values())


def test_fewer_than_two_folds_are_refused(data):
    with pytest.raises(DatasetError, match="folds = 1: cross-validation needs at least 2"):
        analyse(data, AnalysisSettings(folds=1))
