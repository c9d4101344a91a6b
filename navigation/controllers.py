"""Control laws and pose fusion for the delivery mission (issue 6): pure, no I/O, no threads.

Frames and units: the map frame of REP-103 (x along the corridor from the home end, y to the
left, yaw counter-clockwise positive), metres, radians, seconds. The base is commanded with a
:class:`Command` (forward speed, turn rate) about ten times a second; the wire rounds it to whole
mm/s and deg/s, and the laws are made to work with that rounding.

* :class:`PoseFuser` keeps the robot's map pose: odometry increments composed onto a map<-odom
  transform, and a two-state Kalman filter (lateral offset y, yaw) that vision corrects. x is
  not observed by vision: it is the odometry's, rotated by the estimated yaw.
* Laws, each a pure function of the pose returning a :class:`Command`, with a predicate that
  says when it is done:

  ============================  ===========================  =================================
  law                           done when                    what it is
  ============================  ===========================  =================================
  :func:`centring_command`      :func:`is_centred`           centre-line law, slowly
  :func:`line_follow_command`   :func:`at_stop`              centre-line law, stop profile
  :func:`turn_command`          :func:`is_facing`            turn in place, saturated
  :func:`drive_to_command`      :func:`at_target`            pure pursuit, forwards or back
  ============================  ===========================  =================================

  The centre-line law steers the curvature towards a desired heading that points at the line,
  ``psi_d = -atan(k_y y)`` (at most ``approach_angle_max_rad``), with curvature
  ``kappa = k_psi wrap(psi_d - yaw)`` and turn rate ``w = v kappa``. Linearised along the
  distance s travelled: ``y'' + k_psi y' + k_psi k_y y = 0``, the same path at any speed,
  critically damped (no overshoot) when ``k_psi >= 4 k_y`` (checked by :class:`ControlParams`).
  Speed towards a stop follows ``v = k d`` near it and ``sqrt(v1^2 + 2 a (d - d1))`` further
  away, a deceleration of at most ``a`` everywhere (``d1 = a / k^2``, ``v1 = a / k``), with d
  the distance left at the end of the command's period.
* Door logic from the map: :func:`doors_along` and :func:`reading_pose`.
"""

import math
import numbers
from dataclasses import dataclass, fields
from typing import Any

import numpy as np

from navigation.errors import ConfigError, UsageError
from navigation.world import Door, World

__all__ = [
    "STOP",
    "Command",
    "ControlParams",
    "FusionParams",
    "Pose",
    "PoseFuser",
    "PoseSd",
    "ReadingPose",
    "at_stop",
    "at_target",
    "centring_command",
    "compose",
    "doors_along",
    "drive_to_command",
    "invert",
    "is_centred",
    "is_facing",
    "line_follow_command",
    "reading_pose",
    "turn_command",
    "vision_measurements",
    "wrap_angle",
]

# drive_to: closer than this the pure-pursuit curvature is ill-conditioned; drive straight
_STEER_MIN_DISTANCE_M = 0.1
# drive_to: the tightest arc a short straight move may bend into, 1/m
_DRIVE_MAX_CURVATURE_1_M = 2.0
# PoseFuser: vision is not used within this angle of facing a side wall (|heading| < 45 deg is
# what vision.positioning assumes)
_WALL_FACING_RAD = math.radians(30.0)
# PoseFuser: after this many frames in a row reject a measurement, the estimate is taken to be
# what is wrong (odometry that drifted beyond its model), and the next one is believed
_REJECTIONS_BEFORE_RESET = 3


# --- poses ---------------------------------------------------------------------------------


def wrap_angle(a: float) -> float:
    """An angle in (-pi, pi] (radians)."""
    r = math.remainder(a, math.tau)
    return math.pi if r <= -math.pi else r


@dataclass(frozen=True)
class Pose:
    """A planar pose: x, y in metres, yaw in radians (counter-clockwise, REP-103)."""

    x_m: float
    y_m: float
    yaw_rad: float


