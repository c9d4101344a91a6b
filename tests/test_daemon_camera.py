"""Camera sources and the grabber thread: real OpenCV on real files (PNGs written with
cv2.imwrite, an MJPG video written with cv2.VideoWriter), a real HTTP stream, real devices
where one can be had (a pty, a missing /dev/videoN), and sources of this file's own that
fail as a camera does (the grabber under test is the production grabber)."""

import contextlib
import functools
import http.server
import logging
import math
import os
import socket
import subprocess
import threading
import time
from pathlib import Path

import cv2
import numpy as np
import pytest
from waiting import wait_until

from navigation.daemon.camera import CameraStats, Frame, Grabber
from navigation.daemon.sources import (
    CallableSource,
    FolderSource,
    SourceSpec,
    open_source,
    parse_source,
)
from navigation.errors import CameraError, UsageError

W, H = 64, 48
SIZE = (W, H)
LOGGER = "navigation.daemon.camera"


def colour(i: int) -> tuple[int, int, int]:
    """The BGR colour that encodes frame ``i`` (its three channels all differ)."""
    return (20 * i % 256, 255 - 20 * i % 256, (7 * i + 3) % 256)


def picture(i: int) -> np.ndarray:
    return np.full((H, W, 3), colour(i), np.uint8)


def write_pngs(folder: Path, n: int, grey: bool = False, size=SIZE) -> list[np.ndarray]:
    """``frame_00.png`` ... in name order, written last first (so that the files' order on
    disk is not the order played). The images written, in name order."""
    folder.mkdir(exist_ok=True)
    images = []
    for i in range(n):
        image = np.full((size[1], size[0], 3), colour(i), np.uint8)
        images.append(image[:, :, 0].copy() if grey else image)
    for i in reversed(range(n)):
        assert cv2.imwrite(str(folder / f"frame_{i:02d}.png"), images[i])
    return images


def write_video(path: Path, n: int) -> list[np.ndarray]:
    """An MJPG .avi of ``n`` frames; the frames written."""
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), 10.0, SIZE)
    assert writer.isOpened()
    frames = [picture(i) for i in range(n)]
    for frame in frames:
        writer.write(frame)
    writer.release()
    return frames


def grabber_of(spec_text: str, fps: float = 100.0, loop: bool = False, **kw) -> Grabber:
    spec = parse_source(spec_text)
    return Grabber(lambda: open_source(spec, SIZE, fps, loop=loop), SIZE, name=spec.text, **kw)


def observe(grabber: Grabber, until, timeout_s: float = 10.0) -> list[Frame]:
    """The distinct frames seen by polling ``newest`` until ``until(stats)``, in the order
    seen."""
    seen: dict[int, Frame] = {}

    def look() -> bool:
        with contextlib.suppress(CameraError):
            frame = grabber.newest(math.inf)
            seen.setdefault(frame.index, frame)
        return until(grabber.stats())

    wait_until(look, timeout_s, what="frames from the grabber")
    look()
    return list(seen.values())


def ended(stats: CameraStats, n: int) -> bool:
    return stats.frames == n and stats.age_s is not None and stats.age_s > 0.05


def new_threads(before: set[threading.Thread]) -> list[threading.Thread]:
    return [t for t in threading.enumerate() if t not in before]


# --- parse_source ------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("text", "kind", "target"),
    [
        ("sim", "sim", "sim"),
        ("0", "device", 0),
        ("3", "device", 3),
        ("rtsp://10.0.0.7:554/stream1", "url", "rtsp://10.0.0.7:554/stream1"),
        ("http://cam.local/video.mjpg", "url", "http://cam.local/video.mjpg"),
        ("HTTPS://cam.local/live", "url", "HTTPS://cam.local/live"),
    ],
)
def test_parse_source_reads_the_forms_that_need_nothing_on_disk(text, kind, target):
    assert parse_source(text) == SourceSpec(kind, target, text)


def test_parse_source_tells_a_folder_a_file_and_a_character_device(tmp_path):
    (tmp_path / "frames").mkdir()
    (tmp_path / "run.avi").write_bytes(b"")
    assert parse_source(str(tmp_path / "frames")).kind == "folder"
    assert parse_source(str(tmp_path / "run.avi")) == SourceSpec(
        "file", str(tmp_path / "run.avi"), str(tmp_path / "run.avi")
    )
    main, sub = os.openpty()  # a character device, as /dev/v4l/by-id/... links lead to
    try:
        name = os.ttyname(sub)
        assert parse_source(name) == SourceSpec("device", name, name)
    finally:
        os.close(main)
        os.close(sub)


