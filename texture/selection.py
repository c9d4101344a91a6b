"""Feature selection by Bhattacharyya distance: single features, pairs, and forward selection.

The thesis ranked every single feature (its Table 5.5) and some pairs (Table 5.6); here every
pair is ranked (190 of them for 20 features), and sequential forward selection (SFS) grows a
subset beyond two features one feature at a time, adding the one that raises the distance most.
"""

from collections.abc import Sequence
from dataclasses import dataclass
from itertools import combinations

import numpy as np

from texture.bhattacharyya import class_stats, subset_distances

__all__ = ["Ranked", "forward_select", "rank_pairs", "rank_singles"]


@dataclass(frozen=True)
class Ranked:
    """A feature subset and its class separation.

    Attributes:
        features: indices of the features, in selection order.
        bd: Bhattacharyya distance (the smallest over pairs of classes).
        regularised: the covariance ridge was needed (see :mod:`texture.bhattacharyya`).
    """

    features: tuple[int, ...]
    bd: float
    regularised: bool


def _n_classes(y: np.ndarray) -> int:
    return int(np.max(y)) + 1


def _ranked(X: np.ndarray, y: np.ndarray, subsets: list[tuple[int, ...]]) -> list[Ranked]:
    if not subsets:
        return []
    stats = class_stats(X, y, _n_classes(y))
    bd, reg = subset_distances(stats, subsets)
    order = sorted(range(len(subsets)), key=lambda s: (-bd[s], subsets[s]))
    return [Ranked(subsets[s], float(bd[s]), bool(reg[s])) for s in order]


def rank_singles(X: np.ndarray, y: np.ndarray) -> list[Ranked]:
    """Every single feature ranked by Bhattacharyya distance.

    Args:
        X: samples (n, d).
        y: labels 0 .. n_classes-1, shape (n,).

    Returns:
        d :class:`Ranked` single features, best first (ties by feature index).
    """
    return _ranked(X, y, [(f,) for f in range(X.shape[1])])


def rank_pairs(X: np.ndarray, y: np.ndarray) -> list[Ranked]:
    """Every pair of features ranked by Bhattacharyya distance.

    Args:
        X: samples (n, d).
        y: labels 0 .. n_classes-1, shape (n,).

    Returns:
        d (d - 1) / 2 :class:`Ranked` pairs, best first (ties by feature indices).
    """
    return _ranked(X, y, list(combinations(range(X.shape[1]), 2)))


def forward_select(
    X: np.ndarray, y: np.ndarray, max_features: int, start: Sequence[int] = ()
) -> list[Ranked]:
    """Sequential forward selection with the Bhattacharyya criterion.

    Args:
        X: samples (n, d).
        y: labels 0 .. n_classes-1.
        max_features: stop at this subset size (at most d).
        start: features to begin with.

    Returns:
        One :class:`Ranked` per step, the subset after each addition, sizes len(start)+1 ..
        max_features.
    """
    d = X.shape[1]
    max_features = min(int(max_features), d)
    stats = class_stats(X, y, _n_classes(y))
    chosen = list(start)
    steps: list[Ranked] = []
    while len(chosen) < max_features:
        candidates = [f for f in range(d) if f not in chosen]
        subsets = [(*chosen, f) for f in candidates]
        bd, reg = subset_distances(stats, subsets)
        best = int(np.argmax(bd))
        chosen.append(candidates[best])
        steps.append(Ranked(tuple(chosen), float(bd[best]), bool(reg[best])))
    return steps
