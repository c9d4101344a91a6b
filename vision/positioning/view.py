"""What :func:`vision.positioning.corridor_view` returns, and the rules of its verdict.

:func:`verdict_for` judges a camera attitude by the thesis's rules (Table 5.3), the first that
applies: down- or up-tilted by pitch, then left- or right-tilted by heading, then by roll; well
positioned when none applies. The rules and their signs are described in
``docs/positioning.md``.
"""

from dataclasses import dataclass
from enum import Enum

from vision.positioning.lines import Segment
from vision.positioning.offset import Corner
from vision.positioning.params import Tolerances

__all__ = ["CorridorView", "DoorCandidate", "DoorEdge", "Estimate", "Verdict", "verdict_for"]


class Verdict(Enum):
    """The thesis's verdict on the robot's orientation (Table 5.3), plus up-tilted and unknown."""

    WELL_POSITIONED = "well positioned"
    LEFT_TILTED = "left-tilted"
    RIGHT_TILTED = "right-tilted"
    DOWN_TILTED = "down-tilted"
    UP_TILTED = "up-tilted"
    UNKNOWN = "unknown"


@dataclass(frozen=True)
class Estimate:
    """A measured value and its standard deviation, in the unit its name gives.

    Attributes:
        value: the estimate.
        sd: its standard deviation, same unit.
    """

    value: float
    sd: float

    def __str__(self) -> str:
        return f"{self.value:.3f} ± {self.sd:.3f}"


@dataclass(frozen=True)
class DoorEdge:
    """A vertical line of the image: a door's edge, or a corner where two walls meet.

    Attributes:
        segment: its extent in the image as taken (distorted px), bottom then top.
        ideal: the same in the undistorted image (px).
        angle_deg: its angle in the undistorted image, 90 = vertical (Table 5.3's number).
        length_px: undistorted length.
        bearing_deg: its direction from the camera in the corridor's horizontal plane, degrees
            from the corridor axis, left positive; None when the corridor was not found.
    """

    segment: Segment
    ideal: Segment
    angle_deg: float
    length_px: float
    bearing_deg: float | None


@dataclass(frozen=True)
class DoorCandidate:
    """Two door edges that could be the two sides of one door.

    Attributes:
        left, right: the edges, the left one in the image first.
        width_px: their spacing at mid-height in the undistorted image.
        wall: "left" or "right" (a side wall), or "facing" (a wall facing the camera).
        width_m: the door's width for that wall.
    """

    left: DoorEdge
    right: DoorEdge
    width_px: float
    wall: str
    width_m: float


@dataclass(frozen=True)
class CorridorView:
    """What :func:`corridor_view` saw and estimated.

    Attributes:
        edges: the door edges, left to right.
        doors: door candidates.
        verdict: the thesis's verdict (the rules of :func:`verdict_for`).
        edge_angles_deg: the edges' angles, 90 = vertical, as the thesis's Table 5.3 lists them.
        roll_deg, pitch_deg, heading_deg: the camera's attitude relative to the corridor, or
            None when it could not be measured.
        offset_m: the camera's offset from the centre line, left positive, or None.
        wall_distance_m: (left, right) distance to the walls for that offset, or None.
        vanishing_point_px: the corridor's vanishing point in the undistorted image, or None.
        vanishing_point_image_px: the same in the image as taken (distorted), or None when it
            lies far outside the image.
        corridor_lines: the lines along the corridor (distorted px).
        corners: the corridor's long corners that were found.
        found: what was found, from "vertical edges", "corridor lines", "cross lines" and the
            corner names "floor-left", "floor-right", "ceiling-left", "ceiling-right".
        problems: why something could not be measured, in words.
        canny_high, canny_low: the thresholds Canny used.
        segments: the number of Hough segments.
    """

    edges: tuple[DoorEdge, ...]
    doors: tuple[DoorCandidate, ...]
    verdict: Verdict
    edge_angles_deg: tuple[float, ...]
    roll_deg: Estimate | None
    pitch_deg: Estimate | None
    heading_deg: Estimate | None
    offset_m: Estimate | None
    wall_distance_m: tuple[float, float] | None
    vanishing_point_px: tuple[float, float] | None
    vanishing_point_image_px: tuple[float, float] | None
    corridor_lines: tuple[Segment, ...]
    corners: tuple[Corner, ...]
    found: tuple[str, ...]
    problems: tuple[str, ...]
    canny_high: float
    canny_low: float
    segments: int


def verdict_for(
    heading_deg: float | None,
    roll_deg: float | None,
    pitch_deg: float | None,
    tolerances: Tolerances = Tolerances(),
) -> Verdict:
    """The verdict for a camera attitude, by the thesis's rules (``docs/positioning.md``).

    The first rule that applies: down- or up-tilted when |pitch| exceeds its tolerance (pitch
    positive: down), then left- or right-tilted when |heading| does (heading positive: turned
    left), then right- or left-tilted when |roll| does (roll positive: right side down); else
    well positioned. The same rules judge estimates and ground truth.

    Args:
        heading_deg, roll_deg, pitch_deg: the attitude, degrees; None for an angle not judged.
        tolerances: how far each angle may be off.

    Returns:
        The verdict; unknown with all three None.

    Example::

        >>> verdict_for(0.5, -0.3, 3.0).value
        'down-tilted'
        >>> verdict_for(-4.0, 0.0, 0.0).value
        'right-tilted'
    """
    if heading_deg is None and roll_deg is None and pitch_deg is None:
        return Verdict.UNKNOWN
    if pitch_deg is not None and abs(pitch_deg) > tolerances.pitch_deg:
        return Verdict.DOWN_TILTED if pitch_deg > 0 else Verdict.UP_TILTED
    if heading_deg is not None and abs(heading_deg) > tolerances.heading_deg:
        return Verdict.LEFT_TILTED if heading_deg > 0 else Verdict.RIGHT_TILTED
    if roll_deg is not None and abs(roll_deg) > tolerances.roll_deg:
        return Verdict.RIGHT_TILTED if roll_deg > 0 else Verdict.LEFT_TILTED
    return Verdict.WELL_POSITIONED
