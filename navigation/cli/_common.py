"""What the command-line modules share: argument types, progress bars, output, camera files.

Every command module imports only the standard library, this module and
:mod:`navigation.errors` at module level, so that ``mailbot --help`` starts at once; the
library (NumPy, OpenCV, SciPy, ...) is imported inside the handler that needs it. This module
keeps that rule too: :func:`progress_bar` and :func:`load_camera` import their heavy parts when
they are called.

Argument types turn a bad value into argparse's usage error (exit code 2) at parse time, naming
the value, instead of a library error later::

    parser.add_argument("--frames", type=whole(1, "give at least 1 frame"))
    parser.add_argument("--workers", type=WORKERS, default=None)
    parser.add_argument("--distance-m", type=up_to(100.0, "m"))

A handler ends with :func:`emit`: the result as JSON with ``--json``, else a line for people::

    emit(result, json=args.json, line=f"wrote {result['images']} images to {args.out}")
"""

import argparse
import json
import math
import os
import re
import sys
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from vision.camera import CameraModel

__all__ = [
    "OUT_FOLDER",
    "SEED",
    "SQUARE_MM",
    "WORKERS",
    "CommandParser",
    "board_pattern",
    "emit",
    "load_camera",
    "positive",
    "print_json",
    "progress_bar",
    "up_to",
    "whole",
    "within",
]


