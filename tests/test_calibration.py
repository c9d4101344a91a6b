"""Tests of vision.calibration: corner detection, Zhang calibration with standard errors, checks.

The views are rendered chessboards (navigation.sim.chessboard) of the thesis's camera, so every
expected value is the renderer's ground truth; reprojection errors are recomputed with
cv2.projectPoints; the verification is checked on hand-built cases whose errors are known.
"""

import dataclasses
import math

import cv2
import numpy as np
import pytest

from navigation.sim.chessboard import (
    BoardPose,
    Imaging,
    board_points,
    chessboard_view,
    random_board_pose,
    render_chessboard,
)
from vision.calibration import (
    MIN_VIEWS,
    CalibratedView,
    Calibration,
    ChessboardPattern,
    CornerDetection,
    IntrinsicsStd,
    ViewFailure,
    calibrate,
    detect_corners,
    reconstruct_corners,
    verify,
    worst_bend,
)
from vision.camera import THESIS_CAMERA, CameraModel
from vision.errors import CalibrationError, ImageError

PATTERN = ChessboardPattern(9, 6, 0.025)
N_VIEWS = 20


@pytest.fixture(scope="session")
def views():
    """20 views of a 9x6 board, 25 mm squares, through the thesis's camera, mild noise and blur."""
    return [chessboard_view(seed) for seed in range(N_VIEWS)]


@pytest.fixture(scope="session")
def detections(views):
    return [detect_corners(v.image, PATTERN) for v in views]


@pytest.fixture(scope="session")
def calibration(detections):
    return calibrate(detections, PATTERN, [f"view_{i:02d}.png" for i in range(N_VIEWS)])


# --- the pattern --------------------------------------------------------------------------


def test_pattern_parse_and_points():
    p = ChessboardPattern.parse(" 9 X 6 ", 0.025)
    assert (p.cols, p.rows, p.square_m, p.size, p.n_corners) == (9, 6, 0.025, (9, 6), 54)
    assert str(p) == "9x6"
    pts = p.object_points()
    assert pts.shape == (54, 3)
    assert np.allclose(pts[:3], [[0, 0, 0], [0.025, 0, 0], [0.05, 0, 0]])
    assert np.allclose(pts[9], [0, 0.025, 0])  # the second row starts after cols corners
    assert np.allclose(pts[-1], [0.2, 0.125, 0])


def test_pattern_text_must_be_cols_x_rows():
    with pytest.raises(CalibrationError, match="write the inner corners as COLSxROWS"):
        ChessboardPattern.parse("9-6", 0.025)


def test_pattern_needs_two_corners_each_way():
    with pytest.raises(CalibrationError, match="at least 2 x 2"):
        ChessboardPattern(1, 6, 0.025)


def test_pattern_square_must_be_positive():
    with pytest.raises(CalibrationError, match="must be a positive length"):
        ChessboardPattern(9, 6, 0.0)


# --- corners ------------------------------------------------------------------------------


def test_corners_found_at_the_truth(views, detections):
    errors = []
    for view, d in zip(views, detections, strict=True):
        assert d.found and d.failure is None and d.reason == ""
        assert d.image_size == (640, 480) and d.found_pattern == (9, 6)
        assert 1.0 < d.edge_width_px < 5.0
        errors.append(np.linalg.norm(d.corners_px - view.corners_px, axis=1))
    errors = np.concatenate(errors)
    assert np.sqrt(np.mean(errors**2)) < 0.06  # px
    assert errors.max() < 0.25


def test_bgr_gives_the_same_corners(views, detections):
    bgr = cv2.cvtColor(views[0].image, cv2.COLOR_GRAY2BGR)
    assert np.allclose(detect_corners(bgr, PATTERN).corners_px, detections[0].corners_px)


def test_first_corner_is_the_top_left_one():
    """A board turned by 180 deg in its plane: the detector still starts at the top left."""
    turned = BoardPose(np.array([0.0, 0.0, math.pi]), np.array([0.1, 0.0625, 0.6]))
    view = render_chessboard(THESIS_CAMERA, turned, imaging=Imaging(blur_sigma_px=0.7))
    d = detect_corners(view.image, PATTERN)
    assert np.allclose(d.corners_px, view.corners_px[::-1], atol=0.2)
    assert d.corners_px[0].sum() < d.corners_px[-1].sum()


