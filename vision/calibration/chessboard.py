"""Chessboard corners for calibration: the inner corners of a board in one view, sub-pixel, or
why there are none (no board, a board of another size, too blurry, not a regular grid).

Board frame: origin at the first inner corner, x along a row (``cols`` corners), y down the
columns; corner ``r * cols + c`` is at ``(c, r, 0) * square_m``. The method is described in
``docs/vision.md``.
"""

import math
import re
from dataclasses import dataclass
from enum import Enum

import cv2
import numpy as np

from vision.errors import CalibrationError, ImageError

__all__ = ["ChessboardPattern", "CornerDetection", "ViewFailure", "detect_corners", "worst_bend"]

_MAX_EDGE_WIDTH_PX = 5.0  # OpenCV: ~3 px for a sharp board; a Gaussian blur of sigma 2 px gives ~6
_MAX_BEND = 0.2  # how far a corner may leave the line of its neighbours, in spacings
_SUBPIX_CRITERIA = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 100, 1e-4)


@dataclass(frozen=True)
class ChessboardPattern:
    """A chessboard: ``cols x rows`` inner corners (OpenCV's patternSize), squares of square_m.

    A board of 10 x 7 squares has 9 x 6 inner corners.

    Attributes:
        cols: inner corners along a row, >= 2.
        rows: inner corners down a column, >= 2.
        square_m: the side of one square, metres, > 0.
    """

    cols: int
    rows: int
    square_m: float

    def __post_init__(self) -> None:
        if self.cols < 2 or self.rows < 2:
            raise CalibrationError(
                f"pattern {self.cols}x{self.rows}: give the inner corners (at least 2 x 2); "
                "a board of 10 x 7 squares is 9x6"
            )
        if not (self.square_m > 0 and math.isfinite(self.square_m)):
            raise CalibrationError(f"square size {self.square_m} m: must be a positive length")

    @classmethod
    def parse(cls, text: str, square_m: float) -> "ChessboardPattern":
        """A pattern from text such as ``"9x6"`` (inner corners, cols x rows) and a square size.

        Args:
            text: COLSxROWS, spaces and a capital X allowed (" 9 X 6 ").
            square_m: the side of one square, metres.

        Returns:
            The pattern.

        Raises:
            CalibrationError: for text not of the form COLSxROWS, or a pattern or square size out of
                range.
        """
        match = re.fullmatch(r"\s*(\d+)\s*[xX]\s*(\d+)\s*", text)
        if not match:
            raise CalibrationError(
                f"pattern {text!r}: write the inner corners as COLSxROWS, e.g. 9x6 for a board "
                "of 10 x 7 squares"
            )
        return cls(int(match[1]), int(match[2]), float(square_m))

    @property
    def size(self) -> tuple[int, int]:
        """(cols, rows), OpenCV's patternSize."""
        return self.cols, self.rows

    @property
    def n_corners(self) -> int:
        """The number of inner corners, cols * rows."""
        return self.cols * self.rows

    def object_points(self) -> np.ndarray:
        """Inner corners in the board frame, detector order, (cols * rows, 3) float64 metres."""
        r, c = np.divmod(np.arange(self.n_corners), self.cols)
        return np.stack([c, r, np.zeros_like(c)], axis=1) * self.square_m

    def __str__(self) -> str:
        return f"{self.cols}x{self.rows}"


class ViewFailure(Enum):
    """Why a view gave no corners."""

    NOT_FOUND = "no chessboard found"
    WRONG_SIZE = "a board of another size"
    BLURRY = "too blurry"
    IRREGULAR = "corners not on a regular grid"


@dataclass(frozen=True, eq=False)
class CornerDetection:
    """The corners of one view, or why there are none.

    Attributes:
        corners_px: (cols * rows, 2) float64 pixels (x, y) in the board-frame order; None when
            the view failed.
        failure: None when found, else the kind of failure.
        reason: "" when found, else a sentence saying what went wrong and what to do.
        image_size: (width, height) of the image.
        edge_width_px: OpenCV's sharpness (pixels from black to white across an edge), when a
            board (of any size) was seen.
        found_pattern: (cols, rows) of the board actually seen, when one was.
    """

    corners_px: np.ndarray | None
    failure: ViewFailure | None
    reason: str
    image_size: tuple[int, int]
    edge_width_px: float | None = None
    found_pattern: tuple[int, int] | None = None

    @property
    def found(self) -> bool:
        """Whether the corners were found (``corners_px`` is not None)."""
        return self.corners_px is not None


