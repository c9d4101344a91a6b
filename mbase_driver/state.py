"""What the driver knows about the base, in SI units and the robot's frame, with time stamps.

Time stamps are ``time.monotonic()`` seconds at the moment the report was decoded.
"""

import math
from dataclasses import dataclass

__all__ = ["BatteryState", "IrState", "LinkStats", "Odometry", "WheelSpeeds"]


@dataclass(frozen=True)
class Odometry:
    """The board's odometry: position in metres, yaw in radians in (-pi, pi], REP-103.

    The board reports whole degrees, so ``yaw_rad`` moves in steps of pi/180.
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
