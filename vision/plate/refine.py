"""Doorplates, step 4 of :mod:`vision.plate.detect`: a rectangle hypothesis to a sub-pixel outline.

Grey-level profiles across each side of the hypothesis; on each, the outermost strong edge
within a border's width beyond the strongest, unless that makes the side's border much wider
than the others'; a line fitted to these points per side, outliers rejected; adjacent lines
intersected (:func:`refine`). With a camera model the points are undistorted first, and the
lines fitted where the plate's sides are straight.

Quads are (4, 2) float64 TL, TR, BR, BL, (x, y) pixels of the image (distorted pixels for a
camera frame); gradients are int16 Sobel sums (:func:`vision.corners.sobel_sums`).
"""

from functools import cache

import numpy as np

from vision.camera import CameraModel
from vision.plate.candidates import segment_support
from vision.plate.params import PlateParams

__all__ = ["bilinear", "corners_of", "fit_lines", "median", "refine", "undistort"]

_NEXT = [1, 2, 3, 0]  # each corner's successor around a quad
_STEP_PX = 0.5  # between samples of a profile


def median(a: np.ndarray) -> float:
    """The median (the upper one for an even count); np.median is slow on small arrays.

    Args:
        a: (N,) numbers, N >= 1.

    Returns:
        The element at N // 2 of the sorted array, as a float.
    """
    return float(np.partition(a, len(a) // 2)[len(a) // 2])


def bilinear(grey: np.ndarray, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Grey levels at sub-pixel points of an image, bilinearly interpolated, edges clamped.

    Args:
        grey: uint8 (H, W) image.
        x, y: float64 arrays of one shape, (x, y) px.

    Returns:
        float64, the shape of x.
    """
    h, w = grey.shape
    x = np.clip(x, 0.0, w - 1.001)
    y = np.clip(y, 0.0, h - 1.001)
    x0, y0 = x.astype(np.intp), y.astype(np.intp)
    fx, fy = x - x0, y - y0
    flat = grey.reshape(-1) if grey.flags.c_contiguous else np.ascontiguousarray(grey).reshape(-1)
    at = y0 * w + x0
    gx = 1 - fx
    top = flat.take(at) * gx + flat.take(at + 1) * fx
    at += w
    bottom = flat.take(at) * gx + flat.take(at + 1) * fx
    return top * (1 - fy) + bottom * fy


def fit_lines(p: np.ndarray, side: np.ndarray, n_sides: int = 4) -> list | None:
    """Total-least-squares lines, one per side label, outliers rejected.

    Up to three rounds: each side's line fitted to its points kept, and the points with
    residuals over 3 robust sigmas (from the median residual) dropped for the next.

    Args:
        p: (N, 2) float64 points.
        side: (N,) int labels 0 .. n_sides - 1.
        n_sides: how many sides.

    Returns:
        One (point (2,), unit direction (2,)) per side, or None when a side has fewer than 4
        points.
    """
    keep = np.ones(len(p), bool)
    lines: list = []
    # the points by side (as they come, from refine)
    by_side = np.arange(len(side)) if (side[1:] >= side[:-1]).all() else np.argsort(side)
    starts = np.searchsorted(side[by_side], np.arange(n_sides))
    for _ in range(3):
        wt = keep.astype(np.float64)
        count = np.bincount(side, wt, n_sides)
        if (count < 4).any():
            return None
        cx = np.bincount(side, wt * p[:, 0], n_sides) / count
        cy = np.bincount(side, wt * p[:, 1], n_sides) / count
        dx, dy = p[:, 0] - cx[side], p[:, 1] - cy[side]
        sxx = np.bincount(side, wt * dx * dx, n_sides)
        syy = np.bincount(side, wt * dy * dy, n_sides)
        sxy = np.bincount(side, wt * dx * dy, n_sides)
        angle = 0.5 * np.arctan2(2 * sxy, sxx - syy)
        ux, uy = np.cos(angle), np.sin(angle)
        r = np.abs(dx * uy[side] - dy * ux[side])
        # each side's (upper) median residual of the points kept: the rejected sort last
        ranked = np.where(keep, r, np.inf)[by_side]
        ranked = ranked[np.lexsort((ranked, side[by_side]))]
        mid = ranked[starts + count.astype(np.intp) // 2]
        limit = 3 * (1.4826 * mid + 0.2)
        lines = [(np.array([cx[s], cy[s]]), np.array([ux[s], uy[s]])) for s in range(n_sides)]
        before, keep = keep, r <= limit[side]
        if np.array_equal(keep, before):
            break  # the same points again: the same lines
    return lines


def undistort(camera: CameraModel, uv: np.ndarray) -> np.ndarray:
    """Distorted pixels to ideal ones, by ten fixed-point steps of the lens model.

    Args:
        camera: the lens model.
        uv: (N, 2) pixels of the image as taken.

    Returns:
        (N, 2) float64 ideal pixels.
    """
    # ten fixed-point steps converge to far under 0.01 px for lenses like the thesis's
    xy = camera.undistort_normalised(camera.pixels_to_normalised(uv), iterations=10)
    return camera.normalised_to_pixels(xy)


def corners_of(lines: list, camera: CameraModel | None) -> np.ndarray | None:
    """Where the lines of the sides meet: the corners of the outline.

    Args:
        lines: the sides top, right, bottom, left, each (point (2,), unit direction (2,)), in
            ideal pixels when there is a camera.
        camera: the lens model, or None.

    Returns:
        (4, 2) float64 TL, TR, BR, BL in the image's pixels (distorted again when there is a
        camera), or None when two adjacent sides are parallel.
    """
    c = np.array([p for p, _ in lines])
    d = np.array([u for _, u in lines])
    prev = [3, 0, 1, 2]  # side s-1 ends where side s starts
    a = np.stack([d[prev], -d], axis=2)  # (4, 2, 2): columns d1, -d2
    if (np.abs(np.linalg.det(a)) < 1e-9).any():
        return None
    along = np.linalg.solve(a, (c - c[prev])[:, :, None])[:, 0, 0]
    out = c[prev] + along[:, None] * d[prev]
    return out if camera is None else camera.distort_points(out)


def _side_medians(v: np.ndarray, good: np.ndarray, side: np.ndarray, empty: float) -> np.ndarray:
    """For each of the 4 sides, :func:`median` of v where good on it.

    Args:
        v: (P,) values; good: (P,) bool; side: (P,) sorted side labels 0-3.
        empty: the value for a side with none good.

    Returns:
        (4,) float64.
    """
    count = np.bincount(side, good, 4).astype(np.intp)
    ranked = np.where(good, v, np.inf)
    ranked = ranked[np.lexsort((ranked, side))]
    start = np.searchsorted(side, np.arange(4))
    return np.where(count > 0, ranked[np.minimum(start + count // 2, len(v) - 1)], empty)


@cache
def _along(n: int) -> np.ndarray:
    """Where along a side (8-48 places) its profiles are taken: fractions of it, read-only."""
    u = np.linspace(0.1, 0.9, n)
    u.setflags(write=False)
    return u


def _profiles(grey: np.ndarray, q: np.ndarray, lengths: np.ndarray, t: np.ndarray):
    """Grey-level profiles across the sides, at t px along the outward normal: (the
    profiles (P, T), their side labels (P,), bases (P, 2), outward normals (P, 2))."""
    e = q[_NEXT] - q
    n_samp = np.clip(lengths / 2, 8, 48).astype(int)
    u = np.concatenate([_along(int(n)) for n in n_samp])
    side = np.repeat(np.arange(4), n_samp)
    tang = e / lengths[:, None]
    out = np.stack([tang[:, 1], -tang[:, 0]], axis=1)[side]  # outward: the quad is clockwise
    base = q[side] + u[:, None] * e[side]
    prof = bilinear(
        grey, base[:, 0, None] + t * out[:, 0, None], base[:, 1, None] + t * out[:, 1, None]
    )
    return prof, side, base, out


def refine(
    grey: np.ndarray, q: np.ndarray, sx, sy, params: PlateParams, camera: CameraModel | None
) -> np.ndarray | None:
    """The sub-pixel outline of a hypothesis (step 4 of :mod:`vision.plate.detect`).

    Args:
        grey: uint8 (H, W) image.
        q: (4, 2) the hypothesis.
        sx, sy: int16 (H, W) Sobel sums of the image.
        params: edge_min, border_frac and the edge support parameters.
        camera: the lens model, or None.

    Returns:
        (4, 2) float64 corners, or None when no outline is found near the hypothesis.
    """
    e = q[_NEXT] - q
    lengths = np.hypot(e[:, 0], e[:, 1])
    height = (lengths[1] + lengths[3]) / 2
    reach = min(max(0.25 * height, 3.0), 20.0)
    border = max(2.0, params.border_frac * height)
    t = np.arange(-reach, reach + _STEP_PX / 2, _STEP_PX)  # along the outward normal
    pts, side = _outline_points(grey, q, lengths, t, border, params)
    if camera is not None:
        pts = undistort(camera, pts)
    lines = fit_lines(pts, side)
    if lines is None:
        return None
    refined = corners_of(lines, camera)
    if refined is None:
        return None
    refined = _keep_supported_sides(refined, q, lines, sx, sy, params, camera)
    if refined is None or not np.isfinite(refined).all():
        return None
    if np.abs(refined - q).max() > reach + border + 3:
        return None
    return refined


def _outline_points(
    grey: np.ndarray,
    q: np.ndarray,
    lengths: np.ndarray,
    t: np.ndarray,
    border: float,
    params: PlateParams,
) -> tuple[np.ndarray, np.ndarray]:
    """Where each profile across the sides crosses the outline, sub-pixel.

    On each profile, the outermost strong edge within ``border`` beyond the strongest; on a
    side whose border comes out much wider than the others', the edge nearest the others'
    width instead (or that width itself, with no edge near it).

    Args:
        grey: uint8 (H, W) image.
        q: (4, 2) the hypothesis; lengths: (4,) its sides' lengths, px.
        t: (T,) where the profiles are sampled along the outward normal, px, _STEP_PX apart.
        border: the widest border between face and outline, px.
        params: edge_min.

    Returns:
        (points (P, 2) float64 in the image's pixels, their side labels (P,) 0-3, sorted).
    """
    step = _STEP_PX
    last = len(t) - 1
    prof, side, base, out = _profiles(grey, q, lengths, t)
    deriv = np.zeros_like(prof)
    deriv[:, 1:-1] = (prof[:, 2:] - prof[:, :-2]) / (2 * step)
    deriv[:, 1:-1] = (deriv[:, :-2] + 2 * deriv[:, 1:-1] + deriv[:, 2:]) / 4
    mag = np.abs(deriv)
    every = np.arange(len(prof))
    strongest = mag.argmax(axis=1)
    smax = mag[every, strongest]
    peak = np.zeros_like(mag, dtype=bool)
    peak[:, 1:-1] = (mag[:, 1:-1] >= mag[:, :-2]) & (mag[:, 1:-1] >= mag[:, 2:])
    peak &= mag >= np.maximum(0.15 * smax, params.edge_min)[:, None]
    ts = t[strongest][:, None]
    peak &= (t >= ts) & (t <= ts + border)  # the strongest edge and those just beyond it
    idx = np.where(peak, np.arange(len(t)), -1).max(axis=1)  # the outermost
    good = (smax >= params.edge_min) & (idx > 0) & (idx < last)
    # A border is about as wide on every side: a side whose outermost edges lie much further
    # out than the others' has found something beyond the plate (a door frame behind it, a
    # poster beside it). There, take the edge nearest the others' border width beyond the
    # strongest, or, with none near, that width itself.
    offset = t[np.maximum(idx, 0)] - t[strongest]
    side_off = _side_medians(offset, good, side, 0.0)
    middle = np.sort(side_off)
    width = float((middle[1] + middle[2]) / 2)  # np.median's
    extrapolate = np.zeros(len(prof), bool)
    for k in np.flatnonzero(side_off > 1.5 * width + 1.5):
        on = side == k
        dist = np.where(peak[on], np.abs(t - (ts[on] + width)), np.inf)
        near = dist.argmin(axis=1)
        idx[on] = near
        extrapolate[on] = dist[np.arange(len(near)), near] > max(1.5, 0.5 * width)
        good[on] = (smax[on] >= params.edge_min) & (near > 0) & (near < last)
    # edges much weaker than the rest of their side are noise or something else
    chosen = mag[every, np.clip(idx, 0, last)]
    good &= chosen >= 0.3 * _side_medians(chosen, good, side, 0.0)[side]
    rows = np.flatnonzero(good)
    i = idx[rows]
    m0, m1, m2 = mag[rows, i - 1], mag[rows, i], mag[rows, i + 1]
    curv = m0 - 2 * m1 + m2
    sub = np.where(curv < 0, 0.5 * (m0 - m2) / np.where(curv < 0, curv, -1.0), 0.0)
    te = t[i] + np.clip(sub, -0.5, 0.5) * step
    ex = extrapolate[rows]
    te[ex] = t[strongest[rows][ex]] + width
    return base[rows] + te[:, None] * out[rows], side[rows]


def _keep_supported_sides(
    refined: np.ndarray,
    q: np.ndarray,
    lines: list,
    sx: np.ndarray,
    sy: np.ndarray,
    params: PlateParams,
    camera: CameraModel | None,
) -> np.ndarray | None:
    """The refined corners, with a fitted side less supported by edges than the hypothesis's
    own put back where the hypothesis had it.

    Args:
        refined, q: (4, 2) the refined outline and the hypothesis.
        lines: the fitted sides (point, unit direction), top, right, bottom, left; the sides
            put back are replaced in it.
        sx, sy: int16 (H, W) Sobel sums.
        params: the edge support parameters.
        camera: the lens model, or None.

    Returns:
        (4, 2) corners, or None when two adjacent sides come out parallel.
    """
    both = np.concatenate([refined, q])
    support = segment_support(both, both[[1, 2, 3, 0, 5, 6, 7, 4]], sx, sy, params, 1, 24)
    worse = np.flatnonzero(support[4:] > support[:4] + 0.1)
    if not len(worse):
        return refined
    ideal = q if camera is None else undistort(camera, q)
    for k in worse:
        d = ideal[(k + 1) % 4] - ideal[k]
        lines[k] = (ideal[k], d / max(float(np.hypot(*d)), 1e-9))
    return corners_of(lines, camera)
