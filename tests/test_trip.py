"""A trip with several recipients (:class:`navigation.mission.trip.Trip`): in virtual time on the
simulated board (the people press the confirmation button on its digital input), and the parts
that decide alone (the button, the handovers' record, the obstacle that is a button)."""

import math
from dataclasses import replace

import pytest

from mbase_driver import IrState
from navigation.errors import UsageError
from navigation.mission.fsm import Event, State
from navigation.mission.trip import ConfirmButton, Handover, Trip
from navigation.sim.delivery import run_delivery
from navigation.sim.scenario import make_scenario
from navigation.world import default_world

WORLD = default_world()


def trip(names, seed=3, present=True, confirm_timeout_s=20.0):
    scenario = make_scenario(WORLD, seed, "María Núñez")
    if not present:
        scenario = replace(scenario, present=False)
    return run_delivery(scenario, trip=names, confirm_timeout_s=confirm_timeout_s)


def test_a_trip_hands_over_in_corridor_order_and_comes_home():
    # given out of order, one name twice: three handovers at L2, R2, R4, in that order
    record = trip(["Sofía Peña", "María Núñez", "Álvaro Muñoz", "María Núñez"])
    assert record.success and record.transitions[-1].event == Event.BACK_HOME
    assert [(h.person, h.door_id, h.taken) for h in record.handovers] == [
        ("Álvaro Muñoz", "L2", True),
        ("María Núñez", "R2", True),
        ("Sofía Peña", "R4", True),
    ]
    # each waited for the press (1 s after the offer) and no longer
    assert all(1.0 <= h.waited_s <= 1.5 for h in record.handovers)
    # L4 was read and passed by; every recipient served: home without more doors
    events = [t.event for t in record.transitions]
    assert events.count(Event.HANDED_OVER) == 3 and events.count(Event.OTHER_NAME) == 1
    assert Event.ALL_SERVED in events and Event.NO_MORE_DOORS not in events
    # the button is held past the handover (1.0 to 1.5 s after the offer) while the robot
    # turns back: its input is not an obstacle sensor, so nothing waits for it to clear
    assert Event.OBSTACLE not in events
    hx, hy, _ = WORLD.home
    end = record.track[-1].true
    # home within 20 cm: the way back keeps the heading, and the offset only loosely (the
    # true end 4.5 to 15.5 cm from home over seeds 3 to 5 of this trip)
    assert math.hypot(end[0] - hx, end[1] - hy) < 0.2
    assert [h["door"] for h in record.to_json()["handovers"]] == ["L2", "R2", "R4"]


def test_nobody_answering_keeps_the_mail_and_the_trip_fails_at_home():
    record = trip(["María Núñez"], present=False, confirm_timeout_s=3.0)
    (handover,) = record.handovers
    assert (handover.person, handover.door_id, handover.taken) == ("María Núñez", "R2", False)
    assert 3.0 <= handover.waited_s < 3.2
    assert not record.success and record.transitions[-1].event == Event.AT_HOME
    assert record.transitions[-1].target == State.FAILED
    assert "nothing taken" in record.transitions[-1].detail


class Board:
    """What ConfirmButton reads of the driver: its last analog/digital report."""

    def __init__(self) -> None:
        self.digital = (False, False)

    def ir(self) -> IrState:
        return IrState(0.0, (0.1, 0.1, 0.1), (False, False, False), self.digital)


def test_the_button_counts_a_press_after_a_release_since_it_was_armed():
    board = Board()
    button = ConfirmButton(board, 1)
    board.digital = (False, True)  # held down when the robot arrives
    button.arm()
    assert not button()  # a press from before counts for nothing
    board.digital = (False, False)
    assert not button()
    board.digital = (True, True)  # pressed: input 1 counts, input 0 is not the button
    assert button()
    board.digital = (True, False)
    assert not button()


def test_the_button_needs_an_input_the_base_has():
    with pytest.raises(UsageError, match="inputs 0 and 1"):
        ConfirmButton(Board(), 2)


@pytest.mark.parametrize(
    ("kwargs", "words"),
    [({"recipients": []}, "without recipients"), ({"confirm_timeout_s": 0.0}, "positive")],
)
def test_a_trip_needs_recipients_and_a_positive_wait(kwargs, words):
    args = {"recipients": ["María Núñez"], "confirm_timeout_s": 60.0, **kwargs}
    with pytest.raises(UsageError, match=words):
        Trip(
            WORLD,
            args["recipients"],
            None,
            None,
            None,
            None,
            confirm_timeout_s=args["confirm_timeout_s"],
        )


def test_a_handover_says_what_happened_in_json():
    h = Handover("María Núñez", "R2", False, 12.34567, 60.00049)
    assert h.to_json() == {
        "person": "María Núñez",
        "door": "R2",
        "taken": False,
        "t_s": 12.346,
        "waited_s": 60.0,
    }