def test_parse_source_hides_the_password_of_a_url():
    spec = parse_source("rtsp://admin:s3cret@10.0.0.7/live")
    assert spec.target == "rtsp://admin:s3cret@10.0.0.7/live"
    assert spec.text == "rtsp://admin:***@10.0.0.7/live"


def test_a_missing_video_device_is_named():
    if Path("/dev/video9").exists():
        pytest.skip("this machine has a /dev/video9")
    with pytest.raises(CameraError, match=r"^camera /dev/video9: no such device; .*v4l2-ctl"):
        parse_source("/dev/video9")


@pytest.mark.parametrize("text", ["no/such/run.avi", "udp://10.0.0.7:5000", "", "run\0.avi"])
def test_anything_else_is_refused_with_the_forms_accepted(tmp_path, text):
    with pytest.raises(CameraError) as caught:
        parse_source(str(tmp_path / text) if "/" in text and "://" not in text else text)
    message = str(caught.value)
    assert message.startswith("camera ") and "no such device, file or folder" in message
    assert message.endswith(
        "give a /dev/videoN device, an index, a video file, a folder of images, an rtsp:// "
        "or http(s):// URL, or sim"
    )
    assert (text or '""') in message


# --- open_source -------------------------------------------------------------------------


def test_a_device_that_v4l2_cannot_open_says_what_to_check():
    if Path("/dev/video99").exists():
        pytest.skip("this machine has a /dev/video99")
    with pytest.raises(CameraError) as caught:
        open_source(parse_source("99"), SIZE, 30.0)
    message = str(caught.value)
    assert message.startswith("camera 99: V4L2 cannot open /dev/video99; ")
    assert "v4l2-ctl --list-devices" in message and "video group" in message
    assert "held by" not in message


def test_a_device_held_by_another_program_names_it():
    main, sub = os.openpty()
    holder = subprocess.Popen(["sleep", "30"], stdin=sub)
    try:
        name = os.ttyname(sub)
        with pytest.raises(CameraError, match=rf"held by {holder.pid} \(sleep\)"):
            open_source(parse_source(name), SIZE, 30.0)
    finally:
        holder.kill()
        holder.wait()
        os.close(main)
        os.close(sub)


def test_a_file_that_is_not_a_video_is_named(tmp_path):
    path = tmp_path / "notes.avi"
    path.write_text("not a video\n", encoding="utf-8")
    with pytest.raises(CameraError, match=r"notes\.avi: OpenCV cannot open this file as a video"):
        open_source(parse_source(str(path)), SIZE, 30.0)


def test_a_video_whose_name_is_not_utf8_is_refused_by_name(tmp_path):
    path = Path(os.fsdecode(bytes(tmp_path) + b"/run\xff.avi"))
    write_video(tmp_path / "plain.avi", 1)
    (tmp_path / "plain.avi").rename(path)
    with pytest.raises(CameraError, match=r"run\\xff\.avi: OpenCV takes only UTF-8 file names"):
        open_source(parse_source(str(path)), SIZE, 30.0)


def test_a_folder_without_images_is_refused(tmp_path):
    (tmp_path / "notes.txt").write_text("x", encoding="utf-8")
    (tmp_path / "labels.json").write_text("{}", encoding="utf-8")
    (tmp_path / "sub.png").mkdir()
    with pytest.raises(CameraError, match=r": no images \(\.png, \.jpg, .*\) in this folder"):
        open_source(parse_source(str(tmp_path)), SIZE, 30.0)


def test_a_url_that_does_not_answer_is_named_without_its_password():
    with socket.socket() as s:  # a port that nobody listens on
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    spec = parse_source(f"http://viewer:s3cret@127.0.0.1:{port}/live.avi")
    with pytest.raises(CameraError) as caught:
        open_source(spec, SIZE, 30.0)
    message = str(caught.value)
    assert message.startswith(f"camera http://viewer:***@127.0.0.1:{port}/live.avi: cannot open")
    assert "s3cret" not in message


