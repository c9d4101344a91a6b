"""The thread that keeps the camera's newest frame, for the onboard daemon.

A :class:`Grabber` reads a :class:`~navigation.daemon.sources.FrameSource` (what
``mailbot serve --camera SRC`` names, opened by :mod:`navigation.daemon.sources`) in its own
thread and keeps only the newest :class:`Frame`, so that the mission never blocks on I/O and
never acts on a stale frame::

    spec = parse_source(args.camera)
    grabber = Grabber(lambda: open_source(spec, model.size, fps=30.0), model.size, name=spec.text)
    with grabber:                          # starts the thread "mailbot-camera"
        grabber.first(timeout_s=5.0)       # CameraError: no frame, a wrong size, ...
        run_mission(camera=grabber)        # grabber() -> the newest image, at most 1 s old

    sim = Grabber(lambda: CallableSource(render, fps=10.0), model.size, name="sim")

Files and folders have no clock of their own: they are played at ``fps`` and end (or start
again, with ``loop``). A device or a URL that stops delivering is released and opened again,
waiting ``reconnect_min_s`` and twice as long after every failed attempt, up to
``reconnect_max_s``, with one warning per outage. Every frame is BGR uint8 of the camera
model's size, read-only (it is shared between threads): a grey frame is expanded, a frame of
another size stops the grabber with a :class:`~navigation.errors.CameraError` that
:meth:`Grabber.first` and :meth:`Grabber.newest` raise, as they raise any error of the thread.
"""

import collections
import logging
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from types import TracebackType

import cv2
import numpy as np

from navigation._validate import positive
from navigation.daemon.sources import FrameSource, frame_size
from navigation.errors import CameraError, UsageError

__all__ = ["CameraStats", "Frame", "Grabber"]

log = logging.getLogger(__name__)

_FPS_WINDOW_S = 2.0


@dataclass(frozen=True, eq=False)
class Frame:
    """One frame as the grabber took it.

    Attributes:
        image: uint8 BGR (H, W, 3), the camera model's size; read-only.
        stamp_s: ``time.monotonic()`` when it was grabbed.
        index: 0, 1, ...: frames grabbed since the grabber started (across reconnects).
    """

    image: np.ndarray
    stamp_s: float
    index: int


@dataclass(frozen=True)
class CameraStats:
    """How the grabber is doing.

    Attributes:
        frames: frames grabbed since it started.
        fps: frames per second over the last 2 s: the intervals between the frames
            grabbed in them, over the time from the first of those to now (0 with fewer
            than two).
        age_s: seconds since the newest frame was grabbed; None before the first.
        reconnects: times the source was opened again after it failed.
        last_error: the last error seen (an outage, a failed reconnect, the error that
            stopped the grabber); "" when none.
    """

    frames: int
    fps: float
    age_s: float | None
    reconnects: int
    last_error: str


