"""Image lines as planes through the camera, and the Manhattan frame of a corridor.

An image line, undistorted, is the trace of a plane through the optical centre (its
interpretation plane), with unit normal n = p0 x p1 for two rays p0, p1 through the line. A
direction d in space (the vertical, the corridor's axis) has its vanishing point where every
line along d meets, and n . d = 0 for each of them. A corridor is a Manhattan world: its lines
run along three orthogonal directions, the columns of the rotation M = R_cam_C from the
corridor frame C (x along the corridor, y left, z up) to the camera frame.

- :func:`plane_lines`: Hough segments (distorted pixels) -> lines: end points undistorted with
  the camera model (points only; integer points through its cached per-pixel map), collinear
  pieces merged, and each line refitted to its own Canny pixels (undistorted) by total least
  squares, which gives its direction to a few hundredths of a degree and that direction's
  variance.
- :func:`vertical_direction`, :func:`corridor_direction`: the first estimates.
- :func:`fit_frame`: Gauss-Newton on M over all lines of the three directions. A line's residual
  is the angle between it and the great circle from its midpoint to its vanishing point,
  weighted by the inverse of its direction's variance with a Cauchy taper beyond 3
  standard deviations; lines are reassigned to directions between iterations. The covariance
  of the rotation is s^2 (J^T W J)^-1, with s^2 the weighted residual variance (at least 1).
- :func:`euler`: roll, pitch and heading of the camera body in C, R_C_body = R_z(heading)
  R_y(pitch) R_x(roll) as in :mod:`vision.mount`, and :func:`euler_cov` their covariance.
"""

import math
from dataclasses import dataclass

import cv2
import numpy as np

from vision.camera import CameraModel
from vision.mount import OPTICAL_FROM_BODY

__all__ = [
    "FrameFit",
    "PlaneLines",
    "corridor_direction",
    "euler",
    "euler_cov",
    "fit_frame",
    "plane_lines",
    "vertical_direction",
]

ALONG, ACROSS, VERTICAL, NONE = 0, 1, 2, -1
_MIN_PIXEL_SD = 0.3  # px: Canny's pixel grid, the floor of a line fit's scatter
_EDGE_SD_RAD = math.radians(0.1)  # real edges are not perfectly straight: a floor per line
_CAUCHY = 3.0  # residuals beyond 3 standard deviations are tapered


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.sqrt((v * v).sum(axis=-1, keepdims=True))


