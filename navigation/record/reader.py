"""Reading a recording back (``run.mcap``), for evaluation and replay: :func:`read_recording`
turns it into typed items in log-time order; :func:`summary` says what it holds, cheaply.

A file whose writer was killed (``kill -9``, a power cut) has no summary and no footer, and may
end inside a chunk. It is read up to its last whole record (the chunks before are whole, each
written to the file as it was finished) and flagged ``complete=False``. A complete file is read
through its summary with ``mcap``'s seeking reader; one cut short with its stream reader, from
the start::

    run = read_recording(Path("runs/simulate-.../run.mcap"))
    run.complete                      # False: cut short (its writer did not close it)
    run.frames[0].image               # uint8 BGR, decoded from the JPEG
    run.poses["/estimate"][-1].pose   # Pose(x_m, y_m, yaw_rad)
    [e.data["door"] for e in run.events if e.kind == "read"]
"""

import base64
import io
import json
import math
import struct
from collections import Counter
from collections.abc import Iterator, Mapping
from contextlib import ExitStack, contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import BinaryIO

import cv2
import numpy as np
from mcap.exceptions import EndOfFile, McapError
from mcap.opcode import Opcode
from mcap.reader import FOOTER_SIZE, make_reader
from mcap.records import Channel, Message, Metadata, Schema
from mcap.stream_reader import MAGIC_SIZE, StreamReader
from mcap.writer import MCAP0_MAGIC
from zstandard import ZstdError

from navigation.errors import RecordError
from navigation.geometry import Pose
from navigation.record.schemas import CHANNELS, POSE_TOPICS
from navigation.record.writer import METADATA_NAME
from vision.camera import CameraModel
from vision.errors import CameraModelError

__all__ = [
    "ChannelSummary",
    "Command",
    "Frame",
    "MissionEvent",
    "RecordedRun",
    "RecordingSummary",
    "SerialData",
    "TimedPose",
    "read_recording",
    "summary",
]

_RECORD_HEAD = struct.Struct("<BQ")  # a record's opcode and length
_WRITE_AGAIN = "give the run.mcap of a run folder (mailbot writes one per run)"
# what mcap's readers and their decompressors raise for a damaged file (lz4: RuntimeError)
_DAMAGED = (McapError, struct.error, ValueError, KeyError, RuntimeError, ZstdError)


@dataclass(frozen=True)
class Frame:
    """A camera frame of ``/camera/image``.

    Attributes:
        seq: its sequence number (the annotations' and the look's or read's of the same frame).
        t_s: mission time it was taken, s.
        data: the encoded frame as recorded (PNG or JPEG, as ``[record] frames`` said).
    """

    seq: int
    t_s: float
    data: bytes

    @property
    def image(self) -> np.ndarray:
        """The frame decoded: uint8 BGR (H, W, 3), decoded again at each use (a run's frames
        are kept compressed).

        Raises:
            RecordError: the bytes are no JPEG.
        """
        image = cv2.imdecode(np.frombuffer(self.data, np.uint8), cv2.IMREAD_COLOR)
        if image is None:
            raise RecordError(f"frame {self.seq} at {self.t_s:.3f} s is no JPEG OpenCV decodes")
        return image


@dataclass(frozen=True)
class TimedPose:
    """A planar pose in the map at a mission time (``t_s``, s)."""

    t_s: float
    pose: Pose


@dataclass(frozen=True)
class MissionEvent:
    """An event of ``/mission``: its mission time (s), kind, frame (or None) and data (plain
    JSON, by kind: see :mod:`.schemas`)."""

    t_s: float
    kind: str
    seq: int | None
    data: Mapping


@dataclass(frozen=True)
class Command:
    """A velocity command of ``/cmd_vel``: mission time (s), m/s, rad/s."""

    t_s: float
    v_m_s: float
    w_rad_s: float


@dataclass(frozen=True)
class SerialData:
    """Bytes of ``/serial``: mission time (s), ">" host to board or "<" board to host, bytes."""

    t_s: float
    direction: str
    data: bytes


