"""Doorplates, steps 5 and 6 of :mod:`vision.plate.detect` on an upright crop: the writing on a
plate, and the glare that hides it.

Writing is dark marks of letter height inside the plate, clear of its outline, darker than
the face around them (:func:`writing`); glare is a stretch of a line of writing saturated over
the line's height and longer than a letter or two, or, with no writing left, a plate over half
saturated (:func:`glare`; :func:`assess_glare` for a crop that
:func:`vision.plate.rectify_plate` gives). Crops are uint8 grey (H, W) arrays.
"""

import math

import cv2
import numpy as np

from vision.errors import ImageError
from vision.plate.params import DEFAULT_PARAMS, Advice, GlareCheck, PlateParams

__all__ = ["assess_glare", "glare", "inner_of", "lines_of", "noise_sigma", "writing"]


def inner_of(crop: np.ndarray) -> np.ndarray:
    """A plate's inside, clear of its outline.

    Args:
        crop: uint8 (H, W) upright crop of the plate.

    Returns:
        A view of ``crop`` with 8 % of its height off the top and bottom and 4 % of its width
        off the sides (at least 1 px each).
    """
    h, w = crop.shape
    my, mx = max(1, round(0.08 * h)), max(1, round(0.04 * w))
    return crop[my : h - my, mx : w - mx]


