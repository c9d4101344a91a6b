"""Frames and the camera mount: map <-> robot (base_link) <-> camera, as 4 x 4 transforms.

Frames (REP-103): ``map`` with x along the corridor, y left, z up; ``base_link`` with x
forward, y left, z up, on the floor under the robot's centre; the camera's optical frame is
OpenCV's (x right, y down, z forward). ``T_a_b`` is the pose of frame b in frame a: it maps
points from b to a (``p_a = T_a_b @ p_b``).

The mount uses the thesis's elementary rotations (eq. 2.1-2.3) and eq. 2.5-2.6: the camera sits
at (x, y, z) in base_link and is turned from looking straight forward by
R = R_z(yaw) R_y(pitch) R_x(roll), the roll-pitch-yaw order of REP-103 and URDF: yaw about the
robot's vertical, then pitch about the camera's own left axis (positive tips it down), then roll
about its viewing axis. The thesis composes them the other way round (eq. 2.4,
R_x R_y R_z), which pitches about the robot's y even when the camera is yawed; for a camera
that looks forward the two agree to first order.
"""

import math
from dataclasses import dataclass

import numpy as np

__all__ = [
    "OPTICAL_FROM_BODY",
    "CameraMount",
    "T_map_base",
    "apply",
    "invert",
    "rot_x",
    "rot_y",
    "rot_z",
]

# A camera "body" frame (x forward, y left, z up) seen from the optical frame: x_opt = -y,
# y_opt = -z, z_opt = x.
OPTICAL_FROM_BODY = np.array([[0.0, -1.0, 0.0], [0.0, 0.0, -1.0], [1.0, 0.0, 0.0]])


def rot_x(a: float) -> np.ndarray:
    """Rotation about x by a radians (eq. 2.1).

    Args:
        a: the angle, rad, counter-clockwise seen from the axis's positive end.

    Returns:
        (3, 3) float64.
    """
    c, s = math.cos(a), math.sin(a)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def rot_y(a: float) -> np.ndarray:
    """Rotation about y by a radians (eq. 2.2).

    Args:
        a: the angle, rad, counter-clockwise seen from the axis's positive end.

    Returns:
        (3, 3) float64.
    """
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def rot_z(a: float) -> np.ndarray:
    """Rotation about z by a radians (eq. 2.3).

    Args:
        a: the angle, rad, counter-clockwise seen from the axis's positive end.

    Returns:
        (3, 3) float64.
    """
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _se3(R: np.ndarray, t) -> np.ndarray:
    """The 4 x 4 rigid transform of a rotation R (3, 3) and a translation t (3,)."""
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = t
    return T


def invert(T: np.ndarray) -> np.ndarray:
    """Inverse of a rigid transform: T_b_a from T_a_b.

    Args:
        T: (4, 4) rigid transform.

    Returns:
        (4, 4) float64.
    """
    R, t = T[:3, :3], T[:3, 3]
    return _se3(R.T, -R.T @ t)


def apply(T: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Transform points by a rigid transform: p_a = T_a_b p_b.

    Args:
        T: (4, 4) rigid transform T_a_b.
        points: (N, 3) points in frame b (or anything that reshapes to it), metres.

    Returns:
        (N, 3) float64 points in frame a.
    """
    p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    return p @ T[:3, :3].T + T[:3, 3]


def T_map_base(x_m: float, y_m: float, yaw_rad: float) -> np.ndarray:
    """Pose of the robot (base_link) in the map from its planar pose.

    Args:
        x_m, y_m: the robot's position in the map, m.
        yaw_rad: its heading, counter-clockwise from the map's x axis, rad.

    Returns:
        (4, 4) float64 T_map_base.
    """
    return _se3(rot_z(yaw_rad), (x_m, y_m, 0.0))


@dataclass(frozen=True)
class CameraMount:
    """Where the camera sits on the robot: metres and radians in base_link.

    The default is DESIGN.md's: on the centre line, 1.2 m above the floor, level, forward.

    Attributes:
        x_m, y_m, z_m: the camera's position in base_link (forward, left, up), m.
        roll_rad, pitch_rad, yaw_rad: its turn from looking straight forward, R_z(yaw)
            R_y(pitch) R_x(roll); pitch positive tips it down.
    """

    x_m: float = 0.0
    y_m: float = 0.0
    z_m: float = 1.2
    roll_rad: float = 0.0
    pitch_rad: float = 0.0
    yaw_rad: float = 0.0

    @property
    def rotation(self) -> np.ndarray:
        """The camera body frame's axes in base_link: R_z(yaw) R_y(pitch) R_x(roll)."""
        return rot_z(self.yaw_rad) @ rot_y(self.pitch_rad) @ rot_x(self.roll_rad)

    def T_base_cam(self) -> np.ndarray:
        """Pose of the camera's optical frame in base_link (eq. 2.6 with the optical axes)."""
        return _se3(self.rotation @ OPTICAL_FROM_BODY.T, (self.x_m, self.y_m, self.z_m))

    def T_map_cam(self, x_m: float, y_m: float, yaw_rad: float) -> np.ndarray:
        """Pose of the camera's optical frame in the map for a robot pose.

        Args:
            x_m, y_m, yaw_rad: the robot's planar pose in the map (m, m, rad).

        Returns:
            (4, 4) float64 T_map_cam.
        """
        return T_map_base(x_m, y_m, yaw_rad) @ self.T_base_cam()

    def map_to_camera(self, points_map: np.ndarray, x_m: float, y_m: float, yaw_rad: float):
        """Points in the map to the camera's optical frame, for a robot pose.

        Args:
            points_map: (N, 3) points in the map, m.
            x_m, y_m, yaw_rad: the robot's planar pose in the map (m, m, rad).

        Returns:
            (N, 3) float64 points in the optical frame (x right, y down, z forward), m.
        """
        return apply(invert(self.T_map_cam(x_m, y_m, yaw_rad)), points_map)
