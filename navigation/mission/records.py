"""What the mission records as it runs: its transitions and its plate reads, as frozen
records that hold the mission's enums (:class:`State`, :class:`Event`, :class:`ReadKind`) and
turn into plain JSON with ``to_json()`` (states and events by name, read kinds by value).
"""

import math
from collections.abc import Sequence
from dataclasses import dataclass

from navigation.errors import UsageError
from navigation.geometry import Pose
from navigation.mission.fsm import Event, State
from navigation.perception.plates import ReadKind

__all__ = [
    "ReadRecord",
    "TransitionRecord",
    "checked_pose",
    "pose_json",
    "rounded",
]


def rounded(value: float | None, digits: int) -> float | None:
    """A float for JSON: rounded, None for None, NaN or infinity."""
    if value is None:
        return None
    value = float(value)
    return round(value, digits) if math.isfinite(value) else None


def pose_json(pose: Pose | None) -> dict | None:
    """A pose for JSON: ``{"x_m", "y_m", "yaw_deg"}``, rounded; None for None."""
    if pose is None:
        return None
    return {
        "x_m": rounded(pose[0], 4),
        "y_m": rounded(pose[1], 4),
        "yaw_deg": rounded(math.degrees(pose[2]), 3),
    }


def checked_pose(value: Sequence[float] | None, name: str, optional: bool = False) -> Pose | None:
    """A :class:`Pose` of three floats from any 3-sequence, checked (None if ``optional``).

    Raises:
        UsageError: not three numbers, naming ``name``.
    """
    if value is None and optional:
        return None
    try:
        pose = tuple(float(v) for v in value)  # type: ignore[union-attr]
    except (TypeError, ValueError) as err:
        raise UsageError(f"{name} = {value!r}: give a pose (x_m, y_m, yaw_rad)") from err
    if len(pose) != 3:
        raise UsageError(f"{name} = {value!r}: give a pose of 3 numbers (x_m, y_m, yaw_rad)")
    return Pose(*pose)


@dataclass(frozen=True)
class TransitionRecord:
    """One transition of the mission state machine, as it happened.

    Attributes:
        t_s: simulated time since the mission started, s.
        source, event, target: the state left, the event, the state entered.
        why: the table row's reason.
        detail: what the runner adds ("read 'DR. ÁLVARO MUÑOZ', score 0.93").

    Raises:
        UsageError: a source or target that is not a :class:`State`, or an event that is not
            an :class:`Event`.
    """

    t_s: float
    source: State
    event: Event
    target: State
    why: str
    detail: str = ""

    def __post_init__(self) -> None:
        for name, kind in (("source", State), ("event", Event), ("target", State)):
            value = getattr(self, name)
            if not isinstance(value, kind):
                article = "an" if kind is Event else "a"
                raise UsageError(
                    f"transition {name} = {value!r}: give {article} {kind.__name__} "
                    f"(e.g. {kind.__name__}.{next(iter(kind)).name}), not its name"
                )

    def to_json(self) -> dict:
        """The record as plain JSON types: states and events by name ("CRUISING")."""
        return {
            "t_s": rounded(self.t_s, 3),
            "source": self.source.name,
            "event": self.event.name,
            "target": self.target.name,
            "why": self.why,
            "detail": self.detail,
        }


@dataclass(frozen=True)
class ReadRecord:
    """What the robot read at a door (one decision, possibly voted over several frames).

    Attributes:
        t_s: simulated time of the decision, s.
        door_id: the door it stood at.
        status: what the read came to.
        text: the OCR text ("" when nothing was read).
        person: the directory's occupant matched, or None.
        score: the match score, 0 to 1.
        votes: frames that agreed with the decision.
        frames: frames read.
    """

    t_s: float
    door_id: str
    status: ReadKind
    text: str
    person: str | None
    score: float
    votes: int
    frames: int

    def __post_init__(self) -> None:
        if not isinstance(self.status, ReadKind):
            raise UsageError(
                f"read status {self.status!r}: give a ReadKind "
                f"({', '.join(k.name for k in ReadKind)})"
            )
        if not 0 <= self.votes <= self.frames:
            raise UsageError(f"votes = {self.votes} must lie between 0 and frames = {self.frames}")

    def to_json(self) -> dict:
        """The record as plain JSON types: the status as its string ("no plate")."""
        return {
            "t_s": rounded(self.t_s, 3),
            "door_id": self.door_id,
            "status": self.status.value,
            "text": self.text,
            "person": self.person,
            "score": rounded(self.score, 4),
            "votes": int(self.votes),
            "frames": int(self.frames),
        }
