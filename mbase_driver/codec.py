# Longer than STYLE.md's ~500 lines on purpose: one small frozen dataclass per opcode and report
# (declarative, alike by design); the code that acts on them is short.
"""The mBase-MR5 wire format (PROTOCOL.md): frames, commands and reports, both ways. No I/O.

A frame is ``FA FB LEN PAYLOAD[LEN] CHK`` with ``CHK = (LEN + sum(PAYLOAD)) mod 256``, at most
200 bytes in all. Commands (host -> board) and reports (board -> host) are frozen dataclasses;
:func:`encode_command` / :func:`decode_command` and :func:`encode_report` /
:func:`decode_report` turn them into payloads and back (the simulated board uses the reverse
directions), :func:`frame` wraps a payload, and :class:`FrameDecoder` cuts whole, valid payloads
out of any stream of bytes.

Numeric arguments of commands travel as a sign byte (``0x3B`` non-negative, ``0x1B`` negative)
and a 16-bit little-endian magnitude; SET_ODOM carries three 16-bit two's-complement fields.
Units here are the wire's: mm, mm/s, degrees, raw ADC counts. The driver converts to SI.
"""

import struct
from dataclasses import dataclass, field
from enum import IntEnum
from typing import ClassVar

from mbase_driver.errors import CodecError

__all__ = [
    "BATTERY_V_PER_COUNT",
    "HEADER",
    "IR_V_PER_COUNT",
    "MAX_FRAME_BYTES",
    "MAX_PAYLOAD_BYTES",
    "WHEEL_MM_S_PER_RAW",
    "AnalogReport",
    "CloseController",
    "Command",
    "DecoderStats",
    "EnableMotors",
    "FrameDecoder",
    "MotorReport",
    "Opcode",
    "OpenController",
    "Report",
    "ReportType",
    "ResetOrigo",
    "RotVel",
    "SetAnalog",
    "SetDriftFactor",
    "SetOdom",
    "SetPidD",
    "SetPidI",
    "SetPidP",
    "SetRobotWheel",
    "SetRobotWidth",
    "SetRotAccel",
    "SetSonar",
    "SetTransAccel",
    "SonarReport",
    "Stop",
    "TransVel",
    "checksum",
    "decode_command",
    "decode_report",
    "encode_command",
    "encode_report",
    "frame",
]

HEADER = b"\xfa\xfb"
MAX_FRAME_BYTES = 200
MAX_PAYLOAD_BYTES = MAX_FRAME_BYTES - 4

POSITIVE = 0x3B
NEGATIVE = 0x1B

# What a report's raw fields mean: facts of the wire, shared by the driver (which converts them
# to SI) and the simulated board (which converts back)
WHEEL_MM_S_PER_RAW = 1.20482  # a motor report's wheel speed field, x this = mm/s
BATTERY_V_PER_COUNT = 5 / 4096 * 1.512 / 0.512  # 12-bit ADC of 5 V behind a 1.512/0.512 divider
IR_V_PER_COUNT = 5 / 4096  # an analog IR reading: the same ADC, no divider


class Opcode(IntEnum):
    """First payload byte of a host -> board command."""

    OPEN_CONTROLLER = 0x01
    CLOSE_CONTROLLER = 0x02
    ENABLE_MOTORS = 0x04
    RESET_ORIGO = 0x07
    TRANS_VEL = 0x0B
    ROT_VEL = 0x15
    SET_SONAR = 0x1C
    STOP = 0x1D
    SET_ANALOG = 0x47
    SET_PID_P = 0x50
    SET_PID_I = 0x51
    SET_PID_D = 0x52
    SET_TRANS_ACCEL = 0x5A
    SET_ROT_ACCEL = 0x5B
    SET_DRIFT_FACTOR = 0x5C
    SET_ROBOT_WIDTH = 0x5D
    SET_ROBOT_WHEEL = 0x5E
    SET_ODOM = 0x5F


class ReportType(IntEnum):
    """First payload byte of a board -> host report."""

    MOTOR = 0x80
    MOTOR_2 = 0x82
    MOTOR_3 = 0x83
    ANALOG = 0x9A
    SONAR = 0x9B


def checksum(payload: bytes) -> int:
    """The frame check byte: (LEN + sum of payload bytes) mod 256."""
    return (len(payload) + sum(payload)) & 0xFF


def frame(payload: bytes) -> bytes:
    """Wrap a payload in header, length and checksum.

    Raises:
        CodecError: for an empty payload or one longer than 196 bytes.
    """
    if not 1 <= len(payload) <= MAX_PAYLOAD_BYTES:
        raise CodecError(f"payload of {len(payload)} bytes; a frame carries 1 to 196")
    return HEADER + bytes([len(payload)]) + payload + bytes([checksum(payload)])


# --- commands -----------------------------------------------------------------------------


