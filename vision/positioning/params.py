"""The parameters of the corridor method: the verdict's tolerances, the corridor's geometry
from the map, and the line detector's settings (see ``docs/positioning.md``)."""

from dataclasses import dataclass, field

from vision._validate import positive
from vision.errors import ParameterError
from vision.positioning.lines import DEFAULT_SIGMA

__all__ = ["CorridorGeometry", "PositioningParams", "Tolerances"]


@dataclass(frozen=True)
class Tolerances:
    """How far the camera may be off straight and still be "well positioned".

    Attributes:
        heading_deg, roll_deg, pitch_deg: each angle's tolerance, degrees, > 0.
    """

    heading_deg: float = 2.0
    roll_deg: float = 2.0
    pitch_deg: float = 2.0

    def __post_init__(self) -> None:
        for name in ("heading_deg", "roll_deg", "pitch_deg"):
            positive(getattr(self, name), f"tolerance {name}")


@dataclass(frozen=True)
class CorridorGeometry:
    """What the method knows of the corridor, from the map: metres.

    Attributes:
        width_m: wall to wall.
        height_m: floor to ceiling.
        door_width_m: the range of plausible door widths (leaf and frame).
    """

    width_m: float = 2.5
    height_m: float = 2.5
    door_width_m: tuple[float, float] = (0.6, 1.3)

    def __post_init__(self) -> None:
        positive(self.width_m, "corridor width_m")
        positive(self.height_m, "corridor height_m")
        lo, hi = self.door_width_m
        if not 0 < lo < hi:
            raise ParameterError(f"door_width_m = {self.door_width_m}: use (lo, hi), 0 < lo < hi")


@dataclass(frozen=True)
class PositioningParams:
    """The method's parameters.

    Attributes:
        sigma: Canny's Gaussian width, px.
        canny_high, canny_low: Canny's T1 > T2; None for the automatic rule.
        hough_threshold, theta_deg, min_length_px, max_gap_px: the probabilistic Hough
            transform's votes, angle step, shortest segment and longest gap; the coarse angle
            step only finds the lines, their directions come from refitting them.
        vertical_deg: how far from vertical (undistorted) a line may lean to count as vertical.
        merge_px, merge_gap_px: pieces whose ends lie within merge_px of a longer piece's line
            (undistorted) and no further from it along the line than merge_gap_px (or the
            longer piece's length) are one line.
        inlier_deg: a line belongs to a vanishing direction when it points at it within this.
        min_edge_px: least length of a door edge (undistorted px).
        tolerances: the verdict's.
    """

    sigma: float = DEFAULT_SIGMA
    canny_high: float | None = None
    canny_low: float | None = None
    hough_threshold: int = 40
    theta_deg: float = 2.0
    min_length_px: float = 30.0
    max_gap_px: float = 4.0
    vertical_deg: float = 20.0
    merge_px: float = 2.0
    merge_gap_px: float = 20.0
    inlier_deg: float = 1.5
    min_edge_px: float = 40.0
    tolerances: Tolerances = field(default_factory=Tolerances)

    def __post_init__(self) -> None:
        for name in ("vertical_deg", "merge_px", "inlier_deg", "min_edge_px", "merge_gap_px"):
            positive(getattr(self, name), name)
        if self.vertical_deg >= 45:
            raise ParameterError(f"vertical_deg = {self.vertical_deg}: use less than 45 degrees")
        high, low = self.canny_high, self.canny_low
        if (high is None) != (low is None):
            raise ParameterError(
                f"canny_high = {high}, canny_low = {low}: give both (T1 > T2) or neither"
            )
        if high is not None and not high > low >= 0:
            raise ParameterError(
                f"canny_high = {high}, canny_low = {low}: Canny needs T1 > T2 >= 0"
            )
