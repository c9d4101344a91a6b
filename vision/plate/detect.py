"""Doorplates: find the plate in a frame, rectify it for OCR, and say when glare spoils it.

The search (the thesis's section 3.6.1, Example 3): Harris corners, rectangle hypotheses
supported by edges, sub-pixel refinement, verification of the light face and its writing, and
the glare check; each step lives in a module of its own, this one is the public face (the
search, its results and the checks of what callers pass). The method is described in
``docs/doorplates.md``.

Images: uint8 grey (H, W) or BGR (H, W, 3); points are (x, y) pixels of the input image. A plate
that is not there is a :class:`NoPlate`, not an exception.
"""

from dataclasses import dataclass, field, replace
from enum import Enum

import cv2
import numpy as np

from vision._validate import is_whole
from vision.camera import CameraModel
from vision.corners import as_grey, harris_corners, sobel_sums
from vision.errors import ImageError, ParameterError
from vision.plate.candidates import candidates, quad_ok
from vision.plate.params import DEFAULT_PARAMS, Advice, GlareCheck, PlateParams
from vision.plate.refine import refine
from vision.plate.verify import Measures, blank, inspect, score, warp
from vision.plate.writing import assess_glare

__all__ = [
    "Advice",
    "GlareCheck",
    "NoPlate",
    "NoPlateReason",
    "PlateDetection",
    "PlateParams",
    "assess_glare",
    "detect_plate",
    "detect_plates",
    "inside_quads",
    "rectify_plate",
]

_NEXT = [1, 2, 3, 0]  # each corner's successor around a quad
_EDGE_PX = 1e-3  # see inside_quads


class NoPlateReason(Enum):
    """Why no plate was found."""

    NO_CORNERS = "no corners: the image is flat, dark or blurred"
    NO_RECTANGLE = "no four corners form a plausible plate outline supported by edges"
    NOT_A_PLATE = "rectangles were found, but none is a light plate with writing on it"


@dataclass(frozen=True)
class PlateDetection:
    """A doorplate found in an image.

    Attributes:
        corners_px: TL, TR, BR, BL as (x, y) pixels of the input image, sub-pixel.
        score: 0-1, higher is surer (edge support, contrast, a clean inside).
        support: fraction of each side (top, right, bottom, left) along which the gradient
            is strong and perpendicular to it.
        contrast: the face's grey level minus that of the outline's dark side.
        ink_frac: fraction of the inside that is writing.
        glare: glare spoils the plate: do not read it; see ``advice``.
        advice: what to do about glare; None without.
        saturated_frac: fraction of the inside at or above the saturation level.
        found: always True (NoPlate's is False).
    """

    corners_px: tuple[tuple[float, float], ...]
    score: float
    support: tuple[float, float, float, float]
    contrast: float
    ink_frac: float
    glare: bool = False
    advice: Advice | None = None
    saturated_frac: float = 0.0
    found: bool = field(default=True, init=False)

    @property
    def readable(self) -> bool:
        """Whether the plate may go to OCR (no glare)."""
        return not self.glare

    @property
    def corners(self) -> np.ndarray:
        """The corners as a (4, 2) float64 array."""
        return np.array(self.corners_px, dtype=np.float64)


@dataclass(frozen=True)
class NoPlate:
    """No plate in the image, and why.

    Attributes:
        reason: the stage at which the search ended.
        detail: the numbers behind it (corners, rectangles, candidates refined).
        found: always False.
    """

    reason: NoPlateReason
    detail: str = ""
    found: bool = field(default=False, init=False)


def _frame(image: np.ndarray, camera: CameraModel | None) -> np.ndarray:
    """The image as uint8 grey (H, W), checked, and checked against the camera.

    Raises:
        ImageError: not uint8, smaller than 16 x 16, or not of the camera's size.
        ParameterError: a camera that is not a CameraModel.
    """
    if isinstance(image, np.ndarray) and image.dtype != np.uint8:
        raise ImageError(
            f"image is {image.dtype}; give uint8 grey or BGR (cv2.imread gives it; or "
            "np.clip(image, 0, 255).astype(np.uint8))"
        )
    grey = as_grey(image)
    if min(grey.shape) < 16:
        raise ImageError(f"image is {grey.shape[1]} x {grey.shape[0]} px; give at least 16 x 16")
    if camera is not None:
        if not isinstance(camera, CameraModel):
            raise ParameterError(
                f"camera is a {type(camera).__name__}; give a vision.camera.CameraModel or None"
            )
        if (camera.width_px, camera.height_px) != (grey.shape[1], grey.shape[0]):
            raise ImageError(
                f"image is {grey.shape[1]} x {grey.shape[0]} px, the camera model's "
                f"{camera.width_px} x {camera.height_px}; use the model calibrated for this "
                "size, or camera=None"
            )
    return grey


