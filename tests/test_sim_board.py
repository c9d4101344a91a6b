"""Tests of the simulated board: its kinematics (pure) and its behaviour on the wire."""

import itertools
import math
import os
import time
from pathlib import Path

import pytest
import serial

from mbase_driver import codec
from mbase_driver.codec import (
    BATTERY_V_PER_COUNT,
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
from mbase_driver.clock import VirtualClock
from mbase_driver.config import SimBoardConfig
from mbase_driver.errors import BaseConfigError
from mbase_driver.sim_board import Faults, SimulatedBoard
from mbase_driver.sim_kinematics import Kinematics, Pose2D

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


# --- on the wire -------------------------------------------------------------------------


def collect(port: serial.Serial, seconds: float) -> list:
    decoder = FrameDecoder()
    end = time.monotonic() + seconds
    out = []
    while time.monotonic() < end:
        out += [codec.decode_report(p) for p in decoder.feed(port.read(512))]
    return out


def send(port: serial.Serial, *commands) -> None:
    for c in commands:
        port.write(codec.frame(codec.encode_command(c)))
        time.sleep(0.016)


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
        time.sleep(0.3)
        assert not board.moving
        send(port, SetTransAccel(500), TransVel(300), SetAnalog(1))
        reports = collect(port, 0.6)
        assert board.moving
        assert any(isinstance(r, codec.AnalogReport) for r in reports)
        send(port, Stop())
        time.sleep(0.4)
        assert not board.moving
        port.close()


def test_set_odom_and_whole_degree_heading():
    with SimulatedBoard() as board:
        port = serial.Serial(board.port, 115200, timeout=0.02)
        send(port, SetOdom(1234, -567, 45))
        motors = [r for r in collect(port, 0.35) if isinstance(r, MotorReport)]
        assert (motors[-1].x_mm, motors[-1].y_mm, motors[-1].heading_deg) == (1234, -567, 45)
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
        time.sleep(0.1)
        port.reset_input_buffer()
        assert collect(port, 0.3) == []
        board.set_faults(Faults(drop_prob=1.0))
        assert collect(port, 0.3) == []
        port.close()


def test_deaf_board_ignores_commands():
    with SimulatedBoard() as board:
        port = serial.Serial(board.port, 115200, timeout=0.02)
        board.set_faults(Faults(deaf=True))
        send(port, SetTransAccel(500), EnableMotors(1), TransVel(300))
        time.sleep(0.2)
        assert board.received() == []
        port.close()


def test_bad_commands_are_counted_not_obeyed():
    with SimulatedBoard() as board:
        port = serial.Serial(board.port, 115200, timeout=0.02)
        port.write(codec.frame(b"\x99\x01"))  # unknown opcode
        bad = bytearray(codec.frame(codec.encode_command(RotVel(30))))
        bad[-1] ^= 1
        port.write(bytes(bad))
        time.sleep(0.2)
        assert board.bad_commands == 2 and board.received() == []
        port.close()


def test_disconnect_and_come_back_on_a_new_pty():
    with SimulatedBoard() as board:
        first = os.path.realpath(board.port)
        port = serial.Serial(board.port, 115200, timeout=0.02)
        board.disconnect(0.3)
        assert not Path(board.port).exists()
        with pytest.raises(serial.SerialException):
            for _ in range(20):
                port.read(64)
                time.sleep(0.02)
        port.close()
        time.sleep(0.4)
        assert Path(board.port).exists()
        second = os.path.realpath(board.port)
        port = serial.Serial(board.port, 115200, timeout=0.02)
        assert [r for r in collect(port, 0.3) if isinstance(r, MotorReport)]
        port.close()
    assert first.startswith("/dev/pts/") and second.startswith("/dev/pts/")


def test_delayed_bytes_arrive_late_but_whole():
    with SimulatedBoard(SimBoardConfig(report_rate_hz=20)) as board:
        port = serial.Serial(board.port, 115200, timeout=0.005)
        collect(port, 0.2)
        board.set_faults(Faults(delay_s=0.3))
        t0 = time.monotonic()
        decoder = FrameDecoder()
        arrivals = []
        while time.monotonic() - t0 < 1.0:
            arrivals += [time.monotonic()] * len(decoder.feed(port.read(256)))
        port.close()
    # nothing for 0.3 s (plus up to one report period), then one report every 50 ms, whole
    assert 0.3 <= arrivals[0] - t0 < 0.3 + 0.05 + 0.02
    gaps = [b - a for a, b in itertools.pairwise(arrivals)]
    assert max(gaps) < 0.08
    assert decoder.stats.bad_checksum == 0 and decoder.stats.frames >= 10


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
