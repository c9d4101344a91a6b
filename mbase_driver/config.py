"""Settings of the driver and of the simulated board, with defaults and documented meanings.

Everything PROTOCOL.md calls uncertain is a setting here: wheel diameter (190 mm in the vendor's
code, 200 mm in its documents and the thesis: 200 is the default), wheelbase, drift factor, PID
gains, acceleration, wheel order and the sign of the yaw rate computed from the wheel speeds,
and the speed limits.

Every number has a finite range (the tables at the end), checked when a section is made, so at
start-up and naming the key: ``physics_rate_hz = 1e308`` or ``report_rate_hz = inf`` is an
error there, not a board thread at 100 % CPU later.
"""

import math
from dataclasses import dataclass, field

from mbase_driver.errors import BaseConfigError

__all__ = ["BaseConfig", "SimBoardConfig"]


def _doc(default, doc: str):
    return field(default=default, metadata={"doc": doc})


def _require(ok: bool, section: str, name: str, value, rule: str) -> None:
    if not ok:
        raise BaseConfigError(f"[{section}] {name} = {value!r}: {rule}")


@dataclass(frozen=True)
class BaseConfig:
    """[base]: the mBase-MR5 driver (SI units; the wire's mm and degrees stay in the codec)."""

    port: str = _doc(
        "sim://", "serial port URL: /dev/ttyUSB0, a pty path, loop://, socket://h:p, sim://"
    )
    baud: int = _doc(115200, "baud rate (8N1, raw, no flow control)")
    wheel_diameter_m: float = _doc(0.200, "wheel diameter sent to the board (vendor code: 0.190)")
    wheelbase_m: float = _doc(0.410, "distance between the wheels sent to the board")
    drift_factor: int = _doc(0, "board's signed drift correction for straight travel")
    pid_p: int = _doc(10, "wheel PID proportional gain")
    pid_i: int = _doc(10, "wheel PID integral gain")
    pid_d: int = _doc(6000, "wheel PID derivative gain")
    trans_accel_m_s2: float = _doc(0.5, "translational acceleration, at most 1.5")
    rot_accel_rad_s2: float = _doc(
        1.745, "rotational acceleration (the board is said to ignore it)"
    )
    max_speed_m_s: float = _doc(0.5, "forward/backward speed limit, at most 1.5")
    max_turn_rad_s: float = _doc(1.571, "turn-rate limit (the MR5 turns at most 90 deg/s)")
    wheels_swapped: bool = _doc(False, "the wire's first wheel-speed field is the right wheel")
    yaw_rate_sign: int = _doc(
        1, "+1: yaw rate = (right - left)/wheelbase; -1 as the vendor computes it"
    )
    command_timeout_s: float = _doc(
        0.5, "stop the base when no velocity is commanded for this long"
    )
    report_timeout_s: float = _doc(0.5, "stop and reconnect when no report arrives for this long")
    open_timeout_s: float = _doc(4.0, "wait this long for the first report when opening")
    pacing_s: float = _doc(0.015, "least time between frames sent (the board's buffer is small)")
    refresh_s: float = _doc(0.2, "resend the current motion command this often")
    reconnect_min_s: float = _doc(0.2, "first wait before reconnecting; doubles on each failure")
    reconnect_max_s: float = _doc(3.0, "longest wait between reconnection attempts")
    stop_confirm_s: float = _doc(
        5.0, "after a STOP, wait this long for reports of both wheels at rest (reconnects too)"
    )
    ir_obstacle_raw: int = _doc(1500, "analog IR reading above which an obstacle is reported")
    capture: str = _doc("", "file to record every byte each way to (empty: none)")

    def __post_init__(self) -> None:
        s = "base"
        _require(bool(self.port), s, "port", self.port, "give a port URL such as /dev/ttyUSB0")
        _check_ranges(self, s, _BASE_RANGES)
        _require(
            self.yaw_rate_sign in (1, -1), s, "yaw_rate_sign", self.yaw_rate_sign, "use 1 or -1"
        )
        _require(
            self.reconnect_min_s <= self.reconnect_max_s,
            s,
            "reconnect_min_s",
            self.reconnect_min_s,
            "must not exceed reconnect_max_s",
        )


