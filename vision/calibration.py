"""Chessboard calibration (Zhang's method, as Bouguet's toolbox did it for the thesis's Table 5.1).

Three steps, all pure (arrays in, frozen dataclasses out)::

    pattern = ChessboardPattern.parse("9x6", square_m=0.025)       # inner corners
    views = [detect_corners(grey, pattern) for grey in images]      # CornerDetection each
    cal = calibrate(views, pattern, names=files)                    # Calibration
    check = verify(cal)                                             # Verification, in mm

:func:`detect_corners` finds the inner corners with OpenCV's sector-based detector
(``findChessboardCornersSB``; the classic ``findChessboardCorners`` when that finds nothing) and
refines them with ``cornerSubPix`` in a window sized to the squares; a view that fails says why
(:class:`ViewFailure`): no board, a board of another size (it says which), too blurry, or corners
that do not form a regular grid.

:func:`calibrate` runs ``cv2.calibrateCameraExtended`` on the usable views: fx, fy, cx, cy and the
distortion (k1, k2, p1, p2, k3) with their standard errors (one standard deviation, from the
Jacobian at the solution and the residual variance). OpenCV's model has no skew: it is fixed at
0 and reported as 0 with a standard error of 0, as Bouguet's toolbox does by default. Note that
the "+-" column of Bouguet's toolbox (and so of the thesis's Table 5.1) is about three standard
deviations.

:func:`verify` reconstructs the board corners in 3-D the thesis's way (eq. 2.22-2.24, an image
point at a known depth): each detected corner, undistorted, is put on its ray at the depth the
calibrated extrinsics give that corner. Known distances (every pair of adjacent corners: one
square; the two diagonals) are compared with the board's, and a plane is fitted to the corners of
each view; errors and residuals are in millimetres.

Board frame: origin at the first inner corner, x along a row (``cols`` corners), y down the
columns; corner ``r * cols + c`` is at ``(c, r, 0) * square_m``. The detector returns corners in
that order, starting from the corner nearer the image's top left (a chessboard looks the same
turned by 180 deg; this picks one of the two).
"""

import logging
import math
import re
from collections.abc import Sequence
from dataclasses import dataclass
from enum import Enum

import cv2
import numpy as np

from vision.camera import CameraModel
from vision.errors import CalibrationError, ImageError

__all__ = [
    "MIN_VIEWS",
    "CalibratedView",
    "Calibration",
    "ChessboardPattern",
    "CornerDetection",
    "IntrinsicsStd",
    "Verification",
    "ViewFailure",
    "ViewVerification",
    "calibrate",
    "detect_corners",
    "reconstruct_corners",
    "verify",
]

log = logging.getLogger(__name__)

MIN_VIEWS = 3  # Zhang: each view gives 2 constraints on the 5 intrinsics of B = K^-T K^-1
_MAX_EDGE_WIDTH_PX = 5.0  # OpenCV: ~3 px for a sharp board; a Gaussian blur of sigma 2 px gives ~6
_MIN_TILT_SPREAD_DEG = 5.0  # boards all (nearly) parallel leave the focal length undetermined
_MAX_BEND = 0.2  # how far a corner may leave the line of its neighbours, in spacings
_SUBPIX_CRITERIA = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 100, 1e-4)
_CALIB_CRITERIA = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_COUNT, 200, 1e-12)
_DIST_NAMES = ("k1", "k2", "p1", "p2", "k3")


@dataclass(frozen=True)
class ChessboardPattern:
    """A chessboard: ``cols x rows`` inner corners (OpenCV's patternSize), squares of square_m.

    A board of 10 x 7 squares has 9 x 6 inner corners.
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
        """``"9x6"`` (inner corners, cols x rows) and the square side in metres.

        Raises:
            CalibrationError: for text not of the form COLSxROWS.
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
        return self.corners_px is not None


def _as_grey(image: np.ndarray) -> np.ndarray:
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
    along = np.linalg.norm(np.diff(grid, axis=1), axis=2)
    down = np.linalg.norm(np.diff(grid, axis=0), axis=2)
    return float(min(along.min(), down.min()))


