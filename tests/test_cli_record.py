"""`mailbot record`: a drive done by hand with `mailbot base drive`, through the recorder's relay,
recorded and read back; Ctrl-C and --for; and every error branch, each leaving no file.

The recorder and the driver run as the real commands, as separate processes, on real ptys; the
expected values come from elsewhere than the recorder: the driver's own capture file and JSON
output, the map's home pose and DESIGN.md's camera.
"""

import json
import math
import select
import signal
import subprocess
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest

from mbase_driver import SimulatedBoard
from mbase_driver.capture import TO_BOARD, read_capture
from mbase_driver.codec import FrameDecoder, TransVel, decode_command
from navigation.cli.main import main
from navigation.record import read_recording

EXE = str(Path(sys.executable).parent / "mailbot")
STOP = b"\xfa\xfb\x01\x1d\x1e"  # PROTOCOL.md: FA FB, length 1, STOP (1D), check 1 + 1D
HOME = (0.6, 0.0, 0.0)  # the thesis corridor's home pose (DESIGN.md)
# the driver's watchdogs have tests of their own: here a loaded machine must not trip them
TOLERANT = "[base]\nreport_timeout_s = 2.0\ncommand_timeout_s = 2.0\n"


def start_recorder(*argv: str) -> tuple[subprocess.Popen, str]:
    """``mailbot record ARGV`` as a process, and the pty its first line names."""
    recorder = subprocess.Popen(
        [EXE, "record", *argv], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    )
    readable, _, _ = select.select([recorder.stdout], [], [], 60.0)
    if not readable:
        recorder.kill()
        pytest.fail("mailbot record printed no first line within 60 s")
    line = recorder.stdout.readline()
    assert line.startswith("drive with: mailbot base drive --port /dev/pts/"), line
    return recorder, line.split("--port ")[1].split()[0]


def end(recorder: subprocess.Popen, signum: int) -> tuple[str, str]:
    """Signal the recorder; the rest of its stdout and its stderr once it has ended."""
    recorder.send_signal(signum)
    try:
        return recorder.communicate(timeout=30)
    finally:
        if recorder.poll() is None:
            recorder.kill()
            recorder.wait(10)


@pytest.fixture
def image_file(tmp_path) -> Path:
    path = tmp_path / "frame.png"
    cv2.imwrite(str(path), np.zeros((480, 640, 3), np.uint8))
    return path


def commands(data: bytes) -> list:
    return [decode_command(p) for p in FrameDecoder().feed(data)]


def test_a_hand_drive_is_recorded_through_the_relay(tmp_path):
    out = tmp_path / "run.mcap"
    out.write_bytes(b"an earlier run")  # --force replaces it
    capture = tmp_path / "drive.bin"
    config = tmp_path / "drive.toml"
    config.write_text(TOLERANT, encoding="utf-8")
    drive_argv = [EXE, "--config", str(config), "base", "drive", "--speed", "0.2", "--for", "2"]
    recorder, pty = start_recorder("--sim", "--out", str(out), "--force", "--fps", "4", "--json")
    try:
        drove = subprocess.run(
            [*drive_argv, "--port", pty, "--capture", str(capture), "--json"],
            capture_output=True,
            text=True,
            timeout=60,
        )
    finally:
        rest, err = end(recorder, signal.SIGTERM)
    assert drove.returncode == 0, drove.stderr
    assert recorder.returncode == 0, err
    assert "Traceback" not in err
    summary = json.loads(rest)
    drive = json.loads(drove.stdout)

    run = read_recording(out)
    assert run.complete
    assert run.counts == summary["messages"] and summary["dropped"] == {}
    assert {"/serial", "/cmd_vel", "/odom", "/truth", "/ir", "/battery"} <= set(run.counts)

    # the camera: frames at the grabber's rate, and DESIGN.md's calibration
    assert len(run.frames) == summary["frames"] >= 2
    assert run.frames[0].image.shape == (480, 640, 3)
    cam = run.calibration
    assert (cam.fx, cam.fy, cam.cx, cam.cy) == pytest.approx((677.852, 680.841, 309.828, 245.802))

    # /cmd_vel: the drive's 0.2 m/s straight on, then stopped
    speeds = [c.v_m_s for c in run.commands]
    assert max(speeds) == pytest.approx(0.2) and speeds[-1] == 0.0
    assert all(c.w_rad_s == 0.0 for c in run.commands)

    # /odom: from the map's home, as far as the driver itself saw the base go (~0.37 m: 2 s at
    # 0.2 m/s, less the ramp at 0.5 m/s^2, plus the stop at 1.5 m/s^2)
    odom = run.poses["/odom"]
    assert odom[0].pose == pytest.approx(HOME)
    advance_m = odom[-1].pose.x_m - odom[0].pose.x_m
    driven_m = drive["odometry"]["x_m"] - drive["start"]["x_m"]
    assert advance_m == pytest.approx(driven_m, abs=0.002)
    assert 0.3 < advance_m < 0.45
    # /truth: the true pose at each report, close to the odometry (while moving, the truth is
    # taken as the report passes the relay, a little after the board made it); at rest, closer
    truth = run.poses["/truth"]
    assert [p.t_s for p in truth] == [p.t_s for p in odom]
    for o, t in zip(odom, truth, strict=True):
        assert math.hypot(o.pose.x_m - t.pose.x_m, o.pose.y_m - t.pose.y_m) < 0.05
    assert odom[-1].pose == pytest.approx(truth[-1].pose, abs=0.01)

    # /serial: both ways; what the driver wrote is in it, unchanged, and it ends with the
    # recorder's own STOP, sent before it closed the port
    to_board = b"".join(s.data for s in run.serial if s.direction == ">")
    assert any(s.direction == "<" for s in run.serial)
    sent = b"".join(r.data for r in read_capture(capture) if r.direction == TO_BOARD)
    assert sent and sent in to_board
    assert TransVel(200) in commands(sent)
    assert to_board.endswith(STOP)
    assert summary["relay"]["clients"] == 1 and summary["relay"]["stops_sent"] > 0


