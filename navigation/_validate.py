"""Argument checks shared by navigation's parameter classes and functions: the one place that
says what a whole number, a number and a positive number are (a ``bool`` is none of them).

    seed = whole(seed, "seed")                      # UsageError unless an int >= 0
    gain = positive(gain, "gain", error=ConfigError)
"""

import math
import numbers
from dataclasses import fields
from typing import Any

from navigation.errors import ConfigError, NavigationError, UsageError

__all__ = ["check_numbers", "is_number", "is_whole", "positive", "whole"]


def is_whole(value: object) -> bool:
    """An integer (Python or numpy), not a bool."""
    return isinstance(value, numbers.Integral) and not isinstance(value, bool)


def is_number(value: object) -> bool:
    """A real number (Python or numpy, integer or float), not a bool."""
    return isinstance(value, numbers.Real) and not isinstance(value, bool)


def whole(
    value: object, name: str, least: int = 0, error: type[NavigationError] = UsageError
) -> int:
    """``value`` as an int, checked to be a whole number of at least ``least``.

    Raises:
        error: not a whole number, or below ``least``, naming ``name``.
    """
    if not is_whole(value) or value < least:  # type: ignore[operator]
        raise error(f"{name} = {value!r}: use a whole number of at least {least}")
    return int(value)  # type: ignore[call-overload]


def positive(
    value: object,
    name: str,
    error: type[NavigationError] = UsageError,
    infinite_ok: bool = False,
) -> float:
    """``value`` as a float, checked to be a positive number (finite unless ``infinite_ok``).

    Raises:
        error: not a number, NaN, zero or negative, or infinite, naming ``name``.
    """
    if not is_number(value):
        raise error(f"{name} = {value!r}: it must be a number")
    x = float(value)  # type: ignore[arg-type]
    if math.isnan(x) or x <= 0 or (math.isinf(x) and not infinite_ok):
        raise error(f"{name} = {value}: use a positive finite number")
    return x


def check_numbers(params: Any, section: str, infinite_ok: tuple[str, ...] = ()) -> None:
    """Every field of the dataclass ``params`` is a positive number, finite unless named in
    ``infinite_ok``.

    Raises:
        ConfigError: naming ``[section] field`` and its value.
    """
    for f in fields(params):
        positive(
            getattr(params, f.name),
            f"[{section}] {f.name}",
            error=ConfigError,
            infinite_ok=f.name in infinite_ok,
        )
