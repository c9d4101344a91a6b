"""The thesis's Example 4 analysis on a data set, and what goes beyond it.

Bhattacharyya ranking of single features and of all pairs, forward selection, leave-one-out
kNN errors of the best subsets and of all features, stratified (grouped) k-fold
cross-validation with the selection inside the folds, and an optional independent test set.
Pure computation: the result is a frozen dataclass; :mod:`texture.report` writes it out.
"""

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from texture._validate import check_folds, check_k
from texture.dataset import TextureDataset
from texture.errors import DatasetError
from texture.knn import (
    CrossValidation,
    Evaluation,
    Standardiser,
    cross_validate,
    holdout_error,
    loo_error,
)
from texture.selection import Ranked, forward_select, rank_pairs, rank_singles

__all__ = [
    "AnalysisSettings",
    "LooResult",
    "SfsStep",
    "TextureAnalysis",
    "analyse",
    "standardised",
]


@dataclass(frozen=True)
class AnalysisSettings:
    """What the analysis evaluates.

    Attributes:
        k: neighbours that vote in kNN.
        top_1d: best single features whose LOO error is measured (the thesis took 3).
        top_2d: best pairs whose LOO error is measured (the thesis took 4).
        sfs_max: forward selection grows subsets up to this size.
        select_features: subset size that cross-validation selects inside each training fold.
        folds: folds of the stratified cross-validation.
        seed: seed of the fold shuffling.
        confidence: level of the confidence intervals.
    """

    k: int = 1
    top_1d: int = 3
    top_2d: int = 4
    sfs_max: int = 5
    select_features: int = 2
    folds: int = 10
    seed: int = 0
    confidence: float = 0.95


@dataclass(frozen=True)
class LooResult:
    """Leave-one-out error of kNN on a feature subset (indices into the data set's features)."""

    features: tuple[int, ...]
    error: float
    errors: int
    n: int
    source: str


@dataclass(frozen=True)
class SfsStep:
    """One step of forward selection: the subset, its distance and its LOO error."""

    features: tuple[int, ...]
    bd: float
    regularised: bool
    loo_error: float


@dataclass(frozen=True)
class TextureAnalysis:
    """Everything the report shows.

    Attributes:
        bd_1d, bd_2d: all single features and all pairs, best first.
        loo: LOO errors, best first.
        sfs: forward-selection steps.
        cv: method name -> cross-validation result.
        test: method name -> error on the held-out test set (empty without one).
        selected: the subset the model would use (best LOO of the candidates, fewest features
            on ties).
        settings: what was asked for.
    """

    bd_1d: tuple[Ranked, ...]
    bd_2d: tuple[Ranked, ...]
    loo: tuple[LooResult, ...]
    sfs: tuple[SfsStep, ...]
    cv: dict[str, CrossValidation]
    test: dict[str, Evaluation]
    selected: tuple[int, ...]
    settings: AnalysisSettings


def standardised(data: TextureDataset) -> np.ndarray:
    """The data set's features standardised with its own statistics (it is the training set).

    Args:
        data: the data set.

    Returns:
        float64 (n_samples, n_features), each column of mean 0 and (unless constant) sd 1.
    """
    return Standardiser.fit(data.X).apply(data.X)


def _sfs_selector(size: int) -> Callable[[np.ndarray, np.ndarray], tuple[int, ...]]:
    def select(X: np.ndarray, y: np.ndarray) -> tuple[int, ...]:
        return forward_select(X, y, size)[-1].features

    return select


def _check_test_set(data: TextureDataset, test: TextureDataset) -> None:
    unknown = [c for c in test.classes if c not in data.classes]
    if unknown:
        raise DatasetError(
            f"the test set's classes differ: {', '.join(map(repr, unknown))} is not a training "
            f"class ({', '.join(data.classes)}); give --test NAME=DIR only for --class names"
        )
    if test.params != data.params:
        other = [f for f in test.params.features if f not in data.params.features]
        what = f"features {', '.join(map(repr, other))}" if other else f"settings {test.params}"
        raise DatasetError(
            f"the test set's features differ from the training set's ({what}); build both "
            "with the same block size, levels, distance and features"
        )


