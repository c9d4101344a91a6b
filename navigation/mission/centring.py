"""Centring at the start, by look and move: what the CENTRING state knows and decides.

Standing still, ``look_frames`` frames correct the fused pose; centred when the fused pose is
within the control tolerances and the last frame within a little more; else a move (see
docs/mission-design.md): onto the centre line ahead, a turn, a slow open-loop spin for the
last degrees, or, when neither the pose nor the frame says what is wrong, another viewpoint.
"""

import math
from dataclasses import dataclass

from navigation.geometry import Pose
from navigation.mission.control import is_centred
from navigation.mission.legs import Leg, Spin, Turn, route
from navigation.mission.looking import Look
from navigation.mission.params import MissionParams
from navigation.perception.measurement import Measurement

__all__ = ["Centring"]

# a single view is noisier than the fused pose: it may be this many times the control
# tolerances (0.8 deg and 3.2 cm by default, inside the mission's bar of 1 deg and 5 cm)
_VIEW_TOLERANCE_FACTOR = 1.6
# a heading error above this is turned out closed loop (odometry's whole degrees suffice);
# below it, the last of it by an open-loop spin at fine_turn_rad_s
_CLOSED_LOOP_TURN_RAD = math.radians(3)
# a centring move meets the centre line at least this many times the offset ahead (so that
# it comes onto the line at most atan(1/2), 27 degrees, across it)
_LEAD_PER_OFFSET = 2
# looks in a row that find the pose centred but the frame not, before a new viewpoint: a
# view's error depends on where it is taken from
_UNSURE_LOOKS = 2
# how far along the corridor a new viewpoint is
_VIEWPOINT_STEP_M = 0.25


@dataclass
class Centring:
    """The CENTRING state's data, created on entering it, and its decisions.

    Attributes:
        params: the mission's parameters.
        start_x_m: the start's x (centring stays within ``centring_room_m`` of it).
        looked: frames taken in the current look.
        unsure: looks in a row after which the pose was centred and the frame not (or no
            frame had measured both heading and offset yet).
        fixes: frames whose heading and offset the fusion both used.
        heading, offset: what the last frame measured (before the fusion's outlier gate).
    """

    params: MissionParams
    start_x_m: float
    looked: int = 0
    unsure: int = 0
    fixes: int = 0
    heading: Measurement | None = None
    offset: Measurement | None = None

    def saw(self, look: Look) -> bool:
        """Count a frame of the current look; whether the look has its ``look_frames``."""
        self.heading, self.offset = look.heading, look.offset
        self.fixes += look.fix
        self.looked += 1
        return self.looked >= self.params.look_frames

    def arrived(self) -> None:
        """A move is done: the next look starts afresh."""
        self.looked = 0

    def centred(self, pose: Pose) -> bool:
        """Centred: a frame has measured both heading and offset, and the fused pose and what
        the last frame measured are within tolerance (odometry's heading comes in whole
        degrees, so the fused yaw alone may be off by half a degree between frames)."""
        c = self.params.control
        if not self.fixes or not is_centred(pose, c):
            return False
        if self.heading is None or self.offset is None:
            return False
        return (
            abs(self.heading.value) <= _VIEW_TOLERANCE_FACTOR * c.centred_heading_rad
            and abs(self.offset.value) <= _VIEW_TOLERANCE_FACTOR * c.centred_offset_m
        )

    def move(self, pose: Pose, now_s: float) -> list[Leg]:
        """The move after a look that is not centred (no legs: look again from here).

        With an offset, onto the centre line ahead (at least ``centring_lead_m``, at least
        twice the offset), or back when ahead would leave centring's room; with a heading
        error only, a turn, or a spin for the last degrees; else a new viewpoint.

        Args:
            pose: the fused pose.
            now_s: the clock's time (a spin's end is timed from it).
        """
        self.looked = 0
        c, p = self.params.control, self.params
        if not self.fixes:  # no frame measured both yet: look again, then from elsewhere
            return self._new_viewpoint(pose)
        if abs(pose.y_m) > c.centred_offset_m:
            lead = max(p.centring_lead_m, _LEAD_PER_OFFSET * abs(pose.y_m))
            # stay near home, short of the first door: back onto the line when ahead of it
            ahead = pose.x_m + lead <= self.start_x_m + p.centring_room_m
            target = pose.x_m + lead if ahead else pose.x_m - lead
            return route(pose, (target, 0.0), 0.0, c)
        if abs(pose.yaw_rad) > _CLOSED_LOOP_TURN_RAD:
            return [Turn(0.0)]
        if abs(pose.yaw_rad) > c.centred_heading_rad / 2:
            w = -math.copysign(p.fine_turn_rad_s, pose.yaw_rad)
            return [Spin(w, now_s + abs(pose.yaw_rad) / p.fine_turn_rad_s)]
        # the pose is centred, the last frame not: look again, then from elsewhere (a
        # view's error depends on where it is taken from)
        return self._new_viewpoint(pose)

    def _new_viewpoint(self, pose: Pose) -> list[Leg]:
        """Nothing after a look; after two such looks, a quarter metre on along the corridor,
        facing along it (back, when that would leave centring's room)."""
        self.unsure += 1
        if self.unsure < _UNSURE_LOOKS:
            return []
        self.unsure = 0
        room = self.start_x_m + self.params.centring_room_m
        step = _VIEWPOINT_STEP_M if pose.x_m + _VIEWPOINT_STEP_M <= room else -_VIEWPOINT_STEP_M
        return route(pose, (pose.x_m + step, pose.y_m), 0.0, self.params.control)