def noise_sigma(pixels: np.ndarray) -> float:
    """Pixel noise of an image, robustly.

    The median absolute difference of horizontal neighbours (the upper median) is 0.954 sigma
    for white noise; the few edges do not move the median.

    Args:
        pixels: uint8 (H, W).

    Returns:
        Sigma in grey levels; 0 for an image under 2 px wide or empty.
    """
    if pixels.shape[0] == 0 or pixels.shape[1] < 2:
        return 0.0
    step = cv2.absdiff(pixels[:, 1:], pixels[:, :-1])
    counts = cv2.calcHist([step], [0], None, [256], [0, 256]).reshape(-1)  # exact below 2^24
    upper = int(np.searchsorted(np.cumsum(counts), step.size // 2, side="right"))
    return upper / 0.954


def writing(inner: np.ndarray, noise: float) -> tuple[np.ndarray, float]:
    """Dark marks on a plate: pieces of letter height (at least 12 % of the inside's, so not
    specks, dots or thin lines), clear of the edge of the inside (pieces touching it are the
    outline's blurred edge, or something beyond a wrong one), darker than the face around
    them (a local median, so that uneven light is no writing) by four noise sigmas (at least
    8 grey levels), and somewhere by eight (at least 16).

    Args:
        inner: uint8 (H, W), a plate's inside.
        noise: pixel noise in the image the plate comes from, grey levels.

    Returns:
        (the writing, uint8 (H, W) 0/1; the fraction of the inside it covers).
    """
    k = max(5, round(0.3 * inner.shape[0]) | 1)  # wider than a stroke
    # The depth below the local median is a whole number of grey levels: more than the
    # (float32) shallow threshold is more than its floor, at least the deep one its ceiling.
    shallow = min(math.floor(np.float32(max(4.0 * noise, 8.0))), 255)
    deep = math.ceil(np.float32(max(8.0 * noise, 16.0)))
    none = np.zeros(inner.shape, np.uint8), 0.0
    if deep > 255:
        return none
    # A local median is at most the local maximum: where nothing is deep below that, nothing
    # is below the median (most hypotheses looked at are blank: this spares the median).
    window = np.ones((k, k), np.uint8)
    if cv2.subtract(cv2.dilate(inner, window), inner).max() < deep:
        return none
    depth = cv2.subtract(cv2.medianBlur(inner, k), inner)  # 0 where lighter than the median
    ink = (depth > shallow).view(np.uint8)
    n, labels, stats, _ = cv2.connectedComponentsWithStats(ink, connectivity=8)
    if n <= 1:
        return none
    h, w = inner.shape
    x0, y0 = stats[:, cv2.CC_STAT_LEFT], stats[:, cv2.CC_STAT_TOP]
    x1, y1 = x0 + stats[:, cv2.CC_STAT_WIDTH], y0 + stats[:, cv2.CC_STAT_HEIGHT]
    dark = np.bincount(labels[depth >= deep], minlength=n) > 0
    tall = stats[:, cv2.CC_STAT_HEIGHT] >= max(3.0, 0.12 * h)  # letters, not specks or lines
    good = (x0 > 0) & (y0 > 0) & (x1 < w) & (y1 < h) & (stats[:, cv2.CC_STAT_AREA] >= 4)
    good &= dark & tall
    good[0] = False  # the background
    mask = good[labels].view(np.uint8)
    return mask, float(mask.mean())


def lines_of(marks: np.ndarray) -> list[tuple[int, int, float, float]]:
    """Lines of writing on a plate's inside.

    Runs of rows with writing, joined across gaps of up to a quarter of their height (accents
    above capitals leave such gaps); runs under 0.4 of the tallest (accents alone) dropped.

    Args:
        marks: uint8 (H, W) 0/1 writing, as :func:`writing` gives it.

    Returns:
        Per line, top to bottom: (first row, last row, and the first and last column the line
        would span if centred: its extent mirrored about the plate's centre, px).
    """
    w = marks.shape[1]
    rows = np.flatnonzero(marks.any(axis=1))
    if len(rows) == 0:
        return []
    runs = [[rows[0], rows[0]]]
    for r in rows[1:]:
        if r == runs[-1][1] + 1:
            runs[-1][1] = r
        else:
            runs.append([r, r])
    merged = [runs[0]]
    for r0, r1 in runs[1:]:
        p0, p1 = merged[-1]
        if r0 - p1 - 1 <= max(2, 0.25 * max(p1 - p0 + 1, r1 - r0 + 1)):
            merged[-1][1] = r1
        else:
            merged.append([r0, r1])
    tallest = max(r1 - r0 + 1 for r0, r1 in merged)
    out = []
    for r0, r1 in merged:
        if r1 - r0 + 1 >= 0.4 * tallest:
            cols = np.flatnonzero(marks[r0 : r1 + 1].any(axis=0))
            reach = float(np.abs(cols + 0.5 - w / 2).max())
            out.append((int(r0), int(r1), w / 2 - reach, w / 2 + reach))
    return out


def glare(inner: np.ndarray, marks: np.ndarray, params: PlateParams) -> GlareCheck:
    """Glare on a plate's inside (step 6 of the search, ``docs/doorplates.md``).

    On a line of writing, within the columns it would span if centred (so that a blob over one
    end of a name counts, and the empty margins beside a short line do not), a stretch of
    columns saturated over the line's height (its middle 80 %) longer than glare_run_frac line
    heights. With no writing left: glare when over half the plate is saturated.

    Args:
        inner: uint8 (H, W), a plate's inside.
        marks: its writing, as :func:`writing` gives it.
        params: saturation_level and glare_run_frac.

    Returns:
        The :class:`GlareCheck`; its advice is to move when writing is left away from the
        hidden stretches (a local highlight), else to change the exposure.
    """
    w = inner.shape[1]
    sat = inner >= params.saturation_level
    sat_frac = float(sat.mean())
    if not sat.any():
        return GlareCheck(False, None, 0.0, 0.0)
    lines = lines_of(marks)
    if not lines:
        if sat_frac < 0.5:
            return GlareCheck(False, None, sat_frac, 0.0)
        return GlareCheck(True, Advice.CHANGE_EXPOSURE, sat_frac, math.inf)
    worst = 0.0
    hidden = np.zeros(w, bool)  # columns where a line is hidden
    for r0, r1, c0, c1 in lines:
        line_h = r1 - r0 + 1
        m = round(0.1 * line_h)
        full = sat[r0 + m : r1 + 1 - m].all(axis=0)
        full[: max(0, math.floor(c0))] = False
        full[min(w, math.ceil(c1)) :] = False
        edges = np.flatnonzero(np.diff(np.concatenate([[0], full.astype(np.int8), [0]])))
        for a, b in zip(edges[::2], edges[1::2], strict=True):
            run = (b - a) / line_h
            worst = max(worst, run)
            if run >= params.glare_run_frac:
                hidden[a:b] = True
    if worst < params.glare_run_frac:
        return GlareCheck(False, None, sat_frac, worst)
    # writing left away from the hidden stretches: a local highlight
    reach = max(r1 - r0 + 1 for r0, r1, _, _ in lines)
    near = cv2.dilate(hidden.astype(np.uint8)[None, :], np.ones((1, 2 * reach + 1), np.uint8))
    left = float(marks[:, near[0] == 0].sum()) / marks.size
    advice = Advice.MOVE if left >= 0.005 else Advice.CHANGE_EXPOSURE
    return GlareCheck(True, advice, sat_frac, worst)


def assess_glare(plate: np.ndarray, params: PlateParams = DEFAULT_PARAMS) -> GlareCheck:
    """Whether glare or saturation spoils a rectified plate (step 6 of :mod:`vision.plate.detect`).

    Args:
        plate: uint8 grey (H, W) upright crop of the whole plate, as
            :func:`vision.plate.rectify_plate` gives it, at least 16 x 8 px.
        params: the saturation level and the glare run (see :class:`PlateParams`).

    Returns:
        :class:`GlareCheck`.

    Raises:
        ImageError: not a uint8 grey image of at least 16 x 8 px.
    """
    if not isinstance(plate, np.ndarray) or plate.dtype != np.uint8 or plate.ndim != 2:
        what = f"{plate.dtype} {plate.shape}" if isinstance(plate, np.ndarray) else type(plate)
        raise ImageError(f"plate is {what}; give the uint8 grey crop of rectify_plate(...)")
    if plate.shape[0] < 8 or plate.shape[1] < 16:
        raise ImageError(
            f"plate crop is {plate.shape[1]} x {plate.shape[0]} px; give at least 16 x 8"
        )
    inner = inner_of(plate)
    marks, _ = writing(inner, noise_sigma(inner))
    return glare(inner, marks, params)