def test_sim_is_not_opened_by_open_source():
    with pytest.raises(CameraError, match="CallableSource"):
        open_source(parse_source("sim"), SIZE, 30.0)


@pytest.mark.parametrize(
    ("size", "fps"), [((0, 48), 30.0), ((64.0, 48), 30.0), ((64,), 30.0), (SIZE, 0.0)]
)
def test_open_source_checks_size_and_rate(tmp_path, size, fps):
    write_pngs(tmp_path, 1)
    with pytest.raises(UsageError):
        open_source(parse_source(str(tmp_path)), size, fps)


# --- folders and files through the grabber -----------------------------------------------


def test_a_folder_is_played_in_name_order_once(tmp_path):
    images = write_pngs(tmp_path, 6)
    cv2.imwrite(str(tmp_path / ".hidden.png"), np.zeros((H, W, 3), np.uint8))  # left out
    (tmp_path / "frame_03.png").rename(tmp_path / "frame_03.PNG")  # any case of suffix
    (tmp_path / "README.txt").write_text("frames of a test\n", encoding="utf-8")
    with grabber_of(str(tmp_path), fps=100.0) as grabber:
        seen = observe(grabber, lambda s: ended(s, 6))
        last = grabber.newest(math.inf)
    indices = [f.index for f in seen]
    assert indices == sorted(set(indices)) and indices[-1] == 5
    for frame in seen:
        assert frame.image.shape == (H, W, 3) and frame.image.dtype == np.uint8
        np.testing.assert_array_equal(frame.image, images[frame.index])
    assert last.index == 5
    assert [f.stamp_s for f in seen] == sorted(f.stamp_s for f in seen)


def test_grey_pngs_come_out_bgr(tmp_path):
    greys = write_pngs(tmp_path, 3, grey=True)
    with grabber_of(str(tmp_path)) as grabber:
        frame = grabber.first(5.0)
    assert frame.image.shape == (H, W, 3)
    np.testing.assert_array_equal(frame.image, np.dstack([greys[frame.index]] * 3))


def test_a_folder_plays_again_with_loop(tmp_path):
    images = write_pngs(tmp_path, 3)
    with grabber_of(str(tmp_path), fps=200.0, loop=True) as grabber:
        seen = observe(grabber, lambda s: s.frames >= 8)
    assert max(f.index for f in seen) >= 7
    for frame in seen:
        np.testing.assert_array_equal(frame.image, images[frame.index % 3])


def test_a_single_image_file_is_played_like_a_folder_of_one(tmp_path):
    [image] = write_pngs(tmp_path, 1)
    with grabber_of(str(tmp_path / "frame_00.png"), fps=200.0, loop=True) as grabber:
        seen = observe(grabber, lambda s: s.frames >= 3)
    for frame in seen:
        np.testing.assert_array_equal(frame.image, image)


def test_a_damaged_image_stops_the_grabber_naming_the_file(tmp_path):
    write_pngs(tmp_path, 1)
    (tmp_path / "frame_01.png").write_bytes(b"\x89PNG\r\n\x1a\n" + b"\0" * 20)
    with grabber_of(str(tmp_path)) as grabber:
        wait_until(lambda: grabber.stats().last_error, 5.0, what="the damaged file reported")
        with pytest.raises(CameraError, match=r"^camera .*frame_01\.png") as caught:
            grabber.newest(math.inf)
    assert "frame_01.png" in grabber.stats().last_error
    assert caught.value.__cause__ is not None


def test_a_video_file_is_read_back_through_the_grabber(tmp_path):
    written = write_video(tmp_path / "run.avi", 6)
    with grabber_of(str(tmp_path / "run.avi"), fps=100.0) as grabber:
        seen = observe(grabber, lambda s: ended(s, 6))
    assert [f.index for f in seen] == sorted({f.index for f in seen})
    for frame in seen:
        assert frame.image.shape == (H, W, 3)
        error = np.abs(frame.image.astype(int) - written[frame.index]).mean()
        assert error < 4.0, (frame.index, error)  # JPEG of a flat colour


def test_a_video_file_plays_again_with_loop(tmp_path):
    written = write_video(tmp_path / "run.avi", 3)
    with grabber_of(str(tmp_path / "run.avi"), fps=200.0, loop=True) as grabber:
        seen = observe(grabber, lambda s: s.frames >= 8)
    for frame in seen:
        assert np.abs(frame.image.astype(int) - written[frame.index % 3]).mean() < 4.0


