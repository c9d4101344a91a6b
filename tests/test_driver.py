"""The production driver against the simulated board over a real pseudo-terminal.

Set MAILBOT_TEST_PORT=/dev/ttyUSB0 to run the session and status tests against a real robot
(the base must be on blocks or free to move a few centimetres); without it they use sim://.
Ports opened by URL, and ports that cannot be opened: tests/test_link.py.
"""

import contextlib
import dataclasses
import itertools
import math
import os
import subprocess
import sys
import threading
import time
from dataclasses import replace

import pytest
from waiting import wait_until

from mbase_driver import (
    BaseConfig,
    BaseConfigError,
    CommandError,
    Faults,
    IrReading,
    LinkLostError,
    MBase,
    MBaseError,
    PortError,
    SimBoardConfig,
    SimulatedBoard,
    StopNotConfirmed,
    codec,
)
from mbase_driver.capture import TO_BOARD, TO_HOST, read_capture
from mbase_driver.clock import EPS_S, VirtualClock
from mbase_driver.codec import (
    CloseController,
    EnableMotors,
    OpenController,
    RotVel,
    SetAnalog,
    SetDriftFactor,
    SetPidD,
    SetPidI,
    SetPidP,
    SetRobotWheel,
    SetRobotWidth,
    SetRotAccel,
    SetTransAccel,
    Stop,
    TransVel,
)
from mbase_driver.priority import raise_thread_priority

REAL_PORT = os.environ.get("MAILBOT_TEST_PORT")
FAST = BaseConfig(open_timeout_s=2.0)


@pytest.fixture
def board():
    with SimulatedBoard(SimBoardConfig(seed=3)) as b:
        yield b


def commands(board: SimulatedBoard, since: int = 0) -> list:
    """The commands the board has received, from the ``since``-th on."""
    return [r.command for r in board.received()[since:]]


def drive_for(base: MBase, v: float, w: float, seconds: float) -> None:
    """Command (v, w) every 50 ms (a control loop) for ``seconds``, then stop."""
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        base.set_velocity(v, w)
        time.sleep(0.05)
    base.stop()


def drive_until(base: MBase, v: float, w: float, predicate, timeout_s: float) -> None:
    """Command (v, w) every 50 ms until ``predicate()`` holds; fails at the timeout."""
    deadline = time.monotonic() + timeout_s
    while not predicate():
        if time.monotonic() > deadline:
            pytest.fail(f"driving at ({v}, {w}): condition not met within {timeout_s} s")
        base.set_velocity(v, w)
        time.sleep(0.05)


def at_rest(base: MBase) -> bool:
    """The latest report shows both wheels still: it was made after the robot stopped."""
    w = base.wheel_speeds()
    return w is not None and w.left_m_s == 0.0 and w.right_m_s == 0.0


SESSION = [
    OpenController(),
    Stop(),
    SetTransAccel(500),
    SetRotAccel(100),
    SetDriftFactor(FAST.drift_factor),
    SetRobotWidth(410),
    SetRobotWheel(200),
    SetPidP(10),
    SetPidD(6000),
    SetPidI(10),
    EnableMotors(1),
    SetAnalog(1),
]


def test_session_start_sends_the_protocol_sequence(board, tmp_path):
    capture = tmp_path / "session.bin"
    with MBase.open(board.port, replace(FAST, capture=str(capture))):
        pass
    # close has written STOP, then CLOSE_CONTROLLER; the board reads them a moment later
    wait_until(lambda: commands(board)[-1:] == [CloseController()], 5.0, what="CLOSE arrived")
    received = commands(board)
    assert received[: len(SESSION)] == SESSION
    assert received[-2:] == [Stop(), CloseController()]
    # the capture holds every frame written, in order
    written = b"".join(r.data for r in read_capture(capture) if r.direction == TO_BOARD)
    assert written == b"".join(codec.frame(codec.encode_command(c)) for c in received)


