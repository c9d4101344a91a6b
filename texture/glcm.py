"""Grey-level co-occurrence matrices (GLCM), for a whole image or for every block of it at once.

Four symmetric matrices per region, in the directions 0, 45, 90 and 135 degrees of Haralick
(1973) and the thesis's eq. 4.1-4.4, in image coordinates (row down, column right). Pairs never
cross a block boundary, and each pair is counted as (i, j) and as (j, i), as in the thesis's
Fig. 4.2. Which neighbour each direction means, and how it maps onto scikit-image's and
mahotas's angles, is in ``docs/texture.md``.
"""

from dataclasses import dataclass

import cv2
import numpy as np

from texture._validate import check_quantised
from texture.errors import ImageInputError

__all__ = ["DIRECTIONS_DEG", "BlockGrid", "block_glcm", "block_grid", "glcm"]

DIRECTIONS_DEG: tuple[int, ...] = (0, 45, 90, 135)

# (row step, column step) per unit distance, in the order of DIRECTIONS_DEG.
_STEPS: tuple[tuple[int, int], ...] = ((0, 1), (-1, 1), (-1, 0), (-1, -1))


@dataclass(frozen=True)
class BlockGrid:
    """Where the blocks of an image lie.

    Attributes:
        block_px: side of a square block in pixels.
        rows: number of block rows.
        cols: number of block columns.
        image_shape: (height, width) of the image the grid was laid on; a remainder narrower than
            a block at the right or bottom edge is not covered.
    """

    block_px: int
    rows: int
    cols: int
    image_shape: tuple[int, int]

    @property
    def n_blocks(self) -> int:
        """The number of blocks, rows x cols."""
        return self.rows * self.cols

    def origins_xy(self) -> np.ndarray:
        """Top-left pixel (x, y) of every block, row-major order, shape (n_blocks, 2), int."""
        ys, xs = np.mgrid[0 : self.rows, 0 : self.cols]
        return np.stack([xs.ravel(), ys.ravel()], axis=1) * self.block_px


