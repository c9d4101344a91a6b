"""Reading images from files: the one image reader of navigation."""

from pathlib import Path

import cv2
import numpy as np

from vision.camera import CameraModel
from vision.errors import ImageError

__all__ = ["read_image"]


def read_image(path: Path, camera: CameraModel | None = None) -> np.ndarray:
    """An 8-bit image file as BGR uint8 (H, W, 3), checked against the camera's size.

    Raises:
        ImageError: a file that is not a readable image, not 8-bit, or of another size than the
            camera model's, naming the file and what to do.
    """
    image = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    if image is None:
        raise ImageError(
            f"{path}: not a readable image (OpenCV cannot decode it); replace it with a PNG or "
            "JPEG, or leave it out of the labels"
        )
    if image.dtype != np.uint8:
        raise ImageError(f"{path}: a {image.dtype} image; convert it to 8-bit first")
    if image.ndim == 2:
        image = cv2.cvtColor(image, cv2.COLOR_GRAY2BGR)
    elif image.shape[2] == 4:
        image = cv2.cvtColor(image, cv2.COLOR_BGRA2BGR)
    if camera is not None and (image.shape[1], image.shape[0]) != camera.size:
        raise ImageError(
            f"{path}: {image.shape[1]} x {image.shape[0]} px, but the camera model is "
            f"{camera.width_px} x {camera.height_px}; give the camera file of this camera and "
            "resolution (--camera)"
        )
    return image
