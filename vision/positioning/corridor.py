"""Where the camera stands in the corridor: door edges, the thesis's verdict, metric estimates.

The thesis's geometric positioning (section 3.5, Fig. 3.3; Example 2, Table 5.3) takes the
vertical door edges as reference lines: Canny, Hough, the angles of the detected edges
(90 = vertical), and "well positioned" when they are close to 90. :func:`corridor_view` does
that, and measures, with standard deviations, what the angles only hint at: the camera's roll
and pitch, its heading relative to the corridor and its lateral offset from the centre line.

Frames and signs: the corridor frame C has x along the corridor (away from the home end), y to
the left, z up (the map's axes, REP-103), origin at the camera. The camera body (x forward,
y left, z up) sits in C as R_z(heading) R_y(pitch) R_x(roll), the mount's convention
(:mod:`vision.mount`): heading counter-clockwise positive (turned left); pitch positive looking
down; roll positive with the camera's right side down, which turns the picture counter-clockwise
(the verticals' tops lean to the left, angles above 90).

The method works on points only; the frame itself is never undistorted:

1. Canny with automatic thresholds, probabilistic Hough segments (:mod:`vision.lines`).
2. Segment end points undistorted with the camera model, collinear pieces merged, each line
   refitted to its own Canny pixels and turned into its interpretation plane
   (:func:`vision.vanishing.plane_lines`).
3. The corridor as a Manhattan world (:mod:`vision.vanishing`): the vertical from the
   near-vertical lines (the door edges), the direction along the corridor from the lines'
   directions in the horizontal plane, then the three directions refined together over all
   their lines, with the covariance of the fit.
4. Roll, pitch and heading: the Euler angles of that rotation. The corridor's vanishing point v
   (where the floor-wall, ceiling-wall and door-top lines meet) is the image of its axis; for a
   level camera heading = atan((v_x - c_x) / f_x): v right of the principal point means the
   camera turned left.
5. Offset from the corridor's four long corners (:mod:`vision.offset`), with the corridor's
   width and height from the map and the camera height from the mount; the feet of the door
   edges (step 6) tell a floor corner from a skirting board or a door top parallel to it.
6. Door edges are the vertical lines at least ``min_edge_px`` long, each extended along the
   Canny pixels that continue it (Hough leaves long edges in pieces). Two of them make a door
   candidate when one wall can hold both as the two sides of a door: a side wall, at the
   distance step 5 gives (or W/2), where both fit between floor and ceiling, share at least
   0.8 m of their heights and stand a door's width apart (``door_width_m``); or a wall facing
   the camera, where both bottoms stand on the floor in view at the same distance (within
   10 %), share 0.8 m of height and stand a door's width apart. The pairs that share the most
   height are taken first; each edge is used once and no door lies inside another.

The verdict (:func:`verdict_for`), the first rule that applies, with :class:`Tolerances`:

- "down-tilted": pitch > its tolerance. The camera looks down: the vanishing point and the
  horizon rise above the principal point and the verticals converge towards the bottom (the
  thesis's Fig. 5.18: edges at 84, 85, 92, 90 degrees). "up-tilted": pitch < -tolerance, the
  mirror case, which the thesis does not name.
- "left-tilted": heading > its tolerance, the robot turned left (the vanishing point right of
  the principal point); "right-tilted": heading < -tolerance. The base can only turn, so this is
  the robot's orientation the thesis judges.
- "left-tilted": roll < -its tolerance, the camera leaning left (the verticals' tops lean to
  the right, angles below 90); "right-tilted": roll > tolerance (tops to the left, angles above
  90): a mast that is not upright.
- "well positioned": none of these: the undistorted verticals stand upright and parallel, and
  the vanishing point lies close to the principal point.
- "unknown": too few lines for an orientation.

Assumptions: a Manhattan corridor; |heading| < 45 degrees (beyond it the corridor's axis and
the cross direction swap); the camera height from the mount; W and H from the map.
"""

import math
from dataclasses import dataclass, field
from enum import Enum

import numpy as np

