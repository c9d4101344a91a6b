"""Tests of vision.units: the thesis's unit conversions (eq. 2.19-2.24), Table 5.2, measuring.

References: numbers worked out by hand, Table 5.2 of the thesis, and projection with
``cv2.projectPoints``.

How Table 5.2 was computed, worked out from its numbers (the thesis does not say all of it):

- Focal length: ``f_mm = f_px * 25.4 / dpi`` (eq. 2.21) with the same dpi for both axes, about
  312.5 (printed as 312): 677.852 * 25.4 / 312.5 = 55.0958 mm (printed 55.095) and 680.841 *
  25.4 / 312.5 = 55.3388 mm (printed 55.338); the errors 2.896 and 2.825 px give 0.23539 and
  0.22962 mm (printed 0.2354 and 0.2296). With 312 dpi exactly fx would be 55.184 mm; with
  the printed pixel height 0.0079 cm fy would be 53.79 mm. So the table's pixel size
  0.008 cm is 25.4 mm / 312.5 = 0.008128 cm rounded, and fy did not use the 0.0079 cm height.
- Object size: Fig. 5.8's caption "x=68cm, y=215cm" read as the object's image extents in
  pixels (the ratio 215 / 68 = 3.162 is the table's 26.73 / 8.45 = 3.163, so one scale serves
  both axes), times the printed pixel width 0.08 mm, through eq. 2.23 with f = 55.095 mm and
  Z = 800 mm: 84.43 mm and 266.95 mm, the table's 8.45 and 26.73 cm within the +-0.5 px to
  which the caption's extents are rounded. This is not consistent with the focal length, which
  used 0.08128 mm a pixel (8.58 cm for the 68 px). The tests below pin both as the thesis did.
"""

import math

import cv2
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from vision.camera import THESIS_CAMERA, CameraModel
from vision.errors import CameraModelError
from vision.units import (
    MM_PER_INCH,
    FocalLengthMm,
    PixelSize,
    focal_length_mm,
    measure_between,
    object_distance_m,
    object_size_from_sensor_m,
    object_size_m,
    pixel_size,
    pixel_size_from_dpi,
    pixels_to_mm,
)

finite = {"allow_nan": False, "allow_infinity": False}
IDEAL = THESIS_CAMERA.without_distortion()


# --- eq. 2.19-2.21 --------------------------------------------------------------------------


def test_pixel_size_is_display_size_over_pixel_count():
    # A 5.2 x 3.8 cm display showing 640 x 480 (the thesis does not give its display's size;
    # this one prints as Table 5.2's 0.008 x 0.0079 cm).
    got = pixel_size(0.052, 0.038, 640, 480)
    assert got == PixelSize(pytest.approx(0.052 / 640), pytest.approx(0.038 / 480))
    assert round(got.width_m * 100, 3) == 0.008
    assert round(got.height_m * 100, 4) == 0.0079


def test_pixel_size_from_dpi():
    assert pixel_size_from_dpi(312.5) == PixelSize(pytest.approx(8.128e-5), pytest.approx(8.128e-5))
    assert pixel_size_from_dpi(100.0, 200.0) == PixelSize(
        pytest.approx(2.54e-4), pytest.approx(1.27e-4)
    )


def test_pixels_to_mm_is_eq_2_21():
    assert MM_PER_INCH == 25.4
    assert pixels_to_mm(312.5, 312.5) == pytest.approx(25.4)
    assert pixels_to_mm(68, 312.5) == pytest.approx(5.52704)
    assert pixels_to_mm(0, 312) == 0.0


def test_table_5_2_dpi_and_pixel_width_agree():
    # 0.008128 cm a pixel is 312.5 dpi; the table prints 0.008 and 312.
    assert math.isclose(2.54 / 0.008128, 312.5)
    assert round(pixel_size_from_dpi(312.5).width_m * 100, 3) == 0.008


