"""What a camera frame says about the robot's pose: its heading and lateral offset in the map.

:func:`measure` turns a :class:`vision.positioning.CorridorView` into map-frame measurements
for :meth:`.fusion.PoseFuser.correct`: the view's own heading and offset, the offset from the
door edges it sees against the map's when it looks along the corridor, both turned round
when it looks back towards home. Which of them the fuser believes is the fuser's decision
(its one outlier gate); :class:`Look` keeps both what was measured and what was used.
"""

import math
from dataclasses import dataclass

from navigation.geometry import Pose, wrap_angle
from navigation.mission.fusion import vision_measurements
from navigation.perception.doors import offset_from_door_edges
from navigation.perception.measurement import Measurement
from navigation.world import World
from vision.positioning.corridor import CorridorView

__all__ = ["Look", "measure"]

# the door edges give the offset only looking along the corridor: |cos yaw| above this
# (within about 26 degrees of either way along it), where the map's edges are ahead
_ALONG_COS = 0.9


@dataclass(frozen=True)
class Look:
    """One frame taken to correct the pose.

    Attributes:
        view: what vision made of the frame.
        heading: the robot's yaw in the map that it measured (rad), or None.
        offset: the robot's y in the map that it measured (m), or None.
        heading_used, offset_used: whether the pose fusion used them (not outliers, not
            facing a wall).
    """

    view: CorridorView
    heading: Measurement | None
    offset: Measurement | None
    heading_used: bool
    offset_used: bool

    @property
    def fix(self) -> bool:
        """Both heading and offset measured and used."""
        return self.heading_used and self.offset_used


def measure(
    view: CorridorView, world: World, pose: Pose
) -> tuple[Measurement | None, Measurement | None]:
    """The (heading, offset) that a view taken at about ``pose`` measures, in the map frame.

    Looking along the corridor, the lateral offset from the door edges in view against the
    map's (by geometry) is preferred to the view's own (from the floor-wall lines, which a
    door frame or low contrast can mislead). Looking back along it, the view's heading is
    from the -x axis and its offset to the camera's left, which is the map's right: both
    are turned into the map's yaw and y.

    Args:
        view: the frame's view.
        world: the map (its doors' edges).
        pose: the fused pose when the frame was taken (its x places the camera along the
            corridor; its yaw says which way it looks).
    """
    heading, offset = vision_measurements(view)
    along = math.cos(pose.yaw_rad)
    if abs(along) > _ALONG_COS:
        by_doors = offset_from_door_edges(
            view, world, camera_x_m=pose.x_m, direction=1 if along > 0 else -1
        )
        offset = by_doors or offset
    if along < 0:
        if heading is not None:
            heading = Measurement(wrap_angle(math.pi + heading.value), heading.sd)
        if offset is not None:
            offset = Measurement(-offset.value, offset.sd)
    return heading, offset
