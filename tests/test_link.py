"""Ports opened by URL (mbase_driver.link), through the production driver: the schemes served
in this process (sim://), pyserial's (loop://, socket://), device paths, and the errors for a
port that does not exist, is not permitted, or does not speak the protocol."""

import os
import pty
import shutil
import socket
import subprocess
import sys
import threading
import time
from dataclasses import replace
from pathlib import Path

import pytest
import serial
from waiting import wait_until

from mbase_driver import (
    BaseConfig,
    BaseTimeout,
    MBase,
    PortError,
    SimBoardConfig,
    SimulatedBoard,
)
from mbase_driver.clock import Clock
from mbase_driver.codec import OpenController, Stop
from mbase_driver.link import (
    URL_HANDLERS,
    known_schemes,
    open_port,
    port_holders,
    resolve_url,
    write_all,
)

FAST = BaseConfig(open_timeout_s=2.0)


@pytest.fixture
def board():
    with SimulatedBoard(SimBoardConfig(seed=3)) as b:
        yield b


def drive_for(base: MBase, v: float, w: float, seconds: float) -> None:
    """Command (v, w) every 50 ms (a control loop) for ``seconds``, then stop."""
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        base.set_velocity(v, w)
        time.sleep(0.05)
    base.stop()


# --- URLs: a table of schemes served in this process, the rest opened by pyserial -----------


@pytest.mark.parametrize("url", ["sim://", "sim://any/thing"])
def test_a_sim_url_resolves_to_a_started_board(url):
    endpoint = resolve_url(url, Clock(), SimBoardConfig(report_rate_hz=20))
    try:
        assert isinstance(endpoint.server, SimulatedBoard)
        assert endpoint.server.cfg.report_rate_hz == 20
        assert endpoint.port_url == endpoint.server.port and Path(endpoint.port_url).exists()
    finally:
        endpoint.server.stop()
    assert not Path(endpoint.port_url).exists()


def test_a_scheme_in_the_table_is_opened_through_it(monkeypatch):
    monkeypatch.setitem(URL_HANDLERS, "bench", ("mbase_driver.sim_board", "open_sim_url"))
    with MBase.open("bench://", FAST) as base:
        assert isinstance(base.simulated_board, SimulatedBoard) and base.link_up
        board = base.simulated_board
    assert not Path(board.port).exists()  # closing the driver stopped its board


def test_an_unknown_scheme_names_the_known_ones():
    with pytest.raises(PortError) as caught:
        MBase.open("xyz://a", FAST)
    message = str(caught.value)
    assert message.startswith("xyz://a: cannot open the port (invalid URL, protocol 'xyz'")
    assert all(f"{s}://" in message for s in ("sim", "loop", "socket", "rfc2217"))
    assert known_schemes() == sorted(known_schemes()) and "sim" in known_schemes()


def test_a_served_scheme_is_not_a_serial_port():
    with pytest.raises(PortError, match=r"sim://: not a serial port .* resolve it first"):
        open_port("sim://")


def test_sim_url_starts_an_in_process_board():
    with MBase.open("sim://", FAST) as base:
        assert base.simulated_board is not None
        drive_for(base, 0.2, 0.0, 0.4)
        wait_until(lambda: base.odometry().x_m > 0.01, 5.0, what="odometry > 1 cm")


def test_loop_url_opens_and_times_out_without_a_board():
    with pytest.raises(BaseTimeout, match=r"no mBase report on loop:// within 0.3 s"):
        MBase.open("loop://", replace(FAST, open_timeout_s=0.3))


def test_socket_url_reaches_a_board_behind_a_tcp_bridge(board):
    """socket://host:port, as ser2net would serve a robot's serial port over the network."""
    import socket

    import serial

    server = socket.create_server(("127.0.0.1", 0))
    host, tcp_port = server.getsockname()
    done = threading.Event()

    def bridge():
        conn, _ = server.accept()
        conn.settimeout(0.01)
        line = serial.Serial(board.port, 115200, timeout=0.01)
        while not done.is_set():
            data = line.read(512)
            if data:
                conn.sendall(data)
            try:
                got = conn.recv(512)
            except TimeoutError:
                continue
            if not got:
                break
            line.write(got)
        line.close()
        conn.close()

    t = threading.Thread(target=bridge, name="test-tcp-bridge", daemon=True)
    t.start()
    try:
        with MBase.open(f"socket://{host}:{tcp_port}", FAST) as base:
            drive_for(base, 0.2, 0.0, 0.5)
            wait_until(lambda: base.odometry().x_m > 0.01, 5.0, what="odometry > 1 cm")
        assert [r.command for r in board.received()][:2] == [OpenController(), Stop()]
    finally:
        done.set()
        t.join(2)
        server.close()


# --- bad ports and devices: a clear error naming the port, within the timeout ------------


def test_port_that_does_not_exist():
    t0 = time.monotonic()
    with pytest.raises(PortError, match="/dev/ttyNOPE0: no such port"):
        MBase.open("/dev/ttyNOPE0", FAST)
    assert time.monotonic() - t0 < 1.0