def test_frames_reach_the_board_paced_in_virtual_time():
    """The board sees at least pacing_s between frames (exact in virtual time: the board reads
    each frame at the moment it was written)."""
    clock = VirtualClock()
    with clock, clock.participant():
        board = SimulatedBoard(SimBoardConfig(seed=3), clock=clock).start()
        try:
            with MBase.open(board.port, FAST, clock=clock):
                pass
            clock.settle()
            received = board.received()
        finally:
            board.stop()
    commands = [r.command for r in received]
    # the session, then STOPs (close's, and repeats until a report shows the wheels at rest)
    assert commands[: len(SESSION)] == SESSION and commands[-1] == CloseController()
    assert set(commands[len(SESSION) : -1]) == {Stop()}
    gaps = [b.stamp_s - a.stamp_s for a, b in itertools.pairwise(received)]
    assert min(gaps) >= FAST.pacing_s - 1e-9


def test_open_reads_state_in_si(board):
    with MBase.open(board.port, FAST) as base:
        assert base.wait_for_report(1.0)
        odo = base.odometry()
        assert (odo.x_m, odo.y_m, odo.yaw_rad) == (0.0, 0.0, 0.0)
        # 12.8 V full battery, through the 12-bit ADC and the divider, back to volts
        assert base.battery().volts == pytest.approx(12.8, abs=0.01)
        wait_until(lambda: base.ir() is not None, 1.0)
        assert base.ir().analog_v == pytest.approx((200 * 5 / 4096,) * 3)
        assert not base.ir().obstacle
        assert base.link_up


def test_drive_one_metre_and_turn_ninety_degrees(board):
    cfg = replace(FAST, max_speed_m_s=0.5, trans_accel_m_s2=1.0)
    with MBase.open(board.port, cfg) as base:
        # 1 m: accelerate at 1 m/s^2 to 0.5 m/s (0.125 m), cruise, stop near 1 m
        drive_for(base, 0.5, 0.0, 2.05)
        wait_until(lambda: at_rest(base), 5.0, what="a report of the robot at rest")
        odo, true = base.odometry(), board.true_pose()
        assert 0.9 < true.x_m < 1.15
        # odometry agrees with the truth within the simulated slip, drift and 1 mm rounding
        assert odo.x_m == pytest.approx(true.x_m, abs=0.02)
        assert odo.y_m == pytest.approx(true.y_m, abs=0.02)
        yaw0 = true.yaw_rad
        drive_for(base, 0.0, math.radians(45), 2.0)
        wait_until(lambda: at_rest(base), 5.0, what="a report of the robot at rest")
        odo, true = base.odometry(), board.true_pose()
        turned = math.degrees(true.yaw_rad - yaw0)
        assert 80 < turned < 100
        assert math.degrees(odo.yaw_rad) == pytest.approx(math.degrees(true.yaw_rad), abs=2.0)
        # the board reports whole degrees
        assert math.degrees(odo.yaw_rad) == pytest.approx(round(math.degrees(odo.yaw_rad)))


def test_velocity_is_clamped_to_the_limits(board):
    cfg = replace(FAST, max_speed_m_s=0.3, max_turn_rad_s=math.radians(30))
    with MBase.open(board.port, cfg) as base:
        assert base.set_velocity(2.0, -5.0) == pytest.approx((0.3, -math.radians(30)))
        wait_until(lambda: RotVel(-30) in commands(board), 5.0, what="RotVel(-30) arrived")
        assert TransVel(300) in commands(board)  # it went out first, on the same line
        base.stop()


def test_non_finite_velocity_is_refused(board):
    with MBase.open(board.port, FAST) as base, pytest.raises(CommandError, match="finite"):
        base.set_velocity(math.nan, 0.0)


def stops_after(board: SimulatedBoard, t_s: float) -> list:
    """The STOP commands the board received after monotonic time ``t_s``."""
    return [r for r in board.received() if isinstance(r.command, Stop) and r.stamp_s > t_s]


def test_watchdog_stops_when_the_caller_goes_silent(board):
    with MBase.open(board.port, FAST) as base:
        base.set_velocity(0.3, 0.0)
        last_call = time.monotonic()
        wait_until(lambda: board.moving, 5.0, what="the board moving")
        # the driver counts the timeout, then its STOP crosses the pty: wait for the board
        wait_until(lambda: stops_after(board, last_call), 5.0, what="the watchdog's STOP")
        assert base.stats().command_timeouts == 1
        # timed where it matters: the STOP's arrival at the board, after the caller's last call
        assert stops_after(board, last_call)[0].stamp_s - last_call <= 0.6
        wait_until(lambda: not board.moving, 5.0, what="the board at rest")


