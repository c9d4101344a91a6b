"""The ``texture`` data set: photographs of the floor (carpet) and the ceiling (acoustic
tiles), one folder per class, as the thesis's Example 4 recorded them, plus ``labels.jsonl`` (one
JSON object per image: ``{"image": "floor/floor_0000.png", "class": "floor", "seed": ...}``).
The same seed gives the same images, byte for byte.
"""

from collections.abc import Callable, Iterable
from pathlib import Path

import numpy as np

from navigation.sim.datasets.writer import DatasetSummary, DatasetWriter
from navigation.sim.surfaces import SURFACES, photograph

__all__ = ["texture_image", "write_texture_dataset"]


def texture_image(surface: str, seed: int, height_px: int = 480, width_px: int = 640) -> np.ndarray:
    """One simulated photograph of a surface ("floor" or "ceiling"), uint8 grey (H, W)."""
    rng = np.random.default_rng(seed)
    px_per_m = float(rng.uniform(320.0, 480.0))  # camera 0.9 - 1.4 m from the surface
    return photograph(SURFACES[surface](height_px, width_px, rng, px_per_m=px_per_m), rng)


def write_texture_dataset(
    out_dir: Path,
    frames: int,
    seed: int,
    *,
    progress: Callable[[Iterable, int], Iterable] | None = None,
) -> DatasetSummary:
    """Write ``frames`` photographs of each surface class under ``out_dir/<class>/``.

    Returns:
        The folder, its labels and ``frames`` images per class.

    Raises:
        DatasetWriteError: when the folder or a file cannot be written.
        UsageError: for frames < 1 or a negative seed.
    """
    writer = DatasetWriter(out_dir, "texture", frames, seed, progress=progress)
    children = writer.seeds(frames * len(SURFACES))
    jobs = [
        (name, i, int(children[c * frames + i].generate_state(1)[0]))
        for c, name in enumerate(SURFACES)
        for i in range(frames)
    ]
    with writer as w:
        for name, i, image_seed in w.progress(jobs):
            rel = f"{name}/{name}_{i:04d}.png"
            label = {"image": rel, "class": name, "seed": image_seed}
            w.add(rel, texture_image(name, image_seed), label, count_as=name)
    return w.summary
