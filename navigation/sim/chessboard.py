"""Chessboards photographed by a simulated camera, with exact ground truth, for calibration.

A board of ``pattern = (cols, rows)`` inner corners (OpenCV's ``patternSize``) has
``(cols + 1) x (rows + 1)`` squares of ``square_mm`` on a sheet with a white margin one square wide.
Board frame: origin at the first inner corner, x along a row of corners, y down the columns, z
into the board (away from a camera that faces it); inner corner ``r * cols + c`` sits at
``(c, r, 0) * square``, OpenCV's corner order. A :class:`BoardPose` maps board points into the
camera frame (OpenCV's: x right, y down, z forward), ``p_cam = R(rvec) p_board + tvec``, metres.

The rendering is exact: for every output pixel, ``CameraModel.distort_maps`` gives where it
samples the ideal (distortion-free) image; near an edge the pixel's footprint there is sampled
``supersample x supersample`` times (by the local Jacobian of the map), every sample's ray is
intersected with the board plane and the board's reflectance looked up analytically, and the
samples are averaged (box-filter antialiasing). So the true corners are the camera model's
projections of the board points, to the accuracy of the box filter (1 / supersample^2 px along a
pixel row), and the lens distortion is the model's. Then what a camera adds: uneven lighting (a
gradient and a vignette), a mild Gaussian blur of the optics, Gaussian sensor noise, rounding to
``uint8``.

:func:`random_board_pose` draws poses as a person calibrating would hold the board: 0.4-1.2 m
away, tilted up to 45 deg in any direction, turned in its plane by up to 20 deg, anywhere in the
picture as long as the whole sheet stays in view. The first corner stays the one nearest the
image's top left, as OpenCV's detector (and :func:`vision.calibration.detect_corners`) orders
them.

Data sets of such views (PNGs plus ``labels.jsonl``): :mod:`navigation.sim.datasets.chessboard`.
"""

import math
from dataclasses import dataclass

import cv2
import numpy as np

from navigation.errors import UsageError
from vision.camera import THESIS_CAMERA, CameraModel

__all__ = [
    "BoardPose",
    "ChessboardView",
    "Imaging",
    "board_points",
    "check_pattern",
    "chessboard_view",
    "random_board_pose",
    "render_chessboard",
]

_BLACK = 0.06  # reflectance of the printed squares
_WHITE = 0.86  # and of the paper
_IN_VIEW_MARGIN_PX = 8.0  # the sheet's outline stays this far inside the image
_POSE_ATTEMPTS = 500


@dataclass(frozen=True, eq=False)
class BoardPose:
    """Pose of the board frame in the camera frame: ``p_cam = R(rvec) p_board + tvec_m``.

    Attributes:
        rvec: Rodrigues rotation vector, shape (3,), radians.
        tvec_m: translation, shape (3,), metres (the first inner corner in the camera frame).
    """

    rvec: np.ndarray
    tvec_m: np.ndarray

    @property
    def rotation(self) -> np.ndarray:
        """The 3 x 3 rotation matrix."""
        return cv2.Rodrigues(np.asarray(self.rvec, dtype=np.float64).reshape(3, 1))[0]

    @classmethod
    def from_rt(cls, R: np.ndarray, t: np.ndarray) -> "BoardPose":
        rvec = cv2.Rodrigues(np.asarray(R, dtype=np.float64))[0].ravel()
        return cls(rvec, np.asarray(t, dtype=np.float64).reshape(3).copy())

    def to_camera(self, points_board: np.ndarray) -> np.ndarray:
        """Board points (N, 3) -> camera frame (N, 3), metres."""
        points = np.asarray(points_board, dtype=np.float64).reshape(-1, 3)
        return points @ self.rotation.T + self.tvec_m


@dataclass(frozen=True)
class Imaging:
    """What the simulated camera adds to the exact picture.

    Attributes:
        exposure: grey level of white paper under the mean light (0-255).
        gradient: relative change of the light from the image centre to an edge, (gx, gy).
        vignette: fraction of the light lost in the image corners.
        blur_sigma_px: sigma of the optics' Gaussian blur (0: none).
        noise_sigma: standard deviation of the sensor noise in grey levels (0: none).
        background: grey level of the wall behind the board (0-255).
    """

    exposure: float = 215.0
    gradient: tuple[float, float] = (0.0, 0.0)
    vignette: float = 0.0
    blur_sigma_px: float = 0.0
    noise_sigma: float = 0.0
    background: float = 110.0

    @classmethod
    def exact(cls) -> "Imaging":
        """Flat light, no blur, no noise: only the antialiased geometry (and uint8 rounding)."""
        return cls()

    @classmethod
    def random(cls, rng: np.random.Generator) -> "Imaging":
        """Mild, realistic conditions: a room light, a decent lens, a quiet sensor."""
        angle = rng.uniform(0.0, 2.0 * math.pi)
        strength = rng.uniform(0.05, 0.25)
        return cls(
            exposure=float(rng.uniform(170.0, 235.0)),
            gradient=(strength * math.cos(angle), strength * math.sin(angle)),
            vignette=float(rng.uniform(0.1, 0.3)),
            blur_sigma_px=float(rng.uniform(0.5, 0.9)),
            noise_sigma=float(rng.uniform(1.0, 2.5)),
            background=float(rng.uniform(70.0, 150.0)),
        )


