"""Pure image functions: camera model and calibration, lines, doorplates, OCR.

Arrays in, arrays out: nothing here shows windows or writes files. Errors derive from
:class:`vision.errors.VisionError`.
"""

from vision.calibration import (
    Calibration,
    ChessboardPattern,
    CornerDetection,
    calibrate,
    detect_corners,
    verify,
)
from vision.camera import THESIS_CAMERA, CameraModel
from vision.dlt import decompose_projection, dlt, rq
from vision.errors import CalibrationError, CameraModelError, ImageError, VisionError
from vision.mount import CameraMount
from vision.units import measure_between, object_distance_m, object_size_m

__all__ = [
    "THESIS_CAMERA",
    "Calibration",
    "CalibrationError",
    "CameraModel",
    "CameraModelError",
    "CameraMount",
    "ChessboardPattern",
    "CornerDetection",
    "ImageError",
    "VisionError",
    "calibrate",
    "decompose_projection",
    "detect_corners",
    "dlt",
    "measure_between",
    "object_distance_m",
    "object_size_m",
    "rq",
    "verify",
]
