"""Tests of the Harris detector: the response against OpenCV and an independent scipy
computation, non-maximum suppression against scikit-image, corners of drawn shapes at known
places, invariance under rotation, and every error branch."""

import cv2
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import ndimage
from skimage.feature import corner_peaks

from vision.corners import (
    Corners,
    harris_corners,
    harris_response,
    image_gradients,
    sobel_sums,
)
from vision.errors import ImageError, ParameterError, VisionError
from vision.peaks import non_max_suppression


def rectangle(x0, y0, x1, y1, size=(100, 120), lo=60, hi=200, blur=0.8, s=8) -> np.ndarray:
    """A light rectangle on a dark ground, edges at x0, x1, y0, y1 (pixel-centre coordinates:
    pixel i spans i - 0.5 .. i + 0.5), area-sampled from s x s supersamples, then blurred."""
    h, w = size
    big = np.full((h * s, w * s), lo, np.uint8)

    def edge(v: float) -> int:
        return max(0, round((v + 0.5) * s))

    big[edge(y0) : edge(y1), edge(x0) : edge(x1)] = hi
    img = cv2.resize(big, (w, h), interpolation=cv2.INTER_AREA)
    return cv2.GaussianBlur(img, (0, 0), blur) if blur else img


def smooth_noise(seed: int, shape=(90, 110), sigma=2.0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    img = ndimage.gaussian_filter(rng.uniform(0, 255, shape), sigma)
    return np.clip((img - img.mean()) * 4 + 128, 0, 255).astype(np.uint8)


# --- the response ----------------------------------------------------------------------------


@pytest.mark.parametrize("block", [2, 3, 5, 7])
@pytest.mark.parametrize("k", [0.04, 0.06, 0.15])
def test_box_window_response_is_cv2_corner_harris_up_to_its_scale(block, k):
    # OpenCV: Sobel scaled by 1 / (4 * 255), the window summed unnormalised and the scale
    # divided by the block size: (2 / 255)^4 times ours (documented in vision.corners)
    img = smooth_noise(1)
    ours = harris_response(img, k, box_px=block)
    theirs = cv2.cornerHarris(img, block, 3, k)
    scale = (2 / 255) ** 4
    assert np.allclose(theirs, scale * ours, rtol=1e-4, atol=1e-6 * np.abs(theirs).max())


def test_gaussian_window_response_matches_an_independent_scipy_computation():
    img = smooth_noise(2)
    sigma, k = 1.5, 0.05
    f = img.astype(np.float64)
    # scipy's "mirror" is OpenCV's BORDER_REFLECT_101; its sobel is OpenCV's 3 x 3 kernel
    ix = ndimage.sobel(f, axis=1, mode="mirror") / 8
    iy = ndimage.sobel(f, axis=0, mode="mirror") / 8

    def window(a):
        return ndimage.gaussian_filter(a, sigma, mode="mirror", truncate=3.0)

    a, b, c = window(ix * ix), window(ix * iy), window(iy * iy)
    expected = a * c - b * b - k * (a + c) ** 2
    got = harris_response(img, k, sigma)
    assert got.dtype == np.float32 and got.shape == img.shape
    assert np.allclose(got, expected, rtol=1e-3, atol=1e-4 * np.abs(expected).max())


def test_response_is_positive_at_corners_negative_on_edges_and_zero_where_flat():
    img = rectangle(30, 25, 90, 70, blur=1.0)
    r = harris_response(img, 0.06, 1.5)
    assert r[26, 31] > 0 and r[69, 89] > 0  # just inside two corners
    assert r[25, 60] < 0 and r[48, 30] < 0  # middles of the top and left edges
    assert abs(r[48, 60]) < 1e-3 and abs(r[5, 5]) < 1e-3  # inside, outside
    # larger k, fewer corners: the response drops everywhere by (dk) trace^2
    assert harris_response(img, 0.15, 1.5)[26, 31] < r[26, 31]


def test_derivative_smoothing_and_given_gradients():
    img = smooth_noise(3)
    ix, iy = image_gradients(img, derivative_sigma=1.0)
    f = cv2.GaussianBlur(img.astype(np.float32), (7, 7), 1.0, borderType=cv2.BORDER_REFLECT_101)
    assert np.allclose(ix, cv2.Sobel(f, cv2.CV_32F, 1, 0, ksize=3) / 8, atol=1e-3)
    before = ix.copy()
    with_given = harris_response(img, 0.04, 1.5, gradients=(ix, iy))
    assert np.array_equal(ix, before)  # the caller's gradients are left alone
    assert np.allclose(with_given, harris_response(img, 0.04, 1.5, derivative_sigma=1.0))


@pytest.mark.parametrize("seed", range(3))
def test_sobel_sums_are_eight_slopes(seed):
    img = smooth_noise(seed)
    sx, sy = sobel_sums(img)
    ix, iy = image_gradients(img)
    assert sx.dtype == sy.dtype == np.int16
    assert np.array_equal(sx, 8 * ix) and np.array_equal(sy, 8 * iy)


@pytest.mark.parametrize("stride", [1, 2])
def test_the_response_from_sobel_sums_is_the_same_to_the_last_bit(stride):
    img = smooth_noise(5, shape=(120, 160))
    from_sums = harris_response(img, 0.05, 1.5, gradients=sobel_sums(img), stride=stride)
    from_slopes = harris_response(img, 0.05, 1.5, gradients=image_gradients(img), stride=stride)
    assert np.array_equal(from_sums, from_slopes)
    assert np.array_equal(from_slopes, harris_response(img, 0.05, 1.5, stride=stride))


def test_sobel_sums_want_uint8():
    with pytest.raises(ImageError, match="image_gradients"):
        sobel_sums(np.zeros((20, 20), np.float32))


def test_colour_and_float_input_give_the_grey_response():
    img = smooth_noise(4)
    bgr = cv2.merge([img, img, img])
    assert np.allclose(harris_response(bgr), harris_response(img))
    assert np.allclose(harris_response(img.astype(np.float64)), harris_response(img), rtol=1e-5)


@settings(max_examples=25, deadline=None)
@given(st.integers(0, 10_000), st.sampled_from([None, 3, 4]))
def test_response_turns_with_the_image(seed, box):
    # Sobel, the window and the reflected border are symmetric: turning the image by 90 deg
    # swaps Ix and Iy and flips the sign of their product, leaving det and trace alone
    img = smooth_noise(seed, shape=(40, 52), sigma=1.5)
    if box is not None and box % 2 == 0:
        box += 1  # an even box has no centre, and turns into a box shifted by a pixel
    r = harris_response(img, 0.05, 1.2, box_px=box)
    turned = harris_response(np.ascontiguousarray(np.rot90(img)), 0.05, 1.2, box_px=box)
    assert np.allclose(np.rot90(r), turned, rtol=1e-4, atol=1e-4 * np.abs(r).max())


def test_stride_two_is_the_response_at_every_second_pixel():
    img = smooth_noise(7, shape=(120, 160))
    full = harris_response(img, 0.05, 1.5)
    coarse = harris_response(img, 0.05, 1.5, stride=2)
    assert coarse.shape == (60, 80)
    # the window is the same Gaussian (pyrDown's binomial then the rest of it), up to the
    # binomial's being only nearly Gaussian
    sub = full[::2, ::2][2:-2, 2:-2]  # at the image's edge the two reflect differently
    coarse = coarse[2:-2, 2:-2]
    assert np.corrcoef(coarse.ravel(), sub.ravel())[0, 1] > 0.995
    assert np.abs(coarse - sub).max() < 0.06 * np.abs(sub).max()


def test_corners_at_stride_two_are_full_image_pixels_near_the_others():
    img = rectangle(30.3, 25.6, 90.7, 70.2)
    fine = harris_corners(img, threshold_rel=0.01)
    coarse = harris_corners(img, threshold_rel=0.01, stride=2)
    assert len(coarse) == len(fine) == 4
    d = np.linalg.norm(fine.points_px[:, None] - coarse.points_px[None], axis=2).min(axis=1)
    assert d.max() < 1.0


# --- corners and non-maximum suppression -----------------------------------------------------


def test_corners_of_a_drawn_rectangle_are_found_where_it_was_drawn():
    x0, y0, x1, y1 = 30.3, 25.6, 90.7, 70.2
    c = harris_corners(rectangle(x0, y0, x1, y1), 0.04, 1.5, threshold_rel=0.01)
    assert isinstance(c, Corners) and len(c) == 4
    assert np.all(np.diff(c.responses) <= 0)  # strongest first
    truth = np.array([[x0, y0], [x1, y0], [x0, y1], [x1, y1]])
    # each found corner is near one true corner: a Harris peak sits about a pixel inside a
    # blurred corner along both edges (towards the bright side), so within 2 px
    d = np.linalg.norm(c.points_px[:, None, :] - truth[None], axis=2)
    assert sorted(d.argmin(axis=1)) == [0, 1, 2, 3]
    assert d.min(axis=1).max() < 2.0
    inside = (c.points_px > [x0, y0]) & (c.points_px < [x1, y1])
    assert inside.all()


def test_subpixel_refinement_follows_a_sub_pixel_shift():
    a = harris_corners(rectangle(30.0, 25.0, 90.0, 70.0), threshold_rel=0.01)
    b = harris_corners(rectangle(30.4, 25.3, 90.4, 70.3), threshold_rel=0.01)
    nearest = np.linalg.norm(a.points_px[:, None] - b.points_px[None], axis=2).argmin(axis=1)
    shift = b.points_px[nearest] - a.points_px
    assert np.abs(shift - [0.4, 0.3]).max() < 0.25  # whole pixels would be 0 or 1 off
    whole = harris_corners(rectangle(30.4, 25.3, 90.4, 70.3), threshold_rel=0.01, subpixel=False)
    assert np.array_equal(whole.points_px, np.round(whole.points_px))


@pytest.mark.parametrize("seed", range(6))
@pytest.mark.parametrize("radius", [1, 3, 6])
def test_non_max_suppression_is_skimage_corner_peaks(seed, radius):
    r = harris_response(smooth_noise(seed), 0.05, 1.5)
    ours, threshold = non_max_suppression(r, radius, threshold_rel=0.02)
    theirs = corner_peaks(
        r, min_distance=radius, threshold_rel=0.02, threshold_abs=0, exclude_border=radius
    )
    assert len(ours) > 3
    assert {tuple(p) for p in ours[:, ::-1]} == {tuple(p) for p in theirs}
    assert threshold == pytest.approx(0.02 * r.max())
    assert np.all(np.diff(r[ours[:, 1], ours[:, 0]]) <= 0)


def test_a_plateau_gives_one_corner_as_in_corner_peaks():
    r = np.zeros((20, 20), np.float32)
    r[8:10, 8:10] = 1.0  # four equal neighbours
    r[15, 4] = 0.5
    ours, _ = non_max_suppression(r, 2, threshold_rel=None, border_px=2)
    theirs = corner_peaks(r, min_distance=2, exclude_border=2)
    assert len(ours) == len(theirs) == 2
    assert tuple(ours[0][::-1]) == tuple(theirs[0]) == (8, 8)


def greedy_peaks(r: np.ndarray, radius: int) -> set:
    """corner_peaks' suppression written out: every window maximum above 0, from the
    strongest down (row-major among equals), suppressing the others within the radius."""
    h, w = r.shape
    cands = [
        (-r[y, x], y, x)
        for y in range(radius, h - radius)
        for x in range(radius, w - radius)
        if r[y, x] > 0
        and r[y, x] == r[y - radius : y + radius + 1, x - radius : x + radius + 1].max()
    ]
    kept: list = []
    for _, y, x in sorted(cands):
        if all(max(abs(x - kx), abs(y - ky)) > radius for kx, ky in kept):
            kept.append((x, y))
    return set(kept)


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 10_000), st.integers(1, 4), st.integers(2, 6))
def test_plateaus_everywhere_are_suppressed_as_corner_peaks_does(seed, radius, levels):
    # few grey levels: plateaus, and equal peaks near and far from each other
    rng = np.random.default_rng(seed)
    r = rng.integers(0, levels, (24, 30)).astype(np.float32)
    ours, _ = non_max_suppression(r, radius, threshold_rel=None)
    assert {tuple(p) for p in ours.tolist()} == greedy_peaks(r, radius)
    assert np.all(np.diff(r[ours[:, 1], ours[:, 0]]) <= 0)


