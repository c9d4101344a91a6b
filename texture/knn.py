"""k-nearest-neighbour classification and its error rates (thesis eq. 4.9-4.10), done fast.

* :func:`loo_error`: leave-one-out error of a kNN rule (Euclidean, majority vote), from one
  neighbour query of every sample against all the others instead of N refits. It gives exactly
  what scikit-learn's ``cross_val_score(KNeighborsClassifier(k), X, y, cv=LeaveOneOut())`` gives
  (vote ties go to the lowest class index, as scikit-learn's do).
* :func:`cross_validate`: stratified k-fold cross-validation, grouped by source image where the
  data allow it, with the standardisation (and optional feature selection) fitted on the
  training folds only; the pooled error with a Wilson confidence interval.
* :func:`holdout_error`: train on one set, test on another.
"""

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from math import sqrt

import numpy as np
from scipy.stats import norm
from sklearn.model_selection import StratifiedGroupKFold, StratifiedKFold
from sklearn.neighbors import KNeighborsClassifier, NearestNeighbors

__all__ = [
    "CrossValidation",
    "Evaluation",
    "Standardiser",
    "cross_validate",
    "holdout_error",
    "knn_predict",
    "loo_error",
    "wilson_interval",
]


@dataclass(frozen=True)
class Standardiser:
    """Per-feature mean and scale of training data; constant features keep scale 1."""

    mean: np.ndarray
    scale: np.ndarray

    @classmethod
    def fit(cls, X: np.ndarray) -> "Standardiser":
        mean = X.mean(axis=0)
        scale = X.std(axis=0)
        return cls(mean, np.where(scale > 0, scale, 1.0))

    def apply(self, X: np.ndarray) -> np.ndarray:
        return (X - self.mean) / self.scale


def _vote(neighbour_labels: np.ndarray, n_classes: int) -> np.ndarray:
    """Majority class of each row of labels (n, k); ties go to the lowest class index."""
    counts = np.zeros((neighbour_labels.shape[0], n_classes), dtype=np.intp)
    rows = np.repeat(np.arange(neighbour_labels.shape[0]), neighbour_labels.shape[1])
    np.add.at(counts, (rows, neighbour_labels.ravel()), 1)
    return counts.argmax(axis=1)


def _check(X: np.ndarray, y: np.ndarray, k: int) -> tuple[np.ndarray, np.ndarray]:
    X = np.asarray(X, dtype=np.float64)
    if X.ndim == 1:
        X = X[:, None]
    y = np.asarray(y)
    if X.ndim != 2 or len(X) != len(y):
        raise ValueError(f"samples {X.shape} and labels {y.shape} do not match")
    if k < 1 or k >= len(X):
        raise ValueError(f"k = {k} must be at least 1 and less than the {len(X)} samples")
    if not np.isfinite(X).all():
        raise ValueError("samples hold NaN or infinite values")
    return X, y


# Below this many features a k-d tree answers the neighbour queries faster; above it, one matrix
# product per chunk of samples (BLAS) does.
_TREE_MAX_FEATURES = 10
_CHUNK_BYTES = 64 << 20


