"""Tests of rectangle hypotheses from corners (vision.plate.candidates): edge support of
segments on hand-made edges, the pairs that could be sides, the fan of partners a corner keeps,
and the rectangles (four corners, or three and the parallelogram's fourth) of a drawn plate."""

import math

import cv2
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from vision.corners import image_gradients, sobel_sums
from vision.plate import PlateParams
from vision.plate.candidates import candidates, fan, quads_ok, segment_support, side_pairs

PARAMS = PlateParams()


def step_edge(x_edge: int = 50, size=(100, 120), lo=50, hi=150) -> np.ndarray:
    """Dark left of column x_edge, light from it on."""
    img = np.full(size, lo, np.uint8)
    img[:, x_edge:] = hi
    return img


def support_of(img, p0, p1, **kw) -> float:
    sx, sy = sobel_sums(img)
    return float(
        segment_support(np.array([p0], float), np.array([p1], float), sx, sy, PARAMS, **kw)[0]
    )


# --- edge support --------------------------------------------------------------------------


def test_a_segment_along_an_edge_is_supported_and_one_beside_it_is_not():
    img = step_edge()  # Sobel is non-zero in columns 49 and 50
    assert support_of(img, (49.5, 10), (49.5, 90)) == 1.0
    assert support_of(img, (20.0, 10), (20.0, 90)) == 0.0
    # the reach across: columns 50-54 from 52, 51-53 only with a reach of 1
    assert support_of(img, (52.0, 10), (52.0, 90), reach_px=2) == 1.0
    assert support_of(img, (52.0, 10), (52.0, 90), reach_px=1) == 0.0


def test_a_segment_crossing_an_edge_is_not_supported():
    img = step_edge()
    # across the edge: the gradient is along the segment, not across it
    assert support_of(img, (10.0, 50), (90.0, 50)) == 0.0
    # turned 45 deg from the edge: further than edge_angle_deg (30 deg) from its normal
    assert support_of(img, (20.0, 20), (80.0, 80)) == 0.0


def test_a_weak_edge_is_no_edge():
    faint = step_edge(lo=100, hi=104)  # 4 grey levels: under edge_min (6 per px)
    assert support_of(faint, (49.5, 10), (49.5, 90)) == 0.0


def test_support_is_the_fraction_of_the_segment_along_an_edge():
    img = np.full((100, 120), 50, np.uint8)
    img[:50, 50:] = 150  # the edge runs down column 50 from the top to row 50 only
    s = support_of(img, (49.5, 0), (49.5, 99), samples=16)
    # the middle 76 % of the segment, 16 points: those in rows 0-49 are on the edge (at row
    # 50, the corner of the light area, the gradient is 45 deg or more off the normal)
    rows = np.floor(np.linspace(0.12, 0.88, 16) * 99 + 0.5)
    assert s == np.mean(rows <= 49)


def support_point_by_point(p0, p1, img, params, reach_px, samples) -> np.ndarray:
    """Edge support written out over slopes (image_gradients), point by point."""
    gx, gy = image_gradients(img)
    h, w = gx.shape
    cos2 = math.cos(math.radians(params.edge_angle_deg)) ** 2
    out = []
    for a, b in zip(p0, p1, strict=True):
        d = b - a
        n = np.array([d[1], -d[0]]) / max(math.hypot(*d), 1e-9)
        hits = 0
        for u in np.linspace(0.12, 0.88, samples):
            for o in range(-reach_px, reach_px + 1):
                x, y = a + u * d + o * n
                col = int(min(max(x + 0.5, 0), w - 1))
                row = int(min(max(y + 0.5, 0), h - 1))
                g = np.array([gx[row, col], gy[row, col]], np.float32)
                mag2 = g[0] * g[0] + g[1] * g[1]
                across = float(g[0]) * n[0] + float(g[1]) * n[1]
                if mag2 >= params.edge_min**2 and across * across >= cos2 * mag2:
                    hits += 1
                    break
        out.append(hits / samples)
    return np.array(out)


@settings(max_examples=30, deadline=None)
@given(st.integers(0, 10_000), st.sampled_from([(1, 24), (2, 3), (2, 16)]))
def test_support_is_the_point_by_point_count(seed, shape):
    rng = np.random.default_rng(seed)
    img = cv2.GaussianBlur(rng.uniform(0, 255, (60, 80)).astype(np.uint8), (0, 0), 1.5)
    p0 = rng.uniform(-5, 85, (12, 2))
    p1 = p0 + rng.normal(0, 25, (12, 2))
    sx, sy = sobel_sums(img)
    reach, samples = shape
    got = segment_support(p0, p1, sx, sy, PARAMS, reach, samples)
    assert np.array_equal(got, support_point_by_point(p0, p1, img, PARAMS, reach, samples))