def test_thresholds_relative_absolute_and_how_many():
    img = rectangle(20, 20, 60, 50, size=(80, 160), blur=1.0)
    img[20:50, 100:140] = np.clip(img[20:50, 100:140].astype(int) + 15, 0, 255)  # faint square
    strong = harris_corners(img, threshold_rel=0.01)
    assert len(strong) == 4  # the faint square is under 1 % of the strongest response
    both = harris_corners(img, threshold_rel=None, threshold_abs=1.0)
    assert len(both) == 8
    assert both.threshold == 1.0
    high = harris_corners(img, threshold_rel=None, threshold_abs=float(both.responses[4]))
    assert len(high) == 4
    top2 = harris_corners(img, threshold_rel=None, threshold_abs=1.0, max_corners=2)
    assert np.array_equal(top2.responses, both.responses[:2])
    assert not top2.points_px.flags.writeable  # a frozen result


def test_a_flat_image_has_no_corners():
    c = harris_corners(np.full((40, 40), 128, np.uint8))
    assert len(c) == 0 and c.points_px.shape == (0, 2)


def test_border_corners_are_dropped():
    img = rectangle(-5, -5, 30, 30, size=(60, 60))
    assert len(harris_corners(img, threshold_rel=0.01, border_px=0)) >= 1
    c = harris_corners(img, threshold_rel=0.01, border_px=8)
    assert np.all(c.points_px >= 8)


