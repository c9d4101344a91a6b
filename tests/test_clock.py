"""The clocks: real time, and virtual time in lock-step with its participants."""

import math
import os
import threading
import time
from collections.abc import Callable
from pathlib import Path

import pytest

from mbase_driver import BaseConfig, MBase, SimBoardConfig, SimulatedBoard
from mbase_driver.clock import Clock, VirtualClock
from mbase_driver.codec import Stop


def test_the_real_clock_is_monotonic_time():
    c = Clock()
    t0 = c.now()
    c.sleep(0.02)
    assert 0.02 <= c.now() - t0 < 2.0  # at least what was asked; not seconds for milliseconds
    r, w = os.pipe()
    try:
        assert c.wait_readable([r], 0.0) == []
        os.write(w, b"x")
        assert c.wait_readable([r], 0.1) == [r]
    finally:
        os.close(r)
        os.close(w)
    event = threading.Event()
    assert not c.wait_event(event, 0.0)
    event.set()
    assert c.wait_event(event, 0.0)


def _participant(clock: VirtualClock, name: str, body: Callable[[], None]) -> threading.Thread:
    """Start a thread that takes part in ``clock`` and runs ``body``; return once it has joined
    (until then, time could run on without it)."""
    joined = threading.Event()

    def run() -> None:
        with clock.participant():
            joined.set()
            body()

    t = threading.Thread(target=run, name=name)
    t.start()
    assert joined.wait(10.0), f"{name} did not join the clock within 10 s"
    return t


def _sleeper(clock: VirtualClock, steps: list[float], log: list, name: str) -> threading.Thread:
    def body() -> None:
        for dt in steps:
            clock.sleep(dt)
            log.append((name, round(clock.now(), 9)))

    return _participant(clock, name, body)


def test_virtual_time_jumps_to_the_next_wake_up_in_order():
    log: list = []
    with VirtualClock() as clock:
        with clock.participant():
            threads = [
                _sleeper(clock, [0.3, 0.3], log, "a"),
                _sleeper(clock, [0.5, 0.5], log, "b"),
            ]
            clock.sleep(2.0)
        for t in threads:
            t.join(5)
    # each wakes at the sum of its sleeps, whatever the real scheduling; in time order
    assert sorted(log, key=lambda e: e[1]) == [("a", 0.3), ("b", 0.5), ("a", 0.6), ("b", 1.0)]
    assert clock.now() == pytest.approx(2.0)


def test_virtual_time_stands_still_while_a_participant_works():
    with VirtualClock() as clock:
        seen: list[float] = []
        with clock.participant():
            other = _sleeper(clock, [0.01] * 1000, [], "busy-sleeper")
            t0 = clock.now()
            time.sleep(0.1)  # real work: nobody may get ahead of it
            seen.append(clock.now() - t0)
            clock.sleep(0.05)
            seen.append(clock.now() - t0)
        clock.close()
        other.join(5)
    assert seen[0] == 0.0
    assert seen[1] == pytest.approx(0.05)


def test_bytes_in_flight_hold_time_until_handled():
    with VirtualClock(stall_s=10.0) as clock:
        clock.sent(3, "line")
        done = threading.Event()

        def waiter() -> None:
            clock.sleep(1.0)
            done.set()

        t = _participant(clock, "waiter", waiter)
        time.sleep(0.1)  # the stimulus: 0.1 s with the bytes in flight, in which time must hold
        assert clock.now() == 0.0 and not done.is_set()
        assert clock.in_flight == {"line": 3}
        clock.received(3, "line")
        assert done.wait(5)
        t.join(5)
    assert clock.now() == pytest.approx(1.0)


def test_a_discarded_line_no_longer_holds_time():
    with VirtualClock(stall_s=10.0) as clock:
        clock.sent(5, "host")
        clock.discard("host")
        assert clock.in_flight == {}
        with clock.participant():
            clock.sleep(0.2)
    assert clock.now() == pytest.approx(0.2)


def test_bytes_that_never_arrive_are_written_off_after_the_stall_time():
    with VirtualClock(stall_s=0.05) as clock:
        clock.sent(7, "lost")
        with clock.participant():
            clock.sleep(0.1)
    assert clock.stalls == 1
    assert clock.now() == pytest.approx(0.1)


def test_a_notified_waiter_acts_before_time_moves_on():
    """The waiter is woken at t = 0 and must see t = 0, not a later moment."""
    lock = threading.Lock()
    cond = threading.Condition(lock)
    state = {"go": False, "seen_at": None}
    with VirtualClock() as clock:

        def waiter() -> None:
            with lock:
                while not state["go"]:
                    clock.wait(cond, 5.0)
                state["seen_at"] = clock.now()

        with clock.participant():
            t = _participant(clock, "cond-waiter", waiter)
            clock.sleep(0.3)
            with lock:
                state["go"] = True
                clock.notify(cond)
            clock.sleep(1.0)
        t.join(5)
    assert state["seen_at"] == pytest.approx(0.3)


def test_wait_event_times_out_in_virtual_time():
    event = threading.Event()
    with VirtualClock() as clock, clock.participant():
        assert not clock.wait_event(event, 0.7)
        assert clock.now() == pytest.approx(0.7)
        event.set()
        assert clock.wait_event(event, 5.0)
        assert clock.now() == pytest.approx(0.7)


