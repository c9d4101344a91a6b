"""Doorplates: find the plate in a frame, rectify it for OCR, and say when glare spoils it.

The thesis (section 3.6.1, Example 3) found the rectangle of a doorplate among Harris corners.
This module does that, precisely and safely::

    found = detect_plate(frame, camera=THESIS_CAMERA)          # PlateDetection or NoPlate
    if found.found and found.readable:
        crop = rectify_plate(frame, found.corners_px, camera=THESIS_CAMERA)  # 300 x 120 grey
    elif found.found:
        ...  # glare: found.advice is Advice.MOVE or Advice.CHANGE_EXPOSURE
    else:
        ...  # found.reason says why there is none

1. **Corners**: Harris corners (:mod:`vision.corners`) above an absolute and a relative
   threshold, the strongest 200; by default the response is evaluated at every second pixel
   from full-resolution derivatives (``harris_stride``), twice as fast and as good here,
   since step 4 makes up the last pixel (``corner_scale`` shrinks the image itself too).
2. **Sides**: pairs of corners whose segment could be a side of a plate (near-horizontal for
   the top and bottom, near-vertical for the left and right, of a plausible length) and is
   *supported by edges*: along most of its length the gradient is strong and perpendicular
   to it, within a pixel or two. Each corner keeps a few partners each way, and of several
   along one edge line the nearest and the farthest, so that tiles or an edge dotted with
   corners do not swamp the search.
3. **Rectangles**: four corners joined by four supported sides, convex, of a plausible
   aspect ratio (mean width over mean height, 1.5-4 by default: a 0.30 x 0.12 m plate is
   2.5 face on, about 2.2 at 30 deg yaw and more when seen from below) and size; also three
   corners with two supported sides, the fourth corner completing the parallelogram when
   its two sides are supported too (a corner that Harris missed, in glare or low contrast).
   The best supported (then the largest) are refined first; a hypothesis overlapping a
   plate already found, or repeating one turned down, is skipped; one with no writing on
   it at all (a door handle) is turned down before refining.
4. **Refinement**: grey-level profiles across each side; on each, the outline is the
   outermost strong edge within a border's width beyond the strongest (so a plate with a
   dark border is measured to the border's outside, one without to its face), unless that
   makes the side's border much wider than the others' (a door frame or a poster next to
   the plate); a line fitted to these points per side, with outliers rejected; adjacent
   lines intersected, for sub-pixel corners. A fitted side less supported by edges than the
   hypothesis's own keeps the latter. With a camera model, the points are undistorted first
   and the lines fitted where the plate's sides are straight.
5. **Verification and score**: every side of the outline supported by edges along most of
   its length; the light face against the outline's dark side (a dark border, or what lies
   beyond); writing on it (dark marks of letter height inside, clear of the outline: a door
   handle or a blank panel has none). Score: mean support, times a contrast term, times the
   fraction of the inside that is face or writing. The best is returned, or all of them
   that do not overlap.
6. **Glare** (the thesis's failure case): a stretch of a line of writing saturated over the
   line's height and longer than a letter or two -- letters should be there and none are --
   or, with no writing left, a plate (twice min_height_px or more) over half saturated.
   Advice: *move* when writing is left beside it (a specular highlight moves with the
   viewpoint), *change exposure* when all of it is washed out. A glared plate is returned
   with ``glare=True`` and is never to be read; an over-exposed plate whose writing is
   intact is readable and not glare.

Only geometry and contrast are used -- no colours, no fonts, nothing of the renderer's look.
The detector assumes a plate lighter than its border or surroundings, with dark writing, as
in the design; it works on grey levels, so a plate of the same grey as its wall is not seen.

Images: uint8 grey (H, W) or BGR (H, W, 3). Points are (x, y) pixels of the input image
(distorted pixels for a camera frame). A plate that is not there is a :class:`NoPlate`
result, not an exception; bad input raises :class:`vision.errors.ImageError`, bad parameters
:class:`vision.errors.ParameterError`.
"""

import math
from dataclasses import dataclass, field, replace
from enum import Enum

import cv2
import numpy as np

from vision.camera import CameraModel
from vision.corners import as_grey, harris_corners, image_gradients
from vision.errors import ImageError, ParameterError

__all__ = [
    "Advice",
    "GlareCheck",
    "NoPlate",
    "NoPlateReason",
    "PlateDetection",
    "PlateParams",
    "assess_glare",
    "detect_plate",
    "detect_plates",
    "rectify_plate",
]

_CROP = (120, 48)  # (w, h) of the upright crop that candidates are verified on


class Advice(Enum):
    """What to do about a plate that glare spoils."""

    MOVE = "move"  # a specular highlight: look from elsewhere
    CHANGE_EXPOSURE = "change exposure"  # the whole plate washed out: expose less


class NoPlateReason(Enum):
    """Why no plate was found."""

    NO_CORNERS = "no corners: the image is flat, dark or blurred"
    NO_RECTANGLE = "no four corners form a plausible plate outline supported by edges"
    NOT_A_PLATE = "rectangles were found, but none is a light plate with writing on it"


