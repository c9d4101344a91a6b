"""The delivery mission as a table: states, events, and the transitions between them.

One function, :func:`step`, applies an event to a state and returns the next state, or raises
:class:`InvalidTransition` naming both when the table has no such row. The mermaid picture in
the docs (``mailbot mission diagram``) is generated from the same table, so it cannot drift.

The thesis's Fig. 3.11 loop ("repeated until the robot finds the correct address") is the
cruise -> turn -> read -> cruise cycle. A single delivery ends at the recipient's door (DONE
after TAKEN); a trip (:class:`navigation.mission.trip.Trip`) hands over at each of its
recipients' doors (HANDED_OVER) and goes on, then home (ALL_SERVED, BACK_HOME). Cancel and
emergency stop work from every state but the ends; every active state has a timeout
(:data:`TIMEOUTS_S`), after which the event ``TIMEOUT`` comes. Waiting for an obstacle to
clear or for the link to come back remembers where the mission was, and ``RESUME`` goes back
there.
"""

from dataclasses import dataclass
from enum import Enum

from navigation.errors import InvalidTransition

__all__ = [
    "ACTIVE",
    "TABLE",
    "TIMEOUTS_S",
    "Event",
    "InvalidTransition",
    "State",
    "Transition",
    "mermaid",
    "step",
]


class State(Enum):
    IDLE = "idle"
    CENTRING = "centring"
    CRUISING = "cruising"
    TURNING = "turning to a door"
    READING = "reading the plate"
    REAPPROACHING = "re-approaching the plate"
    TURNING_BACK = "turning back to the corridor"
    DELIVERING = "delivering"
    RETURNING = "returning home"
    WAITING_OBSTACLE = "waiting for an obstacle"
    WAITING_LINK = "waiting for the link"
    DONE = "done"
    FAILED = "failed"
    CANCELLED = "cancelled"


class Event(Enum):
    START = "start"
    CENTRED = "centred"
    AT_DOOR = "at a door"
    NO_MORE_DOORS = "no more doors"
    FACING_DOOR = "facing the door"
    RIGHT_NAME = "the recipient's name"
    OTHER_NAME = "another name"
    UNREADABLE = "no plate, glare or ambiguous"
    RETRIES_EXHAUSTED = "retries exhausted"
    IN_POSITION = "in position again"
    BACK_ON_LINE = "back on the centre line"
    TAKEN = "mail taken"
    HANDED_OVER = "handed over (taken, or nobody confirmed)"
    ALL_SERVED = "every recipient of the trip served"
    BACK_HOME = "home after delivering"
    AT_HOME = "at home"
    OBSTACLE = "obstacle"
    CLEARED = "obstacle cleared"
    LINK_LOST = "link lost"
    LINK_BACK = "link back"
    TIMEOUT = "timeout"
    CANCEL = "cancel"
    ESTOP = "emergency stop"


ENDS = frozenset({State.DONE, State.FAILED, State.CANCELLED})
ACTIVE = frozenset(State) - ENDS - {State.IDLE}
RESUME = "resume"  # a target that means: the state the mission was in before it waited

# Seconds a state may last before TIMEOUT; generous against the corridor's 6 m at 0.3 m/s.
TIMEOUTS_S: dict[State, float] = {
    State.CENTRING: 30.0,
    State.CRUISING: 90.0,
    State.TURNING: 20.0,
    State.READING: 15.0,
    State.REAPPROACHING: 20.0,
    State.TURNING_BACK: 20.0,
    State.DELIVERING: 60.0,
    State.RETURNING: 120.0,
    State.WAITING_OBSTACLE: 20.0,
    State.WAITING_LINK: 10.0,
}


@dataclass(frozen=True)
class Transition:
    """A row of the table: in ``source``, ``event`` leads to ``target`` (why, for the log)."""

    source: State
    event: Event
    target: State | str
    why: str