def test_watchdog_stops_when_the_board_goes_silent(board):
    with MBase.open(board.port, FAST) as base:
        drive_until = time.monotonic() + 0.4
        while time.monotonic() < drive_until:
            base.set_velocity(0.3, 0.0)
            time.sleep(0.05)
        board.set_faults(Faults(silent=True))
        silent_since = time.monotonic()
        keep_driving = threading.Event()

        def caller():
            while not keep_driving.is_set():
                base.set_velocity(0.3, 0.0)  # the caller keeps commanding; the board is mute
                time.sleep(0.05)

        t = threading.Thread(target=caller, name="test-caller")
        t.start()
        try:
            wait_until(lambda: stops_after(board, silent_since), 5.0, what="the watchdog's STOP")
            assert base.stats().report_timeouts == 1
            assert stops_after(board, silent_since)[0].stamp_s - silent_since <= 0.6
            # after the STOP's slot the link is dropped, to reconnect
            wait_until(lambda: not base.link_up, 5.0, what="the link marked down")
        finally:
            keep_driving.set()
            t.join(5.0)
        board.set_faults(Faults())
        # the reconnect is counted just after the link is marked up: wait for the count
        wait_until(lambda: base.stats().reconnects >= 1, 10.0, what="a reconnect")
        assert base.stats().reconnects == 1 and base.link_up


def new_session(board: SimulatedBoard) -> list:
    """The commands the board received since the last OPEN_CONTROLLER."""
    received = commands(board)
    opens = [i for i, c in enumerate(received) if c == OpenController()]
    return received[opens[-1] :] if opens else []


def test_reconnect_after_disconnect_and_stay_stopped(board):
    with MBase.open(board.port, FAST) as base:
        drive_for(base, 0.2, 0.0, 0.3)
        base.set_velocity(0.2, 0.0)
        board.disconnect(0.8)
        wait_until(lambda: not base.link_up, 5.0, what="the link marked down")
        wait_until(lambda: base.stats().reconnects >= 1, 10.0, what="a reconnect")
        assert base.stats().reconnects == 1 and base.link_up
        # the new session is the protocol's start, with its STOP; it crosses the pty a moment
        # after the driver has written it
        wait_until(lambda: len(new_session(board)) >= len(SESSION), 5.0, what="the session")
        assert new_session(board)[: len(SESSION)] == SESSION
        time.sleep(0.4)  # the caller says nothing for 0.4 s: the base must stay stopped
        assert not board.moving
        assert not [c for c in new_session(board) if isinstance(c, TransVel | RotVel)]
        drive_for(base, 0.2, 0.0, 0.3)
        wait_until(lambda: TransVel(200) in new_session(board), 5.0, what="TransVel(200)")


def after_drive(board: SimulatedBoard, since: int) -> list:
    """What the board received after the first TransVel(400) from the ``since``-th command."""
    received = commands(board, since)
    return received[received.index(TransVel(400)) + 1 :] if TransVel(400) in received else []


def test_stop_one_millisecond_after_a_drive_command_reaches_the_board(board):
    with MBase.open(board.port, FAST) as base:
        for _ in range(20):
            before = len(board.received())
            base.set_velocity(0.4, 0.2)
            wait_until(lambda n=before: TransVel(400) in commands(board, n), 5.0, what="TransVel")
            time.sleep(0.001)  # the stimulus: a stop 1 ms after the drive command arrived
            base.stop()
            # a STOP arrives after it, and after that STOP nothing but STOPs (refreshes)
            wait_until(lambda n=before: Stop() in after_drive(board, n), 5.0, what="the STOP")
            tail = after_drive(board, before)
            assert not [c for c in tail[tail.index(Stop()) :] if c != Stop()]
        wait_until(lambda: not board.moving, 5.0, what="the board at rest")


