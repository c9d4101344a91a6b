"""Writing a run's recording (``run.mcap``): :class:`Recording`, whose methods the control loop
calls, and :class:`RecordingLogHandler`, which sends log records to it.

A method of :class:`Recording` only stamps its item with the log time and puts it on a bounded
queue (``put_nowait``: it never blocks); one thread, ``mailbot-record``, encodes the items (the
JPEG with OpenCV, the JSON of :mod:`.schemas`) and writes them with ``mcap``'s writer. A full
queue turns the item away and counts it (:attr:`Recording.dropped`); images have a small bound
of their own (a frame is 0.9 MB until it is encoded), so that they go first and the small
messages' generous bound is left for the small messages.

Times are mission times ``t_s``, seconds since the run's start; a message's log time is
``start_unix_ns + round(t_s * 1e9)``, so a simulated run in virtual time records the same file
every time. The file is chunked (``chunk_size`` bytes before compression, zstd) and every write
goes to the operating system at once: a process killed with ``kill -9`` leaves a file that
:func:`~navigation.record.reader.read_recording` reads up to its last whole chunk (the
summary and footer, written by :meth:`Recording.close`, are missing).

::

    with Recording.open(folder / "run.mcap", start_unix_ns=time.time_ns()) as rec:
        rec.calibration(camera_model)
        rec.pose("/estimate", t_s, pose)
        rec.image(t_s, frame, seq)
    rec.written, rec.dropped     # {"/estimate": 1, ...}, {} : per topic
"""

import contextlib
import io
import json
import logging
import math
import queue
import threading
import time
from collections import Counter
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from types import TracebackType
from typing import Any

import cv2
import numpy as np
from mcap.writer import LIBRARY_IDENTIFIER, CompressionType, Writer

from mbase_driver import IrState
from navigation._validate import is_number, whole
from navigation.errors import RecordError, UsageError
from navigation.geometry import Pose
from navigation.record.schemas import (
    CHANNELS,
    MESSAGE_ENCODING,
    POSE_TOPICS,
    SCHEMA_ENCODING,
    battery_json,
    camera_calibration,
    compressed_image,
    frame_transform,
    image_annotations,
    ir_json,
    log_json,
    mission_event,
    nanoseconds,
    pose_in_frame,
    schema_data,
    serial_json,
    velocity_command,
)
from vision.camera import CameraModel

__all__ = ["DEFAULT_CHUNK_SIZE", "METADATA_NAME", "Recording", "RecordingLogHandler"]

log = logging.getLogger(__name__)

DEFAULT_CHUNK_SIZE = 256 * 1024
"""Bytes of messages (before compression) in a chunk: a handful of frames, or half a minute
of the small messages; what a process killed at the wrong moment loses at most."""

METADATA_NAME = "mailbot"
"""The name of the recording's metadata record (``start_unix_ns`` and the caller's keys)."""

_DIRECTIONS = {">": ">", "<": "<", b">": ">", b"<": "<"}
_STOP = object()  # the queue's last item: drained, close the file


@dataclass(frozen=True)
class _Item:
    """A message to write: its topic, log time and MCAP sequence, and how to encode it
    (``encode(log_time_ns, *args)`` -> the JSON object), done in the writer's thread."""

    topic: str
    log_time_ns: int
    sequence: int
    encode: Callable[..., dict]
    args: tuple
    image: bool = False


FRAME_FORMATS = ("png", "jpeg")


def _image_message(stamp_ns: int, image: np.ndarray, form: str, quality: int, seq: int) -> dict:
    """The ``foxglove.CompressedImage`` of a frame, encoded here: PNG (lossless) or JPEG.

    Raises:
        RecordError: an array OpenCV cannot encode.
    """
    if (
        not isinstance(image, np.ndarray)
        or image.dtype != np.uint8
        or not (image.ndim == 2 or (image.ndim == 3 and image.shape[2] in (1, 3)))
    ):
        what = f"a {image.dtype} array of shape {image.shape}" if hasattr(image, "shape") else image
        raise RecordError(
            f"frame {seq}: {what!s} is no image to record; give uint8 BGR (H, W, 3) or grey (H, W)"
        )
    if form == "png":  # level 1: the fastest of zlib's, a third larger than its best
        ok, data = cv2.imencode(".png", image, [cv2.IMWRITE_PNG_COMPRESSION, 1])
    else:
        ok, data = cv2.imencode(".jpg", image, [cv2.IMWRITE_JPEG_QUALITY, quality])
    if not ok:
        raise RecordError(f"frame {seq}: OpenCV could not encode it as {form.upper()}")
    return compressed_image(stamp_ns, data.tobytes(), form)