def test_ctrl_c_ends_the_recording_with_130_and_a_readable_file(tmp_path):
    out = tmp_path / "run.mcap"
    recorder, _ = start_recorder("--sim", "--out", str(out), "--fps", "4")
    rest, err = end(recorder, signal.SIGINT)
    assert recorder.returncode == 130
    assert err.strip().endswith("error: interrupted") and "Traceback" not in err
    assert rest.startswith("recorded ") and str(out) in rest
    run = read_recording(out)
    assert run.complete and run.calibration is not None
    assert b"".join(s.data for s in run.serial if s.direction == ">").endswith(STOP)


def test_a_port_that_fails_ends_the_recording_with_an_error_and_a_readable_file(
    tmp_path, image_file
):
    out = tmp_path / "run.mcap"
    with SimulatedBoard() as board:  # the base's port, served here: it can be made to fail
        recorder, _ = start_recorder(
            "--port", board.port, "--camera", str(image_file), "--out", str(out)
        )
        try:
            board.disconnect(60.0)  # the cable is pulled
            rest, err = recorder.communicate(timeout=30)
        finally:
            if recorder.poll() is None:
                recorder.kill()
                recorder.wait(10)
    assert recorder.returncode == 1 and rest == ""
    assert err.count("error: ") == 1 and "Traceback" not in err
    assert f"{board.port}: the relay stopped: reading the port failed" in err
    assert f"the recording up to now is in {out}" in err
    run = read_recording(out)
    assert run.complete and run.calibration is not None


def run_main(capsys, *argv: str) -> tuple[int, str, str]:
    code = main(["record", *argv])
    out, err = capsys.readouterr()
    return code, out, err


def test_for_seconds_ends_it_with_0_and_a_summary(capsys, tmp_path):
    out = tmp_path / "run.mcap"
    code, text, err = run_main(capsys, "--sim", "--out", str(out), "--fps", "4", "--for", "1")
    assert code == 0, err
    first, summary, relay = text.strip().splitlines()
    assert first.startswith("drive with: mailbot base drive --port /dev/pts/")
    seconds, rest = summary.removeprefix("recorded ").split(" s to ", 1)
    assert 1.0 <= float(seconds) < 2.0
    assert rest.startswith(f"{out}: ") and "dropped: none" in rest
    assert relay.startswith("relay: 0 client(s), ")
    assert read_recording(out).counts["/odom"] >= 5  # 10 reports a second


def assert_refused(capsys, argv, fragment: str, out: Path) -> None:
    code, text, err = run_main(capsys, *argv)
    assert code == 1, (text, err)
    assert err.startswith("error: ") and err.count("\n") == 1 and fragment in err, err
    assert not out.exists() and not text


def test_an_out_folder_that_does_not_exist_is_refused(capsys, tmp_path):
    out = tmp_path / "nowhere" / "run.mcap"
    assert_refused(capsys, ["--sim", "--out", str(out)], "does not exist; create it", out)


def test_an_existing_out_file_is_kept_without_force(capsys, tmp_path):
    out = tmp_path / "run.mcap"
    out.write_bytes(b"an earlier run")
    code, _, err = run_main(capsys, "--sim", "--out", str(out))
    assert code == 1 and "exists; give --force" in err
    assert out.read_bytes() == b"an earlier run"


def test_no_such_port_is_refused(capsys, tmp_path, image_file):
    out = tmp_path / "run.mcap"
    argv = ["--port", "/dev/ttyNOSUCH9", "--camera", str(image_file), "--out", str(out)]
    assert_refused(capsys, argv, "/dev/ttyNOSUCH9: no such port", out)


def test_a_camera_of_no_known_form_is_refused(capsys, tmp_path):
    out = tmp_path / "run.mcap"
    argv = ["--sim", "--camera", str(tmp_path / "nothing-here"), "--out", str(out)]
    assert_refused(capsys, argv, "no such device, file or folder", out)


def test_a_camera_that_does_not_open_is_one_line_and_no_file(tmp_path):
    out = tmp_path / "run.mcap"
    not_video = tmp_path / "notes.avi"
    not_video.write_text("not a video")
    with SimulatedBoard() as board:  # a real port to relay, so that the camera is what fails
        done = subprocess.run(
            [EXE, "record", "--port", board.port, "--camera", str(not_video), "--out", str(out)],
            capture_output=True,
            text=True,
            timeout=60,
        )
    assert done.returncode == 1 and done.stdout == ""
    assert done.stderr.count("\n") == 1, done.stderr
    assert done.stderr.startswith("error: camera ") and "cannot open this file" in done.stderr
    assert not out.exists()


@pytest.mark.parametrize(
    ("argv", "fragment"),
    [
        (["--sim", "--port", "/dev/ttyUSB0"], "--sim and --port"),
        (["--port", "/dev/ttyUSB0", "--camera", "sim"], "add --sim"),
        (["--port", "sim://"], "--sim for the simulated base"),
    ],
    ids=["sim-and-port", "sim-camera-without-sim", "sim-url-as-port"],
)
def test_options_that_do_not_go_together_are_refused(capsys, tmp_path, argv, fragment):
    out = tmp_path / "run.mcap"
    assert_refused(capsys, [*argv, "--out", str(out)], fragment, out)
