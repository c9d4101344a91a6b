"""The legs of the mission's moves: turn in place, drive straight, follow the centre line, spin.

A move is a list of legs done in order (:func:`follow_legs`); each leg is a frozen dataclass
that says what it needs, and :func:`leg_command` turns the current one into a velocity
command by the control laws of :mod:`.control` (None once it is done).

    legs = route(pose, (2.0, 0.0), 0.0, params)   # [Turn, Drive, Turn], or [Turn] when close
    command = follow_legs(legs, pose, clock.now(), params)   # pops the legs that are done
"""

import math
from dataclasses import dataclass

from navigation.geometry import Pose, wrap_angle
from navigation.mission.control import (
    ControlParams,
    VelocityCommand,
    at_stop,
    at_target,
    drive_to_command,
    is_facing,
    line_follow_command,
    turn_command,
)

__all__ = ["Drive", "Follow", "Leg", "Spin", "Turn", "follow_legs", "leg_command", "route"]

# a spin ends at its time: clock times compared with this slack, so that float rounding in
# the time a spin was planned for does not add a tick
_SPIN_SLACK_S = 1e-9
# a point closer than this many position tolerances is not driven to: only the final turn
_ROUTE_MIN_TOLERANCES = 2


@dataclass(frozen=True)
class Turn:
    """Turn in place to the map yaw ``yaw_rad`` (the short way round)."""

    yaw_rad: float


@dataclass(frozen=True)
class Drive:
    """A short straight move, forwards or backwards, to the map point (``x_m``, ``y_m``)."""

    x_m: float
    y_m: float


@dataclass(frozen=True)
class Follow:
    """Follow the centre line, whichever way the robot faces along it, to map x ``x_m``."""

    x_m: float


@dataclass(frozen=True)
class Spin:
    """Turn open loop at ``w_rad_s`` until the clock reads ``until_s`` (for turns finer than
    the odometry's whole degrees)."""

    w_rad_s: float
    until_s: float


Leg = Turn | Drive | Follow | Spin


def route(
    pose: Pose, xy: tuple[float, float], final_yaw_rad: float, params: ControlParams
) -> list[Leg]:
    """Turn towards the point, or away from it to back up when that turns less, drive there,
    turn to ``final_yaw_rad``; only the turn when the point is within two position tolerances.

    Args:
        pose: where the robot is (map).
        xy: the point to go to (x_m, y_m), map.
        final_yaw_rad: the yaw to end with.
        params: the tolerances.
    """
    dx, dy = xy[0] - pose.x_m, xy[1] - pose.y_m
    if math.hypot(dx, dy) <= _ROUTE_MIN_TOLERANCES * params.position_tolerance_m:
        return [Turn(final_yaw_rad)]
    bearing = math.atan2(dy, dx)
    backward = wrap_angle(bearing + math.pi)

    def turning(heading: float) -> float:
        return abs(wrap_angle(heading - pose.yaw_rad)) + abs(wrap_angle(final_yaw_rad - heading))

    if turning(backward) < turning(bearing):
        bearing = backward  # less turning when backing up there
    return [Turn(bearing), Drive(xy[0], xy[1]), Turn(final_yaw_rad)]


def leg_command(
    leg: Leg, pose: Pose, now_s: float, params: ControlParams
) -> VelocityCommand | None:
    """The command that carries ``leg`` on from ``pose`` at clock time ``now_s``; None when the
    leg is done."""
    match leg:
        case Turn(yaw_rad=yaw):
            if not is_facing(pose.yaw_rad, yaw, params):
                return turn_command(pose.yaw_rad, yaw, params)
        case Spin(w_rad_s=w, until_s=until):
            if now_s < until - _SPIN_SLACK_S:
                return VelocityCommand(0.0, w)
        case Follow(x_m=x):
            if not at_stop(pose, x, params):
                way = 1 if math.cos(pose.yaw_rad) >= 0 else -1
                return line_follow_command(pose, params, stop_x_m=x, direction=way)
        case Drive(x_m=x, y_m=y):
            if not at_target(pose, (x, y), params):
                return drive_to_command(pose, (x, y), params)
    return None


def follow_legs(
    legs: list[Leg], pose: Pose, now_s: float, params: ControlParams
) -> VelocityCommand | None:
    """The command of the first leg not yet done, dropping the done ones from ``legs``; None
    when every leg is done (``legs`` is then empty)."""
    while legs:
        command = leg_command(legs[0], pose, now_s, params)
        if command is not None:
            return command
        legs.pop(0)
    return None