def _as_grey(image: np.ndarray) -> np.ndarray:
    """A view as contiguous uint8 grey (H, W), at least 16 px each way.

    Raises:
        ImageError: not a numpy uint8 grey, BGR or BGRA image, or too small for a board.
    """
    if not isinstance(image, np.ndarray):
        raise ImageError(f"image is a {type(image).__name__}; give a numpy array (cv2.imread)")
    if image.dtype != np.uint8:
        raise ImageError(
            f"image is {image.dtype}; convert it to uint8 first (e.g. cv2.convertScaleAbs)"
        )
    if image.ndim == 2:
        grey = image
    elif image.ndim == 3 and image.shape[2] == 3:
        grey = cv2.cvtColor(image, cv2.COLOR_BGR2GRAY)
    elif image.ndim == 3 and image.shape[2] == 4:
        grey = cv2.cvtColor(image, cv2.COLOR_BGRA2GRAY)
    else:
        raise ImageError(f"image has shape {image.shape}; give grey (H, W) or BGR (H, W, 3) uint8")
    if min(grey.shape) < 16:
        raise ImageError(f"image is {grey.shape[1]} x {grey.shape[0]} px; too small for a board")
    return np.ascontiguousarray(grey)


def _canonical(corners: np.ndarray) -> np.ndarray:
    """Start from the corner nearer the image's top left (the board's 180 deg ambiguity)."""
    corners = corners.reshape(-1, 2).astype(np.float64)
    return corners[::-1].copy() if (corners[-1] - corners[0]).sum() < 0 else corners


def _spacings(grid: np.ndarray) -> float:
    """The smallest distance between neighbouring corners of a (rows, cols, 2) grid, px."""
    along = np.linalg.norm(np.diff(grid, axis=1), axis=2)
    down = np.linalg.norm(np.diff(grid, axis=0), axis=2)
    return float(min(along.min(), down.min()))


def worst_bend(grid: np.ndarray) -> float:
    """How far the corners of a grid are from lying on straight rows and columns.

    Each corner's departure from the midpoint of its two neighbours along a row or a column,
    over half their distance: 0 for evenly spaced corners on straight lines (a board seen face
    on; perspective adds a little), 0.5 for a corner half a spacing off the line of its
    neighbours.

    Args:
        grid: (rows, cols, 2) float64 corners, px.

    Returns:
        The largest departure, in spacings; 0 when no row or column has 3 corners.
    """
    worst = 0.0
    for axis in (0, 1):
        if grid.shape[axis] < 3:
            continue
        a, b, c = (np.take(grid, range(i, grid.shape[axis] - 2 + i), axis=axis) for i in range(3))
        # |b - (a + c) / 2| over |c - a| / 2: the departure from the midpoint, in spacings
        bend = np.linalg.norm(a - 2 * b + c, axis=2) / np.maximum(
            np.linalg.norm(c - a, axis=2), 1e-9
        )
        worst = max(worst, float(bend.max()))
    return worst


def _probe(
    grey: np.ndarray, pattern: ChessboardPattern
) -> tuple[tuple[int, int] | None, float | None]:
    """The size and edge width of whatever chessboard is in view, if any.

    The size is (cols, rows) turned like ``pattern`` (more columns than rows if it has): a
    board seen turned by 90 deg is the same board.
    """
    best: tuple[int, np.ndarray, np.ndarray] | None = None
    for size in ((3, 3), (4, 4)):
        ok, corners, meta = cv2.findChessboardCornersSBWithMeta(
            grey, size, cv2.CALIB_CB_LARGER | cv2.CALIB_CB_NORMALIZE_IMAGE
        )
        if ok and meta is not None and (best is None or meta.size > best[0]):
            best = (meta.size, corners, meta)
    if best is None:
        return None, None
    _, corners, meta = best
    rows, cols = meta.shape
    width = cv2.estimateChessboardSharpness(
        grey, (cols, rows), corners.reshape(-1, 1, 2).astype(np.float32)
    )[0][0]
    small, large = sorted((int(cols), int(rows)))
    found = (large, small) if pattern.cols >= pattern.rows else (small, large)
    return found, float(width)