@dataclass(frozen=True)
class RecordedRun:
    """What a recording holds, each kind in log-time order.

    Attributes:
        path: the file.
        complete: it has its summary and footer (False: cut short, read to its last whole
            chunk).
        start_unix_ns: the run's start (mission time 0), ns since the Unix epoch.
        metadata: the recording's ``mailbot`` metadata (``start_unix_ns`` and the writer's).
        calibration: the camera model of ``/camera/calibration``, or None.
        frames: the camera frames.
        poses: ``/odom``, ``/estimate`` and ``/truth`` (those recorded), in the map frame.
        events: the mission's events.
        commands: the velocity commands.
        serial: the bytes of the base's link.
        counts: messages read, per topic.
        duration_s: mission time of the last message, s (0 without messages).
    """

    path: Path
    complete: bool
    start_unix_ns: int
    metadata: Mapping[str, str]
    calibration: CameraModel | None
    frames: tuple[Frame, ...]
    poses: Mapping[str, tuple[TimedPose, ...]]
    events: tuple[MissionEvent, ...]
    commands: tuple[Command, ...]
    serial: tuple[SerialData, ...]
    counts: Mapping[str, int]
    duration_s: float


@dataclass(frozen=True)
class ChannelSummary:
    """One channel of a recording: its topic, schema, encodings and message count."""

    topic: str
    schema: str
    schema_encoding: str
    message_encoding: str
    messages: int


@dataclass(frozen=True)
class RecordingSummary:
    """What an MCAP file holds, without its messages' contents.

    Attributes:
        path: the file.
        complete: it has its summary and footer.
        channels: its channels, by topic.
        messages: messages in all.
        duration_s: from the first message's log time to the last's, s (0 without any).
    """

    path: Path
    complete: bool
    channels: tuple[ChannelSummary, ...]
    messages: int
    duration_s: float


# --- the file ------------------------------------------------------------------------------


class _Prefix:
    """The first ``end`` bytes of a file, for ``mcap``'s stream reader: what lies beyond (a
    record cut short) reads as the end of the file."""

    def __init__(self, file: BinaryIO, end: int) -> None:
        self._file = file
        self._left = end
        file.seek(0)

    def read(self, n: int = -1) -> bytes:
        n = self._left if n < 0 else min(n, self._left)
        data = self._file.read(n)
        self._left -= len(data)
        return data


@contextmanager
def _opened(path: Path) -> Iterator[BinaryIO]:
    """The file, open, checked to start as MCAP does.

    Raises:
        RecordError: missing or unreadable, empty, or not MCAP.
    """
    with ExitStack() as stack:
        try:
            file = stack.enter_context(path.open("rb"))
        except OSError as err:
            raise RecordError(
                f"{path}: cannot read the recording ({err.strerror}); check the path"
            ) from err
        magic = file.read(MAGIC_SIZE)
        if not magic:
            raise RecordError(
                f"{path}: the file is empty: its recording never started (the run died before "
                f"it opened the file); {_WRITE_AGAIN}"
            )
        if magic != MCAP0_MAGIC:
            raise RecordError(
                f"{path}: not an MCAP file (it starts with {magic!r}, not MCAP's magic); "
                f"{_WRITE_AGAIN}"
            )
        yield file


def _complete(file: BinaryIO) -> bool:
    """The file ends with a footer and MCAP's closing magic."""
    size = file.seek(0, io.SEEK_END)
    if size < 2 * MAGIC_SIZE + FOOTER_SIZE:
        return False
    file.seek(size - MAGIC_SIZE - FOOTER_SIZE)
    tail = file.read(FOOTER_SIZE + MAGIC_SIZE)
    return tail[0] == Opcode.FOOTER and tail.endswith(MCAP0_MAGIC)


def _whole_end(file: BinaryIO) -> int:
    """The offset after the file's last whole record (walking the records' lengths)."""
    size = file.seek(0, io.SEEK_END)
    at = MAGIC_SIZE
    while at + _RECORD_HEAD.size <= size:
        file.seek(at)
        _, length = _RECORD_HEAD.unpack(file.read(_RECORD_HEAD.size))
        if at + _RECORD_HEAD.size + length > size:
            break
        at += _RECORD_HEAD.size + length
    return at


