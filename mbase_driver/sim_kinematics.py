"""The simulated robot's motion: wheels that ramp, encoders that count, odometry that drifts.

Pure state and arithmetic, no threads or I/O; :mod:`mbase_driver.sim_board` drives it. The board
turns commanded speeds into wheel rotation rates with the geometry the host sent it
(SET_ROBOT_WHEEL, SET_ROBOT_WIDTH), ramps them at the commanded acceleration, counts encoder
ticks, and integrates its odometry from the ticks. The ground moves under the wheels' true
diameters, with a scale error between the wheels and random slip, so the board's odometry drifts
from the true pose as a real one does.

Assumption (the protocol does not say): SET_DRIFT_FACTOR f scales the right wheel's rotation
target by (1 + f / 10000).
"""

import math
from dataclasses import dataclass

import numpy as np

from mbase_driver.config import SimBoardConfig

__all__ = ["Kinematics", "Pose2D"]


@dataclass(frozen=True)
class Pose2D:
    """A planar pose: x, y in metres, yaw in radians (counter-clockwise, REP-103)."""

    x_m: float
    y_m: float
    yaw_rad: float


def wrap_angle(a: float) -> float:
    """The direction of ``a`` as an angle in [-pi, pi]: ``atan2(sin a, cos a)``.

    Both ends occur: for a direction straight back, the sign follows the floating-point sign
    of ``sin(a)``, so ``wrap_angle(math.pi) == math.pi`` and ``wrap_angle(-math.pi) ==
    -math.pi``; and ``-0.0`` stays ``-0.0``. (:func:`navigation.geometry.wrap_angle` gives
    (-pi, pi] instead.) Keep this arithmetic as it is: the simulated robot's poses, and with
    them every simulated delivery, depend on it bit for bit.

    Args:
        a: an angle, radians (any finite value).

    Returns:
        The same direction, radians, in [-pi, pi].
    """
    return math.atan2(math.sin(a), math.cos(a))


class Kinematics:
    """Differential drive of the simulated MR5. Not thread-safe: one owner calls it."""

    def __init__(self, cfg: SimBoardConfig) -> None:
        self.cfg = cfg
        self.rng = np.random.default_rng(cfg.seed)
        # what the host told the board
        self.board_wheel_mm = 200.0
        self.board_width_mm = 410.0
        self.accel_mm_s2 = 0.0  # 0 until SET_TRANS_ACCEL: the board will not move
        self.motors_enabled = False
        self.drift_factor = 0
        self.target_mm_s = 0.0
        self.target_deg_s = 0.0
        self.stopping = False
        # state
        self.wheel_rev_s = [0.0, 0.0]  # left, right
        self.ticks = [0.0, 0.0]  # exact, fractional encoder counts
        self.reported_ticks = [0, 0]
        self.true = [0.0, 0.0, 0.0]  # x, y, yaw
        self.odom = [0.0, 0.0, 0.0]  # board's x mm, y mm, heading rad
        self.elapsed_s = 0.0
        self.distance_m = 0.0
        self.battery_v = cfg.battery_full_v

    @property
    def counts_per_rev(self) -> float:
        return self.cfg.encoder_cpr * self.cfg.gear_ratio

    def true_pose(self) -> Pose2D:
        x, y, yaw = self.true
        return Pose2D(x, y, wrap_angle(yaw))

    def set_true_pose(self, pose: Pose2D) -> None:
        self.true = [pose.x_m, pose.y_m, pose.yaw_rad]

    def set_odometry(self, x_mm: float, y_mm: float, heading_deg: float) -> None:
        self.odom = [float(x_mm), float(y_mm), math.radians(heading_deg)]

    def _targets_rev_s(self) -> tuple[float, float]:
        if self.stopping or not self.motors_enabled or self.accel_mm_s2 <= 0:
            return 0.0, 0.0
        half = math.radians(self.target_deg_s) * self.board_width_mm / 2
        circumference = math.pi * self.board_wheel_mm
        left = (self.target_mm_s - half) / circumference
        right = (self.target_mm_s + half) / circumference * (1 + self.drift_factor / 10000)
        return left, right

    def step(self, dt_s: float) -> None:
        """Advance the simulation by dt_s seconds."""
        targets = self._targets_rev_s()
        circumference = math.pi * self.board_wheel_mm
        accel = (
            self.cfg.max_wheel_accel_m_s2 * 1000
            if self.stopping or not self.motors_enabled
            else self.accel_mm_s2
        )
        max_dv = accel / circumference * dt_s
        true_d = (
            self.cfg.true_wheel_diameter_m,
            self.cfg.true_wheel_diameter_m * (1 + self.cfg.wheel_scale_error),
        )
        ground = [0.0, 0.0]
        for w in (0, 1):
            dv = np.clip(targets[w] - self.wheel_rev_s[w], -max_dv, max_dv)
            self.wheel_rev_s[w] += float(dv)
            turns = self.wheel_rev_s[w] * dt_s
            self.ticks[w] += turns * self.counts_per_rev
            slip = 1.0 + self.cfg.slip_sigma * float(self.rng.standard_normal())
            ground[w] = turns * math.pi * true_d[w] * slip
        # true pose, from the ground under the wheels
        d = (ground[0] + ground[1]) / 2
        dyaw = (ground[1] - ground[0]) / self.cfg.true_wheelbase_m
        x, y, yaw = self.true
        mid = yaw + dyaw / 2
        self.true = [x + d * math.cos(mid), y + d * math.sin(mid), yaw + dyaw]
        self.distance_m += abs(d)
        # board odometry, from whole encoder ticks and the geometry it was told
        new_ticks = [math.floor(t) for t in self.ticks]
        dl, dr = (
            (new_ticks[w] - self.reported_ticks[w]) / self.counts_per_rev * circumference
            for w in (0, 1)
        )
        self.reported_ticks = new_ticks
        od = (dl + dr) / 2
        dth = (dr - dl) / self.board_width_mm
        ox, oy, oth = self.odom
        mid = oth + dth / 2
        self.odom = [ox + od * math.cos(mid), oy + od * math.sin(mid), oth + dth]
        # battery
        speed = abs(d) / dt_s if dt_s > 0 else 0.0
        drain = self.cfg.battery_drain_v_per_h + self.cfg.battery_drive_v_per_h * speed
        self.battery_v = max(0.0, self.battery_v - drain * dt_s / 3600)
        self.elapsed_s += dt_s

    def wheel_speeds_mm_s(self) -> tuple[float, float]:
        circumference = math.pi * self.board_wheel_mm
        return self.wheel_rev_s[0] * circumference, self.wheel_rev_s[1] * circumference
