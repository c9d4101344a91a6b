"""The mission's control laws: pure functions of the pose that return a velocity command, each
with a predicate that says when it is done (see docs/mission.md for the laws and their tuning).
"""

import math
from dataclasses import dataclass

from navigation._validate import check_numbers
from navigation.errors import ConfigError, UsageError
from navigation.geometry import Pose, PoseSd, wrap_angle

__all__ = [
    "STOP",
    "ControlParams",
    "VelocityCommand",
    "at_stop",
    "at_target",
    "drive_to_command",
    "is_centred",
    "is_facing",
    "line_follow_command",
    "turn_command",
]

# drive_to: closer than this the pure-pursuit curvature is ill-conditioned; drive straight
_STEER_MIN_DISTANCE_M = 0.1
# drive_to: the tightest arc a short straight move may bend into, 1/m
_DRIVE_MAX_CURVATURE_1_M = 2.0


_TURN = 2 * math.pi  # rad/s: a turn a second, beyond any base of this size

# every field's largest sensible value (its physical range's upper end)
_LIMITS = {
    "max_speed_m_s": 2.0,
    "max_turn_rad_s": _TURN,
    "cruise_speed_m_s": 2.0,
    "approach_speed_m_s": 2.0,
    "decel_m_s2": 10.0,
    "stop_gain_1_s": 100.0,
    "min_speed_m_s": 2.0,
    "command_period_s": 1.0,
    "lateral_gain_1_m": 1000.0,
    "heading_gain_1_m": 1000.0,
    "approach_angle_max_rad": math.pi / 2,
    "turn_gain_1_s": 100.0,
    "min_turn_rad_s": _TURN,
    "centred_heading_rad": math.pi / 4,
    "centred_offset_m": 1.0,
    "centred_sd_heading_rad": math.pi / 4,
    "centred_sd_offset_m": 1.0,
    "facing_tolerance_rad": math.pi / 4,
    "position_tolerance_m": 1.0,
}


