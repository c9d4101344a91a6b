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
from functools import lru_cache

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
    "frame_of",
    "grow",
    "near_edges",
    "plane_lines",
    "residual",
    "vanishing_point",
    "vertical_direction",
]

ALONG, ACROSS, VERTICAL, NONE = 0, 1, 2, -1
_MIN_PIXEL_SD = 0.3  # px: Canny's pixel grid, the floor of a line fit's scatter
_EDGE_SD_RAD = math.radians(0.1)  # real edges are not perfectly straight: a floor per line
_TURN_RAD = math.radians(0.5)  # a refit may turn its line this much beyond what its band allows
_CAUCHY = 3.0  # residuals beyond 3 standard deviations are tapered
_MAX_COND = 1e12  # a normal matrix worse conditioned than this leaves a rotation unobserved
_SQUARE = np.ones((3, 3), np.uint8)
# e_k x v = v[_PERP[k]] * _SIGN[k]: the Jacobian of a line's residual for its direction k
_PERP = np.array([[0, 2, 1], [2, 0, 0], [1, 0, 0]])
_SIGN = np.array([[0.0, -1.0, 1.0], [1.0, 0.0, -1.0], [-1.0, 1.0, 0.0]])
_PEAK_KERNEL = np.exp(-0.5 * (np.arange(-8, 9) / 2.0) ** 2)  # sd 0.5 degrees in 0.25-degree bins


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.sqrt(np.add.reduce(v * v, axis=-1, keepdims=True))  # .sum(), less overhead


def _norm(v: np.ndarray) -> np.ndarray:
    return np.sqrt(np.add.reduce(v * v, axis=-1))


def _columns(*cols) -> np.ndarray:
    """The (N, k) array of k columns, all (N,) or all numbers: np.stack(cols, axis=1) in a
    third of its time (on the few dozen lines of an image the call, not the data, costs)."""
    return np.array(cols).T.copy()


@lru_cache(maxsize=32)
def _pairs(n: int) -> tuple[np.ndarray, np.ndarray]:
    """np.triu_indices(n, 1), the pairs i < j of n things, made once for each n."""
    i, j = np.triu_indices(n, 1)
    i.setflags(write=False)  # shared by every caller
    j.setflags(write=False)
    return i, j


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Cross product of vectors (3,) or rows (N, 3) (np.cross is many times slower on small
    arrays)."""
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    return _columns(a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0)


def rodrigues(w) -> np.ndarray:
    """Rotation matrix of a rotation vector (axis times angle, rad):
    R = I + sin(theta) K + (1 - cos(theta)) K^2, K the cross-product matrix of the unit axis."""
    w0, w1, w2 = map(float, w)
    theta = math.sqrt(w0 * w0 + w1 * w1 + w2 * w2)
    if theta < 1e-12:
        return np.eye(3)
    x, y, z = w0 / theta, w1 / theta, w2 / theta
    s, c = math.sin(theta), 1.0 - math.cos(theta)
    # K^2 = k k^T - I
    return np.array(
        [
            [1.0 + c * (x * x - 1.0), c * x * y - s * z, c * x * z + s * y],
            [c * x * y + s * z, 1.0 + c * (y * y - 1.0), c * y * z - s * x],
            [c * x * z - s * y, c * y * z + s * x, 1.0 + c * (z * z - 1.0)],
        ]
    )


def frame_of(forward: np.ndarray, up: np.ndarray) -> np.ndarray:
    """The rotation M whose columns are forward, up x forward (left) and up (camera frame)."""
    return _columns(forward, _cross(up, forward), up)


def near_edges(edges: np.ndarray) -> np.ndarray:
    """The Canny map dilated by a 3 x 3 square: where a line may run on an edge that wanders
    by a pixel. :func:`plane_lines` and :func:`grow` take it to share the work."""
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
    return _columns(mx.take(flat), my.take(flat)).astype(np.float64)


def _planes(camera: CameraModel, ideal: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Unit normals of the interpretation planes and unit rays through the midpoints of lines
    with end points ``ideal`` (M, 4) in the undistorted image: for the rays p = (x, y, 1)
    through the two ends, n = p0 x p1 and the mid ray p0 / |p0| + p1 / |p1|, normalised."""
    x0, y0, x1, y1 = camera.pixels_to_normalised(ideal.reshape(-1, 2)).reshape(-1, 4).T
    normal = _unit(_columns(y0 - y1, x1 - x0, x0 * y1 - y0 * x1))
    r0 = np.sqrt(x0 * x0 + y0 * y0 + 1.0)
    r1 = np.sqrt(x1 * x1 + y1 * y1 + 1.0)
    mid = _unit(_columns(x0 / r0 + x1 / r1, y0 / r0 + y1 / r1, 1.0 / r0 + 1.0 / r1))
    return normal, mid