def _worst_bend(grid: np.ndarray) -> float:
    """Largest departure of a corner from the midpoint of its two neighbours, in spacings."""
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
    corners = _canonical(corners)
    grid = corners.reshape(pattern.rows, pattern.cols, 2)
    # cornerSubPix's window must hold one corner only: half of the smallest spacing.
    half = int(np.clip(0.5 * _spacings(grid), 2, 11))
    refined = (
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
    width = float(
        cv2.estimateChessboardSharpness(grey, pattern.size, refined.reshape(-1, 1, 2))[0][0]
    )
    bend = _worst_bend(refined.reshape(pattern.rows, pattern.cols, 2))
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


@dataclass(frozen=True)
class IntrinsicsStd:
    """Standard errors (one standard deviation) of the calibrated parameters, same units."""

    fx: float
    fy: float
    cx: float
    cy: float
    skew: float
    k1: float
    k2: float
    p1: float
    p2: float
    k3: float

    def to_dict(self) -> dict[str, float]:
        return {
            "fx": self.fx,
            "fy": self.fy,
            "cx": self.cx,
            "cy": self.cy,
            "skew": self.skew,
            "dist": dict(zip(_DIST_NAMES, self.dist, strict=True)),
        }

    @property
    def dist(self) -> tuple[float, float, float, float, float]:
        return self.k1, self.k2, self.p1, self.p2, self.k3


@dataclass(frozen=True, eq=False)
class CalibratedView:
    """One input view of a calibration.

    Attributes:
        index: position in the sequence given to :func:`calibrate`.
        name: its name (file), or "view N".
        used: whether it took part.
        reason: "" when used, else why not.
        error_px: RMS reprojection error of its corners (used views), px.
        rvec, tvec_m: the board's pose in the camera frame, p_cam = R(rvec) p_board + tvec_m,
            shape (3,) radians / metres (used views).
        corners_px: the detected corners (used views), (cols * rows, 2).
    """

    index: int
    name: str
    used: bool
    reason: str
    error_px: float | None = None
    rvec: np.ndarray | None = None
    tvec_m: np.ndarray | None = None
    corners_px: np.ndarray | None = None

    @property
    def rotation(self) -> np.ndarray:
        """The board's rotation in the camera frame, 3 x 3."""
        if self.rvec is None:
            raise CalibrationError(f"{self.name} was not used ({self.reason}); it has no pose")
        return cv2.Rodrigues(self.rvec.reshape(3, 1))[0]


@dataclass(frozen=True, eq=False)
class Calibration:
    """Result of :func:`calibrate`.

    Attributes:
        camera: intrinsics (skew 0), distortion (k1, k2, p1, p2, k3) and image size.
        std: standard errors of the camera's parameters (skew: 0, it is not estimated).
        rms_px: RMS reprojection error over all corners of the used views.
        pattern: the board.
        views: every input view, used or not, in input order.
    """

    camera: CameraModel
    std: IntrinsicsStd
    rms_px: float
    pattern: ChessboardPattern
    views: tuple[CalibratedView, ...]

    @property
    def used_views(self) -> tuple[CalibratedView, ...]:
        return tuple(v for v in self.views if v.used)


def _why_not(views: Sequence[CalibratedView], limit: int = 6) -> str:
    """The rejected views grouped by reason: "a.png, b.png: no 9x6 chessboard found; ..."."""
    by_reason: dict[str, list[str]] = {}
    for v in views:
        if not v.used:
            by_reason.setdefault(v.reason, []).append(v.name)
    parts = []
    for reason, names in by_reason.items():
        shown = ", ".join(names[:limit])
        more = f" and {len(names) - limit} more" if len(names) > limit else ""
        parts.append(f"{shown}{more}: {reason}")
    return "; ".join(parts)


def calibrate(
    detections: Sequence[CornerDetection],
    pattern: ChessboardPattern,
    names: Sequence[str] | None = None,
    *,
    fix_k3: bool = False,
) -> Calibration:
    """Zhang's calibration of the views whose corners were found.

    Args:
        detections: one per view, from :func:`detect_corners` with the same ``pattern``.
        pattern: the board, with its square size.
        names: a name per view for messages and reports (default "view 1", ...).
        fix_k3: keep k3 at 0 (Bouguet's default, the thesis's four coefficients).

    Returns:
        The calibration, with every view's use, error and pose.

    Raises:
        CalibrationError: fewer than 3 usable views (naming how many were usable and why the
            others were not), views of different image sizes or pattern, boards all at the
            same tilt, or a solution that does not converge.
    """
    names = list(names) if names is not None else [f"view {i + 1}" for i in range(len(detections))]
    if len(names) != len(detections):
        raise CalibrationError(f"{len(names)} names for {len(detections)} views; give one each")
    if not detections:
        raise CalibrationError(f"no views given; calibration needs at least {MIN_VIEWS}")
    size = detections[0].image_size
    for name, d in zip(names, detections, strict=True):
        if d.image_size != size:
            raise CalibrationError(
                f"{name} is {d.image_size[0]} x {d.image_size[1]} px, {names[0]} "
                f"{size[0]} x {size[1]}; calibrate one camera at one resolution at a time"
            )
        if d.found and d.corners_px.shape != (pattern.n_corners, 2):
            raise CalibrationError(
                f"{name} has {len(d.corners_px)} corners, pattern {pattern} needs "
                f"{pattern.n_corners}; detect the corners with the same pattern"
            )
    views = [
        CalibratedView(i, n, d.found, d.reason)
        for i, (n, d) in enumerate(zip(names, detections, strict=True))
    ]
    used = [i for i, d in enumerate(detections) if d.found]
    if len(used) < MIN_VIEWS:
        why = _why_not(views)
        raise CalibrationError(
            f"{len(used)} of {len(detections)} views usable, calibration needs at least "
            f"{MIN_VIEWS}" + (f": {why}" if why else "; take more views of the board")
        )
    obj = [pattern.object_points().astype(np.float32)] * len(used)
    img = [detections[i].corners_px.astype(np.float32) for i in used]
    flags = cv2.CALIB_FIX_K3 if fix_k3 else 0
    try:
        rms, K, D, rvecs, tvecs, std_in, _, per_view = cv2.calibrateCameraExtended(
            obj, img, size, None, None, flags=flags, criteria=_CALIB_CRITERIA
        )
    except cv2.error as err:
        raise CalibrationError(
            f"calibration of {len(used)} views failed in OpenCV ({err.err}); the views may be "
            "too alike: tilt the board more between views"
        ) from err
    D = np.zeros(5) if D is None else np.ravel(D)[:5]
    std_in = np.ravel(std_in)
    if not (np.all(np.isfinite(K)) and np.all(np.isfinite(D)) and np.isfinite(rms)):
        raise CalibrationError(
            f"calibration of {len(used)} views did not converge; tilt the board more between views"
        )
    normals = np.array([cv2.Rodrigues(r)[0][:, 2] for r in rvecs])
    spread = math.degrees(math.acos(float(np.clip((normals @ normals.T).min(), -1.0, 1.0))))
    if spread < _MIN_TILT_SPREAD_DEG:
        raise CalibrationError(
            f"the {len(used)} usable views show the board at nearly the same tilt (planes within "
            f"{spread:.1f} deg of each other), which leaves the focal length undetermined; tilt "
            "the board by 10-45 deg in different directions between views"
        )
    camera = CameraModel(
        float(K[0, 0]),
        float(K[1, 1]),
        float(K[0, 2]),
        float(K[1, 2]),
        0.0,
        tuple(float(v) for v in D),
        int(size[0]),
        int(size[1]),
    )
    s = [float(v) if np.isfinite(v) else math.nan for v in std_in[:9]]
    std = IntrinsicsStd(s[0], s[1], s[2], s[3], 0.0, s[4], s[5], s[6], s[7], s[8])
    for k, i in enumerate(used):
        views[i] = CalibratedView(
            i,
            names[i],
            True,
            "",
            float(np.ravel(per_view)[k]),
            np.ravel(rvecs[k]).astype(np.float64),
            np.ravel(tvecs[k]).astype(np.float64),
            detections[i].corners_px,
        )
    if len(used) < len(detections):
        log.info("views not used: %s", _why_not(views))
    log.info("calibrated from %d of %d views, RMS %.4f px", len(used), len(detections), rms)
    return Calibration(camera, std, float(rms), pattern, tuple(views))


@dataclass(frozen=True)
class ViewVerification:
    """Reconstruction errors of one view, mm.

    Attributes:
        name: the view.
        adjacent_rms_mm, adjacent_max_mm: RMS and largest |distance - square| over all pairs of
            adjacent corners.
        diagonal_error_mm: the larger |error| of the two board diagonals (first to last corner,
            and the other two extreme corners).
        plane_rms_mm: RMS distance of the reconstructed corners from their fitted plane.
    """

    name: str
    adjacent_rms_mm: float
    adjacent_max_mm: float
    diagonal_error_mm: float
    plane_rms_mm: float


@dataclass(frozen=True)
class Verification:
    """Reconstruction errors over all used views, mm (see :func:`verify`)."""

    adjacent_rms_mm: float
    adjacent_max_mm: float
    diagonal_rms_mm: float
    diagonal_max_mm: float
    plane_rms_mm: float
    plane_max_mm: float
    views: tuple[ViewVerification, ...]

    def to_dict(self) -> dict:
        return {
            "method": "corners on their undistorted rays at the depth of the extrinsics "
            "(eq. 2.22-2.24)",
            "adjacent_rms_mm": self.adjacent_rms_mm,
            "adjacent_max_mm": self.adjacent_max_mm,
            "diagonal_rms_mm": self.diagonal_rms_mm,
            "diagonal_max_mm": self.diagonal_max_mm,
            "plane_rms_mm": self.plane_rms_mm,
            "plane_max_mm": self.plane_max_mm,
            "views": [vars(v) for v in self.views],
        }


def reconstruct_corners(cal: Calibration, view: CalibratedView) -> np.ndarray:
    """The view's detected corners in 3-D, camera frame, (cols * rows, 3) metres.

    Each corner is undistorted and put on its ray at the depth (z) that the view's extrinsics
    give the corresponding board point: X = x Z, Y = y Z with (x, y) normalised (eq. 2.22-2.23).

    Raises:
        CalibrationError: for a view that was not used.
    """
    board_cam = cal.pattern.object_points() @ view.rotation.T + view.tvec_m
    rays = cal.camera.unproject(view.corners_px)
    return rays * board_cam[:, 2:3]


def verify(cal: Calibration) -> Verification:
    """Reconstruct every used view's board and compare it with the real one.

    Returns:
        Distances between adjacent corners against the square size, both diagonals against
        their length, and the residual of a plane fitted to each view's corners, in mm.
    """
    p = cal.pattern
    diag_true = math.hypot(p.cols - 1, p.rows - 1) * p.square_m
    per_view, adjacent, diagonals, plane = [], [], [], []
    for view in cal.used_views:
        grid = reconstruct_corners(cal, view).reshape(p.rows, p.cols, 3)
        steps = np.concatenate(
            [np.linalg.norm(np.diff(grid, axis=a), axis=2).ravel() for a in (0, 1)]
        )
        adj = (steps - p.square_m) * 1000.0
        corners = ((0, 0), (-1, -1)), ((-1, 0), (0, -1))  # the two diagonals
        diag = np.array([np.linalg.norm(grid[a] - grid[b]) - diag_true for a, b in corners])
        diag *= 1000.0
        pts = grid.reshape(-1, 3)
        centred = pts - pts.mean(axis=0)
        normal = np.linalg.svd(centred, full_matrices=False)[2][-1]
        off = centred @ normal * 1000.0
        adj_rms, plane_rms = float(np.sqrt(np.mean(adj**2))), float(np.sqrt(np.mean(off**2)))
        per_view.append(
            ViewVerification(
                view.name, adj_rms, float(np.abs(adj).max()), float(np.abs(diag).max()), plane_rms
            )
        )
        adjacent.append(adj)
        diagonals.append(diag)
        plane.append(off)
    adj_all, diag_all, plane_all = (np.concatenate(a) for a in (adjacent, diagonals, plane))
    return Verification(
        float(np.sqrt(np.mean(adj_all**2))),
        float(np.abs(adj_all).max()),
        float(np.sqrt(np.mean(diag_all**2))),
        float(np.abs(diag_all).max()),
        float(np.sqrt(np.mean(plane_all**2))),
        float(np.abs(plane_all).max()),
        tuple(per_view),
    )
