"""Tests of the simulated board: its kinematics (pure) and its behaviour on the wire."""

import dataclasses
import itertools
import math
import os
import time
from collections.abc import Callable
from pathlib import Path

import pytest
import serial
from hypothesis import given, settings
from hypothesis import strategies as st
from waiting import wait_until

from mbase_driver import codec
from mbase_driver.capture import TO_HOST
from mbase_driver.clock import VirtualClock
from mbase_driver.codec import (
    BATTERY_V_PER_COUNT,
    AnalogReport,
    DecoderStats,
    EnableMotors,
    FrameDecoder,
    MotorReport,
    RotVel,
    SetAnalog,
    SetOdom,
    SetTransAccel,
    Stop,
    TransVel,
)
from mbase_driver.config import SimBoardConfig
from mbase_driver.errors import BaseConfigError
from mbase_driver.sim_board import Faults, SimulatedBoard
from mbase_driver.sim_kinematics import Kinematics, Pose2D, wrap_angle

EXACT = SimBoardConfig(wheel_scale_error=0.0, slip_sigma=0.0)


def ready(k: Kinematics, accel_mm_s2: float = 1000.0) -> Kinematics:
    k.accel_mm_s2 = accel_mm_s2
    k.motors_enabled = True
    return k


def run(k: Kinematics, seconds: float, dt: float = 0.005) -> None:
    for _ in range(round(seconds / dt)):
        k.step(dt)


def test_no_motion_before_set_trans_accel():
    k = Kinematics(EXACT)
    k.motors_enabled = True
    k.target_mm_s = 300
    run(k, 1.0)
    assert k.true_pose() == Pose2D(0.0, 0.0, 0.0)
    k.accel_mm_s2 = 500
    run(k, 1.0)
    assert k.true_pose().x_m > 0.1


def test_no_motion_with_motors_disabled():
    k = Kinematics(EXACT)
    k.accel_mm_s2 = 500
    k.target_mm_s = 300
    run(k, 1.0)
    assert k.true_pose().x_m == 0.0


def test_acceleration_limit_and_distance():
    # 0 -> 400 mm/s at 1000 mm/s^2 takes 0.4 s and 80 mm; then 0.6 s at 400 mm/s is 240 mm
    k = ready(Kinematics(EXACT))
    k.target_mm_s = 400
    run(k, 0.2)
    assert k.wheel_speeds_mm_s()[0] == pytest.approx(200, abs=1)
    run(k, 0.8)
    assert k.true_pose().x_m == pytest.approx(0.080 + 0.240, abs=0.002)


def test_turn_in_place_rate():
    # 90 deg/s commanded, reached after 0.41*pi/2/2 m / 1 m/s^2 ~ 0.32 s of ramp
    k = ready(Kinematics(EXACT), 1000)
    k.target_deg_s = 90
    run(k, 2.0)
    w = k.wheel_speeds_mm_s()
    assert w[1] == pytest.approx(-w[0]) and w[1] == pytest.approx(math.radians(90) * 205)
    ramp_s = math.radians(90) * 205 / 1000
    expected_deg = 90 * (2.0 - ramp_s / 2)
    assert math.degrees(k.true[2]) == pytest.approx(expected_deg, abs=0.5)


def test_encoder_quantisation():
    # one wheel revolution = 500 * 19.7 = 9850 counts; a 0.2 m wheel moves pi*0.2 m per turn
    k = ready(Kinematics(EXACT))
    assert k.counts_per_rev == pytest.approx(9850)
    k.target_mm_s = 200
    run(k, 0.013)
    ticks_m = math.pi * 0.2 / 9850
    assert (k.odom[0] / 1000) % ticks_m == pytest.approx(0, abs=1e-12) or math.isclose(
        (k.odom[0] / 1000) % ticks_m, ticks_m, abs_tol=1e-12
    )
    assert abs(k.odom[0] / 1000 - k.true[0]) <= ticks_m


def test_odometry_drifts_with_a_wheel_scale_error():
    # the right wheel is 1 % larger than the board thinks: the robot curves left, the board's
    # odometry (from encoder ticks) believes it went straight
    k = ready(Kinematics(SimBoardConfig(wheel_scale_error=0.01, slip_sigma=0.0)))
    k.target_mm_s = 400
    run(k, 3.0)
    assert k.odom[2] == pytest.approx(0.0, abs=1e-9)
    assert k.true[2] > 0.02 and k.true[1] > 0.005


