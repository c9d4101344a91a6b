"""Harris corners: the response det(C) - k trace(C)^2, a threshold and non-maximum suppression.

The thesis's detector (section 3.6.1, eq. 3.7-3.11): Sobel derivatives (or their int16 sums,
:func:`sobel_sums`, the same response to the last bit), a Gaussian or box window, the response
in (grey levels / px)^4, and peaks suppressed as ``skimage.feature.corner_peaks`` does
(:mod:`vision.peaks`). Its
relation to ``cv2.cornerHarris`` and the stride-2 evaluation are described in
``docs/doorplates.md``.

Images: uint8 grey (H, W) or BGR (H, W, 3), or float32 / float64 grey in grey levels; points
are (x, y) = (column, row) pixels. Bad images raise :class:`vision.errors.ImageError`, bad
parameters :class:`vision.errors.ParameterError`.
"""

import math
from dataclasses import dataclass

import cv2
import numpy as np

from vision._validate import is_number, px_at_least
from vision.errors import ImageError, ParameterError
from vision.peaks import subpixel_peaks, suppress

__all__ = [
    "HARRIS_K_RANGE",
    "Corners",
    "as_grey",
    "harris_corners",
    "harris_response",
    "image_gradients",
    "sobel_sums",
]

HARRIS_K_RANGE = (0.04, 0.15)  # the thesis's range for k (eq. 3.11)
_MAX_SIGMA_PX = 32.0


@dataclass(frozen=True)
class Corners:
    """Corners found in an image, strongest first.

    Attributes:
        points_px: (N, 2) float64, (x, y) pixels; sub-pixel when asked for.
        responses: (N,) float64, the Harris response R at each corner's pixel,
            (grey levels / px)^4.
        threshold: the response a corner had to exceed.
    """

    points_px: np.ndarray
    responses: np.ndarray
    threshold: float

    def __post_init__(self) -> None:
        for name in ("points_px", "responses"):
            getattr(self, name).setflags(write=False)

    def __len__(self) -> int:
        return len(self.responses)


def as_grey(image: np.ndarray, name: str = "image") -> np.ndarray:
    """The image as a contiguous grey array: uint8 stays uint8, floats become float32.

    Args:
        image: uint8 grey (H, W), uint8 BGR (H, W, 3) or BGRA (H, W, 4), or float32 / float64
            grey (H, W) in grey levels; at least 3 x 3 px.
        name: what to call the image in an error message.

    Returns:
        C-contiguous uint8 (H, W) or float32 (H, W).

    Raises:
        ImageError: another type, dtype or shape, NaN or infinite values; the message says
            what to pass instead.
    """
    if not isinstance(image, np.ndarray):
        raise ImageError(
            f"{name} is a {type(image).__name__}; give a numpy array (e.g. from cv2.imread)"
        )
    if image.dtype == np.uint8:
        if image.ndim == 3 and image.shape[2] == 3:
            image = cv2.cvtColor(image, cv2.COLOR_BGR2GRAY)
        elif image.ndim == 3 and image.shape[2] == 4:
            image = cv2.cvtColor(image, cv2.COLOR_BGRA2GRAY)
        elif image.ndim != 2:
            raise ImageError(
                f"{name} has shape {image.shape}; give grey (H, W) or BGR (H, W, 3) uint8"
            )
    elif image.dtype in (np.float32, np.float64):
        if image.ndim != 2:
            raise ImageError(
                f"{name} is a {image.dtype} array of shape {image.shape}; a float image must be"
                " grey (H, W); convert colour with cv2.cvtColor(image, cv2.COLOR_BGR2GRAY)"
            )
        if not np.isfinite(image).all():
            raise ImageError(f"{name} has NaN or infinite values; replace them (np.nan_to_num)")
        image = image.astype(np.float32, copy=False)
    else:
        raise ImageError(
            f"{name} is {image.dtype}; give uint8 (e.g. cv2.convertScaleAbs or "
            "np.clip(image, 0, 255).astype(np.uint8)) or float32 grey levels"
        )
    if min(image.shape[:2]) < 3:
        raise ImageError(f"{name} is {image.shape[1]} x {image.shape[0]} px; give at least 3 x 3")
    return np.ascontiguousarray(image)


def _harris_k(k: float) -> float:
    """Harris's k as a float, in the thesis's range (eq. 3.11)."""
    lo, hi = HARRIS_K_RANGE
    if not is_number(k) or not lo <= k <= hi:
        raise ParameterError(f"k = {k!r}; give a number in {lo}-{hi} (the thesis's eq. 3.11)")
    return float(k)


