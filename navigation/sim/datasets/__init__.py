"""Labelled image sets from the simulator, for offline evaluation and training: one folder of
images with ``labels.jsonl`` beside them (``mailbot sim dataset --kind KIND``).

::

    summary = write_dataset("doorplates", Path("out/plates"), frames=200, seed=7)
    summary.labels, summary.counts               # out/plates/labels.jsonl, {"doorplates": 220}

:data:`KINDS` names every kind, the module that writes it and the options it takes; every kind
is written by :class:`~navigation.sim.datasets.writer.DatasetWriter` and returns a
:class:`~navigation.sim.datasets.writer.DatasetSummary`. This face imports nothing heavy: a
writer's module (OpenCV, the renderer) is imported when its kind is written.
"""

import importlib
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from navigation._lazy import attach
from navigation.errors import UsageError

if TYPE_CHECKING:
    from navigation.sim.datasets.writer import DatasetSummary


@dataclass(frozen=True)
class DatasetKind:
    """How one kind of data set is written.

    Attributes:
        module: the module of its writer.
        function: the writer, called ``function(*args, out_dir, frames, seed, **options)``
            with the options below and ``progress``, returning a ``DatasetSummary``.
        options: the keyword options it takes besides ``progress``.
        args: leading arguments (the kind, for a writer of several kinds).
    """

    module: str
    function: str
    options: tuple[str, ...] = ()
    args: tuple[Any, ...] = ()


_CORRIDOR = "navigation.sim.datasets.corridor"

KINDS: dict[str, DatasetKind] = {
    "corridor": DatasetKind(_CORRIDOR, "write_render_dataset", ("world",), ("corridor",)),
    "doorplates": DatasetKind(_CORRIDOR, "write_render_dataset", ("world",), ("doorplates",)),
    "positioning": DatasetKind(_CORRIDOR, "write_render_dataset", ("world",), ("positioning",)),
    "texture": DatasetKind("navigation.sim.datasets.texture", "write_texture_dataset"),
    "chessboard": DatasetKind(
        "navigation.sim.datasets.chessboard",
        "write_chessboard_dataset",
        ("camera", "pattern", "square_mm"),
    ),
    "photoplates": DatasetKind(
        "navigation.sim.datasets.photoplates", "write_photo_dataset", ("world",)
    ),
}
"""Every kind of data set, in the order ``mailbot sim dataset --help`` lists them."""


def write_dataset(kind: str, out_dir: Path, frames: int, seed: int, **options) -> "DatasetSummary":
    """Write a data set of one of :data:`KINDS`.

    Args:
        kind: the kind.
        out_dir: the folder, written whole or not at all; an earlier data set there is
            replaced once this one is complete (a folder mailbot did not write is refused).
        frames: images (per class for texture), >= 1.
        seed: >= 0; the same seed gives the same images, byte for byte.
        **options: ``progress`` (wraps an iterable, given its length: a progress bar) and the
            options of the kind (:attr:`DatasetKind.options`): ``world`` for the corridor kinds
            and photoplates; ``camera``, ``pattern`` and ``square_mm`` for chessboard.

    Returns:
        What was written: the folder, its ``labels.jsonl`` and the image count per class.

    Raises:
        UsageError: an unknown kind, an option the kind does not take, frames < 1, a negative
            seed, or a bad option value.
        DatasetWriteError: the folder or a file cannot be written.
    """
    spec = KINDS.get(kind)
    if spec is None:
        raise UsageError(f"kind {kind!r}: use one of {', '.join(KINDS)}")
    unknown = sorted(set(options) - {"progress", *spec.options})
    if unknown:
        takes = ", ".join(("progress", *spec.options))
        raise UsageError(f"{kind} data sets take no {', '.join(unknown)}; they take {takes}")
    write = getattr(importlib.import_module(spec.module), spec.function)
    return write(*spec.args, out_dir, frames, seed, **options)


_NAMES = {
    **dict.fromkeys(["RENDER_KINDS", "write_render_dataset"], "navigation.sim.datasets.corridor"),
    **dict.fromkeys(["write_photo_dataset"], "navigation.sim.datasets.photoplates"),
    **dict.fromkeys(["write_texture_dataset"], "navigation.sim.datasets.texture"),
    **dict.fromkeys(["write_chessboard_dataset"], "navigation.sim.datasets.chessboard"),
    **dict.fromkeys(["DatasetSummary", "DatasetWriter"], "navigation.sim.datasets.writer"),
}
__all__ = sorted([*_NAMES, "DatasetKind", "KINDS", "write_dataset"])
__getattr__, _dir = attach(__name__, _NAMES)


def __dir__() -> list[str]:
    return __all__