def test_wait_readable_sees_bytes_and_times_out_in_virtual_time():
    r, w = os.pipe()
    try:
        with VirtualClock() as clock, clock.participant():
            assert clock.wait_readable([r], 0.4) == []
            assert clock.now() == pytest.approx(0.4)
            os.write(w, b"x")
            assert clock.wait_readable([r], 5.0) == [r]
            assert clock.now() == pytest.approx(0.4)
    finally:
        os.close(r)
        os.close(w)


def test_closing_releases_every_waiter():
    clock = VirtualClock().start()
    released = threading.Event()

    def waiter() -> None:
        clock.sleep(1e9)
        released.set()

    with clock.participant():  # holds time still, so the sleeper cannot wake by time
        t = _participant(clock, "forever", waiter)
        clock.settle()  # returns once the sleeper waits
        assert not released.is_set()
        clock.close()
        assert released.wait(2)
    t.join(2)


def _drive(seed: int) -> tuple:
    """Drive an arc for 3 s of virtual time through the real driver over a pty.

    This thread takes part before the board starts: else time would run on with the board
    alone until it joins, a different while on every run (and with it the slip drawn)."""
    clock = VirtualClock()
    with clock, clock.participant():
        board = SimulatedBoard(SimBoardConfig(seed=seed), clock=clock).start()
        try:
            with MBase.open(board.port, BaseConfig(), clock=clock) as base:
                start = clock.now()
                while clock.now() - start < 3.0:
                    base.set_velocity(0.25, 0.2)
                    clock.sleep(0.1)
                base.stop()
                clock.sleep(1.0)
                pose, odom = board.true_pose(), base.odometry()
        finally:
            board.stop()
    return pose, odom, clock.stalls


def test_the_driver_and_board_in_virtual_time_repeat_exactly():
    a, b = _drive(3), _drive(3)
    assert a == b
    pose, odom, stalls = a
    assert stalls == 0
    # an arc of radius v / w (0.2 rad/s is 11 deg/s on the wire): its end lies near that
    # circle, x = R sin(yaw), y = R (1 - cos(yaw)); within 5 cm, as the two speeds ramp up
    # at different rates, so the path starts straighter than the circle
    radius = 0.25 / math.radians(11)
    assert 0.45 < pose.yaw_rad < 0.58
    assert pose.x_m == pytest.approx(radius * math.sin(pose.yaw_rad), abs=0.05)
    assert pose.y_m == pytest.approx(radius * (1 - math.cos(pose.yaw_rad)), abs=0.05)
    assert odom.x_m == pytest.approx(pose.x_m, abs=0.03)


def test_the_watchdog_stops_a_silent_caller_after_its_timeout_in_virtual_time():
    clock = VirtualClock()
    cfg = BaseConfig()
    with clock, clock.participant():
        board = SimulatedBoard(SimBoardConfig(), clock=clock).start()
        try:
            with MBase.open(board.port, cfg, clock=clock) as base:
                base.set_velocity(0.2, 0.0)
                t0 = clock.now()
                stops: list = []
                while not stops and clock.now() - t0 < 5.0:  # a bound, in virtual seconds
                    clock.sleep(0.01)
                    stops = [c for c in board.received() if c.stamp_s > t0 and c.command == Stop()]
                assert stops, "no STOP within 5 s of virtual time"
                assert base.stats().command_timeouts == 1
        finally:
            board.stop()
    # timed where it matters, by the board's arrival stamp: the writer, which is the command
    # watchdog, wakes just past the deadline; the STOP waits at most one pacing slot
    stopped_after = stops[0].stamp_s - t0
    assert cfg.command_timeout_s < stopped_after <= cfg.command_timeout_s + cfg.pacing_s + 1e-5


def _open_fds() -> int:
    return sum(1 for _ in Path("/proc/self/fd").iterdir())


def test_a_simulated_session_leaves_no_descriptor_open():
    """Threads come and go with every simulated trial: a participant's wake-up pipe is closed
    when it leaves the clock (it leaked 2 descriptors per trial)."""

    def trial() -> None:
        clock = VirtualClock()
        with clock, clock.participant():
            board = SimulatedBoard(SimBoardConfig(), clock=clock).start()
            try:
                with MBase.open(board.port, BaseConfig(), clock=clock) as base:
                    base.set_velocity(0.2, 0.0)
                    clock.sleep(0.3)
            finally:
                board.stop()

    trial()  # the first may open what stays open for good (imports, caches)
    before = _open_fds()
    for _ in range(5):
        trial()
    assert _open_fds() == before


def test_a_wait_readable_outside_the_clock_closes_its_pipe():
    r, w = os.pipe()
    try:
        with VirtualClock() as clock:
            before = _open_fds()
            assert clock.wait_readable([r], 0.0) == []  # not a participant: a pipe for the call
            assert _open_fds() == before
    finally:
        os.close(r)
        os.close(w)


def test_settle_writes_off_bytes_that_never_arrive():
    with VirtualClock(stall_s=0.05) as clock, clock.participant():
        clock.sent(4, "lost")
        clock.settle()  # returns: nobody else is there to take them off
    assert clock.stalls == 1 and clock.in_flight == {}


def test_settle_waits_for_a_participant_busy_at_this_moment():
    done = []
    with VirtualClock() as clock:

        def worker() -> None:
            time.sleep(0.1)  # busy at t = 0
            done.append(clock.now())
            clock.sleep(1.0)

        with clock.participant():
            t = _participant(clock, "busy-worker", worker)
            clock.settle()
            assert done == [0.0]  # settle returned only after the worker's work at t = 0
            clock.sleep(2.0)
        t.join(5)