def _distort(camera: CameraModel, x, y):
    """camera.distort_points for ideal pixels given as coordinates x, y (arrays of one shape):
    the same arithmetic, without stacking the coordinates into (N, 2) and out again, which
    takes most of the time on the few hundred points of a line."""
    yn = (y - camera.cy) / camera.fy
    xn = (x - camera.cx) / camera.fx - camera.skew * yn
    k1, k2, p1, p2, k3 = camera.dist
    r2 = xn * xn + yn * yn
    radial = 1 + r2 * (k1 + r2 * (k2 + r2 * k3))
    xd = xn * radial + 2 * p1 * xn * yn + p2 * (r2 + 2 * xn * xn)
    yd = yn * radial + p1 * (r2 + 2 * yn * yn) + 2 * p2 * xn * yn
    return camera.fx * (xd + camera.skew * yd) + camera.cx, camera.fy * yd + camera.cy


def vanishing_point(d: np.ndarray, camera: CameraModel):
    """Where the lines along direction d (camera frame) meet: (x, y) in the undistorted image,
    px, and the same in the image as taken, or None there when it lies more than half an image
    outside it (where the lens model no longer holds); (None, None) for a direction that does
    not point ahead of the camera."""
    dx, dy, dz = map(float, d)
    if dz <= 1e-6:
        return None, None
    x, y = dx / dz, dy / dz
    u, v = camera.fx * (x + camera.skew * y) + camera.cx, camera.fy * y + camera.cy
    w, h = camera.size
    if -0.5 * w < u < 1.5 * w and -0.5 * h < v < 1.5 * h:
        return (u, v), _distort(camera, u, v)
    return (u, v), None


def _on_edges(camera: CameraModel, x: np.ndarray, y: np.ndarray, near: np.ndarray) -> np.ndarray:
    """Whether ideal points (x, y) fall, in the image as taken, on a pixel of ``near``."""
    u, v = _distort(camera, x, y)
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
    counts = np.maximum((_norm(d) / 2.0).astype(np.int64), 1)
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
    i, j = _pairs(n)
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
        v = (p1 - p0) / np.maximum(_norm(p1 - p0), 1e-9)[:, None]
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
    """Hough segments -> merged, refitted lines as interpretation planes.

    Args:
        segments: (N, 4) x0, y0, x1, y1 in the image as taken (distorted px).
        edges: the uint8 Canny map (H, W) the segments came from.
        camera: the camera model (size H x W).
        merge_px, gap_px: a piece whose ends lie within merge_px of a longer piece's line
            (undistorted px), and no further from it along the line than gap_px or the longer
            piece's length, is part of the same line; pieces within steep_deg of vertical
            merge across any gap along which the Canny pixels go on.
        near: :func:`near_edges` of ``edges``, when the caller has it already.
    """
    n = len(segments)
    ideal = _ideal_px(camera, segments.reshape(-1, 2)).reshape(n, 2, 2)
    a, b = ideal[:, 0], ideal[:, 1]
    d = b - a
    length = _norm(d)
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
    var, g_ideal = _refit(segments, label, groups, edges, camera, g_ideal, g_len)
    normal, mid = _planes(camera, g_ideal)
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