def test_a_url_stream_is_read_and_opened_again_at_its_end(tmp_path, caplog):
    caplog.set_level(logging.INFO, logger=LOGGER)
    written = write_video(tmp_path / "live.avi", 4)

    class Quiet(http.server.SimpleHTTPRequestHandler):
        def log_message(self, *args):
            pass

    handler = functools.partial(Quiet, directory=str(tmp_path))
    with http.server.ThreadingHTTPServer(("127.0.0.1", 0), handler) as server:
        serving = threading.Thread(target=server.serve_forever, name="test-http", daemon=True)
        serving.start()
        try:
            url = f"http://127.0.0.1:{server.server_address[1]}/live.avi"
            with grabber_of(url, reconnect_min_s=0.02, reconnect_max_s=0.05) as grabber:
                seen = observe(grabber, lambda s: s.reconnects >= 2 and s.frames > 8)
        finally:
            server.shutdown()
    for frame in seen:
        assert frame.image.shape == (H, W, 3)
        assert min(np.abs(frame.image.astype(int) - w).mean() for w in written) < 4.0
    warnings = [r for r in caplog.records if r.levelno == logging.WARNING]
    assert warnings and all("reconnecting" in r.getMessage() for r in warnings)


# --- the grabber's own behaviour ---------------------------------------------------------


class Gate:
    """A camera that delivers only once ``gate`` is set (its reads block until then, at most
    30 s), then a frame every 5 ms."""

    def __init__(self) -> None:
        self.gate = threading.Event()
        self.released = threading.Event()

    def read(self):
        if not self.gate.wait(30.0):
            return False, None
        time.sleep(0.005)  # the camera's frame period
        return True, picture(1)

    def release(self) -> None:
        self.released.set()


class Flaky:
    """A live camera that drops out. ``reads`` says which reads deliver (True) or fail (after
    it: every read delivers); the first ``open_failures`` openings after the first fail, as
    a device that is not back yet. Times of the failed reads and of every opening are kept."""

    def __init__(self, reads, open_failures: int = 0) -> None:
        self.reads = list(reads)
        self.open_failures = open_failures
        self.opened_s: list[float] = []
        self.failed_s: list[float] = []
        self.releases = 0

    def open(self) -> "Flaky":
        self.opened_s.append(time.monotonic())
        if len(self.opened_s) > 1 and self.open_failures:
            self.open_failures -= 1
            raise CameraError("camera flaky: no such device; check the cable")
        return self

    def read(self):
        time.sleep(0.002)  # the camera's frame period
        if self.reads and not self.reads.pop(0):
            self.failed_s.append(time.monotonic())
            return False, None
        return True, picture(2)

    def release(self) -> None:
        self.releases += 1


class Ends:
    """A finite source without frames (an empty recording)."""

    finite = True

    def read(self):
        return False, None

    def release(self) -> None:
        pass


def test_the_thread_is_named_and_stop_is_idempotent_and_bounded(caplog):
    source = Gate()
    before = set(threading.enumerate())
    grabber = Grabber(lambda: source, SIZE, name="gate").start()
    assert grabber.start() is grabber  # once
    [thread] = new_threads(before)
    assert thread.name == "mailbot-camera" and thread.is_alive()
    t0 = time.monotonic()
    grabber.stop(timeout_s=0.2)  # its read is blocked: stop waits its bound, no longer
    assert time.monotonic() - t0 < 1.5
    assert "did not stop within 0.2 s" in caplog.text
    source.gate.set()
    wait_until(lambda: not thread.is_alive(), 5.0, what="the thread ended after its read")
    assert source.released.is_set()
    t0 = time.monotonic()
    grabber.stop()
    grabber.stop()
    assert time.monotonic() - t0 < 0.5
    with pytest.raises(UsageError, match="cannot start again"):
        grabber.start()


def test_a_context_stops_the_thread_and_releases_the_source():
    source = Gate()
    source.gate.set()
    before = set(threading.enumerate())
    with Grabber(lambda: source, SIZE, name="gate") as grabber:
        assert grabber.first(5.0).index == 0
        [thread] = new_threads(before)
    assert not thread.is_alive() and source.released.is_set()


