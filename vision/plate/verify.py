"""Doorplates, step 5 of :mod:`vision.plate.detect`: is an outline a plate's?

An outline is warped upright (:func:`warp`) and measured (:func:`inspect`): the edge support
of its sides, the light face against its dark side (a dark border, or what lies beyond), the
writing on it, glare, and how much of its inside is face or writing; :func:`score` folds these
into one number. Before a hypothesis is refined at all, :func:`blank` turns down one with no
writing on it (a door handle, a blank panel).

Quads are (4, 2) float64 TL, TR, BR, BL, (x, y) pixels of a uint8 (H, W) grey image; gradients
are int16 Sobel sums (:func:`vision.corners.sobel_sums`).
"""

import math
from dataclasses import dataclass

import cv2
import numpy as np

from vision.camera import CameraModel
from vision.plate.candidates import segment_support
from vision.plate.params import GlareCheck, PlateParams
from vision.plate.refine import undistort
from vision.plate.writing import glare, inner_of, noise_sigma, writing

__all__ = ["CROP", "Measures", "blank", "inspect", "percentile", "score", "warp"]

CROP = (120, 48)  # (w, h) of the upright crop that candidates are verified on
_NEXT = [1, 2, 3, 0]  # each corner's successor around a quad


@dataclass(frozen=True)
class Measures:
    """What :func:`inspect` finds on an outline.

    Attributes:
        support: (4,) float64, fraction of each side (top, right, bottom, left) that is edge.
        contrast: the face's grey level minus that of the outline's dark side.
        ink: fraction of the inside that is writing.
        clean: fraction of the inside that is face or writing.
        glare: see :class:`GlareCheck`.
    """

    support: np.ndarray
    contrast: float
    ink: float
    clean: float
    glare: GlareCheck


def warp(
    grey: np.ndarray, corners: np.ndarray, size: tuple[int, int], camera: CameraModel | None
) -> np.ndarray:
    """A quad mapped onto an upright rectangle, its outline on the crop's outer pixel edges.

    Args:
        grey: uint8 (H, W) image.
        corners: (4, 2) float64 TL, TR, BR, BL, (x, y) px of the image.
        size: (width, height) of the crop, px.
        camera: the lens model: the crop is then sampled through it, so that the plate's sides
            come out straight; None for a plain perspective warp.

    Returns:
        uint8 (height, width), bilinear, borders replicated.
    """
    w, h = size
    dst = np.array([[0, 0], [w, 0], [w, h], [0, h]], np.float32) - 0.5
    flags = cv2.INTER_LINEAR
    if camera is None:
        H = cv2.getPerspectiveTransform(dst, corners.astype(np.float32))
        return cv2.warpPerspective(
            grey, H, (w, h), flags=flags | cv2.WARP_INVERSE_MAP, borderMode=cv2.BORDER_REPLICATE
        )
    H = cv2.getPerspectiveTransform(dst, undistort(camera, corners).astype(np.float32))
    v, u = np.mgrid[0:h, 0:w].astype(np.float64)
    p = H @ np.stack([u.ravel(), v.ravel(), np.ones(u.size)])
    src = camera.distort_points((p[:2] / p[2]).T).astype(np.float32)
    return cv2.remap(
        grey,
        src[:, 0].reshape(h, w),
        src[:, 1].reshape(h, w),
        flags,
        borderMode=cv2.BORDER_REPLICATE,
    )


def percentile(a: np.ndarray, q: float) -> float:
    """``np.percentile(a, q)`` of a uint8 array, to the last bit, without its overhead.

    A tenth of a millisecond saved on an array this small, once per hypothesis.

    Args:
        a: uint8 array, any shape, not empty.
        q: the percentile, 0-100.

    Returns:
        numpy's linear interpolation between the two order statistics around it.
    """
    flat = a.reshape(-1)
    n = flat.size
    virtual = (n - 1) * (q / 100)
    lo = math.floor(virtual)
    if virtual >= n - 1:
        return float(flat.max())
    part = np.partition(flat, (lo, lo + 1))
    below, above = int(part[lo]), int(part[lo + 1])
    t = virtual - lo
    # numpy's lerp, from whichever end is nearer
    return above - (above - below) * (1 - t) if t >= 0.5 else below + (above - below) * t


def _bbox(grey: np.ndarray, q: np.ndarray) -> np.ndarray:
    """The image under a quad's bounding box (a view), clipped at the top and left."""
    x0, y0 = np.maximum(np.floor(q.min(axis=0)).astype(int), 0)
    x1, y1 = np.ceil(q.max(axis=0)).astype(int) + 1
    return grey[y0:y1, x0:x1]


def inspect(grey: np.ndarray, q: np.ndarray, sx, sy, params: PlateParams) -> Measures:
    """A refined outline's support, contrast, writing, glare and cleanness.

    Args:
        grey: uint8 (H, W) image.
        q: (4, 2) float64 outline, TL, TR, BR, BL.
        sx, sy: int16 (H, W) Sobel sums of the image.
        params: the edge support parameters, saturation_level and glare_run_frac.

    Returns:
        The :class:`Measures`, on a crop of :data:`CROP`.
    """
    support = segment_support(q, q[_NEXT], sx, sy, params, 2, 24)
    crop = warp(grey, q, CROP, None)
    inner = inner_of(crop)
    face = percentile(inner, 90)
    # the outline's dark side: a dark border, or what lies just outside the plate
    c = q.mean(axis=0)
    outside = warp(grey, c + (q - c) * 1.12, CROP, None)
    rim = np.concatenate(
        [outside[:2].ravel(), outside[-2:].ravel(), outside[:, :2].ravel(), outside[:, -2:].ravel()]
    )
    border = np.concatenate([crop[:3].ravel(), crop[-3:].ravel()])
    dark = min(percentile(rim, 20), percentile(border, 50))
    # the noise of the image itself: the crop resamples, and so smooths, it
    marks, ink = writing(inner, noise_sigma(_bbox(grey, q)))
    # a plate's inside is face and writing; anything else (part of a poster, the wall
    # beside it) means the outline is not a plate's
    clean = float(((inner >= face - 0.3 * (face - dark)) | (marks > 0)).mean())
    return Measures(support, face - dark, ink, clean, glare(inner, marks, params))


def blank(grey: np.ndarray, q: np.ndarray, params: PlateParams) -> bool:
    """A quick look at a hypothesis before refining it: nothing on it worth refining.

    Args:
        grey: uint8 (H, W) image.
        q: (4, 2) float64 hypothesis, TL, TR, BR, BL.
        params: saturation_level and ink_range.

    Returns:
        True when no writing is on it at all (under half of ``ink_range``'s least) and too
        little of it is saturated (under 30 %) to have hidden any.
    """
    inner = inner_of(warp(grey, q, CROP, None))
    if (inner >= params.saturation_level).mean() >= 0.3:
        return False
    _, ink = writing(inner, noise_sigma(_bbox(grey, q)))
    return ink < 0.5 * params.ink_range[0]


def score(m: Measures, params: PlateParams) -> float:
    """How sure an outline is a plate's, 0-1.

    Mean edge support, times a contrast term (full at twice min_contrast), times the fraction
    of the inside that is face or writing.

    Args:
        m: the outline's measures.
        params: min_contrast.

    Returns:
        The score, 0-1.
    """
    contrast = float(np.clip(m.contrast / (2 * params.min_contrast + 1e-9), 0, 1))
    return float(np.clip(m.support, 0, 1).mean()) * (0.5 + 0.5 * contrast) * m.clean
