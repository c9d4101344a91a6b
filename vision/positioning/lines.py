"""Edges and straight lines: Canny with automatic thresholds, the Hough transform and segments.

The thesis (section 3.5, Fig. 3.3) found edges with Canny and lines with the Hough transform,
tuning Canny by hand; here Canny's thresholds default to a rule taken from the image itself
(:func:`auto_thresholds`), and OpenCV's Hough output is normalised across its versions
(:func:`as_rows`). Angles follow the thesis's Table 5.3: from the image's x axis,
counter-clockwise on the screen, in [0, 180) degrees, 90 vertical. The rule and the conventions
are described in ``docs/positioning.md``.
"""

import math
from dataclasses import dataclass

import cv2
import numpy as np

from vision.errors import ImageError, ParameterError

__all__ = [
    "EdgeMap",
    "HoughLine",
    "Segment",
    "as_rows",
    "auto_thresholds",
    "canny",
    "hough_lines",
    "hough_segments",
    "hough_segments_array",
    "segments_array",
    "to_grey",
]

DEFAULT_SIGMA = math.sqrt(2.0)
HIGH_QUANTILE = 0.95
LOW_RATIO = 0.4
MIN_HIGH = 20.0


@dataclass(frozen=True)
class EdgeMap:
    """The result of :func:`canny`.

    Attributes:
        edges: uint8 (H, W), 255 on edge pixels, 0 elsewhere.
        sigma: the Gaussian width used, px (0: no smoothing).
        high: T1, the threshold that starts an edge (Sobel magnitude units).
        low: T2, the threshold an edge may not fall below.
        automatic: the thresholds came from :func:`auto_thresholds`.
    """

    edges: np.ndarray
    sigma: float
    high: float
    low: float
    automatic: bool

    @property
    def fraction(self) -> float:
        """Share of the pixels that are edges."""
        return float(np.count_nonzero(self.edges)) / self.edges.size


@dataclass(frozen=True)
class Segment:
    """A straight segment between two image points (x, y) in pixels.

    Attributes:
        x0, y0: one end, px.
        x1, y1: the other, px.
    """

    x0: float
    y0: float
    x1: float
    y1: float

    @property
    def length_px(self) -> float:
        """The segment's length, px."""
        return math.hypot(self.x1 - self.x0, self.y1 - self.y0)

    @property
    def angle_deg(self) -> float:
        """Angle in [0, 180): 0 horizontal, 90 vertical, counter-clockwise on the screen."""
        return math.degrees(math.atan2(self.y0 - self.y1, self.x1 - self.x0)) % 180.0

    @property
    def midpoint(self) -> tuple[float, float]:
        """The segment's midpoint (x, y), px."""
        return (self.x0 + self.x1) / 2, (self.y0 + self.y1) / 2


@dataclass(frozen=True)
class HoughLine:
    """A line x cos(theta) + y sin(theta) = rho of the standard Hough transform.

    Attributes:
        rho_px: signed distance of the line from the image origin (top-left pixel), px.
        theta_rad: angle of the line's normal from the x axis, [0, pi).
        votes: edge pixels that voted for it.
    """

    rho_px: float
    theta_rad: float
    votes: int

    @property
    def angle_deg(self) -> float:
        """The line's own angle, as :attr:`Segment.angle_deg` (theta 0 is a vertical line)."""
        return (90.0 - math.degrees(self.theta_rad)) % 180.0


def as_rows(raw: np.ndarray | None, columns: int) -> np.ndarray:
    """OpenCV's Hough output as a float64 array (N, columns), whatever the OpenCV version.

    Args:
        raw: what cv2.HoughLines*/HoughLinesP returned: None, an empty array, (N, columns) or
            (N, 1, columns).
        columns: 2 (rho, theta), 3 (rho, theta, votes) or 4 (x0, y0, x1, y1).

    Returns:
        (N, columns) float64; (0, columns) for nothing found.

    Raises:
        ParameterError: for an array that does not have ``columns`` values per row.
    """
    if raw is None:
        return np.zeros((0, columns))
    arr = np.asarray(raw)
    if arr.size == 0:
        return np.zeros((0, columns))
    if arr.shape[-1] != columns or arr.size % columns or arr.ndim > 3:
        raise ParameterError(
            f"Hough output of shape {arr.shape} does not hold {columns} values per line"
        )
    return arr.reshape(-1, columns).astype(np.float64)


