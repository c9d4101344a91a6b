"""End-to-end tests of `mailbot base ...` against the simulated board."""

import argparse
import json
import os
import pty
import select
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest
from waiting import wait_until

from mbase_driver import SimBoardConfig, SimulatedBoard
from mbase_driver.codec import OpenController, Stop
from navigation.cli import _common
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


@pytest.mark.parametrize(
    ("argv", "words"),
    [
        (["base", "drive", "--for", "-1"], "--for: -1: use a positive number up to 3600 s"),
        (["base", "drive", "--for", "0"], "--for: 0: use a positive number up to 3600 s"),
        (["base", "drive", "--for", "nan"], "--for: nan: use a positive number up to 3600 s"),
        (["base", "drive", "--for", "1e308"], "--for: 1e308: use a positive number up to"),
        (["base", "drive", "--for", "1", "--speed", "nan"], "--speed: nan: use a number from"),
        (["base", "drive", "--for", "1", "--speed", "inf"], "--speed: inf: use a number from"),
        (["base", "drive", "--for", "1", "--speed", "2"], "--speed: 2: use a number from -1.5"),
        (["base", "drive", "--for", "1", "--turn", "-inf"], "--turn: -inf: use a number from"),
        (["base", "drive", "--for", "1", "--turn=1e308"], "--turn: 1e308: use a number from"),
        (["base", "drive", "--for", "1", "--turn", "x"], "--turn: 'x' is not a number; use"),
        (["base", "status", "--for", "nan"], "--for: nan: use a positive number up to 86400 s"),
        (["base", "status", "--for", "-1"], "--for: -1: use a positive number up to 86400 s"),
        (["base", "status", "--for", "0"], "--for: 0: use a positive number up to 86400 s"),
        (["base", "status", "--for", "1e308"], "--for: 1e308: use a positive number up to"),
        (["base", "status", "--interval", "-1"], "--interval: -1: use a positive number up to"),
        (["base", "status", "--interval", "nan"], "--interval: nan: use a positive number"),
        (["base", "status", "--interval", "0"], "--interval: 0: use a positive number up to"),
        (["base", "status", "--interval", "1e308"], "--interval: 1e308: use a positive"),
        (["base", "sim", "--for", "-1"], "--for: -1: use a positive number up to 86400 s"),
        (["base", "sim", "--for", "0"], "--for: 0: use a positive number up to 86400 s"),
        (["base", "sim", "--for", "nan"], "--for: nan: use a positive number up to 86400 s"),
        (["base", "sim", "--for", "1e308"], "--for: 1e308: use a positive number up to"),
    ],
    ids=lambda v: " ".join(v) if isinstance(v, list) else "",
)
def test_bad_numbers_are_usage_errors_naming_the_flag(capsys, argv, words):
    with pytest.raises(SystemExit) as stop:
        main(argv)
    assert stop.value.code == 2
    err = capsys.readouterr().err
    assert words in err and "Traceback" not in err, err


def test_the_signed_range_type():
    speed = _common.within(1.5, "m/s")
    assert speed("-1.5") == -1.5 and speed("0") == 0.0
    with pytest.raises(argparse.ArgumentTypeError, match=r"1.6: use a number from -1.5 to 1.5"):
        speed("1.6")


@pytest.mark.parametrize(
    ("toml", "words"),
    [
        ("[sim_board]\nphysics_rate_hz = 1e308\n", "[sim_board] physics_rate_hz = 1e+308"),
        ("[sim_board]\nreport_rate_hz = inf\n", "[sim_board] report_rate_hz = inf"),
        ("[base]\nstop_confirm_s = nan\n", "[base] stop_confirm_s = nan"),
    ],
)
def test_error_nonsense_numbers_in_the_config(capsys, tmp_path, toml, words):
    cfg = tmp_path / "m.toml"
    cfg.write_text(toml)
    assert_error(
        capsys, ["--config", str(cfg), "base", "status"], "m.toml", words, "use a value from"
    )


def test_error_replay_not_a_capture(capsys, tmp_path):
    bad = tmp_path / "x.bin"
    bad.write_bytes(b"nothing")
    assert_error(capsys, ["base", "replay", str(bad)], "x.bin", "not an mBase capture")


def test_drive_says_what_it_clamped(capsys):
    argv = ["base", "drive", "--port", "sim://", "--speed", "1.2", "--turn", "-3", "--for", "0.2"]
    code, out, err = run(capsys, *argv)
    assert code == 0, err
    assert "drove 0.5 m/s, -1.5708 rad/s for 0.2 s" in out  # 90 deg/s on the wire
    assert "--speed 1.2 clamped to the limit 0.5 m/s ([base] max_speed_m_s)" in out
    assert "--turn -3 clamped to the limit 1.571 rad/s ([base] max_turn_rad_s)" in out


def _disconnect_while_driving(board: SimulatedBoard, down_s: float) -> threading.Thread:
    """Close the board's pty once it drives, for ``down_s`` (the stimulus of a lost link)."""

    def cut() -> None:
        wait_until(lambda: board.moving, 30.0, what="the board driving")
        board.disconnect(down_s)

    t = threading.Thread(target=cut, name="test-disconnect", daemon=True)
    t.start()
    return t


def test_drive_with_the_port_gone_for_good_fails_saying_the_base_may_move(capsys, tmp_path):
    cfg = tmp_path / "m.toml"
    cfg.write_text("[base]\nstop_confirm_s = 1.0\n")
    with SimulatedBoard(SimBoardConfig(seed=3)) as board:
        cut = _disconnect_while_driving(board, 1e9)  # the pty never comes back
        code, out, err = run(
            capsys,
            *("--config", str(cfg), "base", "drive", "--port", board.port),
            *("--speed", "0.2", "--for", "1.0"),
        )
        cut.join(5)
    assert code == 1 and err.startswith("error: ") and "Traceback" not in err, err
    assert err.count("\nerror: ") == 0  # one error line
    for words in (
        "the link to the base is lost",
        "the STOP was not confirmed",
        "may still be moving at its last velocity",
        "not back within 1 s",
        "emergency stop",
    ):
        assert words in err, (words, err)
    assert "stopped" not in out


def test_drive_through_a_two_second_outage_ends_with_stop_after_the_reconnect(capsys):
    with SimulatedBoard(SimBoardConfig(seed=3)) as board:
        cut = _disconnect_while_driving(board, 2.0)
        code, out, err = run(
            capsys, "base", "drive", "--port", board.port, "--speed", "0.2", "--for", "1.0"
        )
        cut.join(5)
        received = [r.command for r in board.received()]
        moving = board.moving
    assert code == 0, err
    assert "the link was lost and came back 1 time(s)" in out
    assert "stopped: the board reports both wheels at rest" in out
    # the board came back on a new pty: a new session, whose STOP the board obeyed
    last_session = len(received) - received[::-1].index(OpenController())
    assert Stop() in received[last_session:]
    assert not moving
