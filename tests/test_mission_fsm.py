"""Tests of the mission's transition table: every row, invalid events, resume, the picture."""

import pytest

from navigation.mission.fsm import (
    ACTIVE,
    TABLE,
    TIMEOUTS_S,
    Event,
    InvalidTransition,
    State,
    mermaid,
    step,
)


@pytest.mark.parametrize(
    "row", list(TABLE.values()), ids=lambda r: f"{r.source.name}-{r.event.name}"
)
def test_every_row(row):
    if row.target == "resume":
        target, used = step(row.source, row.event, resume_to=State.CRUISING)
        assert target is State.CRUISING
    else:
        target, used = step(row.source, row.event)
        assert target is row.target
    assert used is row


def test_the_delivery_loop_of_fig_3_11():
    s = State.IDLE
    for event, expected in [
        (Event.START, State.CENTRING),
        (Event.CENTRED, State.CRUISING),
        (Event.AT_DOOR, State.TURNING),
        (Event.FACING_DOOR, State.READING),
        (Event.OTHER_NAME, State.TURNING_BACK),
        (Event.BACK_ON_LINE, State.CRUISING),
        (Event.AT_DOOR, State.TURNING),
        (Event.FACING_DOOR, State.READING),
        (Event.UNREADABLE, State.REAPPROACHING),
        (Event.IN_POSITION, State.READING),
        (Event.RIGHT_NAME, State.DELIVERING),
        (Event.TAKEN, State.DONE),
    ]:
        s, _ = step(s, event)
        assert s is expected


def test_recipient_absent_returns_home_and_fails():
    s, _ = step(State.CRUISING, Event.NO_MORE_DOORS)
    assert s is State.RETURNING
    s, row = step(s, Event.AT_HOME)
    assert s is State.FAILED and "without delivering" in row.why


@pytest.mark.parametrize("state", sorted(ACTIVE | {State.IDLE}, key=lambda s: s.value))
@pytest.mark.parametrize("event", [Event.CANCEL, Event.ESTOP])
def test_cancel_and_emergency_stop_from_every_state(state, event):
    assert step(state, event)[0] is State.CANCELLED


@pytest.mark.parametrize("state", sorted(ACTIVE, key=lambda s: s.value))
def test_every_active_state_has_a_timeout_and_a_way_out(state):
    assert TIMEOUTS_S[state] > 0
    assert (state, Event.TIMEOUT) in TABLE


@pytest.mark.parametrize("state", [State.DONE, State.FAILED, State.CANCELLED])
def test_ends_take_no_events(state):
    for event in Event:
        with pytest.raises(InvalidTransition, match=f"not valid in state {state.name}"):
            step(state, event)


def test_an_invalid_event_names_the_event_and_the_state():
    with pytest.raises(
        InvalidTransition,
        match=r"event TAKEN \('mail taken'\) is not valid in "
        r"state CRUISING \('cruising'\)",
    ):
        step(State.CRUISING, Event.TAKEN)


def test_waiting_resumes_where_it_was_and_only_there():
    s, _ = step(State.TURNING, Event.OBSTACLE)
    assert s is State.WAITING_OBSTACLE
    assert step(s, Event.CLEARED, resume_to=State.TURNING)[0] is State.TURNING
    with pytest.raises(InvalidTransition, match="nowhere to resume to"):
        step(s, Event.CLEARED)
    with pytest.raises(InvalidTransition, match="nowhere to resume to"):
        step(State.WAITING_LINK, Event.LINK_BACK, resume_to=State.DONE)


def test_obstacles_only_while_moving():
    for state in (State.READING, State.DELIVERING):
        with pytest.raises(InvalidTransition):
            step(state, Event.OBSTACLE)


def test_mermaid_is_drawn_from_the_table():
    text = mermaid()
    assert text.startswith("stateDiagram-v2\n")
    for row in TABLE.values():
        if row.event in (Event.CANCEL, Event.ESTOP, Event.LINK_LOST, Event.OBSTACLE):
            continue
        target = "RESUME" if row.target == "resume" else row.target.name
        assert f"{row.source.name} --> {target}: {row.event.value}" in text
