"""Tests of navigation.sim.chessboard: rendered chessboards, their ground truth and data sets.

Expected corners come from cv2.projectPoints (OpenCV's own camera model), board points from hand
counts, the rendered pixels from the board's layout (which square is black).
"""

import json
import math

import cv2
import numpy as np
import pytest

from navigation.errors import DatasetWriteError, UsageError
from navigation.sim.chessboard import (
    BoardPose,
    Imaging,
    board_points,
    chessboard_view,
    random_board_pose,
    render_chessboard,
)
from navigation.sim.datasets.chessboard import write_chessboard_dataset
from vision.camera import THESIS_CAMERA, CameraModel

FRONTAL = BoardPose(np.array([0.0, 0.0, 0.0]), np.array([-0.1, -0.0625, 0.6]))


def _cv_project(camera: CameraModel, pose: BoardPose, points: np.ndarray) -> np.ndarray:
    uv, _ = cv2.projectPoints(points, pose.rvec, pose.tvec_m, camera.K, camera.dist_coeffs)
    return uv.reshape(-1, 2)


def test_board_points_by_hand():
    pts = board_points((3, 2), 25.0)
    assert pts.shape == (6, 3)
    expected = [
        [0, 0, 0],
        [0.025, 0, 0],
        [0.05, 0, 0],
        [0, 0.025, 0],
        [0.025, 0.025, 0],
        [0.05, 0.025, 0],
    ]
    assert np.allclose(pts, expected)


def test_pose_round_trip_and_transform():
    R = cv2.Rodrigues(np.array([0.1, -0.2, 0.3]))[0]
    pose = BoardPose.from_rt(R, [0.1, 0.2, 0.9])
    assert np.allclose(pose.rotation, R)
    assert np.allclose(pose.to_camera([[1.0, 0.0, 0.0]]), R[:, 0] + [0.1, 0.2, 0.9])


def test_true_corners_are_opencv_projections():
    view = render_chessboard(
        THESIS_CAMERA, random_board_pose(THESIS_CAMERA, np.random.default_rng(0))
    )
    expected = _cv_project(THESIS_CAMERA, view.pose, board_points((9, 6), 25.0))
    assert view.corners_px.shape == (54, 2)
    assert np.allclose(view.corners_px, expected, atol=1e-6)


def test_image_is_640x480_grey_uint8():
    view = chessboard_view(1)
    assert view.image.shape == (480, 640) and view.image.dtype == np.uint8


def test_squares_are_where_the_layout_puts_them():
    """Sample the exact render at the centre of every square: black where (i + j) is even."""
    view = render_chessboard(THESIS_CAMERA, FRONTAL, imaging=Imaging.exact())
    s = 0.025
    centres, black = [], []
    for j in range(7):  # square rows: y from -s to 6 s
        for i in range(10):
            centres.append([(i - 0.5) * s, (j - 0.5) * s, 0.0])
            black.append((i + j) % 2 == 0)
    uv = np.rint(_cv_project(THESIS_CAMERA, FRONTAL, np.array(centres))).astype(int)
    values = view.image[uv[:, 1], uv[:, 0]]
    exposure = Imaging.exact().exposure
    assert np.all(values[np.array(black)] < 0.15 * exposure)
    assert np.all(values[~np.array(black)] > 0.95 * exposure)


def test_white_margin_then_background():
    view = render_chessboard(THESIS_CAMERA, FRONTAL, imaging=Imaging.exact())
    s = 0.025
    margin = np.array([[-1.5 * s, 2.5 * s, 0.0], [9.5 * s, 2.5 * s, 0.0]])  # left, right
    outside = np.array([[-3.0 * s, 2.5 * s, 0.0], [11.0 * s, 2.5 * s, 0.0]])
    for points, low, high in ((margin, 200, 230), (outside, 100, 120)):
        uv = np.rint(_cv_project(THESIS_CAMERA, FRONTAL, points)).astype(int)
        assert np.all(
            (view.image[uv[:, 1], uv[:, 0]] >= low) & (view.image[uv[:, 1], uv[:, 0]] <= high)
        )