class CommandParser(argparse.ArgumentParser):
    """The parser of ``mailbot`` and its subcommands (argparse makes the subparsers of the
    same class): a word that starts with a minus and a digit, or is ``-inf``, is a value, not
    an option, so ``--points -5000,-5000,1,1`` and ``--turn -inf`` reach the flag's own check
    (argparse's own rule takes only ``-5`` and ``-0.5`` as numbers)."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self._negative_number_matcher = re.compile(r"^-(\d|\.\d|inf(inity)?\b|nan\b)", re.I)


def whole(least: int, words: str, most: int | None = None) -> Callable[[str], int]:
    """An argparse type: a whole number from ``least`` to ``most``.

    Args:
        least: the smallest value accepted.
        words: what to do instead, shown after the offending value (``"0: use at least 1
            worker"``).
        most: the largest value accepted (None: no limit); a larger one is refused with
            ``"use at most MOST"``.

    Returns:
        A function str -> int that raises :class:`argparse.ArgumentTypeError`, which argparse
        turns into a usage error (exit code 2).
    """

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not a whole number; {words}") from None
        if value < least:
            raise argparse.ArgumentTypeError(f"{value}: {words}")
        if most is not None and value > most:
            raise argparse.ArgumentTypeError(f"{value}: use at most {most:,}")
        return value

    return parse


def positive(text: str) -> float:
    """An argparse type: a positive finite number.

    Raises:
        argparse.ArgumentTypeError: not a number, or zero, negative, infinite or NaN.
    """
    return _number(text, math.inf, "")


def up_to(most: float, unit: str) -> Callable[[str], float]:
    """An argparse type: a positive number of at most ``most`` (a physical range: a distance
    in a room, a square of a printed board); the message gives the range in ``unit``."""

    def parse(text: str) -> float:
        return _number(text, most, unit)

    return parse


def _number(text: str, most: float, unit: str) -> float:
    within = f" up to {most:g} {unit}" if math.isfinite(most) else ""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"{text!r} is not a number; use a positive number{within}"
        ) from None
    if not (math.isfinite(value) and 0 < value <= most):
        raise argparse.ArgumentTypeError(f"{text}: use a positive number{within}")
    return value


def within(limit: float, unit: str) -> Callable[[str], float]:
    """An argparse type: a number from ``-limit`` to ``limit`` (a signed physical quantity, such
    as a speed either way); the message gives the range in ``unit``."""

    def parse(text: str) -> float:
        words = f"use a number from {-limit:g} to {limit:g} {unit}"
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not a number; {words}") from None
        if not (math.isfinite(value) and -limit <= value <= limit):
            raise argparse.ArgumentTypeError(f"{text}: {words}")
        return value

    return parse


def board_pattern(text: str) -> tuple[int, int]:
    """An argparse type: a chessboard's inner corners, ``COLSxROWS`` (``9x6``), each from 2
    to 50 (a board of 10 x 7 squares is 9x6; none printed has more than 51 squares a side).

    Raises:
        argparse.ArgumentTypeError: not of that form, or out of range.
    """
    match = re.fullmatch(r"\s*(\d+)\s*[xX]\s*(\d+)\s*", text)
    if not match:
        raise argparse.ArgumentTypeError(
            f"{text!r}: write the inner corners as COLSxROWS, e.g. 9x6 for a board of 10 x 7 "
            "squares"
        )
    cols, rows = int(match[1]), int(match[2])
    if not (2 <= cols <= 50 and 2 <= rows <= 50):
        raise argparse.ArgumentTypeError(
            f"{text}: use 2 to 50 inner corners each way; a board of 10 x 7 squares is 9x6"
        )
    return cols, rows


WORKERS = whole(1, "use at least 1 worker", most=1024)
# a chessboard's square: a printed board's, up to a metre
SQUARE_MM = up_to(1000.0, "mm")
SEED = whole(0, "give a non-negative seed")

OUT_FOLDER = (
    "output folder, written whole when the command ends: an earlier run of the same command "
    "there is replaced; a folder mailbot did not write is refused"
)
"""The help of every ``--out`` that names a run folder (:class:`navigation.io.NewRunFolder`)."""


def progress_bar(desc: str, unit: str = "img"):
    """A wrapper (iterable, total) -> iterable that shows a bar on stderr when it is a terminal."""

    def wrap(items: Iterable, total: int) -> Iterable:
        from tqdm import tqdm  # only when a bar is shown: the command starts without it

        return tqdm(items, total=total, desc=desc, unit=unit, disable=None, file=sys.stderr)

    return wrap


def print_json(data: Any) -> None:
    """Write one JSON document to stdout."""
    sys.stdout.write(json.dumps(data, indent=2) + "\n")


def emit(result: Any, *, json: bool, line: str | Callable[[], str]) -> None:
    """A command's output: ``result`` as one JSON document, or its text for people.

    Args:
        result: what ``--json`` prints (JSON-serialisable), or a function that makes it (JSON
            data is never callable), so that nothing is read or formatted for nobody.
        json: print ``result`` as JSON (the command's ``--json`` flag).
        line: the text printed without ``--json`` (one line or several), or a function that
            makes it.
    """
    if json:
        print_json(result() if callable(result) else result)
    else:
        print(line() if callable(line) else line)


def load_camera(path: Path) -> "CameraModel":
    """A camera file: JSON (``mailbot calibrate``'s camera.json) or OpenCV YAML/XML.

    Raises:
        CameraModelError: for a missing or unusable file.
    """
    from vision.camera import CameraModel  # OpenCV: only for the commands that read a camera

    path = Path(path)
    if path.suffix.lower() in (".yml", ".yaml", ".xml"):
        return CameraModel.load_opencv_yaml(path)
    return CameraModel.load_json(path)


def add_scheduler(parser: argparse.ArgumentParser, what: str, note: str = "") -> None:
    """``--scheduler ADDRESS`` (default ``$DASK_SCHEDULER_ADDRESS``): ``what`` runs on that
    Dask scheduler's workers instead of local processes (:func:`navigation.parallel.run_all`)."""
    parser.add_argument(
        "--scheduler",
        metavar="ADDRESS",
        default=os.environ.get("DASK_SCHEDULER_ADDRESS") or None,
        help=f"run {what} on the workers of this Dask scheduler, tcp://HOST:8786 (default: "
        f"$DASK_SCHEDULER_ADDRESS, else local processes; needs mailbot[cluster]{note})",
    )
