"""Tests of vision.mount: rotations (eq. 2.1-2.4), rigid transforms, and what the camera sees.

References: OpenCV's Rodrigues formula for the rotations, and camera-frame coordinates of map
points worked out by hand for the DESIGN.md mount (on the centre line, 1.2 m up, level).
"""

import math

import cv2
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from vision.camera import THESIS_CAMERA
from vision.mount import (
    OPTICAL_FROM_BODY,
    CameraMount,
    T_map_base,
    apply,
    invert,
    rot_x,
    rot_y,
    rot_z,
)

IDEAL = THESIS_CAMERA.without_distortion()
CX, CY = THESIS_CAMERA.cx, THESIS_CAMERA.cy
finite = {"allow_nan": False, "allow_infinity": False}
angles = st.floats(-math.pi, math.pi, **finite)
coords = st.floats(-10.0, 10.0, **finite)
poses = st.tuples(st.floats(0.0, 6.0, **finite), st.floats(-1.25, 1.25, **finite), angles)
mounts = st.builds(
    CameraMount,
    x_m=st.floats(-0.3, 0.3, **finite),
    y_m=st.floats(-0.3, 0.3, **finite),
    z_m=st.floats(0.2, 2.0, **finite),
    roll_rad=angles,
    pitch_rad=st.floats(-1.5, 1.5, **finite),
    yaw_rad=angles,
)


def assert_rotation(R: np.ndarray) -> None:
    np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-12)
    assert np.linalg.det(R) == pytest.approx(1.0, abs=1e-12)


def rodrigues(axis, angle) -> np.ndarray:
    R, _ = cv2.Rodrigues(np.asarray(axis, dtype=np.float64) * angle)
    return R


# --- rotations and transforms -----------------------------------------------------------------


@settings(max_examples=100, deadline=None)
@given(a=angles)
def test_axis_rotations_are_rodrigues_rotations(a):
    np.testing.assert_allclose(rot_x(a), rodrigues([1, 0, 0], a), atol=1e-12)
    np.testing.assert_allclose(rot_y(a), rodrigues([0, 1, 0], a), atol=1e-12)
    np.testing.assert_allclose(rot_z(a), rodrigues([0, 0, 1], a), atol=1e-12)


@settings(max_examples=100, deadline=None)
@given(mount=mounts)
def test_rotations_are_orthonormal_with_determinant_one(mount):
    for R in (rot_x(mount.roll_rad), rot_y(mount.pitch_rad), rot_z(mount.yaw_rad)):
        assert_rotation(R)
    assert_rotation(mount.rotation)
    assert_rotation(mount.T_base_cam()[:3, :3])
    np.testing.assert_array_equal(mount.T_base_cam()[3], [0, 0, 0, 1])


def test_rotation_is_roll_pitch_yaw_of_rep_103():
    # R = R_z(yaw) R_y(pitch) R_x(roll) (eq. 2.1-2.3 composed in REP-103's order), written
    # out for roll 0.1, pitch 0.2, yaw 0.3 rad.
    a, b, g = 0.1, 0.2, 0.3
    ca, sa, cb, sb, cg, sg = (
        math.cos(a),
        math.sin(a),
        math.cos(b),
        math.sin(b),
        math.cos(g),
        math.sin(g),
    )
    expected = np.array(
        [
            [cg * cb, cg * sb * sa - sg * ca, cg * sb * ca + sg * sa],
            [sg * cb, sg * sb * sa + cg * ca, sg * sb * ca - cg * sa],
            [-sb, cb * sa, cb * ca],
        ]
    )
    got = CameraMount(roll_rad=a, pitch_rad=b, yaw_rad=g).rotation
    np.testing.assert_allclose(got, expected, atol=1e-15)


def test_pitch_tips_the_camera_down_whatever_its_yaw():
    # looking left (yaw 90 deg) and tipped down 30 deg: the optical axis in base_link
    mount = CameraMount(yaw_rad=math.pi / 2, pitch_rad=math.radians(30))
    axis = mount.T_base_cam()[:3, 2]
    np.testing.assert_allclose(axis, [0.0, math.cos(math.radians(30)), -0.5], atol=1e-12)


