"""``mailbot calibrate`` and ``mailbot measure``: the camera's calibration and its use.

``calibrate IMAGES... --pattern 9x6 --square-mm 25 --out DIR`` finds the chessboard in every
image, calibrates (Zhang), verifies on the board and writes DIR/camera.json, camera.yml,
report.md and the figures (:mod:`navigation.report.calibration`). A view without a usable board is
left out with the reason; an image that does not open is an error.

``measure IMAGE --camera FILE --distance-m Z --points X1,Y1 X2,Y2`` prints the real distance
between two image points of an object at depth Z (eq. 2.22-2.24, with the lens distortion undone
first): each point is undistorted, put on its ray at z = Z in the camera frame, and the distance
between the two taken.
"""

import argparse
import math
from pathlib import Path
from typing import TYPE_CHECKING

from navigation.cli._common import (
    OUT_FOLDER,
    SQUARE_MM,
    board_pattern,
    emit,
    load_camera,
    progress_bar,
    up_to,
)

if TYPE_CHECKING:
    from vision.calibration import Calibration, Verification

__all__ = ["add_parsers"]


def _calibrate(args: argparse.Namespace) -> int:
    from navigation.io import check_run_folder, read_image
    from navigation.report.calibration import COMMAND, write_calibration_report
    from texture.imagefile import shown_name
    from vision.calibration import ChessboardPattern, calibrate, detect_corners, verify
    from vision.errors import ImageError

    pattern = ChessboardPattern(*args.pattern, args.square_mm / 1000.0)
    check_run_folder(args.out, COMMAND, inputs=args.images)
    limit = args.config_data.io.image_limit()
    detections = []
    for path in progress_bar("corners")(args.images, len(args.images)):
        image = read_image(path, colour="grey", limit=limit)
        try:
            detections.append(detect_corners(image, pattern))
        except ImageError as err:
            raise ImageError(f"{shown_name(path)}: {err}") from err
    names = [shown_name(p) for p in args.images]  # printable, whatever the names' bytes
    cal = calibrate(detections, pattern, names, fix_k3=args.fix_k3)
    check = verify(cal)
    written = write_calibration_report(args.out, cal, check)
    emit(
        lambda: _calibration_summary(cal, check, written, args.out),
        json=args.json,
        line=lambda: _calibration_text(cal, check, args.out),
    )
    return 0


def _calibration_summary(
    cal: "Calibration", check: "Verification", written: list[Path], out: Path
) -> dict:
    """``calibrate --json``: the camera, its standard errors, the board check, the files."""
    cam, std = cal.camera, cal.std
    return {
        "out": str(out),
        "camera": str(Path(out) / "camera.json"),
        "views_used": len(cal.used_views),
        "views_total": len(cal.views),
        **{k: getattr(cam, k) for k in ("fx", "fy", "cx", "cy", "skew")},
        "dist": dict(zip(("k1", "k2", "p1", "p2", "k3"), cam.dist, strict=True)),
        "std": std.to_dict(),
        "rms_px": cal.rms_px,
        "rejected": {v.name: v.reason for v in cal.views if not v.used},
        "verification": {k: v for k, v in check.to_dict().items() if k not in ("views", "method")},
        "files": [p.name for p in written],
    }


def _calibration_text(cal: "Calibration", check: "Verification", out: Path) -> str:
    """``calibrate``'s lines: the camera, the board check, the views left out, the report."""
    cam, std = cal.camera, cal.std
    k1, k2, p1, p2, k3 = cam.dist
    lines = [
        f"calibrated from {len(cal.used_views)} of {len(cal.views)} views: "
        f"fx {cam.fx:.2f} ± {std.fx:.2f}, fy {cam.fy:.2f} ± {std.fy:.2f}, "
        f"cx {cam.cx:.2f} ± {std.cx:.2f}, cy {cam.cy:.2f} ± {std.cy:.2f} px; "
        f"k1 {k1:.5f}, k2 {k2:.5f}, p1 {p1:.5f}, p2 {p2:.5f}, k3 {k3:.5f}; "
        f"RMS {cal.rms_px:.3f} px",
        f"board check: adjacent corners {check.adjacent_rms_mm:.3f} mm RMS "
        f"(max {check.adjacent_max_mm:.3f}), diagonals max {check.diagonal_max_mm:.3f} mm, "
        f"plane residual {check.plane_rms_mm:.3f} mm RMS",
    ]
    lines += [f"not used: {v.name}: {v.reason}" for v in cal.views if not v.used]
    lines.append(f"report: {Path(out) / 'report.md'}")
    return "\n".join(lines)


