"""Tests of vision.camera: projection, distortion and its inverse, undistorted images, files.

References: OpenCV (``projectPoints``, ``undistort``, ``FileStorage``), the distortion formula of
the module docstring written out by hand, and points rendered as Gaussian blobs.
"""

import json

import cv2
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from vision.camera import THESIS_CAMERA, CameraModel
from vision.errors import CameraModelError, ImageError, VisionError

W, H = THESIS_CAMERA.width_px, THESIS_CAMERA.height_px


def cv_project(cam: CameraModel, points_cam: np.ndarray) -> np.ndarray:
    """OpenCV's projection of camera-frame points (N, 3) -> (N, 2) pixels."""
    uv, _ = cv2.projectPoints(
        np.asarray(points_cam, dtype=np.float64).reshape(-1, 1, 3),
        np.zeros(3),
        np.zeros(3),
        cam.K,
        cam.dist_coeffs,
    )
    return uv.reshape(-1, 2)


def cv_distort_ideal_pixels(cam: CameraModel, uv_ideal: np.ndarray) -> np.ndarray:
    """Ideal (distortion-free) pixels -> distorted pixels, through OpenCV (zero skew only)."""
    uv_ideal = np.asarray(uv_ideal, dtype=np.float64).reshape(-1, 2)
    x = (uv_ideal[:, 0] - cam.cx) / cam.fx
    y = (uv_ideal[:, 1] - cam.cy) / cam.fy
    return cv_project(cam, np.stack([x, y, np.ones_like(x)], axis=1))


def image_grid(step: int = 1, width: int = W, height: int = H) -> np.ndarray:
    """Pixel centres (N, 2) every ``step`` px over the image, the last row and column included."""
    xs = np.unique(np.r_[np.arange(0, width, step), width - 1])
    ys = np.unique(np.r_[np.arange(0, height, step), height - 1])
    u, v = np.meshgrid(xs, ys)
    return np.stack([u.ravel(), v.ravel()], axis=1).astype(np.float64)


def blob(shape: tuple[int, int], centre: np.ndarray, sigma: float = 1.5) -> np.ndarray:
    """A float32 Gaussian spot centred at (x, y) = centre."""
    v, u = np.mgrid[0 : shape[0], 0 : shape[1]]
    r2 = (u - centre[0]) ** 2 + (v - centre[1]) ** 2
    return np.exp(-r2 / (2 * sigma**2)).astype(np.float32)


def centroid(image: np.ndarray, near: np.ndarray, radius: int = 8) -> np.ndarray:
    """Intensity-weighted centroid (x, y) of the window around ``near``."""
    x0, y0 = np.round(near).astype(int)
    win = image[y0 - radius : y0 + radius + 1, x0 - radius : x0 + radius + 1].astype(np.float64)
    v, u = np.mgrid[y0 - radius : y0 + radius + 1, x0 - radius : x0 + radius + 1]
    return np.array([(win * u).sum(), (win * v).sum()]) / win.sum()


finite = {"allow_nan": False, "allow_infinity": False}
distortions = st.tuples(
    st.floats(-0.4, 0.4, **finite),  # k1
    st.floats(-0.3, 0.3, **finite),  # k2
    st.floats(-0.01, 0.01, **finite),  # p1
    st.floats(-0.01, 0.01, **finite),  # p2
    st.floats(-0.1, 0.1, **finite),  # k3
)
cameras = st.builds(
    CameraModel,
    fx=st.floats(300, 1500, **finite),
    fy=st.floats(300, 1500, **finite),
    cx=st.floats(250, 390, **finite),
    cy=st.floats(190, 290, **finite),
    dist=distortions,
)


# --- the model's parameters -----------------------------------------------------------------


def test_thesis_camera_is_table_5_1():
    c = THESIS_CAMERA
    assert (c.fx, c.fy, c.cx, c.cy, c.skew) == (677.852, 680.841, 309.828, 245.802, 0.0)
    assert c.dist == (-0.16807, 0.11262, 0.00008, -0.00223, 0.0)
    assert c.size == (640, 480)


def test_intrinsic_matrix_puts_fx_times_skew_above_the_diagonal():
    c = CameraModel(600.0, 610.0, 320.0, 240.0, skew=0.01)
    np.testing.assert_array_equal(c.K, [[600.0, 6.0, 320.0], [0.0, 610.0, 240.0], [0, 0, 1]])
    np.testing.assert_array_equal(c.dist_coeffs, np.zeros(5))


