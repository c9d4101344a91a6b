"""Where the robot stands in the corridor, from one frame: door edges and the corridor's lines
(Canny + Hough), their vanishing points, the camera's roll, pitch and heading, and the lateral
offset from the floor-wall corners. The method is described in ``docs/positioning.md``.

::

    view = corridor_view(frame)        # CorridorView: edges, verdict, attitude, offset
    print(view.verdict, view.heading_deg, view.offset_m)
"""

from vision.positioning.corridor import corridor_view
from vision.positioning.lines import Segment, canny, hough_segments
from vision.positioning.offset import Corner
from vision.positioning.params import CorridorGeometry, PositioningParams, Tolerances
from vision.positioning.view import (
    CorridorView,
    DoorCandidate,
    DoorEdge,
    Estimate,
    Verdict,
    verdict_for,
)

__all__ = [
    "Corner",
    "CorridorGeometry",
    "CorridorView",
    "DoorCandidate",
    "DoorEdge",
    "Estimate",
    "PositioningParams",
    "Segment",
    "Tolerances",
    "Verdict",
    "canny",
    "corridor_view",
    "hough_segments",
    "verdict_for",
]