S, E = State, Event
_ROWS: list[Transition] = [
    Transition(S.IDLE, E.START, S.CENTRING, "a recipient was given"),
    Transition(S.CENTRING, E.CENTRED, S.CRUISING, "heading and offset within tolerance"),
    Transition(S.CENTRING, E.TIMEOUT, S.FAILED, "could not centre"),
    Transition(S.CRUISING, E.AT_DOOR, S.TURNING, "a door not yet read is beside the robot"),
    Transition(S.CRUISING, E.NO_MORE_DOORS, S.RETURNING, "every door read: recipient absent"),
    Transition(S.CRUISING, E.TIMEOUT, S.RETURNING, "the corridor took too long"),
    Transition(S.TURNING, E.FACING_DOOR, S.READING, "facing the plate"),
    Transition(S.TURNING, E.TIMEOUT, S.TURNING_BACK, "could not face the door"),
    Transition(S.READING, E.RIGHT_NAME, S.DELIVERING, "the plate names the recipient"),
    Transition(S.READING, E.OTHER_NAME, S.TURNING_BACK, "another office"),
    Transition(S.READING, E.UNREADABLE, S.REAPPROACHING, "move, change the angle, read again"),
    Transition(S.READING, E.TIMEOUT, S.REAPPROACHING, "no reading in time"),
    Transition(S.REAPPROACHING, E.IN_POSITION, S.READING, "a new view of the plate"),
    Transition(S.REAPPROACHING, E.RETRIES_EXHAUSTED, S.TURNING_BACK, "give this door up"),
    Transition(S.REAPPROACHING, E.TIMEOUT, S.TURNING_BACK, "give this door up"),
    Transition(S.TURNING_BACK, E.BACK_ON_LINE, S.CRUISING, "on to the next door"),
    Transition(S.TURNING_BACK, E.TIMEOUT, S.FAILED, "could not get back on the centre line"),
    Transition(S.DELIVERING, E.TAKEN, S.DONE, "the recipient took the mail"),
    Transition(S.DELIVERING, E.TIMEOUT, S.DONE, "delivered at the right door; nobody confirmed"),
    Transition(S.DELIVERING, E.HANDED_OVER, S.TURNING_BACK, "on with the rest of the trip"),
    Transition(S.CRUISING, E.ALL_SERVED, S.RETURNING, "the trip's mail handed over"),
    Transition(S.RETURNING, E.BACK_HOME, S.DONE, "the trip is over"),
    Transition(S.RETURNING, E.AT_HOME, S.FAILED, "back home without delivering"),
    Transition(S.RETURNING, E.TIMEOUT, S.FAILED, "could not get home"),
    Transition(S.WAITING_OBSTACLE, E.CLEARED, RESUME, "the way is clear"),
    Transition(S.WAITING_OBSTACLE, E.TIMEOUT, S.FAILED, "the obstacle stayed"),
    Transition(S.WAITING_LINK, E.LINK_BACK, RESUME, "the base answers again"),
    Transition(S.WAITING_LINK, E.TIMEOUT, S.FAILED, "the base stayed silent"),
]
_MOVING = (S.CENTRING, S.CRUISING, S.TURNING, S.REAPPROACHING, S.TURNING_BACK, S.RETURNING)
_ROWS += [
    Transition(s, E.OBSTACLE, S.WAITING_OBSTACLE, "the IR sensors see something") for s in _MOVING
]
_ROWS += [
    Transition(s, E.LINK_LOST, S.WAITING_LINK, "the driver stopped the base")
    for s in sorted(ACTIVE - {S.WAITING_LINK}, key=lambda s: s.value)
]
_ROWS += [
    Transition(s, E.CANCEL, S.CANCELLED, "cancelled")
    for s in (S.IDLE, *sorted(ACTIVE, key=lambda s: s.value))
]
_ROWS += [
    Transition(s, E.ESTOP, S.CANCELLED, "emergency stop")
    for s in (S.IDLE, *sorted(ACTIVE, key=lambda s: s.value))
]

TABLE: dict[tuple[State, Event], Transition] = {(t.source, t.event): t for t in _ROWS}
assert len(TABLE) == len(_ROWS), "the table has two rows for one (state, event)"


def step(state: State, event: Event, resume_to: State | None = None) -> tuple[State, Transition]:
    """The state after ``event`` in ``state``, and the row that said so.

    Args:
        state: where the mission is.
        event: what happened.
        resume_to: for a waiting state, where to go back to on ``RESUME`` rows.

    Raises:
        InvalidTransition: naming the event and the state.
    """
    row = TABLE.get((state, event))
    if row is None:
        raise InvalidTransition(
            f"event {event.name} ({event.value!r}) is not valid in state "
            f"{state.name} ({state.value!r})"
        )
    if row.target == RESUME:
        if resume_to is None or resume_to not in ACTIVE:
            raise InvalidTransition(f"{state.name}: nowhere to resume to ({resume_to})")
        return resume_to, row
    return row.target, row


def mermaid() -> str:
    """The state machine as a mermaid ``stateDiagram-v2``, from :data:`TABLE`."""
    lines = ["stateDiagram-v2", "    [*] --> IDLE"]
    everywhere = {E.CANCEL, E.ESTOP, E.LINK_LOST}
    for t in _ROWS:
        if t.event in everywhere or (t.event == E.OBSTACLE):
            continue
        target = "RESUME" if t.target == RESUME else t.target.name
        lines.append(f"    {t.source.name} --> {target}: {t.event.value}")
    lines.append("    note right of IDLE: cancel or emergency stop from every state -> CANCELLED")
    lines.append(
        "    note right of CRUISING: obstacle (while moving) -> WAITING_OBSTACLE; "
        "link lost -> WAITING_LINK; both resume where they were"
    )
    for end in (S.DONE, S.FAILED, S.CANCELLED):
        lines.append(f"    {end.name} --> [*]")
    return "\n".join(lines) + "\n"