def test_without_distortion_keeps_intrinsics_and_size():
    c = THESIS_CAMERA.without_distortion()
    assert c.dist == (0.0,) * 5
    assert (c.fx, c.fy, c.cx, c.cy, c.skew) == (677.852, 680.841, 309.828, 245.802, 0.0)
    assert c.size == (640, 480)


# --- projection -------------------------------------------------------------------------------


@settings(max_examples=60, deadline=None)
@given(cam=cameras, seed=st.integers(0, 2**32 - 1))
def test_project_agrees_with_opencv(cam, seed):
    rng = np.random.default_rng(seed)
    z = rng.uniform(0.2, 10.0, 50)
    xy = rng.uniform(-0.7, 0.7, (50, 2)) * z[:, None]
    points = np.column_stack([xy, z])
    np.testing.assert_allclose(cam.project(points), cv_project(cam, points), rtol=0, atol=1e-9)


def test_project_thesis_camera_agrees_with_opencv():
    rng = np.random.default_rng(4)
    points = np.column_stack([rng.uniform(-1, 1, (200, 2)), rng.uniform(1.0, 3.0, 200)])
    expected = cv_project(THESIS_CAMERA, points)
    np.testing.assert_allclose(THESIS_CAMERA.project(points), expected, rtol=0, atol=1e-9)


@settings(max_examples=60, deadline=None)
@given(
    dist=distortions,
    skew=st.floats(-0.05, 0.05, **finite).filter(lambda s: abs(s) > 1e-6),
    x=st.floats(-0.7, 0.7, **finite),
    y=st.floats(-0.7, 0.7, **finite),
    z=st.floats(0.2, 10.0, **finite),
)
def test_project_with_skew_follows_the_docstring_formula(dist, skew, x, y, z):
    fx, fy, cx, cy = 650.0, 655.0, 318.0, 242.0
    cam = CameraModel(fx, fy, cx, cy, skew, dist)
    k1, k2, p1, p2, k3 = dist
    xn, yn = x, y  # the point (x z, y z, z) has normalised coordinates (x, y)
    r2 = xn * xn + yn * yn
    radial = 1 + k1 * r2 + k2 * r2**2 + k3 * r2**3
    xd = xn * radial + 2 * p1 * xn * yn + p2 * (r2 + 2 * xn * xn)
    yd = yn * radial + p1 * (r2 + 2 * yn * yn) + 2 * p2 * xn * yn
    expected = [fx * (xd + skew * yd) + cx, fy * yd + cy]
    got = cam.project(np.array([[x * z, y * z, z]]))[0]
    np.testing.assert_allclose(got, expected, rtol=0, atol=1e-9)


def test_project_points_behind_the_camera_are_nan():
    got = THESIS_CAMERA.project(np.array([[0.1, 0.1, -1.0], [0.0, 0.0, 0.0], [0.0, 0.0, 2.0]]))
    assert np.isnan(got[:2]).all()
    np.testing.assert_allclose(got[2], [309.828, 245.802])


@settings(max_examples=100, deadline=None)
@given(
    cam=cameras,
    x=st.floats(-0.6, 0.6, **finite),
    y=st.floats(-0.45, 0.45, **finite),
    z=st.floats(0.3, 20.0, **finite),
)
def test_unproject_of_project_is_the_ray_of_the_point(cam, x, y, z):
    p = np.array([[x * z, y * z, z]])
    ray = cam.unproject(cam.project(p))
    np.testing.assert_allclose(ray, [[x, y, 1.0]], rtol=0, atol=1e-9)


# --- undistortion of points ---------------------------------------------------------------


def test_undistorting_every_pixel_of_the_thesis_image_inverts_opencvs_distortion():
    uv = image_grid(step=1)
    ideal = THESIS_CAMERA.undistort_points(uv)
    back = cv_distort_ideal_pixels(THESIS_CAMERA, ideal)
    assert np.abs(back - uv).max() < 0.01


@settings(max_examples=200, deadline=None)
@given(u=st.floats(0, W - 1, **finite), v=st.floats(0, H - 1, **finite))
def test_undistort_points_returns_distorted_points_to_their_ideal_place(u, v):
    # An ideal point found by OpenCV's own iterative solver (run to convergence), distorted
    # by OpenCV, then undistorted by the model.
    criteria = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 200, 1e-14)
    ideal = cv2.undistortPoints(
        np.array([[[u, v]]]),
        THESIS_CAMERA.K,
        THESIS_CAMERA.dist_coeffs,
        None,
        None,
        THESIS_CAMERA.K,
        criteria,
    ).reshape(1, 2)
    distorted = cv_distort_ideal_pixels(THESIS_CAMERA, ideal)
    got = THESIS_CAMERA.undistort_points(distorted)
    assert np.abs(got - ideal).max() < 0.01


