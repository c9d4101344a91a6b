"""Tests of outline refinement (vision.plate.refine): bilinear sampling, line fits with
outliers, where adjacent sides meet, and a drawn plate's outline refined from a rough
hypothesis to sub-pixel corners."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from test_doorplate import place, plate_image

from vision.corners import sobel_sums
from vision.plate import PlateParams
from vision.plate.refine import bilinear, corners_of, fit_lines, median, refine

SQUARE = np.array([[10.0, 20.0], [110.0, 20.0], [110.0, 60.0], [10.0, 60.0]])  # TL TR BR BL


def sides_of(quad: np.ndarray, n: int = 12, rng=None, noise: float = 0.0):
    """n points along the middle of each side, labelled 0-3 (top, right, bottom, left)."""
    rng = rng or np.random.default_rng(0)
    u = np.linspace(0.1, 0.9, n)
    pts = np.concatenate([quad[s] + u[:, None] * (quad[(s + 1) % 4] - quad[s]) for s in range(4)])
    return pts + rng.normal(0, noise, pts.shape), np.repeat(np.arange(4), n)


def test_bilinear_is_the_pixels_at_their_centres_and_between_them_the_mean():
    img = np.array([[0, 10, 20], [30, 40, 50]], np.uint8)
    assert bilinear(img, np.array([0.0, 2.0, 1.0]), np.array([0.0, 1.0, 0.0])).tolist() == [
        0,
        pytest.approx(50, abs=0.1),
        10,
    ]
    assert bilinear(img, np.array([0.5]), np.array([0.5]))[0] == pytest.approx(20.0)
    assert bilinear(img, np.array([-5.0]), np.array([9.0]))[0] == pytest.approx(30, abs=0.1)


def test_median_is_the_upper_one():
    assert median(np.array([3.0, 1.0, 2.0])) == 2.0
    assert median(np.array([4.0, 1.0, 3.0, 2.0])) == 3.0


def test_lines_through_the_sides_meet_at_the_corners():
    pts, side = sides_of(SQUARE)
    corners = corners_of(fit_lines(pts, side), None)
    assert np.allclose(corners, SQUARE, atol=1e-9)


def test_outliers_do_not_move_a_line():
    pts, side = sides_of(SQUARE, n=20, noise=0.05)
    pts[3] += [0.0, 6.0]  # a point of the top 6 px off: a letter, a screw
    pts[25] += [-5.0, 0.0]  # and one of the right
    corners = corners_of(fit_lines(pts, side), None)
    assert np.abs(corners - SQUARE).max() < 0.1


def test_a_side_with_too_few_points_has_no_line():
    pts, side = sides_of(SQUARE, n=6)
    keep = np.flatnonzero((side != 2) | (np.arange(len(side)) % 6 < 3))  # 3 on the bottom
    assert fit_lines(pts[keep], side[keep]) is None


def test_parallel_adjacent_sides_meet_nowhere():
    flat = [(np.array([0.0, 0.0]), np.array([1.0, 0.0]))] * 4
    assert corners_of(flat, None) is None


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 10_000), st.floats(0.0, 1.0), st.integers(5, 30))
def test_line_fits_reject_outliers_as_the_side_by_side_median_does(seed, noise, n):
    # the three rounds of rejection, written out side by side: the same lines
    rng = np.random.default_rng(seed)
    pts, side = sides_of(SQUARE, n=n, rng=rng, noise=noise)
    pts[rng.integers(0, len(pts), 3)] += rng.normal(0, 8, (3, 2))
    keep = np.ones(len(pts), bool)
    expected = None
    for _ in range(3):
        if min(np.sum(keep & (side == s)) for s in range(4)) < 4:
            expected = None
            break
        expected, limit = [], np.empty(4)
        for s in range(4):
            p = pts[keep & (side == s)]
            c = p.mean(axis=0)
            _, _, vt = np.linalg.svd(p - c)
            expected.append((c, vt[0]))
        for s, (c, u) in enumerate(expected):
            r = np.abs((pts[keep & (side == s)] - c) @ [u[1], -u[0]])
            limit[s] = 3 * (1.4826 * median(r) + 0.2)
        keep = np.array(
            [
                abs((p - expected[s][0]) @ [expected[s][1][1], -expected[s][1][0]]) <= limit[s]
                for p, s in zip(pts, side, strict=True)
            ]
        )
    got = fit_lines(pts, side)
    if expected is None:
        assert got is None
        return
    for (c, u), (c2, u2) in zip(got, expected, strict=True):
        assert np.allclose(c, c2, atol=1e-6)
        assert abs(abs(u @ u2) - 1) < 1e-9


@pytest.mark.parametrize("border", [0.0, 0.06])
@pytest.mark.parametrize("offset", [(2.0, -1.5), (-1.0, 2.5)])
def test_a_rough_hypothesis_is_refined_to_the_drawn_outline(border, offset):
    quad = np.array([[180.0, 140.0], [420.0, 160.0], [420.0, 240.0], [180.0, 262.0]])
    img = place(plate_image(border=border), quad.tolist())
    sx, sy = sobel_sums(img)
    rough = quad + np.array(offset) * [[1, 1], [1, -1], [-1, 1], [-1, -1]]
    refined = refine(img, rough, sx, sy, PlateParams(), None)
    assert refined is not None
    assert np.abs(refined - quad).max() < 0.5


def test_no_outline_where_there_is_nothing():
    img = np.full((480, 640), 120, np.uint8)
    sx, sy = sobel_sums(img)
    quad = np.array([[180.0, 140.0], [420.0, 160.0], [420.0, 240.0], [180.0, 262.0]])
    assert refine(img, quad, sx, sy, PlateParams(), None) is None