def to_grey(image: np.ndarray) -> np.ndarray:
    """A uint8 grey image from grey (H, W) or (H, W, 1), BGR or BGRA uint8.

    Args:
        image: the image.

    Returns:
        uint8 (H, W); grey input as it is (a view for (H, W, 1)), colour converted.

    Raises:
        ImageError: not a numpy uint8 array of one of those shapes, or a grey image under
            3 x 3 px.
    """
    if not isinstance(image, np.ndarray):
        raise ImageError(f"image is a {type(image).__name__}; pass a numpy array (H, W) uint8")
    if image.dtype != np.uint8:
        raise ImageError(f"image is {image.dtype}; convert it to 8-bit (uint8) first")
    if image.ndim == 3 and image.shape[2] in (3, 4):
        code = cv2.COLOR_BGR2GRAY if image.shape[2] == 3 else cv2.COLOR_BGRA2GRAY
        return cv2.cvtColor(image, code)
    if image.ndim == 3 and image.shape[2] == 1:
        return image[:, :, 0]
    if image.ndim != 2:
        raise ImageError(
            f"image has shape {image.shape}; pass a grey (H, W) or BGR (H, W, 3) array"
        )
    if min(image.shape) < 3:
        raise ImageError(f"image is {image.shape[1]} x {image.shape[0]} px; it needs >= 3 x 3")
    return image


def _check_sigma(sigma: float) -> None:
    """Raise ParameterError unless sigma is a Gaussian width from 0 to 20 px."""
    if not (math.isfinite(sigma) and 0 <= sigma <= 20):
        raise ParameterError(f"sigma = {sigma}: use a Gaussian width from 0 to 20 px")


def _gradients(grey: np.ndarray, sigma: float) -> tuple[np.ndarray, np.ndarray]:
    """The 3 x 3 Sobel pair (int16 (H, W) each) of the image smoothed by a Gaussian of sigma."""
    smooth = cv2.GaussianBlur(grey, (0, 0), sigma) if sigma > 0 else grey
    # the 3 x 3 Sobel pair as int16, both in one pass (cv2.Sobel twice gives the same)
    gx, gy = cv2.spatialGradient(smooth)
    return gx, gy


def _auto(
    gx: np.ndarray, gy: np.ndarray, high_quantile: float, low_ratio: float, min_high: float
) -> tuple[float, float]:
    """The automatic (T1, T2) from the Sobel pair: the high_quantile of the gradient magnitude
    over every third row and column (at least min_high), and low_ratio times it.
    """
    sx = gx[::3, ::3].astype(np.float32)
    sy = gy[::3, ::3].astype(np.float32)
    magnitude = cv2.magnitude(sx, sy).ravel()
    k = min(len(magnitude) - 1, int(high_quantile * len(magnitude)))
    high = max(float(np.partition(magnitude, k)[k]), min_high)
    return high, low_ratio * high


def _check_auto(high_quantile: float, low_ratio: float, min_high: float) -> None:
    """Raise ParameterError unless the automatic rule's parameters are in range."""
    if not 0 < high_quantile < 1:
        raise ParameterError(f"high_quantile = {high_quantile}: use a share between 0 and 1")
    if not 0 < low_ratio < 1:
        raise ParameterError(f"low_ratio = {low_ratio}: T2 = low_ratio * T1 needs 0 < it < 1")
    if not (math.isfinite(min_high) and min_high >= 0):
        raise ParameterError(f"min_high = {min_high}: use a gradient magnitude >= 0")