def test_first_waits_for_the_first_frame_and_times_out_without_one():
    source = Gate()
    grabber = Grabber(lambda: source, SIZE, name="gate")
    with pytest.raises(CameraError, match=r"^camera gate: no frame: the grabber is not started$"):
        grabber.first(1.0)
    with grabber:
        with pytest.raises(CameraError, match=r"^camera gate: no frame within 0\.1 s; check"):
            grabber.first(0.1)
        with pytest.raises(CameraError, match=r"^camera gate: no frame yet; check"):
            grabber.newest(1.0)
        source.gate.set()
        frame = grabber.first(5.0)
    assert frame.index == 0
    np.testing.assert_array_equal(frame.image, picture(1))


def test_newest_raises_when_the_frame_is_stale(tmp_path):
    images = write_pngs(tmp_path, 3)
    with grabber_of(str(tmp_path), max_age_s=0.2) as grabber:
        grabber.first(5.0)
        wait_until(lambda: (grabber.stats().age_s or 0) > 0.3, 5.0, what="the last frame 0.3 s old")
        with pytest.raises(
            CameraError, match=r"^camera .*: no frame for 0\.\d s: the source ended"
        ):
            grabber.newest(0.3)
        with pytest.raises(CameraError, match=r"no frame for .* after 3 frames"):
            grabber()
        np.testing.assert_array_equal(grabber.newest(60.0).image, images[2])


def test_a_source_that_ends_before_its_first_frame_is_reported():
    grabber = Grabber(Ends, SIZE, name="empty.avi")
    with (
        grabber,
        pytest.raises(CameraError, match=r"no frame within 5 s: the source ended after 0"),
    ):
        grabber.first(5.0)


def test_a_dropped_camera_is_opened_again_and_its_frames_resume(caplog):
    caplog.set_level(logging.INFO, logger=LOGGER)
    camera = Flaky([True, False, False, False])
    with Grabber(camera.open, SIZE, name="flaky", reconnect_min_s=0.01) as grabber:
        wait_until(lambda: grabber.stats().frames >= 5, 10.0, what="frames after the outage")
        stats = grabber.stats()
    assert stats.reconnects == 3 and len(camera.opened_s) == 4
    assert camera.releases >= 3
    assert stats.last_error == "camera flaky: the source delivered no frame (read failed)"
    warnings = [r.getMessage() for r in caplog.records if r.levelno == logging.WARNING]
    assert warnings == [
        "camera flaky: the source delivered no frame (read failed); reconnecting, every "
        "0.01 s up to every 3 s"
    ]
    assert any("frames again after" in r.getMessage() for r in caplog.records)


def test_reconnects_wait_twice_as_long_each_time_up_to_the_longest(caplog):
    camera = Flaky([True, False], open_failures=3)
    with Grabber(
        camera.open, SIZE, name="flaky", reconnect_min_s=0.01, reconnect_max_s=0.03
    ) as grabber:
        wait_until(lambda: grabber.stats().frames >= 2, 10.0, what="frames after the outage")
        stats = grabber.stats()
    # the failed read, then openings at least 0.01, 0.02, 0.03, 0.03 s apart
    times = [camera.failed_s[0], *camera.opened_s[1:]]
    gaps = np.diff(times)
    assert len(gaps) == 4 and np.all(gaps >= np.array([0.01, 0.02, 0.03, 0.03]) - 1e-3), gaps
    assert stats.reconnects == 1
    assert stats.last_error == "camera flaky: no such device; check the cable"
    assert caplog.text.count("reconnecting") == 1  # one warning for the outage


def test_a_first_opening_that_fails_stops_the_grabber():
    def missing():
        raise CameraError("camera /dev/video0: V4L2 cannot open /dev/video0; check it")

    with Grabber(missing, SIZE, name="/dev/video0") as grabber:
        with pytest.raises(CameraError, match=r"^camera /dev/video0: V4L2 cannot open"):
            grabber.first(5.0)
        with pytest.raises(CameraError, match="V4L2 cannot open"):
            grabber.newest(1.0)
        assert grabber.stats().last_error.startswith("camera /dev/video0: V4L2 cannot open")