def test_newest_command_wins_within_a_slot(board):
    with MBase.open(board.port, FAST) as base:
        before = len(board.received())
        t0 = time.monotonic()
        for mm_s in range(100, 200, 10):
            base.set_velocity(mm_s / 1000, 0.0)
        calls_s = time.monotonic() - t0
        wait_until(lambda: TransVel(190) in commands(board, before), 5.0, what="the newest")
        trans = [c.value for c in commands(board, before) if isinstance(c, TransVel)]
        older = trans[: trans.index(190)]
        # coalesced, not queued ten deep: while the calls ran, the writer had one slot free
        # and then one per pacing_s (timed by the caller, whom the writer cannot outrun)
        assert len(older) <= 1 + int(calls_s / (FAST.pacing_s - EPS_S))
        assert older == sorted(older) and all(v < 190 for v in older)
        assert set(trans[trans.index(190) :]) == {190}  # and nothing older after it
        base.stop()


def test_keeps_working_with_one_percent_of_bytes_corrupted(board):
    # 1 % of the bytes flipped loses a 24-byte motor frame 21 % of the time; at 10 reports/s,
    # four lost in a row leave a 0.5 s gap (the default report timeout) in about 4 % of
    # 3-second runs, five in 1 %, and the watchdog then rightly reconnects. Tested here: the
    # decoder and the session survive the corruption, so the report watchdog gets 2 s (19
    # frames lost in a row: never).
    with MBase.open(board.port, replace(FAST, report_timeout_s=2.0)) as base:
        board.set_faults(Faults(flip_prob=0.01))
        start = base.stats()
        end = time.monotonic() + 3.0
        while time.monotonic() < end:
            base.set_velocity(0.2, 0.0)
            time.sleep(0.05)
        base.stop()
        stats = base.stats()
        assert stats.link_up and stats.reconnects == 0
        assert stats.frames_received - start.frames_received >= 15
        assert stats.bad_checksum + stats.bad_length > start.bad_checksum + start.bad_length
        assert stats.skipped_bytes > start.skipped_bytes
        board.set_faults(Faults())
        wait_until(lambda: not board.moving, 5.0, what="the board at rest")  # STOP, or its refresh
        assert board.true_pose().x_m > 0.3


def test_subscribers_get_reports_and_a_failing_one_is_contained(board):
    got = []
    with MBase.open(board.port, FAST) as base:
        unsubscribe = base.subscribe(lambda t, r: got.append((t, r)))
        base.subscribe(lambda t, r: 1 / 0)
        wait_until(lambda: len(got) >= 3, 5.0, what="three reports")
        unsubscribe()
        n = len(got)
        errors = base.stats().callback_errors
        # two more reports handled (the failing subscriber still counts them) ...
        wait_until(lambda: base.stats().callback_errors >= errors + 2, 5.0, what="2 reports")
        # ... and the unsubscribed one got at most the report being handled as it left
        assert len(got) <= n + 1
        assert base.wait_for_report(5.0)  # the reader thread is still alive


def test_taps_see_the_bytes_the_capture_file_records_and_a_failing_one_is_contained(
    board, tmp_path
):
    capture = tmp_path / "link.mbcap"
    tapped: dict[bytes, bytearray] = {TO_BOARD: bytearray(), TO_HOST: bytearray()}
    stamps = []

    def tap(stamp_s: float, direction: bytes, data: bytes) -> None:
        stamps.append(stamp_s)
        tapped[direction] += data

    with MBase.open(board.port, replace(FAST, capture=str(capture))) as base:
        base.tap(tap)
        untap = base.tap(lambda t, d, b: 1 / 0)
        base.set_velocity(0.1, 0.0)
        wait_until(lambda: len(tapped[TO_HOST]) > 200, 5.0, what="reports through the tap")
        untap()
        errors = base.stats().callback_errors
        base.stop()
        assert base.wait_for_report(5.0)
        assert base.stats().callback_errors == errors  # the failing tap is gone
        assert errors > 0
    recorded: dict[bytes, bytearray] = {TO_BOARD: bytearray(), TO_HOST: bytearray()}
    for record in read_capture(capture):
        recorded[record.direction] += record.data
    # the tap came in after the session's first bytes: what it saw is the capture's tail
    for direction in (TO_BOARD, TO_HOST):
        assert tapped[direction] and recorded[direction].endswith(tapped[direction])
    assert all(isinstance(t, float) for t in stamps)