def test_no_board():
    d = detect_corners(np.full((480, 640), 128, np.uint8), PATTERN)
    assert not d.found and d.failure is ViewFailure.NOT_FOUND
    assert "no 9x6 chessboard found" in d.reason


def test_wrong_pattern_size_names_the_right_one(views):
    d = detect_corners(views[0].image, ChessboardPattern(9, 7, 0.025))
    assert d.failure is ViewFailure.WRONG_SIZE and d.found_pattern == (9, 6)
    assert "9x6 inner corners, not 9x7; use pattern 9x6" in d.reason


def test_turned_pattern_is_the_same_board(views):
    d = detect_corners(views[0].image, ChessboardPattern(6, 9, 0.025))
    assert d.found and d.corners_px.shape == (54, 2)


def test_too_blurry_to_find():
    pose = random_board_pose(THESIS_CAMERA, np.random.default_rng(1))
    view = render_chessboard(THESIS_CAMERA, pose, imaging=Imaging(blur_sigma_px=4.0))
    d = detect_corners(view.image, PATTERN)
    assert d.failure is ViewFailure.BLURRY and d.edge_width_px > 5.0
    assert "too blurry to find the corners" in d.reason


def test_found_but_too_blurry(views):
    d = detect_corners(views[0].image, PATTERN, max_edge_width_px=1.0)
    assert d.failure is ViewFailure.BLURRY and not d.found
    assert "too blurry: edges" in d.reason and "at most 1)" in d.reason


def test_grid_regularity_measure():
    grid = PATTERN.object_points()[:, :2].reshape(6, 9, 2) * 1000
    assert worst_bend(grid) == pytest.approx(0.0, abs=1e-12)
    grid[2, 4] += [0.0, 12.5]  # half a square off the line of its neighbours
    assert worst_bend(grid) == pytest.approx(0.5)


def test_image_must_be_uint8():
    with pytest.raises(ImageError, match="float64; convert it to uint8"):
        detect_corners(np.zeros((480, 640)), PATTERN)


def test_image_must_be_grey_or_bgr():
    with pytest.raises(ImageError, match="give grey"):
        detect_corners(np.zeros((480, 640, 2), np.uint8), PATTERN)


def test_image_must_be_an_array():
    with pytest.raises(ImageError, match="give a numpy array"):
        detect_corners([[0, 1], [1, 0]], PATTERN)


def test_image_too_small():
    with pytest.raises(ImageError, match="too small"):
        detect_corners(np.zeros((8, 640), np.uint8), PATTERN)


# --- calibration --------------------------------------------------------------------------


def test_calibration_recovers_the_intrinsics_within_half_a_percent(calibration):
    cam, true = calibration.camera, THESIS_CAMERA
    for name in ("fx", "fy", "cx", "cy"):
        assert getattr(cam, name) == pytest.approx(getattr(true, name), rel=0.005), name
    assert (cam.width_px, cam.height_px) == (640, 480)


def test_distortion_within_its_standard_error(calibration):
    """Every coefficient within the "+-" of Table 5.1, which is Bouguet's 3 standard deviations.

    One standard deviation cannot be a bound for all five at once (each misses it about one
    time in three); 3 std is the thesis's own error column.
    """
    cam, std = calibration.camera, calibration.std
    for name, est, true, sd in zip(
        ("k1", "k2", "p1", "p2", "k3"), cam.dist, THESIS_CAMERA.dist, std.dist, strict=True
    ):
        assert 0 < sd < 0.5 and math.isfinite(sd), name
        assert abs(est - true) <= 3 * sd, f"{name}: {est} vs {true} +- {sd}"
    assert abs(cam.dist[0] - THESIS_CAMERA.dist[0]) < 0.01  # k1 itself, absolutely


def test_intrinsics_within_their_standard_errors(calibration):
    cam, std = calibration.camera, calibration.std
    for name in ("fx", "fy", "cx", "cy"):
        sd = getattr(std, name)
        assert 0 < sd < 2.0, name  # pixels
        assert abs(getattr(cam, name) - getattr(THESIS_CAMERA, name)) <= 3 * sd, name


def test_skew_is_not_estimated(calibration):
    assert calibration.camera.skew == 0.0 and calibration.std.skew == 0.0
    assert calibration.camera.K[0, 1] == 0.0


