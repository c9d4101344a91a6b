"""The driver's outbox and session start, by hand: no threads, no port, no clock."""

from dataclasses import replace

import pytest

from mbase_driver import BaseConfig
from mbase_driver.codec import (
    CloseController,
    EnableMotors,
    OpenController,
    RotVel,
    SetAnalog,
    SetDriftFactor,
    SetOdom,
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
from mbase_driver.outbox import Outbox, session_commands

REFRESH_S = 0.2


def drain(box: Outbox, now: float, refresh: bool = True) -> list:
    """Every frame due at ``now``, each marked sent at ``now``."""
    frames = []
    while (frame := box.next_frame(now, refresh)) is not None:
        box.sent(frame, now)
        frames.append(frame)
    return frames


def test_the_session_start_from_the_settings():
    assert session_commands(BaseConfig()) == [
        OpenController(),
        Stop(),
        SetTransAccel(500),  # 0.5 m/s^2
        SetRotAccel(100),  # 1.745 rad/s^2 is 99.98 deg/s^2
        SetDriftFactor(0),
        SetRobotWidth(410),
        SetRobotWheel(200),
        SetPidP(10),
        SetPidD(6000),
        SetPidI(10),
        EnableMotors(1),
        SetAnalog(1),
    ]
    vendor = replace(BaseConfig(), wheel_diameter_m=0.19, wheelbase_m=0.4104, drift_factor=-7)
    commands = session_commands(vendor)
    assert SetRobotWheel(190) in commands and SetDriftFactor(-7) in commands
    assert SetRobotWidth(410) in commands  # the wire's whole millimetres


def test_a_stop_goes_first_then_the_queue_in_order():
    box = Outbox(REFRESH_S)
    box.restart([OpenController(), SetPidP(3)])
    box.put(SetOdom(1, 2, 3))
    box.move((TransVel(100), RotVel(5)))
    box.stop()  # replaces the pending velocity, and goes ahead of the queue
    assert box.pending
    assert drain(box, 0.0) == [Stop(), OpenController(), SetPidP(3), SetOdom(1, 2, 3)]
    assert not box.pending


def test_the_newest_velocity_wins_and_only_what_changed_goes_out():
    box = Outbox(REFRESH_S)
    box.move((TransVel(100), RotVel(5)))
    box.move((TransVel(120), RotVel(5)))  # before anything was sent: replaces both
    assert drain(box, 0.0) == [TransVel(120), RotVel(5)]
    box.move((TransVel(120), RotVel(-5)))  # the board has TransVel(120) already
    assert drain(box, 0.015) == [RotVel(-5)]
    box.move((TransVel(120), RotVel(-5)))  # nothing new
    assert drain(box, 0.03) == []


def test_a_stop_is_replaced_only_by_a_later_request():
    box = Outbox(REFRESH_S)
    box.move((TransVel(100), RotVel(0)))
    assert drain(box, 0.0) == [TransVel(100), RotVel(0)]
    box.stop()
    box.move((TransVel(100), RotVel(0)))  # the caller's newer request wins over the pending stop
    assert drain(box, 0.015) == []  # ... and the board has those frames already
    box.stop()
    assert drain(box, 0.03) == [Stop()]
    # after a STOP the board has no velocity: the same request goes out whole again
    box.move((TransVel(100), RotVel(0)))
    assert drain(box, 0.045) == [TransVel(100), RotVel(0)]


def test_the_current_motion_is_refreshed_while_the_link_is_up():
    box = Outbox(REFRESH_S)
    box.move((TransVel(100), RotVel(5)))
    assert drain(box, 1.0) == [TransVel(100), RotVel(5)]
    assert box.refresh_due_s == pytest.approx(1.0 + REFRESH_S)
    assert drain(box, 1.0 + REFRESH_S / 2) == []
    assert drain(box, 1.0 + REFRESH_S, refresh=False) == []  # the link is down: nothing
    assert drain(box, 1.0 + REFRESH_S) == [TransVel(100), RotVel(5)]
    box.stop()
    assert drain(box, 1.3) == [Stop()]
    assert drain(box, 1.3 + REFRESH_S) == [Stop()]  # a lost STOP is repaired too


def test_a_lost_link_drops_what_was_not_sent_and_a_new_session_starts_stopped():
    box = Outbox(REFRESH_S)
    box.put(SetPidP(3))
    box.move((TransVel(100), RotVel(5)))
    box.drop()
    assert not box.pending and drain(box, 0.0) == []
    box.restart([OpenController(), Stop()])
    box.put(CloseController())
    assert drain(box, 0.0) == [OpenController(), Stop(), CloseController()]
    # the current motion after a restart is a STOP, until the caller commands again
    assert drain(box, REFRESH_S) == [Stop()]


def test_a_restart_forgets_the_velocity_on_the_wire():
    box = Outbox(REFRESH_S)
    box.move((TransVel(100), RotVel(5)))
    drain(box, 0.0)
    box.restart([])
    box.move((TransVel(100), RotVel(5)))  # a new session: the board has no velocity frames
    assert drain(box, 0.015) == [TransVel(100), RotVel(5)]


# --- a STOP is repeated until the reports confirm it -----------------------------------------

PACING_S = 0.015


def stop_times(box: Outbox, until_s: float, step_s: float = 0.001) -> list[float]:
    """When the writer would send a STOP, polling every ``step_s`` up to ``until_s`` (every
    frame marked sent when taken; a slot is free at every poll, as the repeats are slower)."""
    times = []
    for i in range(round(until_s / step_s) + 1):
        now = i * step_s
        frame = box.next_frame(now, refresh=True)
        if frame is not None:
            box.sent(frame, now)
            if frame == Stop():
                times.append(round(now, 6))
    return times


def test_a_stop_is_repeated_in_four_slots_then_backs_off_to_the_refresh():
    box = Outbox(REFRESH_S, PACING_S)
    box.stop()
    # by hand: 4 in consecutive slots, then gaps of 2, 4 and 8 slots, then the refresh
    gaps = [0.015, 0.015, 0.015, 0.030, 0.060, 0.120, 0.200, 0.200]
    expected = [round(sum(gaps[:i]), 6) for i in range(len(gaps) + 1)]
    assert stop_times(box, expected[-1]) == expected
    assert box.stop_unconfirmed and box.stops_sent == len(expected)


def test_the_second_report_at_rest_after_the_stop_confirms_it():
    box = Outbox(REFRESH_S, PACING_S)
    box.move((TransVel(100), RotVel(0)))
    drain(box, 0.0)
    box.stop()
    assert not box.reported(True)  # the STOP has not gone out: this report says nothing
    assert drain(box, 0.015) == [Stop()]
    assert not box.reported(True)  # may have left the board before the STOP arrived
    assert not box.reported(False)  # still decelerating
    assert box.reported(True)
    assert box.at_rest and not box.stop_unconfirmed
    # confirmed: no more repeats, only the refresh of the current motion (a STOP)
    assert drain(box, 0.030) == [] and drain(box, 0.015 + REFRESH_S / 2) == []
    assert drain(box, 0.015 + REFRESH_S) == [Stop()]


def test_a_stop_at_rest_opens_no_new_repeats_and_motion_ends_the_rest():
    box = Outbox(REFRESH_S, PACING_S)
    box.stop()
    drain(box, 0.0)
    box.reported(True)
    assert box.reported(True) and box.at_rest
    box.stop()  # at rest, nothing commanded since: one STOP, no repeats
    assert drain(box, 0.015) == [Stop()] and not box.stop_unconfirmed
    box.move((TransVel(0), RotVel(0)))  # zero velocity: still at rest
    assert box.at_rest
    box.move((TransVel(50), RotVel(0)))
    assert not box.at_rest


def test_motion_commanded_ends_the_repeats_unconfirmed():
    box = Outbox(REFRESH_S, PACING_S)
    box.stop()
    drain(box, 0.0)
    box.move((TransVel(100), RotVel(0)))  # the caller's newer request wins
    assert not box.stop_unconfirmed
    assert drain(box, 0.015) == [TransVel(100), RotVel(0)]
    assert drain(box, 0.030) == []  # no STOP repeat after it


def test_a_report_of_motion_at_rest_means_not_at_rest():
    box = Outbox(REFRESH_S, PACING_S)
    box.stop()
    drain(box, 0.0)
    box.reported(True)
    box.reported(True)
    assert box.at_rest
    assert not box.reported(False)  # the wheels turn after all (pushed, or the board's own)
    assert not box.at_rest


def test_a_new_session_repeats_its_stop_once_the_link_is_up():
    box = Outbox(REFRESH_S, PACING_S)
    box.restart([OpenController(), Stop(), SetPidP(3)])
    assert box.stop_unconfirmed and not box.at_rest
    assert drain(box, 0.0, refresh=False) == [OpenController(), Stop(), SetPidP(3)]
    assert drain(box, 0.1, refresh=False) == []  # the session is not up yet
    assert drain(box, 0.1) == [Stop()]  # up: the repeat that was due