from vision.camera import THESIS_CAMERA, CameraModel
from vision.errors import ImageError, ParameterError
from vision.mount import CameraMount
from vision.positioning.lines import DEFAULT_SIGMA, Segment, canny, hough_segments_array, to_grey
from vision.positioning.offset import Corner, estimate_offset
from vision.positioning.vanishing import (
    ACROSS,
    ALONG,
    VERTICAL,
    PlaneLines,
    corridor_direction,
    euler,
    euler_cov,
    fit_frame,
    frame_of,
    grow,
    near_edges,
    plane_lines,
    residual,
    vanishing_point,
    vertical_direction,
)

__all__ = [
    "Corner",
    "CorridorGeometry",
    "CorridorView",
    "DoorCandidate",
    "DoorEdge",
    "Estimate",
    "PositioningParams",
    "Tolerances",
    "Verdict",
    "corridor_view",
    "verdict_for",
]


_SHARED_M = 0.8  # the two sides of a door share at least this much of their height, m
_FOOT_SD_PX = 2.5  # how far the traced lower end of a door edge may be off its foot, px
# where to look for an edge's pixels going on below its lower end: (steps on) x (steps aside)
_BELOW_PX = np.repeat([3.0, 5.0, 7.0, 9.0, 11.0], 3)
_ASIDE_PX = np.tile([-2.0, 0.0, 2.0], 5)[:, None] * np.array([1.0, -1.0])


class Verdict(Enum):
    """The thesis's verdict on the robot's orientation (Table 5.3), plus up-tilted and unknown."""

    WELL_POSITIONED = "well positioned"
    LEFT_TILTED = "left-tilted"
    RIGHT_TILTED = "right-tilted"
    DOWN_TILTED = "down-tilted"
    UP_TILTED = "up-tilted"
    UNKNOWN = "unknown"


def _positive(value, name: str) -> None:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ParameterError(f"{name} = {value!r} must be a number")
    if not (math.isfinite(value) and value > 0):
        raise ParameterError(f"{name} = {value}: use a positive number")


@dataclass(frozen=True)
class Tolerances:
    """How far the camera may be off straight and still be "well positioned", degrees."""

    heading_deg: float = 2.0
    roll_deg: float = 2.0
    pitch_deg: float = 2.0

    def __post_init__(self) -> None:
        for name in ("heading_deg", "roll_deg", "pitch_deg"):
            _positive(getattr(self, name), f"tolerance {name}")


@dataclass(frozen=True)
class CorridorGeometry:
    """What the method knows of the corridor, from the map: metres.

    Attributes:
        width_m: wall to wall.
        height_m: floor to ceiling.
        door_width_m: the range of plausible door widths (leaf and frame).
    """

    width_m: float = 2.5
    height_m: float = 2.5
    door_width_m: tuple[float, float] = (0.6, 1.3)

    def __post_init__(self) -> None:
        _positive(self.width_m, "corridor width_m")
        _positive(self.height_m, "corridor height_m")
        lo, hi = self.door_width_m
        if not 0 < lo < hi:
            raise ParameterError(f"door_width_m = {self.door_width_m}: use (lo, hi), 0 < lo < hi")


@dataclass(frozen=True)
class PositioningParams:
    """The method's parameters.

    Attributes:
        sigma: Canny's Gaussian width, px.
        canny_high, canny_low: Canny's T1 > T2; None for the automatic rule.
        hough_threshold, theta_deg, min_length_px, max_gap_px: the probabilistic Hough
            transform's votes, angle step, shortest segment and longest gap; the coarse angle
            step only finds the lines, their directions come from refitting them.
        vertical_deg: how far from vertical (undistorted) a line may lean to count as vertical.
        merge_px, merge_gap_px: pieces whose ends lie within merge_px of a longer piece's line
            (undistorted) and no further from it along the line than merge_gap_px (or the
            longer piece's length) are one line.
        inlier_deg: a line belongs to a vanishing direction when it points at it within this.
        min_edge_px: least length of a door edge (undistorted px).
        tolerances: the verdict's.
    """

    sigma: float = DEFAULT_SIGMA
    canny_high: float | None = None
    canny_low: float | None = None
    hough_threshold: int = 40
    theta_deg: float = 2.0
    min_length_px: float = 30.0
    max_gap_px: float = 4.0
    vertical_deg: float = 20.0
    merge_px: float = 2.0
    merge_gap_px: float = 20.0
    inlier_deg: float = 1.5
    min_edge_px: float = 40.0
    tolerances: Tolerances = field(default_factory=Tolerances)

    def __post_init__(self) -> None:
        for name in ("vertical_deg", "merge_px", "inlier_deg", "min_edge_px", "merge_gap_px"):
            _positive(getattr(self, name), name)
        if self.vertical_deg >= 45:
            raise ParameterError(f"vertical_deg = {self.vertical_deg}: use less than 45 degrees")
        high, low = self.canny_high, self.canny_low
        if (high is None) != (low is None):
            raise ParameterError(
                f"canny_high = {high}, canny_low = {low}: give both (T1 > T2) or neither"
            )
        if high is not None and not high > low >= 0:
            raise ParameterError(
                f"canny_high = {high}, canny_low = {low}: Canny needs T1 > T2 >= 0"
            )


