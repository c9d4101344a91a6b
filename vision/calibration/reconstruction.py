"""The calibration checked the thesis's way (eq. 2.22-2.24): every used view's corners put back
in 3-D on their undistorted rays at the depth of the view's extrinsics, and compared with the
board (adjacent corners, diagonals, flatness), in millimetres. See ``docs/vision.md``.
"""

import math
from dataclasses import dataclass

import numpy as np

from vision.calibration.zhang import CalibratedView, Calibration

__all__ = ["Verification", "ViewVerification", "reconstruct_corners", "verify"]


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
    """Reconstruction errors over all used views, mm (see :func:`verify`).

    Attributes:
        adjacent_rms_mm, adjacent_max_mm: RMS and largest |distance - square| over all pairs of
            adjacent corners of all views.
        diagonal_rms_mm, diagonal_max_mm: the same for the two diagonals of every view.
        plane_rms_mm, plane_max_mm: RMS and largest distance of the corners from their view's
            fitted plane.
        views: each used view's errors, in order.
    """

    adjacent_rms_mm: float
    adjacent_max_mm: float
    diagonal_rms_mm: float
    diagonal_max_mm: float
    plane_rms_mm: float
    plane_max_mm: float
    views: tuple[ViewVerification, ...]

    def to_dict(self) -> dict:
        """The verification as plain numbers for JSON, with the method in words.

        Returns:
            The fields by name, each view's as a dict, and "method".
        """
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
    """The view's detected corners in 3-D, in the camera frame.

    Each corner is undistorted and put on its ray at the depth (z) that the view's extrinsics
    give the corresponding board point: X = x Z, Y = y Z with (x, y) normalised (eq. 2.22-2.23).

    Args:
        cal: the calibration.
        view: one of its used views.

    Returns:
        (cols * rows, 3) float64, metres, in the detector's order.

    Raises:
        CalibrationError: for a view that was not used.
    """
    board_cam = cal.pattern.object_points() @ view.rotation.T + view.tvec_m
    rays = cal.camera.unproject(view.corners_px)
    return rays * board_cam[:, 2:3]


def verify(cal: Calibration) -> Verification:
    """Reconstruct every used view's board and compare it with the real one.

    Args:
        cal: the calibration, with at least one used view.

    Returns:
        Distances between adjacent corners against the square size, both diagonals against
        their length, and the residual of a plane fitted to each view's corners, in mm, over all
        views and per view.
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
