"""The relay between a port and a pty (mbase_driver.passthrough), on real ptys: the production
driver drives the simulated board through it as it does directly; bytes pass unchanged both
ways and are tapped as they pass; a client that goes without a STOP, and the relay's own end,
reach the board as STOP; a port that fails ends the relay; stop() is bounded.

The STOP frame is written out by hand from PROTOCOL.md: header FA FB, length 1, opcode 1D,
check byte (1 + 0x1D) mod 256 = 1E.
"""

import contextlib
import os
import random
import threading
import time
import tty
from dataclasses import replace
from pathlib import Path

import pytest
import serial
from waiting import wait_until

from mbase_driver import BaseConfig, Faults, MBase, PortError, SimulatedBoard
from mbase_driver.capture import TO_BOARD, TO_HOST, read_capture
from mbase_driver.codec import (
    FrameDecoder,
    Stop,
    TransVel,
    decode_command,
    encode_command,
    frame,
)
from mbase_driver.outbox import session_commands
from mbase_driver.passthrough import Passthrough

STOP = b"\xfa\xfb\x01\x1d\x1e"
RELAY_THREADS = {"mbase-relay-host", "mbase-relay-board"}


@pytest.fixture
def board():
    with SimulatedBoard() as b:
        yield b


def relay_threads() -> set[str]:
    return {t.name for t in threading.enumerate()} & RELAY_THREADS


def tapped(relay: Passthrough) -> dict[bytes, list[bytes]]:
    """The relay's bytes each way, kept as the tap hands them over."""
    seen: dict[bytes, list[bytes]] = {TO_BOARD: [], TO_HOST: []}
    relay.tap(lambda stamp_s, direction, data: seen[direction].append(data))
    return seen