def block_grid(image_shape: tuple[int, ...], block_px: int) -> BlockGrid:
    """Lay a grid of ``block_px`` square blocks on an image, from its top-left corner.

    Args:
        image_shape: the image's shape, (height, width, ...).
        block_px: block side in pixels, at least 2.

    Returns:
        The grid; a remainder narrower than a block at the right or bottom is left out.

    Raises:
        ImageInputError: when the block is smaller than 2 px or larger than the image.
    """
    height, width = int(image_shape[0]), int(image_shape[1])
    if int(block_px) < 2:
        raise ImageInputError(f"block size {block_px} px is too small; use at least 2 px")
    if block_px > height or block_px > width:
        raise ImageInputError(
            f"block size {block_px} px is larger than the image ({width} x {height} px); "
            "use a smaller block or a larger image"
        )
    return BlockGrid(int(block_px), height // block_px, width // block_px, (height, width))


# OpenCV's histogram counts 16-bit codes several times faster than np.bincount, exactly while
# a bin stays below 2**24 (it accumulates in float32); larger regions fall back to np.bincount.
_CODES_PER_CALL = 1 << 16
_EXACT_FLOAT32 = 1 << 24


def _histogram(codes: np.ndarray, bins: int) -> np.ndarray:
    """Counts of integer codes 0 .. bins-1 (uint16 array, any shape) -> int64 (bins,)."""
    if codes.size < _EXACT_FLOAT32:
        flat = np.ascontiguousarray(codes).reshape(1, -1)
        return cv2.calcHist([flat], [0], None, [bins], [0, bins]).ravel().astype(np.int64)
    return np.bincount(codes.ravel(), minlength=bins)


def _counts(stack: np.ndarray, levels: int, distance: int) -> np.ndarray:
    """Symmetric co-occurrence counts for a stack (n, h, w) -> int64 (n, 4, levels, levels).

    Each pixel pair gets a code (block, i, j); one histogram per direction counts the matrices
    of as many blocks as 16-bit codes can hold, so there is no loop over blocks or pixels.
    """
    n, h, w = stack.shape
    if distance < 1 or distance >= min(h, w):
        raise ImageInputError(
            f"distance {distance} px leaves no pixel pairs in a {w} x {h} px region; "
            f"use a distance from 1 to {min(h, w) - 1}"
        )
    cells = levels * levels
    per_call = max(1, _CODES_PER_CALL // cells)
    values = stack.astype(np.uint16)
    counts = np.empty((n, 4, levels, levels), dtype=np.int64)
    for k, (dr, dc) in enumerate(_STEPS):
        dr, dc = dr * distance, dc * distance
        r0, r1 = max(0, -dr), h - max(0, dr)
        c0, c1 = max(0, -dc), w - max(0, dc)
        pairs = values[:, r0:r1, c0:c1] * np.uint16(levels)
        pairs += values[:, r0 + dr : r1 + dr, c0 + dc : c1 + dc]
        for first in range(0, n, per_call):
            last = min(n, first + per_call)
            offsets = (np.arange(last - first) * cells).astype(np.uint16)[:, None, None]
            hist = _histogram(pairs[first:last] + offsets, (last - first) * cells)
            counts[first:last, k] = hist.reshape(last - first, levels, levels)
    return counts + counts.transpose(0, 1, 3, 2)


def _normalise(counts: np.ndarray) -> np.ndarray:
    return counts / counts.sum(axis=(-2, -1), keepdims=True)


def glcm(image_q: np.ndarray, levels: int, distance: int = 1, normed: bool = True) -> np.ndarray:
    """Co-occurrence matrices of a whole quantised image in the four directions.

    Args:
        image_q: integer array (H, W) with values in 0 .. levels-1.
        levels: number of grey levels Ng.
        distance: pixel distance d >= 1.
        normed: divide each matrix by its sum (default); False returns the symmetric counts.

    Returns:
        float64 array (4, levels, levels) (int64 counts when ``normed`` is False), directions in
        the order 0, 45, 90, 135 degrees (docs/texture.md says which neighbour each means).

    Example:
        >>> img = np.array([[0, 0, 1, 1], [0, 0, 1, 1], [0, 2, 2, 2], [2, 2, 3, 3]])
        >>> glcm(img, 4, normed=False)[0]  # the thesis's Fig. 4.2
        array([[4, 2, 1, 0],
               [2, 4, 0, 0],
               [1, 0, 6, 1],
               [0, 0, 1, 2]])
    """
    check_quantised(image_q, levels)
    counts = _counts(image_q[None], int(levels), int(distance))[0]
    return _normalise(counts) if normed else counts


def block_glcm(
    image_q: np.ndarray, levels: int, block_px: int = 32, distance: int = 1, normed: bool = True
) -> tuple[np.ndarray, BlockGrid]:
    """Co-occurrence matrices of every ``block_px`` square block, all blocks in one pass.

    Args:
        image_q: integer array (H, W) with values in 0 .. levels-1.
        levels: number of grey levels Ng.
        block_px: block side in pixels.
        distance: pixel distance d, 1 .. block_px - 1.
        normed: divide each matrix by its sum (default).

    Returns:
        (matrices, grid): float64 array (n_blocks, 4, levels, levels), blocks in row-major order,
        and the :class:`BlockGrid` saying where each block lies.
    """
    check_quantised(image_q, levels)
    grid = block_grid(image_q.shape, block_px)
    b = grid.block_px
    cropped = image_q[: grid.rows * b, : grid.cols * b]
    stack = cropped.reshape(grid.rows, b, grid.cols, b).transpose(0, 2, 1, 3).reshape(-1, b, b)
    counts = _counts(stack, int(levels), int(distance))
    return (_normalise(counts) if normed else counts), grid
