"""Chessboard calibration (Zhang's method, as Bouguet's toolbox did it for the thesis's Table 5.1).

Three steps, all pure (arrays in, frozen dataclasses out); the method is described in
``docs/vision.md``::

    pattern = ChessboardPattern.parse("9x6", square_m=0.025)       # inner corners
    views = [detect_corners(grey, pattern) for grey in images]      # CornerDetection each
    cal = calibrate(views, pattern, names=files)                    # Calibration
    check = verify(cal)                                             # Verification, in mm
"""

from vision.calibration.chessboard import (
    ChessboardPattern,
    CornerDetection,
    ViewFailure,
    detect_corners,
    worst_bend,
)
from vision.calibration.reconstruction import (
    Verification,
    ViewVerification,
    reconstruct_corners,
    verify,
)
from vision.calibration.zhang import (
    MIN_VIEWS,
    CalibratedView,
    Calibration,
    IntrinsicsStd,
    calibrate,
)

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
    "worst_bend",
]