def only_stops(data: bytes) -> bool:
    return len(data) % len(STOP) == 0 and data == STOP * (len(data) // len(STOP))


def commands_of(data: bytes) -> list:
    return [decode_command(p) for p in FrameDecoder().feed(data)]


# the watchdogs have tests of their own: here a loaded machine must not trip them
CONFIG = BaseConfig(command_timeout_s=2.0, report_timeout_s=2.0)
TARGET_M = 0.15


def drive(port: str, capture: Path) -> float:
    """Open the driver on ``port``, drive at 0.25 m/s until the odometry shows 0.15 m, stop;
    the odometry's x at rest."""
    with MBase.open(port, replace(CONFIG, capture=str(capture))) as base:
        deadline = time.monotonic() + 10.0
        while base.odometry().x_m < TARGET_M:
            assert time.monotonic() < deadline, "the base did not get to 0.15 m in 10 s"
            base.set_velocity(0.25, 0.0)
            base.wait_for_report(0.5)  # a command at each report
        base.ensure_stopped()
        return base.odometry().x_m


def capture_bytes(path: Path, direction: bytes) -> bytes:
    return b"".join(r.data for r in read_capture(path) if r.direction == direction)


def test_a_driver_through_the_relay_drives_as_directly_and_every_byte_is_relayed(board, tmp_path):
    with SimulatedBoard() as direct_board:
        direct_x = drive(direct_board.port, tmp_path / "direct.bin")
    relay = Passthrough(board.port)
    seen = tapped(relay)  # from the start: the relay's first STOP too
    with relay:
        assert relay_threads() == RELAY_THREADS
        relayed_x = drive(relay.pty_path, tmp_path / "relayed.bin")
        # the driver closed the pty: the relay's own STOP follows its CLOSE_CONTROLLER
        wait_until(lambda: relay.stats().stops_sent > 0, 5.0, what="the relay's STOP")
        stats_before_stop = relay.stats()
    assert relay_threads() == set()

    # past 0.15 m by the stop from 0.25 m/s at 1.5 m/s^2 (2 cm) and the reports' delay
    assert TARGET_M <= direct_x < TARGET_M + 0.08
    assert abs(relayed_x - direct_x) < 0.05
    assert board.true_pose().x_m == pytest.approx(relayed_x, abs=0.01)

    # what the driver wrote reached the port unchanged; only the relay's STOPs were added
    to_board = b"".join(seen[TO_BOARD])
    driver_sent = capture_bytes(tmp_path / "relayed.bin", TO_BOARD)
    at = to_board.find(driver_sent)
    assert at >= 0 and driver_sent
    head, tail = to_board[:at], to_board[at + len(driver_sent) :]
    assert only_stops(head) and head  # the relay stops the base when it starts
    assert only_stops(tail) and tail  # and when the client goes, and at its end
    # ... and the board received exactly what was relayed
    assert [r.command for r in board.received()] == commands_of(to_board)

    # what the driver read is what the relay read from the port, unchanged
    driver_got = capture_bytes(tmp_path / "relayed.bin", TO_HOST)
    assert driver_got and driver_got in b"".join(seen[TO_HOST])
    assert stats_before_stop.clients == 1 and not stats_before_stop.client
    assert stats_before_stop.bytes_dropped == 0
    assert relay.stats().bytes_to_board == len(driver_sent)


@pytest.fixture
def raw_port():
    """A bare pty as the base's port: the test writes and reads the board's side itself."""
    master, slave = os.openpty()
    tty.setraw(slave)
    os.set_blocking(master, False)
    try:
        yield master, os.ttyname(slave)
    finally:
        os.close(master)
        os.close(slave)


def read_fd(fd: int, until, timeout_s: float) -> bytes:
    """What ``fd`` gives until ``until(data)`` holds."""
    got = bytearray()

    def more() -> bool:
        with contextlib.suppress(BlockingIOError):  # nothing more yet
            got.extend(os.read(fd, 65536))
        return until(bytes(got))

    wait_until(more, timeout_s, what="the relayed bytes")
    return bytes(got)


def test_bytes_pass_unchanged_both_ways_and_the_taps_see_them(raw_port):
    board_fd, port = raw_port
    rng = random.Random(7)
    from_board = bytes(rng.randrange(256) for _ in range(5000))
    from_client = bytes(rng.randrange(256) for _ in range(5000))

    def broken_tap(stamp_s, direction, data):
        raise RuntimeError("a tap that fails")

    relay = Passthrough(port)
    relay.tap(broken_tap)
    seen = tapped(relay)
    with relay:
        with serial.Serial(relay.pty_path, 115200, timeout=0.05) as client:
            wait_until(lambda: relay.stats().client, 5.0, what="the relay to see the client")
            for k in range(0, len(from_board), 1000):
                os.write(board_fd, from_board[k : k + 1000])
                got = client.read(1000)
                while len(got) < 1000:
                    more = client.read(1000 - len(got))
                    assert more, "the client's bytes stopped coming"
                    got += more
                assert got == from_board[k : k + 1000]
            client.write(from_client)
            board_got = read_fd(board_fd, lambda got: got.endswith(from_client), 5.0)
        stats = relay.stats()

    # the relay's STOPs (at its start, while no client held the pty) came before the client's
    at = board_got.find(from_client)
    assert only_stops(board_got[:at]) and board_got[:at]
    assert b"".join(seen[TO_HOST]) == from_board
    to_board = b"".join(seen[TO_BOARD])
    at = to_board.find(from_client)
    assert at >= 0 and only_stops(to_board[:at]) and only_stops(to_board[at + len(from_client) :])
    assert stats.bytes_to_host == len(from_board) and stats.bytes_to_board == len(from_client)
    assert stats.tap_errors > 0  # counted, and the relay went on


def raw_client_drives(path: str, speed_mm_s: int) -> serial.Serial:
    """A client that starts a session and commands a speed, as bytes (no driver: it will go
    without sending STOP)."""
    client = serial.Serial(path, 115200, timeout=0.05)
    for command in [*session_commands(BaseConfig()), TransVel(speed_mm_s)]:
        client.write(frame(encode_command(command)))
    client.flush()
    return client


def stops_after_last_motion(board: SimulatedBoard) -> int:
    received = [r.command for r in board.received()]
    last = max(i for i, c in enumerate(received) if isinstance(c, TransVel))
    return sum(isinstance(c, Stop) for c in received[last:])


def test_a_client_that_goes_without_stop_stops_the_board(board):
    with Passthrough(board.port) as relay:
        client = raw_client_drives(relay.pty_path, 300)
        wait_until(lambda: board.wheel_speeds_m_s()[0] > 0.2, 5.0, what="the board to move")
        assert stops_after_last_motion(board) == 0
        client.close()  # gone, as a killed driver goes: no STOP of its own
        wait_until(lambda: not board.moving, 5.0, what="the board to stop")
        assert stops_after_last_motion(board) >= 1

        # the next client to open the pty has the motion again: the relay's STOPs have ended
        with raw_client_drives(relay.pty_path, 200):
            wait_until(lambda: board.wheel_speeds_m_s()[0] > 0.15, 5.0, what="the board again")
            assert stops_after_last_motion(board) == 0
            assert relay.stats().clients == 2
        wait_until(lambda: not board.moving, 5.0, what="the board to stop again")


def test_stop_sends_stop_and_is_bounded_when_no_report_confirms_it(board):
    relay = Passthrough(board.port).start()
    client = raw_client_drives(relay.pty_path, 300)
    try:
        wait_until(lambda: board.wheel_speeds_m_s()[0] > 0.2, 5.0, what="the board to move")
        board.set_faults(Faults(silent=True))  # it obeys, but no report will confirm
        t0 = time.monotonic()
        relay.stop(timeout_s=1.0)
        took_s = time.monotonic() - t0
        t0 = time.monotonic()
        relay.stop(timeout_s=1.0)  # again: nothing to do
        again_s = time.monotonic() - t0
    finally:
        client.close()
        relay.stop()
    assert took_s < 1.5 and again_s < 0.1
    assert relay_threads() == set()
    wait_until(lambda: not board.moving, 5.0, what="the board to stop")
    assert stops_after_last_motion(board) >= 1


def test_a_port_that_fails_ends_the_relay(board):
    with Passthrough(board.port) as relay:
        board.disconnect(60.0)  # the board's pty closes under the relay's port
        wait_until(lambda: relay.error is not None, 5.0, what="the relay to see the failure")
        assert isinstance(relay.error, PortError)
        assert board.port in str(relay.error) and "relay stopped" in str(relay.error)
        wait_until(lambda: relay_threads() == set(), 5.0, what="the relay's threads to end")
        t0 = time.monotonic()
    assert time.monotonic() - t0 < 1.0  # stop() after the failure has nothing to wait for


def test_no_such_port_is_an_error_and_nothing_runs():
    relay = Passthrough("/dev/ttyNOSUCH9")
    with pytest.raises(PortError, match="no such port"):
        relay.start()
    assert relay.pty_path == "" and relay_threads() == set()
    relay.stop()  # nothing to stop