def _same_as(quads: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Which hypotheses (M, 4, 2) are of the rectangle t: every corner within a fifth of its
    height, or 3 px."""
    height = float(np.hypot(*(t[3] - t[0])))
    d = quads - t
    return np.hypot(d[..., 0], d[..., 1]).max(axis=1) <= max(3.0, 0.2 * height)


def inside_quads(points: np.ndarray, quads: np.ndarray) -> np.ndarray:
    """Whether each point lies inside or on its quad, as ``cv2.pointPolygonTest`` says.

    A vectorised test of which side of each edge a point lies on; only points within 1e-3 px
    of a side are left to ``cv2.pointPolygonTest`` itself (it works in float32, so its
    verdict there is its own).

    Args:
        points: (M, 2) float64 (x, y) px.
        quads: (M, 4, 2) float64 convex quads, clockwise in the image (y down), one per point.

    Returns:
        (M,) bool.
    """
    e = quads[:, _NEXT] - quads
    v = points[:, None, :] - quads
    cross = e[..., 0] * v[..., 1] - e[..., 1] * v[..., 0]  # |e| times the distance inside
    margin = _EDGE_PX * np.hypot(e[..., 0], e[..., 1])
    inside = (cross > margin).all(axis=1)
    unsure = ~inside & ~(cross < -margin).any(axis=1)
    for i in unsure.nonzero()[0]:
        x, y = points[i]
        at = (float(x), float(y))
        inside[i] = cv2.pointPolygonTest(quads[i].astype(np.float32), at, False) >= 0
    return inside


def _overlapping(quads: np.ndarray, k: np.ndarray) -> np.ndarray:
    """Which hypotheses (M, 4, 2) overlap the plate k: the centre of either inside the other."""
    many = np.broadcast_to(k, quads.shape)
    centre = np.broadcast_to(k.mean(axis=0), (len(quads), 2))
    return inside_quads(quads.mean(axis=1), many) | inside_quads(centre, quads)


def _corners(grey: np.ndarray, sums, params: PlateParams, scale: float = 1.0):
    """Harris corners of ``grey`` from its Sobel sums: at harris_stride on the full image, at
    every pixel on one shrunk by ``scale`` (the suppression radius shrunk with it)."""
    return harris_corners(
        grey,
        params.harris_k,
        params.harris_sigma,
        threshold_rel=params.harris_threshold_rel,
        threshold_abs=params.harris_threshold_abs,
        nms_px=max(1, round(params.harris_nms_px * scale)),
        max_corners=params.max_corners,
        gradients=sums,
        stride=params.harris_stride if scale == 1.0 else 1,
    )


def _coarse_candidates(grey: np.ndarray, params: PlateParams) -> tuple[int, np.ndarray]:
    """Corners and rectangle hypotheses found on the image shrunk by corner_scale (lengths
    and the corner threshold scaled with it), in the full image's pixels."""
    f = params.corner_scale
    small = cv2.resize(grey, None, fx=f, fy=f, interpolation=cv2.INTER_AREA)
    sums = sobel_sums(small)
    corners = _corners(small, sums, params, f)
    if len(corners) < 3:
        return len(corners), np.zeros((0, 4, 2))
    scaled = replace(
        params,
        width_range_px=tuple(v * f for v in params.width_range_px),
        min_height_px=params.min_height_px * f,
    )
    _, quads = candidates(corners.points_px, *sums, scaled)
    # a small pixel's centre is at (i + 0.5) / f - 0.5 in the full image
    return len(corners), (quads + 0.5) / f - 0.5


def _search(image, camera, params: PlateParams) -> tuple[list[PlateDetection], NoPlate | None]:
    """Steps 1-6 of the search (``docs/doorplates.md``): the plates found, best first, or why
    there is none."""
    if not isinstance(params, PlateParams):
        raise ParameterError(f"params is a {type(params).__name__}; give PlateParams(...)")
    grey = _frame(image, camera)
    sx, sy = sobel_sums(grey)
    if params.corner_scale == 1.0:
        corners = _corners(grey, (sx, sy), params)
        n_corners = len(corners)
        quads = candidates(corners.points_px, sx, sy, params)[1] if n_corners >= 3 else ()
    else:
        n_corners, quads = _coarse_candidates(grey, params)
    if n_corners < 3:
        return [], NoPlate(NoPlateReason.NO_CORNERS, f"{n_corners} corners")
    if len(quads) == 0:
        return [], NoPlate(NoPlateReason.NO_RECTANGLE, f"{n_corners} corners, no rectangle")
    kept: list[tuple[float, np.ndarray, Measures]] = []
    # hypotheses of a plate found, or of a rectangle turned down, are not looked at again
    skip = np.zeros(len(quads), bool)
    tried = 0
    for i, q in enumerate(quads):
        if tried >= params.max_refine:
            break
        if skip[i]:
            continue
        tried += 1
        skip |= _same_as(quads, q)
        if blank(grey, q, params):
            continue  # a door handle, a blank panel: not worth refining
        r = refine(grey, q, sx, sy, params, camera)
        if r is None or not quad_ok(r, params):
            continue
        m = inspect(grey, r, sx, sy, params)
        if m.contrast < params.min_contrast or m.support.min() < params.min_outline_support:
            continue
        # Writing on it. Glare may have washed some of it out, and is reported; all of it,
        # only on a plate large enough (twice min_height_px) to have shown writing.
        written = params.ink_range[0] <= m.ink <= params.ink_range[1]
        height = (np.hypot(*(r[3] - r[0])) + np.hypot(*(r[2] - r[1]))) / 2
        washed = m.glare.glare and (m.ink > 0 or height >= 2 * params.min_height_px)
        if not (written or washed):
            continue
        s = score(m, params)
        if s >= params.min_score:
            kept.append((s, r, m))
            skip |= _overlapping(quads, r)
    if not kept:
        detail = f"{n_corners} corners, {len(quads)} rectangles, {tried} looked at"
        return [], NoPlate(NoPlateReason.NOT_A_PLATE, detail)
    kept.sort(key=lambda k: -k[0])
    plates = [
        PlateDetection(
            tuple((float(x), float(y)) for x, y in r),
            s,
            tuple(m.support.tolist()),
            m.contrast,
            m.ink,
            m.glare.glare,
            m.glare.advice,
            m.glare.saturated_frac,
        )
        for s, r, m in kept
    ]
    return plates, None


def detect_plates(
    image: np.ndarray, *, camera: CameraModel | None = None, params: PlateParams = DEFAULT_PARAMS
) -> tuple[PlateDetection, ...]:
    """Every plate in an image, best first, none overlapping another.

    Args:
        image: uint8 grey (H, W) or BGR (H, W, 3), at least 16 x 16 px.
        camera: the camera that took it: the sides are then fitted in the undistorted image
            (the corners are still the input image's pixels); None for no lens distortion.
        params: see :class:`PlateParams`.

    Returns:
        The plates found, possibly none.

    Raises:
        ImageError: an image of the wrong type, dtype or shape, or not of the camera's size.
        ParameterError: a camera that is not a CameraModel, params that are not PlateParams.
    """
    plates, _ = _search(image, camera, params)
    return tuple(plates)


def detect_plate(
    image: np.ndarray, *, camera: CameraModel | None = None, params: PlateParams = DEFAULT_PARAMS
) -> PlateDetection | NoPlate:
    """The best plate in an image, or :class:`NoPlate` with the reason.

    Never raises for a plate that is not there.

    Args:
        image: uint8 grey (H, W) or BGR (H, W, 3), at least 16 x 16 px.
        camera: the camera that took it, or None (see :func:`detect_plates`).
        params: see :class:`PlateParams`.

    Returns:
        The best :class:`PlateDetection` (the first of :func:`detect_plates`), or a
        :class:`NoPlate` saying at which stage the search ended.

    Raises:
        ImageError: an image of the wrong type, dtype or shape, or not of the camera's size.
        ParameterError: a camera that is not a CameraModel, params that are not PlateParams.
    """
    plates, none = _search(image, camera, params)
    return plates[0] if plates else none  # type: ignore[return-value]


def rectify_plate(
    image: np.ndarray,
    corners_px,
    size: tuple[int, int] = (300, 120),
    *,
    camera: CameraModel | None = None,
) -> np.ndarray:
    """The plate as an upright grey crop, for OCR: its outline on the crop's edges.

    Args:
        image: uint8 grey (H, W) or BGR (H, W, 3).
        corners_px: TL, TR, BR, BL, (x, y) pixels of the image, shape (4, 2).
        size: (width, height) of the crop, px (300 x 120: 1 px per mm of a 0.30 x 0.12 m
            plate).
        camera: with a camera model, the corners are undistorted and the crop sampled
            through the lens model, so that the plate's sides come out straight; without,
            a plain perspective warp (cv2.getPerspectiveTransform, cv2.warpPerspective).

    Returns:
        uint8 (height, width) grey.

    Raises:
        ImageError: a bad image, or one not of the camera's size.
        ParameterError: corners that are not 4 finite (x, y) points, a bad size or camera.
    """
    grey = _frame(image, camera)
    try:
        q = np.asarray(corners_px, dtype=np.float64)
    except (TypeError, ValueError) as err:
        raise ParameterError(f"corners_px: {err}; give 4 (x, y) points TL, TR, BR, BL") from err
    if q.shape != (4, 2) or not np.isfinite(q).all():
        raise ParameterError(
            f"corners_px has shape {q.shape}; give 4 finite (x, y) points TL, TR, BR, BL"
        )
    ok = isinstance(size, tuple | list) and len(size) == 2
    ok = ok and all(is_whole(s) for s in size)
    if not ok or not 8 <= min(size) <= max(size) <= 4000:
        raise ParameterError(f"size = {size!r}; give (width, height) in whole px, 8-4000")
    return warp(grey, q, (int(size[0]), int(size[1])), camera)