class Grabber:
    """Thread "mailbot-camera": reads its source continuously and keeps only the newest
    :class:`Frame`.

    The source is opened in the thread; an error opening it the first time, a frame of
    another size than ``size_px`` or of another type than uint8 grey or BGR, and any
    exception of the source stop the grabber, and :meth:`first` and :meth:`newest` raise it
    from then on. A live source whose read fails is opened again (see the module's
    docstring); a finite one (a file, a folder) ends the grabber, and its last frame goes
    stale.

    Args:
        open_: opens the source (again on every reconnect), e.g. a :func:`open_source` call.
        size_px: the camera model's (width, height).
        name: the source in messages and logs, e.g. :attr:`SourceSpec.text`.
        reconnect_min_s: the wait before the first reconnect of an outage.
        reconnect_max_s: the longest wait between reconnects (each wait doubles).
        max_age_s: the oldest frame that calling the grabber returns.

    Raises:
        UsageError: a size or time out of range.
    """

    def __init__(
        self,
        open_: Callable[[], FrameSource],
        size_px: tuple[int, int],
        *,
        name: str,
        reconnect_min_s: float = 0.2,
        reconnect_max_s: float = 3.0,
        max_age_s: float = 1.0,
    ) -> None:
        self.size_px = frame_size(size_px)
        self.name = name
        self.reconnect_min_s = positive(reconnect_min_s, "reconnect_min_s")
        self.reconnect_max_s = positive(reconnect_max_s, "reconnect_max_s")
        if self.reconnect_max_s < self.reconnect_min_s:
            raise UsageError(
                f"reconnect_max_s = {reconnect_max_s} is below reconnect_min_s = "
                f"{reconnect_min_s}: give a longest wait at least as long as the first"
            )
        self.max_age_s = positive(max_age_s, "max_age_s")
        self._open = open_
        self._cond = threading.Condition()
        self._stopping = threading.Event()
        self._thread: threading.Thread | None = None
        # under _cond: what the thread found
        self._frame: Frame | None = None
        self._stamps: collections.deque[float] = collections.deque()
        self._reconnects = 0
        self._last_error = ""
        self._failure: BaseException | None = None
        self._failure_text = ""
        self._ended = ""  # why a finite source ended
        self._outage_s: float | None = None  # since when it reconnects
        self._outage_why = ""
        self._done = False
        # the thread's own: the next wait before a reconnect, reset by a frame
        self._delay_s = self.reconnect_min_s

    # --- the thread ------------------------------------------------------------------------

    def start(self) -> "Grabber":
        """Start the thread (again: nothing). Returns the grabber.

        Raises:
            UsageError: the grabber was stopped (make a new one).
        """
        with self._cond:
            if self._stopping.is_set():
                raise UsageError(f"camera {self.name}: a stopped grabber cannot start again")
            if self._thread is not None:
                return self
            self._thread = threading.Thread(target=self._run, name="mailbot-camera", daemon=True)
        self._thread.start()
        return self

    def stop(self, timeout_s: float = 2.0) -> None:
        """Stop the thread and wait for it at most ``timeout_s`` (idempotent); the source is
        released by the thread after its read in progress. A thread still in a read at the
        deadline is logged as a warning and left to end by itself."""
        self._stopping.set()
        with self._cond:
            self._cond.notify_all()
        thread = self._thread
        if thread is not None and thread is not threading.current_thread():
            thread.join(max(0.0, timeout_s))
            if thread.is_alive():
                log.warning(
                    "camera %s: the grabber did not stop within %g s (a read is blocked)",
                    self.name,
                    timeout_s,
                )

    def __enter__(self) -> "Grabber":
        return self.start()

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.stop()

    def _run(self) -> None:
        source: FrameSource | None = None
        try:
            source = self._open()
            log.info("camera %s: opened", self.name)
            while not self._stopping.is_set():
                ok, image = source.read()
                if self._stopping.is_set():
                    break
                if ok and image is not None:
                    self._take(image)
                    continue
                if getattr(source, "finite", False):
                    self._end()
                    break
                self._outage("the source delivered no frame (read failed)")
                _release(source, self.name)
                source = self._reconnect()
                if source is None:
                    break
        except BaseException as err:  # reported by first() and newest(), never lost
            self._fail(err)
        finally:
            if source is not None:
                _release(source, self.name)
            with self._cond:
                self._done = True
                self._cond.notify_all()

    def _take(self, image: np.ndarray) -> None:
        """Check and publish one frame."""
        bgr = self._bgr(image)
        now = time.monotonic()
        bgr.setflags(write=False)
        with self._cond:
            index = 0 if self._frame is None else self._frame.index + 1
            self._frame = Frame(bgr, now, index)
            self._stamps.append(now)
            while self._stamps[0] < now - _FPS_WINDOW_S:
                self._stamps.popleft()
            outage_s, self._outage_s = self._outage_s, None
            reconnects = self._reconnects
            self._cond.notify_all()
        if outage_s is not None:
            self._delay_s = self.reconnect_min_s
            log.info(
                "camera %s: frames again after %.1f s (%d reconnects in all)",
                self.name,
                now - outage_s,
                reconnects,
            )

    def _bgr(self, image: np.ndarray) -> np.ndarray:
        """The grabber's own BGR copy of a frame, checked."""
        shape = getattr(image, "shape", None)
        if getattr(image, "dtype", None) != np.uint8 or not (
            len(shape) == 2 or (len(shape) == 3 and shape[2] in (1, 3, 4))
        ):
            raise CameraError(
                f"camera {self.name} delivers {getattr(image, 'dtype', type(image).__name__)} "
                f"frames of shape {shape}; a frame must be uint8 grey (H, W) or BGR (H, W, 3)"
            )
        got = (shape[1], shape[0])
        if got != self.size_px:
            w, h = self.size_px
            raise CameraError(
                f"camera {self.name} delivers {got[0]}x{got[1]} frames, the camera model is "
                f"{w}x{h}: give the --camera-model of this camera (mailbot calibrate), or set "
                f"the camera to {w}x{h}"
            )
        if len(shape) == 2 or shape[2] == 1:
            return cv2.cvtColor(image, cv2.COLOR_GRAY2BGR)
        if shape[2] == 4:
            return cv2.cvtColor(image, cv2.COLOR_BGRA2BGR)
        return image.copy()

    def _end(self) -> None:
        with self._cond:
            n = 0 if self._frame is None else self._frame.index + 1
            self._ended = f"the source ended after {n} frames"
            self._cond.notify_all()
        log.info("camera %s: %s", self.name, self._ended)

    def _outage(self, why: str) -> None:
        """Note a failed read: the first of an outage is logged."""
        with self._cond:
            first = self._outage_s is None
            if first:
                self._outage_s = time.monotonic()
            self._outage_why = why
            self._last_error = f"camera {self.name}: {why}"
            self._cond.notify_all()
        if first:
            log.warning(
                "camera %s: %s; reconnecting, every %g s up to every %g s",
                self.name,
                why,
                self.reconnect_min_s,
                self.reconnect_max_s,
            )

    def _reconnect(self) -> FrameSource | None:
        """The source opened again, waiting between attempts; None when stopped meanwhile.
        Each wait of an outage is twice the last (one that opens but does not read counts
        too), up to ``reconnect_max_s``."""
        while not self._stopping.wait(self._delay_s):
            self._delay_s = min(2 * self._delay_s, self.reconnect_max_s)
            try:
                source = self._open()
            except OSError as err:  # CameraError from open_source: not there (yet)
                text = str(err)
                with self._cond:
                    self._last_error = text
                    self._outage_why = text.removeprefix(f"camera {self.name}: ")
                log.debug("camera %s: reconnect failed: %s", self.name, err)
                continue
            with self._cond:
                self._reconnects += 1
            log.debug("camera %s: opened again", self.name)
            return source
        return None

    def _fail(self, err: BaseException) -> None:
        if isinstance(err, CameraError):
            text = str(err)
            log.error("%s", text)
        else:
            text = f"camera {self.name}: the grabber failed: {type(err).__name__}: {err}"
            log.error("%s", text, exc_info=err)
        with self._cond:
            # without its traceback: its frames hold this grabber
            self._failure = err.with_traceback(None)
            self._failure_text = text
            self._last_error = text
            self._cond.notify_all()

    # --- for the mission -------------------------------------------------------------------

    def first(self, timeout_s: float) -> Frame:
        """Wait for a frame: the newest, once there is one.

        Args:
            timeout_s: the longest wait.

        Raises:
            CameraError: no frame within ``timeout_s``, the source ended or the grabber
                stopped before its first frame, or the error that stopped it.
        """
        timeout_s = positive(timeout_s, "timeout_s")
        with self._cond:
            if self._thread is None:
                raise CameraError(f"camera {self.name}: no frame{self._why()}")
            self._cond.wait_for(
                lambda: self._frame or self._failure or self._done or self._stopping.is_set(),
                timeout_s,
            )
            self._raise_failure()
            if self._frame is not None:
                return self._frame
            raise CameraError(f"camera {self.name}: no frame within {timeout_s:g} s{self._why()}")

    def newest(self, max_age_s: float) -> Frame:
        """The newest frame, without waiting.

        Args:
            max_age_s: the oldest frame returned, in seconds.

        Raises:
            CameraError: no frame yet, the newest is older than ``max_age_s`` (the source
                ended, reconnects, or is slow), or the error that stopped the grabber.
        """
        max_age_s = positive(max_age_s, "max_age_s", infinite_ok=True)
        with self._cond:
            self._raise_failure()
            frame = self._frame
            if frame is None:
                raise CameraError(f"camera {self.name}: no frame yet{self._why()}")
            age_s = time.monotonic() - frame.stamp_s
            if age_s > max_age_s:
                raise CameraError(f"camera {self.name}: no frame for {age_s:.1f} s{self._why()}")
            return frame

    def __call__(self) -> np.ndarray:
        """The newest image, at most ``max_age_s`` old: uint8 BGR (H, W, 3), read-only.

        Raises:
            CameraError: as :meth:`newest`.
        """
        return self.newest(self.max_age_s).image

    def stats(self) -> CameraStats:
        """Frames, rate, age, reconnects and the last error, now."""
        now = time.monotonic()
        with self._cond:
            frame = self._frame
            recent = [s for s in self._stamps if s >= now - _FPS_WINDOW_S]
            # the intervals between them over the time since the first: a source that
            # stalls decays to 0 within the window
            fps = (len(recent) - 1) / (now - recent[0]) if len(recent) > 1 else 0.0
            return CameraStats(
                frames=0 if frame is None else frame.index + 1,
                fps=fps,
                age_s=None if frame is None else now - frame.stamp_s,
                reconnects=self._reconnects,
                last_error=self._last_error,
            )

    def _raise_failure(self) -> None:
        """Raise the error that stopped the thread, if one did (under _cond)."""
        if self._failure is not None:
            raise CameraError(self._failure_text) from self._failure

    def _why(self) -> str:
        """Why there is no fresh frame, for a message (under _cond)."""
        if self._thread is None:
            return ": the grabber is not started"
        if self._ended:
            return f": {self._ended}"
        if self._stopping.is_set() or self._done:
            return ": the grabber is stopped"
        if self._outage_s is not None:
            since_s = time.monotonic() - self._outage_s
            return f": reconnecting for {since_s:.1f} s ({self._outage_why})"
        return "; check that the camera is connected and streaming"


def _release(source: FrameSource, name: str) -> None:
    try:
        source.release()
    except Exception:  # the source is given up either way
        log.warning("camera %s: releasing the source failed", name, exc_info=True)