def detect_corners(
    image: np.ndarray,
    pattern: ChessboardPattern,
    *,
    max_edge_width_px: float = _MAX_EDGE_WIDTH_PX,
) -> CornerDetection:
    """Find the inner corners of a chessboard with sub-pixel accuracy.

    Args:
        image: uint8 grey (H, W) or BGR (H, W, 3).
        pattern: the board (only its cols x rows are used here).
        max_edge_width_px: views whose edges are wider (blurrier) than this are rejected.

    Returns:
        The corners (board-frame order) or the failure and its reason.

    Raises:
        ImageError: for an image that is not uint8 grey or BGR.
    """
    grey = _as_grey(image)
    size = (grey.shape[1], grey.shape[0])
    ok, corners = cv2.findChessboardCornersSB(
        grey, pattern.size, flags=cv2.CALIB_CB_NORMALIZE_IMAGE
    )
    if not ok:
        flags = cv2.CALIB_CB_ADAPTIVE_THRESH | cv2.CALIB_CB_NORMALIZE_IMAGE
        ok, corners = cv2.findChessboardCorners(grey, pattern.size, flags=flags)
    if not ok:
        return _not_found(grey, pattern, max_edge_width_px)
    refined = _subpixel(grey, _canonical(corners), pattern)
    width = float(
        cv2.estimateChessboardSharpness(grey, pattern.size, refined.reshape(-1, 1, 2))[0][0]
    )
    bend = worst_bend(refined.reshape(pattern.rows, pattern.cols, 2))
    if bend > _MAX_BEND:
        return CornerDetection(
            None,
            ViewFailure.IRREGULAR,
            f"the corners found do not form a regular grid (one is {bend:.2f} spacings off the "
            "line of its neighbours); retake the view with the board flatter and sharper",
            size,
            width,
            pattern.size,
        )
    if width > max_edge_width_px:
        return CornerDetection(
            None,
            ViewFailure.BLURRY,
            f"too blurry: edges {width:.1f} px wide (at most {max_edge_width_px:g}); refocus, "
            "hold still or add light",
            size,
            width,
            pattern.size,
        )
    return CornerDetection(refined, None, "", size, width, pattern.size)


def _not_found(
    grey: np.ndarray, pattern: ChessboardPattern, max_edge_width_px: float
) -> CornerDetection:
    """Why OpenCV found no ``pattern`` in a view: a board too blurry, one of another size, or
    none at all.

    Args:
        grey: uint8 (H, W) view.
        pattern: the board looked for.
        max_edge_width_px: the widest edges of a sharp enough board, px.
    """
    size = (grey.shape[1], grey.shape[0])
    found, width = _probe(grey, pattern)
    if found is not None and width is not None and width > max_edge_width_px:
        return CornerDetection(
            None,
            ViewFailure.BLURRY,
            f"too blurry to find the corners: edges {width:.1f} px wide (at most "
            f"{max_edge_width_px:g}); refocus, hold still or add light",
            size,
            width,
            found,
        )
    if found is not None and found != pattern.size:
        cols, rows = found
        return CornerDetection(
            None,
            ViewFailure.WRONG_SIZE,
            f"wrong pattern size: the board in view has {cols}x{rows} inner corners, not "
            f"{pattern}; use pattern {cols}x{rows} (inner corners, not squares), or show "
            "the whole board",
            size,
            width,
            found,
        )
    return CornerDetection(
        None,
        ViewFailure.NOT_FOUND,
        f"no {pattern} chessboard found; show the whole board with a white margin around it",
        size,
        width,
        found,
    )


def _subpixel(grey: np.ndarray, corners: np.ndarray, pattern: ChessboardPattern) -> np.ndarray:
    """The corners (cols * rows, 2) float64 refined by ``cv2.cornerSubPix`` in a window of
    half the smallest spacing between them (2-11 px), so that it holds one corner only."""
    grid = corners.reshape(pattern.rows, pattern.cols, 2)
    half = int(np.clip(0.5 * _spacings(grid), 2, 11))
    return (
        cv2.cornerSubPix(
            grey,
            corners.reshape(-1, 1, 2).astype(np.float32),
            (half, half),
            (-1, -1),
            _SUBPIX_CRITERIA,
        )
        .reshape(-1, 2)
        .astype(np.float64)
    )
