"""Pose fusion: odometry composed onto a map<-odom transform, and a two-state Kalman filter
(lateral offset y, yaw) that vision corrects. x is not observed by vision.
"""

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from navigation.errors import UsageError
from navigation.geometry import Pose, PoseSd, as_pose, compose, invert, wrap_angle
from navigation.mission.params import FusionParams
from navigation.perception.measurement import Measurement

__all__ = ["Correction", "PoseFuser", "vision_measurements"]
# PoseFuser: vision is not used within this angle of facing a side wall (|heading| < 45 deg is
# what vision.positioning assumes)
_WALL_FACING_RAD = math.radians(30.0)
# PoseFuser: after this many frames in a row reject a measurement, the estimate is taken to be
# what is wrong (odometry that drifted beyond its model), and the next one is believed
_REJECTIONS_BEFORE_RESET = 3
# PoseFuser's gate: never tighter than these (offset m, heading rad) however small the sds.
# Vision's sds leave out its biases (a centimetre, half a degree), so a gate of sds alone
# would reject good frames once the estimate is tight; these still reject a door frame taken
# for the wall's foot, whose offsets are 10 cm off
_GATE_FLOORS = (0.02, math.radians(0.5))


@dataclass(frozen=True)
class Correction:
    """What a vision frame did to the pose (:meth:`PoseFuser.correct`).

    Attributes:
        pose: the map pose at the latest odometry, corrected.
        heading_used, offset_used: whether the heading and the offset were used (given, not
            outliers, not facing a wall).
    """

    pose: Pose
    heading_used: bool
    offset_used: bool


def vision_measurements(view: Any) -> tuple[Measurement | None, Measurement | None]:
    """(heading, offset) for :meth:`PoseFuser.correct` from a ``vision.positioning.CorridorView``.

    The view's ``heading_deg`` is in degrees and ``offset_m`` in metres, each an ``Estimate``
    (value, sd) or None; this gives a :class:`Measurement` in rad and one in m, or None, as
    the view saw them (for a camera looking along +x, the map's yaw and y).
    """
    h, o = view.heading_deg, view.offset_m
    heading = None if h is None else Measurement(math.radians(h.value), math.radians(h.sd))
    offset = None if o is None else Measurement(float(o.value), float(o.sd))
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

    This is vision's one outlier gate: a measurement whose innovation is beyond ``gate_sigma``
    times its sd (the estimate's and the measurement's together) plus a floor of 2 cm or half
    a degree is not used. ``rejected`` counts the vision measurements not used (outliers,
    frames while facing a wall). Three frames in a row beyond the gate, though, and the next
    is believed: the estimate has drifted, not the camera. Not thread-safe: one owner calls it.

    Example::

        fuser = PoseFuser((0.6, 0.0, 0.0))
        fuser.predict((0.10, 0.0, 0.0))          # x 0.70 m
        fix = fuser.correct(
            (0.10, 0.0, 0.0), heading=Measurement(0.01, 0.002), offset=Measurement(0.05, 0.01)
        )                                        # fix.pose, fix.heading_used, fix.offset_used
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
        start = as_pose(start_pose_map, "start_pose_map")
        self._odom = as_pose(start_odom, "start_odom")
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
        self._advance(as_pose(odom_xy_yaw, "odometry"))
        return self.pose

    def correct(
        self,
        odom_at_frame: Any,
        heading: Measurement | None = None,
        offset: Measurement | None = None,
    ) -> Correction:
        """Correct y and yaw with a vision frame.

        Args:
            odom_at_frame: the odometry when the frame was taken (as for :meth:`predict`).
            heading: the robot's yaw in the map that the frame measured, rad (the camera's
                heading relative to the corridor when looking along +x), or None; a
                :class:`Measurement` or any (value, sd) pair.
            offset: its y in the map, m (the camera's offset from the centre line, left
                positive, when looking along +x), or None; likewise.

        Returns:
            The corrected map pose at the latest odometry given to :meth:`predict` (the frame's
            odometry is usually older; :meth:`correct` does not move the latest one), and
            which of the measurements were used.

        Raises:
            UsageError: a measurement that is not (finite value, positive finite sd).
        """
        frame = as_pose(odom_at_frame, "odom_at_frame")
        measured = [
            (row, _measurement(m, name))
            for row, m, name in ((0, offset, "offset"), (1, heading, "heading"))
            if m is not None
        ]
        latest = self._odom
        self._advance(frame)
        used = self._update(measured)
        self._advance(latest)
        return Correction(self.pose, 1 in used, 0 in used)

    def _update(self, measured: list[tuple[int, Measurement]]) -> list[int]:
        """The Kalman update of (y, yaw) at the latest odometry: rows 0 offset, 1 heading.
        Returns the rows used."""
        if not measured:
            return []
        pose = self.pose
        if abs(math.cos(pose.yaw_rad)) < math.sin(_WALL_FACING_RAD):
            self.rejected += len(measured)
            return []
        # the pose's yaw carries this report's heading rounding: an error of the pose that the
        # frame can correct, so it is in the prior here (and in sd), not in the measurement
        prior = self._P + np.diag([0.0, self._q_var])
        rows, innovations, variances = [], [], []
        for row, (value, sd) in measured:
            innovation = value - pose.y_m if row == 0 else wrap_angle(value - pose.yaw_rad)
            spread = math.hypot(math.sqrt(prior[row, row]), sd)
            if abs(innovation) > self.params.gate_sigma * spread + _GATE_FLOORS[row]:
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
            return []
        H = np.eye(2)[rows]
        R = np.diag(variances)
        S = H @ prior @ H.T + R
        K = prior @ H.T @ np.linalg.inv(S)
        dy, dyaw = K @ np.array(innovations)
        A = np.eye(2) - K @ H
        self._P = A @ prior @ A.T + K @ R @ K.T  # Joseph form: stays symmetric, positive
        corrected = Pose(pose.x_m, pose.y_m + dy, wrap_angle(pose.yaw_rad + dyaw))
        self._T = compose(corrected, invert(self._odom))
        return rows


def _measurement(m: Any, name: str) -> Measurement:
    """A checked :class:`Measurement` of floats from any (value, sd) pair."""
    try:
        value, sd = (float(v) for v in m)
    except (TypeError, ValueError) as err:
        raise UsageError(f"{name} = {m!r}: give (value, sd) in SI units, or None") from err
    if not (math.isfinite(value) and math.isfinite(sd) and sd > 0):
        raise UsageError(f"{name} = ({value}, {sd}): use a finite value and a positive sd")
    return Measurement(value, sd)
