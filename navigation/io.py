"""Files in and out at navigation's edges: the one image reader (8-bit files as BGR or grey,
checked against a camera model).

    image = read_image(path)                       # BGR uint8 (H, W, 3)
    grey = read_image(path, colour="grey")         # uint8 (H, W)
"""

from pathlib import Path
from typing import Literal

import cv2
import numpy as np

from vision.camera import CameraModel
from vision.errors import ImageError

__all__ = ["read_image"]

_TO_GREY = {3: cv2.COLOR_BGR2GRAY, 4: cv2.COLOR_BGRA2GRAY}
_TO_BGR = {4: cv2.COLOR_BGRA2BGR}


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
