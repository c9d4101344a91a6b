"""Raw capture of a serial session: every byte each way, with time stamps; and its replay.

File format (binary, little-endian)::

    b"MBCAP1\\n"                                   magic, 7 bytes
    int64   start_unix_ns                          wall-clock time of the first record's zero
    then records, until the end of the file:
    int64   stamp_ns                               monotonic time since the capture started
    uint8   direction                              0x3E '>' host -> board, 0x3C '<' board -> host
    uint32  length
    bytes   data[length]

The replay decodes each direction with its own :class:`mbase_driver.codec.FrameDecoder`, like
pyserial's ``spy://`` but with the frames spelled out.
"""

import struct
import threading
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import BinaryIO

from mbase_driver import codec
from mbase_driver.codec import DecoderStats, FrameDecoder
from mbase_driver.errors import CaptureError, CodecError

__all__ = [
    "TO_BOARD",
    "TO_HOST",
    "CaptureRecord",
    "CaptureWriter",
    "ReplayLine",
    "read_capture",
    "replay",
]

MAGIC = b"MBCAP1\n"
TO_BOARD = b">"
TO_HOST = b"<"
_START = struct.Struct("<q")
_RECORD = struct.Struct("<qcI")
_CUT = (
    "the file was cut short: check that the recording ended cleanly (the records before are whole)"
)
_DAMAGED = "the file is damaged or of another format: record again with --capture"


@dataclass(frozen=True)
class CaptureRecord:
    """Bytes that crossed the line in one direction at one time."""

    stamp_s: float
    direction: bytes
    data: bytes


class CaptureWriter:
    """Append records to a capture file; thread-safe (the reader and the writer share it)."""

    def __init__(self, path: Path) -> None:
        self.path = Path(path)
        try:
            self._fh: BinaryIO = self.path.open("wb")
        except OSError as err:
            raise CaptureError(
                f"{path}: cannot write the capture ({err.strerror}); check that its folder "
                "exists and is writable, or give another file"
            ) from err
        self._t0 = time.monotonic_ns()
        self._fh.write(MAGIC + _START.pack(time.time_ns()))
        self._lock = threading.Lock()

    def write(self, direction: bytes, data: bytes) -> None:
        if not data:
            return
        stamp = time.monotonic_ns() - self._t0
        with self._lock:
            if not self._fh.closed:
                self._fh.write(_RECORD.pack(stamp, direction, len(data)) + data)

    def close(self) -> None:
        with self._lock:
            if not self._fh.closed:
                self._fh.close()


def read_capture(path: Path) -> Iterator[CaptureRecord]:
    """The records of a capture file, in order.

    Raises:
        CaptureError: a missing file, another format, or a truncated record.
    """
    path = Path(path)
    try:
        raw = path.read_bytes()
    except OSError as err:
        raise CaptureError(
            f"{path}: cannot read the capture ({err.strerror}); check the path"
        ) from err
    if not raw.startswith(MAGIC) or len(raw) < len(MAGIC) + _START.size:
        raise CaptureError(
            f"{path}: not an mBase capture (no MBCAP1 header); give a file written with --capture"
        )
    pos = len(MAGIC) + _START.size
    while pos < len(raw):
        if pos + _RECORD.size > len(raw):
            raise CaptureError(f"{path}: truncated record header at byte {pos}; {_CUT}")
        stamp, direction, length = _RECORD.unpack_from(raw, pos)
        pos += _RECORD.size
        if direction not in (TO_BOARD, TO_HOST):
            raise CaptureError(
                f"{path}: bad direction byte {direction!r} at byte {pos - 5}; {_DAMAGED}"
            )
        if pos + length > len(raw):
            raise CaptureError(f"{path}: truncated record at byte {pos}; {_CUT}")
        yield CaptureRecord(stamp / 1e9, direction, raw[pos : pos + length])
        pos += length


@dataclass(frozen=True)
class ReplayLine:
    """One decoded frame of a capture: when, which way, and what (or why not)."""

    stamp_s: float
    direction: str
    text: str


def replay(path: Path) -> tuple[list[ReplayLine], dict[str, DecoderStats]]:
    """Decode a capture into frames, each direction on its own.

    Returns:
        (lines, stats): one line per frame, and the decoder statistics per direction
        (``"to_board"``, ``"to_host"``).
    """
    decoders = {TO_BOARD: FrameDecoder(), TO_HOST: FrameDecoder()}
    lines: list[ReplayLine] = []
    for rec in read_capture(path):
        for payload in decoders[rec.direction].feed(rec.data):
            try:
                if rec.direction == TO_BOARD:
                    text = repr(codec.decode_command(payload))
                else:
                    text = repr(codec.decode_report(payload))
            except CodecError as err:
                text = f"undecodable frame {payload.hex(' ')} ({err})"
            lines.append(ReplayLine(rec.stamp_s, rec.direction.decode(), text))
    stats = {"to_board": decoders[TO_BOARD].stats, "to_host": decoders[TO_HOST].stats}
    return lines, stats