def test_a_second_opener_of_a_port_is_refused(board):
    with MBase.open(board.port, FAST) as base:
        with pytest.raises(PortError, match="in use by another program") as info:
            MBase.open(board.port, FAST)
        assert board.port in str(info.value)
        assert base.odometry() is not None or base.wait_for_report(2.0)  # the first drives on
    with MBase.open(board.port, FAST):  # and once it closed, the port is free again
        pass


def test_the_holder_of_a_port_is_named(board):
    holder = subprocess.Popen(
        [sys.executable, "-c", f"import time; f = open({board.port!r}, 'rb'); time.sleep(60)"]
    )
    try:
        wait_until(
            lambda: any(h.startswith(f"{holder.pid} ") for h in port_holders(board.port)),
            10.0,
            what="the other process to show in /proc as holding the port",
        )
    finally:
        holder.kill()
        holder.wait(10)


def test_port_without_permission(tmp_path):
    path = tmp_path / "tty"
    path.write_bytes(b"")
    path.chmod(0o000)
    if os.geteuid() != 0:
        with pytest.raises(PortError, match="permission denied"):
            MBase.open(str(path), FAST)
        return
    # root opens anything: run a child without the capabilities that override file modes
    setpriv = shutil.which("setpriv")
    if setpriv is None:
        pytest.skip("running as root without setpriv to drop CAP_DAC_OVERRIDE")
    code = (
        "import sys; from mbase_driver import MBase, BaseConfig, PortError\n"
        f"try: MBase.open({str(path)!r}, BaseConfig(open_timeout_s=0.5))\n"
        "except PortError as e: print(e); sys.exit(3)\n"
    )
    done = subprocess.run(
        [setpriv, "--bounding-set=-dac_override,-dac_read_search", sys.executable, "-c", code],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert done.returncode == 3, done.stderr
    assert "permission denied" in done.stdout and str(path) in done.stdout


def _pty_with(writer):
    master, slave = pty.openpty()
    path = os.ttyname(slave)
    stop = threading.Event()

    def feed():
        while not stop.is_set():
            writer(master)
            time.sleep(0.01)

    t = threading.Thread(target=feed, name="test-device", daemon=True)
    t.start()
    return path, stop, (master, slave)


def test_device_that_sends_garbage():
    rng = __import__("random").Random(1)
    path, stop, fds = _pty_with(
        lambda fd: os.write(fd, bytes(rng.randrange(256) for _ in range(32)))
    )
    try:
        t0 = time.monotonic()
        with pytest.raises(
            BaseTimeout, match=rf"no mBase report on {path} within 0.5 s \(\d+ bytes"
        ):
            MBase.open(path, replace(FAST, open_timeout_s=0.5))
        assert time.monotonic() - t0 < 1.5
    finally:
        stop.set()
        for fd in fds:
            os.close(fd)


def test_device_that_sends_nothing():
    path, stop, fds = _pty_with(lambda fd: None)
    try:
        with pytest.raises(BaseTimeout, match=r"within 0.5 s \(nothing arrived\)"):
            MBase.open(path, replace(FAST, open_timeout_s=0.5))
    finally:
        stop.set()
        for fd in fds:
            os.close(fd)


# --- writing: non-blocking on a device, whole frames --------------------------------------


def test_a_device_is_written_without_blocking_and_a_url_with_a_bound(board):
    port = open_port(board.port)
    try:
        assert port.write_timeout == 0  # a write returns once the kernel has the bytes
    finally:
        port.close()
    loop = open_port("loop://")
    try:
        assert loop.write_timeout == 1.0  # pyserial's loop:// refuses every write at 0
        write_all(loop, b"\xfa\xfb\x01\x1d\x1e")
        assert loop.read(5) == b"\xfa\xfb\x01\x1d\x1e"
    finally:
        loop.close()


class _Line:
    """A port that takes at most ``per_write`` bytes a write (0: none, a line that is stuck)."""

    def __init__(self, per_write: int) -> None:
        self.per_write = per_write
        self.taken = b""

    def write(self, data: bytes) -> int:
        n = min(self.per_write, len(data))
        self.taken += bytes(data[:n])
        return n


def test_write_all_sends_the_rest_of_a_partial_write():
    line = _Line(2)
    write_all(line, b"\xfa\xfb\x04\x0b\x3b\xc8\x00\x12")
    assert line.taken == b"\xfa\xfb\x04\x0b\x3b\xc8\x00\x12"


def test_write_all_gives_up_on_a_line_that_takes_nothing():
    with pytest.raises(serial.SerialTimeoutException, match="5 bytes not taken by the line"):
        write_all(_Line(0), b"\xfa\xfb\x01\x1d\x1e", timeout_s=0.01)


def test_a_plain_file_is_not_a_port(tmp_path):
    plain = tmp_path / "afile"
    plain.write_text("x", encoding="utf-8")
    with pytest.raises(
        PortError, match=r"not a serial port \(a plain file\?\); use a serial device"
    ):
        open_port(str(plain))


def test_a_directory_is_not_a_port(tmp_path):
    with pytest.raises(PortError, match="a directory, not a serial port; use a serial device"):
        open_port(str(tmp_path))


def test_a_socket_nobody_listens_on_is_refused():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))  # a port that is free, and on which nobody listens
        port = s.getsockname()[1]
    with pytest.raises(PortError, match="connection refused: nothing listens there; check"):
        open_port(f"socket://127.0.0.1:{port}")
