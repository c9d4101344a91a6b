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

import logging
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from sklearn.model_selection import StratifiedGroupKFold, StratifiedKFold
from sklearn.neighbors import KNeighborsClassifier, NearestNeighbors

from texture._validate import as_samples, check_finite, check_folds, check_samples
from texture.errors import ParameterError
from texture.stats import grouped_bootstrap_interval, wilson_interval

log = logging.getLogger(__name__)

__all__ = [
    "CrossValidation",
    "Evaluation",
    "Standardiser",
    "cross_validate",
    "holdout_error",
    "knn_predict",
    "loo_error",
]


@dataclass(frozen=True)
class Standardiser:
    """Per-feature mean and scale of training data; constant features keep scale 1."""

    mean: np.ndarray
    scale: np.ndarray

    @classmethod
    def fit(cls, X: np.ndarray) -> "Standardiser":
        """The mean and standard deviation (ddof = 0) of each column of samples X (n, d)."""
        mean = X.mean(axis=0)
        scale = X.std(axis=0)
        return cls(mean, np.where(scale > 0, scale, 1.0))

    def apply(self, X: np.ndarray) -> np.ndarray:
        """Samples X (n, d) shifted by the mean and divided by the scale, float64 (n, d)."""
        return (X - self.mean) / self.scale


def _vote(neighbour_labels: np.ndarray, n_classes: int) -> np.ndarray:
    """Majority class of each row of labels (n, k); ties go to the lowest class index."""
    counts = np.zeros((neighbour_labels.shape[0], n_classes), dtype=np.intp)
    rows = np.repeat(np.arange(neighbour_labels.shape[0]), neighbour_labels.shape[1])
    np.add.at(counts, (rows, neighbour_labels.ravel()), 1)
    return counts.argmax(axis=1)


def loo_error(X: np.ndarray, y: np.ndarray, k: int = 1) -> float:
    """Leave-one-out error rate N_e / N of the k-NN rule.

    Every sample is classified by its k nearest other samples, all found in one query of
    scikit-learn's NearestNeighbors (a k-d tree in few dimensions, blocked distances in many).
    This equals ``cross_val_score(KNeighborsClassifier(k), X, y, cv=LeaveOneOut())`` whenever
    no two samples are at exactly the same distance from a sample at its k-th place; where
    they are, which of them counts is arbitrary in both.

    Args:
        X: samples, float array (n, d) or (n,).
        y: integer class labels 0 .. n_classes-1, shape (n,).
        k: neighbours that vote.

    Returns:
        The fraction of samples that their k nearest other samples misclassify.
    """
    X, y = check_samples(X, y, k)
    index = NearestNeighbors(n_neighbors=k).fit(X)
    _, neighbours = index.kneighbors()  # without X: no sample is its own neighbour
    predicted = _vote(y[neighbours], int(y.max()) + 1)
    return float(np.mean(predicted != y))


