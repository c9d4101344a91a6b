"""The pinhole camera with the 5-coefficient radial/tangential distortion model.

Points in the camera frame are OpenCV's (x right, y down, z forward), in metres; pixels are
(x, y) = (column, row). A point (X, Y, Z) maps to the normalised image point (x, y) = (X/Z, Y/Z),
is distorted (Brown-Conrady, OpenCV's and Bouguet's model, r^2 = x^2 + y^2)::

    x_d = x (1 + k1 r^2 + k2 r^4 + k3 r^6) + 2 p1 x y + p2 (r^2 + 2 x^2)
    y_d = y (1 + k1 r^2 + k2 r^4 + k3 r^6) + p1 (r^2 + 2 y^2) + 2 p2 x y

and lands on the pixel u = fx (x_d + skew y_d) + cx, v = fy y_d + cy (Bouguet's skew alpha_c;
OpenCV's K[0, 1] is fx * skew).

The default model is the thesis's calibrated camera (Table 5.1).
"""

import json
from dataclasses import asdict, dataclass
from functools import lru_cache
from pathlib import Path

import cv2
import numpy as np

from vision._validate import number, whole_px
from vision.errors import CameraModelError, ImageError

__all__ = ["THESIS_CAMERA", "CameraModel"]

_DIST_NAMES = ("k1", "k2", "p1", "p2", "k3")


