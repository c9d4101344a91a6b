"""Tests of mbase_driver.codec: golden bytes written out by hand, round trips, decoder fuzzing."""

import struct

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mbase_driver import codec
from mbase_driver.codec import (
    AnalogReport,
    CloseController,
    EnableMotors,
    FrameDecoder,
    MotorReport,
    OpenController,
    ReportType,
    ResetOrigo,
    RotVel,
    SetAnalog,
    SetDriftFactor,
    SetOdom,
    SetPidD,
    SetPidI,
    SetPidP,
    SetRobotWheel,
    SetRobotWidth,
    SetRotAccel,
    SetSonar,
    SetTransAccel,
    SonarReport,
    Stop,
    TransVel,
)
from mbase_driver.errors import CodecError

# Every command of PROTOCOL.md's table, framed; checksums worked out by hand:
# CHK = (LEN + sum of payload bytes) mod 256.
GOLDEN = [
    (OpenController(), "FA FB 01 01 02"),  # 1 + 0x01
    (CloseController(), "FA FB 01 02 03"),  # 1 + 0x02
    (EnableMotors(1), "FA FB 04 04 3B 01 00 44"),  # 4 + 4 + 59 + 1 = 68
    (EnableMotors(0), "FA FB 04 04 3B 00 00 43"),
    (ResetOrigo(), "FA FB 02 07 3B 44"),  # 2 + 7 + 59 = 68
    (TransVel(300), "FA FB 04 0B 3B 2C 01 77"),  # 4 + 11 + 59 + 44 + 1 = 119
    (TransVel(-300), "FA FB 04 0B 1B 2C 01 57"),  # 4 + 11 + 27 + 44 + 1 = 87
    (RotVel(45), "FA FB 04 15 3B 2D 00 81"),  # 4 + 21 + 59 + 45 = 129
    (RotVel(-90), "FA FB 04 15 1B 5A 00 8E"),  # 4 + 21 + 27 + 90 = 142
    (SetSonar(0), "FA FB 04 1C 3B 00 00 5B"),  # 4 + 28 + 59 = 91
    (Stop(), "FA FB 01 1D 1E"),  # 1 + 29 = 30
    (SetAnalog(1), "FA FB 04 47 3B 01 00 87"),  # 4 + 71 + 59 + 1 = 135
    (SetPidP(10), "FA FB 04 50 3B 0A 00 99"),  # 4 + 80 + 59 + 10 = 153
    (SetPidI(10), "FA FB 04 51 3B 0A 00 9A"),  # 154
    (SetPidD(6000), "FA FB 04 52 3B 70 17 18"),  # 6000 = 0x1770; 4+82+59+112+23 = 280 -> 24
    (SetTransAccel(500), "FA FB 04 5A 3B F4 01 8E"),  # 4+90+59+244+1 = 398 -> 142
    (SetRotAccel(100), "FA FB 04 5B 3B 64 00 FE"),  # 4 + 91 + 59 + 100 = 254
    (SetDriftFactor(-5), "FA FB 04 5C 1B 05 00 80"),  # 4 + 92 + 27 + 5 = 128
    (SetRobotWidth(410), "FA FB 04 5D 3B 9A 01 37"),  # 410 = 0x19A; 4+93+59+154+1 = 311 -> 55
    (SetRobotWheel(200), "FA FB 04 5E 3B C8 00 65"),  # 4 + 94 + 59 + 200 = 357 -> 101
    # x 1000 = E8 03, y -500 = 0C FE, heading 90 = 5A 00; 8 + 95+59+232+3+12+254+90 = 753 -> 241
    (SetOdom(1000, -500, 90), "FA FB 08 5F 3B E8 03 0C FE 5A 00 F1"),
]


@pytest.mark.parametrize(("command", "wire"), GOLDEN, ids=lambda v: type(v).__name__)
def test_golden_bytes(command, wire):
    assert codec.frame(codec.encode_command(command)) == bytes.fromhex(wire)


