"""Tests of Canny with automatic thresholds, the Hough transforms and their OpenCV 4/5 shapes.

Expected values come from images drawn with cv2.line at known angles and positions, from
OpenCV's own output reshaped to the other version's shape, and from the gradient statistics
computed independently with scipy.ndimage.
"""

import itertools
import math

import cv2
import numpy as np
import pytest
from scipy import ndimage

from vision.errors import ImageError, ParameterError
from vision.positioning.lines import (
    HIGH_QUANTILE,
    LOW_RATIO,
    EdgeMap,
    HoughLine,
    Segment,
    as_rows,
    auto_thresholds,
    canny,
    hough_lines,
    hough_segments,
    hough_segments_array,
    segments_array,
    to_grey,
)


def step_image(col: int = 40, low: int = 50, high: int = 200) -> np.ndarray:
    img = np.full((80, 100), low, np.uint8)
    img[:, col:] = high
    return img


def line_image(p0, p1, size=(240, 320), thickness=1) -> np.ndarray:
    img = np.zeros(size, np.uint8)
    cv2.line(img, p0, p1, 255, thickness)
    return img


# --- OpenCV 4 and 5 shapes -----------------------------------------------------------------


def test_as_rows_reads_both_opencv_shapes_of_real_output():
    edges = line_image((20, 30), (300, 200))
    raw = cv2.HoughLinesP(edges, 1, math.pi / 180, 30, minLineLength=20, maxLineGap=3)
    assert raw is not None and raw.size
    flat = raw.reshape(-1, 4)
    v4, v5 = flat.reshape(-1, 1, 4), flat.copy()  # OpenCV 4.x and 5.x shapes
    assert np.array_equal(as_rows(v4, 4), as_rows(v5, 4))
    assert as_rows(v4, 4).dtype == np.float64 and as_rows(v4, 4).shape == (len(flat), 4)
    lines = cv2.HoughLinesWithAccumulator(edges, 1, math.pi / 180, 30).reshape(-1, 3)
    assert np.array_equal(as_rows(lines.reshape(-1, 1, 3), 3), as_rows(lines, 3))
    two = lines[:, :2]
    assert np.array_equal(as_rows(two.reshape(-1, 1, 2), 2), as_rows(two, 2))


@pytest.mark.parametrize("empty", [None, np.zeros((0,)), np.zeros((0, 4)), np.zeros((0, 1, 4))])
def test_as_rows_of_nothing_is_an_empty_table(empty):
    rows = as_rows(empty, 4)
    assert rows.shape == (0, 4)


def test_as_rows_rejects_the_wrong_number_of_columns():
    with pytest.raises(ParameterError, match="4 values per line"):
        as_rows(np.zeros((3, 1, 2)), 4)


def test_segments_and_lines_come_out_the_same_for_both_shapes(monkeypatch):
    edges = line_image((50, 10), (60, 230))
    expected = hough_segments_array(edges, threshold=20, min_length_px=20)
    real = cv2.HoughLinesP
    monkeypatch.setattr(cv2, "HoughLinesP", lambda *a, **k: real(*a, **k).reshape(-1, 1, 4))
    assert np.array_equal(hough_segments_array(edges, threshold=20, min_length_px=20), expected)
    monkeypatch.setattr(cv2, "HoughLinesP", lambda *a, **k: real(*a, **k).reshape(-1, 4))
    assert np.array_equal(hough_segments_array(edges, threshold=20, min_length_px=20), expected)
    monkeypatch.setattr(cv2, "HoughLinesP", lambda *a, **k: None)  # OpenCV 4: nothing found
    assert hough_segments_array(edges).shape == (0, 4)


# --- Canny ---------------------------------------------------------------------------------


def test_canny_finds_a_step_where_it_is_and_nothing_elsewhere():
    e = canny(step_image(col=40))
    cols = np.flatnonzero(e.edges.any(axis=0))
    assert set(cols) <= {39, 40}
    assert e.edges[5:-5, 39:41].any(axis=1).all()  # along the whole step, away from the border
    assert e.automatic and e.high > e.low > 0 and e.sigma == pytest.approx(math.sqrt(2))


def test_automatic_thresholds_are_the_documented_quantile_of_the_gradient():
    rng = np.random.default_rng(3)
    texture = cv2.GaussianBlur(rng.normal(100, 40, (120, 160)), (0, 0), 2)
    img = np.clip(texture, 0, 255).astype(np.uint8)
    cv2.rectangle(img, (30, 20), (120, 90), 230, -1)
    high, low = auto_thresholds(img, sigma=1.0)
    # independently: Gaussian, 3x3 Sobel (OpenCV's scale), Euclidean magnitude, its quantile
    smooth = cv2.GaussianBlur(img, (0, 0), 1.0).astype(np.float64)
    gx = ndimage.sobel(smooth, axis=1, mode="reflect")
    gy = ndimage.sobel(smooth, axis=0, mode="reflect")
    expected = max(np.quantile(np.hypot(gx, gy), HIGH_QUANTILE), 20.0)
    assert high == pytest.approx(expected, rel=0.1)
    assert low == pytest.approx(LOW_RATIO * high)


