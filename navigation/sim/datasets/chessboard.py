"""The ``chessboard`` data set: calibration views of a simulated chessboard
(:mod:`navigation.sim.chessboard`) as ``chessboard_NNNN.png`` plus ``labels.jsonl``, with the
true camera, board pose and corners. The same seed gives the same bytes.
"""

from collections.abc import Callable, Iterable
from pathlib import Path

from navigation.sim.chessboard import ChessboardView, check_pattern, chessboard_view
from navigation.sim.datasets.writer import DatasetSummary, DatasetWriter
from vision.camera import THESIS_CAMERA, CameraModel

__all__ = ["write_chessboard_dataset"]


def _label(rel: str, view: ChessboardView, camera: CameraModel, seed: int) -> dict:
    cols, rows = view.pattern
    return {
        "image": rel,
        "pattern": f"{cols}x{rows}",
        "square_mm": view.square_mm,
        "corner_order": f"index r * {cols} + c is the inner corner (c, r, 0) * square_mm in the "
        "board frame (x along a row, y down the columns, z into the board)",
        "camera": camera.to_dict(),
        "board_pose": {
            "frame": "camera (x right, y down, z forward); p_cam = R(rvec) p_board + tvec_m",
            "rvec": [float(v) for v in view.pose.rvec],
            "tvec_m": [float(v) for v in view.pose.tvec_m],
        },
        "corners_px": [[float(x), float(y)] for x, y in view.corners_px],
        "imaging": {
            "blur_sigma_px": view.imaging.blur_sigma_px,
            "noise_sigma": view.imaging.noise_sigma,
        },
        "seed": seed,
    }


def write_chessboard_dataset(
    out_dir: Path,
    frames: int,
    seed: int,
    *,
    camera: CameraModel = THESIS_CAMERA,
    pattern: tuple[int, int] = (9, 6),
    square_mm: float = 25.0,
    progress: Callable[[Iterable, int], Iterable] | None = None,
) -> DatasetSummary:
    """Write ``frames`` chessboard views as ``out_dir/chessboard_NNNN.png`` plus ``labels.jsonl``.

    Each label line holds the image, ``pattern`` ("9x6", inner corners), ``square_mm``, the
    true camera (intrinsics, distortion, image size), the board pose (``rvec``, ``tvec_m``,
    camera frame), the true corners in pixels (OpenCV's order) and the view's seed, which
    regenerates it with :func:`navigation.sim.chessboard.chessboard_view`.

    Args:
        out_dir: the folder; an earlier data set there is replaced once this one is complete.
        frames: views, >= 1.
        seed: >= 0.
        camera: the camera that takes them.
        pattern: (cols, rows) inner corners.
        square_mm: side of a square.
        progress: wraps the views' iterable, given their count (a progress bar).

    Returns:
        The folder, its labels and the number of views under ``"chessboard"``.

    Raises:
        DatasetWriteError: when the folder or a file cannot be written.
        UsageError: for frames < 1, a negative seed, or a bad pattern or square size.
    """
    writer = DatasetWriter(out_dir, "chessboard", frames, seed, progress=progress)
    pattern = check_pattern(pattern, square_mm)
    jobs = list(enumerate(int(c.generate_state(1)[0]) for c in writer.seeds()))
    with writer as w:
        for i, view_seed in w.progress(jobs):
            rel = f"chessboard_{i:04d}.png"
            view = chessboard_view(view_seed, camera, pattern, square_mm)
            w.add(rel, view.image, _label(rel, view, camera, view_seed))
    return w.summary