def test_ir_obstacle_from_the_world(tmp_path):
    def world(pose):
        near = pose.x_m > 0.05
        return IrReading((1800 if near else 300, 300, 300), (1 if near else 0, 0))

    with SimulatedBoard(ir_source=world) as b, MBase.open(b.port, FAST) as base:
        wait_until(lambda: base.ir() is not None, 5.0, what="an IR report")
        assert not base.ir().obstacle
        drive_for(base, 0.3, 0.0, 0.6)
        wait_until(lambda: base.ir().obstacle, 5.0, what="an obstacle")
        assert base.ir().analog_obstacle == (True, False, False)
        assert base.ir().digital_obstacle == (True, False)


def test_wheel_order_and_yaw_sign_are_configuration(board):
    cfg = replace(FAST, wheels_swapped=True, yaw_rate_sign=-1)
    with MBase.open(board.port, cfg) as base:
        seen = []

        def turning() -> bool:
            w = base.wheel_speeds()
            if w is not None and w.left_m_s != 0.0 and w.right_m_s != 0.0:
                seen.append(w)
            return len(seen) >= 3  # a few reports into the turn

        # counter-clockwise: right wheel forward
        drive_until(base, 0.0, math.radians(40), turning, 5.0)
        w = seen[-1]
        # swapped: the wire's left field (backwards) is read as the right wheel
        assert w.right_m_s < 0 < w.left_m_s
        # yaw rate = -1 * (right - left) / wheelbase: positive again
        assert w.yaw_rate_rad_s == pytest.approx(-(w.right_m_s - w.left_m_s) / 0.41)
        assert w.yaw_rate_rad_s > 0
        base.stop()


# --- layering: the driver does not need the simulator --------------------------------------


def _modules_after(statement: str) -> set[str]:
    """The modules a fresh interpreter has loaded after running ``statement``."""
    code = f"import sys\n{statement}\nprint(' '.join(sys.modules))"
    done = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=60, check=True
    )
    return set(done.stdout.split())


def test_importing_the_driver_does_not_import_the_simulator():
    loaded = _modules_after("import mbase_driver.driver")
    assert "mbase_driver.driver" in loaded
    assert not {"mbase_driver.sim_board", "mbase_driver.sim_kinematics"} & loaded


def test_the_driver_module_exports_what_it_defines():
    import mbase_driver.driver as driver

    assert sorted(driver.__all__) == ["MBase", "PortError", "ReportCallback"]
    assert all(hasattr(driver, name) for name in driver.__all__)


def test_the_package_face_imports_the_simulator_on_first_use():
    loaded = _modules_after("import mbase_driver\nassert mbase_driver.SimulatedBoard")
    assert "mbase_driver.sim_board" in loaded
    import mbase_driver

    assert {"Faults", "IrReading", "Pose2D", "SimulatedBoard"} <= set(dir(mbase_driver))
    with pytest.raises(AttributeError, match="no attribute 'Nonesuch'"):
        _ = mbase_driver.Nonesuch


def test_resolving_devices_and_pyserial_urls_does_not_import_the_simulator():
    loaded = _modules_after(
        "from mbase_driver.clock import Clock\n"
        "from mbase_driver.link import Endpoint, resolve_url\n"
        "for url in ('/dev/ttyUSB0', 'loop://', 'socket://127.0.0.1:9', '/tmp/odd://name'):\n"
        "    assert resolve_url(url, Clock()) == Endpoint(url, None), url\n"
    )
    assert "mbase_driver.link" in loaded and "mbase_driver.sim_board" not in loaded


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"max_speed_m_s": 3.0}, r"\[base\] max_speed_m_s = 3.0"),
        ({"wheel_diameter_m": 0.0}, r"\[base\] wheel_diameter_m = 0.0"),
        ({"yaw_rate_sign": 2}, r"\[base\] yaw_rate_sign = 2"),
        ({"pid_p": -1}, r"\[base\] pid_p = -1"),
        ({"port": ""}, r"\[base\] port = ''"),
        ({"reconnect_min_s": 5.0, "reconnect_max_s": 1.0}, "must not exceed reconnect_max_s"),
    ],
)
def test_config_out_of_range(kwargs, message):
    with pytest.raises(BaseConfigError, match=message):
        BaseConfig(**kwargs)


_NUMBERS = [f.name for f in dataclasses.fields(BaseConfig) if f.type in (int, float)]