def test_optical_from_body_maps_forward_left_up_to_z_minus_x_minus_y():
    np.testing.assert_array_equal(OPTICAL_FROM_BODY @ [1, 0, 0], [0, 0, 1])  # forward: +z
    np.testing.assert_array_equal(OPTICAL_FROM_BODY @ [0, 1, 0], [-1, 0, 0])  # left: -x
    np.testing.assert_array_equal(OPTICAL_FROM_BODY @ [0, 0, 1], [0, -1, 0])  # up: -y
    assert_rotation(OPTICAL_FROM_BODY)


@settings(max_examples=100, deadline=None)
@given(mount=mounts, pose=poses)
def test_invert_undoes_a_transform(mount, pose):
    T = mount.T_map_cam(*pose)
    np.testing.assert_allclose(invert(T) @ T, np.eye(4), atol=1e-12)
    np.testing.assert_allclose(T @ invert(T), np.eye(4), atol=1e-12)


@settings(max_examples=100, deadline=None)
@given(pose=poses, p=st.tuples(coords, coords, coords))
def test_t_map_base_places_the_robot(pose, p):
    x, y, yaw = pose
    got = apply(T_map_base(x, y, yaw), np.array(p))[0]
    c, s = math.cos(yaw), math.sin(yaw)
    expected = [x + c * p[0] - s * p[1], y + s * p[0] + c * p[1], p[2]]
    np.testing.assert_allclose(got, expected, atol=1e-12)


def test_apply_takes_one_point_or_many():
    T = T_map_base(1.0, 2.0, 0.0)
    np.testing.assert_array_equal(apply(T, [0.0, 0.0, 0.0]), [[1.0, 2.0, 0.0]])
    assert apply(T, np.zeros((7, 3))).shape == (7, 3)


# --- what the default camera sees -------------------------------------------------------------


def ahead_of(pose, forward_m, left_m, height_m) -> np.ndarray:
    """The map point forward_m ahead and left_m to the left of a robot pose, height_m up."""
    x, y, yaw = pose
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([[x + c * forward_m - s * left_m, y + s * forward_m + c * left_m, height_m]])


@settings(max_examples=100, deadline=None)
@given(pose=poses, d=st.floats(0.5, 20.0, **finite))
def test_a_point_straight_ahead_at_camera_height_is_on_the_optical_axis(pose, d):
    cam = CameraMount().map_to_camera(ahead_of(pose, d, 0.0, 1.2), *pose)
    np.testing.assert_allclose(cam, [[0.0, 0.0, d]], atol=1e-9)
    np.testing.assert_allclose(THESIS_CAMERA.project(cam), [[CX, CY]], atol=1e-6)


@settings(max_examples=100, deadline=None)
@given(pose=poses, d=st.floats(0.5, 20.0, **finite), left=st.floats(0.05, 0.4, **finite))
def test_a_point_to_the_left_appears_left_of_the_principal_point(pose, d, left):
    cam = CameraMount().map_to_camera(ahead_of(pose, d, left, 1.2), *pose)
    np.testing.assert_allclose(cam, [[-left, 0.0, d]], atol=1e-9)
    assert THESIS_CAMERA.project(cam)[0, 0] < CX
    u, v = IDEAL.project(cam)[0]
    assert u == pytest.approx(CX - THESIS_CAMERA.fx * left / d, abs=1e-6)
    assert v == pytest.approx(CY, abs=1e-6)


@settings(max_examples=100, deadline=None)
@given(pose=poses, d=st.floats(1.5, 20.0, **finite))
def test_a_floor_point_appears_below_the_principal_point(pose, d):
    cam = CameraMount().map_to_camera(ahead_of(pose, d, 0.0, 0.0), *pose)
    np.testing.assert_allclose(cam, [[0.0, 1.2, d]], atol=1e-9)
    v = IDEAL.project(cam)[0, 1]
    assert v == pytest.approx(CY + THESIS_CAMERA.fy * 1.2 / d, abs=1e-6)
    assert v > CY