# --- pairs that could be sides --------------------------------------------------------------


def test_side_pairs_of_a_rectangles_corners():
    pts = np.array([[300.0, 250.0], [100.0, 100.0], [300.0, 100.0], [100.0, 250.0]])  # BR TL TR BL
    horizontal, vertical = side_pairs(pts, PARAMS)
    # left to right: the top, the bottom, and the diagonals (37 deg): edges rule those out
    assert {tuple(p) for p in horizontal.tolist()} == {(1, 2), (3, 0), (1, 0), (3, 2)}
    assert {tuple(p) for p in vertical.tolist()} == {(1, 3), (2, 0)}  # top to bottom


def test_side_pairs_are_of_plausible_length_and_tilt():
    pts = np.array([[100.0, 100.0], [110.0, 100.0], [300.0, 100.0], [300.0, 300.0]])
    horizontal, vertical = side_pairs(pts, PARAMS)
    # (0, 1) is 10 px, under 0.7 of the narrowest plate; (0, 3) is 45 deg off both ways
    assert {tuple(p) for p in horizontal.tolist()} == {(0, 2), (1, 2)}
    assert {tuple(p) for p in vertical.tolist()} == {(2, 3)}


def side_pairs_one_by_one(pts, params):
    """side_pairs written out: every pair i < j in turn, kept when it could be a side."""
    out = ([], [])
    for i in range(len(pts)):
        for j in range(i + 1, len(pts)):
            d = pts[j] - pts[i]
            length = np.hypot(d[0], d[1])
            for axis in (0, 1):
                if axis == 0:
                    lo, hi = params.width_range_px[0] * 0.7, params.width_range_px[1] * 1.3
                else:
                    lo = params.min_height_px * 0.7
                    hi = params.width_range_px[1] / params.aspect_range[0] * 1.3
                tilt = np.arctan2(abs(d[1 - axis]), abs(d[axis]))
                if tilt <= math.radians(params.max_tilt_deg[axis]) and lo <= length <= hi:
                    out[axis].append((j, i) if d[axis] < 0 else (i, j))
    return tuple(np.array(pairs, np.int64).reshape(-1, 2) for pairs in out)


@pytest.mark.parametrize("n", [0, 1, 2, 5, 120])
def test_side_pairs_are_every_plausible_pair_in_order(n):
    # every pair of corners is looked at once, in the order of np.triu_indices
    pts = np.random.default_rng(n).uniform([0, 0], [640, 480], (n, 2))
    got = side_pairs(pts, PARAMS)
    for pairs, expected in zip(got, side_pairs_one_by_one(pts, PARAMS), strict=True):
        assert pairs.shape == expected.shape and np.array_equal(pairs, expected)


# --- the fan of partners ----------------------------------------------------------------------


def test_fan_keeps_every_partner_of_a_corner_with_few():
    pts = np.array([[0.0, 0.0]] + [[50.0 + 10 * i, 5.0 * i] for i in range(8)])
    corner, partner = np.zeros(8, int), np.arange(1, 9)
    assert fan(pts, corner, partner, np.full(8, 0.9)).all()


def test_fan_keeps_the_nearest_and_farthest_along_a_line_and_the_best_directions():
    # corner 0 with twelve partners along one line (an edge dotted with corners) and nine
    # in directions of their own, of which the eight best supported, with the line's
    # direction, make the fan
    line = [[40.0 + 10 * i, 0.0] for i in range(12)]
    others = [[100.0, 8.0 * (k + 1)] for k in range(9)]  # 4.6 deg and more apart
    pts = np.array([[0.0, 0.0], *line, *others])
    partner = np.arange(1, len(pts))
    corner = np.zeros(len(partner), int)
    support = np.array([0.7] * 12 + [0.9, 0.65, 0.95, 0.8, 0.85, 0.75, 0.99, 0.6, 0.98])
    kept = set(partner[fan(pts, corner, partner, support)].tolist())
    best_others = {13 + k for k in np.argsort(-support[12:])[:7]}  # the line is the 8th
    assert kept == {1, 12} | best_others
    assert 20 not in kept and 14 not in kept  # the two least supported directions