def test_stop_decelerates_at_the_hardest_rate():
    k = ready(Kinematics(EXACT), 500)
    k.target_mm_s = 450
    run(k, 1.0)
    k.stopping = True
    run(k, 0.3)  # 450 mm/s at 1500 mm/s^2 stops in 0.3 s
    assert k.wheel_speeds_mm_s() == pytest.approx((0.0, 0.0), abs=1e-6)


def test_battery_discharges_more_when_driving():
    idle = Kinematics(EXACT)
    run(idle, 10.0, 0.05)
    moving = ready(Kinematics(EXACT))
    moving.target_mm_s = 1000
    run(moving, 10.0, 0.05)
    full = EXACT.battery_full_v
    assert full - idle.battery_v == pytest.approx(0.6 * 10 / 3600, rel=1e-6)
    assert full - moving.battery_v > 2 * (full - idle.battery_v)


def test_sim_config_rejects_bad_values():
    with pytest.raises(BaseConfigError, match=r"\[sim_board\] report_rate_hz = 0"):
        SimBoardConfig(report_rate_hz=0)
    with pytest.raises(BaseConfigError, match=r"slip_sigma = -0.1"):
        SimBoardConfig(slip_sigma=-0.1)
    with pytest.raises(BaseConfigError, match=r"wheel_scale_error = 0\.5"):
        SimBoardConfig(wheel_scale_error=0.5)
    with pytest.raises(BaseConfigError, match=r"physics_rate_hz = 1e\+308: use a value from 10"):
        SimBoardConfig(physics_rate_hz=1e308)  # it hung the board's thread at 100 % CPU
    with pytest.raises(BaseConfigError, match=r"seed = -1: use a whole number from 0"):
        SimBoardConfig(seed=-1)


@pytest.mark.parametrize("name", [f.name for f in dataclasses.fields(SimBoardConfig)])
@pytest.mark.parametrize("value", [math.nan, math.inf, -math.inf, 1e308])
def test_every_number_of_the_sim_config_has_a_finite_range(name, value):
    with pytest.raises(BaseConfigError, match=rf"\[sim_board\] {name} = "):
        SimBoardConfig(**{name: value})


# --- on the wire -------------------------------------------------------------------------


def collect(port: serial.Serial, seconds: float) -> list:
    """The reports that arrive in ``seconds`` (a window of observation, not a wait)."""
    decoder = FrameDecoder()
    end = time.monotonic() + seconds
    out = []
    while time.monotonic() < end:
        out += [codec.decode_report(p) for p in decoder.feed(port.read(512))]
    return out


def collect_until(port: serial.Serial, done: Callable[[list], bool], timeout_s: float) -> list:
    """The reports that arrive until ``done(reports)`` holds; fails the test at the timeout."""
    decoder = FrameDecoder()
    out: list = []

    def arrived() -> bool:
        out.extend(codec.decode_report(p) for p in decoder.feed(port.read(512)))
        return done(out)

    wait_until(arrived, timeout_s, step_s=0.0, what="the reports waited for")
    return out


def drain(port: serial.Serial, quiet_s: float = 0.1, timeout_s: float = 5.0) -> None:
    """Read until nothing has arrived for ``quiet_s``: what was on the line has come."""
    last = [time.monotonic()]

    def quiet() -> bool:
        if port.read(512):
            last[0] = time.monotonic()
        return time.monotonic() - last[0] >= quiet_s

    wait_until(quiet, timeout_s, step_s=0.0, what=f"{quiet_s} s without bytes")


def send(port: serial.Serial, *commands) -> None:
    for c in commands:
        port.write(codec.frame(codec.encode_command(c)))
        time.sleep(0.016)  # the driver's pacing: the board's buffer is small


def test_reports_at_the_configured_rate_before_any_session():
    with SimulatedBoard(SimBoardConfig(report_rate_hz=20)) as board:
        port = serial.Serial(board.port, 115200, timeout=0.02)
        reports = collect(port, 1.0)
        port.close()
    motors = [r for r in reports if isinstance(r, MotorReport)]
    assert 17 <= len(motors) <= 22
    assert all(r.battery_raw == round(12.8 / BATTERY_V_PER_COUNT) for r in motors)
    assert not [r for r in reports if not isinstance(r, MotorReport)]  # no IR before SET_ANALOG