@dataclass(frozen=True)
class Estimate:
    """A measured value and its standard deviation, in the unit its name gives."""

    value: float
    sd: float

    def __str__(self) -> str:
        return f"{self.value:.3f} ± {self.sd:.3f}"


@dataclass(frozen=True)
class DoorEdge:
    """A vertical line of the image: a door's edge, or a corner where two walls meet.

    Attributes:
        segment: its extent in the image as taken (distorted px), bottom then top.
        ideal: the same in the undistorted image (px).
        angle_deg: its angle in the undistorted image, 90 = vertical (Table 5.3's number).
        length_px: undistorted length.
        bearing_deg: its direction from the camera in the corridor's horizontal plane, degrees
            from the corridor axis, left positive; None when the corridor was not found.
    """

    segment: Segment
    ideal: Segment
    angle_deg: float
    length_px: float
    bearing_deg: float | None


@dataclass(frozen=True)
class DoorCandidate:
    """Two door edges that could be the two sides of one door.

    Attributes:
        left, right: the edges, the left one in the image first.
        width_px: their spacing at mid-height in the undistorted image.
        wall: "left" or "right" (a side wall), or "facing" (a wall facing the camera).
        width_m: the door's width for that wall.
    """

    left: DoorEdge
    right: DoorEdge
    width_px: float
    wall: str
    width_m: float


@dataclass(frozen=True)
class CorridorView:
    """What :func:`corridor_view` saw and estimated.

    Attributes:
        edges: the door edges, left to right.
        doors: door candidates.
        verdict: the thesis's verdict (the rules in the module docstring).
        edge_angles_deg: the edges' angles, 90 = vertical, as the thesis's Table 5.3 lists them.
        roll_deg, pitch_deg, heading_deg: the camera's attitude relative to the corridor, or
            None when it could not be measured.
        offset_m: the camera's offset from the centre line, left positive, or None.
        wall_distance_m: (left, right) distance to the walls for that offset, or None.
        vanishing_point_px: the corridor's vanishing point in the undistorted image, or None.
        vanishing_point_image_px: the same in the image as taken (distorted), or None when it
            lies far outside the image.
        corridor_lines: the lines along the corridor (distorted px).
        corners: the corridor's long corners that were found.
        found: what was found, from "vertical edges", "corridor lines", "cross lines" and the
            corner names "floor-left", "floor-right", "ceiling-left", "ceiling-right".
        problems: why something could not be measured, in words.
        canny_high, canny_low: the thresholds Canny used.
        segments: the number of Hough segments.
    """

    edges: tuple[DoorEdge, ...]
    doors: tuple[DoorCandidate, ...]
    verdict: Verdict
    edge_angles_deg: tuple[float, ...]
    roll_deg: Estimate | None
    pitch_deg: Estimate | None
    heading_deg: Estimate | None
    offset_m: Estimate | None
    wall_distance_m: tuple[float, float] | None
    vanishing_point_px: tuple[float, float] | None
    vanishing_point_image_px: tuple[float, float] | None
    corridor_lines: tuple[Segment, ...]
    corners: tuple[Corner, ...]
    found: tuple[str, ...]
    problems: tuple[str, ...]
    canny_high: float
    canny_low: float
    segments: int