@dataclass(frozen=True)
class Command:
    """Base of the host -> board commands."""

    OPCODE: ClassVar[Opcode]


@dataclass(frozen=True)
class _Bare(Command):
    """A command of one byte."""


@dataclass(frozen=True)
class _Signed(Command):
    """A command with one sign-and-magnitude 16-bit argument."""

    value: int
    NON_NEGATIVE: ClassVar[bool] = False
    UNIT: ClassVar[str] = ""


@dataclass(frozen=True)
class OpenController(_Bare):
    OPCODE = Opcode.OPEN_CONTROLLER


@dataclass(frozen=True)
class CloseController(_Bare):
    OPCODE = Opcode.CLOSE_CONTROLLER


@dataclass(frozen=True)
class Stop(_Bare):
    OPCODE = Opcode.STOP


@dataclass(frozen=True)
class ResetOrigo(Command):
    """Zero the board's odometry (payload ``07 3B``)."""

    OPCODE = Opcode.RESET_ORIGO


@dataclass(frozen=True)
class EnableMotors(_Signed):
    """value 1 enables the motors, 0 disables them."""

    OPCODE = Opcode.ENABLE_MOTORS
    NON_NEGATIVE = True


@dataclass(frozen=True)
class SetSonar(_Signed):
    OPCODE = Opcode.SET_SONAR
    NON_NEGATIVE = True


@dataclass(frozen=True)
class SetAnalog(_Signed):
    OPCODE = Opcode.SET_ANALOG
    NON_NEGATIVE = True


@dataclass(frozen=True)
class TransVel(_Signed):
    """Forward speed, mm/s."""

    OPCODE = Opcode.TRANS_VEL
    UNIT = "mm/s"


@dataclass(frozen=True)
class RotVel(_Signed):
    """Turn rate, deg/s."""

    OPCODE = Opcode.ROT_VEL
    UNIT = "deg/s"


@dataclass(frozen=True)
class SetPidP(_Signed):
    OPCODE = Opcode.SET_PID_P


@dataclass(frozen=True)
class SetPidI(_Signed):
    OPCODE = Opcode.SET_PID_I


@dataclass(frozen=True)
class SetPidD(_Signed):
    OPCODE = Opcode.SET_PID_D


@dataclass(frozen=True)
class SetTransAccel(_Signed):
    """Translational acceleration, mm/s^2 (the board takes at most 1500)."""

    OPCODE = Opcode.SET_TRANS_ACCEL
    NON_NEGATIVE = True
    UNIT = "mm/s^2"


@dataclass(frozen=True)
class SetRotAccel(_Signed):
    """Rotational acceleration, deg/s^2 (the vendor notes the board ignores it)."""

    OPCODE = Opcode.SET_ROT_ACCEL
    NON_NEGATIVE = True
    UNIT = "deg/s^2"


@dataclass(frozen=True)
class SetDriftFactor(_Signed):
    OPCODE = Opcode.SET_DRIFT_FACTOR


@dataclass(frozen=True)
class SetRobotWidth(_Signed):
    """Wheelbase, mm."""

    OPCODE = Opcode.SET_ROBOT_WIDTH
    NON_NEGATIVE = True
    UNIT = "mm"


@dataclass(frozen=True)
class SetRobotWheel(_Signed):
    """Wheel diameter, mm."""

    OPCODE = Opcode.SET_ROBOT_WHEEL
    NON_NEGATIVE = True
    UNIT = "mm"


@dataclass(frozen=True)
class SetOdom(Command):
    """Set the board's odometry: x and y in mm, heading in degrees, each a 16-bit signed field."""

    OPCODE = Opcode.SET_ODOM
    x_mm: int
    y_mm: int
    heading_deg: int


_COMMANDS: dict[int, type[Command]] = {
    cls.OPCODE: cls
    for cls in (
        OpenController,
        CloseController,
        EnableMotors,
        ResetOrigo,
        TransVel,
        RotVel,
        SetSonar,
        Stop,
        SetAnalog,
        SetPidP,
        SetPidI,
        SetPidD,
        SetTransAccel,
        SetRotAccel,
        SetDriftFactor,
        SetRobotWidth,
        SetRobotWheel,
        SetOdom,
    )
}

_I16 = struct.Struct("<h")
_U16 = struct.Struct("<H")
_ODOM = struct.Struct("<hhh")


def _check_int(value: object, what: str) -> int:
    if isinstance(value, bool) or not isinstance(value, int):
        raise CodecError(f"{what} = {value!r} must be an integer")
    return value


