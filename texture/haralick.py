"""The 14 texture features of Haralick, Shanmugam and Dinstein (1973), the thesis's Appendix I.

Computed for any stack of co-occurrence matrices at once (no loop over matrices), with grey
levels numbered from 0 as they are stored and natural logarithms (entropies in nats, 0 ln 0 = 0),
in the order of :data:`HARALICK_NAMES`. Every formula, and the choice made where the literature
differs (correlation of a uniform region, the sum average's offset, the sum variance misprint,
the difference variance, mcc from singular values), is in ``docs/texture.md``.
"""

from collections.abc import Sequence
from functools import cached_property

import numpy as np
from scipy.special import xlogy

from texture.errors import FeatureNameError, ImageInputError

__all__ = ["HARALICK_LONG_NAMES", "HARALICK_NAMES", "haralick"]

HARALICK_NAMES: tuple[str, ...] = (
    "asm",
    "con",
    "cor",
    "var",
    "idm",
    "savg",
    "svar",
    "sent",
    "ent",
    "dvar",
    "dent",
    "imc1",
    "imc2",
    "mcc",
)

HARALICK_LONG_NAMES: dict[str, str] = {
    "asm": "angular second moment",
    "con": "contrast",
    "cor": "correlation",
    "var": "sum of squares: variance",
    "idm": "inverse difference moment",
    "savg": "sum average",
    "svar": "sum variance",
    "sent": "sum entropy",
    "ent": "entropy",
    "dvar": "difference variance",
    "dent": "difference entropy",
    "imc1": "information measure of correlation 1",
    "imc2": "information measure of correlation 2",
    "mcc": "maximal correlation coefficient",
}


def _entropy(p: np.ndarray, axes: tuple[int, ...]) -> np.ndarray:
    return -xlogy(p, p).sum(axis=axes)


def haralick(P: np.ndarray, features: Sequence[str] = HARALICK_NAMES) -> np.ndarray:
    """Haralick's texture features of every co-occurrence matrix in a stack.

    Args:
        P: array (..., Ng, Ng) of co-occurrence matrices, counts or probabilities; each is
            normalised to sum 1 here.
        features: which features, by short name, in the order wanted; all 14 by default. Only
            what they need is computed (``mcc``, a batched SVD, is the costliest).

    Returns:
        float64 array (..., len(features)); with the default, (..., 14) in the order of
        :data:`HARALICK_NAMES`, the order of the thesis's Appendix I and of Haralick's paper.

    Raises:
        ImageInputError: when P is not a stack of square matrices, has a negative entry, or a
            matrix sums to zero.
        FeatureNameError: for a name not in :data:`HARALICK_NAMES`.
    """
    P = np.asarray(P, dtype=np.float64)
    if P.ndim < 2 or P.shape[-1] != P.shape[-2] or P.shape[-1] < 2:
        raise ImageInputError(
            f"co-occurrence matrices must have shape (..., Ng, Ng) with Ng >= 2, got {P.shape}"
        )
    if (P < 0).any():
        raise ImageInputError(
            f"co-occurrence matrices hold negative entries (smallest {P.min():g}); pass counts "
            "or probabilities"
        )
    for name in features:
        if name not in HARALICK_LONG_NAMES:
            raise FeatureNameError(
                f"unknown Haralick feature {name!r}; use one of {', '.join(HARALICK_NAMES)}"
            )
    total = P.sum(axis=(-2, -1), keepdims=True)
    if (total <= 0).any():
        raise ImageInputError(
            "a co-occurrence matrix sums to zero (no pixel pairs); use a larger region or a "
            "smaller distance"
        )
    terms = _Terms(P / total)
    out = np.empty((*P.shape[:-2], len(features)))
    for k, name in enumerate(features):
        out[..., k] = getattr(terms, name)
    return out