@dataclass(frozen=True)
class _Read:
    """The records of a file that matter here: messages in log-time order, with their
    channel and schema name, the metadata, the channels."""

    complete: bool
    metadata: dict[str, dict[str, str]]
    channels: tuple[tuple[Channel, Schema | None], ...]
    messages: tuple[tuple[Channel, Message], ...]


def _read(path: Path) -> _Read:
    """Every message of the file, through its summary when it is complete, else from the start
    to its last whole record.

    Raises:
        RecordError: not MCAP, or damaged.
    """
    with _opened(path) as file:
        complete = _complete(file)
        try:
            if complete:
                return _read_indexed(file)
            return _read_stream(file)
        except _DAMAGED as err:
            raise _damaged(path, err) from err


def _damaged(path: Path, err: Exception) -> RecordError:
    return RecordError(f"{path}: a damaged MCAP file ({type(err).__name__}: {err}); {_WRITE_AGAIN}")


def _read_indexed(file: BinaryIO) -> _Read:
    file.seek(0)
    reader = make_reader(file)
    found = reader.get_summary()
    metadata = {m.name: dict(m.metadata) for m in reader.iter_metadata()}
    messages = tuple((c, m) for _, c, m in reader.iter_messages(log_time_order=True))
    channels = ()
    if found is not None:
        channels = tuple((c, found.schemas.get(c.schema_id)) for c in found.channels.values())
    return _Read(True, metadata, channels, messages)


def _read_stream(file: BinaryIO) -> _Read:
    schemas: dict[int, Schema] = {}
    channels: dict[int, Channel] = {}
    metadata: dict[str, dict[str, str]] = {}
    messages: list[tuple[Channel, Message]] = []
    for record in _records(file):
        if isinstance(record, Schema):
            schemas[record.id] = record
        elif isinstance(record, Channel):
            channels[record.id] = record
        elif isinstance(record, Metadata):
            metadata[record.name] = dict(record.metadata)
        elif isinstance(record, Message) and record.channel_id in channels:
            messages.append((channels[record.channel_id], record))
    messages.sort(key=lambda cm: cm[1].log_time)  # stable: the file's order at equal times
    listed = tuple((c, schemas.get(c.schema_id)) for c in channels.values())
    return _Read(False, metadata, listed, tuple(messages))


def _records(file: BinaryIO) -> Iterator:
    """The records of the file up to its last whole one (those of chunks included)."""
    records = StreamReader(_Prefix(file, _whole_end(file))).records
    while True:
        try:
            yield next(records)
        except (EndOfFile, StopIteration):
            return


# --- the messages --------------------------------------------------------------------------


def _yaw(q: Mapping) -> float:
    """The yaw of a quaternion about z."""
    return 2.0 * math.atan2(float(q["z"]), float(q["w"]))


def _camera(msg: Mapping) -> CameraModel:
    """The camera model of a ``foxglove.CameraCalibration``."""
    K = [float(v) for v in msg["K"]]
    fx = K[0]
    return CameraModel(
        fx,
        K[4],
        K[2],
        K[5],
        skew=K[1] / fx if fx else 0.0,
        dist=tuple((list(msg["D"]) + [0.0] * 5)[:5]),
        width_px=int(msg["width"]),
        height_px=int(msg["height"]),
    )


def _start(path: Path, read: _Read) -> int:
    """The run's start: the metadata's ``start_unix_ns``, else the first message's log time."""
    value = read.metadata.get(METADATA_NAME, {}).get("start_unix_ns")
    if value is not None:
        try:
            return int(value)
        except ValueError as err:
            raise RecordError(
                f"{path}: its start_unix_ns {value!r} is no whole number; {_WRITE_AGAIN}"
            ) from err
    return read.messages[0][1].log_time if read.messages else 0