def verdict_for(
    heading_deg: float | None,
    roll_deg: float | None,
    pitch_deg: float | None,
    tolerances: Tolerances = Tolerances(),
) -> Verdict:
    """The verdict for a camera attitude, by the rules of the module docstring.

    The same rules judge estimates and ground truth. An angle that is None is not judged; with
    all three None the verdict is unknown.

    Example::

        >>> verdict_for(0.5, -0.3, 3.0).value
        'down-tilted'
        >>> verdict_for(-4.0, 0.0, 0.0).value
        'right-tilted'
    """
    if heading_deg is None and roll_deg is None and pitch_deg is None:
        return Verdict.UNKNOWN
    if pitch_deg is not None and abs(pitch_deg) > tolerances.pitch_deg:
        return Verdict.DOWN_TILTED if pitch_deg > 0 else Verdict.UP_TILTED
    if heading_deg is not None and abs(heading_deg) > tolerances.heading_deg:
        return Verdict.LEFT_TILTED if heading_deg > 0 else Verdict.RIGHT_TILTED
    if roll_deg is not None and abs(roll_deg) > tolerances.roll_deg:
        return Verdict.RIGHT_TILTED if roll_deg > 0 else Verdict.LEFT_TILTED
    return Verdict.WELL_POSITIONED


# --- door edges and door candidates ----------------------------------------------------------


def _door_edges(
    lines: PlaneLines, vertical: np.ndarray, M: np.ndarray | None, min_edge_px: float
) -> list[DoorEdge]:
    """The vertical lines long enough to be door edges, left to right."""
    idx = np.nonzero(vertical & (lines.length >= min_edge_px))[0]
    ideal, image = lines.ideal[idx], lines.image[idx]
    flip = (ideal[:, 1] < ideal[:, 3])[:, None]  # bottom (larger y) first
    ideal = np.where(flip, ideal[:, [2, 3, 0, 1]], ideal)
    image = np.where(flip, image[:, [2, 3, 0, 1]], image)
    bearings = [None] * len(idx)
    if M is not None:
        bearings = [math.degrees(math.atan2(y, x)) for x, y, _ in (lines.mid[idx] @ M).tolist()]
    edges = [
        DoorEdge(Segment(*im), Segment(*ide), angle, length, bearing)
        for im, ide, angle, length, bearing in zip(
            image.tolist(),
            ideal.tolist(),
            lines.angle_deg[idx].tolist(),
            lines.length[idx].tolist(),
            bearings,
            strict=True,
        )
    ]
    # the same edge twice (pieces a few pixels apart that grew into one another): the longer
    edges.sort(key=lambda e: -e.length_px)
    kept: list[DoorEdge] = []
    for e in edges:
        if not any(_same_edge(e, k) for k in kept):
            kept.append(e)
    kept.sort(key=lambda e: e.ideal.midpoint[0])
    return kept


def _same_edge(a: DoorEdge, b: DoorEdge, tol_px: float = 2.0) -> bool:
    if abs(a.ideal.midpoint[0] - b.ideal.midpoint[0]) > 60:  # verticals: far apart anyway
        return False
    top, bottom = max(a.ideal.y1, b.ideal.y1), min(a.ideal.y0, b.ideal.y0)
    if bottom - top < 0.5 * min(a.length_px, b.length_px):
        return False
    return all(abs(_x_at(a.ideal, y) - _x_at(b.ideal, y)) <= tol_px for y in (top, bottom))


@dataclass(frozen=True)
class _Place:
    """Where a vertical edge could be: bearing (rad), elevations of its bottom and top (rad)
    from the camera in C, and whether its ends touch the image border (cut off)."""

    bearing: float
    el_bottom: float
    el_top: float
    cut_bottom: bool
    cut_top: bool