def _ir_message(stamp_ns: int, state: IrState) -> dict:
    return ir_json(
        stamp_ns, state.stamp_s, state.analog_v, state.analog_obstacle, state.digital_obstacle
    )


class _Unbuffered:
    """The file as ``mcap``'s writer sees it: every write goes to the operating system at once.

    The writer writes whole records only (the header, a chunk and its message indexes, the
    summary), so a process killed at any moment leaves every chunk written before in the
    file; a Python buffer would keep the last ones back. (``mcap`` wraps a raw file in a
    buffer of its own, so the raw file is kept inside this object.)
    """

    def __init__(self, path: Path) -> None:
        self._raw = io.FileIO(path, "w")

    def write(self, data: bytes) -> int:
        view = memoryview(data)
        while view:
            view = view[self._raw.write(view) :]
        return len(data)

    def tell(self) -> int:
        return self._raw.tell()

    def close(self) -> None:
        self._raw.close()


class Recording:
    """A recording being written, ``run.mcap``: methods for each channel that return at once,
    and the thread ``mailbot-record`` that writes.

    Each method takes the mission time ``t_s`` (seconds since the run's start) and puts the
    message on the queue; arrays and mappings handed over must not be changed afterwards
    (they are encoded later, in the writer's thread). A message the queue has no room for is
    dropped and counted per topic (:attr:`dropped`).

    Args:
        path: the file to write (replaced if it exists).
        start_unix_ns: the run's start, ns since the Unix epoch: a message's log time is
            ``start_unix_ns + round(t_s * 1e9)``.
        metadata: more keys for the recording's metadata record (``"mailbot"``), e.g. the
            recipient or the scenario's seed.
        queue_size: messages waiting at most (small ones: be generous).
        image_queue_size: frames waiting at most (each an uncompressed image until encoded).
        chunk_size: bytes of messages in a chunk, before compression.
        frames: how frames are stored: "png", lossless (what the mission saw, to the pixel:
            ``mailbot replay`` then agrees exactly; about 0.4 MB a frame), or "jpeg" (about
            ten times smaller; replayed decisions may then differ by the compression).
        jpeg_quality: OpenCV's JPEG quality, 1 to 100.

    Raises:
        UsageError: a size, time or quality out of range.
        RecordError: the file cannot be created.
    """

    def __init__(
        self,
        path: Path,
        *,
        start_unix_ns: int,
        metadata: Mapping[str, str] | None = None,
        queue_size: int = 10_000,
        image_queue_size: int = 16,
        chunk_size: int = DEFAULT_CHUNK_SIZE,
        frames: str = "png",
        jpeg_quality: int = 90,
    ) -> None:
        self.path = Path(path)
        self.start_unix_ns = whole(start_unix_ns, "start_unix_ns")
        queue_size = whole(queue_size, "queue_size", 1)
        image_queue_size = whole(image_queue_size, "image_queue_size", 1)
        chunk_size = whole(chunk_size, "chunk_size", 1)
        self.jpeg_quality = whole(jpeg_quality, "jpeg_quality", 1)
        if self.jpeg_quality > 100:
            raise UsageError(f"jpeg_quality = {jpeg_quality}: use 1 to 100")
        if frames not in FRAME_FORMATS:
            raise UsageError(f"frames = {frames!r}: use one of {', '.join(FRAME_FORMATS)}")
        self.frames = frames
        meta = {"start_unix_ns": str(self.start_unix_ns), **dict(metadata or {})}
        try:
            self._file = _Unbuffered(self.path)
        except OSError as err:
            raise RecordError(
                f"{self.path}: cannot create the recording ({err.strerror}); check that its "
                "folder exists and is writable, or give another path"
            ) from err
        try:
            self._writer = Writer(
                self._file, chunk_size=chunk_size, compression=CompressionType.ZSTD
            )
            self._writer.start(library=f"mailbot; {LIBRARY_IDENTIFIER}")
            self._writer.add_metadata(METADATA_NAME, meta)
        except OSError as err:
            self._file.close()
            raise RecordError(
                f"{self.path}: cannot write the recording ({err.strerror}); check the disk"
            ) from err
        self._queue: queue.Queue = queue.Queue(maxsize=queue_size)
        self._images = threading.BoundedSemaphore(image_queue_size)
        self._lock = threading.Lock()
        self._dropped: Counter[str] = Counter()
        self._written: Counter[str] = Counter()
        self._closed = False
        self._error: BaseException | None = None
        self._channels: dict[str, int] = {}
        self._schemas: dict[str, int] = {}
        self.thread = threading.Thread(target=self._run, name="mailbot-record", daemon=True)

    @classmethod
    def open(cls, path: Path, *, start_unix_ns: int, **options: Any) -> "Recording":
        """A recording of ``path``, its thread started (``options``: the constructor's)."""
        return cls(path, start_unix_ns=start_unix_ns, **options).start()

    def start(self) -> "Recording":
        """Start the writer's thread (once; again does nothing)."""
        with self._lock:
            if self.thread.ident is None:  # never started
                self.thread.start()
        return self

    def __enter__(self) -> "Recording":
        return self.start()

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()

    # --- what was written ------------------------------------------------------------------

    @property
    def dropped(self) -> dict[str, int]:
        """Messages left out, per topic: turned away by a full queue (or after :meth:`close`),
        or that could not be encoded."""
        with self._lock:
            return dict(self._dropped)

    @property
    def written(self) -> dict[str, int]:
        """Messages written to the file, per topic."""
        with self._lock:
            return dict(self._written)

    @property
    def error(self) -> BaseException | None:
        """The first error of the writer's thread, or None."""
        return self._error

    # --- the channels (from any thread; none blocks) -------------------------------------------

    def image(self, t_s: float, image: np.ndarray, seq: int) -> None:
        """A camera frame on ``/camera/image``, encoded in the writer's thread.

        Args:
            t_s: mission time it was taken, s.
            image: uint8 BGR (H, W, 3) or grey (H, W); not changed afterwards by the caller.
            seq: the frame's sequence number (the MCAP message's ``sequence``).
        """
        args = (image, self.frames, self.jpeg_quality, seq)
        self._put("/camera/image", t_s, _image_message, args, seq, True)

    def calibration(self, camera: CameraModel, t_s: float = 0.0) -> None:
        """The camera model on ``/camera/calibration`` (plumb_bob, K, R identity, P)."""
        self._put("/camera/calibration", t_s, camera_calibration, (camera,))

    def pose(self, topic: str, t_s: float, pose: Pose) -> None:
        """A planar pose in the map frame on ``topic``: ``/odom``, ``/estimate`` or ``/truth``.

        Raises:
            UsageError: another topic.
        """
        if topic not in POSE_TOPICS:
            raise UsageError(f"pose topic {topic!r}: use one of {', '.join(POSE_TOPICS)}")
        self._put(topic, t_s, pose_in_frame, (pose,))

    def transform(self, t_s: float, parent: str, child: str, transform: Pose | np.ndarray) -> None:
        """The pose of frame ``child`` in ``parent`` on ``/tf``: a planar :class:`Pose`, or a
        rigid 4 x 4 ``T_parent_child``."""
        self._put("/tf", t_s, frame_transform, (parent, child, transform))

    def annotations(
        self,
        t_s: float,
        seq: int,
        *,
        segments: Sequence[Sequence[float]] = (),
        quad: Sequence[Sequence[float]] | None = None,
        text: str | None = None,
    ) -> None:
        """What vision found in frame ``seq`` on ``/perception``, stamped like the frame.

        Args:
            t_s: the frame's mission time, s (the same as its :meth:`image`'s).
            seq: the frame's sequence number.
            segments: door edges (x0, y0, x1, y1), pixels of the image as taken.
            quad: the plate's corners (x, y) TL, TR, BR, BL, or None.
            text: what was read, or None.
        """
        self._put("/perception", t_s, image_annotations, (segments, quad, text), seq)

    def cmd_vel(self, t_s: float, v_m_s: float, w_rad_s: float) -> None:
        """The velocity commanded, on ``/cmd_vel``."""
        self._put("/cmd_vel", t_s, velocity_command, (v_m_s, w_rad_s))

    def ir(self, t_s: float, state: IrState) -> None:
        """The IR sensors' report, on ``/ir``."""
        self._put("/ir", t_s, _ir_message, (state,))

    def battery(self, t_s: float, volts: float) -> None:
        """The battery's voltage, on ``/battery``."""
        self._put("/battery", t_s, battery_json, (volts,))

    def mission(self, t_s: float, kind: str, data: Mapping, seq: int | None = None) -> None:
        """A mission event on ``/mission``.

        Args:
            t_s: mission time, s.
            kind: "transition", "look", "read", "centred", "arrival", "handover", "outcome".
            data: its fields, plain JSON types (finite numbers: JSON has no NaN).
            seq: the frame it belongs to, or None.
        """
        self._put("/mission", t_s, mission_event, (kind, data, seq), 0 if seq is None else seq)

    def log(
        self, t_s: float, levelno: int, name: str, message: str, file: str = "", line: int = 0
    ) -> None:
        """A log record on ``/log`` (``levelno`` as :mod:`logging`'s)."""
        self._put("/log", t_s, log_json, (levelno, name, message, file, line))

    def serial(self, t_s: float, direction: str | bytes, data: bytes) -> None:
        """Bytes of the base's link on ``/serial``.

        Args:
            t_s: mission time they crossed, s.
            direction: ">" host to board, "<" board to host (or ``mbase_driver.capture``'s
                ``TO_BOARD``, ``TO_HOST``).
            data: the bytes.

        Raises:
            UsageError: another direction.
        """
        way = _DIRECTIONS.get(direction)
        if way is None:
            raise UsageError(f"serial direction {direction!r}: use '>' (to the board) or '<'")
        self._put("/serial", t_s, serial_json, (way, bytes(data)))

    def _put(
        self,
        topic: str,
        t_s: float,
        encode: Callable[..., dict],
        args: tuple,
        sequence: int = 0,
        image: bool = False,
    ) -> None:
        """Queue a message, or count it dropped; never blocks.

        Raises:
            UsageError: ``t_s`` is not a finite number, or lies before the Unix epoch.
        """
        if not (is_number(t_s) and math.isfinite(t_s)):
            raise UsageError(
                f"{topic}: mission time t_s = {t_s!r}: give finite seconds since the run's start"
            )
        stamp = nanoseconds(self.start_unix_ns, t_s)
        if stamp < 0:
            raise UsageError(
                f"{topic}: mission time t_s = {t_s} s lies before the Unix epoch (the run "
                f"started at {self.start_unix_ns} ns): give a later time, or a later start"
            )
        item = _Item(topic, stamp, sequence, encode, args, image)
        if image and not self._images.acquire(blocking=False):
            self._drop(topic)
            return
        with self._lock:
            if not self._closed:
                try:
                    self._queue.put_nowait(item)
                    return
                except queue.Full:
                    pass
            self._dropped[topic] += 1
        if image:
            self._images.release()

    def _drop(self, topic: str) -> None:
        with self._lock:
            self._dropped[topic] += 1

    # --- the writer's thread -----------------------------------------------------------------

    def _run(self) -> None:
        writing = True  # until the file cannot be written
        try:
            while (item := self._queue.get()) is not _STOP:
                try:
                    if writing:
                        writing = self._write(item)
                    else:
                        self._drop(item.topic)
                finally:
                    if item.image:
                        self._images.release()
            if writing:
                self._writer.finish()
        except BaseException as err:  # kept, and raised by close()
            self._failed(err, "cannot be written")
        finally:
            try:
                self._file.close()
            except OSError as err:
                self._failed(err, "cannot be closed")

    def _write(self, item: _Item) -> bool:
        """Encode and write one message; False once the file cannot be written."""
        try:
            message = item.encode(item.log_time_ns, *item.args)
            data = json.dumps(message, separators=(",", ":"), allow_nan=False).encode()
        except Exception as err:  # this message cannot be encoded: it is left out, not the rest
            self._drop(item.topic)
            self._failed(err, f"left out a {item.topic} message")
            return True
        try:
            channel = self._channel(item.topic)
            self._writer.add_message(
                channel, item.log_time_ns, data, item.log_time_ns, item.sequence
            )
        except Exception as err:  # the file cannot be written: nothing more can be
            self._drop(item.topic)
            self._failed(err, "cannot be written")
            return False
        with self._lock:
            self._written[item.topic] += 1
        return True

    def _channel(self, topic: str) -> int:
        """The channel of ``topic``, registered with its schema on first use."""
        channel = self._channels.get(topic)
        if channel is None:
            name = CHANNELS[topic]
            schema = self._schemas.get(name)
            if schema is None:
                schema = self._writer.register_schema(name, SCHEMA_ENCODING, schema_data(name))
                self._schemas[name] = schema
            channel = self._writer.register_channel(topic, MESSAGE_ENCODING, schema)
            self._channels[topic] = channel
        return channel

    def _failed(self, err: BaseException, what: str) -> None:
        """Keep the first error; log each."""
        if self._error is None:
            self._error = err
        log.error("recording %s: %s: %s", self.path, what, err)

    # --- the end ------------------------------------------------------------------------

    def close(self, timeout_s: float = 10.0) -> None:
        """Write what is queued, then the summary and footer, and close the file; again does
        nothing. Messages given after this are dropped.

        Args:
            timeout_s: the longest wait for the queue to drain and the file to close, s.

        Raises:
            RecordError: the writer failed (the first error, chained), or did not finish in
                ``timeout_s`` (the file then ends at its last whole chunk).
        """
        with self._lock:
            if self._closed:
                return
            self._closed = True
        self.start()
        deadline = time.monotonic() + timeout_s
        with contextlib.suppress(queue.Full):  # a writer stuck this long is reported below
            self._queue.put(_STOP, timeout=max(0.0, deadline - time.monotonic()))
        self.thread.join(max(0.0, deadline - time.monotonic()))
        dropped = self.dropped
        if dropped:
            counts = ", ".join(f"{t} {n}" for t, n in sorted(dropped.items()))
            log.warning("recording %s: messages left out: %s", self.path, counts)
        if self.thread.is_alive():
            raise RecordError(
                f"{self.path}: the recording did not finish within {timeout_s:g} s "
                f"({self._queue.qsize()} messages still queued); the file is readable up to its "
                "last whole chunk: give close() more time, or record fewer frames"
            )
        if self._error is not None:
            raise RecordError(
                f"{self.path}: the recording failed: {self._error}; what was written before is "
                "readable (read_recording)"
            ) from self._error


