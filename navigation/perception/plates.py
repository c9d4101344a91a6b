"""Reading a doorplate: find it, rectify it, read it, match it against the directory.

Perception glue between :mod:`vision.plate` (Harris corners, rectangle hypotheses, glare),
:mod:`vision.ocr` (Tesseract or template matching) and :mod:`vision.directory` (who works
where). A plate that is not there, or that glare spoils, is an explicit result, not an
exception.
"""

import time
from dataclasses import dataclass, field
from enum import StrEnum

import numpy as np

from navigation.world import World
from vision.camera import CameraModel
from vision.directory import Directory, Match, MatchKind, Occupant
from vision.ocr import OcrEngine, OcrResult, make_engine
from vision.plate.detect import NoPlate, PlateDetection, detect_plate, rectify_plate

__all__ = ["PlateReader", "ReadKind", "Reading", "directory_from_world"]

# Crops of 300 x 120 px (the plate's 0.30 x 0.12 m at 1 px/mm); a second read at twice the
# size when the first does not match: small plates read better larger.
_CROPS = ((300, 120), (600, 240))


class ReadKind(StrEnum):
    """What a read at a door came to: the directory's verdict (:class:`MatchKind`'s three
    values), or no plate found, or a plate that glare spoils. A ``str``: ``"match"`` and
    ``ReadKind.MATCH`` compare equal and format alike (the strings of the JSON)."""

    MATCH = MatchKind.MATCH.value
    AMBIGUOUS = MatchKind.AMBIGUOUS.value
    UNKNOWN = MatchKind.UNKNOWN.value
    NO_PLATE = "no plate"
    GLARE = "glare"


def directory_from_world(world: World) -> Directory:
    """The directory of a map's occupants, with the text of their plates."""
    plates = {d.room: d.plate.text for d in world.doors if d.plate is not None and d.room}
    return Directory(
        Occupant(p.name, p.title, p.room, plates.get(p.room, "")) for p in world.people
    )


@dataclass(frozen=True)
class Reading:
    """What the robot read at a door.

    Attributes:
        found: a plate was found.
        corners_px: its corners TL, TR, BR, BL in the image (None when not found).
        glare: the plate is spoilt by glare or saturation and was not read.
        advice: what to do about glare ("move", "change exposure"), else None.
        reason: why no plate was found, else None.
        text: what OCR read ("" when nothing was read).
        match: the directory's verdict on the text (None when nothing was read).
        engine: the OCR engine.
        elapsed_s: time taken, detection to match.
    """

    found: bool
    corners_px: tuple[tuple[float, float], ...] | None
    glare: bool
    advice: str | None
    reason: str | None
    text: str
    match: Match | None
    engine: str
    elapsed_s: float
    reads: tuple[str, ...] = field(default=())

    @property
    def kind(self) -> ReadKind:
        """No plate, glare, or the directory's verdict (unknown when nothing was read)."""
        if not self.found:
            return ReadKind.NO_PLATE
        if self.glare:
            return ReadKind.GLARE
        return ReadKind(self.match.kind.value) if self.match else ReadKind.UNKNOWN

    def to_dict(self) -> dict:
        """The reading as plain JSON types (the kind as its string)."""
        m = self.match
        return {
            "kind": self.kind.value,
            "found": self.found,
            "corners": None if self.corners_px is None else [list(c) for c in self.corners_px],
            "glare": self.glare,
            "advice": self.advice,
            "reason": self.reason,
            "text": self.text,
            "reads": list(self.reads),
            "person": None if m is None or m.person is None else m.person.name,
            "room": None if m is None else m.room,
            "score": None if m is None else m.score,
            "candidates": []
            if m is None
            else [
                {"person": c.occupant.name, "room": c.occupant.room, "score": c.score}
                for c in m.candidates
            ],
            "engine": self.engine,
            "elapsed_s": self.elapsed_s,
        }


class PlateReader:
    """Finds, reads and matches plates with one OCR engine (kept open between reads).

    Args:
        directory: who works where.
        engine: "tesseract" (tesserocr in-process, else pytesseract), "template", or an
            engine object.
        camera: when given, corners are undistorted before rectification.
    """

    def __init__(
        self,
        directory: Directory,
        engine: str | OcrEngine = "tesseract",
        camera: CameraModel | None = None,
    ) -> None:
        self.directory = directory
        self.engine = make_engine(engine) if isinstance(engine, str) else engine
        self.camera = camera

    def close(self) -> None:
        self.engine.close()

    def __enter__(self) -> "PlateReader":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def read_detection(self, image: np.ndarray, plate: PlateDetection) -> tuple[str, Match, tuple]:
        """OCR and match one detected plate; a second, larger crop when the first fails."""
        best: tuple[OcrResult, Match] | None = None
        reads = []
        for size in _CROPS:
            crop = rectify_plate(image, plate.corners, size, camera=self.camera)
            ocr = self.engine.read(crop)
            match = self.directory.match(ocr.text)
            reads.append(ocr.text)
            if best is None or match.score > best[1].score:
                best = (ocr, match)
            if match.kind == MatchKind.MATCH:
                break
        return best[0].text, best[1], tuple(reads)

    def read(self, image: np.ndarray) -> Reading:
        """Find the plate in an image (uint8, grey or BGR) and read it."""
        t0 = time.perf_counter()
        found = detect_plate(image, camera=self.camera)
        name = getattr(self.engine, "name", type(self.engine).__name__)
        if isinstance(found, NoPlate):
            return Reading(
                False,
                None,
                False,
                None,
                found.reason.value,
                "",
                None,
                name,
                time.perf_counter() - t0,
            )
        corners = tuple((float(x), float(y)) for x, y in found.corners)
        if found.glare:
            advice = found.advice.value if found.advice else None
            return Reading(
                True, corners, True, advice, None, "", None, name, time.perf_counter() - t0
            )
        text, match, reads = self.read_detection(image, found)
        return Reading(
            True, corners, False, None, None, text, match, name, time.perf_counter() - t0, reads
        )
