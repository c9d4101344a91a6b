"""Zhang's calibration of a camera from chessboard views, as Bouguet's toolbox did it for the
thesis's Table 5.1: intrinsics and distortion with their standard errors, and every view's
pose. The method is described in ``docs/vision.md``.
"""

import logging
import math
from collections.abc import Sequence
from dataclasses import dataclass

import cv2
import numpy as np

from vision.calibration.chessboard import ChessboardPattern, CornerDetection
from vision.camera import CameraModel
from vision.errors import CalibrationError

__all__ = ["MIN_VIEWS", "CalibratedView", "Calibration", "IntrinsicsStd", "calibrate"]

log = logging.getLogger(__name__)

MIN_VIEWS = 3  # Zhang: each view gives 2 constraints on the 5 intrinsics of B = K^-T K^-1
_MIN_TILT_SPREAD_DEG = 5.0  # boards all (nearly) parallel leave the focal length undetermined
_CALIB_CRITERIA = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_COUNT, 200, 1e-12)
_DIST_NAMES = ("k1", "k2", "p1", "p2", "k3")


@dataclass(frozen=True)
class IntrinsicsStd:
    """Standard errors (one standard deviation) of the calibrated parameters, same units.

    Attributes:
        fx, fy, cx, cy: of the focal lengths and the principal point, px.
        skew: 0 (it is not estimated).
        k1, k2, p1, p2, k3: of the distortion coefficients.
    """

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
        """The standard errors as plain numbers for JSON, laid out as :meth:`CameraModel.to_dict`.

        Returns:
            fx, fy, cx, cy, skew, and "dist" as a dict k1 .. k3.
        """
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
        """The distortion coefficients' standard errors, (k1, k2, p1, p2, k3)."""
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
        """The board's rotation in the camera frame, (3, 3) float64 (``cv2.Rodrigues`` of rvec).

        Raises:
            CalibrationError: for a view that was not used.
        """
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
        """The views that took part, in input order."""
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
    names = _view_names(detections, pattern, names)
    size = detections[0].image_size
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
    rms, K, D, rvecs, tvecs, std_in, per_view = _solve(
        [detections[i].corners_px for i in used], pattern, size, fix_k3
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


def _view_names(
    detections: Sequence[CornerDetection],
    pattern: ChessboardPattern,
    names: Sequence[str] | None,
) -> list[str]:
    """The views' names (given, or "view 1", ...), once the views are checked to be of one
    image size and, where found, of ``pattern``'s corners.

    Raises:
        CalibrationError: no views, a name missing or extra, or views that do not match.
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
    return names


def _solve(
    corners_px: list[np.ndarray], pattern: ChessboardPattern, size: tuple[int, int], fix_k3: bool
) -> tuple:
    """``cv2.calibrateCameraExtended`` on the usable views, its solution checked.

    Args:
        corners_px: each usable view's corners, (cols * rows, 2) float64 px.
        pattern: the board.
        size: (width, height) of the images, px.
        fix_k3: keep k3 at 0.

    Returns:
        (rms px, K (3, 3), D (5,), rvecs, tvecs, standard errors (at least 9,) of fx, fy, cx,
        cy, k1, k2, p1, p2, k3, per-view RMS errors), as OpenCV gives them.

    Raises:
        CalibrationError: OpenCV failed, did not converge, or the boards all show one tilt.
    """
    n = len(corners_px)
    obj = [pattern.object_points().astype(np.float32)] * n
    img = [c.astype(np.float32) for c in corners_px]
    flags = cv2.CALIB_FIX_K3 if fix_k3 else 0
    try:
        rms, K, D, rvecs, tvecs, std_in, _, per_view = cv2.calibrateCameraExtended(
            obj, img, size, None, None, flags=flags, criteria=_CALIB_CRITERIA
        )
    except cv2.error as err:
        raise CalibrationError(
            f"calibration of {n} views failed in OpenCV ({err.err}); the views may be "
            "too alike: tilt the board more between views"
        ) from err
    D = np.zeros(5) if D is None else np.ravel(D)[:5]
    std_in = np.ravel(std_in)
    if not (np.all(np.isfinite(K)) and np.all(np.isfinite(D)) and np.isfinite(rms)):
        raise CalibrationError(
            f"calibration of {n} views did not converge; tilt the board more between views"
        )
    normals = np.array([cv2.Rodrigues(r)[0][:, 2] for r in rvecs])
    spread = math.degrees(math.acos(float(np.clip((normals @ normals.T).min(), -1.0, 1.0))))
    if spread < _MIN_TILT_SPREAD_DEG:
        raise CalibrationError(
            f"the {n} usable views show the board at nearly the same tilt (planes within "
            f"{spread:.1f} deg of each other), which leaves the focal length undetermined; tilt "
            "the board by 10-45 deg in different directions between views"
        )
    return rms, K, D, rvecs, tvecs, std_in, per_view
