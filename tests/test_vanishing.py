"""Tests of the line geometry's building blocks in vision.positioning (planes, vanishing, vectors).

Each fast path is checked against the plain computation it replaces: the camera model's own
point functions, np.cross and np.linalg (norm, inv, cond, svd), cv2.Rodrigues and cv2.dilate,
finite differences of the Euler angles, and a per-line total least squares fit written out
with an SVD.
"""

import math

import cv2
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from vision.camera import THESIS_CAMERA, CameraModel
from vision.positioning.lines import canny, hough_segments_array
from vision.positioning.planes import (
    PlaneLines,
    distort_xy,
    grow,
    interpretation_planes,
    near_edges,
    plane_lines,
    refit_lines,
)
from vision.positioning.vanishing import (
    VERTICAL,
    euler,
    euler_cov,
    fit_frame,
    frame_of,
    inverse_normal,
    rodrigues,
    vanishing_point,
)
from vision.positioning.vectors import pairs

CAM = THESIS_CAMERA
SKEWED = CameraModel(650.0, 640.0, 330.0, 250.0, 0.01, (-0.3, 0.2, 0.004, -0.003, 0.05))
PINHOLE = CAM.without_distortion()

# --- the camera model's arithmetic -------------------------------------------------------------


@pytest.mark.parametrize("camera", [CAM, SKEWED])
def test_distort_is_the_camera_models_distort_points_to_the_bit(camera):
    rng = np.random.default_rng(0)
    uv = rng.uniform([-100, -80], [740, 560], (500, 2))
    u, v = distort_xy(camera, uv[:, 0], uv[:, 1])
    expected = camera.distort_points(uv)
    assert np.array_equal(u, expected[:, 0]) and np.array_equal(v, expected[:, 1])
    # plain numbers too
    assert distort_xy(camera, float(uv[0, 0]), float(uv[0, 1])) == tuple(expected[0])


@pytest.mark.parametrize("camera", [CAM, SKEWED])
def test_vanishing_point_in_both_images(camera):
    d = np.array([0.12, -0.05, 0.99])
    ideal, image = vanishing_point(d, camera)
    expected = camera.normalised_to_pixels(d[:2] / d[2])
    assert ideal == tuple(expected)
    assert image == tuple(camera.distort_points(expected[None])[0])
    assert vanishing_point(np.array([0.0, 0.0, -1.0]), camera) == (None, None)  # behind
    far, image = vanishing_point(np.array([0.99, 0.0, 0.1]), camera)  # 10 image widths right
    assert far[0] > 5 * camera.width_px and image is None


def test_planes_are_the_cross_product_of_the_end_rays():
    rng = np.random.default_rng(1)
    ideal = rng.uniform(0, 640, (40, 4))
    normal, mid = interpretation_planes(SKEWED, ideal)
    xy = SKEWED.pixels_to_normalised(ideal.reshape(-1, 2))
    rays = np.concatenate([xy, np.ones((len(xy), 1))], axis=1).reshape(-1, 2, 3)
    n = np.cross(rays[:, 0], rays[:, 1])
    unit = rays / np.linalg.norm(rays, axis=2, keepdims=True)
    m = unit[:, 0] + unit[:, 1]
    assert np.allclose(normal, n / np.linalg.norm(n, axis=1, keepdims=True), atol=1e-14)
    assert np.allclose(mid, m / np.linalg.norm(m, axis=1, keepdims=True), atol=1e-14)


# --- small linear algebra ----------------------------------------------------------------------


@settings(max_examples=60, deadline=None)
@given(w=st.lists(st.floats(-3, 3), min_size=3, max_size=3))
def test_rodrigues_is_opencvs(w):
    w = np.array(w)
    assert np.allclose(rodrigues(w), cv2.Rodrigues(w)[0], atol=1e-12)


def test_rodrigues_of_nothing_is_the_identity():
    assert np.array_equal(rodrigues(np.zeros(3)), np.eye(3))


def spd(cond: float, seed: int) -> np.ndarray:
    """A symmetric positive definite 3 x 3 matrix with the given 2-norm condition number."""
    rng = np.random.default_rng(seed)
    Q = np.linalg.qr(rng.normal(size=(3, 3)))[0]
    lam = np.array([1.0, cond ** rng.uniform(0.2, 0.8), cond]) * 10.0 ** rng.uniform(-8, 8)
    return (Q * lam) @ Q.T


@settings(max_examples=60, deadline=None)
@given(log_cond=st.floats(0, 11), seed=st.integers(0, 10_000))
def test_the_inverse_of_a_well_conditioned_normal_matrix_is_numpys(log_cond, seed):
    A = spd(10.0**log_cond, seed)
    assert np.linalg.cond(A) < 1e12 / 3  # Frobenius within a factor 3 of it: accepted
    inv, expected = inverse_normal(A), np.linalg.inv(A)
    assert inv is not None and np.array_equal(inv, inv.T)
    err = np.linalg.norm(inv - expected) / np.linalg.norm(expected)
    assert err < 1e-13 * 10.0**log_cond + 1e-14


