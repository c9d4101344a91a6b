"""Preparing a rectified doorplate crop for OCR: find the line of text and present it well.

Every engine reads what :func:`prepare_line` makes of a grey uint8 (H, W) crop, so they see the
same text: contrast stretched (and flipped to dark on light), the text line found among the
connected components and everything else painted out, the line resized once to a standard cap
height, optionally sharpened, bordered in white and binarised again. The steps and their
reasons: ``docs/ocr.md``. Imports nothing of :mod:`vision.ocr`.
"""

from dataclasses import dataclass

import cv2
import numpy as np

from vision.errors import ImageError

__all__ = ["Glyph", "PreparedLine", "check_crop", "prepare_line"]

_MIN_SIDE_PX = 8
_MIN_CONTRAST = 24  # grey levels between the 0.5th and 99.5th percentiles


@dataclass(frozen=True)
class Glyph:
    """A connected component of ink in the prepared line (pixels of the prepared image).

    Attributes:
        x, y, w, h: bounding box, px (x, y: top-left column and row).
        area_px: ink pixels.
        label: the component's label in :attr:`PreparedLine.labels`.
    """

    x: int
    y: int
    w: int
    h: int
    area_px: int
    label: int


@dataclass(frozen=True)
class PreparedLine:
    """One line of text, ready for an engine.

    Attributes:
        grey: uint8 (H, W), text dark on white, cap height about ``cap_height_px``, padded.
        ink: bool (H, W), the binarised text.
        labels: int32 (H, W), connected components of ``ink`` (0: background).
        glyphs: the components that belong to the line, left to right.
        cap_height_px: the measured cap height in ``grey``, px.
        baseline_px: the row of the baseline in ``grey``.
        scale: the factor by which the crop was resized.
        inverted: the crop had light text on a dark face.
    """

    grey: np.ndarray
    ink: np.ndarray
    labels: np.ndarray
    glyphs: tuple[Glyph, ...]
    cap_height_px: float
    baseline_px: float
    scale: float
    inverted: bool

    @property
    def empty(self) -> bool:
        """No text was found."""
        return not self.glyphs


def check_crop(crop: object) -> np.ndarray:
    """Validate a crop given to OCR and return it as a grey uint8 (H, W) array.

    Args:
        crop: the crop, a numpy uint8 array (H, W) or (H, W, 1).

    Returns:
        The crop as (H, W) (a view of it when it had one channel).

    Raises:
        ImageError: not a numpy array, not uint8, not grey, or smaller than 8 x 8 px.
    """
    if not isinstance(crop, np.ndarray):
        raise ImageError(f"crop is a {type(crop).__name__}; give a numpy uint8 array (H, W)")
    if crop.dtype != np.uint8:
        raise ImageError(
            f"crop is {crop.dtype}; give uint8 (e.g. np.clip(crop, 0, 255).astype(np.uint8))"
        )
    if crop.ndim == 3 and crop.shape[2] == 1:
        crop = crop[:, :, 0]
    if crop.ndim != 2:
        raise ImageError(
            f"crop has shape {crop.shape}; give a grey (H, W) image "
            "(cv2.cvtColor(crop, cv2.COLOR_BGR2GRAY) for a colour one)"
        )
    if min(crop.shape) < _MIN_SIDE_PX:
        raise ImageError(
            f"crop is {crop.shape[1]} x {crop.shape[0]} px; give at least "
            f"{_MIN_SIDE_PX} x {_MIN_SIDE_PX} (the whole plate, not one letter)"
        )
    return crop


def _normalise(grey: np.ndarray) -> tuple[np.ndarray, bool] | None:
    """Stretched to 0..255 with dark text; None when the crop is flat (no text can be there)."""
    lo, hi = np.percentile(grey, (0.5, 99.5))
    if hi - lo < _MIN_CONTRAST:
        return None
    out = np.clip((grey.astype(np.float32) - lo) * (255.0 / (hi - lo)), 0, 255).astype(np.uint8)
    t, _ = cv2.threshold(out, 0, 255, cv2.THRESH_BINARY + cv2.THRESH_OTSU)
    inverted = bool(np.count_nonzero(out <= t) > out.size / 2)
    if inverted:
        out = 255 - out
    return out, inverted


