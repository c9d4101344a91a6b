"""Door edges and door candidates: the vertical lines of a frame, where each could stand in
the corridor, and the pairs of them that could be the two sides of one door.

A pair is a door when one wall can hold both edges as its two sides: a side wall at the
distance the offset gives, or a wall facing the camera with both feet on the floor (see
``docs/positioning.md``). Edges are :class:`vision.positioning.DoorEdge`, their segments (x, y)
pixels, bottom first.
"""

import math
from dataclasses import dataclass

import numpy as np

from vision.camera import CameraModel
from vision.positioning.lines import Segment
from vision.positioning.params import CorridorGeometry
from vision.positioning.planes import PlaneLines
from vision.positioning.view import DoorCandidate, DoorEdge

__all__ = ["EdgePlace", "door_candidates", "door_edges", "edge_places"]

_SHARED_M = 0.8  # the two sides of a door share at least this much of their height, m
# where to look for an edge's pixels going on below its lower end: (steps on) x (steps aside)
_BELOW_PX = np.repeat([3.0, 5.0, 7.0, 9.0, 11.0], 3)
_ASIDE_PX = np.tile([-2.0, 0.0, 2.0], 5)[:, None] * np.array([1.0, -1.0])


def door_edges(
    lines: PlaneLines, vertical: np.ndarray, M: np.ndarray | None, min_edge_px: float
) -> list[DoorEdge]:
    """The vertical lines long enough to be door edges, left to right.

    Each line's ends are put bottom first; of two lines that are the same edge (pieces a few
    pixels apart that grew into one another) the longer is kept.

    Args:
        lines: the frame's lines.
        vertical: (M,) bool, the lines that are vertical.
        M: (3, 3) the corridor's frame R_cam_C, for the edges' bearings; None without one.
        min_edge_px: the least undistorted length of a door edge, px.

    Returns:
        The :class:`DoorEdge` s, by the x of their midpoints in the undistorted image.
    """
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
    """Whether two vertical edges are one: within tol_px of each other where they overlap, over
    at least half the shorter's length.
    """
    if abs(a.ideal.midpoint[0] - b.ideal.midpoint[0]) > 60:  # verticals: far apart anyway
        return False
    top, bottom = max(a.ideal.y1, b.ideal.y1), min(a.ideal.y0, b.ideal.y0)
    if bottom - top < 0.5 * min(a.length_px, b.length_px):
        return False
    return all(abs(_x_at(a.ideal, y) - _x_at(b.ideal, y)) <= tol_px for y in (top, bottom))


@dataclass(frozen=True)
class EdgePlace:
    """Where a vertical edge could be, seen from the camera in the corridor frame C.

    Attributes:
        bearing: its direction in the horizontal plane from the corridor axis, rad, left
            positive.
        el_bottom, el_top: the elevations of its bottom and top, rad, up positive.
        cut_bottom, cut_top: whether that end touches the image border (cut off).
    """

    bearing: float
    el_bottom: float
    el_top: float
    cut_bottom: bool
    cut_top: bool


def edge_places(
    edges: list[DoorEdge], M: np.ndarray, camera: CameraModel, near: np.ndarray
) -> tuple[list[EdgePlace], np.ndarray]:
    """Where each door edge could stand, and the rays through the edges' feet.

    An edge's foot is its lower end where that lies inside the image and the Canny pixels do
    not go on below it: an edge traced short, its pixels going on a pixel or two aside (a
    lens-bent edge, a staircase the trace lost), ends in the middle of a wall, not on the floor.

    Args:
        edges: the door edges (not empty).
        M: (3, 3) the corridor's frame R_cam_C.
        camera: the camera model.
        near: uint8 (H, W) Canny map dilated by a 3 x 3 square (:func:`near_edges`).

    Returns:
        (one :class:`EdgePlace` per edge, (K, 3) float64 rays through the feet, camera frame).
    """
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
        EdgePlace(math.radians(e.bearing_deg or 0.0), *el[k], *cut[k].tolist())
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


def _door_pair(
    pa: EdgePlace,
    pb: EdgePlace,
    walls: tuple[float, float],
    corridor: CorridorGeometry,
    h: float,
) -> tuple[str, float, float] | None:
    """Whether two vertical edges can be the two sides of one door.

    On the same side wall (at its distance in ``walls``), both fitting between floor and
    ceiling; or on a wall facing the camera, both bottoms on the floor in view at about the same
    distance. Either way they share at least _SHARED_M of their heights and stand a door's width
    apart.

    Returns:
        (wall: "left", "right" or "facing", width m, shared height m), or None.
    """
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


def door_candidates(
    edges: list[DoorEdge],
    places: list[EdgePlace],
    walls: tuple[float, float],
    corridor: CorridorGeometry,
    h: float,
) -> list[DoorCandidate]:
    """The pairs of door edges that make doors, at their places.

    Those sharing the most height first; each edge used once and no door inside another.

    Args:
        edges: the door edges, left to right.
        places: their :class:`EdgePlace` s, one each.
        walls: (left, right) distances from the camera to the side walls, m.
        corridor: the corridor's height and the plausible door widths.
        h: the camera's height above the floor, m.

    Returns:
        The :class:`DoorCandidate` s, left to right.
    """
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
    """The x (px) of a segment's line at the height y (px); its x0 for a horizontal segment."""
    if abs(seg.y1 - seg.y0) < 1e-9:
        return seg.x0
    return seg.x0 + (y - seg.y0) / (seg.y1 - seg.y0) * (seg.x1 - seg.x0)