@dataclass(frozen=True, eq=False)
class ChessboardView:
    """A rendered view and its ground truth.

    Attributes:
        image: uint8 grey, (height_px, width_px).
        corners_px: true pixel positions of the inner corners in OpenCV's order, (cols * rows, 2).
        pose: the board's pose in the camera frame.
        pattern: (cols, rows) inner corners.
        square_mm: side of a square.
        imaging: the conditions it was rendered under.
    """

    image: np.ndarray
    corners_px: np.ndarray
    pose: BoardPose
    pattern: tuple[int, int]
    square_mm: float
    imaging: Imaging


def check_pattern(pattern: tuple[int, int], square_mm: float) -> tuple[int, int]:
    """``pattern`` as (cols, rows) ints, checked with the square size.

    Raises:
        UsageError: not a pair of whole numbers, fewer than 2 x 2 inner corners, or a square
            size that is not a positive finite number of millimetres.
    """
    try:
        cols, rows = (int(v) for v in pattern)
    except (TypeError, ValueError) as err:
        raise UsageError(
            f"pattern {pattern!r}: give (cols, rows) inner corners, e.g. (9, 6)"
        ) from err
    if cols < 2 or rows < 2:
        raise UsageError(f"pattern {cols}x{rows}: a board needs at least 2 x 2 inner corners")
    if not (square_mm > 0 and math.isfinite(square_mm)):
        raise UsageError(f"square_mm = {square_mm}: give the side of a square in mm, > 0")
    return cols, rows


def board_points(pattern: tuple[int, int], square_mm: float) -> np.ndarray:
    """Inner corners in the board frame, OpenCV's order, (cols * rows, 3) metres."""
    cols, rows = check_pattern(pattern, square_mm)
    r, c = np.divmod(np.arange(cols * rows), cols)
    return np.stack([c, r, np.zeros_like(c)], axis=1) * (square_mm / 1000.0)


def _sheet_outline(pattern: tuple[int, int], square_mm: float) -> np.ndarray:
    """The sheet's outline (squares plus a one-square margin), sampled densely, (N, 3) metres."""
    cols, rows = pattern
    s = square_mm / 1000.0
    x0, y0, x1, y1 = -2 * s, -2 * s, (cols + 1) * s, (rows + 1) * s
    t = np.linspace(0.0, 1.0, 24)
    edges = [
        np.stack([x0 + (x1 - x0) * t, np.full_like(t, y0)], 1),
        np.stack([np.full_like(t, x1), y0 + (y1 - y0) * t], 1),
        np.stack([x1 - (x1 - x0) * t, np.full_like(t, y1)], 1),
        np.stack([np.full_like(t, x0), y1 - (y1 - y0) * t], 1),
    ]
    xy = np.concatenate(edges)
    return np.concatenate([xy, np.zeros((len(xy), 1))], axis=1)


