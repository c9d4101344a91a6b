"""Write a camera calibration to a folder: camera.json, camera.yml, report.md and PNG figures.

``camera.json`` holds at least ``image_size`` ([width, height]), ``fx``, ``fy``, ``cx``, ``cy``,
``skew`` (0: not estimated), ``dist`` (``k1``, ``k2``, ``p1``, ``p2``, ``k3``), ``std`` (the same
names, one standard deviation), ``rms_px``, ``per_view`` (``[{"file", "error_px" or null,
"used", "reason", "rvec", "tvec_m"}]``) and ``verification`` (reconstruction errors in mm); it
loads back with :meth:`vision.camera.CameraModel.load_json`. ``camera.yml`` is the same camera
as OpenCV FileStorage YAML.

The figures are the thesis's (Bouguet's toolbox): the radial, tangential and complete distortion
models as arrow fields with contours of the displacement in pixels (Figs. 5.5-5.7), the
extrinsics camera-centred and board-centred in 3-D (Figs. 5.3-5.4), and the reprojection error
of every view with the scatter of all corner residuals.
"""

import tempfile
from pathlib import Path

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.ticker import MaxNLocator
from mpl_toolkits.mplot3d.art3d import Poly3DCollection

from navigation.errors import UsageError
from navigation.io import NewRunFolder
from navigation.report.markdown import table
from vision.calibration import Calibration, Verification
from vision.camera import CameraModel

__all__ = ["COMMAND", "calibration_dict", "distortion_field", "write_calibration_report"]

COMMAND = "calibrate"
"""The command whose run folders :func:`write_calibration_report` writes."""

_DIST_NAMES = ("k1", "k2", "p1", "p2", "k3")
STD_NOTE = (
    "std: one standard deviation from the Jacobian at the solution and the residual variance; "
    "Bouguet's toolbox (the thesis's Table 5.1 '+-' column) prints about three times this. "
    "skew is not estimated (OpenCV fixes it at 0), so its std is 0."
)


def calibration_dict(cal: Calibration, check: Verification) -> dict:
    """The content of camera.json (see the module docstring)."""
    cam = cal.camera
    return {
        "image_size": [cam.width_px, cam.height_px],
        "fx": cam.fx,
        "fy": cam.fy,
        "cx": cam.cx,
        "cy": cam.cy,
        "skew": cam.skew,
        "dist": dict(zip(_DIST_NAMES, cam.dist, strict=True)),
        "std": cal.std.to_dict(),
        "std_note": STD_NOTE,
        "rms_px": cal.rms_px,
        "pattern": str(cal.pattern),
        "square_mm": cal.pattern.square_m * 1000.0,
        "views_used": len(cal.used_views),
        "views_total": len(cal.views),
        "per_view": [
            {
                "file": v.name,
                "error_px": v.error_px,
                "used": v.used,
                "reason": v.reason,
                "rvec": None if v.rvec is None else [float(a) for a in v.rvec],
                "tvec_m": None if v.tvec_m is None else [float(a) for a in v.tvec_m],
            }
            for v in cal.views
        ],
        "verification": check.to_dict(),
    }


# --- distortion figures (Figs. 5.5-5.7) ---------------------------------------------------


