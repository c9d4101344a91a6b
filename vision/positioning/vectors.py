"""Row-wise vector arithmetic for the few dozen lines of one image.

On arrays this small the cost of a numpy call, not of its arithmetic, dominates: these do what
``np.linalg.norm``, ``np.stack``, ``np.cross`` and ``np.triu_indices`` do, in a fraction of the
time. :mod:`vision.positioning.planes` and :mod:`vision.positioning.vanishing` share them.
"""

from functools import lru_cache

import numpy as np

__all__ = ["columns", "cross", "norm", "pairs", "unit"]


def unit(v: np.ndarray) -> np.ndarray:
    """Rows scaled to unit length.

    Args:
        v: (..., k) float64 vectors along the last axis.

    Returns:
        (..., k) float64, each vector divided by its Euclidean length.
    """
    return v / np.sqrt(np.add.reduce(v * v, axis=-1, keepdims=True))  # .sum(), less overhead


def norm(v: np.ndarray) -> np.ndarray:
    """Euclidean lengths of vectors along the last axis.

    Args:
        v: (..., k) float64.

    Returns:
        (...) float64.
    """
    return np.sqrt(np.add.reduce(v * v, axis=-1))


def columns(*cols) -> np.ndarray:
    """The (N, k) array of k columns: ``np.stack(cols, axis=1)`` in a third of its time.

    Args:
        *cols: k arrays, all (N,), or k numbers (then the result is (k,)).

    Returns:
        (N, k) (or (k,)) contiguous array of the columns' common dtype.
    """
    return np.array(cols).T.copy()


@lru_cache(maxsize=32)
def pairs(n: int) -> tuple[np.ndarray, np.ndarray]:
    """``np.triu_indices(n, 1)``, the pairs i < j of n things, made once for each n.

    Args:
        n: how many things, >= 0.

    Returns:
        (i, j), two read-only (n (n - 1) / 2,) int64 arrays shared by every caller.
    """
    i, j = np.triu_indices(n, 1)
    i.setflags(write=False)  # shared by every caller
    j.setflags(write=False)
    return i, j


def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Cross product of vectors (3,) or rows (N, 3) (``np.cross`` is many times slower on small
    arrays).

    Args:
        a, b: float64 (3,) or (N, 3), broadcasting as numpy does.

    Returns:
        float64 (3,) or (N, 3).
    """
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    return columns(a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0)
