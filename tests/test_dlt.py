"""Tests of vision.dlt: the DLT projection matrix (a31^2 + a32^2 + a33^2 = 1) and RQ.

Cameras are built by hand as K [R | t]; the references are the construction itself, hand
computations and cv2.decomposeProjectionMatrix.
"""

import cv2
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from vision.dlt import (
    MIN_POINTS,
    compose_projection,
    decompose_projection,
    dlt,
    project,
    rq,
)
from vision.errors import CalibrationError

K_HAND = np.array([[700.0, 1.5, 320.0], [0.0, 690.0, 240.0], [0.0, 0.0, 1.0]])
R_HAND = cv2.Rodrigues(np.array([0.2, -0.3, 0.1]))[0]
T_HAND = np.array([0.1, -0.2, 2.5])


def _points_in_front(R, t, n, rng, depth=(1.5, 4.0)):
    """n world points spread in a box in front of the camera K [R | t], (n, 3)."""
    cam = np.column_stack(
        [rng.uniform(-1, 1, n), rng.uniform(-0.8, 0.8, n), rng.uniform(*depth, n)]
    )
    return (cam - t) @ R  # p_world = R^T (p_cam - t)


def _unit_third_row(P):
    """P scaled as the DLT scales it: |P[2, :3]| = 1, positive depth for points in front."""
    return P / np.linalg.norm(P[2, :3])


def test_project_by_hand():
    P = np.hstack([np.eye(3), np.zeros((3, 1))])
    assert np.allclose(project(P, [[2.0, 4.0, 2.0], [-3.0, 0.0, 1.5]]), [[1.0, 2.0], [-2.0, 0.0]])


def test_compose_is_k_times_r_t():
    P = compose_projection(K_HAND, R_HAND, T_HAND)
    assert np.allclose(P[:, :3], K_HAND @ R_HAND)
    assert np.allclose(P[:, 3], K_HAND @ T_HAND)


def test_dlt_exact_correspondences_give_the_projection_matrix():
    rng = np.random.default_rng(1)
    P = compose_projection(K_HAND, R_HAND, T_HAND)
    X = _points_in_front(R_HAND, T_HAND, 20, rng)
    result = dlt(X, project(P, X))
    assert result.n_points == 20
    assert result.rms_px < 1e-9
    assert np.allclose(result.P, _unit_third_row(P), atol=1e-9)
    assert np.isclose(np.linalg.norm(result.P[2, :3]), 1.0)


def test_dlt_scale_is_the_constraint_not_a34():
    """The world origin in the camera's principal plane (a34 = t_z = 0): a34 = 1 cannot hold."""
    rng = np.random.default_rng(2)
    t = np.array([0.3, -0.1, 0.0])
    P = compose_projection(K_HAND, R_HAND, t)
    X = _points_in_front(R_HAND, t, 15, rng)
    x = project(P, X)
    result = dlt(X, x)
    assert abs(result.P[2, 3]) < 1e-9
    assert np.allclose(result.P, _unit_third_row(P), atol=1e-8)
    # The a34 = 1 normalisation of the thesis's first estimate: a least-squares fit of the other
    # eleven unknowns is far off, because the true solution has a34 = 0.
    W = np.zeros((2 * len(X), 11))
    b = np.zeros(2 * len(X))
    for i, ((Xw, Yw, Zw), (u, v)) in enumerate(zip(X, x, strict=True)):
        W[2 * i] = [Xw, Yw, Zw, 1, 0, 0, 0, 0, -u * Xw, -u * Yw, -u * Zw]
        W[2 * i + 1] = [0, 0, 0, 0, Xw, Yw, Zw, 1, -v * Xw, -v * Yw, -v * Zw]
        b[2 * i], b[2 * i + 1] = u, v
    a = np.linalg.lstsq(W, b, rcond=None)[0]
    rms_a34 = np.sqrt(np.mean((project(np.append(a, 1.0).reshape(3, 4), X) - x) ** 2))
    assert rms_a34 > 1.0  # pixels; the constrained solution's is < 1e-9


def test_dlt_sign_puts_points_in_front():
    rng = np.random.default_rng(3)
    P = compose_projection(K_HAND, R_HAND, T_HAND)
    X = _points_in_front(R_HAND, T_HAND, 12, rng)
    depth = np.column_stack([X, np.ones(len(X))]) @ dlt(X, project(-7.0 * P, X)).P[2]
    assert np.all(depth > 0)
    # the third row is [r3 | t_z]: the depth is the camera-frame z of each point
    assert np.allclose(depth, (X @ R_HAND.T + T_HAND)[:, 2])


