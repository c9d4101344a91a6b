"""Image lines as planes through the camera: Hough segments undistorted, merged and refitted.

An image line, undistorted, is the trace of a plane through the optical centre, its
interpretation plane. :func:`plane_lines` turns a frame's Hough segments into such lines, each
with the direction variance of its refit; :func:`grow` extends lines along the Canny pixels
that continue them. The method is described in ``docs/positioning.md``.

Pixels are (x, y); "ideal" pixels are those of the undistorted image, the others those of the
image as taken (distorted).
"""

import math
from dataclasses import dataclass

import cv2
import numpy as np

from vision.camera import CameraModel
from vision.positioning.vectors import columns, norm, pairs, unit

__all__ = [
    "PlaneLines",
    "distort_xy",
    "grow",
    "interpretation_planes",
    "near_edges",
    "plane_lines",
    "refit_lines",
]

_MIN_PIXEL_SD = 0.3  # px: Canny's pixel grid, the floor of a line fit's scatter
_EDGE_SD_RAD = math.radians(0.1)  # real edges are not perfectly straight: a floor per line
_TURN_RAD = math.radians(0.5)  # a refit may turn its line this much beyond what its band allows
_SQUARE = np.ones((3, 3), np.uint8)


def near_edges(edges: np.ndarray) -> np.ndarray:
    """The Canny map dilated by a 3 x 3 square: where a line may run on an edge that wanders by a
    pixel.

    :func:`plane_lines` and :func:`grow` take it to share the work.

    Args:
        edges: uint8 (H, W) Canny map.

    Returns:
        uint8 (H, W).
    """
    return cv2.dilate(edges, _SQUARE)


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
        """Some of the lines.

        Args:
            idx: an index array or a (M,) bool mask.

        Returns:
            A new :class:`PlaneLines` of those lines.
        """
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
    ui = uv.astype(np.int64)
    if not ((ui == uv) & (ui >= 0) & (ui < camera.size)).all():
        return camera.undistort_points(uv)
    mx, my = camera.distort_maps()  # distorted pixel -> ideal pixel
    flat = ui[:, 1] * camera.width_px + ui[:, 0]
    return columns(mx.take(flat), my.take(flat)).astype(np.float64)