@dataclass(frozen=True)
class ControlParams:
    """Limits, gains and tolerances of the control laws (SI units; names say the unit).

    Attributes:
        max_speed_m_s: forward/backward speed limit (the base's ``max_speed_m_s``).
        max_turn_rad_s: turn-rate limit.
        cruise_speed_m_s: line following along the corridor.
        approach_speed_m_s: short straight moves (:func:`drive_to_command`).
        decel_m_s2: deceleration limit when stopping at a point.
        stop_gain_1_s: final approach to a stop, ``v = k d`` (below ``decel / k`` m/s).
        min_speed_m_s: creep speed so a stop is reached, not approached forever (>= 1 mm/s,
            the wire's resolution).
        command_period_s: time between commands (10 Hz).
        lateral_gain_1_m: k_y, desired heading ``-atan(k_y y)``.
        heading_gain_1_m: k_psi, curvature per radian of heading error (>= 4 k_y: critically
            damped, no overshoot of the centre line).
        approach_angle_max_rad: the steepest heading towards the centre line.
        turn_gain_1_s: turning in place, ``w = k err``.
        min_turn_rad_s: slowest turn, so a turn does not stall below the wire's 1 deg/s.
        centred_heading_rad: centred when the estimated |yaw| is at most this (0.5 deg; the
            mission's bar is 1 deg true).
        centred_offset_m: ... and the estimated |y| at most this (2 cm; the bar is 5 cm true).
        centred_sd_heading_rad: ... and, when :func:`is_centred` is given the estimate's sd,
            the yaw's sd at most this (0.35 deg), so that neither the unmeasured start prior
            nor an estimate that the rounded odometry has carried on since the last vision
            frame counts (the rounding alone is 0.29 deg).
        centred_sd_offset_m: ... and y's sd at most this (2.5 cm, half the bar).
        facing_tolerance_rad: a turn is done within this of its target (1 deg); the law
            stops within half of it, so that :func:`is_facing` holds with a margin.
        position_tolerance_m: a stop or a straight move is done within this distance (1 cm);
            the laws stop within half of it.
    """

    max_speed_m_s: float = 0.5
    max_turn_rad_s: float = 1.0
    cruise_speed_m_s: float = 0.3
    approach_speed_m_s: float = 0.15
    decel_m_s2: float = 0.3
    stop_gain_1_s: float = 2.0
    min_speed_m_s: float = 0.005
    command_period_s: float = 0.1
    lateral_gain_1_m: float = 3.0
    heading_gain_1_m: float = 12.0
    approach_angle_max_rad: float = math.radians(45.0)
    turn_gain_1_s: float = 2.0
    min_turn_rad_s: float = math.radians(2.0)
    centred_heading_rad: float = math.radians(0.5)
    centred_offset_m: float = 0.02
    centred_sd_heading_rad: float = math.radians(0.35)
    centred_sd_offset_m: float = 0.025
    facing_tolerance_rad: float = math.radians(1.0)
    position_tolerance_m: float = 0.01

    def __post_init__(self) -> None:
        check_numbers(self, "control", _LIMITS)
        for name in ("cruise_speed_m_s", "approach_speed_m_s"):
            if getattr(self, name) > self.max_speed_m_s:
                raise ConfigError(
                    f"[control] {name} = {getattr(self, name)} is above max_speed_m_s = "
                    f"{self.max_speed_m_s}: lower it or raise the limit"
                )
        slowest = min(self.cruise_speed_m_s, self.approach_speed_m_s)
        if round(self.min_speed_m_s * 1000) < 1 or self.min_speed_m_s > slowest:
            raise ConfigError(
                f"[control] min_speed_m_s = {self.min_speed_m_s}: use at least 0.001 (the wire "
                f"rounds to whole mm/s) and at most the slowest speed, {slowest}"
            )
        if round(math.degrees(self.min_turn_rad_s)) < 1 or self.min_turn_rad_s > (
            self.max_turn_rad_s
        ):
            raise ConfigError(
                f"[control] min_turn_rad_s = {self.min_turn_rad_s}: use at least 1 deg/s "
                f"(0.0175, the wire's resolution) and at most max_turn_rad_s"
            )
        for gain in ("stop_gain_1_s", "turn_gain_1_s"):
            if getattr(self, gain) * self.command_period_s >= 1:
                raise ConfigError(
                    f"[control] {gain} = {getattr(self, gain)}: with command_period_s = "
                    f"{self.command_period_s} one period would overshoot; use less than "
                    f"{1 / self.command_period_s:g}"
                )
        if self.min_speed_m_s * self.command_period_s > self.position_tolerance_m / 2:
            raise ConfigError(
                f"[control] position_tolerance_m = {self.position_tolerance_m}: half of it is "
                f"less than one period at min_speed_m_s, so a stop could step over it; widen it"
            )
        if self.min_turn_rad_s * self.command_period_s > self.facing_tolerance_rad / 2:
            raise ConfigError(
                f"[control] facing_tolerance_rad = {self.facing_tolerance_rad}: half of it is "
                f"less than one period at min_turn_rad_s, so a turn could step over it; widen it"
            )
        if self.approach_angle_max_rad >= math.pi / 2:
            raise ConfigError(
                f"[control] approach_angle_max_rad = {self.approach_angle_max_rad}: use less "
                f"than pi/2 (the robot would drive across the corridor)"
            )
        if self.heading_gain_1_m < 4 * self.lateral_gain_1_m:
            raise ConfigError(
                f"[control] heading_gain_1_m = {self.heading_gain_1_m} is less than 4 x "
                f"lateral_gain_1_m = {4 * self.lateral_gain_1_m:g}: the centre-line law would "
                f"overshoot; raise it or lower lateral_gain_1_m"
            )


@dataclass(frozen=True)
class VelocityCommand:
    """A velocity command for the base: forward speed (m/s, negative backwards), turn rate
    (rad/s, CCW); not :class:`mbase_driver.codec.Command`, a frame of the wire."""

    v_m_s: float
    w_rad_s: float