def test_dlt_with_noise_stays_close():
    rng = np.random.default_rng(4)
    P = compose_projection(K_HAND, R_HAND, T_HAND)
    X = _points_in_front(R_HAND, T_HAND, 200, rng)
    x = project(P, X) + rng.normal(0.0, 0.3, (200, 2))
    result = dlt(X, x)
    assert 0.38 < result.rms_px < 0.44  # sqrt(2) * 0.3 px, less the 11 fitted parameters
    d = decompose_projection(result.P)
    assert np.allclose(np.diag(d.K)[:2], np.diag(K_HAND)[:2], rtol=0.01)
    assert np.allclose(d.K[:2, 2], K_HAND[:2, 2], atol=5.0)


def test_rq_by_construction():
    U, Q = rq(K_HAND @ R_HAND)
    assert np.allclose(U, K_HAND)
    assert np.allclose(Q, R_HAND)


def test_rq_of_a_matrix_with_negative_diagonal_makes_it_positive():
    M = np.diag([-2.0, 3.0, -1.0]) @ R_HAND
    U, Q = rq(M)
    assert np.all(np.diag(U) > 0)
    assert np.allclose(U @ Q, M)
    assert np.allclose(Q @ Q.T, np.eye(3))


def test_decompose_known_camera():
    d = decompose_projection(compose_projection(K_HAND, R_HAND, T_HAND))
    assert np.allclose(d.K, K_HAND)
    assert np.allclose(d.R, R_HAND)
    assert np.allclose(d.t, T_HAND)
    assert np.isclose(d.scale, 1.0)
    assert (d.fx, d.fy, d.cx, d.cy) == pytest.approx((700.0, 690.0, 320.0, 240.0))
    assert d.skew == pytest.approx(1.5 / 700.0)
    assert np.allclose(d.centre, -R_HAND.T @ T_HAND)


def test_decompose_any_scale_and_sign():
    d = decompose_projection(-3.0 * compose_projection(K_HAND, R_HAND, T_HAND))
    assert np.isclose(d.scale, -3.0)
    assert np.allclose(d.K, K_HAND) and np.allclose(d.R, R_HAND) and np.allclose(d.t, T_HAND)
    assert np.isclose(np.linalg.det(d.R), 1.0)


def test_decompose_agrees_with_opencv():
    P = 0.37 * compose_projection(K_HAND, R_HAND, T_HAND)
    d = decompose_projection(P)
    K_cv, R_cv, C_h = cv2.decomposeProjectionMatrix(P)[:3]
    assert np.allclose(d.K, K_cv / K_cv[2, 2])
    assert np.allclose(d.R, R_cv)
    assert np.allclose(d.centre, (C_h[:3] / C_h[3]).ravel())


def test_dlt_then_decompose_recovers_k_r_t():
    rng = np.random.default_rng(5)
    X = _points_in_front(R_HAND, T_HAND, 30, rng)
    d = decompose_projection(dlt(X, project(compose_projection(K_HAND, R_HAND, T_HAND), X)).P)
    assert np.allclose(d.K, K_HAND, atol=1e-7)
    assert np.allclose(d.R, R_HAND, atol=1e-10)
    assert np.allclose(d.t, T_HAND, atol=1e-10)


# --- properties ---------------------------------------------------------------------------

cameras = st.fixed_dictionaries(
    {
        "fx": st.floats(200.0, 2000.0),
        "aspect": st.floats(0.8, 1.25),
        "skew": st.floats(-0.01, 0.01),
        "cx": st.floats(100.0, 900.0),
        "cy": st.floats(100.0, 700.0),
        "rvec": st.tuples(*[st.floats(-1.5, 1.5)] * 3),
        "t": st.tuples(st.floats(-2.0, 2.0), st.floats(-2.0, 2.0), st.floats(-2.0, 5.0)),
        "seed": st.integers(0, 2**31),
        "n": st.integers(MIN_POINTS, 40),
    }
)


def _camera(c):
    K = np.array(
        [[c["fx"], c["skew"] * c["fx"], c["cx"]], [0, c["fx"] * c["aspect"], c["cy"]], [0, 0, 1]]
    )
    return K, cv2.Rodrigues(np.array(c["rvec"]))[0], np.array(c["t"])


@settings(max_examples=60, deadline=None)
@given(cameras)
def test_property_dlt_recovers_any_camera(c):
    K, R, t = _camera(c)
    X = _points_in_front(R, t, c["n"], np.random.default_rng(c["seed"]))
    P = compose_projection(K, R, t)
    result = dlt(X, project(P, X))
    assert np.allclose(result.P, _unit_third_row(P), atol=1e-6 * np.abs(P).max())
    d = decompose_projection(result.P)
    assert np.allclose(d.K, K, rtol=1e-6, atol=1e-5)
    assert np.allclose(d.R, R, atol=1e-7)
    assert np.allclose(d.t, t, atol=1e-6)