def _sigma_px(name: str, sigma: float, allow_zero: bool) -> float:
    """A Gaussian width as a float: finite, above 0 (or 0 with allow_zero), up to 32 px."""
    ok = is_number(sigma)
    if ok:
        ok = math.isfinite(sigma) and (sigma >= 0 if allow_zero else sigma > 0)
        ok = ok and sigma <= _MAX_SIGMA_PX
    if not ok:
        low = "0" if allow_zero else "more than 0"
        raise ParameterError(
            f"{name} = {sigma!r}; give a number of pixels from {low} to {_MAX_SIGMA_PX:g}"
        )
    return float(sigma)


def _gaussian(img: np.ndarray, sigma: float) -> np.ndarray:
    """A Gaussian blur of sigma px (kernel 2 ceil(3 sigma) + 1), borders reflected."""
    ksize = 2 * math.ceil(3 * sigma) + 1
    return cv2.GaussianBlur(img, (ksize, ksize), sigma, borderType=cv2.BORDER_REFLECT_101)


def image_gradients(
    image: np.ndarray, derivative_sigma: float = 0.0
) -> tuple[np.ndarray, np.ndarray]:
    """The derivatives Ix, Iy the detector uses: 3 x 3 Sobel divided by 8.

    Args:
        image: uint8 grey or BGR, or float32/float64 grey in grey levels (see the module).
        derivative_sigma: Gaussian pre-smoothing before the derivatives, px (0: none).

    Returns:
        (Ix, Iy), float32 (H, W) each, grey levels per px.

    Raises:
        ImageError: an image of the wrong type, dtype or shape.
        ParameterError: derivative_sigma out of range.
    """
    grey = as_grey(image)
    derivative_sigma = _sigma_px("derivative_sigma", derivative_sigma, allow_zero=True)
    if derivative_sigma > 0:
        grey = _gaussian(grey.astype(np.float32), derivative_sigma)
    border = cv2.BORDER_REFLECT_101
    ix = cv2.Sobel(grey, cv2.CV_32F, 1, 0, ksize=3, scale=0.125, borderType=border)
    iy = cv2.Sobel(grey, cv2.CV_32F, 0, 1, ksize=3, scale=0.125, borderType=border)
    return ix, iy