class RecordingLogHandler(logging.Handler):
    """Sends log records to a recording's ``/log``, never blocking.

    Records logged by the recording's own thread are left out (they would queue behind
    themselves, and a failing writer would log about every record), and so are records
    logged while this handler is sending one (no recursion).

    Args:
        recording: where the records go.
        now_s: the mission time now, s; by default the record's wall-clock time since the
            recording's ``start_unix_ns`` (give the mission's clock in virtual time).
        level: the lowest level sent.
    """

    def __init__(
        self,
        recording: Recording,
        now_s: Callable[[], float] | None = None,
        level: int = logging.INFO,
    ) -> None:
        super().__init__(level)
        self.recording = recording
        self.now_s = now_s
        self._sending = threading.local()

    def emit(self, record: logging.LogRecord) -> None:
        if threading.current_thread() is self.recording.thread:
            return
        if getattr(self._sending, "busy", False):
            return
        self._sending.busy = True
        try:
            if self.now_s is not None:
                t_s = self.now_s()
            else:
                t_s = (record.created * 1e9 - self.recording.start_unix_ns) / 1e9
            self.recording.log(
                t_s,
                record.levelno,
                record.name,
                self.format(record),
                record.pathname,
                record.lineno,
            )
        except Exception:
            self.handleError(record)
        finally:
            self._sending.busy = False