def _loo_errors(
    Xs: np.ndarray,
    y: np.ndarray,
    singles: list[Ranked],
    pairs: list[Ranked],
    sfs_ranked: list[Ranked],
    settings: AnalysisSettings,
) -> tuple[list[LooResult], list[SfsStep]]:
    """LOO errors of the candidate subsets, best first, and the forward-selection steps.

    The candidates are the best singles and pairs by distance, every forward-selection step and
    all features; a subset is measured once, whatever the order of its features.
    """
    n = len(y)

    def loo(features: tuple[int, ...], source: str) -> LooResult:
        e = loo_error(Xs[:, list(features)], y, settings.k)
        return LooResult(features, e, round(e * n), n, source)  # e is a count over n

    candidates: dict[tuple[int, ...], LooResult] = {}
    for r in singles[: settings.top_1d]:
        candidates.setdefault(r.features, loo(r.features, "best 1-D by BD"))
    for r in pairs[: settings.top_2d]:
        candidates.setdefault(tuple(sorted(r.features)), loo(r.features, "best 2-D by BD"))
    sfs_steps = []
    for step in sfs_ranked:
        key = tuple(sorted(step.features))  # a subset is the same whatever its order
        result = candidates.get(key) or loo(step.features, "forward selection")
        candidates.setdefault(key, result)
        sfs_steps.append(SfsStep(step.features, step.bd, step.regularised, result.error))
    everything = tuple(range(Xs.shape[1]))
    candidates.setdefault(everything, loo(everything, "all features"))
    ranked_loo = sorted(candidates.values(), key=lambda r: (r.error, len(r.features)))
    return ranked_loo, sfs_steps


def _cross_validations(
    data: TextureDataset, settings: AnalysisSettings
) -> dict[str, CrossValidation]:
    """Cross-validation with all features, and with forward selection inside each fold."""
    size = min(settings.select_features, data.X.shape[1])
    s = settings
    try:
        return {
            "all features": cross_validate(
                data.X, data.y, data.groups, s.k, s.folds, s.seed, confidence=s.confidence
            ),
            f"forward selection of {size} by BD inside each training fold": cross_validate(
                data.X,
                data.y,
                data.groups,
                s.k,
                s.folds,
                s.seed,
                select=_sfs_selector(size),
                confidence=s.confidence,
            ),
        }
    except ValueError as err:
        raise DatasetError(f"cross-validation: {err}") from err


def _test_errors(
    data: TextureDataset,
    test: TextureDataset,
    selected: tuple[int, ...],
    settings: AnalysisSettings,
) -> dict[str, Evaluation]:
    """Errors on the test set with all features and with the selected subset."""
    y = data.y
    y_test = np.array([data.classes.index(test.classes[c]) for c in test.y])
    cols = list(selected)
    return {
        "all features": holdout_error(data.X, y, test.X, y_test, settings.k, settings.confidence),
        "selected subset": holdout_error(
            data.X[:, cols], y, test.X[:, cols], y_test, settings.k, settings.confidence
        ),
    }


def analyse(
    data: TextureDataset,
    settings: AnalysisSettings = AnalysisSettings(),
    test: TextureDataset | None = None,
) -> TextureAnalysis:
    """Run the whole analysis.

    Args:
        data: the training data set.
        settings: what to evaluate (k, how many subsets, folds, seed, confidence).
        test: an independent test set with the training set's features and (some of) its
            classes, or None.

    Returns:
        The rankings, LOO errors, selection steps, cross-validations and test-set errors.

    Raises:
        DatasetError: a test set whose classes or features differ from the training set's, or
            settings the data cannot support (k or folds too large).
    """
    y = data.y
    check_k(settings.k, len(y), DatasetError)
    check_folds(settings.folds, DatasetError)
    if test is not None:
        _check_test_set(data, test)  # before the long work, not after it
    Xs = standardised(data)
    singles = rank_singles(Xs, y)
    pairs = rank_pairs(Xs, y)
    sfs_ranked = forward_select(Xs, y, settings.sfs_max)
    ranked_loo, sfs_steps = _loo_errors(Xs, y, singles, pairs, sfs_ranked, settings)
    selected = ranked_loo[0].features
    cv = _cross_validations(data, settings)
    tests = {} if test is None else _test_errors(data, test, selected, settings)
    return TextureAnalysis(
        tuple(singles),
        tuple(pairs),
        tuple(ranked_loo),
        tuple(sfs_steps),
        cv,
        tests,
        selected,
        settings,
    )