def knn_predict(X_train: np.ndarray, y_train: np.ndarray, X: np.ndarray, k: int = 1) -> np.ndarray:
    """Classes that the k-NN rule on (X_train, y_train) gives the samples X.

    Args:
        X_train: training samples (m, d).
        y_train: their labels (m,).
        X: samples to classify (n, d).
        k: neighbours that vote, 1 .. m.

    Returns:
        The predicted label of each sample, shape (n,).
    """
    classifier = KNeighborsClassifier(n_neighbors=k).fit(X_train, y_train)
    return classifier.predict(X)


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
        pooled: the error over all held-out predictions, with its Wilson interval, which treats
            every block as an independent trial (too narrow when blocks of one image agree).
        fold_errors: error rate of each fold.
        folds: the number of folds used (the asked-for number, or fewer when a class has
            fewer images or samples than that).
        grouped: True when folds kept each source image whole (no block of a test image was
            trained on); False when a class had a single image.
        image_ci: with grouped folds, a bootstrap interval of the error over images (images
            resampled within each class), which allows for blocks of one image being alike;
            None otherwise.
        selected: per fold, the feature indices the selection chose (empty if none ran).
    """

    pooled: Evaluation
    fold_errors: tuple[float, ...]
    folds: int
    grouped: bool
    image_ci: tuple[float, float] | None
    selected: tuple[tuple[int, ...], ...]


Selector = Callable[[np.ndarray, np.ndarray], Sequence[int]]


def _splits(
    X: np.ndarray, y: np.ndarray, groups: np.ndarray | None, folds: int, seed: int
) -> tuple[list[tuple[np.ndarray, np.ndarray]], int, bool]:
    """Stratified folds as (train, test) index pairs, how many, and whether groups stay whole.

    Folds are grouped when ``groups`` is given and every class has at least two groups, with no
    more folds than the smallest class has groups; otherwise no more than it has samples.

    Raises:
        ParameterError: ungrouped folds and a class with a single sample.
    """
    n_classes = int(y.max()) + 1
    smallest = int(np.bincount(y).min())
    grouped = False
    if groups is not None:
        per_class = min(len(np.unique(groups[y == c])) for c in range(n_classes))
        grouped = per_class >= 2
    if grouped:
        used = min(folds, per_class)
        splitter = StratifiedGroupKFold(n_splits=used, shuffle=True, random_state=seed)
        splits = list(splitter.split(X, y, groups))
    else:
        used = min(folds, smallest)
        if used < 2:
            raise ParameterError(
                f"a class has {smallest} sample(s): cross-validation needs at least 2 per class"
            )
        splits = list(StratifiedKFold(used, shuffle=True, random_state=seed).split(X, y))
    if used < folds:
        log.info(
            "cross-validation with %d folds instead of %d (the smallest class has %d %s)",
            used,
            folds,
            per_class if grouped else smallest,
            "images" if grouped else "samples",
        )
    return splits, used, grouped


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
    each block) and at least two images in every class, the folds keep images whole, with as
    many folds as the smallest class has images if that is fewer than ``folds``: blocks of one
    photograph are alike, and testing on blocks of a photograph that was also trained on is
    what made the thesis's estimate optimistic.

    Args:
        X: raw (unstandardised) features (n, d).
        y: class labels 0 .. n_classes-1.
        groups: source image index of each sample, or None.
        k: neighbours that vote.
        folds: the most folds to use, at least 2.
        seed: shuffles the folds (and the bootstrap) reproducibly.
        select: optional function (X_train_standardised, y_train) -> feature indices.
        confidence: level of the intervals.

    Returns:
        The pooled error with its interval, the error of each fold, the folds used, whether
        they were grouped by image, the image interval and each fold's selected features.

    Raises:
        ParameterError: fewer than 2 folds asked for, a class with a single sample, samples
            and labels that do not match, k outside 1 .. n - 1, or samples that are not finite.
    """
    X, y = check_samples(X, y, k)
    n_classes = int(y.max()) + 1
    check_folds(folds)
    splits, used, grouped = _splits(X, y, groups, folds, seed)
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
    image_ci = (
        grouped_bootstrap_interval(predicted != y, y, groups, confidence, seed) if grouped else None
    )
    return CrossValidation(pooled, tuple(fold_errors), used, grouped, image_ci, tuple(chosen))


def holdout_error(
    X_train: np.ndarray,
    y_train: np.ndarray,
    X_test: np.ndarray,
    y_test: np.ndarray,
    k: int = 1,
    confidence: float = 0.95,
) -> Evaluation:
    """Error on an independent test set, standardised with the training set's statistics.

    Args:
        X_train: raw training features (m, d).
        y_train: training labels (m,).
        X_test: raw test features (n, d), the same d features.
        y_test: test labels (n,), numbered as the training labels.
        k: neighbours that vote.
        confidence: level of the Wilson interval.

    Returns:
        The error on the test set with its interval and confusion counts.

    Raises:
        ParameterError: samples and labels that do not match (or test features that do not
            match the training features), k outside 1 .. m - 1, or samples that are not finite.
    """
    X_train, y_train = check_samples(X_train, y_train, k)
    X_test = as_samples(X_test)
    y_test = np.asarray(y_test)
    if X_test.ndim != 2 or len(X_test) != len(y_test) or X_test.shape[1] != X_train.shape[1]:
        raise ParameterError(
            f"test samples {X_test.shape} and labels {y_test.shape} do not match the "
            f"{X_train.shape[1]} training features"
        )
    check_finite(X_test, "test samples")
    scaler = Standardiser.fit(X_train)
    predicted = knn_predict(scaler.apply(X_train), y_train, scaler.apply(X_test), k)
    n_classes = int(max(y_train.max(), np.max(y_test))) + 1
    return _evaluation(np.asarray(y_test), predicted, n_classes, confidence)
