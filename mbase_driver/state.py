"""What the driver knows about the base, in SI units and the robot's frame, with time stamps;
and how a report of the board becomes it (:func:`motor_state`, :func:`ir_state`).

Time stamps are the driver's clock's seconds (``time.monotonic()`` in real time) at the moment
the report was decoded.
"""

import math
from dataclasses import dataclass

from mbase_driver.codec import (
    BATTERY_V_PER_COUNT,
    IR_V_PER_COUNT,
    WHEEL_MM_S_PER_RAW,
    AnalogReport,
    MotorReport,
)
from mbase_driver.config import BaseConfig

__all__ = [
    "BatteryState",
    "IrState",
    "LinkStats",
    "Odometry",
    "WheelSpeeds",
    "ir_state",
    "motor_state",
]


@dataclass(frozen=True)
class Odometry:
    """The board's odometry: position in metres, yaw in radians in [-pi, pi], REP-103.

    The board reports whole degrees, so ``yaw_rad`` moves in steps of pi/180 (a heading of
    -180 degrees is -pi, of 180 degrees pi: atan2's range).
    """

    stamp_s: float
    x_m: float
    y_m: float
    yaw_rad: float

    @property
    def yaw_deg(self) -> float:
        return math.degrees(self.yaw_rad)


@dataclass(frozen=True)
class WheelSpeeds:
    """Wheel surface speeds (m/s) and the yaw rate computed from them (rad/s)."""

    stamp_s: float
    left_m_s: float
    right_m_s: float
    yaw_rate_rad_s: float

    @property
    def speed_m_s(self) -> float:
        return (self.left_m_s + self.right_m_s) / 2


@dataclass(frozen=True)
class BatteryState:
    stamp_s: float
    volts: float


@dataclass(frozen=True)
class IrState:
    """Infrared readings: three analog sensors (volts, obstacle flags) and two digital ones."""

    stamp_s: float
    analog_v: tuple[float, float, float]
    analog_obstacle: tuple[bool, bool, bool]
    digital_obstacle: tuple[bool, bool]

    @property
    def obstacle(self) -> bool:
        return any(self.analog_obstacle) or any(self.digital_obstacle)


@dataclass(frozen=True)
class LinkStats:
    """Counters of the serial link since the driver was opened.

    Attributes:
        link_up: a session is running now.
        frames_sent, bytes_sent: commands written.
        frames_received, bytes_received: valid report frames decoded, and all bytes read.
        bad_checksum, bad_length, skipped_bytes: what the decoder dropped.
        unknown_reports: valid frames that are no known report.
        reconnects: sessions started again after the link was lost.
        command_timeouts: stops sent because the caller stopped commanding.
        report_timeouts: stops sent because the board stopped reporting.
        callback_errors: exceptions raised by subscribers (logged, not propagated).
    """

    link_up: bool
    frames_sent: int
    bytes_sent: int
    frames_received: int
    bytes_received: int
    bad_checksum: int
    bad_length: int
    skipped_bytes: int
    unknown_reports: int
    reconnects: int
    command_timeouts: int
    report_timeouts: int
    callback_errors: int


def motor_state(
    report: MotorReport, stamp_s: float, config: BaseConfig
) -> tuple[Odometry, WheelSpeeds, BatteryState]:
    """A motor report in SI: odometry, wheel speeds and battery voltage.

    Args:
        report: the report, in wire units (mm, whole degrees, raw speed and ADC counts).
        stamp_s: when it was decoded, seconds on the driver's clock.
        config: the wheel order, the sign of the yaw rate and the wheelbase.

    Returns:
        (odometry, wheel speeds, battery), each stamped ``stamp_s``.
    """
    left = report.left_raw * WHEEL_MM_S_PER_RAW / 1000
    right = report.right_raw * WHEEL_MM_S_PER_RAW / 1000
    if config.wheels_swapped:
        left, right = right, left
    yaw = math.radians(report.heading_deg)
    odometry = Odometry(
        stamp_s,
        report.x_mm / 1000,
        report.y_mm / 1000,
        math.atan2(math.sin(yaw), math.cos(yaw)),
    )
    wheels = WheelSpeeds(
        stamp_s, left, right, config.yaw_rate_sign * (right - left) / config.wheelbase_m
    )
    return odometry, wheels, BatteryState(stamp_s, report.battery_raw * BATTERY_V_PER_COUNT)


def ir_state(report: AnalogReport, stamp_s: float, config: BaseConfig) -> IrState:
    """An analog report in SI: the IR voltages, and which sensors see an obstacle.

    Args:
        report: the report: raw 12-bit counts and the two digital bytes.
        stamp_s: when it was decoded, seconds on the driver's clock.
        config: the raw reading above which an analog sensor sees an obstacle.

    Returns:
        The IR state, stamped ``stamp_s``.
    """
    return IrState(
        stamp_s,
        tuple(a * IR_V_PER_COUNT for a in report.analog_raw),
        tuple(a > config.ir_obstacle_raw for a in report.analog_raw),
        tuple(d != 0 for d in report.digital),
    )