def test_fan_looks_at_each_corner_apart():
    # two busy corners: each keeps its own best, whatever the other's links
    rng = np.random.default_rng(4)
    angles = np.radians(np.arange(10) * 8.0)
    a = np.stack([100 * np.cos(angles), 100 * np.sin(angles)], axis=1)
    pts = np.concatenate([[[0.0, 0.0], [500.0, 500.0]], a, a + 500])
    corner = np.repeat([0, 1], 10)
    partner = np.concatenate([np.arange(2, 12), np.arange(12, 22)])
    support = rng.uniform(0.6, 1.0, 20)
    kept = fan(pts, corner, partner, support)
    for c in (0, 1):
        own = corner == c
        best = np.argsort(-support[own], kind="stable")[:8]
        assert set(np.flatnonzero(kept[own]).tolist()) == set(best.tolist())


# --- rectangles -------------------------------------------------------------------------------


def light_rectangle(x0=150, y0=140, x1=390, y1=240, size=(480, 640)) -> np.ndarray:
    img = np.full(size, 60, np.uint8)
    img[y0:y1, x0:x1] = 200
    return img


def test_four_corners_and_four_supported_sides_make_the_best_rectangle():
    img = light_rectangle()
    sx, sy = sobel_sums(img)
    truth = np.array([[149.5, 139.5], [389.5, 139.5], [389.5, 239.5], [149.5, 239.5]])
    noise = np.array([[40.0, 40.0], [600.0, 60.0], [500.0, 420.0]])  # corners of nothing
    scores, quads = candidates(np.concatenate([truth[[2, 0, 3, 1]], noise]), sx, sy, PARAMS)
    assert len(quads) >= 1 and quads.shape[1:] == (4, 2)
    assert np.allclose(quads[0], truth) and scores[0] == pytest.approx(1.0)
    assert np.all(np.diff(np.round(scores, 2)) <= 0)  # best supported first


@pytest.mark.parametrize("missing", range(4))
def test_three_corners_and_the_parallelogram_make_a_rectangle(missing):
    img = light_rectangle()
    sx, sy = sobel_sums(img)
    truth = np.array([[149.5, 139.5], [389.5, 139.5], [389.5, 239.5], [149.5, 239.5]])
    _, quads = candidates(np.delete(truth, missing, axis=0), sx, sy, PARAMS)
    assert len(quads) == 1 and np.allclose(quads[0], truth)


def test_no_rectangle_without_supported_sides():
    img = np.full((480, 640), 120, np.uint8)
    sx, sy = sobel_sums(img)
    pts = np.array([[149.5, 139.5], [389.5, 139.5], [389.5, 239.5], [149.5, 239.5]])
    scores, quads = candidates(pts, sx, sy, PARAMS)
    assert scores.shape == (0,) and quads.shape == (0, 4, 2)


def test_quads_ok_wants_a_clockwise_convex_plausible_shape():
    good = np.array([[100.0, 100.0], [340.0, 100.0], [340.0, 196.0], [100.0, 196.0]])
    counter = good[::-1]  # anticlockwise in the image
    square = np.array([[100.0, 100.0], [200.0, 100.0], [200.0, 200.0], [100.0, 200.0]])
    kite = good.copy()
    kite[2] = [200.0, 120.0]  # no longer convex
    skew = np.array([[100.0, 100.0], [340.0, 100.0], [340.0, 250.0], [100.0, 160.0]])
    assert quads_ok(np.stack([good, counter, square, kite, skew]), PARAMS).tolist() == [
        True,
        False,
        False,
        False,
        False,
    ]


@settings(max_examples=25, deadline=None)
@given(st.integers(0, 10_000), st.integers(5, 60))
def test_the_rectangle_is_found_among_corners_of_nothing(seed, n):
    rng = np.random.default_rng(seed)
    img = light_rectangle()
    img = np.clip(img + rng.normal(0, 3, img.shape), 0, 255).astype(np.uint8)
    sx, sy = sobel_sums(img)
    truth = np.array([[149.5, 139.5], [389.5, 139.5], [389.5, 239.5], [149.5, 239.5]])
    pts = np.concatenate([rng.uniform([0, 0], [640, 480], (n, 2)), truth])
    scores, quads = candidates(pts, sx, sy, PARAMS)
    assert quads_ok(quads, PARAMS).all() and np.all((scores > 0.5) & (scores <= 1.0))
    assert np.abs(quads - truth).max(axis=(1, 2)).min() < 1e-9