def _places(
    edges: list[DoorEdge], M: np.ndarray, camera: CameraModel, near: np.ndarray
) -> tuple[list[_Place], np.ndarray]:
    """Where each edge could be, and (K, 3) rays (camera frame) through the edges' feet: their
    lower ends, where these lie inside the image and the Canny pixels (``near``: dilated) do
    not go on below them. An edge traced short, its pixels going on a pixel or two aside (a
    lens-bent edge, a staircase the trace lost), ends in the middle of a wall, not on the
    floor."""
    ends = np.array(
        [
            (a.x0, a.y0, a.x1, a.y1, b.x0, b.y0, b.x1, b.y1)
            for a, b in ((e.ideal, e.segment) for e in edges)
        ]
    )
    xy = camera.pixels_to_normalised(ends[:, :4].reshape(-1, 2))
    rays = np.concatenate([xy, np.ones((len(xy), 1))], axis=1)
    inC = rays @ M
    el = np.arctan2(inC[:, 2], np.hypot(inC[:, 0], inC[:, 1])).reshape(-1, 2).tolist()
    img = ends[:, 4:]
    w, h = camera.size
    # distance of each end (x0, y0), (x1, y1) from the nearest image border
    margin = np.minimum(
        np.minimum(img[:, 0::2], img[:, 1::2]),
        np.minimum(w - 1 - img[:, 0::2], h - 1 - img[:, 1::2]),
    )
    cut = margin < 3
    places = [
        _Place(math.radians(e.bearing_deg or 0.0), *el[k], *cut[k].tolist())
        for k, e in enumerate(edges)
    ]
    # below each lower end (image as taken): 3 to 11 px on, 0 or 2 px aside (``near`` adds 1)
    down = img[:, :2] - img[:, 2:]
    down /= np.maximum(np.hypot(down[:, :1], down[:, 1:]), 1e-9)
    p = img[:, None, :2] + _BELOW_PX[:, None] * down[:, None] + _ASIDE_PX * down[:, None, ::-1]
    # (beyond the image, the border pixels: an edge going on there is cut off anyway)
    uv = np.clip(np.rint(p), 0, [w - 1, h - 1]).astype(np.int64)
    on = near.ravel().take(uv[..., 1] * w + uv[..., 0]) > 0
    stops = on.reshape(len(edges), len(_BELOW_PX), -1).any(axis=2).sum(axis=1) < 3
    return places, rays[0::2][stops & ~cut[:, 0]]


def _shared_height(za, zb) -> float:
    """How much of their heights (bottom, top) two vertical edges share, metres."""
    return min(za[1], zb[1]) - max(za[0], zb[0])


def _door_pair(pa: _Place, pb: _Place, walls, corridor, h: float):
    """(wall, width_m, shared height) when two vertical edges can be the two sides of one door:
    on the same side wall, or on a wall facing the camera (both bottoms on the floor in view);
    None otherwise."""
    lo, hi = corridor.door_width_m
    ceiling = corridor.height_m - h
    if pa.bearing * pb.bearing > 0 and min(abs(pa.bearing), abs(pb.bearing)) > math.radians(5):
        d = walls[0] if pa.bearing > 0 else walls[1]
        ra, rb = d / abs(math.sin(pa.bearing)), d / abs(math.sin(pb.bearing))
        za = (ra * math.tan(pa.el_bottom), ra * math.tan(pa.el_top))
        zb = (rb * math.tan(pb.el_bottom), rb * math.tan(pb.el_top))
        fits = all(z[0] > -h - 0.2 and z[1] < ceiling + 0.2 for z in (za, zb))
        width = abs(ra * math.cos(pa.bearing) - rb * math.cos(pb.bearing))
        shared = _shared_height(za, zb)
        if fits and lo <= width <= hi and shared >= _SHARED_M:
            return ("left" if pa.bearing > 0 else "right"), width, shared
    if pa.cut_bottom or pb.cut_bottom or max(pa.el_bottom, pb.el_bottom) >= 0:
        return None
    # a wall facing the camera at distance X: both bottoms on the floor
    ra, rb = -h / math.tan(pa.el_bottom), -h / math.tan(pb.el_bottom)
    xa, xb = ra * math.cos(pa.bearing), rb * math.cos(pb.bearing)
    if abs(xa - xb) > 0.1 * max(xa, xb):
        return None
    width = (xa + xb) / 2 * abs(math.tan(pa.bearing) - math.tan(pb.bearing))
    shared = _shared_height((-h, ra * math.tan(pa.el_top)), (-h, rb * math.tan(pb.el_top)))
    if lo <= width <= hi and shared >= _SHARED_M:
        return "facing", width, shared
    return None