@dataclass(frozen=True)
class PoseSd:
    """Standard deviations of a fused pose: lateral offset (m) and yaw (rad)."""

    y_m: float
    yaw_rad: float


def compose(a: Pose, b: Pose) -> Pose:
    """``a * b``: the pose b, given in the frame of a, in a's parent frame (yaw wrapped)."""
    c, s = math.cos(a.yaw_rad), math.sin(a.yaw_rad)
    return Pose(
        a.x_m + c * b.x_m - s * b.y_m,
        a.y_m + s * b.x_m + c * b.y_m,
        wrap_angle(a.yaw_rad + b.yaw_rad),
    )


def invert(a: Pose) -> Pose:
    """The inverse transform: ``compose(a, invert(a))`` is the identity."""
    c, s = math.cos(a.yaw_rad), math.sin(a.yaw_rad)
    return Pose(-c * a.x_m - s * a.y_m, s * a.x_m - c * a.y_m, wrap_angle(-a.yaw_rad))


def _as_pose(value: Any, what: str) -> Pose:
    """A Pose from a Pose, anything with x_m, y_m, yaw_rad (an Odometry) or (x, y, yaw)."""
    if all(hasattr(value, n) for n in ("x_m", "y_m", "yaw_rad")):
        x, y, yaw = value.x_m, value.y_m, value.yaw_rad
    else:
        try:
            x, y, yaw = value
        except (TypeError, ValueError) as err:
            raise UsageError(f"{what} = {value!r}: give (x_m, y_m, yaw_rad) or a Pose") from err
    if not all(isinstance(v, numbers.Real) and math.isfinite(v) for v in (x, y, yaw)):
        raise UsageError(f"{what} = ({x!r}, {y!r}, {yaw!r}): use finite numbers (m, m, rad)")
    return Pose(float(x), float(y), wrap_angle(float(yaw)))


# --- parameters ----------------------------------------------------------------------------


def _check_numbers(params: Any, section: str, infinite_ok: tuple[str, ...] = ()) -> None:
    for f in fields(params):
        value = getattr(params, f.name)
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise ConfigError(f"[{section}] {f.name} = {value!r}: it must be a number")
        if math.isnan(value) or value <= 0 or (math.isinf(value) and f.name not in infinite_ok):
            raise ConfigError(f"[{section}] {f.name} = {value}: use a positive finite number")


