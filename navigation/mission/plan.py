"""Door planning from the map: the doors along the way and where to stand to read a plate."""

import math
from dataclasses import dataclass

from navigation.errors import UsageError
from navigation.geometry import Pose
from navigation.world import Door, World

__all__ = ["ReadingPose", "doors_along", "reading_pose"]


@dataclass(frozen=True)
class ReadingPose:
    """Where to read a door's plate from.

    Attributes:
        door: the door.
        stop_x_m: where to stop on the centre line before turning to it (the door's x).
        pose: the map pose to read from: at the door's x, facing its wall.
        distance_m: the horizontal distance from the plate at that pose (after clamping).
    """

    door: Door
    stop_x_m: float
    pose: Pose
    distance_m: float


def doors_along(world: World, from_x_m: float, direction: int = 1) -> tuple[Door, ...]:
    """The side-wall office doors with plates from ``from_x_m`` on, in the order passed.

    Args:
        world: the map.
        from_x_m: where along the corridor to start (a door at exactly this x is included).
        direction: +1 away from home (increasing x), -1 towards it.

    Returns:
        The doors in order along the way; doors facing each other (same x): left first.

    Raises:
        UsageError: a direction other than +-1.
    """
    if direction not in (1, -1):
        raise UsageError(f"direction = {direction!r}: use +1 (away from home) or -1 (towards it)")
    doors = [
        d
        for d in world.doors
        if d.kind == "office"
        and d.plate is not None
        and d.wall in ("left", "right")
        and direction * (d.center_m - from_x_m) >= 0
    ]
    return tuple(sorted(doors, key=lambda d: (direction * d.center_m, d.wall != "left")))


def reading_pose(
    world: World, door: Door, distance_m: float = 1.5, *, clearance_m: float = 0.3
) -> ReadingPose:
    """The pose from which to read a door's plate.

    On the corridor at the door's x, facing its wall (yaw +pi/2 for a left door, -pi/2 for a
    right one), ``distance_m`` from the plate horizontally, but at least ``clearance_m`` from
    the opposite wall (so closer when the corridor is narrow).

    Args:
        world: the map.
        door: a side-wall door with a plate.
        distance_m: wanted horizontal distance from the plate (m).
        clearance_m: least distance kept from the opposite wall (m).

    Raises:
        UsageError: a door in the end wall or without a plate, a distance or clearance that is
            not positive, or a corridor too narrow for the clearance.
    """
    if door.wall not in ("left", "right") or door.plate is None:
        raise UsageError(
            f"door {door.id!r} ({door.wall} wall, plate {door.plate is not None}): "
            f"only side-wall doors with plates are read"
        )
    for name, value in (("distance_m", distance_m), ("clearance_m", clearance_m)):
        if not (math.isfinite(value) and value > 0):
            raise UsageError(f"{name} = {value}: use a positive distance in metres")
    side = 1.0 if door.wall == "left" else -1.0  # towards the door's wall
    wall_y = world.wall_y(door.wall)
    used = min(distance_m, world.width_m - clearance_m)
    if used <= 0:
        raise UsageError(
            f"clearance_m = {clearance_m} leaves no room in a {world.width_m} m corridor"
        )
    pose = Pose(door.center_m, wall_y - side * used, side * math.pi / 2)
    return ReadingPose(door, door.center_m, pose, used)
