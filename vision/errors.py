"""Errors raised by the vision package.

The tree::

    VisionError
     ├── ImageError(VisionError, ValueError)        an image of the wrong dtype, size or channels
     ├── CameraModelError(VisionError, ValueError)  a camera model or camera file that is unusable
     └── CalibrationError(VisionError, ValueError)  views or correspondences calibration cannot use

Every message names the offending value or file and says what to do.
"""


class VisionError(Exception):
    """Base of every error raised by :mod:`vision`."""


class ImageError(VisionError, ValueError):
    """An image array of the wrong dtype, size or number of channels."""


class CameraModelError(VisionError, ValueError):
    """Camera parameters out of range, or a camera file missing a field."""


class CalibrationError(VisionError, ValueError):
    """Too few usable views or correspondences, or a pattern that was not found."""