@dataclass(frozen=True)
class ControlParams:
    """Limits, gains and tolerances of the control laws (SI units; names say the unit).

    Attributes:
        max_speed_m_s: forward/backward speed limit (the base's ``max_speed_m_s``).
        max_turn_rad_s: turn-rate limit.
        cruise_speed_m_s: line following along the corridor.
        centring_speed_m_s: the slow drive while centring at the start.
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
    centring_speed_m_s: float = 0.2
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
        _check_numbers(self, "control")
        for name in ("cruise_speed_m_s", "centring_speed_m_s", "approach_speed_m_s"):
            if getattr(self, name) > self.max_speed_m_s:
                raise ConfigError(
                    f"[control] {name} = {getattr(self, name)} is above max_speed_m_s = "
                    f"{self.max_speed_m_s}: lower it or raise the limit"
                )
        slowest = min(self.cruise_speed_m_s, self.centring_speed_m_s, self.approach_speed_m_s)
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
class FusionParams:
    """Noise model of :class:`PoseFuser` (SI units).

    Attributes:
        start_y_sd_m: prior sd of the start's lateral offset (unknown until vision sees).
        start_yaw_sd_rad: prior sd of the start's yaw (20 deg).
        yaw_drift_rad: sd of the yaw drift that 1 m of travel adds (variance grows in
            proportion to distance; ~1 % wheel scale error over a 0.41 m track).
        yaw_drift_per_turn: sd of the yaw error that turning 1 rad adds (rad; variance in
            proportion to the angle turned): 3 deg after a half turn, for the turn scale
            error of a few per cent that turns in place show.
        lateral_drift_m: sd of the sideways slip that 1 m of travel adds (variance in
            proportion to distance).
        heading_step_rad: the odometry's heading resolution (whole degrees): each report's
            heading carries a rounding error of variance step^2 / 12.
        gate_sigma: a vision measurement further than this many sd of its innovation from the
            prediction is rejected as an outlier (``math.inf``: never); after three frames in
            a row rejected, the next one is believed (with the estimate's variance raised to
            its innovation's square), so that a drifted estimate cannot lock vision out.
    """

    start_y_sd_m: float = 0.5
    start_yaw_sd_rad: float = math.radians(20.0)
    yaw_drift_rad: float = 0.03
    yaw_drift_per_turn: float = 0.03
    lateral_drift_m: float = 0.002
    heading_step_rad: float = math.radians(1.0)
    gate_sigma: float = 5.0

    def __post_init__(self) -> None:
        _check_numbers(self, "fusion", infinite_ok=("gate_sigma",))


# --- pose fusion ---------------------------------------------------------------------------


def vision_measurements(view: Any) -> tuple[tuple[float, float] | None, tuple[float, float] | None]:
    """(heading, offset) for :meth:`PoseFuser.correct` from a ``vision.positioning.CorridorView``.

    The view's ``heading_deg`` is in degrees and ``offset_m`` in metres, each an ``Estimate``
    (value, sd) or None; this gives ``(value_rad, sd_rad)`` and ``(value_m, sd_m)`` or None,
    as the view saw them (for a camera looking along +x, the map's yaw and y).
    """
    h, o = view.heading_deg, view.offset_m
    heading = None if h is None else (math.radians(h.value), math.radians(h.sd))
    offset = None if o is None else (float(o.value), float(o.sd))
    return heading, offset


class PoseFuser:
    """The robot's map pose from odometry and vision.

    The map pose is ``T * odom``: T, the map<-odom transform, starts as
    ``start_pose_map * inverse(start_odom)`` and only corrections change it; odometry moves the
    pose by composition. The covariance of (y, yaw) at the latest odometry grows with each
    increment (``P <- F P F^T + Q``, F carrying yaw error into y over the distance along x, Q
    from :class:`FusionParams` in proportion to the distance travelled and the angle turned).
    A vision frame, taken at some earlier odometry, corrects y and yaw at that odometry with a
    Kalman update, and T is moved so that the pose at that odometry is the corrected one.

    The odometry's heading comes in whole degrees. That rounding is treated as white noise of
    variance step^2/12 on each report, not as drift: it is added to the state's yaw variance
    in :attr:`sd` and before each vision update (which corrects it with the rest of the pose's
    error), but does not accumulate.

    A frame is taken at an odometry older than the latest: the covariance is propagated back
    to it, updated, and forward again, which counts that stretch's process noise twice (a
    little conservative; vision frames are at most half a second old).

    Measurements are in the map frame: the yaw and the y that the view implies. A camera
    looking back towards home sees the corridor from its -x end, so its view's heading h and
    offset o mean yaw ``pi + h`` and y ``-o``; that conversion is the caller's (the mission
    knows which way it looks). Within 30 degrees of facing a side wall (where
    vision.positioning's |heading| < 45 deg does not hold) measurements are not used.

    ``rejected`` counts the vision measurements not used (outliers beyond ``gate_sigma``,
    frames while facing a wall). Three frames in a row beyond the gate, though, and the next
    is believed: the estimate has drifted, not the camera. Not thread-safe: one owner calls it.

    Example::

        fuser = PoseFuser((0.6, 0.0, 0.0))
        fuser.predict((0.10, 0.0, 0.0))          # x 0.70 m
        fuser.correct((0.10, 0.0, 0.0), heading=(0.01, 0.002), offset=(0.05, 0.01))
    """

    def __init__(
        self,
        start_pose_map: Any,
        params: FusionParams | None = None,
        start_odom: Any = (0.0, 0.0, 0.0),
    ) -> None:
        """
        Args:
            start_pose_map: the start pose in the map (x_m, y_m, yaw_rad) or a Pose, its y and
                yaw known only to the prior sd of ``params``.
            params: the noise model; the defaults when None.
            start_odom: the odometry at the start pose (the board's starts at zero).

        Raises:
            UsageError: a pose that is not three finite numbers.
        """
        self.params = params if params is not None else FusionParams()
        start = _as_pose(start_pose_map, "start_pose_map")
        self._odom = _as_pose(start_odom, "start_odom")
        self._T = compose(start, invert(self._odom))
        p = self.params
        self._P = np.diag([p.start_y_sd_m**2, p.start_yaw_sd_rad**2])
        self._q_var = p.heading_step_rad**2 / 12
        self.rejected = 0
        self._rejected_in_a_row = [0, 0]  # offset, heading

    @property
    def pose(self) -> Pose:
        """The map pose at the latest odometry given."""
        return compose(self._T, self._odom)

    @property
    def sd(self) -> PoseSd:
        """Sd of y (m) and yaw (rad) of :attr:`pose`, the odometry's heading rounding included."""
        return PoseSd(math.sqrt(self._P[0, 0]), math.sqrt(self._P[1, 1] + self._q_var))

    @property
    def covariance(self) -> np.ndarray:
        """(2, 2) float64 covariance of (y, yaw) of the state, without the heading rounding."""
        return self._P.copy()

    def _advance(self, odom: Pose) -> None:
        """Move the latest odometry to ``odom``, growing P."""
        before = self.pose
        u = compose(invert(self._odom), odom)
        self._odom = odom
        dx_map = self.pose.x_m - before.x_m
        p = self.params
        ds, dyaw = math.hypot(u.x_m, u.y_m), abs(u.yaw_rad)
        F = np.array([[1.0, dx_map], [0.0, 1.0]])
        Q = np.diag(
            [p.lateral_drift_m**2 * ds, p.yaw_drift_rad**2 * ds + p.yaw_drift_per_turn**2 * dyaw]
        )
        self._P = F @ self._P @ F.T + Q

    def predict(self, odom_xy_yaw: Any) -> Pose:
        """Move to the latest odometry.

        Args:
            odom_xy_yaw: the odometry (x_m, y_m, yaw_rad) in the board's odometry frame, a Pose
                or an ``mbase_driver.Odometry``.

        Returns:
            The map pose now.
        """
        self._advance(_as_pose(odom_xy_yaw, "odometry"))
        return self.pose

    def correct(
        self,
        odom_at_frame: Any,
        heading: tuple[float, float] | None = None,
        offset: tuple[float, float] | None = None,
    ) -> Pose:
        """Correct y and yaw with a vision frame.

        Args:
            odom_at_frame: the odometry when the frame was taken (as for :meth:`predict`).
            heading: (value, sd) of the robot's yaw in the map that the frame measured, rad
                (the camera's heading relative to the corridor when looking along +x), or None.
            offset: (value, sd) of its y in the map, m (the camera's offset from the centre
                line, left positive, when looking along +x), or None.

        Returns:
            The corrected map pose at the latest odometry given to :meth:`predict` (the frame's
            odometry is usually older; :meth:`correct` does not move the latest one).

        Raises:
            UsageError: a measurement that is not (finite value, positive finite sd).
        """
        frame = _as_pose(odom_at_frame, "odom_at_frame")
        measured = [
            (row, _measurement(m, name))
            for row, m, name in ((0, offset, "offset"), (1, heading, "heading"))
            if m is not None
        ]
        latest = self._odom
        self._advance(frame)
        self._update(measured)
        self._advance(latest)
        return self.pose

    def _update(self, measured: list[tuple[int, tuple[float, float]]]) -> None:
        """The Kalman update of (y, yaw) at the latest odometry: rows 0 offset, 1 heading."""
        if not measured:
            return
        pose = self.pose
        if abs(math.cos(pose.yaw_rad)) < math.sin(_WALL_FACING_RAD):
            self.rejected += len(measured)
            return
        # the pose's yaw carries this report's heading rounding: an error of the pose that the
        # frame can correct, so it is in the prior here (and in sd), not in the measurement
        prior = self._P + np.diag([0.0, self._q_var])
        rows, innovations, variances = [], [], []
        for row, (value, sd) in measured:
            innovation = value - pose.y_m if row == 0 else wrap_angle(value - pose.yaw_rad)
            if abs(innovation) > self.params.gate_sigma * math.sqrt(prior[row, row] + sd**2):
                if self._rejected_in_a_row[row] < _REJECTIONS_BEFORE_RESET:
                    self._rejected_in_a_row[row] += 1
                    self.rejected += 1
                    continue
                # vision has disagreed for a while: the estimate is what is wrong
                prior[row, :] = prior[:, row] = 0.0
                prior[row, row] = innovation**2
            self._rejected_in_a_row[row] = 0
            rows.append(row)
            innovations.append(innovation)
            variances.append(sd**2)
        if not rows:
            return
        H = np.eye(2)[rows]
        R = np.diag(variances)
        S = H @ prior @ H.T + R
        K = prior @ H.T @ np.linalg.inv(S)
        dy, dyaw = K @ np.array(innovations)
        A = np.eye(2) - K @ H
        self._P = A @ prior @ A.T + K @ R @ K.T  # Joseph form: stays symmetric, positive
        corrected = Pose(pose.x_m, pose.y_m + dy, wrap_angle(pose.yaw_rad + dyaw))
        self._T = compose(corrected, invert(self._odom))


def _measurement(m: Any, name: str) -> tuple[float, float]:
    try:
        value, sd = (float(v) for v in m)
    except (TypeError, ValueError) as err:
        raise UsageError(f"{name} = {m!r}: give (value, sd) in SI units, or None") from err
    if not (math.isfinite(value) and math.isfinite(sd) and sd > 0):
        raise UsageError(f"{name} = ({value}, {sd}): use a finite value and a positive sd")
    return value, sd


# --- control laws --------------------------------------------------------------------------


@dataclass(frozen=True)
class Command:
    """A velocity command: forward speed (m/s, negative backwards), turn rate (rad/s, CCW)."""

    v_m_s: float
    w_rad_s: float


STOP = Command(0.0, 0.0)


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


def centring_command(pose: Pose, params: ControlParams) -> Command:
    """Bring the robot onto the centre line facing +x, crawling forward.

    The centre-line law at ``centring_speed_m_s``; from heading +-20 deg and offset +-0.5 m it
    converges without overshoot. It keeps crawling: hand over to :func:`line_follow_command`
    (the same law, faster) once :func:`is_centred`.

    Args:
        pose: the map pose (fused estimate).
        params: gains and limits.
    """
    v = params.centring_speed_m_s
    return Command(v, _centre_line_turn(pose.y_m, pose.yaw_rad, v, params))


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
) -> Command:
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
    return Command(v, _centre_line_turn(q.y_m, q.yaw_rad, v, params))


def at_stop(pose: Pose, stop_x_m: float, params: ControlParams) -> bool:
    """Whether the pose is within ``position_tolerance_m`` of ``stop_x_m`` along x."""
    return abs(stop_x_m - pose.x_m) <= params.position_tolerance_m


def turn_command(yaw_rad: float, target_yaw_rad: float, params: ControlParams) -> Command:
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
    return Command(0.0, w)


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
) -> Command:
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
        return Command(v, 0.0)
    curvature = _clip(2 * across / d**2, _DRIVE_MAX_CURVATURE_1_M)
    return Command(v, _clip(v * curvature, params.max_turn_rad_s))


def at_target(pose: Pose, target_xy: tuple[float, float], params: ControlParams) -> bool:
    """Whether a straight move is done: the target within ``position_tolerance_m`` along the
    robot's heading (a sideways error that a straight move cannot remove does not count)."""
    return abs(_along_across(pose, target_xy)[0]) <= params.position_tolerance_m


# --- doors ---------------------------------------------------------------------------------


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