@settings(max_examples=40, deadline=None)
@given(log_cond=st.floats(12.1, 18), seed=st.integers(0, 10_000))
def test_an_ill_conditioned_normal_matrix_has_noinverse_normal(log_cond, seed):
    A = spd(10.0**log_cond, seed)
    assert not np.linalg.cond(A) < 1e12  # what fit_frame's test used to be
    assert inverse_normal(A) is None


def test_singular_normal_matrices_have_noinverse_normal():
    rng = np.random.default_rng(2)
    for rank in (0, 1, 2):
        J = rng.normal(size=(8, rank)) @ rng.normal(size=(rank, 3))
        assert inverse_normal(J.T @ J) is None
    J = rng.normal(size=(8, 3))
    J[:, 2] = 0.0  # a rotation the lines do not see at all
    assert inverse_normal(J.T @ J) is None


def test_pairs_are_numpys_upper_triangle_and_shared_read_only():
    for n in (0, 1, 2, 7, 16):
        i, j = pairs(n)
        ei, ej = np.triu_indices(n, 1)
        assert np.array_equal(i, ei) and np.array_equal(j, ej)
    with pytest.raises(ValueError, match="read-only"):
        pairs(5)[0][0] = 3


def test_frame_of_puts_forward_left_and_up_in_the_columns():
    up = np.array([0.02, -0.99, 0.05])
    up /= np.linalg.norm(up)
    forward = np.cross(up, [1.0, 0.0, 0.0])
    forward /= np.linalg.norm(forward)
    M = frame_of(forward, up)
    assert np.array_equal(M[:, 0], forward) and np.array_equal(M[:, 2], up)
    assert np.allclose(M[:, 1], np.cross(up, forward), atol=1e-15)
    assert np.allclose(M.T @ M, np.eye(3), atol=1e-12) and np.linalg.det(M) > 0


@settings(max_examples=30, deadline=None)
@given(
    angles=st.tuples(st.floats(-0.3, 0.3), st.floats(-0.3, 0.3), st.floats(-0.7, 0.7)),
    seed=st.integers(0, 1000),
)
def test_euler_cov_is_the_finite_difference_propagation(angles, seed):
    roll, pitch, heading = angles
    M = cv2.Rodrigues(np.array([roll, pitch, heading]))[0] @ np.array(
        [[0.0, -1.0, 0.0], [0.0, 0.0, -1.0], [1.0, 0.0, 0.0]]
    )
    B = np.random.default_rng(seed).normal(size=(3, 3))
    cov = B @ B.T * 1e-6
    eps = 1e-6
    J = np.empty((3, 3))
    for k in range(3):
        d = np.zeros(3)
        d[k] = eps
        J[:, k] = (euler(M @ cv2.Rodrigues(d)[0]) - euler(M @ cv2.Rodrigues(-d)[0])) / (2 * eps)
    expected = J @ cov @ J.T
    assert np.allclose(euler_cov(M, cov), expected, rtol=1e-6, atol=1e-9 * np.abs(expected).max())


def test_lines_of_one_direction_leave_the_rotation_about_it_unobserved():
    # vertical lines only: turning about the vertical moves none of them
    rng = np.random.default_rng(4)
    up = np.array([0.0, -1.0, 0.0])
    mids = np.column_stack([rng.uniform(-0.5, 0.5, 6), rng.uniform(-0.3, 0.3, 6), np.ones(6)])
    normals = np.cross(mids, up)
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    mids /= np.linalg.norm(mids, axis=1, keepdims=True)
    lines = PlaneLines(
        normals, mids, np.full(6, 100.0), np.zeros((6, 4)), np.zeros((6, 4)), np.full(6, 1e-6)
    )
    M0 = frame_of(np.array([0.0, 0.0, 1.0]), up)
    allow = np.tile([False, False, True], (6, 1))
    fit = fit_frame(lines, M0, math.radians(1.0), allow)
    assert np.array_equal(fit.M, M0) and fit.cov is None
    assert (fit.family == VERTICAL).all()


# --- lines from an image -----------------------------------------------------------------------


def drawn(camera=PINHOLE):
    """An image of three straight edges (flat grey regions) and its Canny map and segments."""
    img = np.full((camera.height_px, camera.width_px), 70, np.uint8)
    cv2.fillPoly(img, [np.array([[100, 40], [160, 40], [150, 440], [90, 440]])], 200)
    cv2.fillPoly(img, [np.array([[300, 100], [620, 130], [620, 200], [300, 170]])], 150)
    noise = np.random.default_rng(5).normal(0, 2, img.shape)
    img = np.clip(img + noise, 0, 255).astype(np.uint8)
    edges = canny(img).edges
    return edges, hough_segments_array(edges, 40, 30.0, 4.0, theta_deg=2.0)


