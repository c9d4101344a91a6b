"""Argument checks shared by navigation's parameter classes and functions: the one place that
says what a whole number, a number and a positive number are (a ``bool`` is none of them).

    seed = whole(seed, "seed")                      # UsageError unless an int >= 0
    gain = positive(gain, "gain", error=ConfigError)
    at_most(gain, "gain", 100.0, error=ConfigError)  # a physical range's upper end

A parameter section gives every number a physical range: positive, finite and at most its
limit (``1e308`` passes a finite check and hangs a loop or overflows a wire field).
"""

import math
import numbers
from collections.abc import Mapping
from dataclasses import fields
from typing import Any

from navigation.errors import ConfigError, NavigationError, UsageError

__all__ = ["at_most", "check_numbers", "is_number", "is_whole", "positive", "whole"]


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


def at_most(
    value: float, name: str, most: float, error: type[NavigationError] = UsageError
) -> float:
    """``value``, checked to be at most ``most`` (infinity passes an infinite ``most``).

    Raises:
        error: above ``most``, naming ``name`` and the limit.
    """
    if value > most:
        raise error(f"{name} = {value}: use at most {most:g}, beyond any physical use")
    return value


def check_numbers(
    params: Any, section: str, limits: Mapping[str, float], infinite_ok: tuple[str, ...] = ()
) -> None:
    """Every field of the dataclass ``params`` is a positive number, finite unless named in
    ``infinite_ok``, and at most its limit.

    Args:
        params: a dataclass whose fields are all numbers.
        section: its section of mailbot.toml, for the messages.
        limits: every field's largest sensible value (a field without one is a bug: KeyError).

    Raises:
        ConfigError: naming ``[section] field`` and its value.
    """
    for f in fields(params):
        name = f"[{section}] {f.name}"
        value = positive(
            getattr(params, f.name), name, error=ConfigError, infinite_ok=f.name in infinite_ok
        )
        if not (math.isinf(value) and f.name in infinite_ok):
            at_most(value, name, limits[f.name], error=ConfigError)