def random_board_pose(
    camera: CameraModel,
    rng: np.random.Generator,
    pattern: tuple[int, int] = (9, 6),
    square_mm: float = 25.0,
    *,
    distance_m: tuple[float, float] = (0.4, 1.2),
    max_tilt_deg: float = 45.0,
    max_roll_deg: float = 20.0,
) -> BoardPose:
    """A random pose that keeps the whole sheet (squares and margin) in the picture.

    The board's centre is ``distance_m`` (uniform) from the camera along the ray of a random
    pixel; the board is tilted by up to ``max_tilt_deg`` about a random axis in its plane and
    turned by up to ``max_roll_deg`` about its normal.

    Raises:
        UsageError: when no pose in ``_POSE_ATTEMPTS`` tries keeps the sheet in view (a board
            too large for the camera at these distances).
    """
    cols, rows = check_pattern(pattern, square_mm)
    s = square_mm / 1000.0
    centre_board = np.array([(cols - 1) * s / 2, (rows - 1) * s / 2, 0.0])
    outline = _sheet_outline((cols, rows), square_mm)
    w, h = camera.size
    m = _IN_VIEW_MARGIN_PX
    image_corners = np.array([[0.0, 0.0], [w - 1.0, 0.0], [0.0, h - 1.0], [w - 1.0, h - 1.0]])
    r_limit = np.linalg.norm(camera.unproject(image_corners)[:, :2], axis=1).max()
    for _ in range(_POSE_ATTEMPTS):
        distance = rng.uniform(*distance_m)
        tilt = math.radians(rng.uniform(0.0, max_tilt_deg))
        axis_angle = rng.uniform(0.0, 2.0 * math.pi)
        roll = math.radians(rng.uniform(-max_roll_deg, max_roll_deg))
        R_tilt = cv2.Rodrigues(tilt * np.array([math.cos(axis_angle), math.sin(axis_angle), 0.0]))[
            0
        ]
        R_roll = cv2.Rodrigues(np.array([0.0, 0.0, roll]))[0]
        R = R_tilt @ R_roll
        target = np.array([[rng.uniform(0.15 * w, 0.85 * w), rng.uniform(0.15 * h, 0.85 * h)]])
        ray = camera.unproject(target)[0]
        centre_cam = distance * ray / np.linalg.norm(ray)
        pose = BoardPose.from_rt(R, centre_cam - R @ centre_board)
        cam_pts = pose.to_camera(outline)
        if np.any(cam_pts[:, 2] < 0.05):
            continue
        # The sheet must be in the picture, and within the rays the picture covers: far outside
        # it the polynomial distortion model folds back and would show a board that is not there.
        uv = camera.project(cam_pts)
        radius = np.linalg.norm(cam_pts[:, :2] / cam_pts[:, 2:], axis=1)
        in_image = (
            (uv[:, 0] >= m) & (uv[:, 0] <= w - 1 - m) & (uv[:, 1] >= m) & (uv[:, 1] <= h - 1 - m)
        )
        if np.all(in_image) and np.all(radius <= r_limit):
            return pose
    raise UsageError(
        f"no pose in {_POSE_ATTEMPTS} tries keeps a {cols}x{rows} board of {square_mm} mm "
        f"squares in view at {distance_m} m; use a smaller board or larger distances"
    )


def _reflectance(X: np.ndarray, Y: np.ndarray, pattern: tuple[int, int], s: float) -> np.ndarray:
    """Reflectance of the sheet at board coordinates (metres); NaN off the sheet."""
    cols, rows = pattern
    i = np.floor(X / s).astype(np.int64) + 1  # square index, 0 .. cols
    j = np.floor(Y / s).astype(np.int64) + 1
    squares = (i >= 0) & (i <= cols) & (j >= 0) & (j <= rows)
    on_sheet = (i >= -1) & (i <= cols + 1) & (j >= -1) & (j <= rows + 1)  # a one-square margin
    out = np.where(on_sheet, _WHITE, np.nan)
    return np.where(squares & ((i + j) % 2 == 0), _BLACK, out)


def _radiance(
    xs: np.ndarray,
    ys: np.ndarray,
    H_inv: np.ndarray,
    pattern: tuple[int, int],
    s: float,
    background: float,
) -> np.ndarray:
    """What the ideal image shows at ideal pixels (xs, ys): the sheet, or the wall behind it."""
    bx = H_inv[0, 0] * xs + H_inv[0, 1] * ys + H_inv[0, 2]
    by = H_inv[1, 0] * xs + H_inv[1, 1] * ys + H_inv[1, 2]
    bw = H_inv[2, 0] * xs + H_inv[2, 1] * ys + H_inv[2, 2]
    front = bw > 1e-12  # the ray meets the board's plane in front of the camera
    safe_w = np.where(front, bw, 1.0)
    refl = _reflectance(bx / safe_w, by / safe_w, pattern, s)
    return np.where(front & ~np.isnan(refl), refl, background)


def _sample_offsets(supersample: int) -> tuple[np.ndarray, np.ndarray]:
    """Sub-pixel offsets (in pixels, centred) of the S * S samples of a pixel.

    One sample in every cell of an S x S grid, placed so that the samples also have S * S
    different x and different y offsets (a multi-jittered pattern without the jitter): an edge
    along a pixel row or column is resolved to 1 / S^2 of a pixel, not the 1 / S of a plain grid.
    """
    i, j = (a.ravel() for a in np.meshgrid(np.arange(supersample), np.arange(supersample)))
    ou = (i + (j + 0.5) / supersample) / supersample - 0.5
    ov = (j + (i + 0.5) / supersample) / supersample - 0.5
    return ou, ov