def test_distort_points_agrees_with_opencv():
    ideal = image_grid(step=16)
    np.testing.assert_allclose(
        THESIS_CAMERA.distort_points(ideal),
        cv_distort_ideal_pixels(THESIS_CAMERA, ideal),
        atol=1e-9,
    )


@settings(max_examples=100, deadline=None)
@given(
    skew=st.floats(-0.02, 0.02, **finite),
    u=st.floats(0, W - 1, **finite),
    v=st.floats(0, H - 1, **finite),
)
def test_distort_points_inverts_undistort_points_with_skew(skew, u, v):
    c = THESIS_CAMERA
    cam = CameraModel(c.fx, c.fy, c.cx, c.cy, skew, c.dist)
    uv = np.array([[u, v]])
    np.testing.assert_allclose(cam.distort_points(cam.undistort_points(uv)), uv, atol=0.01)


# --- images -----------------------------------------------------------------------------------


def textured(shape, seed=1) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return cv2.GaussianBlur(rng.integers(0, 256, shape, dtype=np.uint8), (7, 7), 2)


@pytest.mark.parametrize("shape", [(H, W), (H, W, 3)])
def test_undistort_image_agrees_with_cv2_undistort(shape):
    image = textured(shape)
    expected = cv2.undistort(image, THESIS_CAMERA.K, THESIS_CAMERA.dist_coeffs)
    got = THESIS_CAMERA.undistort_image(image)
    assert got.shape == image.shape
    assert got.dtype == np.uint8
    assert np.abs(got.astype(int) - expected).max() <= 1


def test_undistort_image_moves_a_distorted_spot_to_its_ideal_place():
    ideal = np.array([40.0, 35.0])  # near the top-left corner, where distortion is largest
    distorted = cv_distort_ideal_pixels(THESIS_CAMERA, ideal)[0]
    image = (blob((H, W), distorted) * 255).astype(np.uint8)
    got = centroid(THESIS_CAMERA.undistort_image(image), ideal)
    assert np.hypot(*(got - ideal)) < 0.1


@pytest.mark.parametrize("ideal", [(40.0, 35.0), (600.0, 450.0), (320.0, 240.0), (100.0, 400.0)])
def test_distort_maps_put_an_ideal_point_on_its_distorted_pixel(ideal):
    ideal = np.array(ideal)
    expected = cv_distort_ideal_pixels(THESIS_CAMERA, ideal)[0]
    mx, my = THESIS_CAMERA.distort_maps()
    assert mx.shape == my.shape == (H, W)
    assert mx.dtype == my.dtype == np.float32
    rendered = cv2.remap(blob((H, W), ideal), mx, my, cv2.INTER_LINEAR)
    assert np.hypot(*(centroid(rendered, expected) - expected)) < 0.1


def test_distort_maps_then_undistort_image_restores_the_centre_of_the_image():
    image = textured((H, W))
    mx, my = THESIS_CAMERA.distort_maps()
    restored = THESIS_CAMERA.undistort_image(cv2.remap(image, mx, my, cv2.INTER_LINEAR))
    centre = (slice(140, 340), slice(170, 470))
    diff = np.abs(restored[centre].astype(int) - image[centre])
    assert diff.mean() < 3


def test_undistort_image_honours_skew():
    c = THESIS_CAMERA
    cam = CameraModel(c.fx, c.fy, c.cx, c.cy, 0.01, c.dist)
    ideal = np.array([40.0, 35.0])
    distorted = cam.distort_points(ideal[None])[0]
    image = (blob((H, W), distorted) * 255).astype(np.uint8)
    got = centroid(cam.undistort_image(image), ideal)
    assert np.hypot(*(got - ideal)) < 0.1


# --- files ------------------------------------------------------------------------------------


def test_to_dict_has_the_fields_of_camera_json():
    d = THESIS_CAMERA.to_dict()
    assert d["image_size"] == [640, 480]
    assert d["dist"] == {"k1": -0.16807, "k2": 0.11262, "p1": 0.00008, "p2": -0.00223, "k3": 0.0}
    assert (d["fx"], d["fy"], d["cx"], d["cy"], d["skew"]) == (
        677.852,
        680.841,
        309.828,
        245.802,
        0.0,
    )


@settings(max_examples=50, deadline=None)
@given(cam=cameras, skew=st.floats(-0.05, 0.05, **finite))
def test_dict_round_trip(cam, skew):
    cam = CameraModel(cam.fx, cam.fy, cam.cx, cam.cy, skew, cam.dist, 800, 600)
    assert CameraModel.from_dict(json.loads(json.dumps(cam.to_dict()))) == cam