def _components(ink: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    n, labels, stats, _ = cv2.connectedComponentsWithStats(ink.astype(np.uint8), connectivity=8)
    return labels, stats[1:n]  # stats rows: x, y, w, h, area; label = row + 1


def _find_line(stats: np.ndarray, shape: tuple[int, int]) -> tuple[list[int], float, float] | None:
    """The components (row indices of ``stats``) of the main text line, its cap height and
    baseline row; None when there is no line."""
    h_img, w_img = shape
    boxes = [
        (i, x, y, w, h, a)
        for i, (x, y, w, h, a) in enumerate(stats.tolist())
        # not touching the edge (border, wall), not spanning half the crop (a frame), not a speck
        if x > 0 and y > 0 and x + w < w_img and y + h < h_img and w <= 0.5 * w_img and a >= 2
    ]
    if not boxes:
        return None
    heights = sorted(b[4] for b in boxes)
    h_ref = heights[min(len(heights) - 1, (3 * len(heights)) // 4)]
    main = sorted((b for b in boxes if b[4] >= 0.55 * h_ref), key=lambda b: b[2] + b[4] / 2)
    # rows: main components whose vertical centres agree within half a cap height
    rows: list[list[tuple]] = []
    centre = 0.0
    for b in main:
        c = b[2] + b[4] / 2
        if rows and abs(c - centre) <= 0.5 * h_ref:
            rows[-1].append(b)
            centre += (c - centre) / len(rows[-1])
        else:
            rows.append([b])
            centre = c
    row = max(rows, key=lambda r: sum(b[3] for b in r))
    cap = float(np.median([b[4] for b in row]))
    baseline = float(np.median([b[2] + b[4] for b in row]))
    band_lo, band_hi = baseline - 1.5 * cap, baseline + 0.25 * cap
    min_area = max(2.0, 0.012 * cap * cap)
    keep = [
        b
        for b in boxes
        if band_lo <= b[2] + b[4] / 2 <= band_hi and b[4] <= 1.9 * cap and b[5] >= min_area
    ]
    keep.sort(key=lambda b: b[1])
    return [b[0] for b in keep], cap, baseline


def prepare_line(
    crop: np.ndarray, cap_height_px: float = 32.0, sharpen: float = 0.0
) -> PreparedLine:
    """Find the line of text in a crop and scale it to a standard cap height (see the module
    docstring for the steps).

    Args:
        crop: grey uint8 (H, W): the rectified plate, text dark on light or light on dark.
        cap_height_px: the cap height the line is scaled to, px.
        sharpen: strength of an unsharp mask (Gaussian of 0.15 cap heights) applied after
            upscaling by more than 1.5x, to undo the blur of interpolation (0: none).

    Returns:
        The prepared line; ``empty`` when the crop is flat or has no line of text.

    Raises:
        ImageError: from :func:`check_crop`.
    """
    grey = check_crop(crop)
    norm = _normalise(grey)
    blank = np.full((8, 8), 255, np.uint8)
    nothing = PreparedLine(blank, blank < 0, np.zeros((8, 8), np.int32), (), 0.0, 0.0, 1.0, False)
    if norm is None:
        return nothing
    g0, inverted = norm
    # analyse at a height of at least 96 px: tiny crops binarise into blobs
    pre = max(1.0, 96.0 / g0.shape[0])
    g = cv2.resize(g0, None, fx=pre, fy=pre, interpolation=cv2.INTER_CUBIC) if pre > 1 else g0
    _, ink = cv2.threshold(g, 0, 255, cv2.THRESH_BINARY_INV + cv2.THRESH_OTSU)
    labels, stats = _components(ink)
    line = _find_line(stats, g.shape)
    if line is None or not line[0]:
        return nothing
    keep, cap, _ = line
    # the line's box with a margin, in the crop's pixels (cut from the crop itself, so that
    # the final image is interpolated once)
    sel = stats[keep]
    m = 0.15 * cap
    x0 = max(0, int((sel[:, 0].min() - m) / pre))
    y0 = max(0, int((sel[:, 1].min() - m) / pre))
    x1 = min(g0.shape[1], int(np.ceil(((sel[:, 0] + sel[:, 2]).max() + m) / pre)))
    y1 = min(g0.shape[0], int(np.ceil(((sel[:, 1] + sel[:, 3]).max() + m) / pre)))
    s = float(np.clip(cap_height_px * pre / cap, 0.25, 12.0))
    size = (max(1, round((x1 - x0) * s)), max(1, round((y1 - y0) * s)))
    interp = cv2.INTER_LANCZOS4 if s > 1 else cv2.INTER_AREA
    big = cv2.resize(g0[y0:y1, x0:x1], size, interpolation=interp)
    # paint everything but the line in the background colour (with the anti-aliased fringe)
    lut = np.ones(len(stats) + 1, np.uint8)
    lut[0] = 0
    lut[np.array(keep) + 1] = 0
    other = lut[labels]
    if other.any():
        other = cv2.dilate(other, np.ones((3, 3), np.uint8))
        a0, a1 = round(y0 * pre), round(y1 * pre)
        b0, b1 = round(x0 * pre), round(x1 * pre)
        mask = cv2.resize(other[a0:a1, b0:b1], size, interpolation=cv2.INTER_NEAREST)
        big[mask > 0] = 255
    if sharpen > 0 and s > 1.5:
        f = big.astype(np.float32)
        blur = cv2.GaussianBlur(f, (0, 0), 0.15 * cap_height_px)
        big = np.clip(f + sharpen * (f - blur), 0, 255).astype(np.uint8)
    pad = max(4, round(0.5 * cap_height_px))
    big = cv2.copyMakeBorder(big, pad, pad, pad, pad, cv2.BORDER_CONSTANT, value=255)
    t, _ = cv2.threshold(big, 0, 255, cv2.THRESH_BINARY + cv2.THRESH_OTSU)
    ink2 = big <= t
    labels2, stats2 = _components(ink2)
    line2 = _find_line(stats2, big.shape)
    if line2 is None or not line2[0]:
        return nothing
    keep2, cap2, base2 = line2
    glyphs = tuple(Glyph(*(int(v) for v in stats2[i]), label=i + 1) for i in keep2)
    return PreparedLine(big, ink2, labels2, glyphs, cap2, base2, s, inverted)