@dataclass(frozen=True)
class PlateParams:
    """How plates are looked for. Lengths are in pixels of the input image.

    Attributes:
        harris_k, harris_sigma, harris_nms_px: the corner detector's k (0.04-0.15),
            Gaussian window (px) and suppression radius (px).
        harris_stride: 2 to evaluate the Harris response at every second pixel (from full
            resolution derivatives: about twice as fast, the same corners to a pixel, which
            refinement makes up), 1 at every pixel.
        harris_threshold_rel, harris_threshold_abs: a corner's response must exceed this
            fraction of the strongest one and this absolute value, (grey levels / px)^4
            (100: about a corner between areas 20 grey levels apart; R grows as contrast^4).
        max_corners: how many of the strongest corners to consider.
        corner_scale: look for corners and rectangles on the image shrunk by this factor
            (0.5: faster again, but fewer small or low-contrast plates found; refinement is
            always at full resolution); 1 for the full image.
        max_refine: how many rectangle hypotheses, best supported first, to look at closely
            (the rest are not).
        aspect_range: (min, max) of the outline's mean width over its mean height.
        width_range_px: (min, max) of its mean width.
        min_height_px: the least mean height (writing on a lower plate cannot be read).
        max_tilt_deg: how far the top and bottom may be from horizontal, and the left and
            right from vertical (perspective, the lens, roll).
        edge_min: the least gradient across a side for it to count as an edge there, grey
            levels per px.
        edge_angle_deg: how far the gradient may turn from the side's normal.
        min_support: the least fraction of each side's length that must be edge, for a pair
            of corners to be a side.
        min_outline_support: the same for every side of the refined outline (an outline
            made of the ends of letters, or of unrelated edges, is supported only in parts).
        border_frac: the widest border between the light face and the outline, as a
            fraction of the plate's height (step 4 of the module).
        min_contrast: the least difference between the face and the outline's dark side,
            grey levels.
        ink_range: (min, max) fraction of the inside that writing must cover.
        min_score: candidates scoring less (0-1) are not plates.
        saturation_level: grey level at or above which a pixel counts as saturated.
        glare_run_frac: how long a stretch of a line of writing, saturated over the line's
            height, must be to be glare hiding letters, in line heights (a capital letter is
            about 0.7 of one, a word space 0.3-0.4, the gap at a full stop about 1).
    """

    harris_k: float = 0.04
    harris_sigma: float = 1.2
    harris_threshold_rel: float = 0.0005
    harris_threshold_abs: float = 100.0
    harris_nms_px: int = 2
    harris_stride: int = 2
    max_corners: int = 200
    corner_scale: float = 1.0
    max_refine: int = 8
    aspect_range: tuple[float, float] = (1.5, 4.0)
    width_range_px: tuple[float, float] = (24.0, 600.0)
    min_height_px: float = 10.0
    max_tilt_deg: tuple[float, float] = (40.0, 30.0)
    edge_min: float = 6.0
    edge_angle_deg: float = 30.0
    min_support: float = 0.6
    min_outline_support: float = 0.8
    border_frac: float = 0.15
    min_contrast: float = 20.0
    ink_range: tuple[float, float] = (0.01, 0.6)
    min_score: float = 0.5
    saturation_level: int = 250
    glare_run_frac: float = 1.5

    def __post_init__(self) -> None:
        try:
            pairs_ok = all(
                len(getattr(self, n)) == 2 and 0 <= getattr(self, n)[0] < getattr(self, n)[1]
                for n in ("aspect_range", "width_range_px", "ink_range")
            )
            checks = {  # name: (in range, the range)
                "harris_k": (0.04 <= self.harris_k <= 0.15, "0.04-0.15 (the thesis's eq. 3.11)"),
                "harris_sigma": (0 < self.harris_sigma <= 32, "more than 0 and up to 32 px"),
                "harris_threshold_rel": (0 <= self.harris_threshold_rel < 1, "a fraction, 0-1"),
                "harris_threshold_abs": (self.harris_threshold_abs >= 0, ">= 0"),
                "harris_nms_px": (self.harris_nms_px >= 1, "a whole number of px >= 1"),
                "harris_stride": (self.harris_stride in (1, 2) and self.harris_sigma >= 1,
                                  "1, or 2 with harris_sigma >= 1"),
                "max_corners": (self.max_corners >= 4, ">= 4"),
                "corner_scale": (0.2 <= self.corner_scale <= 1, "0.2-1"),
                "max_refine": (self.max_refine >= 1, ">= 1"),
                "min_height_px": (self.min_height_px > 0, "more than 0 px"),
                "max_tilt_deg": (len(self.max_tilt_deg) == 2
                                 and all(0 < t < 90 for t in self.max_tilt_deg),
                                 "(top and bottom, left and right), each 0-90 deg"),
                "edge_min": (self.edge_min > 0, "more than 0 grey levels per px"),
                "edge_angle_deg": (0 < self.edge_angle_deg < 90, "0-90 deg"),
                "min_support": (0 < self.min_support <= 1, "a fraction, more than 0, up to 1"),
                "min_outline_support": (0 <= self.min_outline_support <= 1, "a fraction, 0-1"),
                "border_frac": (0 <= self.border_frac < 0.5, "0-0.5 of the plate's height"),
                "min_contrast": (self.min_contrast >= 0, ">= 0 grey levels"),
                "min_score": (0 <= self.min_score < 1, "0-1"),
                "saturation_level": (1 <= self.saturation_level <= 255, "a grey level 1-255"),
                "glare_run_frac": (self.glare_run_frac > 0, "more than 0 line heights"),
            }  # fmt: skip
        except TypeError as err:
            raise ParameterError(f"PlateParams: {err}; give numbers, and pairs as tuples") from err
        if not pairs_ok:
            raise ParameterError(
                f"aspect_range = {self.aspect_range}, width_range_px = {self.width_range_px}, "
                f"ink_range = {self.ink_range}: give each as (min, max) with 0 <= min < max"
            )
        for name, (ok, allowed) in checks.items():
            if not ok:
                raise ParameterError(f"{name} = {getattr(self, name)!r}; give {allowed}")


@dataclass(frozen=True)
class GlareCheck:
    """Whether glare or saturation spoils a plate.

    Attributes:
        glare: saturation hides part of the writing: do not read the plate.
        advice: what to do about it (None without glare).
        saturated_frac: fraction of the plate's inside at or above the saturation level.
        hidden_run: the longest stretch of a line of writing saturated over its height, in
            line heights (inf when no writing is left on a saturated plate).
    """

    glare: bool
    advice: Advice | None
    saturated_frac: float
    hidden_run: float


@dataclass(frozen=True)
class PlateDetection:
    """A doorplate found in an image.

    Attributes:
        corners_px: TL, TR, BR, BL as (x, y) pixels of the input image, sub-pixel.
        score: 0-1, higher is surer (edge support, contrast, a clean inside).
        support: fraction of each side (top, right, bottom, left) along which the gradient
            is strong and perpendicular to it.
        contrast: the face's grey level minus that of the outline's dark side.
        ink_frac: fraction of the inside that is writing.
        glare: glare spoils the plate: do not read it; see ``advice``.
        advice: what to do about glare; None without.
        saturated_frac: fraction of the inside at or above the saturation level.
        found: always True (NoPlate's is False).
    """

    corners_px: tuple[tuple[float, float], ...]
    score: float
    support: tuple[float, float, float, float]
    contrast: float
    ink_frac: float
    glare: bool = False
    advice: Advice | None = None
    saturated_frac: float = 0.0
    found: bool = field(default=True, init=False)

    @property
    def readable(self) -> bool:
        """Whether the plate may go to OCR (no glare)."""
        return not self.glare

    @property
    def corners(self) -> np.ndarray:
        """The corners as a (4, 2) float64 array."""
        return np.array(self.corners_px, dtype=np.float64)


