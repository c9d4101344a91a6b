"""Checks of the arguments that vision's functions and parameter classes take.

Each check raises the error class its caller names (:class:`vision.errors.ParameterError`
unless told otherwise, :class:`vision.errors.CameraModelError` for a camera's numbers) with a
message that names the argument and its value and says what to give instead. The range checks
of one method (Harris's k, a Canny threshold pair) stay with that method and use the
predicates here.
"""

import math

import numpy as np

from vision.errors import ParameterError, VisionError

__all__ = ["is_number", "is_whole", "measure", "number", "positive", "px_at_least", "whole_px"]


def is_number(value) -> bool:
    """Whether a value is a real number: an int, a float or a numpy floating, but not a bool.

    Args:
        value: anything.

    Returns:
        True for ``3``, ``2.5``, ``np.float32(1)``; False for ``True``, ``"3"``, ``None``.
    """
    return isinstance(value, int | float | np.floating) and not isinstance(value, bool)


def is_whole(value) -> bool:
    """Whether a value is a whole number: an int or a numpy integer, but not a bool.

    Args:
        value: anything.

    Returns:
        True for ``3``, ``np.int64(3)``; False for ``3.0``, ``True``.
    """
    return isinstance(value, int | np.integer) and not isinstance(value, bool)


def number(value, name: str, error: type[VisionError] = ParameterError) -> None:
    """Check that a value is a real number (:func:`is_number`).

    Args:
        value: the argument.
        name: what to call it in the message.
        error: the exception class to raise.

    Raises:
        error: "``name`` = ``value!r`` must be a number".
    """
    if not is_number(value):
        raise error(f"{name} = {value!r} must be a number")


def positive(value, name: str, error: type[VisionError] = ParameterError) -> None:
    """Check that a value is a finite number above 0.

    Args:
        value: the argument.
        name: what to call it in the message.
        error: the exception class to raise.

    Raises:
        error: "must be a number" for a value that is not one (:func:`is_number`); "use a
            positive number" for 0, a negative number, infinity or NaN.
    """
    number(value, name, error)
    if not (math.isfinite(value) and value > 0):
        raise error(f"{name} = {value}: use a positive number")


def whole_px(value, name: str, error: type[VisionError] = ParameterError) -> None:
    """Check that a value is a whole number of pixels (:func:`is_whole`), of any sign.

    Args:
        value: the argument.
        name: what to call it in the message.
        error: the exception class to raise.

    Raises:
        error: "``name`` = ``value!r`` must be a whole number of pixels".
    """
    if not is_whole(value):
        raise error(f"{name} = {value!r} must be a whole number of pixels")


def px_at_least(value, name: str, lowest: int, error: type[VisionError] = ParameterError) -> int:
    """A whole number of pixels of at least ``lowest``, as an int.

    Args:
        value: the argument.
        name: what to call it in the message.
        lowest: the least value allowed.
        error: the exception class to raise.

    Returns:
        ``int(value)``.

    Raises:
        error: for a value that is not whole (:func:`is_whole`) or is below ``lowest``.
    """
    if not is_whole(value) or value < lowest:
        raise error(f"{name} = {value!r}; give a whole number of pixels >= {lowest}")
    return int(value)


def measure(
    value,
    name: str,
    remedy: str,
    *,
    allow_zero: bool = False,
    error: type[VisionError] = ParameterError,
) -> float:
    """A length, size, resolution or focal length as a float: finite and above 0 (or >= 0).

    Anything ``float()`` accepts is taken, as a number given on a command line may be a string.

    Args:
        value: the argument.
        name: what to call it in the message.
        remedy: what to give instead, the end of the message ("give the width in metres").
        allow_zero: whether 0 is allowed.
        error: the exception class to raise.

    Returns:
        ``float(value)``.

    Raises:
        error: "is not a number" when ``float(value)`` fails; "must be finite and > 0" (or
            ">= 0" with ``allow_zero``) for a value out of range; both end with the remedy.
    """
    try:
        v = float(value)
    except (TypeError, ValueError) as err:
        raise error(f"{name} = {value!r} is not a number; {remedy}") from err
    if not math.isfinite(v) or v < 0 or (v == 0 and not allow_zero):
        bound = ">= 0" if allow_zero else "> 0"
        raise error(f"{name} = {value!r} must be finite and {bound}; {remedy}")
    return v