def encode_command(command: Command) -> bytes:
    """The payload of a command (without header, length and checksum).

    Raises:
        CodecError: an argument outside what its field carries (magnitude above 65535, a
            negative value where only non-negative ones exist, SET_ODOM outside -32768..32767).
    """
    name = type(command).__name__
    if getattr(type(command), "OPCODE", None) is None:
        raise CodecError(f"{name} is not a command of the mBase protocol")
    op = bytes([command.OPCODE])
    if isinstance(command, _Bare):
        return op
    if isinstance(command, ResetOrigo):
        return op + bytes([POSITIVE])
    if isinstance(command, SetOdom):
        fields_ = (command.x_mm, command.y_mm, command.heading_deg)
        for label, v in zip(("x_mm", "y_mm", "heading_deg"), fields_, strict=True):
            if not -32768 <= _check_int(v, f"{name}.{label}") <= 32767:
                raise CodecError(f"{name}.{label} = {v} is outside the 16-bit field -32768..32767")
        return op + bytes([POSITIVE]) + _ODOM.pack(*fields_)
    if isinstance(command, _Signed):
        v = _check_int(command.value, f"{name}.value")
        if v < 0 and command.NON_NEGATIVE:
            raise CodecError(f"{name}.value = {v}: this command takes only values >= 0")
        if abs(v) > 0xFFFF:
            raise CodecError(f"{name}.value = {v} {command.UNIT}: the magnitude must fit 16 bits")
        return op + bytes([NEGATIVE if v < 0 else POSITIVE]) + _U16.pack(abs(v))
    raise CodecError(f"{name} is not a command of the mBase protocol")


def decode_command(payload: bytes) -> Command:
    """The command in a payload (the simulated board's side).

    Raises:
        CodecError: an unknown opcode, a wrong length or a bad sign byte.
    """
    if not payload:
        raise CodecError("empty command payload")
    cls = _COMMANDS.get(payload[0])
    if cls is None:
        raise CodecError(f"unknown command opcode 0x{payload[0]:02X}")
    if issubclass(cls, _Bare):
        expect = 1
    elif cls is ResetOrigo:
        expect = 2
    elif cls is SetOdom:
        expect = 8
    else:
        expect = 4
    if len(payload) != expect:
        raise CodecError(f"{cls.__name__} payload of {len(payload)} bytes, expected {expect}")
    if expect > 1 and payload[1] not in (POSITIVE, NEGATIVE):
        raise CodecError(f"{cls.__name__} has argument type byte 0x{payload[1]:02X}")
    if issubclass(cls, _Bare) or cls is ResetOrigo:
        return cls()
    if cls is SetOdom:
        return SetOdom(*_ODOM.unpack(payload[2:8]))
    magnitude = _U16.unpack(payload[2:4])[0]
    return cls(-magnitude if payload[1] == NEGATIVE else magnitude)


# --- reports ------------------------------------------------------------------------------


@dataclass(frozen=True)
class Report:
    """Base of the board -> host reports."""


@dataclass(frozen=True)
class MotorReport(Report):
    """Motor report (0x80; 0x82 and 0x83 share the layout), fields in wire units.

    Attributes:
        y_mm, x_mm: odometry position integrated on the board (y comes first on the wire).
        heading_deg: odometry heading, whole degrees.
        left_raw, right_raw: wheel speeds as sent; x 1.20482 = mm/s.
        battery_raw: 12-bit ADC; volts = raw x 5/4096 x 1.512/0.512.
        stall: stall flags (the board always sends 0).
        kind: the report type byte.
    """

    y_mm: int
    x_mm: int
    heading_deg: int
    left_raw: int
    right_raw: int
    battery_raw: int
    stall: int = 0
    kind: ReportType = ReportType.MOTOR


@dataclass(frozen=True)
class AnalogReport(Report):
    """Analog/IR report (0x9A): three analog IR readings (raw) and two digital IR bytes."""

    analog_raw: tuple[int, int, int]
    digital: tuple[int, int]


@dataclass(frozen=True)
class SonarReport(Report):
    """Sonar report (0x9B): (channel, range in mm) pairs. The MR5 has no sonar."""

    ranges_mm: tuple[tuple[int, int], ...] = field(default=())


_MOTOR = struct.Struct("<BiihhhHxxB")
_ANALOG = struct.Struct("<BHHHBB")


def encode_report(report: Report) -> bytes:
    """The payload of a report (the simulated board's side).

    Raises:
        CodecError: a field outside its wire type.
    """
    try:
        if isinstance(report, MotorReport):
            return _MOTOR.pack(
                report.kind,
                report.y_mm,
                report.x_mm,
                report.heading_deg,
                report.left_raw,
                report.right_raw,
                report.battery_raw,
                report.stall,
            )
        if isinstance(report, AnalogReport):
            return _ANALOG.pack(ReportType.ANALOG, *report.analog_raw, *report.digital)
        if isinstance(report, SonarReport):
            body = b"".join(struct.pack("<BH", ch, mm) for ch, mm in report.ranges_mm)
            return bytes([ReportType.SONAR, len(report.ranges_mm)]) + body
    except struct.error as err:
        raise CodecError(f"{report}: a field does not fit its wire type ({err})") from err
    raise CodecError(f"{type(report).__name__} is not a report of the mBase protocol")


