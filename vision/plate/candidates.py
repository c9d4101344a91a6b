"""Doorplates, steps 2 and 3 of :mod:`vision.plate.detect`: Harris corners to rectangle hypotheses.

Pairs of corners that could be sides of a plate (plausible tilt and length) and that edges
support; each corner keeps a few partners each way (:func:`fan`); four corners joined by four
such sides, or three by two with the fourth corner completing the parallelogram, of a
plausible shape (:func:`quads_ok`), best supported first (:func:`candidates`).

Gradients are the int16 Sobel sums of :func:`vision.corners.sobel_sums` (8 times the slope in
grey levels per px); points are (x, y) pixels; quads are (4, 2) TL, TR, BR, BL, clockwise in
the image (y down).
"""

import math
from functools import cache

import numpy as np

from vision.plate.params import PlateParams

__all__ = ["candidates", "fan", "quad_ok", "quads_ok", "segment_support", "side_pairs"]

_MAX_PAIRS = 400  # sides checked in full per orientation: bounds the time on a grid of tiles
_FAN_OUT = 8  # directions kept per corner and way (right, down, left, up)
_NEXT = [1, 2, 3, 0]  # each corner's successor around a quad
_MISSING = np.array([-1, 2, 3, 1, 0])  # the corner each kind of hypothesis lacks (-1: none)
_BLOCK = 65536  # points of segments looked at in one go


@cache
def _steps(samples: int, reach_px: int) -> tuple[np.ndarray, np.ndarray]:
    """Where a segment is sampled: fractions along its middle 76 %, px across it."""
    u = np.linspace(0.12, 0.88, samples)
    offsets = np.arange(-reach_px, reach_px + 1, dtype=np.float64)
    u.setflags(write=False)
    offsets.setflags(write=False)
    return u, offsets


def _all_pairs(n: int) -> tuple[np.ndarray, np.ndarray]:
    """Every pair (i, j) of n corners, i < j, as np.triu_indices(n, 1) gives them (in half
    its time for a few corners)."""
    counts = np.arange(n - 1, -1, -1)
    i = np.repeat(np.arange(n), counts)
    first = counts.cumsum() - counts  # where each corner's pairs begin
    return i, np.arange(len(i)) - np.repeat(first, counts) + i + 1