def sobel_sums(image: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The 3 x 3 Sobel sums of a uint8 image: exactly 8 times :func:`image_gradients`'s
    slopes, in half the memory and a third of the time (``cv2.spatialGradient``).

    Args:
        image: uint8 grey or BGR (see the module).

    Returns:
        (Sx, Sy), int16 (H, W) each, 8 x grey levels per px.

    Raises:
        ImageError: an image of the wrong type, dtype or shape, or a float image
            (use :func:`image_gradients`).
    """
    grey = as_grey(image)
    if grey.dtype != np.uint8:
        raise ImageError(f"image is {grey.dtype}; sobel_sums needs uint8, use image_gradients")
    return cv2.spatialGradient(grey, ksize=3, borderType=cv2.BORDER_REFLECT_101)


def _gradients_of(gradients, shape: tuple[int, ...]) -> tuple[np.ndarray, np.ndarray]:
    """The (Ix, Iy) a caller passes, checked against the image's shape.

    Raises:
        ImageError: not two float32 or two int16 arrays of the image's (H, W).
    """
    ok = isinstance(gradients, tuple | list) and len(gradients) == 2
    ok = ok and all(
        isinstance(g, np.ndarray) and g.dtype in (np.float32, np.int16) and g.shape == shape[:2]
        for g in gradients
    )
    if not ok or gradients[0].dtype != gradients[1].dtype:
        raise ImageError(
            f"gradients must be (Ix, Iy), two float32 arrays of the image's shape {shape[:2]} "
            "(pass image_gradients(image)), or two int16 ones (sobel_sums(image))"
        )
    return gradients[0], gradients[1]


def harris_response(
    image: np.ndarray,
    k: float = 0.04,
    sigma: float = 1.5,
    *,
    box_px: int | None = None,
    derivative_sigma: float = 0.0,
    gradients: tuple[np.ndarray, np.ndarray] | None = None,
    stride: int = 1,
) -> np.ndarray:
    """The Harris response R = det(C) - k trace(C)^2 at every pixel (or every second one).

    Args:
        image: uint8 grey or BGR, or float32/float64 grey in grey levels (see the module).
        k: Harris's k, 0.04-0.15; larger k gives fewer, sharper corners.
        sigma: the Gaussian window's standard deviation, px (ignored when ``box_px`` is set).
        box_px: a box window of box_px x box_px instead (OpenCV's ``blockSize``), >= 1.
        derivative_sigma: Gaussian pre-smoothing before the derivatives, px (0: none).
        gradients: (Ix, Iy) of this image from :func:`image_gradients`, or its Sobel sums
            from :func:`sobel_sums` (int16, the same response), when the caller has them
            already (they are not changed; ``derivative_sigma`` is then theirs).
        stride: 2 for the response at every second pixel of every second row only, from the
            same full-resolution derivatives: the products are shrunk by ``cv2.pyrDown``
            (whose 5-tap binomial is a Gaussian of 1 px) and the rest of the Gaussian window
            applied at half size; about twice as fast. Needs a Gaussian window, sigma >= 1.

    Returns:
        float32 (H, W), or ((H + 1) // 2, (W + 1) // 2) with stride 2 (element (i, j) is
        pixel (2 j, 2 i)); (grey levels / px)^4.

    Raises:
        ImageError: an image of the wrong type, dtype or shape, or gradients that do not
            match it.
        ParameterError: k, sigma, box_px, derivative_sigma or stride out of range.
    """
    k, sigma, box_px = _window(k, sigma, box_px, stride)
    if gradients is None:
        ix, iy = image_gradients(image, derivative_sigma)
        own = True  # ours to overwrite
    else:
        ix, iy = _gradients_of(gradients, as_grey(image).shape)
        own = False
    # Sobel sums s are 8 slopes: s s' / 64 is the slopes' product, exactly (|s s'| < 2^24).
    scale = 1.0 / 64 if ix.dtype == np.int16 else 1.0
    if stride == 2:
        a, b, c, trace = _structure_halved(ix, iy, scale, sigma)
    else:
        a, b, c = _structure(ix, iy, scale, sigma, box_px, own)
        trace = None
    trace = cv2.add(a, c, dst=trace)
    cv2.multiply(trace, trace, dst=trace, scale=k)
    cv2.multiply(b, b, dst=b)
    response = cv2.multiply(a, c, dst=a)
    cv2.subtract(response, b, dst=response)
    cv2.subtract(response, trace, dst=response)
    return response if stride == 1 else response.copy()  # not a view of the work space


def _window(k, sigma, box_px, stride) -> tuple[float, float, int | None]:
    """:func:`harris_response`'s k and window checked: (k, sigma, box_px), as float, float
    (sigma as given when there is a box) and int or None."""
    k = _harris_k(k)
    if box_px is None:
        sigma = _sigma_px("sigma", sigma, allow_zero=False)
    else:
        box_px = px_at_least(box_px, "box_px", 1)
    if stride not in (1, 2) or isinstance(stride, bool):
        raise ParameterError(f"stride = {stride!r}; give 1 (every pixel) or 2 (every second)")
    if stride == 2 and (box_px is not None or sigma < 1.0):
        raise ParameterError(
            f"stride 2 needs a Gaussian window of sigma >= 1 px (got sigma = {sigma}, "
            f"box_px = {box_px}); use stride 1"
        )
    return k, sigma, box_px


def _structure(
    ix: np.ndarray, iy: np.ndarray, scale: float, sigma: float, box_px: int | None, own: bool
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The structure matrix's <Ix^2>, <IxIy>, <Iy^2> at every pixel: float32 (H, W) each.

    Args:
        ix, iy: float32 slopes or int16 Sobel sums, (H, W).
        scale: what turns their products into the slopes' (1/64 for Sobel sums, else 1).
        sigma: the Gaussian window, px (unused with a box).
        box_px: a box window's side, px, or None for the Gaussian.
        own: whether ix and iy may be overwritten (they are when the caller made them).
    """
    border = cv2.BORDER_REFLECT_101
    # in place where we may (see _structure_halved)
    b = cv2.multiply(ix, iy, scale=scale, dtype=cv2.CV_32F)
    a = cv2.multiply(ix, ix, dst=ix if own else None, scale=scale, dtype=cv2.CV_32F)
    c = cv2.multiply(iy, iy, dst=iy if own else None, scale=scale, dtype=cv2.CV_32F)
    for p in (a, b, c):
        if box_px is None:
            ksize = 2 * math.ceil(3 * sigma) + 1
            cv2.GaussianBlur(p, (ksize, ksize), sigma, dst=p, borderType=border)
        else:
            cv2.blur(p, (box_px, box_px), dst=p, borderType=border)
    return a, b, c


def _structure_halved(
    ix: np.ndarray, iy: np.ndarray, scale: float, sigma: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The structure matrix at every second pixel of every second row, and room for the trace.

    Args:
        ix, iy: float32 slopes or int16 Sobel sums, (H, W).
        scale: what turns their products into the slopes' (1/64 for Sobel sums, else 1).
        sigma: the Gaussian window, px, >= 1.

    Returns:
        <Ix^2>, <IxIy>, <Iy^2> and an uninitialised plane for the trace, float32
        ((H + 1) // 2, (W + 1) // 2) each, views of one work space.
    """
    border = cv2.BORDER_REFLECT_101
    # One allocation for a full-size product and the four half-size planes: the products
    # are shrunk one at a time (pyrDown's binomial has variance 1 px^2; the rest of the
    # window, sigma^2 - 1, is applied at half size, where a pixel is two). Few and large:
    # on some machines every fresh full-frame temporary costs page faults worth more than
    # its arithmetic, and glibc keeps memory freed in one piece this large for the next
    # frame rather than giving it back.
    h, w = ix.shape
    half = ((h + 1) // 2, (w + 1) // 2)
    work = np.empty(h * w + 4 * half[0] * half[1], np.float32)
    full = work[: h * w].reshape(h, w)
    a, b, c, trace = work[h * w :].reshape(4, *half)  # each plane contiguous
    for (p, q), out in zip(((ix, ix), (ix, iy), (iy, iy)), (a, b, c), strict=True):
        cv2.multiply(p, q, dst=full, scale=scale, dtype=cv2.CV_32F)
        cv2.pyrDown(full, dst=out, borderType=border)
    rest = math.sqrt(sigma * sigma - 1.0) / 2
    if rest > 0.05:
        ksize = 2 * math.ceil(3 * rest) + 1
        for p in (a, b, c):
            cv2.GaussianBlur(p, (ksize, ksize), rest, dst=p, borderType=border)
    return a, b, c, trace


def harris_corners(
    image: np.ndarray,
    k: float = 0.04,
    sigma: float = 1.5,
    *,
    threshold_rel: float | None = 0.01,
    threshold_abs: float | None = None,
    nms_px: int = 3,
    border_px: int | None = None,
    max_corners: int | None = None,
    subpixel: bool = True,
    derivative_sigma: float = 0.0,
    gradients: tuple[np.ndarray, np.ndarray] | None = None,
    stride: int = 1,
) -> Corners:
    """Harris corners of an image: thresholded, non-maximum-suppressed peaks of the response.

    Args:
        image: uint8 grey or BGR, or float32/float64 grey (see the module).
        k: Harris's k, 0.04-0.15.
        sigma: the Gaussian window, px.
        threshold_rel: fraction of the largest response a corner must exceed (None: no
            relative threshold).
        threshold_abs: absolute response a corner must exceed, (grey levels / px)^4 (None: 0).
            A corner between areas D grey levels apart, blurred by about a pixel, has a
            response of about 1.4e3 (D / 40)^4.
        nms_px: suppression radius, px.
        border_px: corners nearer the image's edge are dropped (default nms_px).
        max_corners: keep only this many, the strongest (None: all).
        subpixel: refine each corner by a parabola through the response (else whole pixels).
        derivative_sigma: Gaussian pre-smoothing before the derivatives, px (0: none).
        gradients: (Ix, Iy) from :func:`image_gradients`, or :func:`sobel_sums`, to reuse
            them.
        stride: 2 to look for corners at every second pixel (see :func:`harris_response`);
            nms_px and border_px are still full-image pixels, rounded to the coarser grid,
            and the points full-image pixels (sub-pixel from the coarse response).

    Returns:
        :class:`Corners`, strongest first.

    Raises:
        ImageError: an image of the wrong type, dtype or shape.
        ParameterError: a parameter out of range.
    """
    if max_corners is not None:
        max_corners = px_at_least(max_corners, "max_corners", 1)
    response = harris_response(
        image, k, sigma, derivative_sigma=derivative_sigma, gradients=gradients, stride=stride
    )
    nms_px = px_at_least(nms_px, "nms_px", 1)
    border_px = nms_px if border_px is None else px_at_least(border_px, "border_px", 0)
    if stride == 2:
        nms_px, border_px = max(1, round(nms_px / 2)), -(-border_px // 2)
    xy, threshold = suppress(response, nms_px, threshold_rel, threshold_abs, border_px)
    if max_corners is not None:
        xy = xy[:max_corners]
    responses = response[xy[:, 1], xy[:, 0]].astype(np.float64)
    points = subpixel_peaks(response, xy) if subpixel and len(xy) else xy.astype(np.float64)
    return Corners(points.reshape(-1, 2) * stride, responses, threshold)