@dataclass(frozen=True)
class CameraModel:
    """Intrinsics, distortion and image size of a camera.

    Attributes:
        fx, fy: focal lengths, px.
        cx, cy: principal point, px.
        skew: Bouguet's skew coefficient alpha_c (0: square pixel axes).
        dist: (k1, k2, p1, p2, k3).
        width_px, height_px: image size.
    """

    fx: float
    fy: float
    cx: float
    cy: float
    skew: float = 0.0
    dist: tuple[float, float, float, float, float] = (0.0, 0.0, 0.0, 0.0, 0.0)
    width_px: int = 640
    height_px: int = 480

    def __post_init__(self) -> None:
        for name in ("fx", "fy", "cx", "cy", "skew"):
            number(getattr(self, name), name, CameraModelError)
        for name in ("width_px", "height_px"):
            whole_px(getattr(self, name), name, CameraModelError)
        try:
            dist = tuple(float(v) for v in self.dist)
        except (TypeError, ValueError) as err:
            raise CameraModelError(f"dist = {self.dist!r} must be 5 numbers") from err
        object.__setattr__(self, "dist", dist)  # a tuple of floats, whatever came in
        if not (self.fx > 0 and self.fy > 0):
            raise CameraModelError(f"focal lengths fx = {self.fx}, fy = {self.fy} must be > 0")
        if len(self.dist) != 5:
            raise CameraModelError(
                f"dist has {len(self.dist)} coefficients; give 5: k1, k2, p1, p2, k3"
            )
        if self.width_px < 1 or self.height_px < 1:
            raise CameraModelError(f"image size {self.width_px} x {self.height_px} is empty")
        values = (self.fx, self.fy, self.cx, self.cy, self.skew, *self.dist)
        if not all(np.isfinite(values)):
            raise CameraModelError(f"camera parameters {values} must be finite numbers")

    # --- matrices ------------------------------------------------------------------------

    @property
    def K(self) -> np.ndarray:
        """The 3 x 3 intrinsic matrix (OpenCV layout, K[0, 1] = fx * skew)."""
        return np.array(
            [[self.fx, self.fx * self.skew, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]]
        )

    @property
    def dist_coeffs(self) -> np.ndarray:
        """Distortion coefficients in OpenCV's order (k1, k2, p1, p2, k3), shape (5,)."""
        return np.array(self.dist, dtype=np.float64)

    @property
    def size(self) -> tuple[int, int]:
        """(width, height) in pixels, OpenCV's order."""
        return self.width_px, self.height_px

    def without_distortion(self) -> "CameraModel":
        """The same intrinsics and image size with no lens distortion (an ideal camera)."""
        return CameraModel(
            self.fx, self.fy, self.cx, self.cy, self.skew, (0.0,) * 5, self.width_px, self.height_px
        )

    # --- points --------------------------------------------------------------------------

    def distort_normalised(self, xy: np.ndarray) -> np.ndarray:
        """Apply the lens distortion to normalised image points (x, y) = (X/Z, Y/Z).

        Args:
            xy: (..., 2) normalised points, any array-like of floats.

        Returns:
            (..., 2) float64 distorted normalised points.
        """
        xy = np.asarray(xy, dtype=np.float64)
        k1, k2, p1, p2, k3 = self.dist
        x, y = xy[..., 0], xy[..., 1]
        r2 = x * x + y * y
        radial = 1 + r2 * (k1 + r2 * (k2 + r2 * k3))
        xd = x * radial + 2 * p1 * x * y + p2 * (r2 + 2 * x * x)
        yd = y * radial + p1 * (r2 + 2 * y * y) + 2 * p2 * x * y
        return np.stack([xd, yd], axis=-1)

    def normalised_to_pixels(self, xy_d: np.ndarray) -> np.ndarray:
        """Distorted normalised points to pixels: u = fx (x_d + skew y_d) + cx, v = fy y_d + cy.

        Args:
            xy_d: (..., 2) distorted normalised points.

        Returns:
            (..., 2) float64 pixels (x, y).
        """
        xy_d = np.asarray(xy_d, dtype=np.float64)
        u = self.fx * (xy_d[..., 0] + self.skew * xy_d[..., 1]) + self.cx
        v = self.fy * xy_d[..., 1] + self.cy
        return np.stack([u, v], axis=-1)

    def pixels_to_normalised(self, uv: np.ndarray) -> np.ndarray:
        """Pixels to distorted normalised points (the inverse of :meth:`normalised_to_pixels`).

        Args:
            uv: (..., 2) pixels (x, y).

        Returns:
            (..., 2) float64 distorted normalised points.
        """
        uv = np.asarray(uv, dtype=np.float64)
        y = (uv[..., 1] - self.cy) / self.fy
        x = (uv[..., 0] - self.cx) / self.fx - self.skew * y
        return np.stack([x, y], axis=-1)

    def project(self, points_cam: np.ndarray) -> np.ndarray:
        """Pixels of 3-D points in the camera frame.

        Args:
            points_cam: (N, 3) metres, camera frame; points need z > 0 to be in front.

        Returns:
            (N, 2) float pixels (x, y); NaN for points with z <= 0.
        """
        p = np.asarray(points_cam, dtype=np.float64).reshape(-1, 3)
        z = p[:, 2]
        front = z > 1e-9
        xy = np.full((len(p), 2), np.nan)
        xy[front] = p[front, :2] / z[front, None]
        return self.normalised_to_pixels(self.distort_normalised(xy))

    def undistort_normalised(self, xy_d: np.ndarray, iterations: int = 30) -> np.ndarray:
        """Invert the distortion of normalised points by fixed-point iteration.

        Args:
            xy_d: (..., 2) distorted normalised points.
            iterations: fixed-point steps; ten converge to far under 0.01 px for lenses like the
                thesis's.

        Returns:
            (..., 2) float64 undistorted normalised points.
        """
        xy_d = np.asarray(xy_d, dtype=np.float64)
        k1, k2, p1, p2, k3 = self.dist
        x, y = xy_d[..., 0].copy(), xy_d[..., 1].copy()
        for _ in range(iterations):
            r2 = x * x + y * y
            radial = 1 + r2 * (k1 + r2 * (k2 + r2 * k3))
            dx = 2 * p1 * x * y + p2 * (r2 + 2 * x * x)
            dy = p1 * (r2 + 2 * y * y) + 2 * p2 * x * y
            x = (xy_d[..., 0] - dx) / radial
            y = (xy_d[..., 1] - dy) / radial
        return np.stack([x, y], axis=-1)

    def unproject(self, uv: np.ndarray) -> np.ndarray:
        """Rays through pixels: undistorted, normalised, with z = 1.

        Args:
            uv: (..., 2) pixels (x, y) of the image as taken.

        Returns:
            (..., 3) float64 camera-frame directions (x, y, 1).
        """
        xy = self.undistort_normalised(self.pixels_to_normalised(uv))
        return np.concatenate([xy, np.ones((*xy.shape[:-1], 1))], axis=-1)

    def undistort_points(self, uv: np.ndarray) -> np.ndarray:
        """Pixels as an ideal (distortion-free) camera with the same K would see them.

        Args:
            uv: (..., 2) pixels of the image as taken.

        Returns:
            (..., 2) float64 ideal pixels.
        """
        return self.normalised_to_pixels(self.undistort_normalised(self.pixels_to_normalised(uv)))

    def distort_points(self, uv_ideal: np.ndarray) -> np.ndarray:
        """Ideal pixels to the pixels this lens puts them on (inverse of :meth:`undistort_points`).

        Args:
            uv_ideal: (..., 2) pixels of the ideal (undistorted) image.

        Returns:
            (..., 2) float64 pixels of the image as taken.
        """
        xy = self.pixels_to_normalised(uv_ideal)
        return self.normalised_to_pixels(self.distort_normalised(xy))

    # --- images --------------------------------------------------------------------------

    def undistort_image(self, image: np.ndarray) -> np.ndarray:
        """The image as an ideal camera with the same K would take it (maps cached per model).

        Args:
            image: (H, W) or (H, W, C) array of the model's size, any dtype cv2.remap takes.

        Returns:
            The undistorted image, same shape and dtype (bilinear sampling).

        Raises:
            ImageError: when the image size is not the model's.
        """
        if image.shape[0] != self.height_px or image.shape[1] != self.width_px:
            raise ImageError(
                f"image is {image.shape[1]} x {image.shape[0]} px, the camera model "
                f"{self.width_px} x {self.height_px}; use the model calibrated for this size"
            )
        map1, map2 = _undistort_maps(self)
        return cv2.remap(image, map1, map2, cv2.INTER_LINEAR)

    def distort_maps(self) -> tuple[np.ndarray, np.ndarray]:
        """Maps for cv2.remap that turn an ideal image into this lens's image.

        Returns:
            (map_x, map_y), read-only float32 (H, W) each, cached per model and shared by every
            caller: for every pixel of the distorted image, where to sample the ideal one.
        """
        return _distort_maps(self)

    # --- files ---------------------------------------------------------------------------

    def to_dict(self) -> dict:
        """The model as plain numbers for JSON.

        Returns:
            fx, fy, cx, cy, skew, "dist" as a dict k1 .. k3, and "image_size" as [width, height].
        """
        d = asdict(self)
        d["dist"] = dict(zip(_DIST_NAMES, self.dist, strict=True))
        d["image_size"] = [self.width_px, self.height_px]
        del d["width_px"], d["height_px"]
        return d

    @classmethod
    def from_dict(cls, d: dict, source: str = "camera") -> "CameraModel":
        """Read the dict of :meth:`to_dict` (also the ``camera.json`` of `mailbot calibrate`).

        Args:
            d: fx, fy, cx, cy and image_size [width, height]; skew (default 0) and dist, a list of
                five or a dict by name (missing coefficients 0), optional.
            source: what to call the dict in messages (a file name).

        Returns:
            The camera model.

        Raises:
            CameraModelError: naming the missing or bad field and the source.
        """
        try:
            dist = d.get("dist", [0.0] * 5)
            if isinstance(dist, dict):
                unknown = set(dist) - set(_DIST_NAMES)
                if unknown:
                    raise CameraModelError(
                        f"unknown distortion coefficient(s) {sorted(unknown)}; use "
                        f"{', '.join(_DIST_NAMES)}"
                    )
                dist = [dist.get(k, 0.0) for k in _DIST_NAMES]
            size = d["image_size"]
            if not isinstance(size, list | tuple) or len(size) != 2:
                raise CameraModelError(f"image_size = {size!r} must be [width, height] in px")
            width, height = size
            return cls(
                d["fx"], d["fy"], d["cx"], d["cy"], d.get("skew", 0.0), tuple(dist), width, height
            )
        except KeyError as err:
            raise CameraModelError(
                f"{source}: missing field {err.args[0]!r}; a camera file is what `mailbot "
                "calibrate` writes (camera.json)"
            ) from err
        except (TypeError, ValueError) as err:  # CameraModelError included
            raise CameraModelError(f"{source}: {err}") from err

    def save_json(self, path: Path) -> None:
        """Write :meth:`to_dict` as JSON (ASCII), for :meth:`load_json`.

        Args:
            path: the file to write.
        """
        Path(path).write_text(json.dumps(self.to_dict(), indent=2) + "\n", encoding="utf-8")

    @classmethod
    def load_json(cls, path: Path) -> "CameraModel":
        """Read a camera file written by :meth:`save_json` (or `mailbot calibrate`).

        Args:
            path: the JSON file.

        Returns:
            The camera model.

        Raises:
            CameraModelError: a file that cannot be read, is not JSON, or misses a field.
        """
        path = Path(path)
        try:
            data = json.loads(path.read_text(encoding="utf-8"))
        except OSError as err:
            raise CameraModelError(
                f"{path}: cannot read the camera file ({err.strerror}); give the camera.json "
                "that `mailbot calibrate` wrote"
            ) from err
        except (json.JSONDecodeError, UnicodeDecodeError) as err:
            raise CameraModelError(
                f"{path}: not a JSON camera file ({err}); give the camera.json that `mailbot "
                "calibrate` wrote"
            ) from err
        if not isinstance(data, dict):
            raise CameraModelError(f"{path}: expected a JSON object with fx, fy, cx, cy, ...")
        return cls.from_dict(data, str(path))

    def save_opencv_yaml(self, path: Path) -> None:
        """Write OpenCV FileStorage YAML: camera_matrix, distortion_coefficients, image size.

        Args:
            path: the file to write.
        """
        fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_WRITE)
        try:
            fs.write("image_width", self.width_px)
            fs.write("image_height", self.height_px)
            fs.write("camera_matrix", self.K)
            fs.write("distortion_coefficients", self.dist_coeffs.reshape(1, 5))
        finally:
            fs.release()

    @classmethod
    def load_opencv_yaml(cls, path: Path) -> "CameraModel":
        """Read OpenCV FileStorage YAML as :meth:`save_opencv_yaml` or OpenCV's tools write it.

        Args:
            path: the YAML (or XML) file, with camera_matrix, image_width and image_height, and
                distortion_coefficients (up to 5, or more that are all 0) optionally.

        Returns:
            The camera model; its skew is K[0, 1] / K[0, 0].

        Raises:
            CameraModelError: no such file, not a FileStorage file, or a field missing or out
                of range.
        """
        path = Path(path)
        if not path.is_file():
            raise CameraModelError(f"{path}: no such camera file")
        try:
            fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_READ)
            try:
                K = fs.getNode("camera_matrix").mat()
                D = fs.getNode("distortion_coefficients").mat()
                w = fs.getNode("image_width").real()
                h = fs.getNode("image_height").real()
            finally:
                fs.release()
        except (cv2.error, SystemError) as err:
            raise CameraModelError(f"{path}: not an OpenCV FileStorage file ({err})") from err
        if K is None or K.shape != (3, 3):
            raise CameraModelError(f"{path}: no 3 x 3 camera_matrix")
        if w <= 0 or h <= 0 or w != int(w) or h != int(h):
            raise CameraModelError(f"{path}: image_width and image_height must be given, in px")
        d = [0.0] * 5 if D is None else [float(v) for v in D.ravel()]
        if len(d) > 5 and any(d[5:]):
            raise CameraModelError(
                f"{path}: {len(d)} distortion coefficients; this model has 5 (k1 k2 p1 p2 k3)"
            )
        d = (d + [0.0] * 5)[:5]
        try:
            return cls(
                float(K[0, 0]),
                float(K[1, 1]),
                float(K[0, 2]),
                float(K[1, 2]),
                float(K[0, 1] / K[0, 0]),
                tuple(d),
                int(w),
                int(h),
            )
        except CameraModelError as err:
            raise CameraModelError(f"{path}: {err}") from err