def reference_fit(points: np.ndarray, chord: np.ndarray):
    """Total least squares the long way: the pixels within 1.5 px of the chord, fitted by an
    SVD; those within 1 px of that fit, fitted again. Returns the direction variance and the
    chord's ends moved onto the line."""
    a, b = chord[:2], chord[2:]
    u = (b - a) / np.linalg.norm(b - a)
    normal = np.array([-u[1], u[0]])
    pts = points[np.abs((points - a) @ normal) <= 1.5]
    for cut in (1.0, None):
        c = pts.mean(axis=0)
        u = np.linalg.svd(pts - c)[2][0]
        normal = np.array([-u[1], u[0]])
        if cut is not None:
            pts = points[np.abs((points - c) @ normal) <= cut]
    s_tt = (((pts - c) @ u) ** 2).sum()
    s_dd = (((pts - c) @ normal) ** 2).sum()
    var = max(s_dd / (len(pts) - 2), 0.3**2) / s_tt + math.radians(0.1) ** 2
    ends = np.concatenate([c + ((a - c) @ u) * u, c + ((b - c) @ u) * u])
    return var, ends


def test_each_line_is_refitted_to_its_own_canny_pixels():
    edges, segs = drawn()
    # one group per piece, the group's chord its own ends (no lens: ideal = image pixels)
    k = len(segs)
    length = np.hypot(segs[:, 2] - segs[:, 0], segs[:, 3] - segs[:, 1])
    var, ends = refit_lines(segs, np.arange(k), k, edges, PINHOLE, segs.copy(), length)
    y, x = np.nonzero(edges)
    points = np.column_stack([x, y]).astype(np.float64)
    checked = 0
    for g in range(k):
        band = np.zeros_like(edges)
        cv2.line(band, tuple(map(int, segs[g, :2])), tuple(map(int, segs[g, 2:])), 255, 7)
        others = np.zeros_like(edges)
        for h in range(g + 1, k):  # later pieces are drawn over earlier ones
            cv2.line(others, tuple(map(int, segs[h, :2])), tuple(map(int, segs[h, 2:])), 255, 7)
        mine = (band[y, x] > 0) & (others[y, x] == 0)
        expected_var, expected_ends = reference_fit(points[mine], segs[g])
        assert var[g] == pytest.approx(expected_var, rel=1e-9)
        assert np.allclose(ends[g], expected_ends, atol=1e-9)
        checked += 1
    assert checked >= 4  # the three edges' pieces


def test_a_refit_that_turns_its_line_keeps_the_hough_ends():
    # a piece with a few pixels of its own at one end only (where the bands of two door edges
    # a few pixels apart overlap): fitted to them it turned by 60 degrees, and the corridor's
    # heading with it; it keeps the chord, with the chord's variance
    edges = np.zeros((480, 640), np.uint8)
    edges[50:401, 200] = 255  # a whole edge: refitted
    for x, y in ((302, 399), (303, 397), (304, 395), (303, 398)):
        edges[y, x] = 255
    segs = np.array([[201.0, 400.0, 199.0, 50.0], [303.0, 400.0, 303.0, 50.0]])
    length = np.full(2, 350.0)
    var, ends = refit_lines(segs, np.arange(2), 2, edges, PINHOLE, segs.copy(), length)
    assert np.allclose(ends[0, [0, 2]], 200.0)  # the Hough piece leant by 0.3 degrees
    assert np.array_equal(ends[1], segs[1])
    assert var[1] == pytest.approx(2.0 / 350.0**2 + math.radians(0.1) ** 2)


def test_collinear_pieces_make_one_line_numbered_by_its_first_piece():
    segs = np.array(
        [
            [100.0, 100.0, 200.0, 100.0],  # A
            [300.0, 300.0, 300.0, 400.0],  # B, on its own
            [205.0, 100.0, 260.0, 100.0],  # C, continues A across a 5 px gap
            [50.0, 300.0, 90.0, 300.0],  # D, on its own
            [300.0, 250.0, 300.0, 290.0],  # E, continues B (the longer: along it, E first)
        ]
    )
    lines = plane_lines(segs, np.zeros((480, 640), np.uint8), PINHOLE)
    assert len(lines) == 3
    assert np.array_equal(
        lines.ideal, [[100, 100, 260, 100], [300, 250, 300, 400], [50, 300, 90, 300]]
    )
    assert np.array_equal(lines.length, [160.0, 150.0, 40.0])


@pytest.mark.parametrize("camera", [CAM, PINHOLE])
def test_a_shared_dilated_map_changes_nothing(camera):
    edges, segs = drawn(camera)
    near = near_edges(edges)
    assert np.array_equal(near, cv2.dilate(edges, np.ones((3, 3), np.uint8)))
    a, b = plane_lines(segs, edges, camera), plane_lines(segs, edges, camera, near=near)
    for name in ("normal", "mid", "length", "ideal", "image", "var"):
        assert np.array_equal(getattr(a, name), getattr(b, name)), name
    idx = np.arange(len(a))
    ga, gb = grow(a, idx, edges, camera), grow(a, idx, edges, camera, near=near)
    for name in ("normal", "mid", "length", "ideal", "image", "var"):
        assert np.array_equal(getattr(ga, name), getattr(gb, name)), name
    # the grown lines' image ends are their ideal ends through the lens
    assert np.allclose(ga.image.reshape(-1, 2), camera.distort_points(ga.ideal.reshape(-1, 2)))