@pytest.mark.parametrize("name", _NUMBERS)
@pytest.mark.parametrize("value", [math.nan, math.inf, -math.inf, 1e308])
def test_every_number_of_the_config_has_a_finite_range(name, value):
    with pytest.raises(BaseConfigError, match=rf"\[base\] {name} = "):
        BaseConfig(**{name: value})


def test_a_whole_number_setting_refuses_a_fraction():
    with pytest.raises(BaseConfigError, match=r"pid_p = 1.5: use a whole number from 0 to 65535"):
        BaseConfig(pid_p=1.5)


# --- a STOP holds: repeated until the reports confirm it ------------------------------------


@contextlib.contextmanager
def virtual_base(cfg: BaseConfig = FAST):
    """(clock, board, base) in virtual time: exact stamps at the board, a repeatable run."""
    clock = VirtualClock()
    with clock, clock.participant():
        board = SimulatedBoard(SimBoardConfig(seed=3), clock=clock).start()
        try:
            with MBase.open(board.port, cfg, clock=clock) as base:
                yield clock, board, base
        finally:
            board.stop()


def drive_virtual(clock: VirtualClock, base: MBase, v: float, seconds: float) -> None:
    """Command (v, 0) every 50 ms of virtual time for ``seconds``."""
    for _ in range(round(seconds / 0.05)):
        base.set_velocity(v, 0.0)
        clock.sleep(0.05)


def wait_virtual(clock: VirtualClock, predicate, bound_s: float) -> float:
    """Sleep 10 ms of virtual time at a time until ``predicate()``; the virtual time then."""
    end = clock.now() + bound_s
    while not predicate():
        assert clock.now() < end, f"not within {bound_s} s of virtual time"
        clock.sleep(0.01)
    return clock.now()


def stop_stamps(board: SimulatedBoard, since_s: float) -> list[float]:
    return [r.stamp_s for r in board.received() if r.command == Stop() and r.stamp_s > since_s]


def test_a_lost_stop_is_repaired_within_the_burst_not_a_refresh_later():
    with virtual_base() as (clock, board, base):
        drive_virtual(clock, base, 0.3, 1.0)
        board.set_faults(Faults(drop_prob=1.0, to_host=False))  # the board hears nothing
        t_stop = clock.now()
        base.stop()
        clock.sleep(0.02)  # the first STOP (and perhaps the second) goes out, and is lost
        board.set_faults(Faults())
        wait_virtual(clock, lambda: base.at_rest, 3.0)
        assert not board.moving
        first = stop_stamps(board, t_stop)[0]
    # the repeats come a slot or two apart: the next one is at most 2 slots after the window
    # (a refresh would have come 0.2 s after the lost one)
    assert first - t_stop <= 0.02 + 2 * FAST.pacing_s + 1e-6


def test_the_repeats_end_once_a_report_shows_the_wheels_at_rest():
    with virtual_base() as (clock, board, base):
        drive_virtual(clock, base, 0.3, 1.0)
        t_stop = clock.now()
        base.stop()
        t_rest = wait_virtual(clock, lambda: base.at_rest, 3.0)
        assert not board.moving  # the board's own state agrees with its reports
        clock.sleep(1.0)
        clock.settle()
        stops = stop_stamps(board, t_stop)
    before = [t for t in stops if t <= t_rest]
    assert len(before) >= 3  # repeated while the base decelerated (0.2 s from 0.3 m/s)
    assert before[1] - before[0] == pytest.approx(FAST.pacing_s, abs=1e-6)
    # after the confirmation, only the refresh of the current motion (a STOP)
    tail = [before[-1], *(t for t in stops if t > t_rest)]
    assert len(tail) >= 4
    assert all(b - a >= FAST.refresh_s - 1e-6 for a, b in itertools.pairwise(tail))


def test_close_waits_for_the_reports_to_confirm_the_stop():
    with virtual_base() as (clock, board, base):
        drive_virtual(clock, base, 0.3, 1.0)
        assert board.moving
        base.close()  # STOP, then (at rest) CLOSE_CONTROLLER
        assert not board.moving
        assert commands(board)[-1] == CloseController()