@dataclass(frozen=True)
class SimBoardConfig:
    """[sim_board]: the simulated IOM board and the robot it moves."""

    report_rate_hz: float = _doc(10.0, "motor (and IR) reports per second")
    physics_rate_hz: float = _doc(200.0, "kinematics integration steps per second")
    true_wheel_diameter_m: float = _doc(0.200, "real wheel diameter of the simulated robot")
    true_wheelbase_m: float = _doc(0.410, "real wheelbase of the simulated robot")
    wheel_scale_error: float = _doc(
        0.004, "right wheel larger than the left by this fraction (drift)"
    )
    slip_sigma: float = _doc(0.01, "relative random slip of each wheel's ground speed")
    encoder_cpr: int = _doc(500, "encoder counts per motor revolution")
    gear_ratio: float = _doc(19.7, "motor revolutions per wheel revolution")
    battery_full_v: float = _doc(12.8, "battery voltage when the simulation starts")
    battery_drain_v_per_h: float = _doc(0.6, "voltage lost per hour standing still")
    battery_drive_v_per_h: float = _doc(1.2, "extra voltage lost per hour of driving at 1 m/s")
    max_wheel_accel_m_s2: float = _doc(1.5, "hardest deceleration, used for STOP")
    seed: int = _doc(0, "seed of the slip noise")

    def __post_init__(self) -> None:
        _check_ranges(self, "sim_board", _SIM_RANGES)


# Every number of a section has a finite range, checked when the section is made (so at
# start-up, naming the key): a value that passes is one the code can run with in bounded time
# and memory, and a base or a simulated robot could have. (low, high), both included.
_BASE_RANGES = {
    "baud": (50, 4_000_000),
    "wheel_diameter_m": (0.05, 0.5),
    "wheelbase_m": (0.1, 1.5),
    "drift_factor": (-65535, 65535),
    "pid_p": (0, 65535),
    "pid_i": (0, 65535),
    "pid_d": (0, 65535),
    "trans_accel_m_s2": (0.001, 1.5),
    "rot_accel_rad_s2": (0.001, 20.0),
    "max_speed_m_s": (0.01, 1.5),
    "max_turn_rad_s": (0.01, math.radians(180)),
    "command_timeout_s": (0.05, 60.0),
    "report_timeout_s": (0.05, 60.0),
    "open_timeout_s": (0.1, 120.0),
    "pacing_s": (0.0, 1.0),
    "refresh_s": (0.02, 10.0),
    "reconnect_min_s": (0.01, 60.0),
    "reconnect_max_s": (0.01, 600.0),
    "ir_obstacle_raw": (0, 4095),
    "stop_confirm_s": (0.1, 600.0),
}

_SIM_RANGES = {
    # a motor and an IR report are 37 bytes: 115200 baud carries about 310 pairs a second
    "report_rate_hz": (0.1, 300.0),
    # each step is work in the board's thread: 10 kHz is a 0.1 ms step
    "physics_rate_hz": (10.0, 10_000.0),
    "true_wheel_diameter_m": (0.05, 0.5),
    "true_wheelbase_m": (0.1, 1.5),
    "wheel_scale_error": (-0.2, 0.2),
    "slip_sigma": (0.0, 0.5),
    "encoder_cpr": (1, 1_000_000),
    "gear_ratio": (1.0, 1000.0),
    "battery_full_v": (1.0, 30.0),
    "battery_drain_v_per_h": (0.0, 100.0),
    "battery_drive_v_per_h": (0.0, 100.0),
    "max_wheel_accel_m_s2": (0.01, 20.0),
    "seed": (0, 2**32 - 1),  # numpy's legacy seeds are 32-bit: a larger one adds nothing
}


def _check_ranges(config: object, section: str, ranges: dict) -> None:
    """Every key of ``ranges`` holds a number in its range (NaN and infinities never are); a
    whole number where the range's ends are whole."""
    for name, (lo, hi) in ranges.items():
        v = getattr(config, name)
        whole = isinstance(lo, int) and isinstance(hi, int)
        kind = int if whole else int | float
        ok = not isinstance(v, bool) and isinstance(v, kind) and lo <= v <= hi
        words = "a whole number" if whole else "a value"
        _require(ok, section, name, v, f"use {words} from {lo:g} to {hi:g}")
