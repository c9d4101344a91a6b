"""How doorplates are looked for, and what glare does to one: the parameters and small types
that every stage of :mod:`vision.plate.detect` shares (its candidates, refinement and
verification import them from here, so none imports another's caller).
"""

from dataclasses import dataclass
from enum import Enum

from vision.errors import ParameterError

__all__ = ["DEFAULT_PARAMS", "Advice", "GlareCheck", "PlateParams"]


class Advice(Enum):
    """What to do about a plate that glare spoils."""

    MOVE = "move"  # a specular highlight: look from elsewhere
    CHANGE_EXPOSURE = "change exposure"  # the whole plate washed out: expose less


@dataclass(frozen=True)
class PlateParams:
    """How plates are looked for. Lengths are in pixels of the input image.

    Attributes:
        harris_k, harris_sigma, harris_nms_px: the corner detector's k (0.04-0.15),
            Gaussian window (px) and suppression radius (px).
        harris_stride: 2 to evaluate the Harris response at every second pixel (from full
            resolution derivatives: about twice as fast, the same corners to a pixel, which
            refinement makes up), 1 at every pixel.
        harris_threshold_rel, harris_threshold_abs: a corner's response must exceed this
            fraction of the strongest one and this absolute value, (grey levels / px)^4
            (100: about a corner between areas 20 grey levels apart; R grows as contrast^4).
        max_corners: how many of the strongest corners to consider.
        corner_scale: look for corners and rectangles on the image shrunk by this factor
            (0.5: faster again, but fewer small or low-contrast plates found; refinement is
            always at full resolution); 1 for the full image.
        max_refine: how many rectangle hypotheses, best supported first, to look at closely
            (the rest are not).
        aspect_range: (min, max) of the outline's mean width over its mean height.
        width_range_px: (min, max) of its mean width.
        min_height_px: the least mean height (writing on a lower plate cannot be read).
        max_tilt_deg: how far the top and bottom may be from horizontal, and the left and
            right from vertical (perspective, the lens, roll).
        edge_min: the least gradient across a side for it to count as an edge there, grey
            levels per px.
        edge_angle_deg: how far the gradient may turn from the side's normal.
        min_support: the least fraction of each side's length that must be edge, for a pair
            of corners to be a side.
        min_outline_support: the same for every side of the refined outline (an outline
            made of the ends of letters, or of unrelated edges, is supported only in parts).
        border_frac: the widest border between the light face and the outline, as a
            fraction of the plate's height (step 4 of :mod:`vision.plate.detect`).
        min_contrast: the least difference between the face and the outline's dark side,
            grey levels.
        ink_range: (min, max) fraction of the inside that writing must cover.
        min_score: candidates scoring less (0-1) are not plates.
        saturation_level: grey level at or above which a pixel counts as saturated.
        glare_run_frac: how long a stretch of a line of writing, saturated over the line's
            height, must be to be glare hiding letters, in line heights (a capital letter is
            about 0.7 of one, a word space 0.3-0.4, the gap at a full stop about 1).
    """

    harris_k: float = 0.04
    harris_sigma: float = 1.2
    harris_threshold_rel: float = 0.0005
    harris_threshold_abs: float = 100.0
    harris_nms_px: int = 2
    harris_stride: int = 2
    max_corners: int = 200
    corner_scale: float = 1.0
    max_refine: int = 8
    aspect_range: tuple[float, float] = (1.5, 4.0)
    width_range_px: tuple[float, float] = (24.0, 600.0)
    min_height_px: float = 10.0
    max_tilt_deg: tuple[float, float] = (40.0, 30.0)
    edge_min: float = 6.0
    edge_angle_deg: float = 30.0
    min_support: float = 0.6
    min_outline_support: float = 0.8
    border_frac: float = 0.15
    min_contrast: float = 20.0
    ink_range: tuple[float, float] = (0.01, 0.6)
    min_score: float = 0.5
    saturation_level: int = 250
    glare_run_frac: float = 1.5

    def __post_init__(self) -> None:
        try:
            pairs_ok = all(
                len(getattr(self, n)) == 2 and 0 <= getattr(self, n)[0] < getattr(self, n)[1]
                for n in ("aspect_range", "width_range_px", "ink_range")
            )
            checks = {  # name: (in range, the range)
                "harris_k": (0.04 <= self.harris_k <= 0.15, "0.04-0.15 (the thesis's eq. 3.11)"),
                "harris_sigma": (0 < self.harris_sigma <= 32, "more than 0 and up to 32 px"),
                "harris_threshold_rel": (0 <= self.harris_threshold_rel < 1, "a fraction, 0-1"),
                "harris_threshold_abs": (self.harris_threshold_abs >= 0, ">= 0"),
                "harris_nms_px": (self.harris_nms_px >= 1, "a whole number of px >= 1"),
                "harris_stride": (
                    self.harris_stride in (1, 2) and self.harris_sigma >= 1,
                    "1, or 2 with harris_sigma >= 1",
                ),
                "max_corners": (self.max_corners >= 4, ">= 4"),
                "corner_scale": (0.2 <= self.corner_scale <= 1, "0.2-1"),
                "max_refine": (self.max_refine >= 1, ">= 1"),
                "min_height_px": (self.min_height_px > 0, "more than 0 px"),
                "max_tilt_deg": (
                    len(self.max_tilt_deg) == 2 and all(0 < t < 90 for t in self.max_tilt_deg),
                    "(top and bottom, left and right), each 0-90 deg",
                ),
                "edge_min": (self.edge_min > 0, "more than 0 grey levels per px"),
                "edge_angle_deg": (0 < self.edge_angle_deg < 90, "0-90 deg"),
                "min_support": (0 < self.min_support <= 1, "a fraction, more than 0, up to 1"),
                "min_outline_support": (0 <= self.min_outline_support <= 1, "a fraction, 0-1"),
                "border_frac": (0 <= self.border_frac < 0.5, "0-0.5 of the plate's height"),
                "min_contrast": (self.min_contrast >= 0, ">= 0 grey levels"),
                "min_score": (0 <= self.min_score < 1, "0-1"),
                "saturation_level": (1 <= self.saturation_level <= 255, "a grey level 1-255"),
                "glare_run_frac": (self.glare_run_frac > 0, "more than 0 line heights"),
            }
        except TypeError as err:
            raise ParameterError(f"PlateParams: {err}; give numbers, and pairs as tuples") from err
        if not pairs_ok:
            raise ParameterError(
                f"aspect_range = {self.aspect_range}, width_range_px = {self.width_range_px}, "
                f"ink_range = {self.ink_range}: give each as (min, max) with 0 <= min < max"
            )
        for name, (ok, allowed) in checks.items():
            if not ok:
                raise ParameterError(f"{name} = {getattr(self, name)!r}; give {allowed}")


@dataclass(frozen=True)
class GlareCheck:
    """Whether glare or saturation spoils a plate.

    Attributes:
        glare: saturation hides part of the writing: do not read the plate.
        advice: what to do about it (None without glare).
        saturated_frac: fraction of the plate's inside at or above the saturation level.
        hidden_run: the longest stretch of a line of writing saturated over its height, in
            line heights (inf when no writing is left on a saturated plate).
    """

    glare: bool
    advice: Advice | None
    saturated_frac: float
    hidden_run: float


DEFAULT_PARAMS = PlateParams()  # the defaults, as a default argument