@dataclass(frozen=True)
class NoPlate:
    """No plate in the image, and why.

    Attributes:
        reason: the stage at which the search ended.
        detail: the numbers behind it (corners, rectangles, candidates refined).
        found: always False.
    """

    reason: NoPlateReason
    detail: str = ""
    found: bool = field(default=False, init=False)


# --- corners to rectangle hypotheses -------------------------------------------------------


def _segment_support(
    p0: np.ndarray, p1: np.ndarray, gx: np.ndarray, gy: np.ndarray, params: PlateParams,
    reach_px: int = 2, samples: int = 16,
) -> np.ndarray:  # fmt: skip
    """Edge support of many segments at once: for each (M,) segment p0 -> p1, the fraction
    of ``samples`` points along its middle 76 % with a gradient of at least edge_min within
    edge_angle_deg of the segment's normal, within reach_px of it."""
    h, w = gx.shape
    d = p1 - p0
    length = np.maximum(np.hypot(d[:, 0], d[:, 1]), 1e-9)
    nx, ny = d[:, 1] / length, -d[:, 0] / length
    u = np.linspace(0.12, 0.88, samples)
    offsets = np.arange(-reach_px, reach_px + 1, dtype=np.float64)
    # (M, samples, offsets): points along each segment and across it, to the nearest pixel
    x = (p0[:, 0, None] + u * d[:, 0, None])[:, :, None] + offsets * nx[:, None, None]
    y = (p0[:, 1, None] + u * d[:, 1, None])[:, :, None] + offsets * ny[:, None, None]
    at = np.clip(y + 0.5, 0, h - 1).astype(np.intp) * w + np.clip(x + 0.5, 0, w - 1).astype(np.intp)
    ax, ay = np.take(gx.reshape(-1), at), np.take(gy.reshape(-1), at)
    across = ax * nx[:, None, None] + ay * ny[:, None, None]
    mag2 = ax * ax + ay * ay
    cos2 = math.cos(math.radians(params.edge_angle_deg)) ** 2
    hit = ((mag2 >= params.edge_min**2) & (across * across >= cos2 * mag2)).any(axis=2)
    return hit.mean(axis=1)


def _side_pairs(pts: np.ndarray, params: PlateParams, horizontal: bool) -> np.ndarray:
    """Index pairs (i, j), i left of (above) j, that could be a top or bottom (a left or
    right) side: tilt and length plausible."""
    i, j = np.triu_indices(len(pts), 1)
    axis = 0 if horizontal else 1
    flip = pts[j, axis] < pts[i, axis]
    i, j = np.where(flip, j, i), np.where(flip, i, j)
    d = pts[j] - pts[i]
    length = np.hypot(d[:, 0], d[:, 1])
    tilt = np.arctan2(np.abs(d[:, 1 - axis]), d[:, axis])
    if horizontal:
        lo, hi = params.width_range_px[0] * 0.7, params.width_range_px[1] * 1.3
    else:
        lo = params.min_height_px * 0.7
        hi = params.width_range_px[1] / params.aspect_range[0] * 1.3
    tilt_max = math.radians(params.max_tilt_deg[axis])
    keep = (tilt <= tilt_max) & (length >= lo) & (length <= hi)
    return np.stack([i[keep], j[keep]], axis=1)


_MAX_PAIRS = 400  # sides checked in full per orientation: bounds the time on a grid of tiles


def _supported(pairs: np.ndarray, pts: np.ndarray, gx, gy, params: PlateParams):
    """The pairs supported by edges, and their support. A quick look at three points first
    rules out most pairs of a textured scene; of the rest, at most _MAX_PAIRS go on, the
    best supported first and among equals those of the strongest corners (corners come
    strongest first, so a pair's rank is that of its weaker corner)."""
    if len(pairs):
        quick = _segment_support(pts[pairs[:, 0]], pts[pairs[:, 1]], gx, gy, params, 2, 3)
        pairs, quick = pairs[quick >= 0.6], quick[quick >= 0.6]
        if len(pairs) > _MAX_PAIRS:
            pairs = pairs[np.lexsort((pairs.max(axis=1), -quick))[:_MAX_PAIRS]]
    if len(pairs) == 0:
        return pairs, np.zeros(0)
    support = _segment_support(pts[pairs[:, 0]], pts[pairs[:, 1]], gx, gy, params)
    keep = support >= params.min_support
    return pairs[keep], support[keep]


def _quads_ok(q: np.ndarray, params: PlateParams) -> np.ndarray:
    """For quads (M, 4, 2) TL, TR, BR, BL: convex and clockwise in the image (y down), of
    plausible aspect and size, opposite sides of similar length (as a plate's are in
    perspective)."""
    e = np.roll(q, -1, axis=1) - q
    f = np.roll(e, -1, axis=1)
    convex = (e[..., 0] * f[..., 1] - e[..., 1] * f[..., 0] > 0).all(axis=1)
    top, right, bottom, left = np.hypot(e[..., 0], e[..., 1]).T
    width, height = (top + bottom) / 2, (left + right) / 2
    lo, hi = params.width_range_px
    aspect = width / np.maximum(height, 1e-9)
    return (
        convex
        & (height >= params.min_height_px) & (width >= lo) & (width <= hi)
        & (aspect >= params.aspect_range[0]) & (aspect <= params.aspect_range[1])
        & (np.maximum(top, bottom) <= 1.6 * np.minimum(top, bottom))
        & (np.maximum(left, right) <= 1.6 * np.minimum(left, right))
    )  # fmt: skip


def _quad_ok(q: np.ndarray, params: PlateParams) -> bool:
    return bool(_quads_ok(q[None], params)[0])


_FAN_OUT = 8  # directions kept per corner and way (right, down, left, up)


def _fan(pts: np.ndarray, a: int, partners: list[tuple[int, float]]) -> set[int]:
    """The partners of corner ``a`` worth pairing it with one way. Partners along one line
    from it (a supported edge with more corners on it: glare, a pattern) are one direction,
    of which the nearest and the farthest are kept, for a side ends at a corner; of the
    directions, the _FAN_OUT best supported (then longest) are kept."""
    if len(partners) <= _FAN_OUT:
        return {b for b, _ in partners}
    b = np.array([p for p, _ in partners])
    s = np.array([q for _, q in partners])
    d = pts[b] - pts[a]
    length = np.hypot(d[:, 0], d[:, 1])
    angle = np.arctan2(d[:, 1], d[:, 0])
    order = np.argsort(angle)
    tol = np.maximum(math.radians(2.0), 2.0 / length[order])  # 2 px at the far end
    cluster = np.concatenate([[0], np.cumsum(np.diff(angle[order]) > tol[1:])])
    groups = []
    for k in range(cluster[-1] + 1):
        members = order[cluster == k]
        near, far = members[length[members].argmin()], members[length[members].argmax()]
        groups.append((-s[members].max(), -length[far], {int(b[near]), int(b[far])}))
    groups.sort(key=lambda g: (g[0], g[1]))
    return set().union(*(g[2] for g in groups[:_FAN_OUT]))