def auto_thresholds(
    image: np.ndarray,
    sigma: float = DEFAULT_SIGMA,
    high_quantile: float = HIGH_QUANTILE,
    low_ratio: float = LOW_RATIO,
    min_high: float = MIN_HIGH,
) -> tuple[float, float]:
    """Canny's (T1, T2) from the image's gradient statistics (``docs/positioning.md``).

    T1 = max(quantile(|G|, high_quantile), min_high) and T2 = low_ratio * T1, over the
    gradient magnitudes of every third row and column of the smoothed image.

    Args:
        image: uint8 grey (H, W) or BGR (H, W, 3).
        sigma: Gaussian width, px.
        high_quantile: share of the pixels whose gradient magnitude lies below T1.
        low_ratio: T2 / T1.
        min_high: the least T1 (Sobel magnitude of the smoothed image).

    Returns:
        (high, low) = (T1, T2) in Sobel magnitude units, T1 > T2.

    Raises:
        ImageError: an image that is not uint8 grey or BGR.
        ParameterError: a parameter out of range.
    """
    grey = to_grey(image)
    _check_sigma(sigma)
    _check_auto(high_quantile, low_ratio, min_high)
    return _auto(*_gradients(grey, sigma), high_quantile, low_ratio, min_high)


def canny(
    image: np.ndarray,
    sigma: float = DEFAULT_SIGMA,
    high: float | None = None,
    low: float | None = None,
    *,
    high_quantile: float = HIGH_QUANTILE,
    low_ratio: float = LOW_RATIO,
    min_high: float = MIN_HIGH,
) -> EdgeMap:
    """Canny edges with a Gaussian width and hysteresis thresholds T1 = ``high`` > T2 = ``low``.

    Args:
        image: uint8 grey (H, W) or BGR (H, W, 3).
        sigma: Gaussian width, px (0: no smoothing).
        high, low: T1 and T2 in Sobel magnitude units (of the smoothed image, L2 norm); give
            both or neither. Neither: :func:`auto_thresholds`' rule.
        high_quantile, low_ratio, min_high: the automatic rule's parameters.

    Returns:
        The edge map and the thresholds used.

    Raises:
        ImageError: an image that is not uint8 grey or BGR.
        ParameterError: only one threshold, T1 <= T2, a negative threshold, a bad sigma.

    Example::

        >>> img = np.zeros((40, 40), np.uint8); img[:, 20:] = 200
        >>> e = canny(img)
        >>> bool(e.edges[:, 19:21].any()), bool(e.edges[:, :15].any())
        (True, False)
    """
    grey = to_grey(image)
    _check_sigma(sigma)
    if (high is None) != (low is None):
        raise ParameterError(
            f"high = {high}, low = {low}: give both Canny thresholds (T1 > T2) or neither"
        )
    gx, gy = _gradients(grey, sigma)
    automatic = high is None
    if automatic:
        _check_auto(high_quantile, low_ratio, min_high)
        high, low = _auto(gx, gy, high_quantile, low_ratio, min_high)
    elif not (math.isfinite(high) and math.isfinite(low) and high > low >= 0):
        raise ParameterError(
            f"high = {high}, low = {low}: Canny needs T1 > T2 >= 0 (tracking starts above T1 "
            "and continues above T2)"
        )
    edges = cv2.Canny(gx, gy, float(low), float(high), L2gradient=True)
    return EdgeMap(edges, float(sigma), float(high), float(low), automatic)


def _edges(edges: np.ndarray | EdgeMap) -> np.ndarray:
    """The uint8 (H, W) map of an edge map or an :class:`EdgeMap`.

    Raises:
        ImageError: anything else.
    """
    e = edges.edges if isinstance(edges, EdgeMap) else edges
    if not isinstance(e, np.ndarray) or e.dtype != np.uint8 or e.ndim != 2:
        raise ImageError(
            f"edge map is {getattr(e, 'dtype', type(e).__name__)} "
            f"{getattr(e, 'shape', '')}; pass a uint8 (H, W) map, e.g. canny(image).edges"
        )
    return e


def _check_hough(rho_px: float, theta_deg: float, threshold: int) -> None:
    """Raise ParameterError unless the Hough steps and threshold are in range."""
    if not (rho_px > 0 and 0 < theta_deg <= 90):
        raise ParameterError(
            f"rho_px = {rho_px}, theta_deg = {theta_deg}: use a rho step > 0 px and a theta "
            "step in (0, 90] degrees"
        )
    if threshold < 1:
        raise ParameterError(f"threshold = {threshold}: a line needs at least 1 vote")


