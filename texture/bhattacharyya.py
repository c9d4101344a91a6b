"""Bhattacharyya distance between classes modelled as multivariate Gaussians (thesis eq. 5.2-5.3).

Class means and unbiased covariances (ddof = 1) of each feature subset. Where a covariance is
(nearly) singular, a feature constant within a class or two collinear features, all three
covariances get the same small ridge and the result says ``regularised``: the distance is finite
and never NaN. With more than two classes a subset's distance is the smallest over the pairs of
classes. The formula and the ridge's thresholds are in ``docs/texture.md``.
"""

from collections.abc import Sequence
from dataclasses import dataclass
from itertools import combinations

import numpy as np

from texture.errors import DatasetError

__all__ = ["ClassStats", "bhattacharyya", "class_stats", "subset_distances"]

_SINGULAR_REL = 1e-10
_RIDGE_REL = 1e-6


def bhattacharyya(
    m1: np.ndarray, S1: np.ndarray, m2: np.ndarray, S2: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Bhattacharyya distances of Gaussian pairs, batched.

    Args:
        m1, m2: means, shape (..., k).
        S1, S2: covariances, shape (..., k, k).

    Returns:
        (bd, regularised): float64 array (...) of distances (>= 0, finite) and a bool array
        (...) saying where the ridge (see docs/texture.md) was applied.
    """
    m1, m2 = np.asarray(m1, float), np.asarray(m2, float)
    S1, S2 = np.asarray(S1, float), np.asarray(S2, float)
    k = m1.shape[-1]
    S = (S1 + S2) / 2
    scale = np.diagonal(S, axis1=-2, axis2=-1).max(axis=-1)
    smallest = np.minimum(
        np.linalg.eigvalsh(S1)[..., 0],
        np.minimum(np.linalg.eigvalsh(S2)[..., 0], np.linalg.eigvalsh(S)[..., 0]),
    )
    singular = (smallest <= _SINGULAR_REL * scale) | (scale <= 0)
    if singular.any():
        mean_diag = np.diagonal(S, axis1=-2, axis2=-1).mean(axis=-1)
        ridge = np.where(singular, _RIDGE_REL * np.maximum(mean_diag, 1e-12), 0.0)
        eye = ridge[..., None, None] * np.eye(k)
        S1, S2, S = S1 + eye, S2 + eye, S + eye
    diff = (m1 - m2)[..., None]
    mahal = (np.swapaxes(diff, -1, -2) @ np.linalg.solve(S, diff))[..., 0, 0]
    _, logdet = np.linalg.slogdet(S)
    _, logdet1 = np.linalg.slogdet(S1)
    _, logdet2 = np.linalg.slogdet(S2)
    bd = mahal / 8 + 0.5 * (logdet - 0.5 * (logdet1 + logdet2))
    return np.maximum(bd, 0.0), singular


@dataclass(frozen=True)
class ClassStats:
    """Mean vector and covariance matrix of every class, over all features.

    Attributes:
        means: float64 (n_classes, n_features).
        covs: float64 (n_classes, n_features, n_features), unbiased (ddof = 1).
    """

    means: np.ndarray
    covs: np.ndarray


def class_stats(X: np.ndarray, y: np.ndarray, n_classes: int) -> ClassStats:
    """Per-class means and covariances of samples.

    Args:
        X: samples, float (n, d).
        y: labels 0 .. n_classes-1, shape (n,); every class needs at least 2 samples.
        n_classes: the number of classes.

    Returns:
        Means (n_classes, d) and unbiased covariances (n_classes, d, d).
    """
    means, covs = [], []
    for c in range(n_classes):
        Xc = X[y == c]
        means.append(Xc.mean(axis=0))
        covs.append(np.atleast_2d(np.cov(Xc, rowvar=False, ddof=1)))
    return ClassStats(np.array(means), np.array(covs))


def subset_distances(
    stats: ClassStats, subsets: Sequence[Sequence[int]]
) -> tuple[np.ndarray, np.ndarray]:
    """Bhattacharyya distance of every feature subset, the smallest over class pairs.

    Args:
        stats: from :func:`class_stats`.
        subsets: index lists, all of the same length k.

    Returns:
        (bd, regularised): float64 (n_subsets,) and bool (n_subsets,).

    Raises:
        DatasetError: subsets that are not index lists or not all of the same length.
    """
    lengths = {len(s) if isinstance(s, Sequence | np.ndarray) else -1 for s in subsets}
    if len(lengths) != 1 or -1 in lengths:
        raise DatasetError(
            f"feature subsets {str(list(subsets))[:80]} must be lists of feature indices with "
            "the same number of features"
        )
    idx = np.asarray(subsets, dtype=np.intp)
    best = np.full(len(idx), np.inf)
    reg = np.zeros(len(idx), dtype=bool)
    n_classes = stats.means.shape[0]
    for a, b in combinations(range(n_classes), 2):
        m1, m2 = stats.means[a][idx], stats.means[b][idx]
        S1 = stats.covs[a][idx[:, :, None], idx[:, None, :]]
        S2 = stats.covs[b][idx[:, :, None], idx[:, None, :]]
        bd, singular = bhattacharyya(m1, S1, m2, S2)
        better = bd < best
        best = np.where(better, bd, best)
        reg = np.where(better, singular, reg)
    return best, reg