# --- Table 5.2 ------------------------------------------------------------------------------


def test_focal_length_mm_reproduces_table_5_2():
    got = focal_length_mm(677.852, 680.841, pixel_size_from_dpi(312.5), 2.896, 2.825)
    assert isinstance(got, FocalLengthMm)
    # Within one unit of the last printed digit.
    assert got.fx_mm == pytest.approx(55.095, abs=1e-3)
    assert got.fy_mm == pytest.approx(55.338, abs=1e-3)
    assert got.fx_err_mm == pytest.approx(0.2354, abs=1e-4)
    assert got.fy_err_mm == pytest.approx(0.2296, abs=1e-4)
    # And exactly f_px * 0.08128 mm, by hand.
    assert got.fx_mm == pytest.approx(55.09581056, rel=1e-12)
    assert got.fy_err_mm == pytest.approx(0.229616, rel=1e-12)


def test_focal_length_mm_with_different_pixel_sides():
    got = focal_length_mm(1000.0, 500.0, PixelSize(5e-6, 4e-6), 10.0)
    assert got == FocalLengthMm(pytest.approx(5.0), pytest.approx(2.0), pytest.approx(0.05), 0.0)


def test_object_size_reproduces_table_5_2():
    alpha_m, f_m, z_m = 0.08e-3, 55.095e-3, 0.80  # Table 5.2's 0.008 cm and 55.095 mm; Z = 80 cm
    # By hand: 68 * 0.08 mm * (800 + 55.095) / 55.095 = 84.4308 mm; 215 px: 266.950 mm.
    assert object_size_from_sensor_m(68 * alpha_m, z_m, f_m) == pytest.approx(0.0844308, rel=1e-5)
    assert object_size_from_sensor_m(215 * alpha_m, z_m, f_m) == pytest.approx(0.266950, rel=1e-5)
    # The table's 8.45 and 26.73 cm lie within the caption's rounding of the extents.
    for extent_px, printed_m in ((68, 0.0845), (215, 0.2673)):
        low = object_size_from_sensor_m((extent_px - 0.5) * alpha_m, z_m, f_m)
        high = object_size_from_sensor_m((extent_px + 0.5) * alpha_m, z_m, f_m)
        assert low < printed_m < high


# --- eq. 2.22-2.24 and the pinhole form -------------------------------------------------------


def test_object_size_from_sensor_is_eq_2_23():
    # 2 mm on the sensor, 1 m from the image plane, f = 4 mm: 2 * (1000 + 4) / 4 = 502 mm.
    assert object_size_from_sensor_m(2e-3, 1.0, 4e-3) == pytest.approx(0.502)
    assert object_size_from_sensor_m(0.0, 1.0, 4e-3) == 0.0


def test_object_size_and_distance_by_hand():
    assert object_size_m(100.0, 2.0, 500.0) == pytest.approx(0.4)
    assert object_distance_m(0.4, 100.0, 500.0) == pytest.approx(2.0)
    assert object_size_m(0.0, 2.0, 500.0) == 0.0


@settings(max_examples=100, deadline=None)
@given(
    size=st.floats(0.01, 1.0, **finite),
    depth=st.floats(0.5, 10.0, **finite),
    x0=st.floats(-0.3, 0.3, **finite),
    y0=st.floats(-0.2, 0.2, **finite),
    pitch_m=st.floats(2e-6, 1e-4, **finite),
)
def test_eq_2_23_agrees_with_projection(size, depth, x0, y0, pitch_m):
    # An object of size S across x (and down y) at depth Z projects to S f / Z px.
    x0, y0 = x0 * depth, y0 * depth
    ends = np.array(
        [[x0, y0, depth], [x0 + size, y0, depth], [x0, y0 + size, depth]], dtype=np.float64
    )
    uv = IDEAL.project(ends)
    du, dv = uv[1, 0] - uv[0, 0], uv[2, 1] - uv[0, 1]
    assert du == pytest.approx(size * IDEAL.fx / depth, rel=1e-12)
    assert dv == pytest.approx(size * IDEAL.fy / depth, rel=1e-12)
    assert object_size_m(du, depth, IDEAL.fx) == pytest.approx(size, rel=1e-12)
    assert object_size_m(dv, depth, IDEAL.fy) == pytest.approx(size, rel=1e-12)
    assert object_distance_m(size, du, IDEAL.fx) == pytest.approx(depth, rel=1e-12)
    # The thesis's form on a sensor of this pixel pitch, with Z from the image plane.
    f_m = IDEAL.fx * pitch_m
    got = object_size_from_sensor_m(du * pitch_m, depth - f_m, f_m)
    assert got == pytest.approx(size, rel=1e-12)


