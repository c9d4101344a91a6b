"""Errors raised by the vision package.

The tree::

    VisionError
     ├── ImageError(VisionError, ValueError)        an image of the wrong dtype, size or channels
     ├── CameraModelError(VisionError, ValueError)  a camera model or camera file that is unusable
     ├── CalibrationError(VisionError, ValueError)  views or correspondences calibration cannot use
     ├── ParameterError(VisionError, ValueError)    a method parameter out of range (a threshold,
     │                                              a width, T1 <= T2)
     ├── OcrError(VisionError, ValueError)          an unknown OCR engine, no template fonts
     ├── OcrUnavailable(VisionError, RuntimeError)  Tesseract, its bindings or its language data
     │                                              are not installed
     └── DirectoryError(VisionError, ValueError)    a directory of occupants that cannot be used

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


class ParameterError(VisionError, ValueError):
    """A parameter of a vision method out of range: a Canny threshold, a Gaussian width."""


class OcrError(VisionError, ValueError):
    """An OCR request that cannot be met: an unknown engine, no fonts for the templates."""


class OcrUnavailable(VisionError, RuntimeError):
    """Tesseract, its Python bindings or its language data are not installed; the message says
    what to install."""


class DirectoryError(VisionError, ValueError):
    """A directory of occupants that is empty or has an entry without a name or room."""