def distortion_field(
    camera: CameraModel, component: str, step_px: int = 20
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Where the lens moves the ideal pixels of a grid, for one component of the model.

    Args:
        camera: the model.
        component: "radial" (k1, k2, k3), "tangential" (p1, p2) or "complete".
        step_px: grid spacing.

    Returns:
        u, v (ideal pixels, 2-D grids) and du, dv (displacement to the distorted pixel, px).

    Raises:
        UsageError: another component.
    """
    k1, k2, p1, p2, k3 = camera.dist
    keep = {
        "radial": (k1, k2, 0.0, 0.0, k3),
        "tangential": (0.0, 0.0, p1, p2, 0.0),
        "complete": camera.dist,
    }
    if component not in keep:
        raise UsageError(f"component {component!r}: use radial, tangential or complete")
    part = CameraModel(
        camera.fx,
        camera.fy,
        camera.cx,
        camera.cy,
        camera.skew,
        keep[component],
        camera.width_px,
        camera.height_px,
    )
    u, v = np.meshgrid(
        np.arange(0, camera.width_px + 1, step_px, dtype=float),
        np.arange(0, camera.height_px + 1, step_px, dtype=float),
    )
    ideal = np.stack([u.ravel(), v.ravel()], axis=1)
    moved = part.distort_points(ideal) - ideal
    return u, v, moved[:, 0].reshape(u.shape), moved[:, 1].reshape(u.shape)


def _plot_distortion(cal: Calibration, component: str) -> plt.Figure:
    cam, std = cal.camera, cal.std
    u, v, du, dv = distortion_field(cam, component, step_px=40)
    uc, vc, duc, dvc = distortion_field(cam, component, step_px=8)
    mag = np.hypot(duc, dvc)
    fig, ax = plt.subplots(figsize=(7.5, 6.2))
    ax.quiver(u, v, du, dv, angles="xy", scale_units="xy", scale=1, color="tab:blue", width=0.003)
    if mag.max() > 0:
        levels = np.unique(np.round(np.linspace(0, mag.max(), 9)[1:], 2))
        contours = ax.contour(uc, vc, mag, levels=levels, colors="tab:gray", linewidths=0.8)
        ax.clabel(contours, fmt="%.2g", fontsize=7)
    ax.plot(
        cam.width_px / 2 - 0.5,
        cam.height_px / 2 - 0.5,
        "x",
        color="tab:red",
        ms=9,
        label="image centre",
    )
    ax.plot(cam.cx, cam.cy, "o", mfc="none", color="tab:green", ms=9, label="principal point")
    ax.set_xlim(0, cam.width_px)
    ax.set_ylim(cam.height_px, 0)
    ax.set_aspect("equal")
    ax.set_xlabel("x (px)")
    ax.set_ylabel("y (px)")
    ax.legend(loc="lower right", fontsize=7)
    k = dict(zip(_DIST_NAMES, cam.dist, strict=True))
    s = dict(zip(_DIST_NAMES, std.dist, strict=True))
    if component == "radial":
        coeffs = (
            f"k1 {k['k1']:.4g} ± {s['k1']:.2g}, k2 {k['k2']:.4g} ± {s['k2']:.2g}, "
            f"k3 {k['k3']:.4g} ± {s['k3']:.2g}"
        )
    elif component == "tangential":
        coeffs = f"p1 {k['p1']:.3g} ± {s['p1']:.2g}, p2 {k['p2']:.3g} ± {s['p2']:.2g}"
    else:
        coeffs = ", ".join(f"{n} {k[n]:.3g}" for n in _DIST_NAMES)
    ax.set_title(
        f"{component.capitalize()} component of the distortion model "
        f"(max {mag.max():.2f} px; contours in px)\n"
        f"f = [{cam.fx:.1f}, {cam.fy:.1f}] ± [{std.fx:.2f}, {std.fy:.2f}], "
        f"c = [{cam.cx:.1f}, {cam.cy:.1f}] ± [{std.cx:.2f}, {std.cy:.2f}]\n{coeffs} (± 1 std)",
        fontsize=8,
    )
    return fig


# --- extrinsics (Figs. 5.3-5.4) -----------------------------------------------------------


def _board_outline(cal: Calibration) -> np.ndarray:
    """The printed squares' outline in the board frame, (5, 3) metres (closed)."""
    p = cal.pattern
    s = p.square_m
    x0, y0, x1, y1 = -s, -s, p.cols * s, p.rows * s
    return np.array([[x0, y0, 0], [x1, y0, 0], [x1, y1, 0], [x0, y1, 0], [x0, y0, 0]])


def _frustum(cam: CameraModel, depth_m: float) -> list[np.ndarray]:
    """Lines of the camera's field of view out to depth_m, in the camera frame."""
    corners = np.array(
        [[0, 0], [cam.width_px, 0], [cam.width_px, cam.height_px], [0, cam.height_px], [0, 0]],
        dtype=float,
    )
    far = cam.without_distortion().unproject(corners) * depth_m
    lines = [far]
    lines += [np.array([[0.0, 0.0, 0.0], f]) for f in far[:4]]
    return lines


def _to_plot(p: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Camera frame (x right, y down, z forward) -> plot axes (x, z, -y): z into the plot, up."""
    p = np.atleast_2d(p)
    return p[:, 0], p[:, 2], -p[:, 1]


def _equal_3d(ax, points: np.ndarray) -> None:
    lo, hi = points.min(axis=0), points.max(axis=0)
    centre, half = (lo + hi) / 2, (hi - lo).max() / 2 * 1.05
    ax.set_xlim(centre[0] - half, centre[0] + half)
    ax.set_ylim(centre[1] - half, centre[1] + half)
    ax.set_zlim(centre[2] - half, centre[2] + half)


def _plot_extrinsics_camera(cal: Calibration) -> plt.Figure:
    fig = plt.figure(figsize=(7, 6))
    ax = fig.add_subplot(projection="3d")
    outline = _board_outline(cal)
    shown = []
    colours = plt.cm.tab20(np.linspace(0, 1, max(len(cal.used_views), 2)))
    for colour, view in zip(colours, cal.used_views, strict=False):
        pts = outline @ view.rotation.T + view.tvec_m
        ax.plot(*_to_plot(pts), color=colour)
        face = np.column_stack(_to_plot(pts[:4]))
        ax.add_collection3d(Poly3DCollection([face], facecolor=colour, alpha=0.25))
        ax.text(*(a[0] for a in _to_plot(pts[0])), str(view.index + 1), fontsize=7)
        shown.append(np.column_stack(_to_plot(pts)))
    depth = 0.25 * max(float(np.median([v.tvec_m[2] for v in cal.used_views])), 0.1)
    for line in _frustum(cal.camera, depth):
        ax.plot(*_to_plot(line), color="black", lw=1)
        shown.append(np.column_stack(_to_plot(line)))
    _equal_3d(ax, np.concatenate(shown))
    ax.set_xlabel("x (m)")
    ax.set_ylabel("z (m)")
    ax.set_zlabel("-y (m)")
    ax.set_title("Extrinsic parameters (camera-centred)", fontsize=10)
    return fig


def _plot_extrinsics_world(cal: Calibration) -> plt.Figure:
    fig = plt.figure(figsize=(7, 6))
    ax = fig.add_subplot(projection="3d")
    outline = _board_outline(cal)
    ax.plot(outline[:, 0], outline[:, 1], outline[:, 2], color="black", lw=1.5)
    ax.add_collection3d(Poly3DCollection([outline[:4]], facecolor="tab:gray", alpha=0.4))
    shown = [outline]
    depth = 0.25 * max(float(np.median([v.tvec_m[2] for v in cal.used_views])), 0.1)
    colours = plt.cm.tab20(np.linspace(0, 1, max(len(cal.used_views), 2)))
    for colour, view in zip(colours, cal.used_views, strict=False):
        R, t = view.rotation, view.tvec_m
        for line in _frustum(cal.camera, depth):
            board = (line - t) @ R  # camera -> board frame: R^T (p - t)
            ax.plot(board[:, 0], board[:, 1], board[:, 2], color=colour, lw=1)
            shown.append(board)
        centre = -R.T @ t
        ax.text(centre[0], centre[1], centre[2], str(view.index + 1), fontsize=7)
    _equal_3d(ax, np.concatenate(shown))
    ax.invert_zaxis()  # the board's z points away from the cameras
    ax.set_xlabel("X board (m)")
    ax.set_ylabel("Y board (m)")
    ax.set_zlabel("Z board (m)")
    ax.set_title("Extrinsic parameters (board-centred)", fontsize=10)
    return fig


# --- reprojection errors ------------------------------------------------------------------


def _residuals(cal: Calibration) -> list[np.ndarray]:
    """Detected minus reprojected corners of every used view, (N, 2) px each."""
    obj = cal.pattern.object_points()
    return [
        v.corners_px - cal.camera.project(obj @ v.rotation.T + v.tvec_m) for v in cal.used_views
    ]


def _plot_errors(cal: Calibration) -> plt.Figure:
    fig, (bars, scatter) = plt.subplots(1, 2, figsize=(11, 4.2))
    index = np.arange(1, len(cal.views) + 1)
    errors = [v.error_px if v.used else 0.0 for v in cal.views]
    colours = ["tab:blue" if v.used else "tab:gray" for v in cal.views]
    bars.bar(index, errors, color=colours)
    for v in cal.views:
        if not v.used:
            bars.text(v.index + 1, 0, "x", ha="center", va="bottom", color="tab:red")
    bars.axhline(cal.rms_px, color="tab:red", lw=1, ls="--", label=f"RMS {cal.rms_px:.3f} px")
    bars.xaxis.set_major_locator(MaxNLocator(integer=True))
    bars.set_xlabel("view (x: not used)")
    bars.set_ylabel("RMS reprojection error (px)")
    bars.set_title("Reprojection error per view", fontsize=10)
    bars.legend(fontsize=8)
    for k, r in enumerate(_residuals(cal)):
        scatter.plot(r[:, 0], r[:, 1], "+", ms=4, color=plt.cm.tab20(k % 20))
    scatter.set_aspect("equal", adjustable="datalim")
    scatter.set_xlabel("x residual (px)")
    scatter.set_ylabel("y residual (px)")
    scatter.set_title("Reprojection error of every corner (one colour per view)", fontsize=10)
    return fig


# --- the report ---------------------------------------------------------------------------


def _markdown(cal: Calibration, check: Verification, figures: list[Path]) -> str:
    cam = cal.camera
    lines = [
        "# Camera calibration",
        "",
        f"{len(cal.used_views)} of {len(cal.views)} views of a {cal.pattern} chessboard "
        f"(inner corners, squares of {cal.pattern.square_m * 1000:g} mm), image "
        f"{cam.width_px} x {cam.height_px} px; RMS reprojection error {cal.rms_px:.4f} px.",
        "",
        "## Internal parameters (as the thesis's Table 5.1)",
        "",
        _parameters(cal),
        "",
        STD_NOTE,
        "",
        "## Verification",
        "",
        "Each detected corner, undistorted, on its ray at the depth its view's extrinsics give it "
        "(eq. 2.22-2.24), compared with the board:",
        "",
        table(
            ("Check", "RMS (mm)", "Max (mm)"),
            [
                (
                    f"adjacent corners vs the {cal.pattern.square_m * 1000:g} mm square",
                    f"{check.adjacent_rms_mm:.4f}",
                    f"{check.adjacent_max_mm:.4f}",
                ),
                (
                    "the two board diagonals",
                    f"{check.diagonal_rms_mm:.4f}",
                    f"{check.diagonal_max_mm:.4f}",
                ),
                (
                    "distance from a plane fitted per view",
                    f"{check.plane_rms_mm:.4f}",
                    f"{check.plane_max_mm:.4f}",
                ),
            ],
        ),
        "",
        "## Views",
        "",
        _views(cal),
        "",
        "## Figures",
        "",
    ]
    lines += [f"![{p.stem}]({p.name})" for p in figures]
    return "\n".join(lines) + "\n"


def _parameters(cal: Calibration) -> str:
    """The table of internal parameters with one and three standard deviations."""
    cam, std = cal.camera, cal.std
    params = [
        ("Focal length (f)", (cam.fx, cam.fy), (std.fx, std.fy), 3),
        ("Principal point", (cam.cx, cam.cy), (std.cx, std.cy), 3),
        ("Skew coefficient", (cam.skew,), None, 5),
        ("Distortions (k1 k2 p1 p2 k3)", cam.dist, std.dist, 5),
    ]

    def vec(values, decimals: int) -> str:
        return "[" + " ".join(f"{v:.{decimals}f}" for v in values) + "]"

    rows = []
    for name, values, errs, decimals in params:
        if errs is None:
            one = three = "[0.00000] (not estimated)"
        else:
            one, three = vec(errs, decimals), vec([3 * e for e in errs], decimals)
        rows.append((name, vec(values, decimals), one, three))
    header = ("Parameter", "Value", "± 1 std", "± 3 std (Bouguet's, Table 5.1's column)")
    return table(header, rows)


def _views(cal: Calibration) -> str:
    """The table of views: used or not, error, distance and the reason."""
    rows = []
    for v in cal.views:
        err = f"{v.error_px:.4f}" if v.error_px is not None else ""
        dist = f"{np.linalg.norm(v.tvec_m):.3f}" if v.tvec_m is not None else ""
        rows.append((v.index + 1, v.name, "yes" if v.used else "no", err, dist, v.reason))
    return table(("#", "File", "Used", "Error (px)", "Distance (m)", "Reason"), rows)


def write_calibration_report(out_dir: Path, cal: Calibration, check: Verification) -> list[Path]:
    """Write camera.json, camera.yml, report.md and the figures into ``out_dir``, whole or not
    at all (:class:`~navigation.io.NewRunFolder`: an earlier ``calibrate`` run there is
    replaced).

    Returns:
        The paths written, where they are once the folder is in place.

    Raises:
        DatasetWriteError: when the folder cannot take the run (a file, a folder mailbot did
            not write, a run of another command) or a file cannot be written.
    """
    new = NewRunFolder(out_dir, COMMAND)
    with new as out:
        # NaN stays allowed: a standard deviation of a degenerate set of views may be one
        camera_json = out.json("camera.json", calibration_dict(cal, check), allow_nan=True)
        with tempfile.TemporaryDirectory() as plain:
            # OpenCV's FileStorage crashes on a name that is not UTF-8: it writes a plain one
            cal.camera.save_opencv_yaml(Path(plain) / "camera.yml")
            yml = (Path(plain) / "camera.yml").read_text(encoding="utf-8")
        camera_yml = out.text("camera.yml", yml)
        figures = [
            out.figure("distortion_radial.png", _plot_distortion(cal, "radial")),
            out.figure("distortion_tangential.png", _plot_distortion(cal, "tangential")),
            out.figure("distortion_complete.png", _plot_distortion(cal, "complete")),
            out.figure("extrinsics_camera.png", _plot_extrinsics_camera(cal)),
            out.figure("extrinsics_world.png", _plot_extrinsics_world(cal)),
            out.figure("reprojection_errors.png", _plot_errors(cal)),
        ]
        report = out.text("report.md", _markdown(cal, check, figures))
    return [new.final(p) for p in (camera_json, camera_yml, report, *figures)]
