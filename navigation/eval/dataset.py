"""What the offline evaluations (``mailbot eval ...``) share: reading a folder of labelled
images, reading an image for a camera, running a function over the images on every core, and
the summary statistics of errors.

A data set is a folder of images, usually with ``labels.jsonl`` beside them: one JSON object per
line, ``{"image": "f.png", ...}``, ``image`` (a path relative to the folder) required and every
other field optional (the simulator's data sets write it; a person can write one for real
photographs). Without a labels file every image in the folder (the suffixes of
:data:`IMAGE_SUFFIXES`: ``.png``, ``.jpg``, ``.jpeg``, ``.bmp``, ``.tif``, ``.tiff``, ``.pgm``,
``.ppm``) is evaluated, unlabelled. Each evaluation names the fields it reads and how to check
them (:class:`Field`); a field it does not read is left alone.

A label names a file inside its folder: a relative path without ``..``, that is still inside
the folder once symbolic links are followed (a link to a photograph elsewhere is refused: copy
the file in). So a labels file from elsewhere cannot make an evaluation read, and copy into its
report, ``/etc/passwd`` or a file beside the folder.
"""

import json
import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from navigation.errors import DatasetError
from texture.imagefile import IMAGE_SUFFIXES

__all__ = ["IMAGE_SUFFIXES", "Field", "Labelled", "error_stats", "read_dataset"]

LABELS = "labels.jsonl"


@dataclass(frozen=True)
class Field:
    """A label field an evaluation reads: its name and what its value must be.

    Attributes:
        name: the JSON key.
        kind: "number" (finite int or float), "text" (a string), "bool", or "choice".
        choices: the allowed strings for "choice".
    """

    name: str
    kind: str
    choices: tuple[str, ...] = ()

    def check(self, value: Any, where: str) -> Any:
        """The value, checked (ints become floats for "number").

        Raises:
            DatasetError: naming the place, the field and the value, and what it should be.
        """
        if self.kind == "number":
            ok = isinstance(value, int | float) and not isinstance(value, bool)
            if not ok or not math.isfinite(value):
                raise DatasetError(f"{where}: {self.name} = {value!r} should be a finite number")
            return float(value)
        if self.kind == "text" and not isinstance(value, str):
            raise DatasetError(f"{where}: {self.name} = {value!r} should be a string")
        if self.kind == "bool" and not isinstance(value, bool):
            raise DatasetError(f"{where}: {self.name} = {value!r} should be true or false")
        if self.kind == "choice" and value not in self.choices:
            raise DatasetError(
                f"{where}: {self.name} = {value!r}; use one of {', '.join(self.choices)}"
            )
        return value


@dataclass(frozen=True)
class Labelled:
    """One image of a data set and the label fields the evaluation reads (only those given)."""

    name: str
    path: Path
    labels: dict[str, Any]


def _images_in(folder: Path) -> list[Path]:
    images = sorted(
        p for p in folder.iterdir() if p.is_file() and p.suffix.lower() in IMAGE_SUFFIXES
    )
    for path in images:
        _inside(folder, path.name, str(folder))
    return images


def _inside(folder: Path, name: str, where: str) -> Path:
    """The file ``name`` of ``folder``, refused unless it is inside it (see the module)."""
    relative = Path(name)
    if relative.is_absolute():
        raise DatasetError(
            f"{where}: the image {name} is an absolute path; a label names a file inside its "
            f"folder: give its path relative to {folder}"
        )
    if ".." in relative.parts:
        raise DatasetError(
            f"{where}: the image {name} leads out of {folder} ('..'); a label names a file "
            "inside its folder: give a path without '..'"
        )
    path = folder / relative
    try:
        real, home = path.resolve(), folder.resolve()
    except (OSError, ValueError) as err:  # a loop of links, a NUL in the name
        raise DatasetError(
            f"{where}: the image {name!r} is not a usable name ({err}); give a file's name"
        ) from err
    if home not in real.parents:
        raise DatasetError(
            f"{where}: the image {name} is, through a symbolic link, {real}, outside {folder}; "
            "copy the file into the folder, or give a file that is there"
        )
    return path


def read_dataset(folder: Path, fields: Sequence[Field]) -> tuple[Labelled, ...]:
    """The images of a data set folder and their checked labels.

    Args:
        folder: the folder of images, with or without ``labels.jsonl``.
        fields: the label fields to read and check; other fields are ignored.

    Raises:
        DatasetError: a folder that is missing or has no images, a labels file that cannot be
            read, a line that is not a JSON object, without ``image``, naming a file outside
            the folder, a missing file or one named before, or a malformed field (the message
            names the line); an image file that is a link out of the folder.
    """
    folder = Path(folder)
    if not folder.is_dir():
        what = "a file, not a folder" if folder.exists() else "no such folder"
        raise DatasetError(f"{folder}: {what} of images; give the folder of the data set")
    labels = folder / LABELS
    if not labels.exists():
        images = _images_in(folder)
        if not images:
            raise DatasetError(
                f"{folder}: no images ({', '.join(IMAGE_SUFFIXES)}) and no {LABELS}; "
                "point at a folder of images"
            )
        return tuple(Labelled(p.name, p, {}) for p in images)
    try:
        text = labels.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as err:
        raise DatasetError(
            f"{labels}: cannot read the labels ({err}); save it as UTF-8 text, or remove it"
        ) from err
    out: list[Labelled] = []
    seen: dict[str, int] = {}
    wanted = {f.name: f for f in fields}
    for number, line in enumerate(text.splitlines(), 1):
        if not line.strip():
            continue
        where = f"{labels}:{number}"
        try:
            record = json.loads(line)
        except json.JSONDecodeError as err:
            raise DatasetError(f"{where}: not JSON ({err.msg}); write one object per line") from err
        if not isinstance(record, dict):
            raise DatasetError(f'{where}: a JSON object {{"image": ...}} is expected')
        name = record.get("image")
        if not isinstance(name, str) or not name.strip():
            raise DatasetError(
                f'{where}: "image" is missing or not a file name; give each line its image, '
                '{"image": "view_0000.png", ...}'
            )
        if name in seen:
            raise DatasetError(
                f"{where}: {name} is already labelled on line {seen[name]}; give each image "
                "one line"
            )
        seen[name] = number
        path = _inside(folder, name, where)
        if not path.is_file():
            raise DatasetError(
                f"{where}: the image {name} is not in {folder}; check the name, or remove the line"
            )
        checked = {
            key: wanted[key].check(value, where)
            for key, value in record.items()
            if key in wanted and value is not None
        }
        out.append(Labelled(name, path, checked))
    if not out:
        raise DatasetError(f"{labels}: no images are listed; write one JSON object per image")
    return tuple(out)


def error_stats(errors: Sequence[float], sds: Sequence[float] | None = None) -> dict | None:
    """Summary of signed errors: count, median, 90th percentile and largest of |error|, mean,
    and (with standard deviations) the share of errors within 2 sd. None for no errors."""
    e = np.asarray(errors, dtype=np.float64)
    if e.size == 0:
        return None
    a = np.abs(e)
    out = {
        "n": int(e.size),
        "median_abs": float(np.median(a)),
        "p90_abs": float(np.percentile(a, 90)),
        "max_abs": float(a.max()),
        "mean": float(e.mean()),
    }
    if sds is not None:
        s = np.asarray(sds, dtype=np.float64)
        out["within_2sd"] = float(np.mean(a <= 2 * s))
    return out