def _doors(edges, places, walls, corridor, h) -> list[DoorCandidate]:
    """Pairs of edges (at their places) that make doors, those sharing the most height first,
    each edge used once and no door inside another."""
    if len(edges) < 2:
        return []
    pairs = []
    for i in range(len(edges)):
        for j in range(i + 1, len(edges)):
            found = _door_pair(places[i], places[j], walls, corridor, h)
            if found is not None:
                pairs.append((-found[2], i, j, found[0], found[1]))
    pairs.sort()  # the pairs that share the most height first
    taken: list[tuple[float, float]] = []
    used: set[int] = set()
    out = []
    for _, i, j, wall, width_m in pairs:
        a, b = edges[i], edges[j]
        span = (a.ideal.midpoint[0], b.ideal.midpoint[0])
        if i in used or j in used or any(s[0] < span[1] and span[0] < s[1] for s in taken):
            continue
        used.update((i, j))
        taken.append(span)
        mid_y = (max(a.ideal.y1, b.ideal.y1) + min(a.ideal.y0, b.ideal.y0)) / 2
        width_px = _x_at(b.ideal, mid_y) - _x_at(a.ideal, mid_y)
        out.append(DoorCandidate(a, b, float(width_px), wall, float(width_m)))
    out.sort(key=lambda d: d.left.ideal.midpoint[0])
    return out


def _x_at(seg: Segment, y: float) -> float:
    if abs(seg.y1 - seg.y0) < 1e-9:
        return seg.x0
    return seg.x0 + (y - seg.y0) / (seg.y1 - seg.y0) * (seg.x1 - seg.x0)


# --- the view ----------------------------------------------------------------------------------


