"""What the command-line modules share: argument types, progress bars, JSON output.

Argument types turn a bad value into argparse's usage error (exit code 2) at parse time, naming
the value, instead of a library error later::

    parser.add_argument("--frames", type=whole(1, "give at least 1 frame"))
    parser.add_argument("--workers", type=WORKERS, default=None)
    parser.add_argument("--distance-m", type=positive)
"""

import argparse
import json
import math
import sys
from collections.abc import Callable, Iterable
from typing import Any

__all__ = ["SEED", "WORKERS", "positive", "print_json", "progress_bar", "whole"]


def whole(least: int, words: str) -> Callable[[str], int]:
    """An argparse type: a whole number of at least ``least``, else ``words`` in the error."""

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not a whole number") from None
        if value < least:
            raise argparse.ArgumentTypeError(f"{value}: {words}")
        return value

    return parse


def positive(text: str) -> float:
    """An argparse type: a positive finite number."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not (math.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f"{text}: use a positive number")
    return value


WORKERS = whole(1, "use at least 1 worker")
SEED = whole(0, "give a non-negative seed")


def progress_bar(desc: str, unit: str = "img"):
    """A wrapper (iterable, total) -> iterable that shows a bar on stderr when it is a terminal."""

    def wrap(items: Iterable, total: int) -> Iterable:
        from tqdm import tqdm  # only when a bar is shown: the command starts without it

        return tqdm(items, total=total, desc=desc, unit=unit, disable=None, file=sys.stderr)

    return wrap


def print_json(data: Any) -> None:
    """Write one JSON document to stdout."""
    sys.stdout.write(json.dumps(data, indent=2) + "\n")