@settings(max_examples=100, deadline=None)
@given(
    st.lists(st.floats(-10.0, 10.0), min_size=9, max_size=9),
    st.floats(-50.0, 50.0).filter(lambda s: abs(s) > 1e-3),
)
def test_property_rq_factors_any_matrix(values, scale):
    M = scale * np.array(values).reshape(3, 3)
    if abs(np.linalg.det(M)) < 1e-6 * max(1.0, np.abs(M).max()) ** 3:
        return  # near-singular: the factors exist but are not unique
    U, Q = rq(M)
    assert np.allclose(U @ Q, M, atol=1e-9 * np.abs(M).max())
    assert np.allclose(np.tril(U, -1), 0.0)
    assert np.all(np.diag(U) >= 0)
    assert np.allclose(Q @ Q.T, np.eye(3), atol=1e-12)


@settings(max_examples=60, deadline=None)
@given(cameras, st.floats(0.01, 100.0), st.booleans())
def test_property_decompose_is_scale_and_sign_invariant(c, scale, negative):
    K, R, t = _camera(c)
    s = -scale if negative else scale
    d = decompose_projection(s * compose_projection(K, R, t))
    assert np.isclose(d.scale, s, rtol=1e-9)
    assert np.allclose(d.K, K, rtol=1e-9, atol=1e-9)
    assert np.allclose(d.R, R, atol=1e-9)
    assert np.isclose(np.linalg.det(d.R), 1.0)
    assert np.allclose(compose_projection(d.K, d.R, d.t) * d.scale, s * compose_projection(K, R, t))


# --- bad input, one test per raise ---------------------------------------------------------


def test_bad_shapes():
    with pytest.raises(CalibrationError, match=r"give world points \(N, 3\)"):
        dlt(np.zeros((8, 2)), np.zeros((8, 2)))


def test_mismatched_lengths():
    with pytest.raises(CalibrationError, match="8 world points but 7 pixels"):
        dlt(np.zeros((8, 3)), np.zeros((7, 2)))


def test_too_few_points():
    rng = np.random.default_rng(6)
    X = _points_in_front(R_HAND, T_HAND, 5, rng)
    with pytest.raises(CalibrationError, match="5 correspondences; the DLT needs at least 6"):
        dlt(X, project(compose_projection(K_HAND, R_HAND, T_HAND), X))


def test_non_finite_points():
    X = _points_in_front(R_HAND, T_HAND, 8, np.random.default_rng(7))
    x = project(compose_projection(K_HAND, R_HAND, T_HAND), X)
    x[3, 0] = np.nan
    with pytest.raises(CalibrationError, match="NaN or infinity"):
        dlt(X, x)


def test_coplanar_points():
    rng = np.random.default_rng(8)
    X = np.column_stack([rng.uniform(-1, 1, (20, 2)), np.zeros(20)])  # a board: z = 0
    x = project(compose_projection(K_HAND, R_HAND, T_HAND), X)
    with pytest.raises(CalibrationError, match=r"lie on one plane.*Zhang"):
        dlt(X, x)


def test_degenerate_plane_plus_line_through_the_centre():
    """Points on a plane plus points on a line through the camera centre fit many cameras."""
    K, R, t = K_HAND, np.eye(3), np.array([0.0, 0.0, 2.0])
    rng = np.random.default_rng(9)
    plane = np.column_stack([rng.uniform(-1, 1, (8, 2)), np.zeros(8)])
    centre = -R.T @ t
    line = np.array([centre + s * np.array([0.3, 0.2, 1.0]) for s in (2.5, 3.0, 3.5)])
    X = np.vstack([plane, line])
    with pytest.raises(CalibrationError, match="fit more than one camera"):
        dlt(X, project(compose_projection(K, R, t), X))


def test_rq_needs_3x3():
    with pytest.raises(CalibrationError, match="finite 3 x 3"):
        rq(np.eye(4))


def test_decompose_needs_3x4():
    with pytest.raises(CalibrationError, match="finite 3 x 4"):
        decompose_projection(np.eye(3))


def test_decompose_singular():
    P = np.zeros((3, 4))
    P[:2, :2] = np.eye(2)
    P[2, 3] = 1.0  # an affine camera: the left 3 x 3 has rank 2
    with pytest.raises(CalibrationError, match="singular: not a finite camera"):
        decompose_projection(P)