def decode_report(payload: bytes) -> Report:
    """The report in a payload.

    Raises:
        CodecError: an unknown report type or a wrong length.
    """
    if not payload:
        raise CodecError("empty report payload")
    kind = payload[0]
    if kind in (ReportType.MOTOR, ReportType.MOTOR_2, ReportType.MOTOR_3):
        if len(payload) != _MOTOR.size:
            raise CodecError(f"motor report of {len(payload)} bytes, expected {_MOTOR.size}")
        k, y, x, heading, left, right, battery, stall = _MOTOR.unpack(payload)
        return MotorReport(y, x, heading, left, right, battery, stall, ReportType(k))
    if kind == ReportType.ANALOG:
        if len(payload) != _ANALOG.size:
            raise CodecError(f"analog report of {len(payload)} bytes, expected {_ANALOG.size}")
        _, a0, a1, a2, d0, d1 = _ANALOG.unpack(payload)
        return AnalogReport((a0, a1, a2), (d0, d1))
    if kind == ReportType.SONAR:
        if len(payload) < 2 or len(payload) != 2 + 3 * payload[1]:
            raise CodecError(f"sonar report of {len(payload)} bytes does not match its count")
        n = payload[1]
        pairs = tuple(struct.unpack_from("<BH", payload, 2 + 3 * i) for i in range(n))
        return SonarReport(pairs)
    raise CodecError(f"unknown report type 0x{kind:02X}")


# --- streaming decoder --------------------------------------------------------------------


@dataclass(frozen=True)
class DecoderStats:
    """What a decoder has seen: whole good frames, frames dropped, and bytes skipped."""

    frames: int
    bad_checksum: int
    bad_length: int
    skipped_bytes: int


class FrameDecoder:
    """Cut whole, valid frame payloads out of a byte stream fed in chunks of any size.

    It slides to the next ``FA FB`` header, waits until the whole frame is there, and checks
    length and checksum; a frame that fails is dropped and scanning resumes one byte after its
    header. While it waits for the rest of a frame, a whole valid frame that begins inside it
    shows that its length byte was corrupt: it is dropped at once (counted as a bad length), so
    a corrupted length cannot hold up the good frames behind it.
    """

    def __init__(self) -> None:
        self._buf = bytearray()
        self._frames = 0
        self._bad_checksum = 0
        self._bad_length = 0
        self._skipped = 0

    @property
    def stats(self) -> DecoderStats:
        return DecoderStats(self._frames, self._bad_checksum, self._bad_length, self._skipped)

    @property
    def pending(self) -> int:
        """Bytes held back, waiting for the rest of a frame."""
        return len(self._buf)

    def feed(self, data: bytes) -> list[bytes]:
        """Add bytes; return the payloads of the frames they complete, in order."""
        buf = self._buf
        buf += data
        out: list[bytes] = []
        pos = 0
        n = len(buf)
        while True:
            start = buf.find(HEADER, pos)
            if start < 0:
                # keep a trailing 0xFA: it may be the first half of a header
                keep = 1 if n > pos and buf[n - 1] == HEADER[0] else 0
                self._skipped += n - pos - keep
                pos = n - keep
                break
            self._skipped += start - pos
            if start + 3 > n:
                pos = start
                break
            length = buf[start + 2]
            if length == 0 or length > MAX_PAYLOAD_BYTES:
                self._bad_length += 1
                self._skipped += 1
                pos = start + 1
                continue
            end = start + 3 + length + 1
            if end > n:
                later = self._next_complete_frame(start + 1, n)
                if later < 0:
                    pos = start
                    break
                # a whole valid frame begins inside the one still waiting for bytes: that
                # one's length byte was corrupt; dropping it now keeps it from swallowing
                # the frames behind it
                self._bad_length += 1
                self._skipped += later - start
                pos = later
                continue
            payload = bytes(buf[start + 3 : end - 1])
            if buf[end - 1] != checksum(payload):
                self._bad_checksum += 1
                self._skipped += 1
                pos = start + 1
                continue
            out.append(payload)
            self._frames += 1
            pos = end
        del buf[:pos]
        return out

    def _next_complete_frame(self, pos: int, n: int) -> int:
        """Index of the first header at or after pos that starts a whole valid frame, or -1."""
        buf = self._buf
        while True:
            h = buf.find(HEADER, pos, n)
            if h < 0 or h + 3 > n:
                return -1
            length = buf[h + 2]
            end = h + 3 + length + 1
            valid = 1 <= length <= MAX_PAYLOAD_BYTES and end <= n
            if valid and buf[end - 1] == checksum(bytes(buf[h + 3 : end - 1])):
                return h
            pos = h + 1
