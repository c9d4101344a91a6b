"""Texture data sets: folders of images, one folder per class, cut into blocks of features.

:func:`build_dataset` reads every image of every class folder (:data:`IMAGE_SUFFIXES`) and
gives a :class:`TextureDataset`: one row of features per block, with its class, source image
and position. This module reads files (the edge of the package); the features come from the
pure :func:`texture.block_features`. Files are read by the one reader of image files,
:func:`texture.imagefile.read_image_file` (an unreadable one raises ``ImageFileError``);
unsuitable inputs raise ``DatasetError``.
"""

import logging
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from texture.errors import DatasetError, ImageInputError
from texture.features import block_features, resolve_features
from texture.imagefile import DEFAULT_LIMIT, IMAGE_SUFFIXES, ImageLimit, read_image_file, shown_name
from texture.preprocess import to_grey

__all__ = ["IMAGE_SUFFIXES", "TextureDataset", "TextureParams", "build_dataset", "read_grey"]

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class TextureParams:
    """How images become feature vectors.

    Attributes:
        block_px: side of the square blocks, px.
        levels: grey levels Ng after quantisation.
        distance_px: co-occurrence distance d, px.
        features: feature names, one per column.
        equalise: histogram-equalise before quantising.
    """

    block_px: int = 32
    levels: int = 8
    distance_px: int = 1
    features: tuple[str, ...] = resolve_features("thesis")
    equalise: bool = True


@dataclass(frozen=True)
class TextureDataset:
    """Feature vectors of the blocks of labelled images.

    Attributes:
        X: float64 (n_samples, n_features), raw (not standardised).
        y: int (n_samples,), class index into ``classes``.
        groups: int (n_samples,), index into ``images`` of the image each block came from.
        origins_xy: int (n_samples, 2), top-left pixel of each block in its image.
        classes: class names.
        images: paths of the source images.
        params: how the features were computed.
    """

    X: np.ndarray
    y: np.ndarray
    groups: np.ndarray
    origins_xy: np.ndarray
    classes: tuple[str, ...]
    images: tuple[Path, ...]
    params: TextureParams

    @property
    def n_samples(self) -> int:
        """The number of blocks (rows of ``X``)."""
        return len(self.y)


def read_grey(path: Path, limit: ImageLimit = DEFAULT_LIMIT) -> np.ndarray:
    """Read an 8-bit image file as grey (colour is converted, as the thesis's step 1 does).

    Args:
        path: the image file.
        limit: the largest image read (:class:`texture.imagefile.ImageLimit`).

    Returns:
        uint8 array (H, W).

    Raises:
        ImageFileError: a file that is missing, not an image, truncated or damaged, not 8-bit
            or above the limit (:func:`texture.imagefile.read_image_file`).
        DatasetError: an image that cannot be made grey.
    """
    image = read_image_file(path, limit)
    try:
        return to_grey(image)
    except ImageInputError as err:
        raise DatasetError(f"{shown_name(path)}: {err}") from err


def list_images(folder: Path) -> list[Path]:
    """The image files of a folder, sorted by name; other files are skipped with a log line.

    Args:
        folder: the folder of one class's images.

    Returns:
        The paths of its files with a suffix of :data:`IMAGE_SUFFIXES` (hidden files left out).

    Raises:
        DatasetError: when the folder does not exist or holds no image files.
    """
    folder = Path(folder)
    if not folder.is_dir():
        raise DatasetError(f"{folder}: not a folder; give a folder of images for each class")
    files = sorted(p for p in folder.iterdir() if p.is_file() and not p.name.startswith("."))
    images = [p for p in files if p.suffix.lower() in IMAGE_SUFFIXES]
    for other in set(files) - set(images):
        log.debug("skipping %s: not an image suffix", other)
    if not images:
        raise DatasetError(
            f"{folder}: no images ({', '.join(sorted(IMAGE_SUFFIXES))}) in this folder"
        )
    return images


def build_dataset(
    class_dirs: Mapping[str, Path],
    params: TextureParams = TextureParams(),
    progress: Callable[[Iterable, int], Iterable] | None = None,
    min_classes: int = 2,
    limit: ImageLimit = DEFAULT_LIMIT,
) -> TextureDataset:
    """Features of every block of every image of every class folder.

    Args:
        class_dirs: class name -> folder of its images, in the order classes are numbered.
        params: block size, levels, distance, features.
        progress: optional wrapper (iterable, total) -> iterable, e.g. a progress bar.
        min_classes: fewest classes accepted (2 for training; 1 for a test set of one class).
        limit: the largest image read.

    Returns:
        The features of every block, with class, source image and position of each.

    Raises:
        DatasetError: fewer than ``min_classes`` classes, an empty or missing folder, a block
            larger than an image, a class with fewer than 2 blocks.
        ImageFileError: an image file that cannot be read (:func:`read_grey`).
    """
    if len(class_dirs) < min_classes:
        raise DatasetError(
            f"{len(class_dirs)} class given ({', '.join(class_dirs) or 'none'}); a classifier "
            f"needs at least {min_classes}: give --class NAME=DIR once per class"
        )
    jobs = [(c, p) for c, folder in class_dirs.items() for p in list_images(Path(folder))]
    iterator: Iterable = jobs if progress is None else progress(jobs, len(jobs))
    classes = tuple(class_dirs)
    X, y, groups, origins, images = [], [], [], [], []
    for name, path in iterator:
        grey = read_grey(path, limit)
        try:
            bf = block_features(
                grey,
                params.block_px,
                params.levels,
                params.distance_px,
                params.features,
                params.equalise,
            )
        except ImageInputError as err:
            raise DatasetError(f"{shown_name(path)}: {err}") from err
        X.append(bf.values)
        y.append(np.full(len(bf.values), classes.index(name)))
        groups.append(np.full(len(bf.values), len(images)))
        origins.append(bf.grid.origins_xy())
        images.append(path)
    y_all = np.concatenate(y)
    counts = np.bincount(y_all, minlength=len(classes))
    for name, count in zip(classes, counts, strict=True):
        if count < 2:
            raise DatasetError(
                f"class {name!r} has {count} block(s) of {params.block_px} px; it needs at "
                "least 2: add images or use smaller blocks"
            )
    return TextureDataset(
        np.concatenate(X),
        y_all,
        np.concatenate(groups),
        np.concatenate(origins),
        classes,
        tuple(images),
        params,
    )
