"""Peaks of a response map: non-maximum suppression and sub-pixel refinement.

:func:`non_max_suppression` finds the local maxima above a threshold as
``skimage.feature.corner_peaks`` does: candidates are the pixels equal to the maximum of their
window; visited from the strongest down, each kept peak suppresses the others within
``nms_px`` (Chebyshev distance), so plateaus give one peak. :func:`subpixel_peaks` refines them.
The Harris detector (:mod:`vision.corners`) uses both; ``docs/doorplates.md`` describes them.
"""

import math

import cv2
import numpy as np

from vision._validate import px_at_least
from vision.errors import ImageError, ParameterError

__all__ = ["non_max_suppression", "subpixel_peaks", "suppress"]


def non_max_suppression(
    response: np.ndarray,
    nms_px: int = 3,
    *,
    threshold_rel: float | None = 0.01,
    threshold_abs: float | None = None,
    border_px: int | None = None,
) -> tuple[np.ndarray, float]:
    """Local maxima of a response map, as ``skimage.feature.corner_peaks`` finds them.

    Args:
        response: float (H, W) map, e.g. from :func:`harris_response`.
        nms_px: suppression radius: a kept peak suppresses every other within this Chebyshev
            distance, px, >= 1.
        threshold_rel: a peak must exceed this fraction (0-1) of the largest response.
        threshold_abs: and this absolute value (default 0: only positive responses, i.e.
            corners rather than edges).
        border_px: peaks closer than this to the image's edge are dropped (default nms_px).

    Returns:
        ((N, 2) int64 (x, y) of the peaks, strongest first; the threshold used).

    Raises:
        ImageError: a response that is not a finite 2-D float array.
        ParameterError: a radius or threshold out of range.
    """
    if (
        not isinstance(response, np.ndarray)
        or response.ndim != 2
        or response.dtype.kind != "f"
        or not np.isfinite(response).all()
    ):
        raise ImageError("response must be a finite 2-D float array; pass harris_response(...)")
    return suppress(response, nms_px, threshold_rel, threshold_abs, border_px)


def suppress(
    response: np.ndarray,
    nms_px: int,
    threshold_rel: float | None,
    threshold_abs: float | None,
    border_px: int | None,
) -> tuple[np.ndarray, float]:
    """:func:`non_max_suppression` for a response known to be a finite float (H, W) map.

    The caller that made the response spares the scan for NaN (a full frame's worth).

    Args:
        response: finite float (H, W) map.
        nms_px: suppression radius, px, >= 1.
        threshold_rel: a peak must exceed this fraction (0-1) of the largest response, or None.
        threshold_abs: and this absolute value (None: 0).
        border_px: peaks closer than this to the map's edge are dropped (None: nms_px).

    Returns:
        ((N, 2) int64 (x, y) of the peaks, strongest first; the threshold used).

    Raises:
        ParameterError: a radius or threshold out of range.
    """
    nms_px = px_at_least(nms_px, "nms_px", 1)
    border_px = nms_px if border_px is None else px_at_least(border_px, "border_px", 0)
    if threshold_rel is not None and not (
        isinstance(threshold_rel, int | float | np.floating) and 0 <= threshold_rel < 1
    ):
        raise ParameterError(f"threshold_rel = {threshold_rel!r}; give a fraction in [0, 1)")
    if threshold_abs is not None and not (
        isinstance(threshold_abs, int | float | np.floating) and math.isfinite(threshold_abs)
    ):
        raise ParameterError(f"threshold_abs = {threshold_abs!r}; give a finite number")
    threshold = 0.0 if threshold_abs is None else float(threshold_abs)
    if threshold_rel is not None:
        threshold = max(threshold, float(threshold_rel) * float(response.max()))
    size = 2 * nms_px + 1
    response = response.astype(np.float32, copy=False)
    local_max = cv2.dilate(response, np.ones((size, size), np.uint8))
    peak = cv2.compare(response, local_max, cv2.CMP_GE)  # uint8 masks: fewer page faults
    cv2.bitwise_and(peak, cv2.compare(response, threshold, cv2.CMP_GT), dst=peak)
    h, w = response.shape
    if border_px > 0:
        peak[:border_px] = peak[h - border_px :] = 0
        peak[:, :border_px] = peak[:, w - border_px :] = 0
    found = cv2.findNonZero(peak)  # row-major, as np.nonzero, and many times faster
    if found is None:
        return np.zeros((0, 2), np.int64), threshold
    found = found.reshape(-1, 2).astype(np.intp)  # (N, 1, 2) in OpenCV 4, (N, 2) in 5
    xs, ys = found[:, 0], found[:, 1]
    value = response[ys, xs]
    order = np.argsort(-value, kind="stable")
    xs, ys, value = xs[order], ys[order], value[order]
    keep = np.ones(len(xs), bool)
    # Two candidates within nms_px of each other are each the maximum of a window holding
    # the other: they are equal, on a plateau. Only those sharing their value with another
    # can suppress or be suppressed; among them, suppress greedily, strongest first (stably),
    # as corner_peaks does.
    shared = np.zeros(len(xs), bool)
    same = value[1:] == value[:-1]
    shared[1:] |= same
    shared[:-1] |= same
    tied = np.flatnonzero(shared)
    tx, ty = xs[tied], ys[tied]
    alive = np.ones(len(tied), bool)
    for i in range(len(tied)):
        if alive[i]:
            near = (np.abs(tx[i + 1 :] - tx[i]) <= nms_px) & (np.abs(ty[i + 1 :] - ty[i]) <= nms_px)
            alive[i + 1 :] &= ~near
    keep[tied] = alive
    return np.stack([xs[keep], ys[keep]], axis=1).astype(np.int64), threshold


def subpixel_peaks(response: np.ndarray, xy: np.ndarray) -> np.ndarray:
    """Peaks refined to sub-pixel by a parabola through each and its two neighbours, per axis.

    Args:
        response: float (H, W) map.
        xy: (N, 2) int64 (x, y) of its peaks.

    Returns:
        (N, 2) float64 (x, y), each within 0.5 px of its peak (neighbours beyond the map's edge
        are the peak itself).
    """
    h, w = response.shape
    x, y = xy[:, 0], xy[:, 1]
    flat = response.reshape(-1)
    at = y * w + x
    # (N, 2): the neighbours before and after, along x and along y (clamped at the edges)
    before = np.stack([np.where(x > 0, at - 1, at), np.where(y > 0, at - w, at)], axis=1)
    after = np.stack([np.where(x < w - 1, at + 1, at), np.where(y < h - 1, at + w, at)], axis=1)
    lo = flat.take(before).astype(np.float64)
    hi = flat.take(after).astype(np.float64)
    c = flat.take(at).astype(np.float64)[:, None]
    curv = lo - 2 * c + hi
    with np.errstate(divide="ignore", invalid="ignore"):
        off = np.where(curv < 0, 0.5 * (lo - hi) / curv, 0.0)
    return xy + np.minimum(np.maximum(off, -0.5), 0.5)