def _candidates(pts: np.ndarray, gx, gy, params: PlateParams) -> list[tuple[float, np.ndarray]]:
    """Rectangle hypotheses, (mean support of the sides, corners TL, TR, BR, BL (4, 2)),
    best supported first and larger first among equals. Each corner is paired only with a
    few partners each way (see _fan), so that a grid (ceiling tiles, a window) or an edge
    dotted with corners cannot swamp the search."""
    sup: dict[tuple[int, int], float] = {}
    links: dict[str, dict[int, list[tuple[int, float]]]] = {
        k: {} for k in ("right", "left", "down", "up")
    }
    hp, hs = _supported(_side_pairs(pts, params, True), pts, gx, gy, params)
    vp, vs = _supported(_side_pairs(pts, params, False), pts, gx, gy, params)
    for pairs, supports, fwd, back in ((hp, hs, "right", "left"), (vp, vs, "down", "up")):
        for (a, b), s in zip(pairs.tolist(), supports.tolist(), strict=True):
            sup[a, b] = s
            links[fwd].setdefault(a, []).append((b, s))
            links[back].setdefault(b, []).append((a, s))
    best = {k: {c: _fan(pts, c, v) for c, v in d.items()} for k, d in links.items()}
    right, left, down, up = best["right"], best["left"], best["down"], best["up"]
    keys, idx, missing, known = [], [], [], []
    for a, bs in right.items():  # four corners, four sides
        for d in down.get(a, ()):
            for b in bs:
                for c in down.get(b, set()) & right.get(d, set()):
                    keys.append((a, b, c, d))
                    idx.append((a, b, c, d))
                    missing.append(-1)
                    known.append(sup[a, b] + sup[b, c] + sup[d, c] + sup[a, d])
    # three corners, two sides: the fourth corner completes the parallelogram
    for a, bs in right.items():
        for b in bs:
            for d in down.get(a, ()):  # TL, TR, BL: BR missing
                keys.append((a, b, -1, d))
                idx.append((a, b, b, d))
                missing.append(2)
                known.append(sup[a, b] + sup[a, d])
            for c in down.get(b, ()):  # TL, TR, BR: BL missing
                keys.append((a, b, c, -1))
                idx.append((a, b, c, c))
                missing.append(3)
                known.append(sup[a, b] + sup[b, c])
    for c, ds in left.items():
        for d in ds:
            for a in up.get(d, ()):  # TL, BR, BL: TR missing
                keys.append((a, -1, c, d))
                idx.append((a, a, c, d))
                missing.append(1)
                known.append(sup[d, c] + sup[a, d])
            for b in up.get(c, ()):  # TR, BR, BL: TL missing
                keys.append((-1, b, c, d))
                idx.append((b, b, c, d))
                missing.append(0)
                known.append(sup[d, c] + sup[b, c])
    if not keys:
        return []
    q = pts[np.array(idx)]  # (M, 4, 2)
    m = np.array(missing)
    part = np.flatnonzero(m >= 0)
    mm = m[part]
    q[part, mm] = q[part, (mm - 1) % 4] + q[part, (mm + 1) % 4] - q[part, (mm + 2) % 4]
    ok = _quads_ok(q, params)
    score = np.array(known) / 4
    # the missing corner's two sides, checked for all such hypotheses at once
    part = part[ok[part]]
    if len(part):
        mm = m[part]
        p0 = np.concatenate([q[part, (mm - 1) % 4], q[part, mm]])
        p1 = np.concatenate([q[part, mm], q[part, (mm + 1) % 4]])
        s = _segment_support(p0, p1, gx, gy, params, 2, 10).reshape(2, -1)
        ok[part] = s.min(axis=0) >= params.min_support
        score[part] += s.sum(axis=0) / 4
    sel = np.flatnonzero(ok)
    area = 0.5 * np.abs(
        np.einsum("mi,mi->m", q[sel, :, 0], np.roll(q[sel, :, 1], -1, axis=1))
        - np.einsum("mi,mi->m", q[sel, :, 1], np.roll(q[sel, :, 0], -1, axis=1))
    )
    order = np.lexsort((-area, -np.round(score[sel], 2)))
    return [(float(score[sel[i]]), q[sel[i]]) for i in order]


# --- refinement ----------------------------------------------------------------------------


