"""Doorplates: find the plate's quadrilateral in a frame (Harris corners, candidate quads,
refinement, verification), judge glare, and rectify it for OCR. The algorithm is described in
``docs/doorplates.md``.

::

    plate = detect_plate(frame)                  # PlateDetection, or NoPlate with the reason
    if plate.found and plate.readable:
        crop = rectify_plate(frame, plate.corners_px)
"""

from vision.plate.detect import (
    NoPlate,
    NoPlateReason,
    PlateDetection,
    detect_plate,
    detect_plates,
    rectify_plate,
)
from vision.plate.params import DEFAULT_PARAMS, Advice, GlareCheck, PlateParams
from vision.plate.writing import assess_glare

__all__ = [
    "DEFAULT_PARAMS",
    "Advice",
    "GlareCheck",
    "NoPlate",
    "NoPlateReason",
    "PlateDetection",
    "PlateParams",
    "assess_glare",
    "detect_plate",
    "detect_plates",
    "rectify_plate",
]