def _norm(v: np.ndarray) -> np.ndarray:
    return np.sqrt((v * v).sum(axis=-1))


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Cross product over the last axis (np.cross is many times slower on small arrays)."""
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    return np.stack([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0], axis=-1)


def rodrigues(w: np.ndarray) -> np.ndarray:
    """Rotation matrix of a rotation vector (axis times angle, rad)."""
    theta = float(_norm(w))
    if theta < 1e-12:
        return np.eye(3)
    k = w / theta
    kx = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    return np.eye(3) + math.sin(theta) * kx + (1 - math.cos(theta)) * kx @ kx


@dataclass(frozen=True)
class PlaneLines:
    """Lines of one image (M of them).

    Attributes:
        normal: (M, 3) unit normals of the interpretation planes, camera frame.
        mid: (M, 3) unit rays through the lines' midpoints.
        length: (M,) undistorted length, px.
        ideal: (M, 4) end points in the undistorted image, x0, y0, x1, y1 (px).
        image: (M, 4) the same end points in the image as taken (distorted px).
        var: (M,) variance of each line's direction, rad^2.
    """

    normal: np.ndarray
    mid: np.ndarray
    length: np.ndarray
    ideal: np.ndarray
    image: np.ndarray
    var: np.ndarray

    def __len__(self) -> int:
        return len(self.length)

    def take(self, idx: np.ndarray) -> "PlaneLines":
        return PlaneLines(
            self.normal[idx],
            self.mid[idx],
            self.length[idx],
            self.ideal[idx],
            self.image[idx],
            self.var[idx],
        )

    @property
    def angle_deg(self) -> np.ndarray:
        """Angle in the undistorted image, [0, 180), 90 vertical (as :class:`Segment`)."""
        d = self.ideal
        return np.degrees(np.arctan2(d[:, 1] - d[:, 3], d[:, 2] - d[:, 0])) % 180.0


def _ideal_px(camera: CameraModel, uv: np.ndarray) -> np.ndarray:
    """Undistorted pixels of image points (N, 2): whole pixels from the camera model's cached
    per-pixel map, others by its iteration."""
    w, h = camera.size
    ui, vi = uv[:, 0].astype(np.int64), uv[:, 1].astype(np.int64)
    whole = (ui == uv[:, 0]) & (vi == uv[:, 1]) & (ui >= 0) & (vi >= 0) & (ui < w) & (vi < h)
    if not whole.all():
        return camera.undistort_points(uv)
    mx, my = camera.distort_maps()  # distorted pixel -> ideal pixel
    return np.stack([mx[vi, ui], my[vi, ui]], axis=1).astype(np.float64)


def _rays(camera: CameraModel, ideal: np.ndarray) -> np.ndarray:
    xy = camera.pixels_to_normalised(ideal)
    return np.concatenate([xy, np.ones((*xy.shape[:-1], 1))], axis=-1)


def _supported(p0, p1, near: np.ndarray, camera: CameraModel) -> np.ndarray:
    """Share of the points every 2 px along each ideal segment p0 -> p1 (K, 2) that lie on an
    edge pixel (of the dilated map ``near``, in the image as taken)."""
    length = _norm(p1 - p0)
    counts = np.maximum((length / 2.0).astype(np.int64), 1)
    which = np.repeat(np.arange(len(p0)), counts)
    t = (np.arange(counts.sum()) - np.repeat(np.cumsum(counts) - counts, counts) + 0.5) / counts[
        which
    ]
    uv = camera.distort_points(p0[which] + t[:, None] * (p1 - p0)[which])
    h, w = near.shape
    x, y = np.rint(uv[:, 0]).astype(np.int64), np.rint(uv[:, 1]).astype(np.int64)
    inside = (x >= 0) & (y >= 0) & (x < w) & (y < h)
    on = np.zeros(len(t))
    on[inside] = near[y[inside], x[inside]] > 0
    return np.bincount(which, on, len(p0)) / counts


def _merge(a, b, length, merge_px: float, gap_px: float, steep: np.ndarray, edge_near, camera):
    """Groups of collinear pieces (ideal end points a, b): the four ends of two pieces within
    merge_px of the chord through the two furthest apart, and the pieces no further apart
    along it than gap_px or the longer piece (pieces on both sides of a vanishing point lie on
    one image line but are different lines in space), unless both are steep (their vanishing
    point lies far outside the image) and Canny pixels (``edge_near``, dilated) run along most
    of the gap. Returns (groups, label per piece)."""
    n = len(a)
    u = (b - a) / np.maximum(length, 1e-9)[:, None]
    # distance of piece j's ends from piece i's line, (i, j)
    da = np.abs(
        u[:, None, 0] * (a[None, :, 1] - a[:, None, 1])
        - u[:, None, 1] * (a[None, :, 0] - a[:, None, 0])
    )
    db = np.abs(
        u[:, None, 0] * (b[None, :, 1] - a[:, None, 1])
        - u[:, None, 1] * (b[None, :, 0] - a[:, None, 0])
    )
    candidate = np.maximum(da, db) <= 2 * merge_px
    longer = length[:, None] >= length[None, :]
    close = np.where(longer, candidate, candidate.T)
    i, j = np.nonzero(np.triu(close, 1))
    if len(i):
        # all four ends within merge_px of the chord through the two furthest apart: a short
        # piece's own direction is too uncertain to extend it far
        ends = np.stack([a[i], b[i], a[j], b[j]], axis=1)  # (K, 4, 2)
        d2 = ((ends[:, :, None] - ends[:, None]) ** 2).sum(axis=3)  # (K, 4, 4)
        far = d2.reshape(len(i), 16).argmax(axis=1)
        p0 = ends[np.arange(len(i)), far // 4]
        p1 = ends[np.arange(len(i)), far % 4]
        v = (p1 - p0) / np.maximum(_norm(p1 - p0), 1e-9)[:, None]
        rel = ends - p0[:, None]
        off = np.abs(rel[:, :, 0] * v[:, None, 1] - rel[:, :, 1] * v[:, None, 0]).max(axis=1)
        # the gap between them along the chord
        t = (rel * v[:, None]).sum(axis=2)  # (K, 4)
        lo_i, hi_i = t[:, :2].min(axis=1), t[:, :2].max(axis=1)
        lo_j, hi_j = t[:, 2:].min(axis=1), t[:, 2:].max(axis=1)
        gap = np.maximum(lo_j - hi_i, lo_i - hi_j)
        longest = np.maximum(length[i], length[j])
        ok = (off <= merge_px) & ((gap <= np.maximum(gap_px, longest)) | (steep[i] & steep[j]))
        # across a long gap the edge must go on: Canny pixels along most of it
        wide = np.flatnonzero(ok & (gap > gap_px))
        if len(wide):
            g0 = np.where(lo_j[wide] > hi_i[wide], hi_i[wide], hi_j[wide])
            start = p0[wide] + g0[:, None] * v[wide]
            stop = start + gap[wide][:, None] * v[wide]
            ok[wide] = _supported(start, stop, edge_near, camera) >= 0.8
        i, j = i[ok], j[ok]
    parent = list(range(n))

    def root(k: int) -> int:
        while parent[k] != k:
            parent[k] = parent[parent[k]]
            k = parent[k]
        return k

    for p, q in zip(i.tolist(), j.tolist(), strict=True):
        rp, rq = root(p), root(q)
        if rp != rq:
            parent[max(rp, rq)] = min(rp, rq)
    roots = np.array([root(k) for k in range(n)], dtype=np.int64)
    uniq, label = np.unique(roots, return_inverse=True)
    return len(uniq), label


def plane_lines(
    segments: np.ndarray,
    edges: np.ndarray,
    camera: CameraModel,
    merge_px: float = 2.0,
    gap_px: float = 20.0,
    steep_deg: float = 20.0,
) -> PlaneLines:
    """Hough segments -> merged, refitted lines as interpretation planes.

    Args:
        segments: (N, 4) x0, y0, x1, y1 in the image as taken (distorted px).
        edges: the uint8 Canny map (H, W) the segments came from.
        camera: the camera model (size H x W).
        merge_px, gap_px: a piece whose ends lie within merge_px of a longer piece's line
            (undistorted px), and no further from it along the line than gap_px or the longer
            piece's length, is part of the same line; pieces within steep_deg of vertical
            merge across any gap along which the Canny pixels go on.
    """
    n = len(segments)
    ideal = _ideal_px(camera, segments.reshape(-1, 2)).reshape(n, 2, 2)
    a, b = ideal[:, 0], ideal[:, 1]
    length = _norm(b - a)
    steep = np.abs(np.degrees(np.arctan2(b[:, 0] - a[:, 0], np.abs(b[:, 1] - a[:, 1])))) < steep_deg
    near = cv2.dilate(edges, np.ones((3, 3), np.uint8))  # an edge may wander by a pixel
    groups, label = _merge(a, b, length, merge_px, gap_px, steep, near, camera)
    # extent of each group: its two extreme end points along its longest piece
    order = np.lexsort((-length, label))  # by group, longest first
    ref = order[np.unique(label[order], return_index=True)[1]]  # each group's longest piece
    u = (b[ref] - a[ref]) / length[ref, None]
    ends = ideal.reshape(-1, 2)
    g2 = np.repeat(label, 2)
    t = np.einsum("ij,ij->i", ends - a[ref][g2], u[g2])
    lo = np.full(groups, np.inf)
    hi = np.full(groups, -np.inf)
    np.minimum.at(lo, g2, t)
    np.maximum.at(hi, g2, t)
    first = np.full(groups, -1)
    last = np.full(groups, -1)
    idx = np.arange(2 * n)
    first[g2[t == lo[g2]]] = idx[t == lo[g2]]
    last[g2[t == hi[g2]]] = idx[t == hi[g2]]
    g_ideal = np.concatenate([ends[first], ends[last]], axis=1)
    img = segments.reshape(-1, 2)
    g_image = np.concatenate([img[first], img[last]], axis=1)
    g_len = hi - lo
    normal_g, var, g_ideal = _refit(segments, label, groups, edges, camera, g_ideal, g_len)
    mid = _unit(_unit(_rays(camera, g_ideal[:, :2])) + _unit(_rays(camera, g_ideal[:, 2:])))
    return PlaneLines(normal_g, mid, g_len, g_ideal, g_image, var)


def _refit(segments, label, groups, edges, camera, g_ideal, g_len):
    """Each line fitted to its own Canny pixels in the undistorted image (total least squares).

    Of the Canny pixels within 3 px of the line's Hough pieces, the first fit takes those
    within 1.5 px of the line through the extreme Hough end points, the second those within
    1 px of the first fit (so that the pieces' quantised angles do not pull the fit). Returns the
    planes' normals and the lines' direction variances (rad^2): the pixels' scatter over their
    spread along the line, plus a floor for edges that are not perfectly straight."""
    h, w = edges.shape
    wide = np.zeros((h, w), np.int32)
    for (x0, y0, x1, y1), k in zip(segments.astype(np.int64).tolist(), label.tolist(), strict=True):
        cv2.line(wide, (x0, y0), (x1, y1), k + 1, 7)
    # x, y of the edge pixels: (N, 1, 2) in OpenCV 4, (N, 2) in 5, None when there are none;
    # ten times faster than numpy's nonzero
    found = cv2.findNonZero(edges)
    xy = np.zeros((0, 2), np.int64) if found is None else found.reshape(-1, 2).astype(np.int64)
    flat = xy[:, 1] * w + xy[:, 0]
    g = wide.ravel()[flat] - 1
    flat, g = flat[g >= 0], g[g >= 0]
    mx, my = camera.distort_maps()
    x = mx.ravel()[flat].astype(np.float64)
    y = my.ravel()[flat].astype(np.float64)
    # first fit: the pixels within 1.5 px of the line through the group's extreme Hough ends
    a, b = g_ideal[:, :2], g_ideal[:, 2:]
    u = (b - a) / np.maximum(_norm(b - a), 1e-9)[:, None]
    off = (y - a[g, 1]) * u[g, 0] - (x - a[g, 0]) * u[g, 1]
    weight = (np.abs(off) <= 1.5).astype(np.float64)
    for cut in (1.0, None):
        cnt = np.bincount(g, weight, groups)
        safe = np.maximum(cnt, 1)
        mxg = np.bincount(g, weight * x, groups) / safe
        myg = np.bincount(g, weight * y, groups) / safe
        dx, dy = x - mxg[g], y - myg[g]
        sxx = np.bincount(g, weight * dx * dx, groups)
        syy = np.bincount(g, weight * dy * dy, groups)
        sxy = np.bincount(g, weight * dx * dy, groups)
        theta = 0.5 * np.arctan2(2 * sxy, sxx - syy)  # direction of the largest spread
        ux, uy = np.cos(theta), np.sin(theta)
        if cut is not None:
            weight = (np.abs(dy * ux[g] - dx * uy[g]) <= cut).astype(np.float64)
    s_tt = sxx * ux * ux + 2 * sxy * ux * uy + syy * uy * uy
    s_dd = sxx * uy * uy - 2 * sxy * ux * uy + syy * ux * ux
    pixel_var = np.maximum(s_dd / np.maximum(cnt - 2, 1), _MIN_PIXEL_SD**2)
    var = pixel_var / np.maximum(s_tt, 1e-9) + _EDGE_SD_RAD**2
    # the line's end points: the extreme Hough ends, moved onto the fitted line
    c = np.stack([mxg, myg], axis=1)
    u = np.stack([ux, uy], axis=1)
    p0 = c + ((a - c) * u).sum(axis=1, keepdims=True) * u
    p1 = c + ((b - c) * u).sum(axis=1, keepdims=True) * u
    fit_ok = (cnt >= 3) & (s_tt > 0)
    p0 = np.where(fit_ok[:, None], p0, a)
    p1 = np.where(fit_ok[:, None], p1, b)
    var = np.where(fit_ok, var, 2.0 / np.maximum(g_len, 1.0) ** 2 + _EDGE_SD_RAD**2)
    normal = _unit(_cross(_rays(camera, p0), _rays(camera, p1)))
    return normal, var, np.concatenate([p0, p1], axis=1)


def grow(
    lines: PlaneLines,
    idx: np.ndarray,
    edges: np.ndarray,
    camera: CameraModel,
    max_gap_px: int = 6,
) -> PlaneLines:
    """The lines idx extended along themselves over the Canny pixels that continue them (gaps
    up to max_gap_px): the probabilistic Hough transform leaves long edges in pieces, and a
    door edge's extent says where it stands."""
    idx = np.asarray(idx, dtype=np.int64)
    p0, p1 = lines.ideal[idx, :2], lines.ideal[idx, 2:]
    L = _norm(p1 - p0)
    idx, p0, L = idx[L >= 1], p0[L >= 1], L[L >= 1]
    if len(idx) == 0:
        return lines
    u = (lines.ideal[idx, 2:] - p0) / L[:, None]
    w, h = camera.size
    # sample each line every pixel where it crosses the image (ideal box, with a margin)
    lo_box, hi_box = np.array([-0.1 * w, -0.1 * h]), np.array([1.1 * w, 1.1 * h])
    with np.errstate(divide="ignore", invalid="ignore"):
        ta, tb = (lo_box - p0) / u, (hi_box - p0) / u
    t_lo = np.nanmax(np.where(np.isfinite(ta), np.minimum(ta, tb), -np.inf), axis=1)
    t_hi = np.nanmin(np.where(np.isfinite(ta), np.maximum(ta, tb), np.inf), axis=1)
    t_lo, t_hi = np.minimum(np.floor(t_lo), 0.0), np.maximum(np.ceil(t_hi), L)
    step = 2.0  # px; gaps up to max_gap_px are bridged anyway
    counts = ((t_hi - t_lo) / step).astype(np.int64) + 1
    line_of = np.repeat(np.arange(len(idx)), counts)
    offsets = np.cumsum(counts) - counts
    t = t_lo[line_of] + step * (np.arange(counts.sum()) - np.repeat(offsets, counts))
    uv = camera.distort_points(p0[line_of] + t[:, None] * u[line_of])
    x, y = np.rint(uv[:, 0]).astype(np.int64), np.rint(uv[:, 1]).astype(np.int64)
    inside = (x >= 0) & (y >= 0) & (x < w) & (y < h)
    near = cv2.dilate(edges, np.ones((3, 3), np.uint8))  # the line may wander by a pixel
    on = np.zeros(len(t), bool)
    on[inside] = near[y[inside], x[inside]] > 0
    # runs of edge samples along each line, broken by gaps longer than max_gap_px
    pk, pt = line_of[on], t[on]  # by line, then along it
    ideal, image, length = lines.ideal.copy(), lines.image.copy(), lines.length.copy()
    if len(pt):
        brk = np.ones(len(pt), bool)
        brk[1:] = (pk[1:] != pk[:-1]) | (np.diff(pt) > max_gap_px)
        run = np.cumsum(brk) - 1
        run_first = np.flatnonzero(brk)
        run_last = np.append(run_first[1:] - 1, len(pt) - 1)
        span = float(t.max() - t.min()) + 10.0
        key = pk * span + pt
        k = np.arange(len(idx))
        s_i = np.searchsorted(key, k * span)  # first sample at or beyond the line's start
        e_i = np.searchsorted(key, k * span + L, side="right") - 1  # last before its end
        s_c, e_c = np.minimum(s_i, len(pt) - 1), np.maximum(e_i, 0)
        ok = (s_i < len(pt)) & (pk[s_c] == k) & (e_i >= s_i)  # Canny pixels on the line itself
        t0 = np.minimum(pt[run_first[run[s_c]]], 0.0)
        t1 = np.maximum(pt[run_last[run[e_c]]], L)
        grown = idx[ok]
        ideal[grown] = np.concatenate(
            [p0[ok] + t0[ok, None] * u[ok], p0[ok] + t1[ok, None] * u[ok]], axis=1
        )
        length[grown] = (t1 - t0)[ok]
    image[idx] = camera.distort_points(ideal[idx].reshape(-1, 2)).reshape(-1, 4)
    mid = _unit(_unit(_rays(camera, ideal[:, :2])) + _unit(_rays(camera, ideal[:, 2:])))
    return PlaneLines(lines.normal, mid, length, ideal, image, lines.var)


def residual(lines: PlaneLines, d: np.ndarray) -> np.ndarray:
    """Angle (rad, signed) between each line and the great circle from its midpoint to the
    vanishing point of direction d (unit, camera frame); d may also be (3, k) for k directions,
    giving (M, k)."""
    cos = lines.mid @ d  # |mid x d| = sqrt(1 - (mid . d)^2) for unit vectors
    return (lines.normal @ d) / np.sqrt(np.maximum(1.0 - cos * cos, 1e-6))


def vertical_direction(lines: PlaneLines, candidates: np.ndarray, inlier_rad: float):
    """The vertical (camera frame, up in the image) from near-vertical lines: the pair of
    lines whose vanishing point the most line length points at, then least squares over those
    lines. None with fewer than two candidates."""
    idx = np.flatnonzero(candidates)
    if len(idx) < 2:
        return None
    idx = idx[np.argsort(-lines.length[idx], kind="stable")][:16]
    sub = lines.take(idx)
    i, j = np.triu_indices(len(idx), 1)
    d = _cross(sub.normal[i], sub.normal[j])
    norm = _norm(d)
    ok = norm > 1e-9
    if not ok.any():
        return None
    d = d[ok] / norm[ok, None]
    cos = d @ sub.mid.T  # |mid x d| = sqrt(1 - cos^2)
    res = np.abs(d @ sub.normal.T) / np.sqrt(np.maximum(1.0 - cos * cos, 1e-6))
    best = d[int(np.argmax(((res < inlier_rad) * sub.length).sum(axis=1)))]
    keep = np.abs(residual(sub, best)) < inlier_rad
    if keep.sum() >= 2:
        w = 1.0 / np.sqrt(sub.var[keep])
        best = np.linalg.svd(sub.normal[keep] * w[:, None], full_matrices=False)[2][-1]
    return best if best[1] < 0 else -best


def level_basis(up: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Forward (the optical axis made horizontal) and left, camera frame, for an up vector."""
    forward = np.array([0.0, 0.0, 1.0]) - up[2] * up
    forward /= _norm(forward)
    return forward, _cross(up, forward)


def corridor_direction(lines: PlaneLines, use: np.ndarray, up: np.ndarray):
    """The direction along the corridor (camera frame): the peak of the lines' directions in
    the horizontal plane, folded modulo 90 degrees so that lines across the corridor vote too,
    taken within 45 degrees of straight ahead. None without usable lines."""
    idx = np.flatnonzero(use)
    if len(idx) == 0:
        return None
    h = _cross(lines.normal[idx], up)
    s = _norm(h)
    ok = s > 0.15  # lines near the horizon say little about their direction
    if not ok.any():
        return None
    forward, left = level_basis(up)
    h, s, w = h[ok], s[ok], lines.length[idx][ok]
    phi = np.degrees(np.arctan2(h @ left, h @ forward))
    folded = np.mod(phi + 45.0, 90.0)  # [0, 90): 45 is straight ahead
    bins = 360  # 0.25-degree bins
    hist = np.bincount((folded * bins / 90.0).astype(int) % bins, w * s * s, bins)
    kernel = np.exp(-0.5 * (np.arange(-8, 9) / 2.0) ** 2)  # sd 0.5 degrees
    smooth = np.convolve(np.concatenate([hist[-8:], hist, hist[:8]]), kernel, "valid")
    peak = math.radians((int(np.argmax(smooth)) + 0.5) * 90.0 / bins - 45.0)
    return math.cos(peak) * forward + math.sin(peak) * left


@dataclass(frozen=True)
class FrameFit:
    """The corridor's Manhattan frame.

    Attributes:
        M: (3, 3) R_cam_C: the corridor's x (along), y (left), z (up) axes as columns in the
            camera frame.
        family: (M,) per line: 0 along the corridor, 1 across, 2 vertical, -1 none.
        cov: (3, 3) covariance of a small rotation about C's axes (rad^2), or None.
        scale: the weighted residual scale s (1: the lines' own scatter explains the fit).
    """

    M: np.ndarray
    family: np.ndarray
    cov: np.ndarray | None
    scale: float


def _assign(lines: PlaneLines, M: np.ndarray, inlier_rad: float, allow: np.ndarray):
    """Each line's direction: the one it points at within inlier_rad, among those allowed;
    none for a line that points at two (it runs through both vanishing points, and says
    nothing about either)."""
    res = np.abs(residual(lines, M))
    ambiguous = (res < inlier_rad).sum(axis=1) > 1
    res[~allow] = np.inf
    fam = np.argmin(res, axis=1)
    fam[(res[np.arange(len(fam)), fam] > inlier_rad) | ambiguous] = NONE
    return fam


def _system(lines: PlaneLines, M: np.ndarray, fam: np.ndarray):
    use = np.flatnonzero(fam >= 0)
    k = fam[use]
    rows = np.arange(len(use))
    nC = lines.normal[use] @ M
    mk = (lines.mid[use] @ M)[rows, k]
    s = np.sqrt(np.maximum(1.0 - mk * mk, 1e-6))
    r = nC[rows, k] / s
    J = _cross(np.eye(3)[k], nC) / s[:, None]
    var = lines.var[use]
    w = 1.0 / (var * (1.0 + r * r / (var * _CAUCHY**2)))
    return r, J, w


def fit_frame(
    lines: PlaneLines, M0: np.ndarray, inlier_rad: float, allow: np.ndarray, iterations: int = 5
) -> FrameFit:
    """Refine the Manhattan frame M0 over all lines of its three directions.

    Args:
        lines: the image's lines.
        M0: first estimate of R_cam_C.
        inlier_rad: a line belongs to a direction when its residual is below this.
        allow: (M, 3) bool, which directions each line may belong to.
    """
    M = M0
    fam = _assign(lines, M, inlier_rad, allow)
    for _ in range(iterations):
        if (fam >= 0).sum() < 3:
            break
        r, J, w = _system(lines, M, fam)
        A = J.T @ (J * w[:, None])
        if np.linalg.cond(A) > 1e12:
            break
        step = -np.linalg.solve(A, J.T @ (w * r))
        M = M @ rodrigues(step)
        fam = _assign(lines, M, inlier_rad, allow)
        if float(_norm(step)) < 1e-6:
            break
    cov, scale = None, float("nan")
    if (fam >= 0).sum() > 3:
        r, J, w = _system(lines, M, fam)
        m = len(r)
        A = J.T @ (J * w[:, None])
        scale = math.sqrt(float((w * r * r).sum()) / max(m - 3, 1))
        if np.linalg.cond(A) < 1e12:
            cov = max(scale, 1.0) ** 2 * np.linalg.inv(A)
    return FrameFit(M, fam, cov, scale)


def euler(M: np.ndarray) -> np.ndarray:
    """(roll, pitch, heading), rad, of the camera body in C for M = R_cam_C."""
    R = M.T @ OPTICAL_FROM_BODY  # R_C_body
    pitch = math.atan2(-R[2, 0], math.hypot(R[2, 1], R[2, 2]))
    return np.array([math.atan2(R[2, 1], R[2, 2]), pitch, math.atan2(R[1, 0], R[0, 0])])


def euler_cov(M: np.ndarray, cov: np.ndarray) -> np.ndarray:
    """Covariance of :func:`euler` (rad^2) for a covariance of small rotations about C's axes."""
    eps = 1e-6
    J = np.empty((3, 3))
    for k in range(3):
        d = np.zeros(3)
        d[k] = eps
        J[:, k] = (euler(M @ rodrigues(d)) - euler(M @ rodrigues(-d))) / (2 * eps)
    return J @ cov @ J.T