def test_ensure_stopped_raises_when_the_reports_never_show_rest():
    with virtual_base() as (clock, board, base):
        drive_virtual(clock, base, 0.3, 1.0)
        board.set_faults(Faults(deaf=True))  # reports flow, commands are ignored: it drives on
        with pytest.raises(StopNotConfirmed, match="no report showed both wheels at rest"):
            base.ensure_stopped(0.5)
        assert base.link_up
        board.set_faults(Faults())
        base.ensure_stopped(2.0)  # the repeats go on: heard again, it stops
        assert not board.moving


def test_ensure_stopped_returns_at_once_when_at_rest():
    with virtual_base() as (clock, _, base):
        drive_virtual(clock, base, 0.3, 0.5)
        base.ensure_stopped(3.0)
        t0 = clock.now()
        base.ensure_stopped(3.0)  # nothing commanded since: confirmed already
        assert clock.now() == t0


def test_ensure_stopped_with_the_link_gone_raises_link_lost(board):
    with MBase.open(board.port, FAST) as base:
        drive_until(base, 0.2, 0.0, lambda: board.moving, 5.0)
        board.disconnect(1e9)  # the pty never comes back
        wait_until(lambda: not base.link_up, 5.0, what="the link marked down")
        with pytest.raises(LinkLostError, match="may still be moving at its last velocity") as e:
            base.ensure_stopped(0.3)
    assert isinstance(e.value, PortError) and isinstance(e.value, MBaseError)
    assert "not back within 0.3 s" in str(e.value) and "emergency stop" in str(e.value)


def _policy_a_thread_can_get() -> int:
    got = []

    def probe() -> None:
        raise_thread_priority()
        got.append(os.sched_getscheduler(threading.get_native_id()))

    t = threading.Thread(target=probe, name="test-priority-probe")
    t.start()
    t.join(5)
    return got[0]


def test_the_writer_and_the_watchdog_ask_for_priority_in_real_time_only(board):
    expected = _policy_a_thread_can_get()  # SCHED_RR where allowed, else what it was
    with MBase.open(board.port, FAST):
        threads = {t.name: t for t in threading.enumerate()}
        for name in ("mbase-writer", "mbase-watchdog"):
            assert os.sched_getscheduler(threads[name].native_id) == expected, name
        assert os.sched_getscheduler(threads["mbase-reader"].native_id) == os.SCHED_OTHER
    with virtual_base():
        writer = next(t for t in threading.enumerate() if t.name == "mbase-writer")
        assert os.sched_getscheduler(writer.native_id) == os.SCHED_OTHER


# --- the same tests on any base: the simulated one, or a real one at MAILBOT_TEST_PORT ------


@pytest.fixture
def any_port():
    """MAILBOT_TEST_PORT when set (a real robot, free to roll a few centimetres), else a sim."""
    if REAL_PORT:
        yield REAL_PORT
        return
    with SimulatedBoard(SimBoardConfig(seed=5)) as b:
        yield b.port


def test_any_base_session_reports_and_battery(any_port):
    with MBase.open(any_port, BaseConfig()) as base:
        assert base.wait_for_report(5.0) and base.link_up
        assert 9.0 < base.battery().volts < 15.0
        stats = base.stats()
        assert stats.frames_received >= 1 and stats.frames_sent >= 12


def test_any_base_drives_a_little_and_stops(any_port):
    with MBase.open(any_port, BaseConfig(max_speed_m_s=0.15)) as base:
        assert base.wait_for_report(5.0)
        x0 = base.odometry().x_m
        drive_for(base, 0.1, 0.0, 0.8)
        wait_until(lambda: at_rest(base), 5.0, 0.02, what="a report of the robot at rest")
        assert base.odometry().x_m - x0 > 0.01


def test_any_base_watchdog_stops_a_silent_caller(any_port):
    with MBase.open(any_port, BaseConfig(max_speed_m_s=0.15)) as base:
        assert base.wait_for_report(5.0)
        base.set_velocity(0.1, 0.0)
        wait_until(lambda: base.wheel_speeds().speed_m_s > 0.0, 5.0, 0.02, what="moving")
        wait_until(lambda: base.stats().command_timeouts == 1, 5.0, what="the watchdog")
        wait_until(lambda: at_rest(base), 5.0, 0.02, what="a report of the robot at rest")