# --- errors ------------------------------------------------------------------------------------


def test_parameter_error_is_a_vision_error_and_a_value_error():
    assert issubclass(ParameterError, VisionError) and issubclass(ParameterError, ValueError)


@pytest.mark.parametrize(
    ("image", "words"),
    [
        ([[1, 2], [3, 4]], "numpy array"),
        (np.zeros((20, 20), np.int16), "uint8"),
        (np.zeros((20, 20), bool), "uint8"),
        (np.zeros((20, 20, 2), np.uint8), "BGR"),
        (np.zeros((2, 20, 20, 3), np.uint8), "BGR"),
        (np.zeros((20, 20, 3), np.float32), "cvtColor"),
        (np.full((20, 20), np.nan, np.float32), "nan_to_num"),
        (np.zeros((2, 20), np.uint8), "at least 3 x 3"),
    ],
)
def test_bad_images_say_how_to_fix_them(image, words):
    with pytest.raises(ImageError, match=words):
        harris_response(image)


@pytest.mark.parametrize(
    ("kwargs", "words"),
    [
        ({"k": 0.02}, "0.04-0.15"),
        ({"k": 0.2}, "0.04-0.15"),
        ({"k": True}, "0.04-0.15"),
        ({"sigma": 0.0}, "more than 0"),
        ({"sigma": float("nan")}, "more than 0"),
        ({"sigma": 100.0}, "32"),
        ({"box_px": 0}, ">= 1"),
        ({"box_px": 2.5}, "whole number"),
        ({"derivative_sigma": -1.0}, "from 0"),
        ({"stride": 3}, "1 .every pixel. or 2"),
        ({"stride": 2, "box_px": 3}, "use stride 1"),
        ({"stride": 2, "sigma": 0.8}, "sigma >= 1"),
    ],
)
def test_bad_response_parameters_say_what_to_give(kwargs, words):
    with pytest.raises(ParameterError, match=words):
        harris_response(np.zeros((20, 20), np.uint8), **kwargs)


