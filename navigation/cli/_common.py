"""Small helpers the command-line modules share: progress bars and JSON output."""

import json
import sys
from collections.abc import Iterable
from typing import Any

from tqdm import tqdm

__all__ = ["print_json", "progress_bar"]


def progress_bar(desc: str, unit: str = "img"):
    """A wrapper (iterable, total) -> iterable that shows a bar on stderr when it is a terminal."""

    def wrap(items: Iterable, total: int) -> Iterable:
        return tqdm(items, total=total, desc=desc, unit=unit, disable=None, file=sys.stderr)

    return wrap


def print_json(data: Any) -> None:
    """Write one JSON document to stdout."""
    sys.stdout.write(json.dumps(data, indent=2) + "\n")