def _loo_neighbours_brute(X: np.ndarray, k: int) -> np.ndarray:
    """Indices (n, k) of the k nearest other samples, by squared distances from matrix products."""
    n = len(X)
    sq = np.einsum("ij,ij->i", X, X)
    rows = max(1, _CHUNK_BYTES // (8 * n))
    out = np.empty((n, k), dtype=np.intp)
    for start in range(0, n, rows):
        stop = min(n, start + rows)
        # |a - b|^2 = |a|^2 - 2 a.b + |b|^2; |a|^2 is the same along a row, so it can be left out.
        d2 = X[start:stop] @ X.T
        d2 *= -2.0
        d2 += sq[None, :]
        d2[np.arange(stop - start), np.arange(start, stop)] = np.inf  # leave the sample out
        if k == 1:
            out[start:stop, 0] = d2.argmin(axis=1)
        else:
            part = np.argpartition(d2, k - 1, axis=1)[:, :k]
            order = np.argsort(np.take_along_axis(d2, part, axis=1), axis=1, kind="stable")
            out[start:stop] = np.take_along_axis(part, order, axis=1)
    return out


def loo_error(X: np.ndarray, y: np.ndarray, k: int = 1) -> float:
    """Leave-one-out error rate N_e / N of the k-NN rule.

    Every sample is classified by its k nearest other samples, found in one query of all
    samples (a k-d tree for up to 10 features, blocked matrix products above that).

    Args:
        X: samples, float array (n, d) or (n,).
        y: integer class labels 0 .. n_classes-1, shape (n,).
        k: neighbours that vote.

    Returns:
        The fraction of samples that their k nearest other samples misclassify.
    """
    X, y = _check(X, y, k)
    if X.shape[1] <= _TREE_MAX_FEATURES:
        index = NearestNeighbors(n_neighbors=k).fit(X)
        _, neighbours = index.kneighbors()  # without X: no sample is its own neighbour
    else:
        neighbours = _loo_neighbours_brute(X, k)
    predicted = _vote(y[neighbours], int(y.max()) + 1)
    return float(np.mean(predicted != y))


def knn_predict(X_train: np.ndarray, y_train: np.ndarray, X: np.ndarray, k: int = 1) -> np.ndarray:
    """Classes that the k-NN rule on (X_train, y_train) gives the samples X."""
    classifier = KNeighborsClassifier(n_neighbors=k).fit(X_train, y_train)
    return classifier.predict(X)


def wilson_interval(errors: int, n: int, confidence: float = 0.95) -> tuple[float, float]:
    """Wilson score interval for an error rate of ``errors`` out of ``n`` trials."""
    if n <= 0:
        raise ValueError(f"n = {n} trials: an interval needs at least one trial")
    if not 0 <= errors <= n:
        raise ValueError(f"errors = {errors} must lie between 0 and n = {n}")
    if not 0 < confidence < 1:
        raise ValueError(f"confidence = {confidence} must lie strictly between 0 and 1")
    z = float(norm.ppf(0.5 + confidence / 2))
    p = errors / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    # at no errors or all errors the interval ends exactly at the observed rate
    low = 0.0 if errors == 0 else max(0.0, centre - half)
    high = 1.0 if errors == n else min(1.0, centre + half)
    return low, high


@dataclass(frozen=True)
class Evaluation:
    """An error rate measured on held-out samples.

    Attributes:
        error: pooled error rate N_e / N.
        n: number of held-out samples N.
        ci_low, ci_high: Wilson interval of the error at ``confidence``.
        confidence: level of the interval.
        confusion: counts (n_classes, n_classes), rows true class, columns predicted.
    """

    error: float
    n: int
    ci_low: float
    ci_high: float
    confidence: float
    confusion: np.ndarray


def _evaluation(y_true: np.ndarray, y_pred: np.ndarray, n_classes: int, confidence: float):
    errors = int(np.sum(y_true != y_pred))
    low, high = wilson_interval(errors, len(y_true), confidence)
    confusion = np.zeros((n_classes, n_classes), dtype=np.int64)
    np.add.at(confusion, (y_true, y_pred), 1)
    return Evaluation(errors / len(y_true), len(y_true), low, high, confidence, confusion)


@dataclass(frozen=True)
class CrossValidation:
    """Result of :func:`cross_validate`.

    Attributes:
        pooled: the error over all held-out predictions, with its interval.
        fold_errors: error rate of each fold.
        grouped: True when folds kept each source image whole (no block of a test image was
            trained on); False when there were too few images per class for that.
        selected: per fold, the feature indices the selection chose (empty if none ran).
    """

    pooled: Evaluation
    fold_errors: tuple[float, ...]
    grouped: bool
    selected: tuple[tuple[int, ...], ...]


Selector = Callable[[np.ndarray, np.ndarray], Sequence[int]]


def cross_validate(
    X: np.ndarray,
    y: np.ndarray,
    groups: np.ndarray | None = None,
    k: int = 1,
    folds: int = 10,
    seed: int = 0,
    select: Selector | None = None,
    confidence: float = 0.95,
) -> CrossValidation:
    """Stratified k-fold cross-validation of the k-NN rule.

    In every fold the standardiser (and ``select``, if given) is fitted on the training part
    only, so nothing of the test part leaks into the model. With ``groups`` (the source image of
    each block) and at least ``folds`` images in every class, the folds keep images whole:
    blocks of one photograph are alike, and testing on blocks of a photograph that was also
    trained on is what made the thesis's estimate optimistic.

    Args:
        X: raw (unstandardised) features (n, d).
        y: class labels 0 .. n_classes-1.
        groups: source image index of each sample, or None.
        k: neighbours that vote.
        folds: number of folds, at least 2 and at most the size of the smallest class.
        seed: shuffles the folds reproducibly.
        select: optional function (X_train_standardised, y_train) -> feature indices.
        confidence: level of the Wilson interval.
    """
    X, y = _check(X, y, k)
    n_classes = int(y.max()) + 1
    smallest = int(np.bincount(y).min())
    if folds < 2 or folds > smallest:
        raise ValueError(
            f"{folds} folds do not fit: use 2 to {smallest} (the size of the smallest class)"
        )
    grouped = False
    if groups is not None:
        per_class = [len(np.unique(groups[y == c])) for c in range(n_classes)]
        grouped = min(per_class) >= folds
    if grouped:
        splitter = StratifiedGroupKFold(n_splits=folds, shuffle=True, random_state=seed)
        splits = list(splitter.split(X, y, groups))
    else:
        splits = list(StratifiedKFold(folds, shuffle=True, random_state=seed).split(X, y))
    predicted = np.empty_like(y)
    fold_errors, chosen = [], []
    for train, test in splits:
        scaler = Standardiser.fit(X[train])
        Xtr, Xte = scaler.apply(X[train]), scaler.apply(X[test])
        cols = list(range(X.shape[1])) if select is None else list(select(Xtr, y[train]))
        if select is not None:
            chosen.append(tuple(int(c) for c in cols))
        kk = min(k, len(train) - 1)
        predicted[test] = knn_predict(Xtr[:, cols], y[train], Xte[:, cols], kk)
        fold_errors.append(float(np.mean(predicted[test] != y[test])))
    pooled = _evaluation(y, predicted, n_classes, confidence)
    return CrossValidation(pooled, tuple(fold_errors), grouped, tuple(chosen))


def holdout_error(
    X_train: np.ndarray,
    y_train: np.ndarray,
    X_test: np.ndarray,
    y_test: np.ndarray,
    k: int = 1,
    confidence: float = 0.95,
) -> Evaluation:
    """Error on an independent test set, standardised with the training set's statistics."""
    X_train, y_train = _check(X_train, y_train, k)
    X_test = np.asarray(X_test, dtype=np.float64)
    X_test = X_test[:, None] if X_test.ndim == 1 else X_test
    y_test = np.asarray(y_test)
    if X_test.ndim != 2 or len(X_test) != len(y_test) or X_test.shape[1] != X_train.shape[1]:
        raise ValueError(
            f"test samples {X_test.shape} and labels {y_test.shape} do not match the "
            f"{X_train.shape[1]} training features"
        )
    if not np.isfinite(X_test).all():
        raise ValueError("test samples hold NaN or infinite values")
    scaler = Standardiser.fit(X_train)
    predicted = knn_predict(scaler.apply(X_train), y_train, scaler.apply(X_test), k)
    n_classes = int(max(y_train.max(), np.max(y_test))) + 1
    return _evaluation(np.asarray(y_test), predicted, n_classes, confidence)