def hough_lines(
    edges: np.ndarray | EdgeMap,
    rho_px: float = 1.0,
    theta_deg: float = 1.0,
    threshold: int = 80,
    min_theta_deg: float = 0.0,
    max_theta_deg: float = 180.0,
) -> tuple[HoughLine, ...]:
    """The standard Hough transform: lines (rho, theta) with at least ``threshold`` votes.

    Args:
        edges: uint8 edge map (H, W) or an :class:`EdgeMap`.
        rho_px, theta_deg: the accumulator's steps.
        threshold: least votes (edge pixels on the line).
        min_theta_deg, max_theta_deg: the range of the normal's angle searched (theta 0 is a
            vertical line: 0-20 and 160-180 hold the near-vertical ones).

    Returns:
        Lines, most votes first.

    Raises:
        ImageError: an edge map that is not uint8 (H, W).
        ParameterError: steps, threshold or theta range out of range.
    """
    e = _edges(edges)
    _check_hough(rho_px, theta_deg, threshold)
    if not 0 <= min_theta_deg < max_theta_deg <= 180:
        raise ParameterError(
            f"theta range [{min_theta_deg}, {max_theta_deg}]: use 0 <= min < max <= 180 degrees"
        )
    raw = cv2.HoughLinesWithAccumulator(
        e,
        rho_px,
        math.radians(theta_deg),
        int(threshold),
        min_theta=math.radians(min_theta_deg),
        max_theta=math.radians(max_theta_deg),
    )
    rows = as_rows(raw, 3)
    rows = rows[np.argsort(-rows[:, 2], kind="stable")]
    out = []
    for rho, theta, votes in rows:
        if theta >= math.pi:  # OpenCV may return theta = pi for max_theta = 180
            rho, theta = -rho, theta - math.pi
        out.append(HoughLine(float(rho), float(theta), int(votes)))
    return tuple(out)


def hough_segments_array(
    edges: np.ndarray | EdgeMap,
    threshold: int = 40,
    min_length_px: float = 30.0,
    max_gap_px: float = 4.0,
    rho_px: float = 1.0,
    theta_deg: float = 1.0,
) -> np.ndarray:
    """The probabilistic Hough transform: segments with end points.

    Args:
        edges: uint8 edge map (H, W) or an :class:`EdgeMap`.
        threshold: least votes for a line to be followed.
        min_length_px: shortest segment kept.
        max_gap_px: longest gap bridged along a segment.
        rho_px, theta_deg: the accumulator's steps.

    Returns:
        (N, 4) float64 x0, y0, x1, y1 in the edge map's pixels, in OpenCV's order.

    Raises:
        ImageError: an edge map that is not uint8 (H, W).
        ParameterError: a parameter out of range.
    """
    e = _edges(edges)
    _check_hough(rho_px, theta_deg, threshold)
    if not (min_length_px >= 0 and max_gap_px >= 0):
        raise ParameterError(
            f"min_length_px = {min_length_px}, max_gap_px = {max_gap_px}: use lengths >= 0"
        )
    raw = cv2.HoughLinesP(
        e,
        rho_px,
        math.radians(theta_deg),
        int(threshold),
        minLineLength=float(min_length_px),
        maxLineGap=float(max_gap_px),
    )
    return as_rows(raw, 4)


def hough_segments(edges: np.ndarray | EdgeMap, **kwargs) -> tuple[Segment, ...]:
    """:func:`hough_segments_array` as :class:`Segment` objects.

    Args:
        edges: uint8 edge map (H, W) or an :class:`EdgeMap`.
        **kwargs: :func:`hough_segments_array`'s other arguments.

    Returns:
        The segments, in OpenCV's order.

    Raises:
        ImageError, ParameterError: as :func:`hough_segments_array`.
    """
    return tuple(Segment(*map(float, row)) for row in hough_segments_array(edges, **kwargs))


def segments_array(segments) -> np.ndarray:
    """Segments as an array.

    Args:
        segments: a sequence of :class:`Segment`.

    Returns:
        (N, 4) float64 x0, y0, x1, y1.
    """
    if len(segments) == 0:
        return np.zeros((0, 4))
    return np.array([(s.x0, s.y0, s.x1, s.y1) for s in segments], dtype=np.float64)
