"""Which door the robot faces: its frame's two edges in the view, against the map.

Facing a side wall from the reading pose, a door fills the middle of the view: its frame's
outer edges are two tall vertical lines at the frame's width apart, with its inner edges a
frame's width inside each (so that the facing edges of two neighbouring doors are not
taken for one door; a frame cut by the image's border is no sighting). With the wall's
distance d (from the fused pose) and the edges' bearings b_l > b_r (radians from the optical
axis, left positive, from the edges' columns in the undistorted image), the frame's width
is d (tan b_l - tan b_r) and its centre lies d (tan b_l + tan b_r) / 2 to the camera's left.
More generally, at camera yaw psi an edge at bearing b is seen at the angle psi + b - phi from
the wall's normal phi (+pi/2 for the left wall, -pi/2 for the right), and meets the wall at
``x -+ d tan(psi + b - phi)`` along the corridor (minus for the left wall: to the camera's
left there is a smaller x); the frame's width and centre come from its two edges' x. The
door is the map's door on that wall nearest that x, when within ``tolerance_m`` of it.

Pure: a :class:`vision.positioning.CorridorView` and numbers in, a :class:`DoorSighting` out.
"""

import math
from dataclasses import dataclass

from navigation.errors import UsageError
from navigation.perception.measurement import Measurement
from navigation.world import Door, World
from vision.camera import CameraModel
from vision.positioning.corridor import CorridorView

__all__ = ["DoorSighting", "door_in_view", "offset_from_door_edges"]

_MIN_EDGE_FRACTION = 0.6  # a door's edge spans at least this much of its expected height
_INNER_TOLERANCE_M = 0.025  # a frame's inner edge lies within this of where the map puts it


@dataclass(frozen=True)
class DoorSighting:
    """A door frame seen straight ahead.

    Attributes:
        x_m: the frame's centre along the corridor (map x), from the view.
        width_m: the frame's outer width, from the view.
        door: the map's door there (None when no door of that wall is within tolerance).
    """

    x_m: float
    width_m: float
    door: Door | None


def door_in_view(
    view: CorridorView,
    world: World,
    wall: str,
    *,
    camera_x_m: float,
    distance_m: float,
    yaw_rad: float,
    camera: CameraModel,
    tolerance_m: float = 0.25,
    width_tolerance_m: float = 0.04,
) -> DoorSighting | None:
    """The door frame in a view of a side wall, or None when no pair of edges makes one.

    Args:
        view: the view (its edges' bearings are used).
        world: the map (door widths, frames, positions).
        wall: "left" or "right", the wall faced.
        camera_x_m: the camera's x along the corridor.
        distance_m: the camera's distance from that wall (m, > 0).
        yaw_rad: the camera's yaw in the map (about +pi/2 facing the left wall).
        camera: the camera model: bearings from the edges' undistorted columns, and its
            focal length to tell a door's edge (tall) from others.
        tolerance_m: how far from a map door the sighting may be and still be that door.
        width_tolerance_m: how far the frame's width may be from the map's.
    """
    doors = [d for d in world.doors if d.wall == wall]
    if not doors or distance_m <= 0:
        return None
    shortest = min(d.height_m for d in doors)
    tall_px = _MIN_EDGE_FRACTION * shortest / distance_m * camera.fy * 0.5  # half in view
    # where each tall edge's ray meets the wall: its bearing (left positive) from its column
    # in the ideal image, added to the camera's yaw, measured from the wall's normal
    facing = math.pi / 2 if wall == "left" else -math.pi / 2
    side = 1.0 if wall == "left" else -1.0  # along +x is to the camera's right on the left wall
    xs = []
    for e in view.edges:
        if e.length_px < tall_px:
            continue
        bearing = math.atan2(camera.cx - (e.ideal.x0 + e.ideal.x1) / 2, camera.fx)
        off = yaw_rad + bearing - facing
        if abs(off) < math.radians(80):
            xs.append(camera_x_m - side * distance_m * math.tan(off))
    xs.sort()
    best: tuple[float, float, float] | None = None  # (width error, x, width)

    def has(x: float) -> bool:
        return any(abs(x - other) <= _INNER_TOLERANCE_M for other in xs)

    for i, xl in enumerate(xs):
        for xr in xs[i + 1 :]:
            width = xr - xl
            for d in doors:
                error = abs(width - (d.width_m + 2 * d.frame_m))
                # a frame's outer edges, with its inner edges a frame's width inside both:
                # not the facing edges of two neighbouring doors
                framed = has(xl + d.frame_m) and has(xr - d.frame_m)
                if framed and error <= width_tolerance_m and (best is None or error < best[0]):
                    best = (error, (xl + xr) / 2, width)
    if best is None:
        return None
    _, x, width = best
    near = min(doors, key=lambda d: abs(d.center_m - x))
    return DoorSighting(x, width, near if abs(near.center_m - x) <= tolerance_m else None)