def test_board_moves_only_after_set_trans_accel_and_reports_ir():
    with SimulatedBoard() as board:
        port = serial.Serial(board.port, 115200, timeout=0.02)
        send(port, EnableMotors(1), TransVel(300))
        wait_until(lambda: len(board.received()) == 2, 5.0, what="both commands received")
        time.sleep(0.3)  # the stimulus: 0.3 s with a speed commanded but no acceleration
        assert not board.moving
        send(port, SetTransAccel(500), TransVel(300), SetAnalog(1))
        wait_until(lambda: board.moving, 5.0, what="the board moving")
        collect_until(port, lambda rs: any(isinstance(r, AnalogReport) for r in rs), 5.0)
        send(port, Stop())
        wait_until(lambda: not board.moving, 5.0, what="the board at rest")
        port.close()


def test_set_odom_and_whole_degree_heading():
    with SimulatedBoard() as board:
        port = serial.Serial(board.port, 115200, timeout=0.02)
        send(port, SetOdom(1234, -567, 45))

        def set_odom_reported(reports: list) -> bool:
            return any(
                isinstance(r, MotorReport) and (r.x_mm, r.y_mm, r.heading_deg) == (1234, -567, 45)
                for r in reports
            )

        collect_until(port, set_odom_reported, 5.0)
        port.close()


def test_faults_corrupt_bytes_and_silence():
    with SimulatedBoard(SimBoardConfig(report_rate_hz=50)) as board:
        port = serial.Serial(board.port, 115200, timeout=0.02)
        board.set_faults(Faults(flip_prob=0.05))
        decoder = FrameDecoder()
        end = time.monotonic() + 1.0
        while time.monotonic() < end:
            decoder.feed(port.read(512))
        assert decoder.stats.bad_checksum + decoder.stats.bad_length > 0
        assert decoder.stats.frames > 0
        board.set_faults(Faults(silent=True))
        drain(port)  # reports written before the board fell silent are still on the line
        assert collect(port, 0.3) == []
        board.set_faults(Faults(drop_prob=1.0))
        assert collect(port, 0.3) == []
        port.close()


def test_deaf_board_ignores_commands():
    with SimulatedBoard() as board:
        port = serial.Serial(board.port, 115200, timeout=0.02)
        board.set_faults(Faults(deaf=True))
        send(port, SetTransAccel(500), EnableMotors(1), TransVel(300))
        time.sleep(0.2)  # a window of observation: nothing may be obeyed in it
        assert board.received() == []
        port.close()


def test_bad_commands_are_counted_not_obeyed():
    with SimulatedBoard() as board:
        port = serial.Serial(board.port, 115200, timeout=0.02)
        port.write(codec.frame(b"\x99\x01"))  # unknown opcode
        bad = bytearray(codec.frame(codec.encode_command(RotVel(30))))
        bad[-1] ^= 1
        port.write(bytes(bad))
        wait_until(lambda: board.bad_commands == 2, 5.0, what="both bad frames counted")
        assert board.received() == []
        port.close()


def test_disconnect_and_come_back_on_a_new_pty():
    with SimulatedBoard() as board:
        first = os.path.realpath(board.port)
        port = serial.Serial(board.port, 115200, timeout=0.02)
        board.disconnect(0.3)
        assert not Path(board.port).exists()

        def read_fails() -> bool:
            try:
                port.read(64)
            except serial.SerialException:
                return True
            return False

        wait_until(read_fails, 5.0, what="a read failing on the closed pty")
        port.close()
        wait_until(lambda: Path(board.port).exists(), 5.0, what="the board back on a new pty")
        second = os.path.realpath(board.port)
        port = serial.Serial(board.port, 115200, timeout=0.02)
        collect_until(port, lambda rs: any(isinstance(r, MotorReport) for r in rs), 5.0)
        port.close()
    assert first.startswith("/dev/pts/") and second.startswith("/dev/pts/")


def read_in_virtual_time(
    clock: VirtualClock, port: serial.Serial, seconds: float
) -> tuple[list[tuple[float, bytes]], DecoderStats]:
    """(virtual arrival time, payload) of every frame that arrives in ``seconds`` of virtual
    time, and the decoder's counts. The caller takes part in the clock; like the driver, it
    accounts for the bytes it takes off the line, so each frame is stamped at the virtual
    moment the board wrote it, however late the scheduler runs this thread."""
    decoder = FrameDecoder()
    end = clock.now() + seconds
    out = []
    while clock.now() < end:
        if clock.wait_readable([port.fd], end - clock.now()):
            data = port.read(4096)
            out += [(clock.now(), p) for p in decoder.feed(data)]
            clock.received(len(data), TO_HOST)
    return out, decoder.stats