def test_errors_match_opencv_reprojection(calibration):
    cam = calibration.camera
    squared = []
    for v in calibration.used_views:
        uv, _ = cv2.projectPoints(PATTERN.object_points(), v.rvec, v.tvec_m, cam.K, cam.dist_coeffs)
        r2 = np.sum((uv.reshape(-1, 2) - v.corners_px) ** 2, axis=1)
        assert v.error_px == pytest.approx(np.sqrt(r2.mean()), rel=1e-4)
        squared.append(r2)
    assert calibration.rms_px == pytest.approx(np.sqrt(np.concatenate(squared).mean()), rel=1e-4)
    assert calibration.rms_px < 0.08


def test_extrinsics_are_the_true_board_poses(views, calibration):
    for view, cal_view in zip(views, calibration.views, strict=True):
        assert cal_view.used and cal_view.name == f"view_{cal_view.index:02d}.png"
        distance = np.linalg.norm(view.pose.tvec_m)
        assert np.linalg.norm(cal_view.tvec_m - view.pose.tvec_m) < 0.005 * distance
        turn = cal_view.rotation @ view.pose.rotation.T
        angle = math.degrees(math.acos(np.clip((np.trace(turn) - 1) / 2, -1, 1)))
        assert angle < 0.2


def test_fix_k3(detections):
    cal = calibrate(detections[:8], PATTERN, fix_k3=True)
    assert cal.camera.dist[4] == 0.0 and cal.std.k3 == 0.0
    assert cal.camera.fx == pytest.approx(THESIS_CAMERA.fx, rel=0.01)


def test_unused_views_are_reported(detections):
    blank = detect_corners(np.full((480, 640), 200, np.uint8), PATTERN)
    cal = calibrate([blank, *detections[:4]], PATTERN)
    assert [v.used for v in cal.views] == [False, True, True, True, True]
    rejected = cal.views[0]
    assert rejected.name == "view 1" and "no 9x6 chessboard found" in rejected.reason
    assert rejected.error_px is None and rejected.rvec is None
    assert len(cal.used_views) == 4


# --- calibration errors, one test per raise ------------------------------------------------


def test_fewer_views_than_calibration_needs(detections):
    blank = detect_corners(np.full((480, 640), 128, np.uint8), PATTERN)
    names = ["a.png", "b.png", "c.png", "d.png"]
    with pytest.raises(CalibrationError) as err:
        calibrate([detections[0], blank, detections[1], blank], PATTERN, names)
    message = str(err.value)
    assert message.startswith(f"2 of 4 views usable, calibration needs at least {MIN_VIEWS}: ")
    assert "b.png, d.png: no 9x6 chessboard found" in message


def test_no_views():
    with pytest.raises(CalibrationError, match="no views given"):
        calibrate([], PATTERN)


def test_one_name_per_view(detections):
    with pytest.raises(CalibrationError, match="2 names for 3 views"):
        calibrate(detections[:3], PATTERN, ["a", "b"])


def test_views_of_one_size(detections):
    other = dataclasses.replace(detections[1], image_size=(320, 240))
    with pytest.raises(CalibrationError, match="view 2 is 320 x 240 px, view 1 640 x 480"):
        calibrate([detections[0], other, detections[2]], PATTERN)


def test_corners_of_another_pattern(views, detections):
    small = detect_corners(views[0].image, ChessboardPattern(8, 6, 0.025))
    assert not small.found  # the probe knows better ...
    forged = dataclasses.replace(detections[0], corners_px=detections[0].corners_px[:48])
    with pytest.raises(CalibrationError, match="has 48 corners, pattern 9x6 needs 54"):
        calibrate([forged, *detections[1:3]], PATTERN)


def test_views_all_at_one_tilt(detections):
    with pytest.raises(CalibrationError, match="nearly the same tilt"):
        calibrate([detections[0]] * 3, PATTERN)


def test_opencv_failure_is_a_calibration_error(detections, monkeypatch):
    def fail(*args, **kwargs):
        raise cv2.error("matH0.size() == Size(3, 3)")

    monkeypatch.setattr(cv2, "calibrateCameraExtended", fail)
    with pytest.raises(CalibrationError, match="failed in OpenCV"):
        calibrate(detections[:3], PATTERN)


