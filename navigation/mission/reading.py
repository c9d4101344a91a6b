"""Reading the plate at a door: what the READING state gathers, and the vote over its frames.

``reading_frames`` frames are each read (plate, OCR, directory); the person most frames agree
on (a majority) wins: the recipient, or another office; no majority, glare or no plate is
*unreadable*. The first frame also says which door this is by its frame's edges
(:func:`navigation.perception.doors.door_in_view`), for the log.
"""

from collections import Counter
from dataclasses import dataclass, field

from navigation.mission.records import ReadRecord
from navigation.perception.doors import DoorSighting
from navigation.perception.plates import Reading, ReadKind
from navigation.world import Door

__all__ = ["PlateReading", "Verdict"]


@dataclass(frozen=True)
class Verdict:
    """What the frames read at a door came to.

    Attributes:
        status: MATCH when a majority named one person; else the most frequent kind among
            the frames (AMBIGUOUS when that was a match without a majority).
        person: the person of the majority, or None.
        votes: frames that named them (0 without a majority).
        frames: frames read.
        text: the OCR text read most often ("" when nothing was read).
        score: the best match score of any frame (0 when none matched anything).
        kinds: (kind, frames) of every kind read, most frequent first.
    """

    status: ReadKind
    person: str | None
    votes: int
    frames: int
    text: str
    score: float
    kinds: tuple[tuple[ReadKind, int], ...]

    def record(self, t_s: float, door_id: str) -> ReadRecord:
        """The record of this verdict, decided at mission time ``t_s`` at door ``door_id``."""
        return ReadRecord(
            t_s, door_id, self.status, self.text, self.person, self.score, self.votes, self.frames
        )


@dataclass
class PlateReading:
    """The READING state's data, created on entering it.

    Attributes:
        reads: every frame's reading, in order.
        sighting: the door frame in view in the first frame (None when none was seen, or
            before the first frame).
    """

    reads: list[Reading] = field(default_factory=list)
    sighting: DoorSighting | None = None

    def verdict(self) -> Verdict:
        """The vote over :attr:`reads`."""
        people = Counter(
            r.match.person.name
            for r in self.reads
            if r.kind == ReadKind.MATCH and r.match.person is not None
        )
        kinds = Counter(r.kind for r in self.reads)
        n = len(self.reads)
        best = people.most_common(1)
        texts = [r.text for r in self.reads if r.text]
        text = Counter(texts).most_common(1)[0][0] if texts else ""
        if best and best[0][1] * 2 > n:
            person, votes = best[0]
            status = ReadKind.MATCH
        else:
            person, votes = None, 0
            status = kinds.most_common(1)[0][0] if kinds else ReadKind.NO_PLATE
            status = ReadKind.AMBIGUOUS if status == ReadKind.MATCH else status
        score = max((r.match.score for r in self.reads if r.match is not None), default=0.0)
        return Verdict(status, person, votes, n, text, float(score), tuple(kinds.most_common()))

    def where(self, door: Door) -> str:
        """What the door frame in view said about ``door``, for the log ("; its frame ...")."""
        s = self.sighting
        if s is None:
            return "; its frame not in view"
        if s.door is None:
            return f"; a frame at x {s.x_m:.2f} m, no door of the map"
        if s.door is not door:
            return f"; the frame in view is door {s.door.id}'s (x {s.x_m:.2f} m), not {door.id}'s"
        return f"; its frame seen at x {s.x_m:.2f} m (map {door.center_m:.2f})"
