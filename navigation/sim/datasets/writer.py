"""The one writer of simulated data sets: a folder of images and ``labels.jsonl`` beside them,
one JSON object per image (UTF-8, names with accents as they are).

    with DatasetWriter(out, "corridor", frames, seed, progress=bar) as w:
        for i, ss in enumerate(w.progress(w.seeds())):
            image, label = draw(np.random.default_rng(ss))
            w.add(f"corridor_{i:04d}.png", image, label)
    summary = w.summary                                # the folder, labels.jsonl, counts

The writer checks the frame count, the seed and the folder, writes each image or raises into
a fresh folder beside the target (:class:`~navigation.io.NewRunFolder`), and when the block ends
without an error writes ``labels.jsonl`` and moves the folder into place, replacing an earlier
data set there: the labels list exactly the images in the folder, of one run. An error leaves
the target as it was.
"""

import json
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from types import TracebackType
from typing import Any

import numpy as np

from navigation._validate import whole
from navigation.errors import DatasetWriteError, NavigationError, UsageError
from navigation.io import NewRunFolder, RunFolder

__all__ = ["COMMAND", "LABELS", "DatasetSummary", "DatasetWriter"]

LABELS = "labels.jsonl"
COMMAND = "sim dataset"
"""The command whose run folders the writer writes (:class:`~navigation.io.NewRunFolder`)."""

Progress = Callable[[Iterable, int], Iterable]


@dataclass(frozen=True)
class DatasetSummary:
    """What a data-set writer wrote.

    Attributes:
        out_dir: the folder.
        labels: its ``labels.jsonl``.
        counts: images written per class (texture: per surface; other kinds: under the kind's
            name), in the order they were first written.
    """

    out_dir: Path
    labels: Path
    counts: dict[str, int]

    @property
    def images(self) -> int:
        """Images written, of every class."""
        return sum(self.counts.values())


class DatasetWriter:
    """Writes one data set; use it as a context manager (see the module docstring).

    Args:
        out_dir: the folder (its parents are created); an earlier data set there is replaced
            once this one is complete.
        kind: the data set's kind: the class its images count under unless :meth:`add` is
            given another.
        frames: how many images (or views, or per class) the caller will draw, >= 1.
        seed: >= 0; the caller's random streams come from it (:meth:`seeds`).
        progress: wraps an iterable, given its length (a progress bar); :meth:`progress`.

    Raises:
        UsageError: frames < 1 or a negative seed (or either not a whole number).
        DatasetWriteError: ``out_dir`` cannot take a data set: a file, a folder mailbot did not
            write, or a run of another command (:class:`~navigation.io.NewRunFolder`).
    """

    def __init__(
        self,
        out_dir: Path,
        kind: str,
        frames: int,
        seed: int,
        *,
        progress: Progress | None = None,
    ) -> None:
        self.out_dir = Path(out_dir)
        self.kind = kind
        self.frames = whole(frames, "frames", least=1)
        self.seed = whole(seed, "seed")
        self._progress = progress
        self._new = NewRunFolder(self.out_dir, COMMAND)
        self._folder: RunFolder | None = None
        self._labels: list[dict[str, Any]] = []
        self._counts: dict[str, int] = {}
        self._summary: DatasetSummary | None = None

    def seeds(self, n: int | None = None, *key: int) -> list[np.random.SeedSequence]:
        """``n`` (default: ``frames``) independent seed sequences spawned from the seed, or,
        with a ``key``, from ``[seed, *key]`` (a second family of streams, e.g. for extra
        views, that leaves the first one as it was)."""
        entropy = self.seed if not key else [self.seed, *key]
        return np.random.SeedSequence(entropy).spawn(self.frames if n is None else n)

    def progress(self, items: Sequence) -> Iterable:
        """``items``, through the progress wrapper when there is one."""
        return self._progress(items, len(items)) if self._progress else items

    def __enter__(self) -> "DatasetWriter":
        self._folder = self._new.__enter__()
        return self

    def add(self, name: str, image: np.ndarray, label: dict[str, Any], count_as: str = "") -> None:
        """Write one image and keep its label for ``labels.jsonl``.

        Args:
            name: the image's file, relative to the folder (subfolders are created).
            image: uint8 grey (H, W) or BGR (H, W, 3).
            label: its JSON object; its ``"image"`` must be ``name``.
            count_as: the class it counts under in the summary (default: the kind).

        Raises:
            DatasetWriteError: OpenCV cannot write the image, naming the file.
            UsageError: outside the ``with`` block, or a label for another image.
        """
        if self._folder is None or self._summary is not None:
            raise UsageError("DatasetWriter.add: call it inside `with DatasetWriter(...) as w`")
        if label.get("image") != name:
            raise UsageError(f"label {label.get('image')!r} for the image {name!r}: make them one")
        self._folder.image(name, image)
        self._labels.append(label)
        cls = count_as or self.kind
        self._counts[cls] = self._counts.get(cls, 0) + 1

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        if exc is None:
            try:
                # NaN stays allowed: the truth of a plate out of view has NaN corners
                text = "".join(json.dumps(x, ensure_ascii=False) + "\n" for x in self._labels)
                self._folder.text(LABELS, text)
            except BaseException as err:
                self._new.__exit__(type(err), err, err.__traceback__)
                raise
        self._new.__exit__(exc_type, exc, tb)
        if exc is not None:
            if isinstance(exc, OSError) and not isinstance(exc, NavigationError):
                raise DatasetWriteError(
                    f"{self.out_dir}: cannot write the data set ({exc}); check that the disk "
                    "is not full and that you may write there, or give another folder"
                ) from exc
            return
        self._summary = DatasetSummary(self.out_dir, self.out_dir / LABELS, dict(self._counts))

    @property
    def summary(self) -> DatasetSummary:
        """What was written, once the ``with`` block has ended.

        Raises:
            UsageError: before then.
        """
        if self._summary is None:
            raise UsageError("DatasetWriter.summary: read it after the `with` block has ended")
        return self._summary