def _render_radiance(
    camera: CameraModel,
    H_inv: np.ndarray,
    pattern: tuple[int, int],
    s: float,
    background: float,
    supersample: int,
) -> np.ndarray:
    """The lens's image of the scene, box-filtered over every pixel, (H, W) float.

    Each pixel is first sampled at its centre; where that differs from a neighbour's (an edge
    of a square, of the sheet or of the board's plane is near), its footprint in the ideal image
    (the distort map and its local Jacobian) is sampled ``supersample`` ** 2 times and averaged.
    A pixel whose 3 x 3 neighbourhood agrees is uniform as long as the squares are wider than
    about 2 px, so this is the same as sampling every pixel, at a tenth of the cost.
    """
    mx, my = (m.astype(np.float64) for m in camera.distort_maps())
    image = _radiance(mx, my, H_inv, pattern, s, background)
    if supersample == 1:
        return image
    kernel = np.ones((3, 3), np.uint8)
    near_edge = cv2.dilate(image, kernel) != cv2.erode(image, kernel)
    at = np.nonzero(near_edge)
    ou, ov = _sample_offsets(supersample)
    dxu, dxv = np.gradient(mx, axis=1)[at], np.gradient(mx, axis=0)[at]
    dyu, dyv = np.gradient(my, axis=1)[at], np.gradient(my, axis=0)[at]
    xs = mx[at][:, None] + dxu[:, None] * ou + dxv[:, None] * ov
    ys = my[at][:, None] + dyu[:, None] * ou + dyv[:, None] * ov
    image[at] = _radiance(xs, ys, H_inv, pattern, s, background).mean(axis=1)
    return image


def _lighting(camera: CameraModel, imaging: Imaging) -> np.ndarray:
    w, h = camera.size
    v, u = np.mgrid[0:h, 0:w].astype(np.float64)
    nx, ny = (u - (w - 1) / 2) / (w / 2), (v - (h - 1) / 2) / (h / 2)
    gx, gy = imaging.gradient
    light = (1.0 + gx * nx + gy * ny) * (1.0 - imaging.vignette * (nx * nx + ny * ny) / 2.0)
    return imaging.exposure / _WHITE * light


def render_chessboard(
    camera: CameraModel,
    pose: BoardPose,
    pattern: tuple[int, int] = (9, 6),
    square_mm: float = 25.0,
    imaging: Imaging | None = None,
    rng: np.random.Generator | None = None,
    *,
    supersample: int = 8,
) -> ChessboardView:
    """Photograph a chessboard at ``pose`` with ``camera`` (its intrinsics and lens distortion).

    Args:
        camera: the camera model; the image has its size.
        pose: the board's pose in the camera frame.
        pattern: (cols, rows) inner corners.
        square_mm: side of a square.
        imaging: lighting, blur and noise (default: :meth:`Imaging.exact`).
        rng: source of the sensor noise (needed when ``imaging.noise_sigma > 0``).
        supersample: samples per pixel along each axis for antialiasing.

    Returns:
        The view: uint8 grey image (H, W) and the true corners in OpenCV's order.

    Raises:
        UsageError: for a bad pattern, square size or supersampling factor, or noise without rng.
    """
    cols, rows = check_pattern(pattern, square_mm)
    if supersample < 1:
        raise UsageError(f"supersample = {supersample}: use at least 1 sample per pixel")
    imaging = imaging or Imaging.exact()
    if imaging.noise_sigma > 0 and rng is None:
        raise UsageError("imaging.noise_sigma > 0 needs an rng (np.random.default_rng(seed))")
    s = square_mm / 1000.0
    R, t = pose.rotation, np.asarray(pose.tvec_m, dtype=np.float64)
    # Ideal pixels (x, y, 1) ~ H (X, Y, 1) for board points; the third coordinate of
    # H^-1 (x, y, 1) is 1 / depth, positive for points in front of the camera.
    ideal_K = camera.without_distortion().K
    H_inv = np.linalg.inv(ideal_K @ np.column_stack([R[:, 0], R[:, 1], t]))
    background = imaging.background / imaging.exposure * _WHITE
    radiance = _render_radiance(camera, H_inv, (cols, rows), s, background, supersample)
    image = radiance * _lighting(camera, imaging)
    if imaging.blur_sigma_px > 0:
        image = cv2.GaussianBlur(image, (0, 0), imaging.blur_sigma_px)
    if imaging.noise_sigma > 0:
        image = image + rng.normal(0.0, imaging.noise_sigma, image.shape)
    grey = np.clip(np.rint(image), 0, 255).astype(np.uint8)
    corners = camera.project(pose.to_camera(board_points((cols, rows), square_mm)))
    return ChessboardView(grey, corners, pose, (cols, rows), float(square_mm), imaging)


def chessboard_view(
    seed: int,
    camera: CameraModel = THESIS_CAMERA,
    pattern: tuple[int, int] = (9, 6),
    square_mm: float = 25.0,
) -> ChessboardView:
    """One view at a random pose under random mild conditions; the same seed, the same view."""
    rng = np.random.default_rng(seed)
    pose = random_board_pose(camera, rng, pattern, square_mm)
    return render_chessboard(camera, pose, pattern, square_mm, Imaging.random(rng), rng)
