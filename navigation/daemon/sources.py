"""Camera sources for the onboard daemon: what ``mailbot serve --camera SRC`` names, opened.

``SRC`` is a V4L2 device (``/dev/video0``, a bare index ``0``, or any character device such as
a ``/dev/v4l/by-id/...`` link), a video file, a folder of images, an ``rtsp://`` or
``http(s)://`` URL, or ``sim`` (the simulator's renderer, handed over as a
:class:`CallableSource`). :func:`parse_source` reads the text; :func:`open_source` opens it as
a :class:`FrameSource` (the shape of ``cv2.VideoCapture``), which a
:class:`~navigation.daemon.camera.Grabber` reads in its own thread::

    spec = parse_source(args.camera)
    source = open_source(spec, model.size, fps=30.0)      # CameraError: named, with a remedy

Files and folders have no clock of their own: they are played at ``fps`` and end (or start
again, with ``loop``); a folder's images are read by the project's one image reader.
"""

import logging
import re
import time
import urllib.parse
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Protocol

import cv2
import numpy as np

from mbase_driver.link import port_holders
from navigation._validate import positive, whole
from navigation.errors import CameraError, UsageError
from navigation.io import read_image
from texture.errors import ImageFileError
from texture.imagefile import IMAGE_SUFFIXES, shown_name

__all__ = [
    "FORMS",
    "CallableSource",
    "FolderSource",
    "FrameSource",
    "SourceSpec",
    "VideoFileSource",
    "folder_images",
    "frame_size",
    "open_source",
    "parse_source",
]

log = logging.getLogger(__name__)

FORMS = (
    "a /dev/videoN device, an index, a video file, a folder of images, an rtsp:// or "
    "http(s):// URL, or sim"
)
"""The forms of ``--camera``, for messages."""

_URL_SCHEMES = ("rtsp", "http", "https")
# FFmpeg's defaults are 30 s to open and no bound on a read: a stream that hangs would hold
# the grabber (and a reconnect) that long
_URL_TIMEOUTS_MS = (5000, 5000)
_DEVICE_REMEDY = (
    "check that it is a camera (`v4l2-ctl --list-devices`), that this user may use it (the "
    "video group: sudo usermod -aG video $USER, then log in again), and that no other "
    "program holds it"
)


class FrameSource(Protocol):
    """What the grabber reads; ``cv2.VideoCapture`` has this shape.

    A source with a true attribute ``finite`` (a file or a folder played at a rate) has an
    end: a failed read ends the grabber there. A failed read from any other source is an
    outage: the grabber releases it and opens the source again.
    """

    def read(self) -> tuple[bool, np.ndarray | None]:
        """The next frame, blocking until it is there: ``(True, image)``, or ``(False, None)``
        when there is none (the end of a file, a device that dropped out)."""

    def release(self) -> None:
        """Close the source (idempotent)."""


@dataclass(frozen=True)
class SourceSpec:
    """What ``--camera`` said, parsed.

    Attributes:
        kind: ``"device"``, ``"file"``, ``"folder"``, ``"url"`` or ``"sim"``.
        target: what is opened: a device path or index, a path, a URL.
        text: as the user wrote it, for messages (a URL's password shown as ``***``).
    """

    kind: str
    target: str | int
    text: str


def parse_source(text: str) -> SourceSpec:
    """The source that ``--camera TEXT`` names.

    Args:
        text: ``/dev/videoN`` (or another character device), an index ``N``, an
            ``rtsp://``, ``http://`` or ``https://`` URL, ``sim``, or an existing folder or
            file.

    Returns:
        Its kind and target; nothing is opened.

    Raises:
        CameraError: a ``/dev/videoN`` that does not exist, or text of none of these forms,
            naming it and the forms.
    """
    if text == "sim":
        return SourceSpec("sim", "sim", text)
    if text.isascii() and text.isdigit():
        return SourceSpec("device", int(text), text)
    scheme, sep, _ = text.partition("://")
    if sep and scheme.lower() in _URL_SCHEMES:
        return SourceSpec("url", text, _without_password(text))
    shown = shown_name(text) if text else '""'
    path = Path(text)
    if re.fullmatch(r"/dev/video\d+", text) and not path.exists():
        raise CameraError(
            f"camera {shown}: no such device; check the cable and `v4l2-ctl --list-devices`, "
            f"or give another --camera: {FORMS}"
        )
    if text and "\0" not in text:  # "" is the current folder; a NUL is no file's name
        if path.is_dir():
            return SourceSpec("folder", text, text)
        if path.is_char_device():
            return SourceSpec("device", text, text)
        if path.is_file():
            return SourceSpec("file", text, text)
    raise CameraError(f"camera {shown}: no such device, file or folder; give {FORMS}")


