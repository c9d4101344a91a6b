"""Tests of navigation.sim.delivery's parts: the fault script and the recorder, tick by tick.

Whole simulated deliveries with outages, cancels and stops are in test_mission.py; here the
board is a stand-in that records the faults it is given and reports a fixed true pose.
"""

import math
import weakref

import pytest
from collector import collector_off

from mbase_driver import Faults, Pose2D
from navigation.errors import UsageError
from navigation.geometry import Pose
from navigation.mission.fsm import State
from navigation.sim.delivery import FaultScript, Recorder

ORIGIN = Pose(0.0, 0.0, 0.0)
SOMEWHERE = Pose2D(1.0, 0.5, 0.25)


class Board:
    """What the script and the recorder use of a SimulatedBoard."""

    def __init__(self, pose: Pose2D = SOMEWHERE) -> None:
        self.faults: list[Faults] = []
        self.pose = pose

    def set_faults(self, faults: Faults) -> None:
        self.faults.append(faults)

    def true_pose(self) -> Pose2D:
        return self.pose


def tick(observer, t_s: float) -> None:
    observer.on_tick(t_s, State.CRUISING, ORIGIN, ORIGIN)


def test_the_outage_silences_the_board_for_its_length_only():
    board = Board()
    script = FaultScript(board, outage=(1.0, 0.5))
    for t in (0.9, 1.0, 1.4, 1.5, 2.0):
        tick(script, t)
    assert [f.silent for f in board.faults] == [False, True, True, False, False]


def test_cancel_and_estop_are_pressed_once_at_their_first_tick():
    pressed: list[tuple[str, float]] = []
    now = [0.0]
    script = FaultScript(Board(), cancel_at_s=0.2, estop_at_s=0.3)
    script.connect(
        lambda: pressed.append(("cancel", now[0])), lambda: pressed.append(("estop", now[0]))
    )
    for now[0] in (0.0, 0.1, 0.2, 0.3, 0.4, 0.5):
        tick(script, now[0])
    assert pressed == [("cancel", 0.2), ("estop", 0.3)]


def test_the_script_holds_a_missions_buttons_weakly():
    # the mission holds the script as its observer: bound methods held strongly back would
    # make the two a reference cycle, freed only by a full collection
    class Mission:
        def __init__(self) -> None:
            self.pressed: list[str] = []
            self.observer = FaultScript(Board(), cancel_at_s=0.2)
            self.observer.connect(self.cancel, self.emergency_stop)

        def cancel(self) -> None:
            self.pressed.append("cancel")

        def emergency_stop(self) -> None:
            self.pressed.append("estop")

    mission = Mission()
    tick(mission.observer, 0.2)
    assert mission.pressed == ["cancel"]
    script, gone = mission.observer, weakref.ref(mission)
    with collector_off():
        del mission
        alive = gone() is not None
    assert not alive
    tick(script, 0.3)  # its mission gone, nothing is pressed and nothing fails


def test_without_faults_the_script_touches_nothing():
    board = Board()
    script = FaultScript(board)
    for t in (0.0, 100.0):
        tick(script, t)  # no buttons needed when nothing is due
    assert board.faults == []


def test_a_button_due_before_it_is_connected_is_a_bug_said_so():
    script = FaultScript(Board(), cancel_at_s=0.0)
    with pytest.raises(UsageError, match="cancel is due but unconnected; call connect"):
        tick(script, 0.0)


def test_the_recorder_keeps_true_odometry_and_estimate_in_the_map():
    start = Pose(2.0, 0.0, math.pi / 2)
    rec = Recorder(Board(Pose2D(1.0, 0.5, 0.25)), start, progress=None)
    rec.on_tick(1.5, State.CENTRING, Pose(2.0, 0.1, 1.6), Pose(0.3, 0.0, 0.0))
    (p,) = rec.track
    assert p.t_s == 1.5 and p.state is State.CENTRING
    assert p.true == (1.0, 0.5, 0.25)
    assert p.odom == pytest.approx((2.0, 0.3, math.pi / 2))  # 0.3 m ahead of a start facing +y
    assert p.est == (2.0, 0.1, 1.6)


def test_the_recorder_takes_the_true_centring_error_and_says_its_lines():
    lines: list[str] = []
    rec = Recorder(Board(Pose2D(1.0, -0.02, -0.01)), ORIGIN, progress=lines.append)
    rec.on_centred(3.0, ORIGIN)
    assert rec.centring_error == (0.01, 0.02)
    assert rec.keyframes == []  # no view yet to keep
    assert lines == []