@pytest.mark.parametrize(("shape", "sigma"), [((120, 160), 1.4), ((37, 53), 0.0), ((5, 4), 2.0)])
def test_canny_is_opencvs_on_the_sobel_pair_of_the_smoothed_image(shape, sigma):
    rng = np.random.default_rng(7)
    img = cv2.GaussianBlur(rng.integers(0, 256, shape).astype(np.uint8), (0, 0), 1.5)
    e = canny(img, sigma=sigma, high=60.0, low=25.0)
    # the reference: OpenCV's smoothing, two cv2.Sobel passes, Canny on those gradients
    smooth = cv2.GaussianBlur(img, (0, 0), sigma) if sigma > 0 else img
    gx = cv2.Sobel(smooth, cv2.CV_16S, 1, 0, ksize=3)
    gy = cv2.Sobel(smooth, cv2.CV_16S, 0, 1, ksize=3)
    assert np.array_equal(e.edges, cv2.Canny(gx, gy, 25.0, 60.0, L2gradient=True))


def test_automatic_thresholds_follow_the_contrast():
    img = step_image(40, 60, 120)
    img[:, 70:] = 90
    bright = (img.astype(np.int32) * 2).astype(np.uint8)
    a, b = canny(img), canny(bright)
    assert b.high == pytest.approx(2 * a.high, rel=0.05)
    assert np.array_equal(a.edges, b.edges)


def test_a_flat_noisy_image_has_almost_no_edges():
    rng = np.random.default_rng(0)
    img = np.clip(128 + rng.normal(0, 2, (240, 320)), 0, 255).astype(np.uint8)
    e = canny(img)
    assert e.high == 20.0  # the floor of the rule, not the noise's quantile
    assert e.fraction < 0.001


def test_given_thresholds_are_used_and_the_low_one_continues_edges():
    img = np.zeros((60, 120), np.uint8)
    img[:, 60:] = np.linspace(120, 40, 60).astype(np.uint8)[:, None]  # fading down the edge
    strong_only = canny(img, sigma=1.0, high=300.0, low=250.0)
    linked = canny(img, sigma=1.0, high=300.0, low=40.0)
    assert not strong_only.automatic and strong_only.high == 300.0
    assert linked.edges[35:55].any() and not strong_only.edges[35:55].any()


@pytest.mark.parametrize(
    ("high", "low", "match"),
    [
        (10.0, None, "both"),
        (None, 5.0, "both"),
        (10.0, 10.0, "T1 > T2"),
        (5.0, 10.0, "T1 > T2"),
        (10.0, -1.0, "T1 > T2"),
        (math.inf, 1.0, "T1 > T2"),
    ],
)
def test_bad_thresholds(high, low, match):
    with pytest.raises(ParameterError, match=match):
        canny(step_image(), high=high, low=low)


@pytest.mark.parametrize("sigma", [-1.0, math.nan, 50.0])
def test_bad_sigma(sigma):
    with pytest.raises(ParameterError, match="sigma"):
        canny(step_image(), sigma=sigma)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"high_quantile": 1.0}, "high_quantile"),
        ({"low_ratio": 1.5}, "low_ratio"),
        ({"min_high": -1.0}, "min_high"),
    ],
)
def test_bad_automatic_rule(kwargs, match):
    with pytest.raises(ParameterError, match=match):
        canny(step_image(), **kwargs)
    with pytest.raises(ParameterError, match=match):
        auto_thresholds(step_image(), **kwargs)


def test_colour_images_are_converted_to_grey():
    grey = step_image()
    bgr = cv2.cvtColor(grey, cv2.COLOR_GRAY2BGR)
    bgra = cv2.cvtColor(grey, cv2.COLOR_GRAY2BGRA)
    assert np.array_equal(to_grey(bgr), grey) and np.array_equal(to_grey(bgra), grey)
    assert np.array_equal(to_grey(grey[:, :, None]), grey)
    assert np.array_equal(canny(bgr).edges, canny(grey).edges)


@pytest.mark.parametrize(
    ("image", "match"),
    [
        (np.zeros((10, 10), np.float32), "uint8"),
        (np.zeros((10, 10, 2), np.uint8), "shape"),
        (np.zeros((2, 10), np.uint8), "3 x 3"),
        ([[0, 1], [1, 0]], "numpy array"),
    ],
)
def test_bad_images(image, match):
    with pytest.raises(ImageError, match=match):
        canny(image)


# --- Hough ---------------------------------------------------------------------------------


