"""Tests of mbase_driver.capture: the file format, replay, and every read error."""

import struct
from dataclasses import replace

import pytest
from waiting import wait_until

from mbase_driver import BaseConfig, MBase, SimulatedBoard, codec
from mbase_driver.capture import (
    MAGIC,
    TO_BOARD,
    TO_HOST,
    CaptureWriter,
    read_capture,
    replay,
)
from mbase_driver.codec import MotorReport, Stop, TransVel
from mbase_driver.errors import CaptureError


def test_format_written_by_hand_reads_back(tmp_path):
    path = tmp_path / "c.bin"
    stop = codec.frame(b"\x1d")
    raw = (
        MAGIC
        + struct.pack("<q", 1_700_000_000_000_000_000)
        + struct.pack("<qcI", 1_500_000, b">", len(stop))
        + stop
        + struct.pack("<qcI", 2_000_000, b"<", 2)
        + b"\xfa\xfb"
    )
    path.write_bytes(raw)
    records = list(read_capture(path))
    assert [(r.stamp_s, r.direction, r.data) for r in records] == [
        (0.0015, b">", stop),
        (0.002, b"<", b"\xfa\xfb"),
    ]


def test_writer_then_replay_decodes_both_directions(tmp_path):
    path = tmp_path / "c.bin"
    w = CaptureWriter(path)
    cmd = codec.frame(codec.encode_command(TransVel(250)))
    rep = codec.frame(codec.encode_report(MotorReport(5, 10, 3, 1, 1, 3000)))
    w.write(TO_BOARD, cmd[:3])
    w.write(TO_HOST, rep)
    w.write(TO_BOARD, cmd[3:] + b"\x00")  # a frame split over two writes, then a stray byte
    w.close()
    lines, stats = replay(path)
    assert [(ln.direction, ln.text) for ln in lines] == [
        ("<", repr(MotorReport(5, 10, 3, 1, 1, 3000))),
        (">", repr(TransVel(250))),
    ]
    assert stats["to_board"].frames == 1 and stats["to_board"].skipped_bytes == 1
    assert stats["to_host"].frames == 1
    assert lines[0].stamp_s <= lines[1].stamp_s


def test_undecodable_frame_is_shown_not_fatal(tmp_path):
    path = tmp_path / "c.bin"
    w = CaptureWriter(path)
    w.write(TO_HOST, codec.frame(b"\x81\x00"))
    w.close()
    (line,), _ = replay(path)
    assert "undecodable frame 81 00" in line.text and "0x81" in line.text


def test_driver_session_is_captured(tmp_path):
    path = tmp_path / "session.bin"
    with SimulatedBoard() as board:
        cfg = replace(BaseConfig(open_timeout_s=2.0), capture=str(path))
        with MBase.open(board.port, cfg) as base:
            base.set_velocity(0.1, 0.0)
            # sent before closing (else close's STOP would take its place in the motion slot)
            wait_until(
                lambda: TransVel(100) in [r.command for r in board.received()],
                5.0,
                what="TransVel(100) at the board",
            )
            assert base.wait_for_report(5.0)
    lines, _ = replay(path)
    sent = [ln.text for ln in lines if ln.direction == ">"]
    assert sent[0] == "OpenController()" and sent[-2:] == [repr(Stop()), "CloseController()"]
    assert repr(TransVel(100)) in sent
    assert any(ln.text.startswith("MotorReport(") for ln in lines if ln.direction == "<")


def test_missing_file(tmp_path):
    with pytest.raises(CaptureError, match="cannot read the capture"):
        list(read_capture(tmp_path / "none.bin"))


def test_not_a_capture(tmp_path):
    path = tmp_path / "x.bin"
    path.write_bytes(b"hello world, not a capture")
    with pytest.raises(CaptureError, match="not an mBase capture"):
        list(read_capture(path))


def test_truncated_record_header(tmp_path):
    path = tmp_path / "x.bin"
    path.write_bytes(MAGIC + struct.pack("<q", 0) + b"\x00\x01")
    with pytest.raises(CaptureError, match="truncated record header at byte 15"):
        list(read_capture(path))


def test_truncated_record(tmp_path):
    path = tmp_path / "x.bin"
    path.write_bytes(MAGIC + struct.pack("<q", 0) + struct.pack("<qcI", 0, b">", 10) + b"abc")
    with pytest.raises(CaptureError, match="truncated record at byte 28"):
        list(read_capture(path))


def test_bad_direction(tmp_path):
    path = tmp_path / "x.bin"
    path.write_bytes(MAGIC + struct.pack("<q", 0) + struct.pack("<qcI", 0, b"?", 1) + b"a")
    with pytest.raises(CaptureError, match="bad direction byte"):
        list(read_capture(path))


def test_unwritable_capture(tmp_path):
    with pytest.raises(CaptureError, match="cannot write the capture"):
        CaptureWriter(tmp_path / "no" / "such" / "dir" / "c.bin")