@pytest.mark.parametrize(("command", "wire"), GOLDEN, ids=lambda v: type(v).__name__)
def test_golden_bytes_decode(command, wire):
    (payload,) = FrameDecoder().feed(bytes.fromhex(wire))
    assert codec.decode_command(payload) == command


def test_every_opcode_has_a_golden_frame():
    assert {type(c).OPCODE for c, _ in GOLDEN} == set(codec.Opcode)


def test_opcode_values_are_the_protocol_bytes():
    assert codec.Opcode.TRANS_VEL == 0x0B and codec.Opcode.ROT_VEL == 0x15
    assert codec.Opcode.SET_TRANS_ACCEL == 0x5A and codec.Opcode.SET_ODOM == 0x5F
    assert codec.ReportType.MOTOR == 0x80 and codec.ReportType.ANALOG == 0x9A


# Motor report, 20 bytes: y first (i32), then x (i32), heading (i16), left, right (i16),
# battery u16 in a 4-byte field, stall u8.
MOTOR_WIRE = bytes.fromhex("80FFFFFFFFE8030000A6FF64009CFFAC0D000000")


def test_motor_report_golden():
    report = codec.decode_report(MOTOR_WIRE)
    assert report == MotorReport(
        y_mm=-1, x_mm=1000, heading_deg=-90, left_raw=100, right_raw=-100, battery_raw=3500
    )
    assert codec.encode_report(report) == MOTOR_WIRE


@pytest.mark.parametrize("kind", [0x82, 0x83])
def test_motor_report_variants_share_the_layout(kind):
    report = codec.decode_report(bytes([kind]) + MOTOR_WIRE[1:])
    assert report.kind == kind and report.x_mm == 1000


def test_analog_report_golden():
    wire = bytes.fromhex("9ADC050100FF0F0007")  # 1500, 1, 4095, 0, 7
    report = codec.decode_report(wire)
    assert report == AnalogReport((1500, 1, 4095), (0, 7))
    assert codec.encode_report(report) == wire


def test_sonar_report_golden():
    wire = bytes.fromhex("9B 02 00 E803 05 0A00")
    assert codec.decode_report(wire) == SonarReport(((0, 1000), (5, 10)))
    assert codec.encode_report(SonarReport(((0, 1000), (5, 10)))) == wire


# --- errors of encoding and decoding -------------------------------------------------------


def test_magnitude_beyond_16_bits():
    with pytest.raises(CodecError, match=r"TransVel\.value = 70000"):
        codec.encode_command(TransVel(70000))


def test_negative_where_only_non_negative():
    with pytest.raises(CodecError, match=r"SetTransAccel\.value = -1"):
        codec.encode_command(SetTransAccel(-1))


def test_non_integer_argument():
    with pytest.raises(CodecError, match="must be an integer"):
        codec.encode_command(TransVel(1.5))


def test_set_odom_out_of_range():
    with pytest.raises(CodecError, match=r"SetOdom\.x_mm = 40000"):
        codec.encode_command(SetOdom(40000, 0, 0))


def test_not_a_command():
    with pytest.raises(CodecError, match="not a command"):
        codec.encode_command(codec.Command())


def test_frame_payload_limits():
    with pytest.raises(CodecError, match="payload of 0 bytes"):
        codec.frame(b"")
    with pytest.raises(CodecError, match="payload of 197 bytes"):
        codec.frame(bytes(197))
    assert len(codec.frame(bytes(196))) == 200


@pytest.mark.parametrize(
    ("payload", "message"),
    [
        (b"", "empty command"),
        (b"\x99", "unknown command opcode 0x99"),
        (b"\x0b\x3b\x01", "TransVel payload of 3 bytes, expected 4"),
        (b"\x0b\x2b\x01\x00", "argument type byte 0x2B"),
    ],
)
def test_decode_command_errors(payload, message):
    with pytest.raises(CodecError, match=message):
        codec.decode_command(payload)