def segment_support(
    p0: np.ndarray,
    p1: np.ndarray,
    sx: np.ndarray,
    sy: np.ndarray,
    params: PlateParams,
    reach_px: int = 2,
    samples: int = 16,
) -> np.ndarray:
    """Edge support of many segments at once.

    Args:
        p0, p1: (M, 2) float64 ends of the segments, (x, y) px.
        sx, sy: int16 (H, W) Sobel sums of the image.
        params: edge_min and edge_angle_deg.
        reach_px: how far across a segment an edge may lie, px.
        samples: points looked at along the segment's middle 76 %.

    Returns:
        (M,) float64, for each segment the fraction of its points with, within reach_px
        across it (to the nearest pixel), a gradient of at least edge_min within
        edge_angle_deg of the segment's normal.
    """
    u, offsets = _steps(samples, reach_px)
    per = len(u) * len(offsets)
    if len(p0) * per <= _BLOCK:
        return _support(p0, p1, sx, sy, params, u, offsets)
    # in blocks that stay in the cache: over twice as fast for thousands of segments
    step = max(1, _BLOCK // per)
    return np.concatenate(
        [
            _support(p0[k : k + step], p1[k : k + step], sx, sy, params, u, offsets)
            for k in range(0, len(p0), step)
        ]
    )


def _support(p0, p1, sx, sy, params: PlateParams, u: np.ndarray, offsets: np.ndarray):
    """segment_support of one block of segments."""
    h, w = sx.shape
    d = p1 - p0
    length = np.maximum(np.hypot(d[:, 0], d[:, 1]), 1e-9)
    nx, ny = d[:, 1] / length, -d[:, 0] / length
    # (offsets, samples, M): points along each segment and across it, to the nearest pixel;
    # segments last, so that the reductions run over whole rows
    across_px = offsets[:, None, None]
    x = (p0[:, 0] + u[:, None] * d[:, 0]) + across_px * nx
    y = (p0[:, 1] + u[:, None] * d[:, 1]) + across_px * ny
    x += 0.5
    y += 0.5
    col = x.astype(np.intp)
    at = y.astype(np.intp)
    # truncating then clamping is clamping then truncating, in whole pixels
    np.minimum(np.maximum(col, 0, out=col), w - 1, out=col)
    np.minimum(np.maximum(at, 0, out=at), h - 1, out=at)
    at *= w
    at += col
    ax = sx.reshape(-1).take(at).astype(np.float32)
    ay = sy.reshape(-1).take(at).astype(np.float32)
    # in Sobel sums (8 slopes): exact, as the slopes' own squares are, below 2^24
    mag2 = ax * ax + ay * ay
    across = ax * nx + ay * ny
    cos2 = math.cos(math.radians(params.edge_angle_deg)) ** 2
    hit = (mag2 >= (8 * params.edge_min) ** 2) & (across * across >= cos2 * mag2)
    return np.logical_or.reduce(hit, axis=0).mean(axis=0)


def side_pairs(pts: np.ndarray, params: PlateParams) -> tuple[np.ndarray, np.ndarray]:
    """The pairs of corners that could be sides of a plate: plausible tilt and length.

    Args:
        pts: (N, 2) float64 corners, (x, y) px.
        params: width_range_px, min_height_px, aspect_range and max_tilt_deg.

    Returns:
        (horizontal, vertical): (K, 2) int64 index pairs into pts each, in the order of
        ``np.triu_indices(N, 1)``; a horizontal pair (a top or bottom side) with its left corner
        first, a vertical one (a left or right side) with its upper corner first.
    """
    i, j = _all_pairs(len(pts))
    x, y = pts[:, 0].copy(), pts[:, 1].copy()
    d = (x.take(j) - x.take(i), y.take(j) - y.take(i))
    length = np.hypot(*d)
    size = np.abs(d[0]), np.abs(d[1])
    out = []
    for axis in (0, 1):
        flip = d[axis] < 0
        tilt = np.arctan2(size[1 - axis], size[axis])
        if axis == 0:
            lo, hi = params.width_range_px[0] * 0.7, params.width_range_px[1] * 1.3
        else:
            lo = params.min_height_px * 0.7
            hi = params.width_range_px[1] / params.aspect_range[0] * 1.3
        keep = (tilt <= math.radians(params.max_tilt_deg[axis])) & (length >= lo) & (length <= hi)
        a, b, f = i[keep], j[keep], flip[keep]
        out.append(np.stack([np.where(f, b, a), np.where(f, a, b)], axis=1))
    return out[0], out[1]


def _supported(
    horizontal: np.ndarray, vertical: np.ndarray, pts: np.ndarray, sx, sy, params: PlateParams
) -> list[tuple[np.ndarray, np.ndarray]]:
    """The pairs of each orientation supported by edges, and their support. A quick look at
    three points first rules out most pairs of a textured scene; of the rest, at most
    _MAX_PAIRS an orientation go on, the best supported first and among equals those of the
    strongest corners (corners come strongest first, so a pair's rank is that of its weaker
    corner). Both orientations are looked at in one go."""
    both = np.concatenate([horizontal, vertical])
    quick = segment_support(pts[both[:, 0]], pts[both[:, 1]], sx, sy, params, 2, 3)
    kept = []
    for pairs, q in ((horizontal, quick[: len(horizontal)]), (vertical, quick[len(horizontal) :])):
        pairs, q = pairs[q >= 0.6], q[q >= 0.6]
        if len(pairs) > _MAX_PAIRS:
            pairs = pairs[np.lexsort((pairs.max(axis=1), -q))[:_MAX_PAIRS]]
        kept.append(pairs)
    both = np.concatenate(kept)
    support = segment_support(pts[both[:, 0]], pts[both[:, 1]], sx, sy, params)
    out = []
    for pairs, s in ((kept[0], support[: len(kept[0])]), (kept[1], support[len(kept[0]) :])):
        good = s >= params.min_support
        out.append((pairs[good], s[good]))
    return out


def fan(pts: np.ndarray, corner: np.ndarray, partner: np.ndarray, support: np.ndarray):
    """Which links, corner -> partner one way, are worth keeping: all of a corner's when it
    has at most _FAN_OUT; else partners along one line from it (a supported edge with more
    corners on it: glare, a pattern) are one direction, of which the nearest and the
    farthest are kept, for a side ends at a corner; of the directions, the _FAN_OUT best
    supported (then longest) are kept.

    Args:
        pts: (N, 2) corners.
        corner, partner: (K,) int indices into pts, a link each.
        support: (K,) the links' support.

    Returns:
        (K,) bool, the links kept.
    """
    keep = corner >= 0  # all, to begin with
    if len(corner) <= _FAN_OUT:
        return keep
    busy = (np.bincount(corner)[corner] > _FAN_OUT).nonzero()[0]
    if len(busy) == 0:
        return keep
    keep[busy] = False
    c = corner[busy]
    d = pts[partner[busy]] - pts[c]
    length = np.hypot(d[:, 0], d[:, 1])
    angle = np.arctan2(d[:, 1], d[:, 0])
    order = np.lexsort((angle, c))  # by corner, then round it
    s = support[busy][order]
    busy, c, length, angle = busy[order], c[order], length[order], angle[order]
    tol = np.maximum(math.radians(2.0), 2.0 / length)  # 2 px at the far end
    start = np.empty(len(c), bool)
    start[0] = True
    start[1:] = (c[1:] != c[:-1]) | (angle[1:] - angle[:-1] > tol[1:])
    first = start.nonzero()[0]  # each direction's first link
    cluster = start.cumsum() - 1
    near = np.lexsort((length, cluster))[first]  # nearest, the first of equals round it
    far = np.lexsort((-length, cluster))[first]
    best = np.maximum.reduceat(s, first)
    # each corner's directions, best supported then longest first, the first of equals
    # round it; the _FAN_OUT first kept
    owner = c[first]
    rank = np.lexsort((-length[far], -best, owner))
    owner = owner[rank]
    head = np.empty(len(rank), bool)
    head[0] = True
    head[1:] = owner[1:] != owner[:-1]
    place = np.arange(len(rank))
    place -= np.maximum.accumulate(np.where(head, place, 0))  # from the corner's first
    chosen = rank[place < _FAN_OUT]
    keep[busy[near[chosen]]] = True
    keep[busy[far[chosen]]] = True
    return keep


def _links(n: int, pairs: np.ndarray, support: np.ndarray, pts: np.ndarray) -> tuple:
    """The (n, n) bool matrices of the links kept forward (i -> j of each pair: right, down)
    and back (j -> i: left, up), each row a corner's partners."""
    fwd = np.zeros((n, n), bool)
    back = np.zeros((n, n), bool)
    i, j = pairs[:, 0], pairs[:, 1]
    f = fan(pts, i, j, support)
    fwd[i[f], j[f]] = True
    b = fan(pts, j, i, support)
    back[j[b], i[b]] = True
    return fwd, back


def candidates(pts: np.ndarray, sx, sy, params: PlateParams) -> tuple[np.ndarray, np.ndarray]:
    """Rectangle hypotheses, best supported first and larger first among equals.

    Each corner is paired only with a few partners each way (see :func:`fan`), so that a
    grid (ceiling tiles, a window) or an edge dotted with corners cannot swamp the search.

    Args:
        pts: (N, 2) float64 corners, strongest first.
        sx, sy: int16 (H, W) Sobel sums of the image.
        params: see :class:`PlateParams`.

    Returns:
        (scores (M,): the mean support of the sides, 0-1; quads (M, 4, 2) float64).
    """
    none = (np.zeros(0), np.zeros((0, 4, 2)))
    n = len(pts)
    (hp, hs), (vp, vs) = _supported(*side_pairs(pts, params), pts, sx, sy, params)
    if len(hp) == 0 or len(vp) == 0:
        return none
    sup_h = np.zeros((n, n))
    sup_h[hp[:, 0], hp[:, 1]] = hs
    sup_v = np.zeros((n, n))
    sup_v[vp[:, 0], vp[:, 1]] = vs
    right, left = _links(n, hp, hs, pts)
    down, up = _links(n, vp, vs, pts)
    missing, corners, known = _hypotheses(right, left, down, up, sup_h, sup_v)
    if len(missing) == 0:
        return none
    q = np.empty((len(missing), 4, 2))
    for k, at in enumerate(corners):
        q[:, k] = pts[at]
    part = (missing >= 0).nonzero()[0]
    mm = missing[part]
    q[part, mm] = q[part, (mm - 1) % 4] + q[part, (mm + 1) % 4] - q[part, (mm + 2) % 4]
    ok = quads_ok(q, params)
    score = known / 4
    # the missing corner's two sides, checked for all such hypotheses at once
    part = part[ok[part]]
    if len(part):
        mm = missing[part]
        p0 = np.concatenate([q[part, (mm - 1) % 4], q[part, mm]])
        p1 = np.concatenate([q[part, mm], q[part, (mm + 1) % 4]])
        s = segment_support(p0, p1, sx, sy, params, 2, 10).reshape(2, -1)
        ok[part] = s.min(axis=0) >= params.min_support
        score[part] += s.sum(axis=0) / 4
    sel = ok.nonzero()[0]
    q, score = q[sel], score[sel]
    area = 0.5 * np.abs(
        np.einsum("mi,mi->m", q[:, :, 0], q[:, _NEXT, 1])
        - np.einsum("mi,mi->m", q[:, :, 1], q[:, _NEXT, 0])
    )
    order = np.lexsort((-area, -np.round(score, 2)))
    return score[order], q[order]


def _hypotheses(
    right: np.ndarray,
    left: np.ndarray,
    down: np.ndarray,
    up: np.ndarray,
    sup_h: np.ndarray,
    sup_v: np.ndarray,
) -> tuple[np.ndarray, tuple[np.ndarray, ...], np.ndarray]:
    """The corner quadruples the links join: four corners by four sides, and three corners by
    two sides with the fourth missing.

    Args:
        right, left, down, up: (N, N) bool links kept each way (see :func:`fan`).
        sup_h, sup_v: (N, N) the support of each horizontal (left to right) and vertical (top
            to bottom) pair, 0 where there is none.

    Returns:
        (missing (M,): the corner each hypothesis lacks, -1 for none; the corners TL, TR, BR,
        BL as four (M,) index arrays (a missing corner's is a placeholder); (M,) the summed
        support of the sides it has).
    """
    # four corners, four sides: TL -> TR, TL -> BL, TR -> BR, BL -> BR; and TL, TR, BL
    # with BR missing
    ra, rb = right.nonzero()
    t, d1 = down[ra].nonzero()
    a1, b1 = ra[t], rb[t]
    t, c0 = (down[b1] & right[d1]).nonzero()
    a0, b0, d0 = a1[t], b1[t], d1[t]
    # three corners, two sides: the fourth corner completes the parallelogram
    t, c2 = down[rb].nonzero()  # TL, TR, BR: BL missing
    a2, b2 = ra[t], rb[t]
    lc, ld = left.nonzero()
    t, a3 = up[ld].nonzero()  # TL, BR, BL: TR missing
    c3, d3 = lc[t], ld[t]
    t, b4 = up[lc].nonzero()  # TR, BR, BL: TL missing
    c4, d4 = lc[t], ld[t]
    missing = np.repeat(_MISSING, [len(a0), len(a1), len(a2), len(a3), len(b4)])
    corners = (
        np.concatenate([a0, a1, a2, a3, b4]),
        np.concatenate([b0, b1, b2, a3, b4]),
        np.concatenate([c0, b1, c2, c3, c4]),
        np.concatenate([d0, d1, c2, d3, d4]),
    )
    known = np.concatenate(
        [
            sup_h[a0, b0] + sup_v[b0, c0] + sup_h[d0, c0] + sup_v[a0, d0],
            sup_h[a1, b1] + sup_v[a1, d1],
            sup_h[a2, b2] + sup_v[b2, c2],
            sup_h[d3, c3] + sup_v[a3, d3],
            sup_h[d4, c4] + sup_v[b4, c4],
        ]
    )
    return missing, corners, known


def quads_ok(q: np.ndarray, params: PlateParams) -> np.ndarray:
    """Which quads could be a plate's outline.

    Convex and clockwise in the image (y down), of plausible aspect and size, opposite sides of
    similar length (as a plate's are in perspective).

    Args:
        q: (M, 4, 2) float64 quads, TL, TR, BR, BL, (x, y) px.
        params: aspect_range, width_range_px and min_height_px.

    Returns:
        (M,) bool.
    """
    e = q[:, _NEXT] - q
    f = e[:, _NEXT]
    convex = (e[..., 0] * f[..., 1] - e[..., 1] * f[..., 0] > 0).all(axis=1)
    top, right, bottom, left = np.hypot(e[..., 0], e[..., 1]).T
    width, height = (top + bottom) / 2, (left + right) / 2
    lo, hi = params.width_range_px
    aspect = width / np.maximum(height, 1e-9)
    return (
        convex
        & (height >= params.min_height_px)
        & (width >= lo)
        & (width <= hi)
        & (aspect >= params.aspect_range[0])
        & (aspect <= params.aspect_range[1])
        & (np.maximum(top, bottom) <= 1.6 * np.minimum(top, bottom))
        & (np.maximum(left, right) <= 1.6 * np.minimum(left, right))
    )


def quad_ok(q: np.ndarray, params: PlateParams) -> bool:
    """:func:`quads_ok` for one quad.

    Args:
        q: (4, 2) float64, TL, TR, BR, BL.
        params: as :func:`quads_ok`.

    Returns:
        Whether it could be a plate's outline.
    """
    return bool(quads_ok(q[None], params)[0])