# --- measuring between image points -----------------------------------------------------------


def cv_pixels(cam: CameraModel, points: np.ndarray) -> np.ndarray:
    uv, _ = cv2.projectPoints(
        points.reshape(-1, 1, 3), np.zeros(3), np.zeros(3), cam.K, cam.dist_coeffs
    )
    return uv.reshape(-1, 2)


def test_measure_between_on_a_row_of_an_ideal_camera_is_the_pinhole_size():
    # 150 px along the row through the principal point, 2 m away: 150 * 2 / 677.852 m.
    cx, cy = IDEAL.cx, IDEAL.cy
    got = measure_between(IDEAL, (cx - 50.0, cy), (cx + 100.0, cy), 2.0)
    assert got == pytest.approx(150 * 2 / 677.852, rel=1e-12)


def test_measure_between_takes_numpy_points_and_a_diagonal():
    cx, cy = IDEAL.cx, IDEAL.cy
    p1, p2 = np.array([cx, cy]), np.array([cx + 677.852 * 0.15, cy + 680.841 * 0.2])
    assert measure_between(IDEAL, p1, p2, 2.0) == pytest.approx(0.5, rel=1e-12)


@settings(max_examples=100, deadline=None)
@given(
    depth=st.floats(0.3, 5.0, **finite),
    a=st.tuples(st.floats(-0.4, 0.4, **finite), st.floats(-0.3, 0.3, **finite)),
    b=st.tuples(st.floats(-0.4, 0.4, **finite), st.floats(-0.3, 0.3, **finite)),
)
def test_measure_between_undoes_the_thesis_lens(depth, a, b):
    # Two points on the plane z = Z, seen through the thesis's lens (projected by OpenCV).
    points = np.array([[a[0] * depth, a[1] * depth, depth], [b[0] * depth, b[1] * depth, depth]])
    p1, p2 = cv_pixels(THESIS_CAMERA, points)
    expected = math.dist(points[0], points[1])
    assert measure_between(THESIS_CAMERA, p1, p2, depth) == pytest.approx(expected, abs=1e-6)


def test_measure_between_the_corners_of_a_doorplate():
    # DESIGN.md's 0.30 m plate, 2 m ahead, its left edge 0.1 m left of the optical axis.
    plate = np.array([[-0.1, -0.2, 2.0], [0.2, -0.2, 2.0]])
    p1, p2 = cv_pixels(THESIS_CAMERA, plate)
    assert measure_between(THESIS_CAMERA, tuple(p1), tuple(p2), 2.0) == pytest.approx(0.3, abs=1e-6)