def read_recording(path: Path) -> RecordedRun:
    """A recording's calibration, frames, poses, mission events, commands and serial bytes.

    Args:
        path: a ``run.mcap``, complete or cut short.

    Returns:
        Its items, each kind in log-time order; ``complete`` False when it was cut short.

    Raises:
        RecordError: the file is missing, empty, not MCAP, damaged, holds none of a
            recording's channels, or a message that is not what its channel's schema says.
    """
    path = Path(path)
    read = _read(path)
    ours = {c.topic for c, s in read.channels if s is not None and CHANNELS.get(c.topic) == s.name}
    if not ours:
        topics = ", ".join(sorted({c.topic for c, _ in read.channels})) or "none"
        raise RecordError(
            f"{path}: an MCAP file, but no mailbot recording: none of its channels ({topics}) "
            f"is one of a recording's (/camera/image, /estimate, /mission, ...); {_WRITE_AGAIN}"
        )
    start = _start(path, read)
    frames: list[Frame] = []
    poses: dict[str, list[TimedPose]] = {}
    events: list[MissionEvent] = []
    commands: list[Command] = []
    serial: list[SerialData] = []
    calibration = None
    counts: Counter[str] = Counter()
    t_s = 0.0
    for channel, message in read.messages:
        topic = channel.topic
        if topic not in ours:
            continue
        counts[topic] += 1
        t_s = (message.log_time - start) / 1e9
        try:
            msg = json.loads(message.data)
            if topic == "/camera/image":
                frames.append(Frame(message.sequence, t_s, base64.b64decode(msg["data"])))
            elif topic == "/camera/calibration":
                calibration = _camera(msg)
            elif topic in POSE_TOPICS:
                p = msg["pose"]
                x, y = float(p["position"]["x"]), float(p["position"]["y"])
                poses.setdefault(topic, []).append(
                    TimedPose(t_s, Pose(x, y, _yaw(p["orientation"])))
                )
            elif topic == "/mission":
                events.append(MissionEvent(t_s, msg["kind"], msg["seq"], msg["data"]))
            elif topic == "/cmd_vel":
                commands.append(Command(t_s, float(msg["v_m_s"]), float(msg["w_rad_s"])))
            elif topic == "/serial":
                serial.append(SerialData(t_s, msg["direction"], base64.b64decode(msg["data"])))
        except (ValueError, KeyError, TypeError, IndexError, CameraModelError) as err:
            raise RecordError(
                f"{path}: the {topic} message at {t_s:.3f} s is not what its schema "
                f"{CHANNELS[topic]} says ({type(err).__name__}: {err}); {_WRITE_AGAIN}"
            ) from err
    return RecordedRun(
        path,
        read.complete,
        start,
        read.metadata.get(METADATA_NAME, {}),
        calibration,
        tuple(frames),
        {topic: tuple(p) for topic, p in poses.items()},
        tuple(events),
        tuple(commands),
        tuple(serial),
        dict(counts),
        t_s if counts else 0.0,
    )


def summary(path: Path) -> RecordingSummary:
    """The channels, schemas and message counts of an MCAP file, and its duration: from the
    summary section of a complete file (nothing else is read), from every record of one cut
    short.

    Raises:
        RecordError: the file is missing, empty, not MCAP or damaged.
    """
    path = Path(path)
    with _opened(path) as file:
        try:
            if _complete(file):
                file.seek(0)
                found = make_reader(file).get_summary()
                if found is not None and found.statistics is not None:
                    stats = found.statistics
                    counts = dict(stats.channel_message_counts)
                    listed = [(c, found.schemas.get(c.schema_id)) for c in found.channels.values()]
                    span = (stats.message_start_time, stats.message_end_time)
                    return _summary(path, True, listed, counts, span if counts else None)
        except _DAMAGED as err:
            raise _damaged(path, err) from err
    read = _read(path)
    counts = Counter(c.id for c, _ in read.messages)
    times = [m.log_time for _, m in read.messages]
    span = (min(times), max(times)) if times else None
    return _summary(path, read.complete, list(read.channels), dict(counts), span)


def _summary(
    path: Path,
    complete: bool,
    channels: list[tuple[Channel, Schema | None]],
    counts: Mapping[int, int],
    span: tuple[int, int] | None,
) -> RecordingSummary:
    listed = tuple(
        ChannelSummary(
            c.topic,
            "" if s is None else s.name,
            "" if s is None else s.encoding,
            c.message_encoding,
            int(counts.get(c.id, 0)),
        )
        for c, s in sorted(channels, key=lambda cs: cs[0].topic)
    )
    duration = 0.0 if span is None else (span[1] - span[0]) / 1e9
    return RecordingSummary(path, complete, listed, sum(ch.messages for ch in listed), duration)