def offset_from_door_edges(
    view: CorridorView,
    world: World,
    *,
    camera_x_m: float,
    y_range_m: float = 0.8,
    match_deg: float = 0.6,
    direction: int = 1,
) -> Measurement | None:
    """The camera's lateral offset (map y) from the door edges it sees along the corridor.

    The view's vertical edges have bearings b from the corridor's axis (left positive; the
    view must have found the corridor); the map has door-frame edges (each door's outer and
    inner edges, at its centre +- half its width, +- its frame) on each wall. From a lateral
    offset y, an edge a metres ahead on a wall at wall_y is seen at atan(|wall_y - y| / a).
    The offset is the y (searched over +-``y_range_m`` in 5 mm steps) at which the most seen
    edges have a map edge within ``match_deg`` (ties: the least summed error); then, from
    each matched edge, y = wall_y -+ a tan|b|: their median, with their spread (at least
    1 cm) as its sd, a :class:`Measurement`. None with fewer than three matched edges.

    The camera's x comes from odometry (an error of 2 cm moves y by 2 cm tan b, a fraction
    of that for the far edges that a camera looking along a corridor sees). ``direction`` -1
    for a camera looking back along the corridor (towards -x): its left is the map's right
    wall and "ahead" is towards smaller x; the offset returned is still the map's y.
    """
    seen = [
        (e.bearing_deg, math.tan(math.radians(abs(e.bearing_deg))))
        for e in view.edges
        if e.bearing_deg is not None and abs(e.bearing_deg) >= 3.0
    ]
    if len(seen) < 3:
        return None
    if direction not in (1, -1):
        raise UsageError(f"direction = {direction!r}: use +1 (towards +x) or -1 (back)")
    mapped = {
        w: [
            direction * (d.center_m + k * half - camera_x_m)
            for d in world.doors
            if d.wall == w
            for k in (-1, 1)
            for half in (d.width_m / 2, d.width_m / 2 + d.frame_m)
        ]
        for w in ("left", "right")
    }
    camera_left = "left" if direction == 1 else "right"
    best: tuple[int, float, list[float]] | None = None  # (matches, -error, ys)
    steps = round(y_range_m / 0.005)
    for i in range(-steps, steps + 1):
        y = i * 0.005
        count, error, ys = 0, 0.0, []
        for bearing, tan_b in seen:
            wall = camera_left if bearing > 0 else ("right" if camera_left == "left" else "left")
            wall_y = world.wall_y(wall)
            lateral = abs(wall_y - y)
            near = None
            for ahead in mapped[wall]:
                if ahead <= 0.3:
                    continue
                err = abs(math.degrees(math.atan2(lateral, ahead)) - abs(bearing))
                if err <= match_deg and (near is None or err < near[0]):
                    near = (err, ahead)
            if near is not None:
                count += 1
                error += near[0]
                ys.append(wall_y - math.copysign(near[1] * tan_b, wall_y))
        if best is None or (count, -error) > (best[0], best[1]):
            best = (count, -error, ys)
    if best is None or best[0] < 3:
        return None
    ys = sorted(best[2])
    n = len(ys)
    mid = ys[n // 2] if n % 2 else (ys[n // 2 - 1] + ys[n // 2]) / 2
    return Measurement(mid, max(0.01, (ys[-1] - ys[0]) / 2))
