"""Labelled image data sets from the simulator, for offline evaluation and for tests.

``texture``: photographs of the floor (carpet) and the ceiling (acoustic tiles), one folder per
class, as the thesis's Example 4 recorded them, plus ``labels.jsonl`` (one JSON object per image:
``{"image": "floor/floor_0000.png", "class": "floor", "seed": ...}``). The same seed gives the
same images, byte for byte.
"""

import json
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from navigation.errors import DatasetWriteError, UsageError
from navigation.sim.surfaces import SURFACES, photograph

__all__ = ["DATASET_KINDS", "DatasetSummary", "texture_image", "write_texture_dataset"]

DATASET_KINDS = ("texture",)


@dataclass(frozen=True)
class DatasetSummary:
    """What a data-set writer wrote: the folder, the label file and the image count per class."""

    out_dir: Path
    labels: Path
    counts: dict[str, int]


def texture_image(surface: str, seed: int, height_px: int = 480, width_px: int = 640) -> np.ndarray:
    """One simulated photograph of a surface ("floor" or "ceiling"), uint8 grey (H, W)."""
    rng = np.random.default_rng(seed)
    px_per_m = float(rng.uniform(320.0, 480.0))  # camera 0.9 - 1.4 m from the surface
    return photograph(SURFACES[surface](height_px, width_px, rng, px_per_m=px_per_m), rng)


def write_texture_dataset(
    out_dir: Path,
    frames: int,
    seed: int,
    progress: Callable[[Iterable, int], Iterable] | None = None,
) -> DatasetSummary:
    """Write ``frames`` photographs of each surface class under ``out_dir/<class>/``.

    Raises:
        DatasetWriteError: when the folder or a file cannot be written.
        UsageError: for frames < 1 or a negative seed.
    """
    if frames < 1:
        raise UsageError(f"frames = {frames}: ask for at least 1 image per class")
    if seed < 0:
        raise UsageError(f"seed = {seed}: use a non-negative integer")
    out = Path(out_dir)
    children = np.random.SeedSequence(seed).spawn(frames * len(SURFACES))
    jobs = [
        (name, i, int(children[c * frames + i].generate_state(1)[0]))
        for c, name in enumerate(SURFACES)
        for i in range(frames)
    ]
    labels = []
    try:
        for name in SURFACES:
            (out / name).mkdir(parents=True, exist_ok=True)
            for old in (out / name).glob(f"{name}_[0-9][0-9][0-9][0-9].png"):
                old.unlink()  # an earlier run's images: the labels will list only these
        for name, i, image_seed in progress(jobs, len(jobs)) if progress else jobs:
            rel = f"{name}/{name}_{i:04d}.png"
            if not cv2.imwrite(str(out / rel), texture_image(name, image_seed)):
                raise DatasetWriteError(f"{out / rel}: OpenCV could not write the image")
            labels.append({"image": rel, "class": name, "seed": image_seed})
        label_path = out / "labels.jsonl"
        label_path.write_text("".join(json.dumps(rec) + "\n" for rec in labels))
    except OSError as err:
        raise DatasetWriteError(f"{out}: cannot write the data set ({err})") from err
    return DatasetSummary(out, label_path, dict.fromkeys(SURFACES, frames))
