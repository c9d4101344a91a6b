"""Image preprocessing of the thesis's Example 4, step 1: grey, equalised, quantised.

All functions are pure: arrays in, arrays out. They take 8-bit images as OpenCV loads them
(grey, BGR or BGRA) and raise :class:`texture.errors.ImageInputError` with the remedy for
anything else (16-bit, float, empty). :func:`preprocess` chains :func:`to_grey`,
:func:`equalise` and :func:`quantise` in the thesis's order.
"""

import cv2
import numpy as np

from texture._validate import check_grey_u8, check_levels, check_u8
from texture.errors import ImageInputError

__all__ = ["equalise", "preprocess", "quantise", "to_grey"]


def to_grey(image: np.ndarray) -> np.ndarray:
    """Convert an 8-bit image to grey.

    Args:
        image: uint8 array, (H, W) grey, (H, W, 3) BGR or (H, W, 4) BGRA as OpenCV loads them.

    Returns:
        uint8 array (H, W). A grey input is returned unchanged (not copied).

    Raises:
        ImageInputError: for another dtype or channel count.
    """
    check_u8(image, "image")
    if image.ndim == 2:
        return image
    if image.ndim == 3 and image.shape[2] == 3:
        return cv2.cvtColor(image, cv2.COLOR_BGR2GRAY)
    if image.ndim == 3 and image.shape[2] == 4:
        return cv2.cvtColor(image, cv2.COLOR_BGRA2GRAY)
    raise ImageInputError(f"image has shape {image.shape}; expected (H, W) grey or (H, W, 3) BGR")


def equalise(grey_u8: np.ndarray) -> np.ndarray:
    """Histogram-equalise a grey image (OpenCV's ``equalizeHist``, 256 bins).

    Args:
        grey_u8: uint8 array (H, W).

    Returns:
        uint8 array (H, W) whose cumulative histogram is close to linear.
    """
    check_grey_u8(grey_u8)
    return cv2.equalizeHist(grey_u8)


def quantise(grey_u8: np.ndarray, levels: int = 8) -> np.ndarray:
    """Quantise 256 grey values to ``levels`` equal-width bins.

    Value v maps to ``floor(v * levels / 256)``, so the result lies in 0 .. levels - 1; for
    levels = 8, 0-31 -> 0, 32-63 -> 1, ..., 224-255 -> 7.

    Args:
        grey_u8: uint8 array (H, W).
        levels: number of grey levels Ng, 2 to 256.

    Returns:
        uint8 array (H, W) with values in [0, levels).
    """
    check_grey_u8(grey_u8)
    check_levels(levels)
    return ((grey_u8.astype(np.uint16) * int(levels)) >> 8).astype(np.uint8)


def preprocess(image: np.ndarray, levels: int = 8, equalise_histogram: bool = True) -> np.ndarray:
    """Grey conversion, histogram equalisation and quantisation, in the thesis's order.

    Args:
        image: uint8 array, grey (H, W) or BGR (H, W, 3).
        levels: number of grey levels Ng of the result.
        equalise_histogram: set False to skip equalisation.

    Returns:
        uint8 array (H, W) with values in [0, levels).
    """
    grey = to_grey(image)
    if equalise_histogram:
        grey = equalise(grey)
    return quantise(grey, levels)
