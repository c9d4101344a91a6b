"""Unit conversions and object sizes from images (the thesis's eq. 2.19-2.24, Table 5.2).

Pure functions on scalars. Lengths are metres unless a name says otherwise (``_mm``, ``_px``);
pixel counts and focal lengths from calibration are in pixels (``_px``). The thesis's sizing
on the image plane (:func:`object_size_from_sensor_m`) and the pinhole form in pixels
(:func:`object_size_m`) agree when the depth is taken from the optical centre; how they relate
is described in ``docs/vision.md``::

    >>> round(object_size_m(100.0, 2.0, 677.852), 4)
    0.295
"""

from dataclasses import dataclass
from functools import partial

import numpy as np

from vision._validate import measure
from vision.camera import CameraModel
from vision.errors import CameraModelError

__all__ = [
    "MM_PER_INCH",
    "FocalLengthMm",
    "PixelSize",
    "focal_length_mm",
    "measure_between",
    "object_distance_m",
    "object_size_from_sensor_m",
    "object_size_m",
    "pixel_size",
    "pixel_size_from_dpi",
    "pixels_to_mm",
]

MM_PER_INCH = 25.4


@dataclass(frozen=True)
class PixelSize:
    """The size of one pixel (eq. 2.19-2.20: the thesis's alpha and beta).

    Attributes:
        width_m: alpha, the pixel's extent along an image row (x), metres.
        height_m: beta, its extent along a column (y), metres.
    """

    width_m: float
    height_m: float


@dataclass(frozen=True)
class FocalLengthMm:
    """Focal lengths in millimetres with their standard errors (Table 5.2).

    Attributes:
        fx_mm, fy_mm: the focal lengths, mm.
        fx_err_mm, fy_err_mm: their standard errors, mm.
    """

    fx_mm: float
    fy_mm: float
    fx_err_mm: float
    fy_err_mm: float


# a bad size, distance or focal length is a bad camera model's number
_measure = partial(measure, error=CameraModelError)


def pixel_size(width_m: float, height_m: float, width_px: int, height_px: int) -> PixelSize:
    """The size of a pixel from the dimensions of a sensor or display (eq. 2.19-2.20).

    ``alpha = N / n`` and ``beta = M / m``, for an N x M (metres) area showing n x m pixels.

    Args:
        width_m, height_m: the width and height of the sensor or display, metres.
        width_px, height_px: how many pixels it shows across and down (640 and 480 for the thesis's
            camera).

    Returns:
        The pixel's width and height, metres.

    Raises:
        CameraModelError: when a dimension is not finite and > 0.
    """
    w = _measure(width_m, "width_m", "give the sensor or display width in metres")
    h = _measure(height_m, "height_m", "give the sensor or display height in metres")
    n = _measure(width_px, "width_px", "give the number of pixels across the image, e.g. 640")
    m = _measure(height_px, "height_px", "give the number of pixels down the image, e.g. 480")
    return PixelSize(w / n, h / m)


def pixel_size_from_dpi(dpi_x: float, dpi_y: float | None = None) -> PixelSize:
    """The size of a pixel at a resolution in dots (pixels) per inch: 25.4 mm / dpi.

    Args:
        dpi_x: pixels per inch along a row.
        dpi_y: pixels per inch along a column; the same as ``dpi_x`` when omitted.

    Returns:
        The pixel's width and height, metres.

    Raises:
        CameraModelError: when a resolution is not finite and > 0.
    """
    dx = _measure(dpi_x, "dpi_x", "give the resolution in pixels per inch, e.g. 312")
    dy = dx if dpi_y is None else _measure(dpi_y, "dpi_y", "give pixels per inch, e.g. 312")
    return PixelSize(MM_PER_INCH / dx / 1000.0, MM_PER_INCH / dy / 1000.0)


def pixels_to_mm(length_px: float, dpi: float) -> float:
    """A length in pixels as millimetres at ``dpi`` pixels per inch (eq. 2.21).

    ``mm = px * 25.4 / dpi``.

    Args:
        length_px: the length, px, >= 0.
        dpi: the resolution, pixels per inch.

    Returns:
        The length, mm.

    Raises:
        CameraModelError: when the length is negative or not finite, or dpi is not > 0.
    """
    px = _measure(length_px, "length_px", "give a length in pixels", allow_zero=True)
    d = _measure(dpi, "dpi", "give the resolution in pixels per inch, e.g. 312")
    return px * MM_PER_INCH / d


def focal_length_mm(
    fx_px: float,
    fy_px: float,
    pixel: PixelSize,
    fx_err_px: float = 0.0,
    fy_err_px: float = 0.0,
) -> FocalLengthMm:
    """Focal lengths in millimetres from calibrated ones in pixels (Table 5.2).

    ``f_mm = f_px * pixel size``, and the standard errors scale the same way (the pixel size taken
    as exact). Table 5.2 used one pitch for both axes, 25.4 mm / 312.5 dpi.

    Args:
        fx_px, fy_px: focal lengths from calibration, px (Table 5.1: 677.852, 680.841).
        pixel: the pixel size, from :func:`pixel_size` or :func:`pixel_size_from_dpi`.
        fx_err_px, fy_err_px: their standard errors, px (Table 5.1: 2.896, 2.825).

    Returns:
        The focal lengths and their standard errors, mm.

    Raises:
        CameraModelError: when a focal length is not > 0 or an error is negative.
    """
    fx = _measure(fx_px, "fx_px", "give the calibrated focal length in pixels")
    fy = _measure(fy_px, "fy_px", "give the calibrated focal length in pixels")
    ex = _measure(fx_err_px, "fx_err_px", "give a standard error >= 0 px", allow_zero=True)
    ey = _measure(fy_err_px, "fy_err_px", "give a standard error >= 0 px", allow_zero=True)
    aw = _measure(pixel.width_m, "pixel.width_m", "give the pixel size in metres") * 1000.0
    ah = _measure(pixel.height_m, "pixel.height_m", "give the pixel size in metres") * 1000.0
    return FocalLengthMm(fx * aw, fy * ah, ex * aw, ey * ah)