def test_antialiased_edge_lies_at_the_true_position():
    """Across a vertical edge of the frontal board, the half-level crossing is the true edge."""
    camera = CameraModel(250.0, 250.0, 80.3, 60.7, width_px=160, height_px=120)  # small: fast
    view = render_chessboard(camera, FRONTAL, imaging=Imaging.exact(), supersample=8)
    s = 0.025
    # the edge between squares (i=1, j=1) (black) and (i=2, j=1) (white) at x = s, y in (0, s)
    y = 0.5 * s
    u_edge = _cv_project(camera, FRONTAL, np.array([[s, y, 0.0]]))[0]
    row = round(u_edge[1])
    lo, hi = int(u_edge[0]) - 4, int(u_edge[0]) + 5
    levels = view.image[row, lo:hi].astype(float)
    # A box-filtered step: pixel k shows the white fraction of [k - 0.5, k + 0.5], so the
    # fractions sum to hi - 0.5 - edge.
    fraction = (levels - levels[0]) / (levels[-1] - levels[0])
    assert hi - 0.5 - fraction.sum() == pytest.approx(u_edge[0], abs=0.02)


def test_lens_distortion_is_rendered():
    """A board near the image corner: OpenCV finds its corners at the distorted truth."""
    pose = BoardPose(np.zeros(3), np.array([-0.28, -0.2, 0.8]))
    view = render_chessboard(THESIS_CAMERA, pose, imaging=Imaging(blur_sigma_px=0.7))
    ideal = _cv_project(THESIS_CAMERA.without_distortion(), pose, board_points((9, 6), 25.0))
    ok, found = cv2.findChessboardCornersSB(view.image, (9, 6))
    assert ok
    found = found.reshape(-1, 2)
    if (found[-1] - found[0]).sum() < 0:
        found = found[::-1]
    assert np.abs(found - view.corners_px).max() < 0.3
    assert np.abs(view.corners_px - ideal).max() > 4.0  # the barrel distortion there


@pytest.mark.parametrize("seed", range(25))
def test_random_poses_keep_the_sheet_in_view(seed):
    rng = np.random.default_rng(seed)
    pose = random_board_pose(THESIS_CAMERA, rng)
    s = 0.025
    sheet = np.array(
        [[-2 * s, -2 * s, 0], [10 * s, -2 * s, 0], [10 * s, 7 * s, 0], [-2 * s, 7 * s, 0]]
    )
    uv = _cv_project(THESIS_CAMERA, pose, sheet)
    assert np.all((uv >= 0) & (uv <= [639, 479]))
    centre = pose.to_camera([[4 * s, 2.5 * s, 0.0]])[0]
    assert 0.4 <= np.linalg.norm(centre) <= 1.2
    corners = _cv_project(THESIS_CAMERA, pose, board_points((9, 6), 25.0))
    assert (corners[-1] - corners[0]).sum() > 0  # the first corner nearer the top left


def test_tilt_is_at_most_45_degrees():
    for seed in range(40):
        pose = random_board_pose(THESIS_CAMERA, np.random.default_rng(seed))
        # R = R_tilt R_roll; the board normal (z) is turned only by R_tilt
        tilt = math.degrees(math.acos(np.clip(pose.rotation[2, 2], -1, 1)))
        assert tilt <= 45.0 + 1e-9


def test_noise_and_blur_change_the_image_but_not_the_truth():
    pose = random_board_pose(THESIS_CAMERA, np.random.default_rng(4))
    rng = np.random.default_rng(5)
    exact = render_chessboard(THESIS_CAMERA, pose)
    real = render_chessboard(THESIS_CAMERA, pose, imaging=Imaging.random(rng), rng=rng)
    assert np.array_equal(exact.corners_px, real.corners_px)
    assert np.abs(exact.image.astype(int) - real.image.astype(int)).mean() > 1.0


def test_imaging_random_is_mild():
    for seed in range(20):
        im = Imaging.random(np.random.default_rng(seed))
        assert 0.5 <= im.blur_sigma_px <= 0.9 and 1.0 <= im.noise_sigma <= 2.5
        assert 0.05 <= math.hypot(*im.gradient) <= 0.25


def test_same_seed_same_view_other_seed_other_view():
    a, b, c = chessboard_view(7), chessboard_view(7), chessboard_view(8)
    assert np.array_equal(a.image, b.image)
    assert not np.array_equal(a.image, c.image)


# --- data sets ----------------------------------------------------------------------------