def _refit(segments, label, groups, edges, camera, g_ideal, g_len):
    """Each line fitted to its own Canny pixels in the undistorted image (total least squares).

    Of the Canny pixels within 3 px of the line's Hough pieces, the first fit takes those
    within 1.5 px of the line through the extreme Hough end points, the second those within
    1 px of the first fit (so that the pieces' quantised angles do not pull the fit); a fit
    that turns the line further than those pixels allow keeps the Hough ends. Returns the
    lines' direction variances (rad^2): the pixels' scatter over their spread along the line,
    plus a floor for edges that are not perfectly straight; and their end points (M, 4)."""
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
    u = (b - a) / np.maximum(_norm(b - a), 1e-9)[:, None]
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
    c = _columns(mxg, myg)
    u = _columns(ux, uy)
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
    """The lines idx extended along themselves over the Canny pixels that continue them (gaps
    up to max_gap_px): the probabilistic Hough transform leaves long edges in pieces, and a
    door edge's extent says where it stands. ``near``: :func:`near_edges` of ``edges``, when
    the caller has it already."""
    idx = np.asarray(idx, dtype=np.int64)
    p0, p1 = lines.ideal[idx, :2], lines.ideal[idx, 2:]
    L = _norm(p1 - p0)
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
        mid[grown] = _planes(camera, ideal[grown])[1]
    ends = ideal[idx]
    image[idx, 0::2], image[idx, 1::2] = _distort(camera, ends[:, 0::2], ends[:, 1::2])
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
    idx = np.nonzero(candidates)[0]
    if len(idx) < 2:
        return None
    idx = idx[np.argsort(-lines.length[idx], kind="stable")][:16]
    normal, mid = lines.normal[idx], lines.mid[idx]
    i, j = _pairs(len(idx))
    d = _cross(normal[i], normal[j])
    norm = _norm(d)
    ok = norm > 1e-9
    if not ok.any():
        return None
    d = d[ok] / norm[ok, None]
    cos = d @ mid.T  # |mid x d| = sqrt(1 - cos^2)
    res = np.abs(d @ normal.T) / np.sqrt(np.maximum(1.0 - cos * cos, 1e-6))
    best = d[int(np.argmax(((res < inlier_rad) * lines.length[idx]).sum(axis=1)))]
    cos = mid @ best
    keep = np.abs(normal @ best) / np.sqrt(np.maximum(1.0 - cos * cos, 1e-6)) < inlier_rad
    if np.count_nonzero(keep) >= 2:
        w = 1.0 / np.sqrt(lines.var[idx[keep]])
        best = np.linalg.svd(normal[keep] * w[:, None], full_matrices=False)[2][-1]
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
    idx = np.nonzero(use)[0]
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
    smooth = np.convolve(np.concatenate([hist[-8:], hist, hist[:8]]), _PEAK_KERNEL, "valid")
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


def _residuals(lines: PlaneLines, M: np.ndarray):
    """:func:`residual` of every line for each of M's three directions (M, 3), and the parts
    the Jacobian reuses: n . M and the denominators sqrt(1 - (mid . M)^2)."""
    nC = lines.normal @ M
    cos = lines.mid @ M
    s = np.sqrt(np.maximum(1.0 - cos * cos, 1e-6))
    return nC / s, nC, s


def _assign(res: np.ndarray, inlier_rad: float, barred: np.ndarray):
    """Each line's direction: the one it points at within inlier_rad, among those not barred;
    none for a line that points at two (it runs through both vanishing points, and says
    nothing about either)."""
    res = np.abs(res)
    ambiguous = np.sort(res, axis=1)[:, 1] < inlier_rad
    res[barred] = np.inf
    fam = res.argmin(axis=1)
    fam[(res[np.arange(len(fam)), fam] > inlier_rad) | ambiguous] = NONE
    return fam


def _system(res, nC, s, var: np.ndarray, fam: np.ndarray, use: np.ndarray):
    """Residuals r, Jacobian J (rows (e_k x n.M) / s for a line of direction k) and weights of
    the lines ``use``, those assigned to a direction."""
    k = fam[use]
    r = res[use, k]
    J = (nC[:, _PERP] * _SIGN)[use, k] / s[use, k][:, None]  # all three rows, then each line's
    var = var[use]
    w = 1.0 / (var * (1.0 + r * r / (var * _CAUCHY**2)))
    return r, J, w