def open_source(
    spec: SourceSpec, size_px: tuple[int, int], fps: float, *, loop: bool = False
) -> FrameSource:
    """Open what ``spec`` names.

    A device is asked for ``size_px`` at ``fps`` with a buffer of one frame (the newest, not
    the oldest); a URL is opened by FFmpeg, with 5 s bounds on opening and on each read. A
    video file, a folder of images and a single image file are played at ``fps``.

    Args:
        spec: from :func:`parse_source`.
        size_px: the camera model's (width, height).
        fps: frames per second asked of a device; the rate a file or folder is played at.
        loop: a file or folder starts again at its end (else it ends there).

    Returns:
        The open source.

    Raises:
        CameraError: a device, file or URL that OpenCV cannot open, a folder without images,
            or ``sim`` (the daemon makes that one, a :class:`CallableSource`); saying what
            to check.
        UsageError: ``size_px`` or ``fps`` out of range.
    """
    width, height = frame_size(size_px)
    fps = positive(fps, "fps")
    if spec.kind == "device":
        return _open_device(spec, width, height, fps)
    if spec.kind == "url":
        params = [cv2.CAP_PROP_OPEN_TIMEOUT_MSEC, _URL_TIMEOUTS_MS[0]]
        params += [cv2.CAP_PROP_READ_TIMEOUT_MSEC, _URL_TIMEOUTS_MS[1]]
        capture = cv2.VideoCapture(str(spec.target), cv2.CAP_FFMPEG, params)
        if not capture.isOpened():
            raise CameraError(
                f"camera {spec.text}: cannot open the stream; check the address, that the "
                "camera is on the network and streaming (open the URL in a player, e.g. "
                "`ffplay URL`), and the user and password in the URL"
            )
        log.info("camera %s: stream opened", spec.text)
        return capture
    if spec.kind == "folder":
        return FolderSource(folder_images(Path(spec.target)), fps, loop=loop, name=spec.text)
    if spec.kind == "file":
        if Path(spec.target).suffix.lower() in IMAGE_SUFFIXES:
            return FolderSource([Path(spec.target)], fps, loop=loop, name=spec.text)
        return VideoFileSource(Path(spec.target), fps, loop=loop)
    if spec.kind == "sim":
        raise CameraError(
            "camera sim: the simulated camera is the simulator's renderer, which the daemon "
            "hands to the grabber as a CallableSource; open_source does not open it"
        )
    raise CameraError(f"camera {spec.text}: unknown kind {spec.kind!r}; use parse_source")


def folder_images(folder: Path) -> list[Path]:
    """The image files of a folder (suffixes of :data:`texture.imagefile.IMAGE_SUFFIXES`, in
    any case; hidden files and subfolders left out), in name order.

    Raises:
        CameraError: the folder cannot be listed or has no image files.
    """
    try:
        names = sorted(p for p in folder.iterdir() if not p.name.startswith("."))
    except OSError as err:
        raise CameraError(f"camera {shown_name(folder)}: cannot list the folder ({err})") from err
    images = [p for p in names if p.suffix.lower() in IMAGE_SUFFIXES and p.is_file()]
    if not images:
        raise CameraError(
            f"camera {shown_name(folder)}: no images ({', '.join(IMAGE_SUFFIXES)}) in this "
            "folder; give a folder of image files, played in name order"
        )
    return images


class _Pacer:
    """Frames at ``fps`` on a monotonic deadline: each is due one period after the last; a
    reader that fell behind by more than a period starts a new schedule (no burst)."""

    def __init__(self, fps: float) -> None:
        self.period_s = 1.0 / positive(fps, "fps")
        self._due_s: float | None = None

    def wait(self) -> None:
        now = time.monotonic()
        if self._due_s is None or now - self._due_s > self.period_s:
            self._due_s = now
        elif self._due_s > now:
            time.sleep(self._due_s - now)
        self._due_s += self.period_s


class FolderSource:
    """Image files played at ``fps``, each read by :func:`navigation.io.read_image` (BGR).

    Args:
        paths: the image files, in the order played (:func:`folder_images`).
        fps: frames per second.
        loop: start again after the last (else read() then returns ``(False, None)``).
        name: the source in messages.

    Raises:
        CameraError: no paths.
        UsageError: ``fps`` not positive.
    """

    finite = True

    def __init__(
        self, paths: Sequence[Path], fps: float, *, loop: bool = False, name: str = ""
    ) -> None:
        self.paths = tuple(Path(p) for p in paths)
        if not self.paths:
            raise CameraError(f"camera {name}: no image files to play")
        self.name = name or shown_name(self.paths[0].parent)
        self.loop = loop
        self._pacer = _Pacer(fps)
        self._next = 0
        self._released = False

    def read(self) -> tuple[bool, np.ndarray | None]:
        """The next image, when it is due.

        Raises:
            CameraError: an image file that cannot be read (missing, damaged), named.
        """
        if self._next == len(self.paths) and self.loop:
            self._next = 0
        if self._released or self._next == len(self.paths):
            return False, None
        path = self.paths[self._next]
        self._next += 1
        try:
            image = read_image(path, colour="bgr")
        except ImageFileError as err:
            raise CameraError(f"camera {self.name}: {err}") from err
        self._pacer.wait()
        return True, image

    def release(self) -> None:
        self._released = True