class _Terms:
    """Features and the intermediate sums they share, each computed once, on first use."""

    def __init__(self, p: np.ndarray) -> None:
        self.p = p
        self.ng = p.shape[-1]
        self.flat = p.reshape(*p.shape[:-2], self.ng * self.ng)
        levels = np.arange(self.ng, dtype=np.float64)
        self.levels = levels
        self.i = levels[:, None]
        self.j = levels[None, :]

    @cached_property
    def px(self) -> np.ndarray:
        return self.p.sum(axis=-1)

    @cached_property
    def py(self) -> np.ndarray:
        return self.p.sum(axis=-2)

    @cached_property
    def mu_x(self) -> np.ndarray:
        return self.px @ self.levels

    @cached_property
    def mu_y(self) -> np.ndarray:
        return self.py @ self.levels

    @cached_property
    def var_x(self) -> np.ndarray:
        return np.maximum(self.px @ self.levels**2 - self.mu_x**2, 0.0)

    @cached_property
    def var_y(self) -> np.ndarray:
        return np.maximum(self.py @ self.levels**2 - self.mu_y**2, 0.0)

    def _collapse(self, index: np.ndarray, size: int) -> np.ndarray:
        onehot = np.zeros((self.ng * self.ng, size))
        onehot[np.arange(self.ng * self.ng), index.astype(np.intp).ravel()] = 1.0
        return self.flat @ onehot

    @cached_property
    def p_sum(self) -> np.ndarray:
        return self._collapse(self.i + self.j, 2 * self.ng - 1)

    @cached_property
    def p_diff(self) -> np.ndarray:
        return self._collapse(np.abs(self.i - self.j), self.ng)

    @cached_property
    def outer(self) -> np.ndarray:
        return self.px[..., :, None] * self.py[..., None, :]

    @cached_property
    def asm(self) -> np.ndarray:
        return (self.flat * self.flat).sum(axis=-1)

    @cached_property
    def con(self) -> np.ndarray:
        return self.p_diff @ np.arange(self.ng, dtype=np.float64) ** 2

    @cached_property
    def cor(self) -> np.ndarray:
        sxy = np.sqrt(self.var_x * self.var_y)
        cov = self.flat @ (self.i * self.j).ravel() - self.mu_x * self.mu_y
        uniform = sxy <= 1e-15
        return np.where(uniform, 1.0, cov / np.where(uniform, 1.0, sxy))

    @cached_property
    def var(self) -> np.ndarray:
        return self.var_x

    @cached_property
    def idm(self) -> np.ndarray:
        return self.flat @ (1.0 / (1.0 + (self.i - self.j) ** 2)).ravel()

    @cached_property
    def savg(self) -> np.ndarray:
        return self.p_sum @ np.arange(2 * self.ng - 1, dtype=np.float64)

    @cached_property
    def svar(self) -> np.ndarray:
        k = np.arange(2 * self.ng - 1, dtype=np.float64)
        return np.maximum(self.p_sum @ k**2 - self.savg**2, 0.0)

    @cached_property
    def sent(self) -> np.ndarray:
        return _entropy(self.p_sum, (-1,))

    @cached_property
    def ent(self) -> np.ndarray:
        return _entropy(self.flat, (-1,))

    @cached_property
    def dvar(self) -> np.ndarray:
        k = np.arange(self.ng, dtype=np.float64)
        return np.maximum(self.p_diff @ k**2 - (self.p_diff @ k) ** 2, 0.0)

    @cached_property
    def dent(self) -> np.ndarray:
        return _entropy(self.p_diff, (-1,))

    @cached_property
    def hxy2(self) -> np.ndarray:
        return _entropy(self.outer, (-2, -1))

    @cached_property
    def imc1(self) -> np.ndarray:
        hx = _entropy(self.px, (-1,))
        hy = _entropy(self.py, (-1,))
        hxy1 = -xlogy(self.p, self.outer).sum(axis=(-2, -1))
        hmax = np.maximum(hx, hy)
        nothing = hmax <= 0
        return np.where(nothing, 0.0, (self.ent - hxy1) / np.where(nothing, 1.0, hmax))

    @cached_property
    def imc2(self) -> np.ndarray:
        return np.sqrt(np.clip(1.0 - np.exp(-2.0 * (self.hxy2 - self.ent)), 0.0, None))

    @cached_property
    def mcc(self) -> np.ndarray:
        with np.errstate(divide="ignore"):
            scale = 1.0 / np.sqrt(self.outer)
        scale[~np.isfinite(scale)] = 0.0
        return np.linalg.svd(self.p * scale, compute_uv=False)[..., 1]