def test_an_exception_in_the_thread_is_captured_and_raised():
    def render():
        raise RuntimeError("the renderer broke")

    with Grabber(lambda: CallableSource(render, 100.0), SIZE, name="sim") as grabber:
        with pytest.raises(CameraError) as caught:
            grabber.first(5.0)
        assert str(caught.value) == (
            "camera sim: the grabber failed: RuntimeError: the renderer broke"
        )
        assert isinstance(caught.value.__cause__, RuntimeError)
        assert grabber.stats().last_error == str(caught.value)


def test_a_frame_of_another_size_stops_the_grabber(tmp_path):
    write_pngs(tmp_path, 2, size=(80, 60))
    with grabber_of(str(tmp_path)) as grabber:
        expected = (
            f"camera {tmp_path} delivers 80x60 frames, the camera model is {W}x{H}: give the "
            f"--camera-model of this camera (mailbot calibrate), or set the camera to {W}x{H}"
        )
        with pytest.raises(CameraError) as caught:
            grabber.first(5.0)
        assert str(caught.value) == expected
        with pytest.raises(CameraError, match="delivers 80x60 frames"):
            grabber.newest(60.0)
        assert grabber.stats().frames == 0 and grabber.stats().last_error == expected


def test_a_frame_that_is_not_uint8_stops_the_grabber():
    source = CallableSource(lambda: np.zeros((H, W, 3)), 100.0)
    grabber = Grabber(lambda: source, SIZE, name="sim")
    with grabber, pytest.raises(CameraError, match=r"delivers float64 frames of shape \(48, 64"):
        grabber.first(5.0)


@pytest.mark.parametrize(
    ("image", "bgr"),
    [
        (np.full((H, W), 77, np.uint8), (77, 77, 77)),
        (np.full((H, W, 1), 78, np.uint8), (78, 78, 78)),
        (np.full((H, W, 4), (1, 2, 3, 255), np.uint8), (1, 2, 3)),
    ],
)
def test_grey_and_bgra_frames_are_turned_to_bgr(image, bgr):
    with Grabber(lambda: CallableSource(lambda: image, 100.0), SIZE, name="sim") as grabber:
        frame = grabber.first(5.0)
    np.testing.assert_array_equal(frame.image, np.full((H, W, 3), bgr, np.uint8))


def test_frames_are_read_only_copies_of_what_the_source_gave():
    shown = picture(4)
    with Grabber(lambda: CallableSource(lambda: shown, 100.0), SIZE, name="sim") as grabber:
        image = grabber.first(5.0).image
        shown[:] = 0  # the source reuses its buffer
        assert not image.flags.writeable
        np.testing.assert_array_equal(image, picture(4))
        with pytest.raises(ValueError, match="read-only"):
            image[0, 0] = 1


def test_a_callable_source_is_paced_and_its_rate_measured():
    fps = 50.0
    calls = []
    source = CallableSource(lambda: calls.append(time.monotonic()) or picture(5), fps)
    with Grabber(lambda: source, SIZE, name="sim") as grabber:
        wait_until(lambda: grabber.stats().frames >= 20, 10.0, what="20 frames at 50 fps")
        stats = grabber.stats()
    span_s = calls[-1] - calls[0]
    assert len(calls) <= fps * span_s + 1.5  # never faster than asked
    # the first frame may come late by up to a period (a schedule is kept, not restarted)
    assert 0.0 < stats.fps <= fps * 19 / 17
    assert stats.age_s is not None and stats.age_s >= 0.0 and stats.reconnects == 0


def test_folder_source_played_directly_ends_and_releases(tmp_path):
    images = write_pngs(tmp_path, 2)
    source = FolderSource(sorted(tmp_path.iterdir()), 1000.0)
    got = [source.read() for _ in range(3)]
    assert [ok for ok, _ in got] == [True, True, False] and got[2][1] is None
    np.testing.assert_array_equal(got[1][1], images[1])
    source.release()
    assert source.read() == (False, None)


@pytest.mark.parametrize(
    "kw",
    [
        {"reconnect_min_s": 0.0},
        {"reconnect_min_s": 2.0, "reconnect_max_s": 1.0},
        {"max_age_s": -1.0},
    ],
)
def test_grabber_checks_its_times(kw):
    with pytest.raises(UsageError):
        Grabber(Ends, SIZE, name="x", **kw)


def test_stats_before_the_start():
    assert Grabber(Ends, SIZE, name="x").stats() == CameraStats(0, 0.0, None, 0, "")
