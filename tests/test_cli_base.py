"""End-to-end tests of `mailbot base ...` against the simulated board."""

import json
import os
import pty
import select
import subprocess
import sys
import threading
import time
from pathlib import Path

from mbase_driver import WheelSpeeds
from navigation.cli.base import wait_at_rest
from navigation.cli.main import main


def run(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_drive_then_stop_reports_odometry(capsys, tmp_path):
    cap = tmp_path / "drive.bin"
    code, out, err = run(
        capsys,
        "base",
        "drive",
        "--port",
        "sim://",
        "--speed",
        "0.3",
        "--for",
        "0.8",
        "--capture",
        str(cap),
        "--json",
    )
    assert code == 0, err
    result = json.loads(out)
    assert result["commanded"] == {"speed_m_s": 0.3, "turn_rad_s": 0.0}
    # 0.8 s at up to 0.3 m/s, ramping at 0.5 m/s^2: 0.15 to 0.24 m
    assert 0.1 < result["odometry"]["x_m"] < 0.3
    assert result["wheels"]["left_m_s"] == 0.0  # stopped at the end
    assert result["link"]["link_up"] and result["battery_v"] > 12
    code, out, err = run(capsys, "base", "replay", str(cap))
    assert code == 0, err
    assert "> TransVel(value=300)" in out and "> CloseController()" in out
    assert "# to_host:" in out


def test_status_json(capsys):
    code, out, err = run(capsys, "base", "status", "--port", "sim://", "--json")
    assert code == 0, err
    status = json.loads(out)
    assert status["odometry"] == {"x_m": 0.0, "y_m": 0.0, "yaw_rad": 0.0, "yaw_deg": 0.0}
    assert abs(status["battery_v"] - 12.8) < 0.01


def test_status_lines(capsys):
    code, out, err = run(
        capsys, "base", "status", "--port", "sim://", "--for", "0.6", "--interval", "0.2"
    )
    assert code == 0, err
    lines = out.strip().splitlines()
    assert len(lines) >= 3 and all("battery 12.80 V" in ln for ln in lines)


def test_base_sim_as_its_own_process(capsys):
    exe = str(Path(sys.executable).parent / "mailbot")
    sim = subprocess.Popen(
        [exe, "base", "sim", "--for", "20"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        # the board's pty path is its first line; a bound, should the child hang before it
        readable, _, _ = select.select([sim.stdout], [], [], 30.0)
        assert readable, "mailbot base sim printed no port within 30 s"
        path = sim.stdout.readline().strip()
        assert path.endswith("/tty")
        code, out, err = run(
            capsys, "base", "drive", "--port", path, "--speed", "0.2", "--for", "0.5", "--json"
        )
        assert code == 0, err
        assert json.loads(out)["odometry"]["x_m"] > 0.02
    finally:
        sim.terminate()
        sim.wait(10)
    assert sim.returncode == 0
    assert not Path(path).exists()  # the board cleaned up its pty link


def assert_error(capsys, argv, *fragments, within_s=None):
    t0 = time.monotonic()
    code, _, err = run(capsys, *argv)
    assert code == 1 and err.startswith("error: ") and "Traceback" not in err, err
    for f in fragments:
        assert f in err, (f, err)
    if within_s is not None:
        assert time.monotonic() - t0 < within_s


def test_error_port_does_not_exist(capsys):
    assert_error(
        capsys,
        ["base", "status", "--port", "/dev/ttyUSB99"],
        "/dev/ttyUSB99",
        "no such port",
        within_s=2,
    )


def test_error_device_sends_garbage(capsys, tmp_path):
    master, slave = pty.openpty()
    path = os.ttyname(slave)
    stop = threading.Event()

    def garbage():
        while not stop.is_set():
            os.write(master, b"\x13\x37" * 16)
            time.sleep(0.01)

    t = threading.Thread(target=garbage, name="test-garbage", daemon=True)
    t.start()
    cfg = tmp_path / "m.toml"
    cfg.write_text("[base]\nopen_timeout_s = 0.6\n")
    try:
        assert_error(
            capsys,
            ["--config", str(cfg), "base", "status", "--port", path],
            f"no mBase report on {path} within 0.6 s",
            "none a valid report",
            within_s=3,
        )
    finally:
        stop.set()
        t.join(1)
        os.close(master)
        os.close(slave)


def test_error_config_out_of_range(capsys, tmp_path):
    cfg = tmp_path / "m.toml"
    cfg.write_text("[base]\nmax_speed_m_s = 5.0\n")
    assert_error(
        capsys,
        ["--config", str(cfg), "base", "status"],
        "m.toml",
        "[base] max_speed_m_s = 5.0",
        "0.01 to 1.5",
    )


def test_error_bad_duration(capsys):
    assert_error(
        capsys, ["base", "drive", "--port", "sim://", "--speed", "0.1", "--for", "-1"], "--for -1"
    )


def test_error_replay_not_a_capture(capsys, tmp_path):
    bad = tmp_path / "x.bin"
    bad.write_bytes(b"nothing")
    assert_error(capsys, ["base", "replay", str(bad)], "x.bin", "not an mBase capture")


class _Rolling:
    """A base whose reports never say the wheels stand still (a base that coasts)."""

    def __init__(self) -> None:
        self.waits = 0

    def wheel_speeds(self):
        return WheelSpeeds(0.0, 0.05, 0.05, 0.0)

    def wait_for_report(self, timeout_s: float) -> bool:
        self.waits += 1
        return True


def test_drive_stops_waiting_for_rest_at_its_bound():
    base = _Rolling()
    t0 = time.monotonic()
    assert wait_at_rest(base, 0.05) is False
    assert time.monotonic() - t0 < 1.0 and base.waits >= 1