def test_non_finite_solution_is_a_calibration_error(detections, monkeypatch):
    real = cv2.calibrateCameraExtended

    def diverge(*args, **kwargs):
        out = list(real(*args, **kwargs))
        out[1] = np.full((3, 3), np.nan)
        return tuple(out)

    monkeypatch.setattr(cv2, "calibrateCameraExtended", diverge)
    with pytest.raises(CalibrationError, match="did not converge"):
        calibrate(detections[:3], PATTERN)


def test_unused_view_has_no_pose():
    view = CalibratedView(0, "a.png", False, "no 9x6 chessboard found")
    with pytest.raises(CalibrationError, match=r"a\.png was not used"):
        _ = view.rotation


# --- verification -------------------------------------------------------------------------


def _hand_calibration(camera: CameraModel, poses, shift_px=None) -> Calibration:
    """A calibration whose views are exact: true camera, true poses, true corners."""
    views = []
    for i, pose in enumerate(poses):
        corners = camera.project(pose.to_camera(board_points((9, 6), 25.0)))
        if shift_px is not None and i == 0:
            corners[0] += shift_px
        views.append(CalibratedView(i, f"v{i}", True, "", 0.0, pose.rvec, pose.tvec_m, corners))
    std = IntrinsicsStd(*[0.0] * 10)
    return Calibration(camera, std, 0.0, PATTERN, tuple(views))


def test_verify_exact_views_is_zero():
    rng = np.random.default_rng(7)
    poses = [random_board_pose(THESIS_CAMERA, rng) for _ in range(4)]
    check = verify(_hand_calibration(THESIS_CAMERA, poses))
    for value in (check.adjacent_max_mm, check.diagonal_max_mm, check.plane_max_mm):
        assert value < 1e-6
    assert len(check.views) == 4


def test_verify_a_known_corner_error():
    """Corner 0 of a frontal board 0.8 m away moved 1 px right: it comes 0.8 / fx m closer to
    corner 1, so that square shrinks by 800 / fx mm; the board stays flat."""
    camera = THESIS_CAMERA.without_distortion()
    pose = BoardPose(np.zeros(3), np.array([-0.1, -0.06, 0.8]))
    check = verify(_hand_calibration(camera, [pose], shift_px=np.array([1.0, 0.0])))
    shrink_mm = 800.0 / camera.fx
    assert check.adjacent_max_mm == pytest.approx(shrink_mm, rel=1e-6)
    grid = PATTERN.object_points()
    moved = grid[0] + [shrink_mm / 1000, 0, 0]
    diag_mm = (np.linalg.norm(grid[-1] - moved) - np.linalg.norm(grid[-1] - grid[0])) * 1000
    assert check.views[0].diagonal_error_mm == pytest.approx(abs(diag_mm), rel=1e-6)
    assert check.plane_max_mm < 1e-9


def test_reconstructed_exact_corners_are_the_board():
    camera = THESIS_CAMERA
    pose = BoardPose(np.array([0.0, 0.5, 0.1]), np.array([-0.1, -0.06, 0.8]))
    cal = _hand_calibration(camera, [pose])
    rec = reconstruct_corners(cal, cal.views[0])
    assert np.allclose(rec, pose.to_camera(PATTERN.object_points()), atol=1e-9)


def test_verify_plane_residual_of_a_tilted_board():
    """On a tilted board a corner moved in the image leaves the plane (on a frontal one all
    corners keep the same depth and stay on it), by less than the 3-D shift itself."""
    camera = THESIS_CAMERA.without_distortion()
    pose = BoardPose(np.array([0.0, 0.6, 0.0]), np.array([-0.1, -0.06, 0.8]))
    check = verify(_hand_calibration(camera, [pose], shift_px=np.array([2.0, 0.0])))
    depth_m = pose.tvec_m[2]
    shift_mm = 2.0 * depth_m / camera.fx * 1000
    assert 0.05 * shift_mm < check.plane_max_mm < shift_mm


def test_verify_on_rendered_views(calibration):
    check = verify(calibration)
    assert len(check.views) == N_VIEWS
    assert check.adjacent_rms_mm < 0.15
    assert check.adjacent_max_mm < 0.6
    assert check.diagonal_max_mm < 0.5
    assert check.plane_rms_mm < 0.05
    d = check.to_dict()
    assert d["views"][0]["name"] == "view_00.png" and "eq. 2.22-2.24" in d["method"]


def test_detection_result_is_frozen(detections):
    with pytest.raises(dataclasses.FrozenInstanceError):
        detections[0].reason = "changed"
    assert isinstance(detections[0], CornerDetection)