@pytest.mark.parametrize(
    ("payload", "message"),
    [
        (b"", "empty report"),
        (b"\x81" + bytes(19), "unknown report type 0x81"),
        (MOTOR_WIRE[:-1], "motor report of 19 bytes"),
        (b"\x9a" + bytes(7), "analog report of 8 bytes"),
        (b"\x9b\x02\x00\x01\x00", "sonar report of 5 bytes"),
    ],
)
def test_decode_report_errors(payload, message):
    with pytest.raises(CodecError, match=message):
        codec.decode_report(payload)


def test_encode_report_field_out_of_range():
    with pytest.raises(CodecError, match="does not fit"):
        codec.encode_report(AnalogReport((70000, 0, 0), (0, 0)))


def test_not_a_report():
    with pytest.raises(CodecError, match="not a report"):
        codec.encode_report(codec.Report())


# --- round trips -------------------------------------------------------------------------

i16 = st.integers(-32768, 32767)
u16 = st.integers(0, 65535)
byte = st.integers(0, 255)
signed = st.integers(-65535, 65535)
commands = st.one_of(
    st.sampled_from([OpenController(), CloseController(), Stop(), ResetOrigo()]),
    st.builds(TransVel, signed),
    st.builds(RotVel, signed),
    st.builds(SetPidP, signed),
    st.builds(SetPidI, signed),
    st.builds(SetPidD, signed),
    st.builds(SetDriftFactor, signed),
    st.builds(EnableMotors, u16),
    st.builds(SetSonar, u16),
    st.builds(SetAnalog, u16),
    st.builds(SetTransAccel, u16),
    st.builds(SetRotAccel, u16),
    st.builds(SetRobotWidth, u16),
    st.builds(SetRobotWheel, u16),
    st.builds(SetOdom, i16, i16, i16),
)
reports = st.one_of(
    st.builds(
        MotorReport,
        st.integers(-(2**31), 2**31 - 1),
        st.integers(-(2**31), 2**31 - 1),
        i16,
        i16,
        i16,
        u16,
        st.integers(0, 255),
        st.sampled_from([ReportType.MOTOR, ReportType.MOTOR_2, ReportType.MOTOR_3]),
    ),
    st.builds(AnalogReport, st.tuples(u16, u16, u16), st.tuples(byte, byte)),
    st.builds(SonarReport, st.lists(st.tuples(st.integers(0, 255), u16), max_size=20).map(tuple)),
)


# deadline=None: a loaded machine can take longer than hypothesis's 200 ms per example; these
# properties are about values, not time
@settings(deadline=None)
@given(commands)
def test_command_round_trip(command):
    wire = codec.frame(codec.encode_command(command))
    assert wire[:2] == b"\xfa\xfb" and wire[2] == len(wire) - 4
    assert wire[-1] == (wire[2] + sum(wire[3:-1])) % 256
    assert codec.decode_command(FrameDecoder().feed(wire)[0]) == command


@settings(deadline=None)
@given(reports)
def test_report_round_trip(report):
    assert codec.decode_report(codec.encode_report(report)) == report


@settings(deadline=None)
@given(st.lists(commands, min_size=1, max_size=20), st.data())
def test_stream_in_random_chunks(command_list, data):
    wire = b"".join(codec.frame(codec.encode_command(c)) for c in command_list)
    cuts = sorted(data.draw(st.lists(st.integers(0, len(wire)), max_size=10)))
    decoder = FrameDecoder()
    got = []
    for a, b in zip([0, *cuts], [*cuts, len(wire)], strict=True):
        got += decoder.feed(wire[a:b])
    assert [codec.decode_command(p) for p in got] == command_list
    assert decoder.stats.frames == len(command_list)
    assert decoder.stats.skipped_bytes == 0 and decoder.pending == 0


# --- decoder fuzzing ---------------------------------------------------------------------


def _valid(payload: bytes) -> bool:
    return 1 <= len(payload) <= 196