def corridor_view(
    image: np.ndarray,
    camera: CameraModel = THESIS_CAMERA,
    mount: CameraMount = CameraMount(),
    corridor: CorridorGeometry = CorridorGeometry(),
    params: PositioningParams = PositioningParams(),
) -> CorridorView:
    """Door edges, the thesis's verdict, and roll, pitch, heading and offset with uncertainty.

    Args:
        image: uint8 grey (H, W) or BGR (H, W, 3), as the camera took it (distorted), of the
            camera model's size.
        camera: the camera's intrinsics and distortion.
        mount: the camera's mount; its height z_m is the camera height h.
        corridor: the corridor's width and height (from the map).
        params: the method's parameters.

    Returns:
        A :class:`CorridorView`; what could not be measured is None, with the reason in
        ``problems``.

    Raises:
        ImageError: an image that is not uint8 grey or BGR, or not the camera model's size.
        ParameterError: Canny or Hough parameters out of range.
    """
    grey = to_grey(image)
    if grey.shape != (camera.height_px, camera.width_px):
        raise ImageError(
            f"image is {grey.shape[1]} x {grey.shape[0]} px, the camera model "
            f"{camera.width_px} x {camera.height_px}; use the camera model of this camera and "
            "resolution"
        )
    edges = canny(grey, params.sigma, params.canny_high, params.canny_low)
    segs = hough_segments_array(
        edges,
        params.hough_threshold,
        params.min_length_px,
        params.max_gap_px,
        theta_deg=params.theta_deg,
    )
    view = _View(edges.high, edges.low, len(segs))
    if len(segs) < 2:
        view.problems.append("fewer than two straight lines in the image")
        return view.result(params.tolerances)
    near = near_edges(edges.edges)
    lines = plane_lines(
        segs,
        edges.edges,
        camera,
        params.merge_px,
        params.merge_gap_px,
        params.vertical_deg,
        near=near,
    )
    near_vertical = np.abs(lines.angle_deg - 90.0) < params.vertical_deg
    inlier = math.radians(params.inlier_deg)
    up = vertical_direction(lines, near_vertical, inlier)
    if up is None:
        view.problems.append("fewer than two vertical lines: roll and pitch from the others")
        up = mount.T_base_cam()[:3, :3].T @ np.array([0.0, 0.0, 1.0])  # nominal, camera frame
    forward = corridor_direction(lines, ~near_vertical, up)
    if forward is None:
        view.problems.append("no lines along or across the corridor")
        vertical = near_vertical & (np.abs(residual(lines, up)) < inlier)
        view.edges = _door_edges(lines, vertical, None, params.min_edge_px)
        if vertical.sum() >= 2:
            view.found.append("vertical edges")
        return view.result(params.tolerances)
    M0 = frame_of(forward, up)
    # which directions each line may take: a near-vertical one the vertical, others the rest
    allow = near_vertical[:, None] == np.array([False, False, True])
    fit = fit_frame(lines, M0, inlier, allow)
    fam = fit.family
    count = np.bincount(fam + 1, minlength=4)[1:]  # lines along, across, vertical (-1: none)
    for name, k, least in (
        ("vertical edges", VERTICAL, 2),
        ("corridor lines", ALONG, 1),
        ("cross lines", ACROSS, 1),
    ):
        if count[k] >= least:
            view.found.append(name)
    if fit.cov is not None and count[ALONG]:
        value = np.degrees(euler(fit.M))
        sd = np.degrees(np.sqrt(np.maximum(np.diag(euler_cov(fit.M, fit.cov)), 0.0)))
        view.roll, view.pitch, view.heading = (
            Estimate(float(v), float(s)) for v, s in zip(value, sd, strict=True)
        )
    else:
        view.problems.append("too few lines for the corridor's orientation")
    # growing the vertical lines changes nothing of the others, which the offset takes
    lines = grow(lines, np.nonzero(fam == VERTICAL)[0], edges.edges, camera, near=near)
    view.edges = _door_edges(lines, fam == VERTICAL, fit.M, params.min_edge_px)
    places, feet = _places(view.edges, fit.M, camera, near) if view.edges else ([], None)
    off = estimate_offset(
        lines,
        fit,
        corridor.width_m,
        corridor.height_m,
        mount.z_m,
        feet,
        _FOOT_SD_PX / camera.fx,
    )
    walls = (corridor.width_m / 2, corridor.width_m / 2)
    if off.offset_m is not None:
        view.offset = Estimate(off.offset_m, off.sd_m)
        walls = (corridor.width_m / 2 - off.offset_m, corridor.width_m / 2 + off.offset_m)
        view.walls = walls
    view.corners = list(off.corners)
    view.found.extend(c.name for c in off.corners)
    if off.problem:
        view.problems.append(off.problem)
    view.doors = _doors(view.edges, places, walls, corridor, mount.z_m)
    view.vp, view.vp_image = vanishing_point(fit.M[:, ALONG], camera)
    view.corridor_lines = [Segment(*map(float, lines.image[i])) for i in np.nonzero(fam == 0)[0]]
    return view.result(params.tolerances)


@dataclass
class _View:
    """A CorridorView being put together."""

    high: float
    low: float
    segments: int
    edges: list = field(default_factory=list)
    doors: list = field(default_factory=list)
    roll: Estimate | None = None
    pitch: Estimate | None = None
    heading: Estimate | None = None
    offset: Estimate | None = None
    walls: tuple[float, float] | None = None
    vp: tuple[float, float] | None = None
    vp_image: tuple[float, float] | None = None
    corridor_lines: list = field(default_factory=list)
    corners: list = field(default_factory=list)
    found: list = field(default_factory=list)
    problems: list = field(default_factory=list)

    def result(self, tolerances: Tolerances) -> CorridorView:
        verdict = Verdict.UNKNOWN
        if self.heading is not None:
            verdict = verdict_for(self.heading.value, self.roll.value, self.pitch.value, tolerances)
        return CorridorView(
            edges=tuple(self.edges),
            doors=tuple(self.doors),
            verdict=verdict,
            edge_angles_deg=tuple(round(e.angle_deg, 2) for e in self.edges),
            roll_deg=self.roll,
            pitch_deg=self.pitch,
            heading_deg=self.heading,
            offset_m=self.offset,
            wall_distance_m=self.walls,
            vanishing_point_px=self.vp,
            vanishing_point_image_px=self.vp_image,
            corridor_lines=tuple(self.corridor_lines),
            corners=tuple(self.corners),
            found=tuple(self.found),
            problems=tuple(self.problems),
            canny_high=self.high,
            canny_low=self.low,
            segments=self.segments,
        )