def _bilinear(grey: np.ndarray, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Grey levels at sub-pixel points (float64), edges clamped."""
    h, w = grey.shape
    x = np.clip(x, 0.0, w - 1.001)
    y = np.clip(y, 0.0, h - 1.001)
    x0, y0 = x.astype(np.intp), y.astype(np.intp)
    fx, fy = x - x0, y - y0
    g = grey.astype(np.float64, copy=False) if grey.dtype != np.uint8 else grey
    top = g[y0, x0] * (1 - fx) + g[y0, x0 + 1] * fx
    bottom = g[y0 + 1, x0] * (1 - fx) + g[y0 + 1, x0 + 1] * fx
    return top * (1 - fy) + bottom * fy


def _fit_lines(p: np.ndarray, side: np.ndarray, n_sides: int = 4) -> list | None:
    """Total-least-squares lines (point, unit direction), one per side label, outliers
    (residuals over 3 robust sigmas) rejected in three rounds; None when a side has fewer
    than 4 points."""
    keep = np.ones(len(p), bool)
    lines: list = []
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
        limit = np.empty(n_sides)
        for s in range(n_sides):
            rs = r[(side == s) & keep]
            limit[s] = 3 * (1.4826 * _median(rs) + 0.2)
        keep = r <= limit[side]
        lines = [(np.array([cx[s], cy[s]]), np.array([ux[s], uy[s]])) for s in range(n_sides)]
    return lines


def _median(a: np.ndarray) -> float:
    """The median (the upper one for an even count); np.median is slow on small arrays."""
    return float(np.partition(a, len(a) // 2)[len(a) // 2])


def _undistort(camera: CameraModel, uv: np.ndarray) -> np.ndarray:
    # ten fixed-point steps converge to far under 0.01 px for lenses like the thesis's
    xy = camera.undistort_normalised(camera.pixels_to_normalised(uv), iterations=10)
    return camera.normalised_to_pixels(xy)


def _corners_of(lines: list, camera: CameraModel | None) -> np.ndarray | None:
    """Where the lines of the sides top, right, bottom, left meet: TL, TR, BR, BL in the
    image's pixels (distorted again when there is a camera)."""
    corners = []
    for s in range(4):
        (c1, d1), (c2, d2) = lines[s - 1], lines[s]  # side s-1 ends where side s starts
        a = np.array([d1, -d2]).T
        if abs(np.linalg.det(a)) < 1e-9:
            return None
        corners.append(c1 + np.linalg.solve(a, c2 - c1)[0] * d1)
    out = np.array(corners)
    return out if camera is None else camera.distort_points(out)


def _refine(
    grey: np.ndarray, q: np.ndarray, gx, gy, params: PlateParams, camera: CameraModel | None
) -> np.ndarray | None:
    """The sub-pixel outline of a hypothesis (step 4 of the module), or None."""
    e = np.roll(q, -1, axis=0) - q
    lengths = np.hypot(e[:, 0], e[:, 1])
    height = (lengths[1] + lengths[3]) / 2
    reach = float(np.clip(0.25 * height, 3.0, 20.0))
    border = max(2.0, params.border_frac * height)
    step = 0.5
    t = np.arange(-reach, reach + step / 2, step)  # along the outward normal
    n_samp = np.clip(lengths / 2, 8, 48).astype(int)
    u = np.concatenate([np.linspace(0.1, 0.9, n) for n in n_samp])
    side = np.repeat(np.arange(4), n_samp)
    tang = e / lengths[:, None]
    out = np.stack([tang[:, 1], -tang[:, 0]], axis=1)[side]  # outward: the quad is clockwise
    base = q[side] + u[:, None] * e[side]
    prof = _bilinear(grey, base[:, 0, None] + t * out[:, 0, None],
                     base[:, 1, None] + t * out[:, 1, None])  # fmt: skip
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
    good = (smax >= params.edge_min) & (idx > 0) & (idx < len(t) - 1)
    # A border is about as wide on every side: a side whose outermost edges lie much further
    # out than the others' has found something beyond the plate (a door frame behind it, a
    # poster beside it). There, take the edge nearest the others' border width beyond the
    # strongest, or, with none near, that width itself.
    offset = t[np.maximum(idx, 0)] - t[strongest]
    side_off = np.array([_median(offset[good & (side == k)]) if (good & (side == k)).any()
                         else 0.0 for k in range(4)])  # fmt: skip
    width = float(np.median(side_off))
    extrapolate = np.zeros(len(prof), bool)
    for k in np.flatnonzero(side_off > 1.5 * width + 1.5):
        on = side == k
        dist = np.where(peak[on], np.abs(t - (ts[on] + width)), np.inf)
        near = dist.argmin(axis=1)
        idx[on] = near
        extrapolate[on] = dist[np.arange(len(near)), near] > max(1.5, 0.5 * width)
        good[on] = (smax[on] >= params.edge_min) & (near > 0) & (near < len(t) - 1)
    # edges much weaker than the rest of their side are noise or something else
    chosen = mag[every, np.clip(idx, 0, len(t) - 1)]
    for k in range(4):
        on = good & (side == k)
        if on.any():
            good[on] &= chosen[on] >= 0.3 * _median(chosen[on])
    rows = np.flatnonzero(good)
    i = idx[rows]
    m0, m1, m2 = mag[rows, i - 1], mag[rows, i], mag[rows, i + 1]
    curv = m0 - 2 * m1 + m2
    sub = np.where(curv < 0, 0.5 * (m0 - m2) / np.where(curv < 0, curv, -1.0), 0.0)
    te = t[i] + np.clip(sub, -0.5, 0.5) * step
    ex = extrapolate[rows]
    te[ex] = t[strongest[rows][ex]] + width
    pts = base[rows] + te[:, None] * out[rows]
    if camera is not None:
        pts = _undistort(camera, pts)
    lines = _fit_lines(pts, side[rows])
    if lines is None:
        return None
    refined = _corners_of(lines, camera)
    if refined is None:
        return None
    # a fitted side less supported by edges than the hypothesis's own keeps the latter
    fitted = _segment_support(refined, np.roll(refined, -1, axis=0), gx, gy, params, 1, 24)
    given = _segment_support(q, np.roll(q, -1, axis=0), gx, gy, params, 1, 24)
    worse = np.flatnonzero(given > fitted + 0.1)
    if len(worse):
        ideal = q if camera is None else _undistort(camera, q)
        for k in worse:
            d = ideal[(k + 1) % 4] - ideal[k]
            lines[k] = (ideal[k], d / max(float(np.hypot(*d)), 1e-9))
        refined = _corners_of(lines, camera)
    if refined is None or not np.isfinite(refined).all():
        return None
    if np.abs(refined - q).max() > reach + border + 3:
        return None
    return refined


# --- verification and glare ----------------------------------------------------------------


def _warp(
    grey: np.ndarray, corners: np.ndarray, size: tuple[int, int], camera: CameraModel | None
) -> np.ndarray:
    """The quad mapped onto an upright (width, height) rectangle: its outline on the crop's
    outer pixel edges. With a camera, sampled through the lens model."""
    w, h = size
    dst = np.array([[0, 0], [w, 0], [w, h], [0, h]], np.float32) - 0.5
    flags = cv2.INTER_LINEAR
    if camera is None:
        H = cv2.getPerspectiveTransform(dst, corners.astype(np.float32))
        return cv2.warpPerspective(grey, H, (w, h), flags=flags | cv2.WARP_INVERSE_MAP,
                                   borderMode=cv2.BORDER_REPLICATE)  # fmt: skip
    H = cv2.getPerspectiveTransform(dst, _undistort(camera, corners).astype(np.float32))
    v, u = np.mgrid[0:h, 0:w].astype(np.float64)
    p = H @ np.stack([u.ravel(), v.ravel(), np.ones(u.size)])
    src = camera.distort_points((p[:2] / p[2]).T).astype(np.float32)
    return cv2.remap(grey, src[:, 0].reshape(h, w), src[:, 1].reshape(h, w), flags,
                     borderMode=cv2.BORDER_REPLICATE)  # fmt: skip


def _inner(crop: np.ndarray) -> np.ndarray:
    """A plate's inside, clear of its outline: 8 % of the height off the top and bottom,
    4 % of the width off the sides."""
    h, w = crop.shape
    my, mx = max(1, round(0.08 * h)), max(1, round(0.04 * w))
    return crop[my : h - my, mx : w - mx]


def _noise_sigma(pixels: np.ndarray) -> float:
    """Pixel noise, grey levels, robustly: the median absolute difference of horizontal
    neighbours is 0.954 sigma for white noise; the few edges do not move the median."""
    if pixels.shape[1] < 2:
        return 0.0
    return _median(np.abs(np.diff(pixels.astype(np.float32), axis=1)).ravel()) / 0.954


def _writing(inner: np.ndarray, noise: float) -> tuple[np.ndarray, float]:
    """Dark marks on a plate: pieces of letter height (at least 12 % of the inside's, so not
    specks, dots or thin lines), clear of the edge of the inside (pieces touching it are the
    outline's blurred edge, or something beyond a wrong one), darker than the face around
    them (a local median, so that uneven light is no writing) by four noise sigmas (at least
    8 grey levels), and somewhere by eight (at least 16).

    Args:
        inner: uint8 (H, W), a plate's inside.
        noise: pixel noise in the image the plate comes from, grey levels.

    Returns:
        (the writing, uint8 (H, W) 0/1; the fraction of the inside it covers).
    """
    k = max(5, round(0.3 * inner.shape[0]) | 1)  # wider than a stroke
    depth = cv2.medianBlur(inner, k).astype(np.float32) - inner
    ink = (depth > max(4.0 * noise, 8.0)).astype(np.uint8)
    n, labels, stats, _ = cv2.connectedComponentsWithStats(ink, connectivity=8)
    if n <= 1:
        return np.zeros_like(ink), 0.0
    h, w = inner.shape
    x0, y0 = stats[:, cv2.CC_STAT_LEFT], stats[:, cv2.CC_STAT_TOP]
    x1, y1 = x0 + stats[:, cv2.CC_STAT_WIDTH], y0 + stats[:, cv2.CC_STAT_HEIGHT]
    deep = np.bincount(labels[depth >= max(8.0 * noise, 16.0)], minlength=n) > 0
    tall = stats[:, cv2.CC_STAT_HEIGHT] >= max(3.0, 0.12 * h)  # letters, not specks or lines
    good = (x0 > 0) & (y0 > 0) & (x1 < w) & (y1 < h) & (stats[:, cv2.CC_STAT_AREA] >= 4)
    good &= deep & tall
    good[0] = False  # the background
    mask = good[labels].astype(np.uint8)
    return mask, float(mask.mean())


def _lines_of(writing: np.ndarray) -> list[tuple[int, int, float, float]]:
    """Lines of writing: runs of rows with writing, joined across gaps of up to a quarter of
    their height (accents above capitals leave such gaps), runs under 0.4 of the tallest
    (accents alone) dropped. Each is (first row, last row, and the columns the line would
    span if centred: its extent mirrored about the plate's centre)."""
    w = writing.shape[1]
    rows = np.flatnonzero(writing.any(axis=1))
    if len(rows) == 0:
        return []
    runs = [[rows[0], rows[0]]]
    for r in rows[1:]:
        if r == runs[-1][1] + 1:
            runs[-1][1] = r
        else:
            runs.append([r, r])
    merged = [runs[0]]
    for r0, r1 in runs[1:]:
        p0, p1 = merged[-1]
        if r0 - p1 - 1 <= max(2, 0.25 * max(p1 - p0 + 1, r1 - r0 + 1)):
            merged[-1][1] = r1
        else:
            merged.append([r0, r1])
    tallest = max(r1 - r0 + 1 for r0, r1 in merged)
    out = []
    for r0, r1 in merged:
        if r1 - r0 + 1 >= 0.4 * tallest:
            cols = np.flatnonzero(writing[r0 : r1 + 1].any(axis=0))
            reach = float(np.abs(cols + 0.5 - w / 2).max())
            out.append((int(r0), int(r1), w / 2 - reach, w / 2 + reach))
    return out


def _glare(inner: np.ndarray, writing: np.ndarray, params: PlateParams) -> GlareCheck:
    """Glare (step 6 of the module): on a line of writing, within the columns it would span
    if centred (so that a blob over one end of a name counts, and the empty margins beside a
    short line do not), a stretch of columns saturated over the line's height (its middle
    80 %) longer than glare_run_frac line heights. With no writing left: glare when over
    half the plate is saturated."""
    w = inner.shape[1]
    sat = inner >= params.saturation_level
    sat_frac = float(sat.mean())
    if not sat.any():
        return GlareCheck(False, None, 0.0, 0.0)
    lines = _lines_of(writing)
    if not lines:
        if sat_frac < 0.5:
            return GlareCheck(False, None, sat_frac, 0.0)
        return GlareCheck(True, Advice.CHANGE_EXPOSURE, sat_frac, math.inf)
    worst = 0.0
    hidden = np.zeros(w, bool)  # columns where a line is hidden
    for r0, r1, c0, c1 in lines:
        line_h = r1 - r0 + 1
        m = round(0.1 * line_h)
        full = sat[r0 + m : r1 + 1 - m].all(axis=0)
        full[: max(0, math.floor(c0))] = False
        full[min(w, math.ceil(c1)) :] = False
        edges = np.flatnonzero(np.diff(np.concatenate([[0], full.astype(np.int8), [0]])))
        for a, b in zip(edges[::2], edges[1::2], strict=True):
            run = (b - a) / line_h
            worst = max(worst, run)
            if run >= params.glare_run_frac:
                hidden[a:b] = True
    if worst < params.glare_run_frac:
        return GlareCheck(False, None, sat_frac, worst)
    # writing left away from the hidden stretches: a local highlight
    reach = max(r1 - r0 + 1 for r0, r1, _, _ in lines)
    near = cv2.dilate(hidden.astype(np.uint8)[None, :], np.ones((1, 2 * reach + 1), np.uint8))
    left = float(writing[:, near[0] == 0].sum()) / writing.size
    advice = Advice.MOVE if left >= 0.005 else Advice.CHANGE_EXPOSURE
    return GlareCheck(True, advice, sat_frac, worst)


def _inspect(grey: np.ndarray, q: np.ndarray, gx, gy, params: PlateParams) -> dict:
    """A refined outline's support, contrast, writing, glare and cleanness."""
    support = _segment_support(q, np.roll(q, -1, axis=0), gx, gy, params, 2, 24)
    crop = _warp(grey, q, _CROP, None)
    inner = _inner(crop)
    face = float(np.percentile(inner, 90))
    # the outline's dark side: a dark border, or what lies just outside the plate
    c = q.mean(axis=0)
    outside = _warp(grey, c + (q - c) * 1.12, _CROP, None)
    rim = np.concatenate([outside[:2].ravel(), outside[-2:].ravel(),
                          outside[:, :2].ravel(), outside[:, -2:].ravel()])  # fmt: skip
    border = np.concatenate([crop[:3].ravel(), crop[-3:].ravel()])
    dark = min(float(np.percentile(rim, 20)), float(np.percentile(border, 50)))
    # the noise of the image itself: the crop resamples, and so smooths, it
    x0, y0 = np.maximum(np.floor(q.min(axis=0)).astype(int), 0)
    x1, y1 = np.ceil(q.max(axis=0)).astype(int) + 1
    writing, ink = _writing(inner, _noise_sigma(grey[y0:y1, x0:x1]))
    # a plate's inside is face and writing; anything else (part of a poster, the wall
    # beside it) means the outline is not a plate's
    clean = float(((inner >= face - 0.3 * (face - dark)) | (writing > 0)).mean())
    return {"support": support, "contrast": face - dark, "ink": ink, "clean": clean,
            "glare": _glare(inner, writing, params)}  # fmt: skip


def _blank(grey: np.ndarray, q: np.ndarray, params: PlateParams) -> bool:
    """A quick look at a hypothesis before refining it: no writing on it at all, and too
    little saturation to have hidden any."""
    inner = _inner(_warp(grey, q, _CROP, None))
    x0, y0 = np.maximum(np.floor(q.min(axis=0)).astype(int), 0)
    x1, y1 = np.ceil(q.max(axis=0)).astype(int) + 1
    _, ink = _writing(inner, _noise_sigma(grey[y0:y1, x0:x1]))
    return ink < 0.5 * params.ink_range[0] and (inner >= params.saturation_level).mean() < 0.3


def _score(m: dict, params: PlateParams) -> float:
    """Mean edge support, times a contrast term (full at twice min_contrast), times the
    fraction of the inside that is face or writing."""
    contrast = float(np.clip(m["contrast"] / (2 * params.min_contrast + 1e-9), 0, 1))
    return float(np.clip(m["support"], 0, 1).mean()) * (0.5 + 0.5 * contrast) * m["clean"]


def assess_glare(plate: np.ndarray, params: PlateParams = PlateParams()) -> GlareCheck:
    """Whether glare or saturation spoils a rectified plate (step 6 of the module).

    Args:
        plate: uint8 grey (H, W) upright crop of the whole plate, as :func:`rectify_plate`
            gives it, at least 16 x 8 px.
        params: the saturation level and the glare run (see :class:`PlateParams`).

    Returns:
        :class:`GlareCheck`.

    Raises:
        ImageError: not a uint8 grey image of at least 16 x 8 px.
    """
    if not isinstance(plate, np.ndarray) or plate.dtype != np.uint8 or plate.ndim != 2:
        what = f"{plate.dtype} {plate.shape}" if isinstance(plate, np.ndarray) else type(plate)
        raise ImageError(f"plate is {what}; give the uint8 grey crop of rectify_plate(...)")
    if plate.shape[0] < 8 or plate.shape[1] < 16:
        raise ImageError(
            f"plate crop is {plate.shape[1]} x {plate.shape[0]} px; give at least 16 x 8"
        )
    inner = _inner(plate)
    writing, _ = _writing(inner, _noise_sigma(inner))
    return _glare(inner, writing, params)


# --- the public face -----------------------------------------------------------------------


def _frame(image: np.ndarray, camera: CameraModel | None) -> np.ndarray:
    """The image as uint8 grey, checked against the camera."""
    if isinstance(image, np.ndarray) and image.dtype != np.uint8:
        raise ImageError(
            f"image is {image.dtype}; give uint8 grey or BGR (cv2.imread gives it; or "
            "np.clip(image, 0, 255).astype(np.uint8))"
        )
    grey = as_grey(image)
    if min(grey.shape) < 16:
        raise ImageError(f"image is {grey.shape[1]} x {grey.shape[0]} px; give at least 16 x 16")
    if camera is not None:
        if not isinstance(camera, CameraModel):
            raise ParameterError(
                f"camera is a {type(camera).__name__}; give a vision.camera.CameraModel or None"
            )
        if (camera.width_px, camera.height_px) != (grey.shape[1], grey.shape[0]):
            raise ImageError(
                f"image is {grey.shape[1]} x {grey.shape[0]} px, the camera model's "
                f"{camera.width_px} x {camera.height_px}; use the model calibrated for this "
                "size, or camera=None"
            )
    return grey


def _same(a: np.ndarray, b: np.ndarray) -> bool:
    """Two hypotheses of one rectangle: every corner within a fifth of the height, or 3 px."""
    height = float(np.hypot(*(b[3] - b[0])))
    return bool(np.hypot(*(a - b).T).max() <= max(3.0, 0.2 * height))


def _overlap(a: np.ndarray, b: np.ndarray) -> bool:
    """Whether the centre of either quad lies inside the other."""
    for p, q in ((a, b), (b, a)):
        x, y = p.mean(axis=0)
        if cv2.pointPolygonTest(q.astype(np.float32), (float(x), float(y)), False) >= 0:
            return True
    return False


def _coarse_candidates(grey: np.ndarray, params: PlateParams) -> tuple[int, list]:
    """Corners and rectangle hypotheses found on the image shrunk by corner_scale (lengths
    and the corner threshold scaled with it), in the full image's pixels."""
    f = params.corner_scale
    small = cv2.resize(grey, None, fx=f, fy=f, interpolation=cv2.INTER_AREA)
    sx, sy = image_gradients(small)
    corners = harris_corners(
        small, params.harris_k, params.harris_sigma, threshold_rel=params.harris_threshold_rel,
        threshold_abs=params.harris_threshold_abs, nms_px=max(1, round(params.harris_nms_px * f)),
        max_corners=params.max_corners, gradients=(sx, sy),
    )  # fmt: skip
    if len(corners) < 3:
        return len(corners), []
    scaled = replace(
        params, width_range_px=tuple(v * f for v in params.width_range_px),
        min_height_px=params.min_height_px * f,
    )  # fmt: skip
    quads = _candidates(corners.points_px, sx, sy, scaled)
    # a small pixel's centre is at (i + 0.5) / f - 0.5 in the full image
    return len(corners), [(s, (q + 0.5) / f - 0.5) for s, q in quads]


def _search(image, camera, params: PlateParams) -> tuple[list[PlateDetection], NoPlate | None]:
    if not isinstance(params, PlateParams):
        raise ParameterError(f"params is a {type(params).__name__}; give PlateParams(...)")
    grey = _frame(image, camera)
    gx, gy = image_gradients(grey)
    if params.corner_scale == 1.0:
        corners = harris_corners(
            grey, params.harris_k, params.harris_sigma,
            threshold_rel=params.harris_threshold_rel, threshold_abs=params.harris_threshold_abs,
            nms_px=params.harris_nms_px, max_corners=params.max_corners, gradients=(gx, gy),
            stride=params.harris_stride,
        )  # fmt: skip
        n_corners = len(corners)
        quads = _candidates(corners.points_px, gx, gy, params) if n_corners >= 3 else []
    else:
        n_corners, quads = _coarse_candidates(grey, params)
    if n_corners < 3:
        return [], NoPlate(NoPlateReason.NO_CORNERS, f"{n_corners} corners")
    if not quads:
        return [], NoPlate(NoPlateReason.NO_RECTANGLE, f"{n_corners} corners, no rectangle")
    kept: list[tuple[float, np.ndarray, dict]] = []
    tried: list[np.ndarray] = []
    for _, q in quads:
        if len(tried) >= params.max_refine:
            break
        if any(_overlap(q, k[1]) for k in kept) or any(_same(q, t) for t in tried):
            continue  # another hypothesis of a plate found, or of a rectangle turned down
        tried.append(q)
        if _blank(grey, q, params):
            continue  # a door handle, a blank panel: not worth refining
        r = _refine(grey, q, gx, gy, params, camera)
        if r is None or not _quad_ok(r, params):
            continue
        m = _inspect(grey, r, gx, gy, params)
        if m["contrast"] < params.min_contrast or m["support"].min() < params.min_outline_support:
            continue
        # Writing on it. Glare may have washed some of it out, and is reported; all of it,
        # only on a plate large enough (twice min_height_px) to have shown writing.
        writing = params.ink_range[0] <= m["ink"] <= params.ink_range[1]
        height = (np.hypot(*(r[3] - r[0])) + np.hypot(*(r[2] - r[1]))) / 2
        washed = m["glare"].glare and (m["ink"] > 0 or height >= 2 * params.min_height_px)
        if not (writing or washed):
            continue
        score = _score(m, params)
        if score >= params.min_score:
            kept.append((score, r, m))
    if not kept:
        detail = f"{n_corners} corners, {len(quads)} rectangles, {len(tried)} looked at"
        return [], NoPlate(NoPlateReason.NOT_A_PLATE, detail)
    kept.sort(key=lambda k: -k[0])
    plates = [
        PlateDetection(
            tuple((float(x), float(y)) for x, y in r), score, tuple(m["support"].tolist()),
            m["contrast"], m["ink"], m["glare"].glare, m["glare"].advice,
            m["glare"].saturated_frac,
        )
        for score, r, m in kept
    ]  # fmt: skip
    return plates, None


def detect_plates(
    image: np.ndarray, *, camera: CameraModel | None = None, params: PlateParams = PlateParams()
) -> tuple[PlateDetection, ...]:
    """Every plate in an image, best first, none overlapping another.

    Args:
        image: uint8 grey (H, W) or BGR (H, W, 3), at least 16 x 16 px.
        camera: the camera that took it: the sides are then fitted in the undistorted image
            (the corners are still the input image's pixels); None for no lens distortion.
        params: see :class:`PlateParams`.

    Returns:
        The plates found, possibly none.

    Raises:
        ImageError: an image of the wrong type, dtype or shape, or not of the camera's size.
        ParameterError: a camera that is not a CameraModel, params that are not PlateParams.
    """
    plates, _ = _search(image, camera, params)
    return tuple(plates)


def detect_plate(
    image: np.ndarray, *, camera: CameraModel | None = None, params: PlateParams = PlateParams()
) -> PlateDetection | NoPlate:
    """The best plate in an image, or :class:`NoPlate` with the reason; never raises for a
    plate that is not there.

    Args, Raises: as :func:`detect_plates`.
    """
    plates, none = _search(image, camera, params)
    return plates[0] if plates else none  # type: ignore[return-value]


def rectify_plate(
    image: np.ndarray,
    corners_px,
    size: tuple[int, int] = (300, 120),
    *,
    camera: CameraModel | None = None,
) -> np.ndarray:
    """The plate as an upright grey crop, for OCR: its outline on the crop's edges.

    Args:
        image: uint8 grey (H, W) or BGR (H, W, 3).
        corners_px: TL, TR, BR, BL, (x, y) pixels of the image, shape (4, 2).
        size: (width, height) of the crop, px (300 x 120: 1 px per mm of a 0.30 x 0.12 m
            plate).
        camera: with a camera model, the corners are undistorted and the crop sampled
            through the lens model, so that the plate's sides come out straight; without,
            a plain perspective warp (cv2.getPerspectiveTransform, cv2.warpPerspective).

    Returns:
        uint8 (height, width) grey.

    Raises:
        ImageError: a bad image, or one not of the camera's size.
        ParameterError: corners that are not 4 finite (x, y) points, a bad size or camera.
    """
    grey = _frame(image, camera)
    try:
        q = np.asarray(corners_px, dtype=np.float64)
    except (TypeError, ValueError) as err:
        raise ParameterError(f"corners_px: {err}; give 4 (x, y) points TL, TR, BR, BL") from err
    if q.shape != (4, 2) or not np.isfinite(q).all():
        raise ParameterError(
            f"corners_px has shape {q.shape}; give 4 finite (x, y) points TL, TR, BR, BL"
        )
    ok = isinstance(size, tuple | list) and len(size) == 2
    ok = ok and all(isinstance(s, int | np.integer) and not isinstance(s, bool) for s in size)
    if not ok or not 8 <= min(size) <= max(size) <= 4000:
        raise ParameterError(f"size = {size!r}; give (width, height) in whole px, 8-4000")
    return _warp(grey, q, (int(size[0]), int(size[1])), camera)