@pytest.mark.parametrize(
    ("kwargs", "words"),
    [
        ({"nms_px": 0}, ">= 1"),
        ({"border_px": -1}, ">= 0"),
        ({"threshold_rel": 1.5}, r"\[0, 1\)"),
        ({"threshold_abs": float("inf")}, "finite"),
        ({"max_corners": 0}, ">= 1"),
    ],
)
def test_bad_corner_parameters_say_what_to_give(kwargs, words):
    with pytest.raises(ParameterError, match=words):
        harris_corners(np.zeros((20, 20), np.uint8), **kwargs)


@pytest.mark.parametrize(
    "gradients",
    [
        "no",
        (np.zeros((20, 20), np.float32),),
        (np.zeros((20, 20), np.float32), np.zeros((20, 21), np.float32)),
        (np.zeros((20, 20), np.float64), np.zeros((20, 20), np.float64)),
        (np.zeros((20, 20), np.int16), np.zeros((20, 20), np.float32)),
    ],
)
def test_gradients_that_do_not_fit_the_image(gradients):
    with pytest.raises(ImageError, match="image_gradients"):
        harris_response(np.zeros((20, 20), np.uint8), gradients=gradients)


@pytest.mark.parametrize(
    "response",
    [np.zeros((5, 5), np.int32), np.zeros(5, np.float32), np.full((5, 5), np.inf), [[0.0]]],
)
def test_non_max_suppression_wants_a_finite_float_map(response):
    with pytest.raises(ImageError, match="harris_response"):
        non_max_suppression(response)