@settings(max_examples=300, deadline=None)
@given(st.binary(max_size=600))
def test_random_bytes_never_raise_nor_give_bad_frames(data):
    decoder = FrameDecoder()
    out = decoder.feed(data)
    for payload in out:
        assert _valid(payload)
        framed = codec.frame(payload)
        assert framed in data  # every frame it gives was really on the line, checksum and all
    s = decoder.stats
    assert s.frames == len(out)
    assert s.skipped_bytes + decoder.pending + sum(len(p) + 4 for p in out) >= len(data) - 1


@settings(max_examples=300, deadline=None)
@given(st.lists(reports, min_size=1, max_size=8), st.data())
def test_corrupted_stream_yields_only_true_frames(report_list, data):
    frames = [codec.frame(codec.encode_report(r)) for r in report_list]
    wire = bytearray(b"".join(frames))
    n_flips = data.draw(st.integers(1, 5))
    for _ in range(n_flips):
        i = data.draw(st.integers(0, len(wire) - 1))
        wire[i] ^= 1 << data.draw(st.integers(0, 7))
    decoder = FrameDecoder()
    got = decoder.feed(bytes(wire))
    sent = {codec.encode_report(r) for r in report_list}
    for payload in got:
        assert payload in sent or payload in bytes(wire)
        assert codec.frame(payload) in bytes(wire)


def test_truncated_frame_does_not_hide_the_next():
    motor = codec.frame(MOTOR_WIRE)
    stop = codec.frame(b"\x1d")
    # a motor frame cut after 10 bytes claims 20 payload bytes, reaching into the next frames;
    # its checksum fails there, and scanning resumes right after its header
    decoder = FrameDecoder()
    assert decoder.feed(motor[:10] + motor + stop) == [MOTOR_WIRE, b"\x1d"]
    assert decoder.stats.bad_checksum == 1


def test_bad_checksum_is_dropped_and_counted():
    good = codec.frame(codec.encode_command(Stop()))
    bad = bytearray(codec.frame(codec.encode_command(TransVel(300))))
    bad[-1] ^= 0xFF
    decoder = FrameDecoder()
    assert decoder.feed(bytes(bad) + good) == [b"\x1d"]
    assert decoder.stats.bad_checksum == 1
    assert decoder.stats.skipped_bytes == len(bad)


def test_bad_length_is_dropped_and_counted():
    good = codec.frame(b"\x1d")
    decoder = FrameDecoder()
    assert decoder.feed(b"\xfa\xfb\x00" + b"\xfa\xfb\xc8" + good) == [b"\x1d"]
    assert decoder.stats.bad_length == 2


def test_resynchronises_after_garbage_and_keeps_a_split_header():
    good = codec.frame(b"\x1d")
    decoder = FrameDecoder()
    assert decoder.feed(b"\x00\x11\xfa") == []
    assert decoder.pending == 1  # the 0xFA may start a header
    assert decoder.feed(good[1:]) == [b"\x1d"]
    assert decoder.stats.skipped_bytes == 2


def test_checksum_is_one_byte_of_len_plus_payload():
    payload = bytes(range(200, 210))
    assert codec.checksum(payload) == (10 + sum(payload)) % 256
    assert struct.pack("<B", codec.checksum(payload)) == codec.frame(payload)[-1:]


def test_corrupted_length_does_not_hold_up_the_frames_behind_it():
    # TRANS_VEL with its LEN flipped from 0x04 to 0x84 claims 132 bytes; the STOP right behind
    # it is delivered at once, not after 132 more bytes
    bad = bytearray(codec.frame(codec.encode_command(TransVel(300))))
    bad[2] ^= 0x80
    stop = codec.frame(b"\x1d")
    decoder = FrameDecoder()
    assert decoder.feed(bytes(bad) + stop) == [b"\x1d"]
    assert decoder.stats.bad_length == 1 and decoder.pending == 0
    assert decoder.stats.skipped_bytes == len(bad)


def test_an_incomplete_frame_waits_when_nothing_valid_follows():
    motor = codec.frame(MOTOR_WIRE)
    decoder = FrameDecoder()
    assert decoder.feed(motor[:12]) == []
    assert decoder.pending == 12
    assert decoder.feed(motor[12:]) == [MOTOR_WIRE]