STOP = VelocityCommand(0.0, 0.0)


def _clip(value: float, limit: float) -> float:
    return max(-limit, min(limit, value))


def _stop_speed(distance_m: float, params: ControlParams) -> float:
    """Speed (m/s, >= 0) at ``distance_m`` before a stop.

    The profile (module docstring) of the distance that will be left at the end of this
    command's period, ``v = profile(d - v T)``, solved for v: then from one command to the next
    the speed drops by at most ``decel_m_s2 * T``.
    """
    if distance_m <= params.position_tolerance_m / 2:
        return 0.0
    k, a, t = params.stop_gain_1_s, params.decel_m_s2, params.command_period_s
    v1, d1 = a / k, a / k**2
    v = k * distance_m / (1 + k * t)
    if v > v1:
        v = -a * t + math.sqrt((a * t) ** 2 + v1**2 + 2 * a * (distance_m - d1))
    return max(v, params.min_speed_m_s)


def _centre_line_turn(y_m: float, yaw_rad: float, v_m_s: float, params: ControlParams) -> float:
    """Turn rate of the centre-line law (module docstring), y and yaw in the path's frame."""
    psi_d = -math.atan(params.lateral_gain_1_m * y_m)
    psi_d = _clip(psi_d, params.approach_angle_max_rad)
    curvature = params.heading_gain_1_m * wrap_angle(psi_d - yaw_rad)
    return _clip(v_m_s * curvature, params.max_turn_rad_s)


def _path_frame(pose: Pose, direction: int) -> Pose:
    """The pose relative to the centre line followed towards +x (1) or towards home (-1)."""
    if direction == 1:
        return pose
    if direction == -1:
        return Pose(-pose.x_m, -pose.y_m, wrap_angle(pose.yaw_rad + math.pi))
    raise UsageError(f"direction = {direction!r}: use +1 (away from home) or -1 (towards it)")


def _speed(speed_m_s: float | None, default: float, params: ControlParams) -> float:
    if speed_m_s is None:
        return default
    if not (math.isfinite(speed_m_s) and params.min_speed_m_s <= speed_m_s <= params.max_speed_m_s):
        raise UsageError(
            f"speed_m_s = {speed_m_s}: use {params.min_speed_m_s} to {params.max_speed_m_s} m/s"
        )
    return speed_m_s


def is_centred(pose: Pose, params: ControlParams, sd: PoseSd | None = None) -> bool:
    """Whether |yaw| <= centred_heading_rad and |y| <= centred_offset_m.

    Args:
        pose: the map pose (estimate).
        params: the tolerances.
        sd: the estimate's sd (:attr:`PoseFuser.sd`); when given, it must be at most
            ``centred_sd_heading_rad`` and ``centred_sd_offset_m``, so that the start prior,
            before vision has measured anything, does not count as centred.
    """
    ok = (
        abs(wrap_angle(pose.yaw_rad)) <= params.centred_heading_rad
        and abs(pose.y_m) <= params.centred_offset_m
    )
    if sd is not None:
        ok = ok and sd.yaw_rad <= params.centred_sd_heading_rad
        ok = ok and sd.y_m <= params.centred_sd_offset_m
    return ok


def line_follow_command(
    pose: Pose,
    params: ControlParams,
    speed_m_s: float | None = None,
    *,
    stop_x_m: float | None = None,
    direction: int = 1,
) -> VelocityCommand:
    """Follow the centre line (y = 0), optionally stopping at ``stop_x_m``.

    Args:
        pose: the map pose (estimate).
        params: gains and limits.
        speed_m_s: cruising speed; ``cruise_speed_m_s`` when None.
        stop_x_m: where to stop on the line (map x), or None to keep going. The speed comes
            down at most ``decel_m_s2`` and stays above ``min_speed_m_s`` until within half
            of ``position_tolerance_m``; past the stop the command is to stand (no reversing).
        direction: +1 along +x (yaw 0), -1 towards home (yaw pi).

    Raises:
        UsageError: a speed out of range or a direction other than +-1.
    """
    q = _path_frame(pose, direction)
    v = _speed(speed_m_s, params.cruise_speed_m_s, params)
    if stop_x_m is not None:
        v = min(v, _stop_speed(direction * (stop_x_m - pose.x_m), params))
    return VelocityCommand(v, _centre_line_turn(q.y_m, q.yaw_rad, v, params))