def test_json_round_trip(tmp_path):
    cam = CameraModel(
        612.5, 615.25, 330.1, 250.2, 0.003, (0.1, -0.2, 0.001, -0.002, 0.05), 800, 600
    )
    cam.save_json(tmp_path / "camera.json")
    assert CameraModel.load_json(tmp_path / "camera.json") == cam
    assert json.loads((tmp_path / "camera.json").read_text())["image_size"] == [800, 600]


def test_json_with_a_list_of_dist_and_no_skew_loads(tmp_path):
    path = tmp_path / "camera.json"
    path.write_text(
        json.dumps(
            {
                "image_size": [640, 480],
                "fx": 1.0,
                "fy": 2.0,
                "cx": 3.0,
                "cy": 4.0,
                "dist": [0.1, 0.2, 0.3, 0.4, 0.5],
            }
        )
    )
    assert CameraModel.load_json(path) == CameraModel(1, 2, 3, 4, 0.0, (0.1, 0.2, 0.3, 0.4, 0.5))


def test_opencv_yaml_round_trip(tmp_path):
    cam = CameraModel(
        612.5, 615.25, 330.1, 250.2, 0.003, (0.1, -0.2, 0.001, -0.002, 0.05), 800, 600
    )
    cam.save_opencv_yaml(tmp_path / "camera.yaml")
    got = CameraModel.load_opencv_yaml(tmp_path / "camera.yaml")
    assert got.size == (800, 600)
    np.testing.assert_allclose(got.K, cam.K, rtol=1e-15)
    np.testing.assert_allclose(got.dist, cam.dist, rtol=1e-15)
    assert got.skew == pytest.approx(0.003, rel=1e-12)


def test_saved_yaml_is_read_by_opencv(tmp_path):
    THESIS_CAMERA.save_opencv_yaml(tmp_path / "camera.yaml")
    fs = cv2.FileStorage(str(tmp_path / "camera.yaml"), cv2.FILE_STORAGE_READ)
    K = fs.getNode("camera_matrix").mat()
    D = fs.getNode("distortion_coefficients").mat()
    width, height = fs.getNode("image_width").real(), fs.getNode("image_height").real()
    fs.release()
    np.testing.assert_array_equal(K, [[677.852, 0, 309.828], [0, 680.841, 245.802], [0, 0, 1]])
    np.testing.assert_array_equal(D, [[-0.16807, 0.11262, 0.00008, -0.00223, 0.0]])
    assert (width, height) == (640, 480)


def test_yaml_written_by_opencv_with_four_coefficients_loads(tmp_path):
    path = tmp_path / "camera.yaml"
    fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_WRITE)
    fs.write("image_width", 640)
    fs.write("image_height", 480)
    fs.write("camera_matrix", np.array([[600.0, 0, 320], [0, 601, 240], [0, 0, 1]]))
    fs.write("distortion_coefficients", np.array([[0.1, -0.05, 0.001, 0.002]]))
    fs.release()
    assert CameraModel.load_opencv_yaml(path) == CameraModel(
        600, 601, 320, 240, 0.0, (0.1, -0.05, 0.001, 0.002, 0.0)
    )


# --- errors -----------------------------------------------------------------------------------


def test_errors_are_vision_errors_and_value_errors():
    assert issubclass(CameraModelError, VisionError)
    assert issubclass(CameraModelError, ValueError)
    assert issubclass(ImageError, VisionError)
    assert issubclass(ImageError, ValueError)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"fx": 0.0}, "fx = 0.0"),
        ({"fx": -600.0}, "must be > 0"),
        ({"fy": 0.0}, "fy = 0.0"),
        ({"fx": float("nan")}, "must be > 0"),
        ({"dist": (0.1, 0.0, 0.0, 0.0)}, "dist has 4 coefficients; give 5"),
        ({"dist": (0.0,) * 6}, "dist has 6 coefficients"),
        ({"cx": float("nan")}, "must be finite"),
        ({"cy": float("inf")}, "must be finite"),
        ({"skew": float("nan")}, "must be finite"),
        ({"dist": (0.0, float("inf"), 0.0, 0.0, 0.0)}, "must be finite"),
        ({"width_px": 0}, "image size 0 x 480 is empty"),
        ({"height_px": -1}, "is empty"),
    ],
)
def test_bad_camera_parameters(kwargs, message):
    params = {"fx": 600.0, "fy": 600.0, "cx": 320.0, "cy": 240.0} | kwargs
    with pytest.raises(CameraModelError, match=message.replace("(", r"\(")):
        CameraModel(**params)