def _inverse(A: np.ndarray) -> np.ndarray | None:
    """The inverse of a normal matrix A = J^T W J (3 x 3, symmetric, positive semi-definite)
    from its Cholesky factor, or None when A is singular or its condition number exceeds
    _MAX_COND: a rotation the lines do not observe. The condition number is the Frobenius
    one, |A| |A^-1|, within a factor 3 of np.linalg.cond's (the 2-norm) for 3 x 3."""
    (a00, a01, a02), (_, a11, a12), (_, _, a22) = A.tolist()
    if not a00 > 0:
        return None
    l00 = math.sqrt(a00)
    l10, l20 = a01 / l00, a02 / l00
    d11 = a11 - l10 * l10
    if not d11 > 0:
        return None
    l11 = math.sqrt(d11)
    l21 = (a12 - l20 * l10) / l11
    d22 = a22 - l20 * l20 - l21 * l21
    if not d22 > 0:
        return None
    l22 = math.sqrt(d22)
    # L^-1, lower triangular, then A^-1 = L^-T L^-1
    m00, m11, m22 = 1.0 / l00, 1.0 / l11, 1.0 / l22
    m10, m21 = -l10 * m00 * m11, -l21 * m11 * m22
    m20 = (l10 * l21 - l20 * l11) * m00 * m11 * m22
    i00 = m00 * m00 + m10 * m10 + m20 * m20
    i01, i02 = m10 * m11 + m20 * m21, m20 * m22
    i11, i12, i22 = m11 * m11 + m21 * m21, m21 * m22, m22 * m22
    norm_a = a00 * a00 + a11 * a11 + a22 * a22 + 2.0 * (a01 * a01 + a02 * a02 + a12 * a12)
    norm_i = i00 * i00 + i11 * i11 + i22 * i22 + 2.0 * (i01 * i01 + i02 * i02 + i12 * i12)
    if not norm_a * norm_i < _MAX_COND**2:
        return None
    return np.array([[i00, i01, i02], [i01, i11, i12], [i02, i12, i22]])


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
    barred = ~np.asarray(allow, dtype=bool)
    res, nC, s = _residuals(lines, M)
    fam = _assign(res, inlier_rad, barred)
    for _ in range(iterations):
        use = np.nonzero(fam >= 0)[0]
        if len(use) < 3:
            break
        r, J, w = _system(res, nC, s, lines.var, fam, use)
        Jw = J * w[:, None]
        A_inv = _inverse(J.T @ Jw)
        if A_inv is None:
            break
        step = (-(A_inv @ (Jw.T @ r))).tolist()  # Gauss-Newton: -(J^T W J)^-1 J^T W r
        M = M @ rodrigues(step)
        res, nC, s = _residuals(lines, M)
        fam = _assign(res, inlier_rad, barred)
        if math.hypot(*step) < 1e-6:
            break
    cov, scale = None, float("nan")
    use = np.nonzero(fam >= 0)[0]
    if len(use) > 3:
        r, J, w = _system(res, nC, s, lines.var, fam, use)
        m = len(r)
        scale = math.sqrt(float((w * r * r).sum()) / max(m - 3, 1))
        A_inv = _inverse(J.T @ (J * w[:, None]))
        if A_inv is not None:
            cov = max(scale, 1.0) ** 2 * A_inv
    return FrameFit(M, fam, cov, scale)


def euler(M: np.ndarray) -> np.ndarray:
    """(roll, pitch, heading), rad, of the camera body in C for M = R_cam_C."""
    R = M.T @ OPTICAL_FROM_BODY  # R_C_body
    pitch = math.atan2(-R[2, 0], math.hypot(R[2, 1], R[2, 2]))
    return np.array([math.atan2(R[2, 1], R[2, 2]), pitch, math.atan2(R[1, 0], R[0, 0])])


def euler_cov(M: np.ndarray, cov: np.ndarray) -> np.ndarray:
    """Covariance of :func:`euler` (rad^2) for a covariance of small rotations about C's axes.

    M R(w) turns R_C_body into R(-w) R_C_body, a rotation -w about C's axes, which moves
    (roll, pitch, heading) of R_z(heading) R_y(pitch) R_x(roll) by J w with
    J = -[[c_h / c_p, s_h / c_p, 0], [-s_h, c_h, 0], [c_h t_p, s_h t_p, 1]].
    """
    _, pitch, heading = euler(M)
    cp, tp = math.cos(pitch), math.tan(pitch)
    ch, sh = math.cos(heading), math.sin(heading)
    J = np.array([[-ch / cp, -sh / cp, 0.0], [sh, -ch, 0.0], [-ch * tp, -sh * tp, -1.0]])
    return J @ cov @ J.T