# --- errors ----------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("call", "message"),
    [
        (lambda: pixel_size(0.0, 0.038, 640, 480), r"width_m = 0.0 must be finite and > 0"),
        (lambda: pixel_size(0.052, -1.0, 640, 480), r"height_m = -1.0 .*in metres"),
        (lambda: pixel_size(0.052, 0.038, 0, 480), r"width_px = 0 .*e.g. 640"),
        (lambda: pixel_size(0.052, 0.038, 640, float("nan")), r"height_px = nan"),
        (lambda: pixel_size_from_dpi(0.0), r"dpi_x = 0.0 .*pixels per inch"),
        (lambda: pixel_size_from_dpi(300.0, -1.0), r"dpi_y = -1.0"),
        (lambda: pixels_to_mm(-1.0, 312), r"length_px = -1.0 must be finite and >= 0"),
        (lambda: pixels_to_mm(10, float("inf")), r"dpi = inf"),
        (lambda: pixels_to_mm("ten", 312), r"length_px = 'ten' is not a number"),
        (lambda: focal_length_mm(0.0, 680.0, PixelSize(8e-5, 8e-5)), r"fx_px = 0.0"),
        (lambda: focal_length_mm(677.0, -1.0, PixelSize(8e-5, 8e-5)), r"fy_px = -1.0"),
        (lambda: focal_length_mm(677.0, 680.0, PixelSize(0.0, 8e-5)), r"pixel.width_m = 0.0"),
        (lambda: focal_length_mm(677.0, 680.0, PixelSize(8e-5, None)), r"pixel.height_m = None"),
        (lambda: focal_length_mm(677, 680, PixelSize(8e-5, 8e-5), -2.9), r"fx_err_px = -2.9"),
        (lambda: focal_length_mm(677, 680, PixelSize(8e-5, 8e-5), 0, math.nan), r"fy_err_px"),
        (lambda: object_size_from_sensor_m(-1e-3, 1.0, 4e-3), r"size_on_sensor_m = -0.001"),
        (lambda: object_size_from_sensor_m(1e-3, 0.0, 4e-3), r"distance_m = 0.0"),
        (lambda: object_size_from_sensor_m(1e-3, 1.0, 0.0), r"focal_length_m = 0.0"),
        (lambda: object_size_m(-5.0, 1.0, 600.0), r"size_px = -5.0"),
        (lambda: object_size_m(5.0, -1.0, 600.0), r"distance_m = -1.0 .*depth of the object"),
        (lambda: object_size_m(5.0, 1.0, 0.0), r"focal_px = 0.0 .*calibrated focal length"),
        (lambda: object_distance_m(0.0, 5.0, 600.0), r"size_m = 0.0 .*real size"),
        (lambda: object_distance_m(0.3, 0.0, 600.0), r"size_px = 0.0 .*nonzero image size"),
        (lambda: object_distance_m(0.3, 5.0, math.inf), r"focal_px = inf"),
    ],
)
def test_bad_values(call, message):
    with pytest.raises(CameraModelError, match=message):
        call()


@pytest.mark.parametrize(
    ("p1", "p2", "distance", "message"),
    [
        ((10, 10), (20, 20), 0.0, r"distance_m = 0.0 must be finite and > 0"),
        ((10, 10), (20, 20), -2.0, r"distance_m = -2.0 .*depth of the measured plane"),
        ((10, 10), (20, 20), math.nan, r"distance_m = nan"),
        ((10, 10, 1), (20, 20), 1.0, r"p1_px = \(10, 10, 1\) is not a point; give \(x, y\)"),
        ((10, 10), (20, math.nan), 1.0, r"p2_px = \(20, nan\) is not a point"),
        ((10, 10), ("a", "b"), 1.0, r"p2_px = \('a', 'b'\) is not a point"),
        ((640, 10), (20, 20), 1.0, r"p1_px = \(640, 10\) px is outside the camera's 640 x 480"),
        ((10, 10), (20, -1), 1.0, r"p2_px = \(20, -1\) px is outside.*give a point in the image"),
    ],
)
def test_measure_between_bad_input(p1, p2, distance, message):
    with pytest.raises(CameraModelError, match=message):
        measure_between(THESIS_CAMERA, p1, p2, distance)


def test_measure_between_accepts_points_on_the_image_border():
    assert measure_between(THESIS_CAMERA, (-0.5, -0.5), (639.5, 479.5), 1.0) > 0