def object_size_from_sensor_m(
    size_on_sensor_m: float, distance_m: float, focal_length_m: float
) -> float:
    """The thesis's object size from its image on the image plane (eq. 2.22-2.24).

    ``Delta_X = Delta_x (Z + f) / f``.

    Args:
        size_on_sensor_m: Delta_x, the image's size on the image plane (pixels times the pixel
            size), metres.
        distance_m: Z, the distance from the image plane to the object, metres; the object's
            depth from the optical centre is Z + f (see ``docs/vision.md``).
        focal_length_m: f, metres.

    Returns:
        The object's size, metres.

    Raises:
        CameraModelError: when a size is negative or a distance or focal length is not > 0.
    """
    dx = _measure(size_on_sensor_m, "size_on_sensor_m", "give a size >= 0 m", allow_zero=True)
    z = _measure(distance_m, "distance_m", "give the distance to the object in metres")
    f = _measure(focal_length_m, "focal_length_m", "give the focal length in metres")
    return dx * (z + f) / f


def object_size_m(size_px: float, distance_m: float, focal_px: float) -> float:
    """The size of an object from the size of its image in pixels (pinhole model).

    ``Delta_X = Delta_px * Z / f_px``, for an object lying in a plane parallel to the image at
    depth Z; the pixel form of eq. 2.23 (see ``docs/vision.md``). The pixels are distortion-free
    (undistort the image or the points first).

    Args:
        size_px: the image's extent along x (use fx) or y (use fy), px.
        distance_m: Z, the depth of the object from the optical centre, metres.
        focal_px: the focal length along the same axis, px.

    Returns:
        The object's size, metres.

    Raises:
        CameraModelError: when the size is negative or the distance or focal length is not > 0.
    """
    s = _measure(size_px, "size_px", "give the image's size in pixels", allow_zero=True)
    z = _measure(distance_m, "distance_m", "give the depth of the object in metres")
    f = _measure(focal_px, "focal_px", "give the calibrated focal length in pixels")
    return s * z / f


def object_distance_m(size_m: float, size_px: float, focal_px: float) -> float:
    """The depth of an object of known size from the size of its image (inverse of the above).

    ``Z = f_px * Delta_X / Delta_px``: the depth from the optical centre, for an object parallel to
    the image plane; the thesis's distance from the image plane is this minus f.

    Args:
        size_m: the object's real size, metres.
        size_px: its (distortion-free) image's size along the same axis as ``focal_px``, px.
        focal_px: focal length, px.

    Returns:
        The depth Z, metres.

    Raises:
        CameraModelError: when a size or the focal length is not > 0.
    """
    s = _measure(size_m, "size_m", "give the object's real size in metres")
    p = _measure(size_px, "size_px", "measure a nonzero image size in pixels")
    f = _measure(focal_px, "focal_px", "give the calibrated focal length in pixels")
    return f * s / p


def measure_between(
    camera: CameraModel,
    p1_px: tuple[float, float],
    p2_px: tuple[float, float],
    distance_m: float,
) -> float:
    """The real distance between two image points that lie on a plane at depth ``distance_m``.

    The points are undistorted with the camera model, their rays back-projected onto the plane
    z = ``distance_m`` of the camera frame (parallel to the image plane), and the distance taken
    between the two points there. Exact for points on that plane; for a distortion-free camera and
    two points on one row it is :func:`object_size_m`.

    Args:
        camera: the camera that took the image.
        p1_px, p2_px: (x, y) pixels, as seen in the (distorted) image.
        distance_m: depth of the plane from the optical centre, metres.

    Returns:
        The distance between the two points on the plane, metres.

    Raises:
        CameraModelError: when a point is not two finite numbers inside the image, or the distance
            is not finite and > 0.
    """
    z = _measure(distance_m, "distance_m", "give the depth of the measured plane in metres")
    points = []
    for name, p in (("p1_px", p1_px), ("p2_px", p2_px)):
        try:
            a = np.asarray(p, dtype=np.float64)
        except (TypeError, ValueError) as err:
            raise CameraModelError(f"{name} = {p!r} is not a point; give (x, y) pixels") from err
        if a.shape != (2,) or not np.all(np.isfinite(a)):
            raise CameraModelError(f"{name} = {p!r} is not a point; give (x, y) pixels")
        # The distortion model is fitted (and its inverse converges) only over the image.
        inside_x = -0.5 <= a[0] <= camera.width_px - 0.5
        inside_y = -0.5 <= a[1] <= camera.height_px - 0.5
        if not (inside_x and inside_y):
            raise CameraModelError(
                f"{name} = ({a[0]:g}, {a[1]:g}) px is outside the camera's "
                f"{camera.width_px} x {camera.height_px} image; give a point in the image"
            )
        points.append(a)
    rays = camera.unproject(np.stack(points))
    on_plane = rays * z
    return float(np.linalg.norm(on_plane[1] - on_plane[0]))