class VideoFileSource:
    """A video file that OpenCV decodes, played at ``fps`` (not the file's own rate).

    Args:
        path: the file.
        fps: frames per second.
        loop: start again at the end (else read() then returns ``(False, None)``).

    Raises:
        CameraError: OpenCV cannot open the file as a video, or its name is not UTF-8.
        UsageError: ``fps`` not positive.
    """

    finite = True

    def __init__(self, path: Path, fps: float, *, loop: bool = False) -> None:
        self.path = Path(path)
        self.loop = loop
        self._pacer = _Pacer(fps)
        self._capture = self._open()
        self._frames = 0  # since the last (re)opening

    def _open(self) -> cv2.VideoCapture:
        shown = shown_name(self.path)
        try:
            str(self.path).encode("utf-8")
        except UnicodeEncodeError as err:
            raise CameraError(
                f"camera {shown}: OpenCV takes only UTF-8 file names; rename the file"
            ) from err
        capture = cv2.VideoCapture(str(self.path))
        if not capture.isOpened():
            raise CameraError(
                f"camera {shown}: OpenCV cannot open this file as a video; give a video it "
                "decodes (such as MJPG in .avi or H.264 in .mp4) or a folder of images"
            )
        return capture

    def read(self) -> tuple[bool, np.ndarray | None]:
        """The next frame, when it is due."""
        ok, image = self._capture.read()
        if not ok and self.loop and self._frames > 0:
            self._capture.release()
            self._capture = self._open()
            self._frames = 0
            ok, image = self._capture.read()
        if not ok:
            return False, None
        self._frames += 1
        self._pacer.wait()
        return True, image

    def release(self) -> None:
        self._capture.release()


class CallableSource:
    """Frames from a function (the simulator's renderer), one every ``1 / fps`` s.

    Args:
        render: returns an image: uint8 BGR (H, W, 3) or grey (H, W).
        fps: frames per second.

    Raises:
        UsageError: ``fps`` not positive.
    """

    def __init__(self, render: Callable[[], np.ndarray], fps: float) -> None:
        self.render = render
        self._pacer = _Pacer(fps)
        self._released = False

    def read(self) -> tuple[bool, np.ndarray | None]:
        """The next rendered image, when it is due; what ``render`` raises goes through."""
        if self._released:
            return False, None
        self._pacer.wait()
        return True, self.render()

    def release(self) -> None:
        self._released = True


def _open_device(spec: SourceSpec, width: int, height: int, fps: float) -> cv2.VideoCapture:
    target = spec.target
    path = f"/dev/video{target}" if isinstance(target, int) else str(target)
    capture = cv2.VideoCapture(target, cv2.CAP_V4L2)
    if not capture.isOpened():
        holders = port_holders(path)
        held = f"; held by {', '.join(holders)}" if holders else ""
        raise CameraError(f"camera {spec.text}: V4L2 cannot open {path}{held}; {_DEVICE_REMEDY}")
    for prop, value in (
        (cv2.CAP_PROP_FRAME_WIDTH, width),
        (cv2.CAP_PROP_FRAME_HEIGHT, height),
        (cv2.CAP_PROP_FPS, fps),
        (cv2.CAP_PROP_BUFFERSIZE, 1),
    ):
        if not capture.set(prop, value):
            log.debug("camera %s: the driver did not take property %d = %g", spec.text, prop, value)
    log.info(
        "camera %s: opened, %gx%g at %g fps",
        spec.text,
        capture.get(cv2.CAP_PROP_FRAME_WIDTH),
        capture.get(cv2.CAP_PROP_FRAME_HEIGHT),
        capture.get(cv2.CAP_PROP_FPS),
    )
    return capture


def frame_size(size_px: tuple[int, int]) -> tuple[int, int]:
    if not isinstance(size_px, tuple | list) or len(size_px) != 2:
        raise UsageError(f"size_px = {size_px!r}: give (width, height) in pixels")
    return whole(size_px[0], "width_px", least=1), whole(size_px[1], "height_px", least=1)


def _without_password(url: str) -> str:
    """``url`` with its password, if any, as ``***`` (messages and logs show the rest)."""
    parts = urllib.parse.urlsplit(url)
    if parts.password is None:
        return url
    user = parts.netloc.rpartition("@")[0].partition(":")[0]
    host = parts.netloc.rpartition("@")[2]
    return urllib.parse.urlunsplit(parts._replace(netloc=f"{user}:***@{host}"))