@pytest.mark.parametrize("angle_deg", [0.0, 30.0, 75.0, 90.0, 120.0, 160.0])
def test_segments_have_the_drawn_angle_and_ends(angle_deg):
    c = np.array([160.0, 120.0])
    a = math.radians(angle_deg)
    d = np.array([math.cos(a), -math.sin(a)])  # counter-clockwise on the screen
    p0, p1 = c - 90 * d, c + 90 * d
    img = line_image(tuple(np.rint(p0).astype(int)), tuple(np.rint(p1).astype(int)))
    segs = hough_segments(img, threshold=30, min_length_px=40, max_gap_px=3)
    longest = max(segs, key=lambda s: s.length_px)
    diff = (longest.angle_deg - angle_deg + 90) % 180 - 90
    assert abs(diff) < 1.0
    assert longest.length_px > 150
    ends = np.array([[longest.x0, longest.y0], [longest.x1, longest.y1]])
    for p in (p0, p1):
        assert np.linalg.norm(ends - p, axis=1).min() < 3


def test_segment_angle_convention():
    assert Segment(0, 10, 10, 0).angle_deg == pytest.approx(45.0)  # up and to the right
    assert Segment(0, 0, 10, 10).angle_deg == pytest.approx(135.0)
    assert Segment(5, 0, 5, 50).angle_deg == pytest.approx(90.0)
    assert Segment(0, 3, 40, 3).angle_deg == pytest.approx(0.0)
    assert Segment(0, 0, 3, 4).length_px == pytest.approx(5.0)
    assert Segment(0, 0, 4, 2).midpoint == (2.0, 1.0)


def test_standard_hough_finds_rho_and_theta():
    # the line x cos(t) + y sin(t) = rho with t = 30 deg, rho = 120 px
    t, rho = math.radians(30.0), 120.0
    pts = [
        (rho * math.cos(t) - s * math.sin(t), rho * math.sin(t) + s * math.cos(t))
        for s in (-200, 200)
    ]
    img = line_image(*(tuple(np.rint(p).astype(int)) for p in pts))
    best = hough_lines(img, threshold=50)[0]
    assert isinstance(best, HoughLine)
    assert best.theta_rad == pytest.approx(t, abs=math.radians(1.0))
    assert best.rho_px == pytest.approx(rho, abs=1.5)
    assert best.angle_deg == pytest.approx(60.0, abs=1.0)  # the line itself: normal + 90
    assert best.votes >= 100


def test_standard_hough_theta_range_keeps_near_vertical_lines():
    img = line_image((104, 10), (100, 230))  # top 1 degree to the right: theta +1 degree
    cv2.line(img, (200, 10), (204, 230), 255, 1)  # top to the left: theta 179 degrees
    cv2.line(img, (10, 120), (300, 125), 255, 1)  # near horizontal: theta 91 degrees
    right = hough_lines(img, threshold=60, min_theta_deg=0.0, max_theta_deg=20.0)
    left = hough_lines(img, threshold=60, min_theta_deg=160.0, max_theta_deg=180.0)
    assert right and all(0 <= math.degrees(ln.theta_rad) < 20 for ln in right)
    assert right[0].angle_deg == pytest.approx(89.0, abs=0.6)
    assert left and left[0].angle_deg == pytest.approx(91.0, abs=0.6)
    assert all(a.votes >= b.votes for a, b in itertools.pairwise(right))
    every = hough_lines(img, threshold=60)
    assert any(abs(ln.angle_deg - 179) < 1.5 for ln in every)  # the near-horizontal one


def test_edge_maps_are_accepted_as_arrays_or_results():
    e = canny(step_image())
    assert isinstance(e, EdgeMap)
    assert np.array_equal(
        hough_segments_array(e, threshold=20), hough_segments_array(e.edges, threshold=20)
    )


def test_segments_array_round_trip():
    segs = (Segment(1, 2, 3, 4), Segment(5.5, 6, 7, 8))
    arr = segments_array(segs)
    assert arr.shape == (2, 4) and arr[1, 0] == 5.5
    assert segments_array(()).shape == (0, 4)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"rho_px": 0}, "rho"),
        ({"theta_deg": 0}, "theta"),
        ({"theta_deg": 91}, "theta"),
        ({"threshold": 0}, "vote"),
        ({"min_length_px": -1}, "lengths"),
        ({"max_gap_px": -2}, "lengths"),
    ],
)
def test_bad_segment_parameters(kwargs, match):
    with pytest.raises(ParameterError, match=match):
        hough_segments_array(step_image(), **kwargs)


def test_bad_theta_range():
    with pytest.raises(ParameterError, match="theta range"):
        hough_lines(step_image(), min_theta_deg=50, max_theta_deg=40)


def test_bad_edge_maps():
    with pytest.raises(ImageError, match="edge map"):
        hough_segments_array(np.zeros((10, 10), np.float32))
    with pytest.raises(ImageError, match="edge map"):
        hough_lines(np.zeros((10, 10, 3), np.uint8))
