"""Argument checks shared by navigation's parameter classes and functions."""

import math
from dataclasses import fields
from typing import Any

from navigation.errors import ConfigError


def _check_numbers(params: Any, section: str, infinite_ok: tuple[str, ...] = ()) -> None:
    for f in fields(params):
        value = getattr(params, f.name)
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise ConfigError(f"[{section}] {f.name} = {value!r}: it must be a number")
        if math.isnan(value) or value <= 0 or (math.isinf(value) and f.name not in infinite_ok):
            raise ConfigError(f"[{section}] {f.name} = {value}: use a positive finite number")