def _measure(args: argparse.Namespace) -> int:
    import numpy as np

    from navigation.io import read_image
    from vision.errors import CameraModelError
    from vision.units import measure_between

    camera = load_camera(args.camera)
    image = read_image(args.image, colour="grey", limit=args.config_data.io.image_limit())
    height, width = image.shape[:2]
    if (width, height) != camera.size:
        raise CameraModelError(
            f"{args.image} is {width} x {height} px but {args.camera} describes a "
            f"{camera.width_px} x {camera.height_px} camera; use the camera file of this camera "
            "and resolution"
        )
    p1, p2 = args.points
    try:
        size_m = measure_between(camera, p1, p2, args.distance_m)
    except CameraModelError as err:
        raise CameraModelError(f"{args.image}: {err}") from err
    uv = np.array(args.points, dtype=np.float64)
    points_m = args.distance_m * camera.unproject(uv)
    delta = points_m[1] - points_m[0]
    result = {
        "image": str(args.image),
        "camera": str(args.camera),
        "distance_m": args.distance_m,
        "points_px": uv.tolist(),
        "points_undistorted_px": camera.undistort_points(uv).tolist(),
        "points_m": points_m.tolist(),
        "dx_m": float(abs(delta[0])),
        "dy_m": float(abs(delta[1])),
        "size_m": size_m,
        "size_mm": size_m * 1000.0,
    }
    (x1, y1), (x2, y2) = uv
    emit(
        result,
        json=args.json,
        line=f"{size_m:.4f} m ({size_m * 1000:.1f} mm) between ({x1:g}, {y1:g}) and "
        f"({x2:g}, {y2:g}) at Z = {args.distance_m:g} m "
        f"(dx {abs(delta[0]) * 1000:.1f} mm, dy {abs(delta[1]) * 1000:.1f} mm)",
    )
    return 0


def _point(text: str) -> tuple[float, float]:
    parts = text.split(",")
    try:
        x, y = (float(p) for p in parts)
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"point {text!r}: write it as X,Y in pixels, e.g. 120.5,300"
        ) from None
    if not (math.isfinite(x) and math.isfinite(y)):
        raise argparse.ArgumentTypeError(f"point {text!r}: coordinates must be finite")
    return x, y


def add_parsers(groups: argparse._SubParsersAction) -> None:
    cal = groups.add_parser(
        "calibrate",
        help="calibrate the camera from chessboard images",
        description="Find a chessboard in every image, calibrate the camera (Zhang; "
        "intrinsics and k1, k2, p1, p2, k3 with their standard errors), check the result by "
        "reconstructing the board, and write OUT/camera.json, camera.yml, report.md and "
        "figures. Views without a usable board are left out, with the reason.",
    )
    cal.add_argument("images", type=Path, nargs="+", metavar="IMAGE", help="chessboard images")
    cal.add_argument(
        "--pattern",
        type=board_pattern,
        default=(9, 6),
        help="inner corners COLSxROWS (a board of 10 x 7 squares is 9x6; default 9x6)",
    )
    cal.add_argument(
        "--square-mm", type=SQUARE_MM, default=25.0, help="side of a square in mm (default 25)"
    )
    cal.add_argument("--out", type=Path, required=True, help=OUT_FOLDER)
    cal.add_argument(
        "--fix-k3", action="store_true", help="keep k3 at 0 (Bouguet's default, the thesis's)"
    )
    cal.add_argument("--json", action="store_true", help="print a JSON summary on stdout")
    cal.set_defaults(handler=_calibrate)

    mea = groups.add_parser(
        "measure",
        help="real size between two image points at a known distance",
        description="Print the real distance (m and mm) between two points of an image of an "
        "object at distance Z: the points are undistorted and back-projected onto the plane "
        "z = Z of the camera frame (the thesis's eq. 2.22-2.24).",
    )
    mea.add_argument("image", type=Path, help="the image the points are in")
    mea.add_argument(
        "--camera",
        type=Path,
        required=True,
        help="camera file: camera.json of `mailbot calibrate`, or OpenCV YAML",
    )
    mea.add_argument(
        "--distance-m",
        type=up_to(100.0, "m"),
        required=True,
        help="depth Z of the object, metres (up to 100)",
    )
    mea.add_argument(
        "--points",
        type=_point,
        nargs=2,
        required=True,
        metavar="X,Y",
        help="the two image points, pixels",
    )
    mea.add_argument("--json", action="store_true", help="print JSON on stdout")
    mea.set_defaults(handler=_measure)