def at_stop(pose: Pose, stop_x_m: float, params: ControlParams) -> bool:
    """Whether the pose is within ``position_tolerance_m`` of ``stop_x_m`` along x."""
    return abs(stop_x_m - pose.x_m) <= params.position_tolerance_m


def turn_command(yaw_rad: float, target_yaw_rad: float, params: ControlParams) -> VelocityCommand:
    """Turn in place towards ``target_yaw_rad`` the short way round.

    ``w = turn_gain * err``, saturated at ``max_turn_rad_s``, at least ``min_turn_rad_s`` so
    the wire does not round it to nothing, and zero within half the facing tolerance (so that
    :func:`is_facing` holds with a margin). A half turn goes counter-clockwise.
    """
    err = wrap_angle(target_yaw_rad - yaw_rad)
    if abs(err) <= params.facing_tolerance_rad / 2:
        return STOP
    w = _clip(params.turn_gain_1_s * err, params.max_turn_rad_s)
    if abs(w) < params.min_turn_rad_s:
        w = math.copysign(params.min_turn_rad_s, err)
    return VelocityCommand(0.0, w)


def is_facing(yaw_rad: float, target_yaw_rad: float, params: ControlParams) -> bool:
    """Whether the yaw is within ``facing_tolerance_rad`` of the target (angles wrapped)."""
    return abs(wrap_angle(target_yaw_rad - yaw_rad)) <= params.facing_tolerance_rad


def _along_across(pose: Pose, target_xy: tuple[float, float]) -> tuple[float, float]:
    dx, dy = target_xy[0] - pose.x_m, target_xy[1] - pose.y_m
    c, s = math.cos(pose.yaw_rad), math.sin(pose.yaw_rad)
    return c * dx + s * dy, -s * dx + c * dy


def drive_to_command(
    pose: Pose,
    target_xy: tuple[float, float],
    params: ControlParams,
    speed_m_s: float | None = None,
) -> VelocityCommand:
    """A short straight move to a point ahead (forwards) or behind (backwards).

    The speed follows the stop profile of the distance along the robot's heading; the turn
    rate is pure pursuit's, ``w = v * 2 l / d^2`` (l the target's sideways offset in the
    robot's frame, d its distance), which bends a small sideways error out both ways, limited
    to a gentle arc and not used within 0.1 m of the target.

    Args:
        pose: the map pose (estimate).
        target_xy: the target (x_m, y_m) in the map.
        params: gains and limits.
        speed_m_s: top speed; ``approach_speed_m_s`` when None.
    """
    along, across = _along_across(pose, target_xy)
    v = math.copysign(
        min(_speed(speed_m_s, params.approach_speed_m_s, params), _stop_speed(abs(along), params)),
        along,
    )
    d = math.hypot(along, across)
    if v == 0 or d < _STEER_MIN_DISTANCE_M:
        return VelocityCommand(v, 0.0)
    curvature = _clip(2 * across / d**2, _DRIVE_MAX_CURVATURE_1_M)
    return VelocityCommand(v, _clip(v * curvature, params.max_turn_rad_s))


def at_target(pose: Pose, target_xy: tuple[float, float], params: ControlParams) -> bool:
    """Whether a straight move is done: the target within ``position_tolerance_m`` along the
    robot's heading (a sideways error that a straight move cannot remove does not count)."""
    return abs(_along_across(pose, target_xy)[0]) <= params.position_tolerance_m