@pytest.mark.parametrize("shape", [(480, 641), (479, 640), (240, 320, 3)])
def test_undistort_image_of_the_wrong_size(shape):
    with pytest.raises(ImageError, match=r"camera model 640 x 480; use the model calibrated"):
        THESIS_CAMERA.undistort_image(np.zeros(shape, dtype=np.uint8))


@pytest.mark.parametrize("field", ["fx", "fy", "cx", "cy", "image_size"])
def test_camera_json_missing_a_field(tmp_path, field):
    d = THESIS_CAMERA.to_dict()
    del d[field]
    path = tmp_path / "camera.json"
    path.write_text(json.dumps(d))
    with pytest.raises(CameraModelError, match=rf"camera.json: missing field '{field}'"):
        CameraModel.load_json(path)


@pytest.mark.parametrize(
    ("field", "value", "message"),
    [
        ("fx", "six hundred", "fx = 'six hundred' must be a number"),
        ("image_size", [640], r"image_size = \[640\] must be \[width, height\]"),
        ("image_size", [640.5, 480], "width_px = 640.5 must be a whole number"),
        ("fy", None, "fy = None must be a number"),
        ("fx", True, "fx = True must be a number"),
        ("dist", {"K2": 0.1}, r"unknown distortion coefficient\(s\) \['K2'\]"),
    ],
)
def test_camera_dict_with_a_bad_field(field, value, message):
    d = THESIS_CAMERA.to_dict() | {field: value}
    with pytest.raises(CameraModelError, match=rf"mine\.json: {message}"):
        CameraModel.from_dict(d, "mine.json")


def test_camera_dict_with_a_bad_value_is_a_camera_model_error():
    with pytest.raises(CameraModelError, match="must be > 0"):
        CameraModel.from_dict(THESIS_CAMERA.to_dict() | {"fx": -1.0})


def test_camera_json_that_is_not_json(tmp_path):
    path = tmp_path / "camera.json"
    path.write_text("{fx: 600,")
    with pytest.raises(CameraModelError, match=r"camera.json: not a JSON camera file"):
        CameraModel.load_json(path)


def test_camera_json_that_is_not_an_object(tmp_path):
    path = tmp_path / "camera.json"
    path.write_text("[600, 600, 320, 240]")
    with pytest.raises(CameraModelError, match=r"camera.json: expected a JSON object"):
        CameraModel.load_json(path)


def test_camera_json_missing_file(tmp_path):
    with pytest.raises(CameraModelError, match=r"nope.json: cannot read the camera file"):
        CameraModel.load_json(tmp_path / "nope.json")


def test_camera_json_that_is_binary(tmp_path):
    path = tmp_path / "camera.json"
    path.write_bytes(b"\xff\xfe\x00\x80 not text")
    with pytest.raises(CameraModelError, match=r"camera.json"):
        CameraModel.load_json(path)


def test_camera_yaml_missing_file(tmp_path):
    with pytest.raises(CameraModelError, match=r"nope.yaml: no such camera file"):
        CameraModel.load_opencv_yaml(tmp_path / "nope.yaml")


def test_camera_yaml_without_camera_matrix(tmp_path):
    path = tmp_path / "camera.yaml"
    fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_WRITE)
    fs.write("distortion_coefficients", np.zeros((1, 5)))
    fs.release()
    with pytest.raises(CameraModelError, match=r"camera.yaml: no 3 x 3 camera_matrix"):
        CameraModel.load_opencv_yaml(path)


def test_camera_yaml_with_a_camera_matrix_of_the_wrong_shape(tmp_path):
    path = tmp_path / "camera.yaml"
    fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_WRITE)
    fs.write("camera_matrix", np.eye(4))
    fs.release()
    with pytest.raises(CameraModelError, match=r"camera.yaml: no 3 x 3 camera_matrix"):
        CameraModel.load_opencv_yaml(path)


def test_camera_yaml_that_is_not_yaml(tmp_path):
    path = tmp_path / "camera.yaml"
    path.write_text("camera_matrix: [1, 2\n")
    with pytest.raises(CameraModelError, match=r"camera.yaml"):
        CameraModel.load_opencv_yaml(path)


def test_dist_given_as_a_list_is_usable():
    cam = CameraModel(600.0, 600.0, 320.0, 240.0, dist=[0.1, 0.0, 0.0, 0.0, 0.0])
    cam.undistort_image(np.zeros((H, W), dtype=np.uint8))