def test_dataset_same_seed_same_bytes(tmp_path):
    a = write_chessboard_dataset(tmp_path / "a", frames=1, seed=5)
    b = write_chessboard_dataset(tmp_path / "b", frames=1, seed=5)
    c = write_chessboard_dataset(tmp_path / "c", frames=1, seed=6)
    for name in ("chessboard_0000.png", "labels.jsonl"):
        assert (a.out_dir / name).read_bytes() == (b.out_dir / name).read_bytes()
        assert (a.out_dir / name).read_bytes() != (c.out_dir / name).read_bytes()
    assert a.counts == {"chessboard": 1}


def test_dataset_labels_say_everything(tmp_path):
    camera = CameraModel(600.0, 610.0, 330.0, 235.0, 0.0, (-0.1, 0.05, 0.001, -0.001, 0.0))
    summary = write_chessboard_dataset(
        tmp_path, frames=2, seed=1, camera=camera, pattern=(7, 5), square_mm=30.0
    )
    records = [json.loads(line) for line in summary.labels.read_text(encoding="utf-8").splitlines()]
    assert [r["image"] for r in records] == [f"chessboard_{i:04d}.png" for i in range(2)]
    for r in records:
        assert r["pattern"] == "7x5" and r["square_mm"] == 30.0
        cam = CameraModel.from_dict(r["camera"])
        assert cam == camera
        # the label alone reproduces the corners, with OpenCV's projection
        obj = np.array([[c * 0.03, row * 0.03, 0.0] for row in range(5) for c in range(7)])
        pose = r["board_pose"]
        rvec, tvec = np.array(pose["rvec"]), np.array(pose["tvec_m"])
        uv, _ = cv2.projectPoints(obj, rvec, tvec, cam.K, cam.dist_coeffs)
        assert np.allclose(uv.reshape(-1, 2), r["corners_px"], atol=1e-6)
        image = cv2.imread(str(tmp_path / r["image"]), cv2.IMREAD_UNCHANGED)
        assert image.shape == (480, 640) and image.dtype == np.uint8
        # and its seed regenerates the image
        assert np.array_equal(image, chessboard_view(r["seed"], camera, (7, 5), 30.0).image)


def test_dataset_replaces_an_earlier_run(tmp_path):
    write_chessboard_dataset(tmp_path, frames=2, seed=0)
    write_chessboard_dataset(tmp_path, frames=1, seed=0)
    assert sorted(p.name for p in tmp_path.glob("*.png")) == ["chessboard_0000.png"]


def test_dataset_frames_must_be_positive(tmp_path):
    with pytest.raises(UsageError, match="frames = 0"):
        write_chessboard_dataset(tmp_path, frames=0, seed=0)


def test_dataset_seed_must_be_non_negative(tmp_path):
    with pytest.raises(UsageError, match="seed = -1"):
        write_chessboard_dataset(tmp_path, frames=1, seed=-1)


def test_dataset_unwritable_destination(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    with pytest.raises(DatasetWriteError, match="file/out: cannot create the folder"):
        write_chessboard_dataset(blocker / "out", frames=1, seed=0)


def test_dataset_image_that_cannot_be_written(tmp_path, monkeypatch):
    monkeypatch.setattr(cv2, "imencode", lambda *a, **k: (False, None))
    with pytest.raises(DatasetWriteError, match="OpenCV could not encode"):
        write_chessboard_dataset(tmp_path, frames=1, seed=0)


# --- bad input ----------------------------------------------------------------------------


def test_pattern_not_a_pair():
    with pytest.raises(UsageError, match="give \\(cols, rows\\) inner corners"):
        board_points("9x6", 25.0)


def test_pattern_too_small():
    with pytest.raises(UsageError, match="at least 2 x 2"):
        board_points((1, 6), 25.0)


def test_square_must_be_positive():
    with pytest.raises(UsageError, match="square_mm = 0"):
        board_points((9, 6), 0.0)


def test_board_too_large_for_any_pose():
    with pytest.raises(UsageError, match="no pose in 500 tries"):
        random_board_pose(THESIS_CAMERA, np.random.default_rng(0), square_mm=200.0)


def test_supersample_at_least_one():
    with pytest.raises(UsageError, match="supersample = 0"):
        render_chessboard(THESIS_CAMERA, FRONTAL, supersample=0)


def test_noise_needs_an_rng():
    with pytest.raises(UsageError, match="needs an rng"):
        render_chessboard(THESIS_CAMERA, FRONTAL, imaging=Imaging(noise_sigma=2.0))
