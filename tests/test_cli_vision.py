"""End-to-end tests of `mailbot calibrate` and `mailbot measure`, through navigation.cli.main.

The images are a simulated chessboard data set (navigation.sim.chessboard); expected values come
from its labels (the true camera) and from cv2.projectPoints.
"""

import contextlib
import io
import json
from pathlib import Path

import cv2
import numpy as np
import pytest

from navigation.cli.main import main
from navigation.sim.datasets.chessboard import write_chessboard_dataset
from vision.camera import THESIS_CAMERA, CameraModel

N_BOARDS = 12


def run(capsys, *argv: str) -> tuple[int, str, str]:
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


@pytest.fixture(scope="session")
def boards(tmp_path_factory) -> list[Path]:
    out = tmp_path_factory.mktemp("boards")
    write_chessboard_dataset(out, frames=N_BOARDS, seed=21)
    return sorted(out.glob("chessboard_*.png"))


@pytest.fixture(scope="session")
def blank(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("blank") / "wall.png"
    cv2.imwrite(str(path), np.full((480, 640), 120, np.uint8))
    return path


@pytest.fixture(scope="session")
def calibrated(tmp_path_factory, boards, blank) -> tuple[int, dict, Path]:
    """`mailbot calibrate` on the boards plus one image without a board, --json."""
    out = tmp_path_factory.mktemp("calibration")
    stdout = io.StringIO()
    with contextlib.redirect_stdout(stdout):
        code = main(
            [
                "calibrate",
                *map(str, boards),
                str(blank),
                "--pattern",
                "9x6",
                "--square-mm",
                "25",
                "--out",
                str(out),
                "--json",
            ]
        )
    return code, json.loads(stdout.getvalue()), out


def test_calibrate_writes_camera_json(calibrated, blank):
    code, _, out = calibrated
    assert code == 0
    cam = json.loads((out / "camera.json").read_text())
    assert cam["image_size"] == [640, 480]
    for name in ("fx", "fy", "cx", "cy"):
        assert cam[name] == pytest.approx(getattr(THESIS_CAMERA, name), rel=0.01)
        assert 0 < cam["std"][name] < 2.0
    assert cam["skew"] == 0.0 and cam["std"]["skew"] == 0.0
    assert set(cam["dist"]) == set(cam["std"]["dist"]) == {"k1", "k2", "p1", "p2", "k3"}
    assert cam["rms_px"] < 0.1
    assert cam["pattern"] == "9x6" and cam["square_mm"] == 25.0
    assert len(cam["per_view"]) == N_BOARDS + 1
    used = [v for v in cam["per_view"] if v["used"]]
    assert len(used) == N_BOARDS and all(0 < v["error_px"] < 0.2 for v in used)
    assert all(v["reason"] == "" for v in used)
    wall = cam["per_view"][-1]
    assert wall["file"] == str(blank) and wall["used"] is False and wall["error_px"] is None
    assert "no 9x6 chessboard found" in wall["reason"]
    assert cam["verification"]["adjacent_max_mm"] < 1.0
    assert cam["verification"]["plane_rms_mm"] < 0.1
    # the camera file loads back as a camera model
    model = CameraModel.load_json(out / "camera.json")
    assert model.fx == cam["fx"] and model.dist == tuple(cam["dist"].values())


def test_calibrate_writes_report_and_figures(calibrated):
    _, summary, out = calibrated
    figures = [
        f"{name}.png"
        for name in (
            "distortion_radial",
            "distortion_tangential",
            "distortion_complete",
            "extrinsics_camera",
            "extrinsics_world",
            "reprojection_errors",
        )
    ]
    assert summary["files"] == ["camera.json", "camera.yml", "report.md", *figures]
    for name in figures:
        image = cv2.imread(str(out / name))
        assert image is not None and image.shape[0] > 300
    report = (out / "report.md").read_text()
    assert "Table 5.1" in report and "wall.png" in report and "no 9x6 chessboard found" in report
    for name in figures:
        assert f"({name})" in report
    yml = CameraModel.load_opencv_yaml(out / "camera.yml")
    assert yml.fx == pytest.approx(summary["fx"])


def test_calibrate_json_summary(calibrated, blank):
    _, summary, _ = calibrated
    assert summary["views_used"] == N_BOARDS and summary["views_total"] == N_BOARDS + 1
    assert summary["fx"] == pytest.approx(THESIS_CAMERA.fx, rel=0.01)
    assert list(summary["rejected"]) == [str(blank)]


def test_calibrate_text_output(capsys, tmp_path, boards):
    code, out, err = run(capsys, "calibrate", *boards[:4], "--out", tmp_path)
    assert code == 0, err
    assert out.startswith("calibrated from 4 of 4 views: fx ")
    assert "board check: adjacent corners" in out and f"report: {tmp_path / 'report.md'}" in out


# --- calibrate: bad input -----------------------------------------------------------------


def _error_line(code: int, err: str) -> str:
    assert code == 1
    assert "Traceback" not in err
    lines = err.strip().splitlines()
    assert lines[-1].startswith("error: ")
    return lines[-1]


def test_image_that_does_not_open(capsys, tmp_path, boards):
    broken = tmp_path / "broken.png"
    broken.write_bytes(b"not a png at all")
    code, _, err = run(capsys, "calibrate", *boards[:3], broken, "--out", tmp_path / "o")
    line = _error_line(code, err)
    assert f"{broken}: not a readable image" in line


def test_image_that_does_not_exist(capsys, tmp_path):
    code, _, err = run(capsys, "calibrate", tmp_path / "nope.png", "--out", tmp_path / "o")
    assert f"{tmp_path / 'nope.png'}: no such file" in _error_line(code, err)


def test_sixteen_bit_image(capsys, tmp_path):
    deep = tmp_path / "deep.png"
    cv2.imwrite(str(deep), np.zeros((480, 640), np.uint16))
    code, _, err = run(capsys, "calibrate", deep, "--out", tmp_path / "o")
    assert f"{deep}: 16-bit image; convert it to 8-bit first" in _error_line(code, err)


def test_no_board_in_any_view(capsys, tmp_path, blank):
    code, _, err = run(capsys, "calibrate", blank, blank, blank, "--out", tmp_path / "o")
    line = _error_line(code, err)
    assert "0 of 3 views usable, calibration needs at least 3" in line
    assert f"{blank}, {blank}, {blank}: no 9x6 chessboard found" in line
    assert not (tmp_path / "o").exists()


def test_fewer_views_than_calibration_needs(capsys, tmp_path, boards, blank):
    code, _, err = run(capsys, "calibrate", boards[0], blank, boards[1], "--out", tmp_path / "o")
    line = _error_line(code, err)
    assert "2 of 3 views usable, calibration needs at least 3" in line
    assert f"{blank}: no 9x6 chessboard found" in line


def test_wrong_pattern_size(capsys, tmp_path, boards):
    code, _, err = run(capsys, "calibrate", *boards[:3], "--pattern", "9x7", "--out", tmp_path)
    line = _error_line(code, err)
    assert "0 of 3 views usable" in line
    assert str(boards[0]) in line and str(boards[2]) in line
    assert "wrong pattern size: the board in view has 9x6 inner corners, not 9x7" in line
    assert "use pattern 9x6" in line


@pytest.mark.parametrize(
    ("text", "words"),
    [
        ("9by6", "'9by6': write the inner corners as COLSxROWS"),
        ("1x6", "1x6: use 2 to 50 inner corners each way"),
        ("100000x100000", "100000x100000: use 2 to 50 inner corners each way"),
    ],
)
@pytest.mark.parametrize(
    "command", [["calibrate", "b.png"], ["sim", "dataset", "--kind", "chessboard"]]
)
def test_pattern_text(capsys, tmp_path, command, text, words):
    with pytest.raises(SystemExit) as stop:
        main([*command, "--pattern", text, "--out", str(tmp_path)])
    assert stop.value.code == 2
    assert f"argument --pattern: {words}" in capsys.readouterr().err


def test_images_of_different_sizes(capsys, tmp_path, boards):
    small = tmp_path / "small.png"
    cv2.imwrite(str(small), cv2.resize(cv2.imread(str(boards[3])), (320, 240)))
    code, _, err = run(capsys, "calibrate", *boards[:3], small, "--out", tmp_path / "o")
    line = _error_line(code, err)
    assert f"{small} is 320 x 240 px, {boards[0]} 640 x 480" in line


def test_output_folder_that_cannot_be_written(capsys, tmp_path, boards):
    blocker = tmp_path / "file"
    blocker.write_text("a file, not a folder")
    code, _, err = run(capsys, "calibrate", *boards[:3], "--out", blocker / "out")
    assert str(blocker) in _error_line(code, err)


def test_square_size_must_be_positive(capsys, tmp_path, boards):
    with pytest.raises(SystemExit) as stop:
        main(["calibrate", str(boards[0]), "--square-mm", "-25", "--out", str(tmp_path)])
    assert stop.value.code == 2
    assert "use a positive number" in capsys.readouterr().err


# --- measure ------------------------------------------------------------------------------


@pytest.fixture
def scene(tmp_path):
    """The thesis camera as JSON and YAML, a 640 x 480 image, and two points at Z = 0.8 m."""
    THESIS_CAMERA.save_json(tmp_path / "camera.json")
    THESIS_CAMERA.save_opencv_yaml(tmp_path / "camera.yml")
    image = tmp_path / "object.png"
    cv2.imwrite(str(image), np.full((480, 640, 3), 90, np.uint8))
    points = np.array([[-0.21, 0.14, 0.8], [0.17, -0.12, 0.8]])
    uv, _ = cv2.projectPoints(
        points, np.zeros(3), np.zeros(3), THESIS_CAMERA.K, THESIS_CAMERA.dist_coeffs
    )
    uv = uv.reshape(-1, 2)
    args = ["--points", f"{uv[0, 0]:.6f},{uv[0, 1]:.6f}", f"{uv[1, 0]:.6f},{uv[1, 1]:.6f}"]
    return tmp_path, image, points, args


def test_measure_real_size_between_two_points(capsys, scene):
    folder, image, points, args = scene
    code, out, err = run(
        capsys,
        "measure",
        image,
        "--camera",
        folder / "camera.json",
        "--distance-m",
        "0.8",
        *args,
        "--json",
    )
    assert code == 0, err
    result = json.loads(out)
    true_m = np.linalg.norm(points[1] - points[0])
    assert result["size_m"] == pytest.approx(true_m, abs=1e-6)
    assert result["size_mm"] == pytest.approx(true_m * 1000, abs=1e-3)
    assert np.allclose(result["points_m"], points, atol=1e-6)
    assert result["dx_m"] == pytest.approx(0.38, abs=1e-6)
    assert result["dy_m"] == pytest.approx(0.26, abs=1e-6)


def test_measure_text_and_yaml_camera(capsys, scene):
    folder, image, points, args = scene
    code, out, _ = run(
        capsys, "measure", image, "--camera", folder / "camera.yml", "--distance-m", "0.8", *args
    )
    true_m = np.linalg.norm(points[1] - points[0])
    assert code == 0
    assert out.startswith(f"{true_m:.4f} m ({true_m * 1000:.1f} mm) between (")
    assert "at Z = 0.8 m" in out


def test_measure_with_calibrated_camera(capsys, calibrated, boards):
    _, _, out_dir = calibrated
    code, out, _ = run(
        capsys,
        "measure",
        boards[0],
        "--camera",
        out_dir / "camera.json",
        "--distance-m",
        "1",
        "--points",
        "320,240",
        "420,240",
        "--json",
    )
    assert code == 0
    assert json.loads(out)["size_m"] == pytest.approx(100 / THESIS_CAMERA.fx, rel=0.01)


def test_measure_image_of_another_size(capsys, scene):
    folder, _, _, args = scene
    small = folder / "small.png"
    cv2.imwrite(str(small), np.zeros((240, 320), np.uint8))
    code, _, err = run(
        capsys, "measure", small, "--camera", folder / "camera.json", "--distance-m", "0.8", *args
    )
    line = _error_line(code, err)
    assert f"{small} is 320 x 240 px but {folder / 'camera.json'} describes a 640 x 480" in line


def test_measure_point_outside_the_image(capsys, scene):
    folder, image, _, _ = scene
    code, _, err = run(
        capsys,
        "measure",
        image,
        "--camera",
        folder / "camera.json",
        "--distance-m",
        "0.8",
        "--points",
        "10,10",
        "700,10",
    )
    line = _error_line(code, err)
    assert str(image) in line and "(700, 10) px is outside" in line


def test_measure_missing_camera_file(capsys, scene):
    folder, image, _, args = scene
    code, _, err = run(
        capsys, "measure", image, "--camera", folder / "none.json", "--distance-m", "0.8", *args
    )
    assert f"{folder / 'none.json'}: cannot read the camera file" in _error_line(code, err)


def test_measure_image_that_does_not_open(capsys, scene):
    folder, _, _, args = scene
    broken = folder / "broken.jpg"
    broken.write_bytes(b"\xff\xd8 truncated")
    code, _, err = run(
        capsys, "measure", broken, "--camera", folder / "camera.json", "--distance-m", "0.8", *args
    )
    assert f"{broken}: not a readable image" in _error_line(code, err)


@pytest.mark.parametrize(
    ("flag", "value", "message"),
    [
        ("--points", ["1;2", "3,4"], "write it as X,Y in pixels"),
        ("--points", ["nan,2", "3,4"], "coordinates must be finite"),
        ("--distance-m", ["-1"], "use a positive number"),
        ("--distance-m", ["far"], "is not a number"),
    ],
)
def test_measure_usage_errors(capsys, scene, flag, value, message):
    folder, image, _, args = scene
    rest = ["--distance-m", "0.8"] if flag == "--points" else args
    with pytest.raises(SystemExit) as stop:
        main(["measure", str(image), "--camera", str(folder / "camera.json"), flag, *value, *rest])
    assert stop.value.code == 2
    assert message in capsys.readouterr().err
