"""Pure image functions: camera model and calibration, lines, doorplates, OCR.

Arrays in, arrays out: nothing here shows windows or writes files. Errors derive from
:class:`vision.errors.VisionError`. The perception of a frame::

    view = corridor_view(frame)             # door edges, verdict, roll/pitch/heading/offset
    plate = detect_plate(frame)             # PlateDetection, or NoPlate with the reason
    if plate.found and plate.readable:
        crop = rectify_plate(frame, plate.corners_px)
        text = make_engine("tesseract").read(crop).text
        match = Directory(occupants).match(text)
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
from vision.corners import Corners, harris_corners
from vision.directory import Directory, Match, MatchKind, Occupant, canonical
from vision.dlt import decompose_projection, dlt, rq
from vision.errors import CalibrationError, CameraModelError, ImageError, VisionError
from vision.mount import CameraMount
from vision.ocr import OcrResult, available_engines, make_engine
from vision.plate.detect import NoPlate, PlateDetection, detect_plate, detect_plates, rectify_plate
from vision.plate.params import Advice, PlateParams
from vision.plate.writing import assess_glare
from vision.positioning import (
    CorridorGeometry,
    CorridorView,
    Estimate,
    PositioningParams,
    Segment,
    Verdict,
    canny,
    corridor_view,
    hough_segments,
)
from vision.units import measure_between, object_distance_m, object_size_m

__all__ = [
    "THESIS_CAMERA",
    "Advice",
    "Calibration",
    "CalibrationError",
    "CameraModel",
    "CameraModelError",
    "CameraMount",
    "ChessboardPattern",
    "CornerDetection",
    "Corners",
    "CorridorGeometry",
    "CorridorView",
    "Directory",
    "Estimate",
    "ImageError",
    "Match",
    "MatchKind",
    "NoPlate",
    "Occupant",
    "OcrResult",
    "PlateDetection",
    "PlateParams",
    "PositioningParams",
    "Segment",
    "Verdict",
    "VisionError",
    "assess_glare",
    "available_engines",
    "calibrate",
    "canny",
    "canonical",
    "corridor_view",
    "decompose_projection",
    "detect_corners",
    "detect_plate",
    "detect_plates",
    "dlt",
    "harris_corners",
    "hough_segments",
    "make_engine",
    "measure_between",
    "object_distance_m",
    "object_size_m",
    "rectify_plate",
    "rq",
    "verify",
]