def interpretation_planes(camera: CameraModel, ideal: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The interpretation planes of lines, and the rays through their midpoints.

    For the rays p = (x, y, 1) through a line's two ends (normalised), n = p0 x p1 and the mid
    ray p0 / |p0| + p1 / |p1|, both normalised.

    Args:
        camera: the camera model (its intrinsics).
        ideal: (M, 4) float64 end points x0, y0, x1, y1 in the undistorted image, px.

    Returns:
        (unit normals (M, 3), unit mid rays (M, 3)), float64, camera frame.
    """
    x0, y0, x1, y1 = camera.pixels_to_normalised(ideal.reshape(-1, 2)).reshape(-1, 4).T
    normal = unit(columns(y0 - y1, x1 - x0, x0 * y1 - y0 * x1))
    r0 = np.sqrt(x0 * x0 + y0 * y0 + 1.0)
    r1 = np.sqrt(x1 * x1 + y1 * y1 + 1.0)
    mid = unit(columns(x0 / r0 + x1 / r1, y0 / r0 + y1 / r1, 1.0 / r0 + 1.0 / r1))
    return normal, mid


def distort_xy(camera: CameraModel, x, y):
    """``camera.distort_points`` for ideal pixels given as coordinates x, y.

    The same arithmetic, to the bit, without stacking the coordinates into (N, 2) and out
    again, which takes most of the time on the few hundred points of a line.

    Args:
        camera: the camera model.
        x, y: float64 arrays of one shape (or two floats), ideal pixels.

    Returns:
        (u, v), the pixels of the image as taken, of the same shape.
    """
    yn = (y - camera.cy) / camera.fy
    xn = (x - camera.cx) / camera.fx - camera.skew * yn
    k1, k2, p1, p2, k3 = camera.dist
    r2 = xn * xn + yn * yn
    radial = 1 + r2 * (k1 + r2 * (k2 + r2 * k3))
    xd = xn * radial + 2 * p1 * xn * yn + p2 * (r2 + 2 * xn * xn)
    yd = yn * radial + p1 * (r2 + 2 * yn * yn) + 2 * p2 * xn * yn
    return camera.fx * (xd + camera.skew * yd) + camera.cx, camera.fy * yd + camera.cy


def _on_edges(camera: CameraModel, x: np.ndarray, y: np.ndarray, near: np.ndarray) -> np.ndarray:
    """Whether ideal points (x, y) fall, in the image as taken, on a pixel of ``near``."""
    u, v = distort_xy(camera, x, y)
    h, w = near.shape
    u, v = np.rint(u).astype(np.int64), np.rint(v).astype(np.int64)
    inside = (u >= 0) & (v >= 0) & (u < w) & (v < h)
    # one flat take (pixel 0 for those outside) is several times faster than masks and 2-d
    # fancy indexing on a few thousand points
    return (near.ravel().take(np.where(inside, v * w + u, 0)) > 0) & inside


def _supported(p0, p1, near: np.ndarray, camera: CameraModel) -> np.ndarray:
    """Share of the points every 2 px along each ideal segment p0 -> p1 (K, 2) that lie on an
    edge pixel (of the dilated map ``near``, in the image as taken)."""
    d = p1 - p0
    counts = np.maximum((norm(d) / 2.0).astype(np.int64), 1)
    which = np.repeat(np.arange(len(p0)), counts)
    t = (np.arange(counts.sum()) - np.repeat(np.cumsum(counts) - counts, counts) + 0.5) / counts[
        which
    ]
    p0, d = p0.take(which, axis=0), d.take(which, axis=0)  # take: fancy indexing is slower
    on = _on_edges(camera, p0[:, 0] + t * d[:, 0], p0[:, 1] + t * d[:, 1], near)
    return np.bincount(which, on, len(counts)) / counts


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
    i, j = pairs(n)
    pair = close[i, j]
    i, j = i[pair], j[pair]
    if len(i):
        # all four ends within merge_px of the chord through the two furthest apart: a short
        # piece's own direction is too uncertain to extend it far
        ab = np.concatenate([a, b], axis=1)
        ends = np.concatenate([ab.take(i, axis=0), ab.take(j, axis=0)], axis=1).reshape(-1, 4, 2)
        d2 = ((ends[:, :, None] - ends[:, None]) ** 2).sum(axis=3)  # (K, 4, 4)
        far = d2.reshape(len(i), 16).argmax(axis=1)
        p0 = ends[np.arange(len(i)), far // 4]
        p1 = ends[np.arange(len(i)), far % 4]
        v = (p1 - p0) / np.maximum(norm(p1 - p0), 1e-9)[:, None]
        rel = ends - p0[:, None]
        off = np.abs(rel[:, :, 0] * v[:, None, 1] - rel[:, :, 1] * v[:, None, 0]).max(axis=1)
        # the gap between them along the chord
        t = (rel * v[:, None]).sum(axis=2)  # (K, 4)
        lo_i, hi_i = np.minimum(t[:, 0], t[:, 1]), np.maximum(t[:, 0], t[:, 1])
        lo_j, hi_j = np.minimum(t[:, 2], t[:, 3]), np.maximum(t[:, 2], t[:, 3])
        gap = np.maximum(lo_j - hi_i, lo_i - hi_j)
        longest = np.maximum(length[i], length[j])
        ok = (off <= merge_px) & ((gap <= np.maximum(gap_px, longest)) | (steep[i] & steep[j]))
        # across a long gap the edge must go on: Canny pixels along most of it
        wide = np.nonzero(ok & (gap > gap_px))[0]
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
    # a group's root is its first piece: groups numbered in the order of their first pieces
    number: dict[int, int] = {}
    label = np.array([number.setdefault(root(k), len(number)) for k in range(n)], np.int64)
    return len(number), label


def plane_lines(
    segments: np.ndarray,
    edges: np.ndarray,
    camera: CameraModel,
    merge_px: float = 2.0,
    gap_px: float = 20.0,
    steep_deg: float = 20.0,
    near: np.ndarray | None = None,
) -> PlaneLines:
    """Hough segments to merged, refitted lines as interpretation planes.

    Args:
        segments: (N, 4) float64 x0, y0, x1, y1 in the image as taken (distorted px).
        edges: the uint8 Canny map (H, W) the segments came from.
        camera: the camera model (size H x W).
        merge_px, gap_px: a piece whose ends lie within merge_px of a longer piece's line
            (undistorted px), and no further from it along the line than gap_px or the longer
            piece's length, is part of the same line.
        steep_deg: pieces within this of vertical merge across any gap along which the Canny
            pixels go on.
        near: :func:`near_edges` of ``edges``, when the caller has it already.

    Returns:
        The lines, one per group of merged pieces, in the order of each group's first piece.
    """
    n = len(segments)
    ideal = _ideal_px(camera, segments.reshape(-1, 2)).reshape(n, 2, 2)
    a, b = ideal[:, 0], ideal[:, 1]
    d = b - a
    length = norm(d)
    steep = np.abs(np.degrees(np.arctan2(d[:, 0], np.abs(d[:, 1])))) < steep_deg
    if near is None:
        near = near_edges(edges)
    groups, label = _merge(a, b, length, merge_px, gap_px, steep, near, camera)
    # extent of each group: its two extreme end points along its longest piece
    order = np.lexsort((-length, label))  # by group, longest first
    ref = order[np.searchsorted(label[order], np.arange(groups))]  # each group's longest piece
    u = (b[ref] - a[ref]) / length[ref, None]
    ends = ideal.reshape(-1, 2)
    g2 = np.repeat(label, 2)
    t = np.einsum("ij,ij->i", ends - a[ref][g2], u[g2])
    # a few dozen ends: plain numbers beat array calls; of ends that tie, the last is taken
    lo, hi = [math.inf] * groups, [-math.inf] * groups
    first, last = [0] * groups, [0] * groups
    for e, (k, te) in enumerate(zip(g2.tolist(), t.tolist(), strict=True)):
        if te <= lo[k]:
            lo[k], first[k] = te, e
        if te >= hi[k]:
            hi[k], last[k] = te, e
    g_ideal = np.concatenate([ends[first], ends[last]], axis=1)
    img = segments.reshape(-1, 2)
    g_image = np.concatenate([img[first], img[last]], axis=1)
    g_len = np.array(hi) - np.array(lo)
    var, g_ideal = refit_lines(segments, label, groups, edges, camera, g_ideal, g_len)
    normal, mid = interpretation_planes(camera, g_ideal)
    return PlaneLines(normal, mid, g_len, g_ideal, g_image, var)


def _moments(g, x, y, groups: int):
    """Per group of points: their number, centroid and second moments sxx, syy, sxy about it."""
    cnt = np.bincount(g, minlength=groups)
    safe = np.maximum(cnt, 1)
    mx = np.bincount(g, x, groups) / safe
    my = np.bincount(g, y, groups) / safe
    dx, dy = x - mx.take(g), y - my.take(g)
    sxx = np.bincount(g, dx * dx, groups)
    syy = np.bincount(g, dy * dy, groups)
    sxy = np.bincount(g, dx * dy, groups)
    return cnt, mx, my, sxx, syy, sxy


def refit_lines(segments, label, groups, edges, camera, g_ideal, g_len):
    """Each line fitted to its own Canny pixels in the undistorted image (total least squares).

    Of the Canny pixels within 3 px of the line's Hough pieces, the first fit takes those
    within 1.5 px of the line through the extreme Hough end points, the second those within
    1 px of the first fit (so that the pieces' quantised angles do not pull the fit); a fit
    that turns the line further than those pixels allow keeps the Hough ends.

    Args:
        segments: (N, 4) float64 Hough pieces in the image as taken, px.
        label: (N,) int64 the line (group) of each piece.
        groups: the number of lines.
        edges: uint8 (H, W) Canny map.
        camera: the camera model (its cached per-pixel map undistorts the pixels).
        g_ideal: (groups, 4) float64 each line's extreme Hough end points, ideal px.
        g_len: (groups,) float64 their distance apart, px.

    Returns:
        (variances (groups,) float64 of the lines' directions, rad^2: the pixels' scatter over
        their spread along the line, plus a floor for edges that are not perfectly straight;
        end points (groups, 4) float64, ideal px, on the fitted lines).
    """
    h, w = edges.shape
    # each piece's band, 7 px wide, holds its group + 1 (0: no piece)
    wide = np.zeros((h, w), np.uint8 if groups < 255 else np.int32)
    for (x0, y0, x1, y1), k in zip(segments.astype(np.int64).tolist(), label.tolist(), strict=True):
        cv2.line(wide, (x0, y0), (x1, y1), k + 1, 7)
    # x, y of the edge pixels: (N, 1, 2) in OpenCV 4, (N, 2) in 5, None when there are none;
    # ten times faster than numpy's nonzero
    found = cv2.findNonZero(edges)
    xy = np.zeros((0, 2), np.int64) if found is None else found.reshape(-1, 2).astype(np.int64)
    flat = xy[:, 1] * w + xy[:, 0]
    band = wide.take(flat)
    inside = np.nonzero(band)[0]  # indices and take: faster than masks on thousands of pixels
    flat = flat.take(inside)
    g = band.take(inside).astype(np.int64) - 1
    mx, my = camera.distort_maps()
    x = mx.take(flat).astype(np.float64)
    y = my.take(flat).astype(np.float64)
    # first fit: the pixels within 1.5 px of the line through the group's extreme Hough ends
    a, b = g_ideal[:, :2], g_ideal[:, 2:]
    u = (b - a) / np.maximum(norm(b - a), 1e-9)[:, None]
    chord = u
    # per pixel (take: fancy indexing is many times slower on 2-d arrays)
    ax, ay, ux, uy = np.array([a[:, 0], a[:, 1], u[:, 0], u[:, 1]]).take(g, axis=1)
    on = np.abs((y - ay) * ux - (x - ax) * uy) <= 1.5
    for second in (False, True):
        sel = np.nonzero(on)[0]
        cnt, mxg, myg, sxx, syy, sxy = _moments(g.take(sel), x.take(sel), y.take(sel), groups)
        theta = 0.5 * np.arctan2(2 * sxy, sxx - syy)  # direction of the largest spread
        ux, uy = np.cos(theta), np.sin(theta)
        if not second:
            cx, cy, vx, vy = np.array([mxg, myg, ux, uy]).take(g, axis=1)
            on = np.abs((y - cy) * vx - (x - cx) * vy) <= 1.0
    s_tt = sxx * ux * ux + 2 * sxy * ux * uy + syy * uy * uy
    s_dd = sxx * uy * uy - 2 * sxy * ux * uy + syy * ux * ux
    pixel_var = np.maximum(s_dd / np.maximum(cnt - 2, 1), _MIN_PIXEL_SD**2)
    var = pixel_var / np.maximum(s_tt, 1e-9) + _EDGE_SD_RAD**2
    # the line's end points: the extreme Hough ends, moved onto the fitted line
    c = columns(mxg, myg)
    u = columns(ux, uy)
    p0 = c + ((a - c) * u).sum(axis=1, keepdims=True) * u
    p1 = c + ((b - c) * u).sum(axis=1, keepdims=True) * u
    # pixels within 1.5 px of the chord along its length turn it by at most 3 px over its
    # length: a fit turned further took a few pixels at one place (of a parallel edge, where
    # the pieces' bands overlap), not the line's
    turn = np.abs(chord[:, 0] * uy - chord[:, 1] * ux)
    fit_ok = (cnt >= 3) & (s_tt > 0) & (turn <= 3.0 / np.maximum(g_len, 1.0) + _TURN_RAD)
    ends = np.where(fit_ok[:, None], np.concatenate([p0, p1], axis=1), g_ideal)
    var = np.where(fit_ok, var, 2.0 / np.maximum(g_len, 1.0) ** 2 + _EDGE_SD_RAD**2)
    return var, ends


def grow(
    lines: PlaneLines,
    idx: np.ndarray,
    edges: np.ndarray,
    camera: CameraModel,
    max_gap_px: int = 6,
    near: np.ndarray | None = None,
) -> PlaneLines:
    """Lines extended along themselves over the Canny pixels that continue them.

    The probabilistic Hough transform leaves long edges in pieces, and a door edge's extent
    says where it stands. Only lengths, ends and mid rays change: a line's plane is kept.

    Args:
        lines: the image's lines.
        idx: indices of the lines to grow.
        edges: uint8 (H, W) Canny map.
        camera: the camera model.
        max_gap_px: the longest gap in the Canny pixels bridged, px.
        near: :func:`near_edges` of ``edges``, when the caller has it already.

    Returns:
        The lines, those ``idx`` grown (a new :class:`PlaneLines`; ``lines`` is not changed).
    """
    idx = np.asarray(idx, dtype=np.int64)
    p0, p1 = lines.ideal[idx, :2], lines.ideal[idx, 2:]
    L = norm(p1 - p0)
    long = L >= 1
    idx, p0, p1, L = idx[long], p0[long], p1[long], L[long]
    if len(idx) == 0:
        return lines
    u = (p1 - p0) / L[:, None]
    w, h = camera.size
    # sample each line every pixel where it crosses the image (ideal box, with a margin)
    lo_box, hi_box = np.array([-0.1 * w, -0.1 * h]), np.array([1.1 * w, 1.1 * h])
    with np.errstate(divide="ignore", invalid="ignore"):
        ta, tb = (lo_box - p0) / u, (hi_box - p0) / u
    crosses = np.isfinite(ta)  # not along an axis of the box
    t_lo = np.where(crosses, np.minimum(ta, tb), -np.inf).max(axis=1)
    t_hi = np.where(crosses, np.maximum(ta, tb), np.inf).min(axis=1)
    t_lo, t_hi = np.minimum(np.floor(t_lo), 0.0), np.maximum(np.ceil(t_hi), L)
    step = 2.0  # px; gaps up to max_gap_px are bridged anyway
    counts = ((t_hi - t_lo) / step).astype(np.int64) + 1
    line_of = np.repeat(np.arange(len(idx)), counts)
    offsets = np.cumsum(counts) - counts
    t = t_lo[line_of] + step * (np.arange(counts.sum()) - np.repeat(offsets, counts))
    if near is None:
        near = near_edges(edges)  # the line may wander by a pixel
    q0, v = p0.take(line_of, axis=0), u.take(line_of, axis=0)  # take: fancy indexing is slower
    on = np.nonzero(_on_edges(camera, q0[:, 0] + t * v[:, 0], q0[:, 1] + t * v[:, 1], near))[0]
    # runs of edge samples along each line, broken by gaps longer than max_gap_px
    pk, pt = line_of.take(on), t.take(on)  # by line, then along it
    ideal, image = lines.ideal.copy(), lines.image.copy()
    length, mid = lines.length.copy(), lines.mid.copy()
    if len(pt):
        brk = np.ones(len(pt), bool)
        brk[1:] = (pk[1:] != pk[:-1]) | (np.diff(pt) > max_gap_px)
        run = np.cumsum(brk) - 1
        run_first = np.nonzero(brk)[0]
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
        mid[grown] = interpretation_planes(camera, ideal[grown])[1]
    ends = ideal[idx]
    image[idx, 0::2], image[idx, 1::2] = distort_xy(camera, ends[:, 0::2], ends[:, 1::2])
    return PlaneLines(lines.normal, mid, length, ideal, image, lines.var)