def test_delayed_bytes_arrive_late_but_whole():
    # in virtual time: the delay is the board's, not the scheduler's (exact on a loaded machine)
    clock = VirtualClock()
    with clock, clock.participant():
        board = SimulatedBoard(SimBoardConfig(report_rate_hz=20), clock=clock).start()
        try:
            port = serial.Serial(board.port, 115200, timeout=0)
            # reports at 0.05, 0.1, ...: the fault comes between two of them, at 0.225 (at a
            # report's moment, which of the two happens first would be up to the scheduler)
            read_in_virtual_time(clock, port, 0.225)
            board.set_faults(Faults(delay_s=0.3))
            t0 = clock.now()
            frames, stats = read_in_virtual_time(clock, port, 1.0)
            port.close()
        finally:
            board.stop()
    arrivals = [t for t, _ in frames]
    # nothing for 0.3 s (plus up to one report period), then one report every 50 ms, whole:
    # the first is the report of 0.25, 0.3 s late
    assert 0.3 <= arrivals[0] - t0 <= 0.3 + 0.05
    assert arrivals[0] == pytest.approx(0.25 + 0.3)
    gaps = [b - a for a, b in itertools.pairwise(arrivals)]
    assert gaps == pytest.approx([0.05] * len(gaps))
    assert stats.bad_checksum == 0 and stats.frames >= 10 and clock.stalls == 0


def test_stop_returns_at_once_while_the_caller_holds_virtual_time():
    """A caller that takes part in virtual time holds time still while it stops the board, so
    the board's wait for its next deadline never ends by time: stop() must wake it."""
    clock = VirtualClock()
    with clock, clock.participant():
        board = SimulatedBoard(clock=clock).start()
        t0 = time.monotonic()
        board.stop(timeout_s=5.0)
        stop_s = time.monotonic() - t0
    assert stop_s < 4.0  # without the wake-up, the join waits out its 5 s
    assert not Path(board.port).exists()


def test_wrap_angle_by_hand():
    assert wrap_angle(0.0) == 0.0 and math.copysign(1.0, wrap_angle(-0.0)) == -1.0
    assert wrap_angle(math.pi) == math.pi
    assert wrap_angle(-math.pi) == -math.pi  # both ends of [-pi, pi]: atan2's convention
    assert wrap_angle(3 * math.pi / 2) == pytest.approx(-math.pi / 2)
    assert wrap_angle(math.radians(370)) == pytest.approx(math.radians(10))
    assert wrap_angle(-math.radians(190)) == pytest.approx(math.radians(170))


@settings(deadline=None)  # a property of values: no time limit on a loaded machine
@given(st.floats(min_value=-1e6, max_value=1e6, allow_nan=False))
def test_wrap_angle_is_in_range_and_the_same_direction(a):
    w = wrap_angle(a)
    assert -math.pi <= w <= math.pi
    assert math.cos(w) == pytest.approx(math.cos(a), abs=1e-9)
    assert math.sin(w) == pytest.approx(math.sin(a), abs=1e-9)


def test_a_board_whose_thread_failed_is_freed_without_the_cycle_collector(monkeypatch):
    # the error it keeps for stop() held the thread's frames, and so the board: a cycle
    import logging
    import weakref

    from collector import collector_off

    from mbase_driver.errors import PortError

    def fail(self):
        raise RuntimeError("physics broke")

    monkeypatch.setattr(SimulatedBoard, "_loop", fail)
    # the test's log capture keeps the record, traceback and all (a log handler does not)
    monkeypatch.setattr(logging.getLogger("mbase_driver.sim_board"), "disabled", True)
    with collector_off():
        board = SimulatedBoard(SimBoardConfig())
        board.start()
        failed = board.__dict__  # the flag the thread sets, without a closure over the board
        wait_until(lambda: failed["_error"] is not None, 10, what="the board's thread to fail")
        try:
            board.stop()
        except PortError as err:
            message = str(err)
        gone = weakref.ref(board)
        del board
        assert gone() is None
    assert message == "simulated board failed: physics broke"
