"""Argument checks shared by the texture modules, each with the one message it raises.

Images (8-bit, grey, quantised to ``levels``) raise :class:`ImageInputError`; sample arrays
raise :class:`ParameterError`. The neighbour count and the number of folds are checked both by
the kNN functions and up front by the analysis and training (before the long work), which raise
their own error types, so those checks take the error class to raise.
"""

import numpy as np

from texture.errors import ImageInputError, ParameterError, TextureError

__all__ = [
    "as_samples",
    "check_finite",
    "check_folds",
    "check_grey_u8",
    "check_k",
    "check_levels",
    "check_quantised",
    "check_samples",
    "check_u8",
]


def check_u8(image: np.ndarray, what: str) -> None:
    """Raise unless ``image`` is a non-empty uint8 numpy array (of any number of channels).

    Args:
        image: the array to check.
        what: how the message names it ("image", "quantised image").

    Raises:
        ImageInputError: naming ``what``: not an array, 16-bit, another dtype, or empty.
    """
    if not isinstance(image, np.ndarray):
        raise ImageInputError(f"{what} must be a numpy array, got {type(image).__name__}")
    if image.dtype != np.uint8:
        if image.dtype == np.uint16:
            raise ImageInputError(
                f"{what} is 16-bit; convert it to 8-bit first (for example image >> 8)"
            )
        raise ImageInputError(f"{what} has dtype {image.dtype}; an 8-bit (uint8) image is needed")
    if image.size == 0:
        raise ImageInputError(f"{what} is empty (shape {image.shape})")


def check_grey_u8(image: np.ndarray, what: str = "image") -> None:
    """Raise unless ``image`` is a non-empty 2-D uint8 array.

    Raises:
        ImageInputError: as :func:`check_u8`, or for an image with channels.
    """
    check_u8(image, what)
    if image.ndim != 2:
        raise ImageInputError(
            f"{what} has shape {image.shape}; a single-channel grey image is needed: "
            "convert colour with texture.to_grey first"
        )


def check_levels(levels: int) -> None:
    """Raise unless ``levels`` grey levels lie in 2 .. 256.

    Raises:
        ImageInputError: levels out of range.
    """
    if not 2 <= int(levels) <= 256:
        raise ImageInputError(f"levels = {levels} is out of range; use 2 to 256 grey levels")


def check_quantised(image_q: np.ndarray, levels: int) -> None:
    """Raise unless ``image_q`` is a 2-D integer array with values in 0 .. levels - 1.

    Raises:
        ImageInputError: not a 2-D array, not integers, levels out of range, or values outside
            0 .. levels - 1.
    """
    if not isinstance(image_q, np.ndarray) or image_q.ndim != 2:
        shape = getattr(image_q, "shape", None)
        raise ImageInputError(
            f"quantised image must be a 2-D array, got shape {shape}; "
            "quantise a grey image with texture.preprocess first"
        )
    if not np.issubdtype(image_q.dtype, np.integer):
        raise ImageInputError(
            f"quantised image has dtype {image_q.dtype}; grey levels must be integers 0 .. levels-1"
        )
    check_levels(levels)
    if image_q.size and (int(image_q.min()) < 0 or int(image_q.max()) >= levels):
        raise ImageInputError(
            f"quantised image holds values {int(image_q.min())} .. {int(image_q.max())}, outside "
            f"0 .. {levels - 1}; quantise it to {levels} levels first (texture.quantise)"
        )


def check_k(k: int, n_samples: int, error: type[TextureError] = ParameterError) -> None:
    """Raise unless ``k`` neighbours can vote among ``n_samples``: 1 <= k < n_samples.

    Args:
        k: neighbours that vote.
        n_samples: the samples they are chosen from.
        error: the error type the caller raises for a bad argument.

    Raises:
        TextureError: of the type ``error``, naming k and the number of samples.
    """
    if not 1 <= k < n_samples:
        raise error(f"k = {k} must be at least 1 and below the {n_samples} samples")


def check_folds(folds: int, error: type[TextureError] = ParameterError) -> None:
    """Raise unless ``folds`` is at least 2.

    Args:
        folds: the number of cross-validation folds asked for.
        error: the error type the caller raises for a bad argument.

    Raises:
        TextureError: of the type ``error``, naming the number of folds.
    """
    if folds < 2:
        raise error(f"folds = {folds}: cross-validation needs at least 2 folds")


def as_samples(X: np.ndarray) -> np.ndarray:
    """Samples as a float64 array (n, d); a 1-D array is n samples of one feature."""
    X = np.asarray(X, dtype=np.float64)
    return X[:, None] if X.ndim == 1 else X


def check_samples(X: np.ndarray, y: np.ndarray, k: int) -> tuple[np.ndarray, np.ndarray]:
    """Samples and labels for a k-NN rule, checked and as arrays.

    Args:
        X: samples (n, d), or (n,) for one feature.
        y: labels (n,).
        k: neighbours that vote.

    Returns:
        (X, y): X as float64 (n, d) and y as an array.

    Raises:
        ParameterError: X and y of different lengths, k outside 1 .. n - 1, or X not finite.
    """
    X = as_samples(X)
    y = np.asarray(y)
    if X.ndim != 2 or len(X) != len(y):
        raise ParameterError(f"samples {X.shape} and labels {y.shape} do not match")
    check_k(k, len(X))
    check_finite(X, "samples")
    return X, y


def check_finite(X: np.ndarray, what: str) -> None:
    """Raise unless every value of ``X`` is finite.

    Args:
        X: the samples.
        what: how the message names them ("samples", "test samples").

    Raises:
        ParameterError: ``what`` holds NaN or an infinity.
    """
    if not np.isfinite(X).all():
        raise ParameterError(f"{what} hold NaN or infinite values")
