"""Files in and out at navigation's edges: the one image reader (8-bit files as BGR or grey,
checked against a camera model) and the one writer of run and report folders.

    image = read_image(path)                       # BGR uint8 (H, W, 3)
    grey = read_image(path, colour="grey")         # uint8 (H, W)

    out = RunFolder(Path("out/eval"))              # created, with its parents
    out.json("results.json", results)              # UTF-8, non-ASCII kept as it is
    out.text("report.md", markdown)
    out.image("annotated/view_0000.png", bgr)      # raises when OpenCV cannot write it
    out.figure("trials.png", fig)                  # a matplotlib figure, closed afterwards

Every write failure is a :class:`~navigation.errors.DatasetWriteError` (also an ``OSError``)
that names the file and says what to do.
"""

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import cv2
import numpy as np

from navigation.errors import DatasetWriteError
from vision.camera import CameraModel
from vision.errors import ImageError

__all__ = ["RunFolder", "read_image"]

_TO_GREY = {3: cv2.COLOR_BGR2GRAY, 4: cv2.COLOR_BGRA2GRAY}
_TO_BGR = {4: cv2.COLOR_BGRA2BGR}
_REMEDY = "check that the disk is not full and that you may write there, or give another folder"


def read_image(
    path: Path,
    camera: CameraModel | None = None,
    colour: Literal["bgr", "grey"] = "bgr",
) -> np.ndarray:
    """An 8-bit image file as BGR uint8 (H, W, 3) or grey uint8 (H, W).

    Args:
        path: the image file (anything OpenCV decodes: PNG, JPEG, BMP, TIFF, ...).
        camera: if given, the image must have this camera model's size.
        colour: ``"bgr"`` (grey files are expanded, alpha dropped) or ``"grey"``.

    Raises:
        ImageError: a missing file, one that is not a readable image, not 8-bit, or of another
            size than the camera model's, naming the file and what to do.
    """
    path = Path(path)
    if not path.is_file():
        raise ImageError(f"{path}: no such image file")
    image = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    if image is None:
        raise ImageError(
            f"{path}: not a readable image (OpenCV cannot decode it); replace it with a PNG or "
            "JPEG, or leave it out"
        )
    if image.dtype != np.uint8:
        raise ImageError(f"{path}: {image.dtype} image; convert it to 8-bit first")
    if colour == "grey":
        if image.ndim == 3:
            image = cv2.cvtColor(image, _TO_GREY[image.shape[2]])
    elif image.ndim == 2:
        image = cv2.cvtColor(image, cv2.COLOR_GRAY2BGR)
    elif image.shape[2] in _TO_BGR:
        image = cv2.cvtColor(image, _TO_BGR[image.shape[2]])
    if camera is not None and (image.shape[1], image.shape[0]) != camera.size:
        raise ImageError(
            f"{path}: {image.shape[1]} x {image.shape[0]} px, but the camera model is "
            f"{camera.width_px} x {camera.height_px}; give the camera file of this camera and "
            "resolution (--camera)"
        )
    return image


@dataclass(frozen=True)
class RunFolder:
    """A folder that a run, an evaluation or a report is written into: created on
    construction (with its parents), every file in it written in one way.

    Names are relative to the folder and may hold subfolders (``"keyframes/00_centring.png"``),
    which are created as needed. Files already there are overwritten. A ``RunFolder`` is a
    frozen value (only its path), so it can be handed to worker processes.

    Args:
        path: the folder.

    Raises:
        DatasetWriteError: ``path`` is a file, or the folder cannot be created.
    """

    path: Path

    def __post_init__(self) -> None:
        object.__setattr__(self, "path", Path(self.path))
        _make_folder(self.path)

    def __truediv__(self, name: str) -> Path:
        return self.path / name

    def folder(self, name: str) -> "RunFolder":
        """The subfolder ``name``, created."""
        return RunFolder(self.path / name)

    def text(self, name: str, text: str) -> Path:
        """Write ``text`` to the file ``name`` in UTF-8.

        Returns:
            The file's path.

        Raises:
            DatasetWriteError: naming the file, when it cannot be written.
        """
        path = self._target(name)
        try:
            path.write_text(text, encoding="utf-8")
        except OSError as err:
            raise DatasetWriteError(f"{path}: cannot write ({err}); {_REMEDY}") from err
        return path

    def json(self, name: str, data: Any, *, indent: int = 2, allow_nan: bool = False) -> Path:
        """Write ``data`` as one JSON document and a newline, UTF-8, non-ASCII characters as
        they are (names with accents stay readable).

        Args:
            name: the file.
            data: anything :func:`json.dumps` takes.
            indent: spaces per level.
            allow_nan: write NaN and infinities as JavaScript does (not strict JSON); when
                false they raise ``ValueError``.

        Returns:
            The file's path.

        Raises:
            DatasetWriteError: naming the file, when it cannot be written.
        """
        text = json.dumps(data, indent=indent, ensure_ascii=False, allow_nan=allow_nan)
        return self.text(name, text + "\n")

    def image(self, name: str, image: np.ndarray) -> Path:
        """Write an image with OpenCV (the format from the name's suffix: PNG, JPEG, ...).

        Args:
            name: the file.
            image: uint8 grey (H, W) or BGR (H, W, 3).

        Returns:
            The file's path.

        Raises:
            DatasetWriteError: naming the file, when OpenCV cannot write it (``cv2.imwrite``
                returns false or raises).
        """
        path = self._target(name)
        try:
            ok = cv2.imwrite(str(path), image)
        except cv2.error as err:
            raise DatasetWriteError(
                f"{path}: OpenCV could not write the image ({err}); give a uint8 grey or BGR "
                "image and a .png or .jpg name"
            ) from err
        if not ok:
            raise DatasetWriteError(f"{path}: OpenCV could not write the image; {_REMEDY}")
        return path

    def figure(
        self, name: str, fig: Any, *, dpi: int = 110, bbox_inches: str | None = None
    ) -> Path:
        """Lay out a matplotlib figure, save it and close it (also when saving fails).

        Args:
            name: the file (the format from its suffix).
            fig: a :class:`matplotlib.figure.Figure`.
            dpi: resolution.
            bbox_inches: ``"tight"`` to crop the saved figure to what is drawn.

        Returns:
            The file's path.

        Raises:
            DatasetWriteError: naming the file, when it cannot be written.
        """
        import matplotlib.pyplot as plt  # only for figures: reading images needs no matplotlib

        path = self.path / name
        try:
            _make_folder(path.parent)
            fig.tight_layout()
            fig.savefig(path, dpi=dpi, bbox_inches=bbox_inches)
        except OSError as err:
            if isinstance(err, DatasetWriteError):
                raise
            raise DatasetWriteError(f"{path}: cannot write the figure ({err}); {_REMEDY}") from err
        finally:
            plt.close(fig)
        return path

    def _target(self, name: str) -> Path:
        path = self.path / name
        _make_folder(path.parent)
        return path


def _make_folder(path: Path) -> None:
    if path.exists() and not path.is_dir():
        raise DatasetWriteError(f"{path}: is a file, not a folder; give a folder to write into")
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise DatasetWriteError(f"{path}: cannot create the folder ({err}); {_REMEDY}") from err