@pytest.mark.parametrize("pitch_deg", [5.0, 10.0, 20.0])
def test_positive_pitch_tips_the_camera_down_and_moves_the_horizon_up(pitch_deg):
    pitch = math.radians(pitch_deg)
    mount = CameraMount(pitch_rad=pitch)
    pose = (1.0, 0.2, 0.3)
    horizon = mount.map_to_camera(ahead_of(pose, 1e6, 0.0, 1.2), *pose)
    u, v = IDEAL.project(horizon)[0]
    assert u == pytest.approx(CX, abs=1e-6)
    assert v == pytest.approx(CY - THESIS_CAMERA.fy * math.tan(pitch), abs=1e-3)
    assert v < CY
    # The optical axis meets the floor 1.2 m / tan(pitch) ahead.
    floor = mount.map_to_camera(ahead_of(pose, 1.2 / math.tan(pitch), 0.0, 0.0), *pose)
    np.testing.assert_allclose(IDEAL.project(floor), [[CX, CY]], atol=1e-6)


@pytest.mark.parametrize("yaw_deg", [10.0, -25.0])
def test_mount_yaw_to_the_left_moves_what_is_ahead_to_the_right(yaw_deg):
    yaw = math.radians(yaw_deg)
    pose = (2.0, -0.5, 0.0)
    cam = CameraMount(yaw_rad=yaw).map_to_camera(ahead_of(pose, 3.0, 0.0, 1.2), *pose)
    u, v = IDEAL.project(cam)[0]
    assert u == pytest.approx(CX + THESIS_CAMERA.fx * math.tan(yaw), abs=1e-6)
    assert v == pytest.approx(CY, abs=1e-6)


def test_mount_roll_turns_the_image():
    # Roll r about the forward axis: a point ahead and to the left, at camera height, has body
    # coordinates R_x(r)^T (d, s, 0) = (d, s cos r, -s sin r), optical (-s cos r, s sin r, d).
    r, d, s = math.radians(15.0), 3.0, 0.4
    cam = CameraMount(roll_rad=r).map_to_camera(ahead_of((0.0, 0.0, 0.0), d, s, 1.2), 0, 0, 0)
    np.testing.assert_allclose(cam, [[-s * math.cos(r), s * math.sin(r), d]], atol=1e-12)


def test_mount_offsets_move_the_camera_on_the_robot():
    mount = CameraMount(x_m=0.25, y_m=0.1, z_m=1.0)
    pose = (1.0, 0.0, math.pi / 2)  # facing +y of the map
    T = mount.T_map_cam(*pose)
    np.testing.assert_allclose(T[:3, 3], [1.0 - 0.1, 0.25, 1.0], atol=1e-12)
    np.testing.assert_allclose(T[:3, 2], [0.0, 1.0, 0.0], atol=1e-12)  # optical axis along +y
    np.testing.assert_allclose(T[:3, 0], [1.0, 0.0, 0.0], atol=1e-12)  # image x: robot's right
    np.testing.assert_allclose(T[:3, 1], [0.0, 0.0, -1.0], atol=1e-12)  # image y: down
    cam = mount.map_to_camera(np.array([[0.9, 3.25, 1.0]]), *pose)
    np.testing.assert_allclose(cam, [[0.0, 0.0, 3.0]], atol=1e-12)


@settings(max_examples=100, deadline=None)
@given(mount=mounts, pose=poses, p=st.tuples(coords, coords, coords))
def test_the_robots_yaw_rotates_what_it_sees(mount, pose, p):
    # Seen from a robot at (x, y, yaw), a map point p is where the point R_z(-yaw) (p - (x, y, 0))
    # is seen from a robot at the origin facing +x.
    x, y, yaw = pose
    c, s = math.cos(yaw), math.sin(yaw)
    dx, dy = p[0] - x, p[1] - y
    in_robot = np.array([[c * dx + s * dy, -s * dx + c * dy, p[2]]])
    np.testing.assert_allclose(
        mount.map_to_camera(np.array([p]), x, y, yaw),
        mount.map_to_camera(in_robot, 0.0, 0.0, 0.0),
        atol=1e-9,
    )


def test_turning_the_robot_left_moves_a_fixed_point_right_in_the_image():
    mount = CameraMount()
    target = np.array([[4.0, 0.0, 1.2]])
    u0 = IDEAL.project(mount.map_to_camera(target, 0.6, 0.0, 0.0))[0, 0]
    u1 = IDEAL.project(mount.map_to_camera(target, 0.6, 0.0, math.radians(10)))[0, 0]
    assert u0 == pytest.approx(CX, abs=1e-9)
    assert u1 == pytest.approx(CX + THESIS_CAMERA.fx * math.tan(math.radians(10)), abs=1e-6)