def _grid_maps(cam: CameraModel, fn) -> tuple[np.ndarray, np.ndarray]:
    """A point function applied to every pixel of the model's image, as two read-only float32
    (H, W) maps of its x and y.
    """
    v, u = np.mgrid[0 : cam.height_px, 0 : cam.width_px].astype(np.float64)
    out = fn(np.stack([u.ravel(), v.ravel()], axis=1))
    mx = out[:, 0].reshape(cam.height_px, cam.width_px).astype(np.float32)
    my = out[:, 1].reshape(cam.height_px, cam.width_px).astype(np.float32)
    mx.setflags(write=False)  # shared by every caller: nobody may change them
    my.setflags(write=False)
    return mx, my


@lru_cache(maxsize=8)
def _undistort_maps(cam: CameraModel) -> tuple[np.ndarray, np.ndarray]:
    """For every pixel of the ideal image, where to sample the distorted one. Built from this
    model's own formula: OpenCV's initUndistortRectifyMap ignores the skew term."""
    return _grid_maps(cam, cam.distort_points)


@lru_cache(maxsize=8)
def _distort_maps(cam: CameraModel) -> tuple[np.ndarray, np.ndarray]:
    """For every pixel of the distorted image, where to sample the ideal image."""
    return _grid_maps(cam, cam.undistort_points)


THESIS_CAMERA = CameraModel(
    fx=677.852,
    fy=680.841,
    cx=309.828,
    cy=245.802,
    skew=0.0,
    dist=(-0.16807, 0.11262, 0.00008, -0.00223, 0.0),
    width_px=640,
    height_px=480,
)
