"""Feature vectors of image blocks: which Haralick features, in which directions, in what order.

Names are ``<feature>_<direction>`` for one direction (``cor_135``), ``<feature>_mean`` for the
average over the four directions and ``<feature>_range`` for their range (max - min), with the
short feature names of :data:`texture.haralick.HARALICK_NAMES`. Two sets are predefined:

* ``thesis``: the 20 features of the thesis's Table 5.4, in its order: asm, con, cor and ent in
  the directions 0, 45, 90, 135, then the four averages.
* ``full``: all 14 features in the four directions (56), then their 14 means and 14 ranges (84).
"""

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from texture._validate import check_grey_u8
from texture.errors import FeatureNameError
from texture.glcm import DIRECTIONS_DEG, BlockGrid, block_glcm
from texture.haralick import HARALICK_NAMES, haralick
from texture.preprocess import preprocess

__all__ = [
    "FEATURE_SETS",
    "BlockFeatures",
    "all_feature_names",
    "block_features",
    "resolve_features",
]

_THESIS_BASE = ("asm", "con", "cor", "ent")


def _names(base: Sequence[str], summaries: Sequence[str]) -> tuple[str, ...]:
    directional = [f"{f}_{d}" for f in base for d in DIRECTIONS_DEG]
    return tuple(directional + [f"{f}_{s}" for s in summaries for f in base])


FEATURE_SETS: dict[str, tuple[str, ...]] = {
    "thesis": _names(_THESIS_BASE, ("mean",)),
    "full": _names(HARALICK_NAMES, ("mean", "range")),
}


def all_feature_names() -> tuple[str, ...]:
    """Every feature name that :func:`block_features` can compute.

    Returns:
        The names of the ``full`` set, in its order.
    """
    return FEATURE_SETS["full"]


def resolve_features(spec: str | Sequence[str]) -> tuple[str, ...]:
    """Turn a set name (``"thesis"``, ``"full"``) or a list of names into checked feature names.

    A string that is not a set name is read as comma-separated names (``"cor_0,ent_90"``).

    Args:
        spec: a set name, comma-separated names, or a sequence of names.

    Returns:
        The feature names, in the order given.

    Raises:
        FeatureNameError: naming the unknown feature and listing the valid forms.
    """
    if isinstance(spec, str):
        if spec in FEATURE_SETS:
            return FEATURE_SETS[spec]
        spec = [s.strip() for s in spec.split(",") if s.strip()]
    names = tuple(spec)
    if not names:
        raise FeatureNameError("no features given; name a set (thesis, full) or features")
    known = set(all_feature_names())
    for name in names:
        if name not in known:
            raise FeatureNameError(
                f"unknown feature {name!r}; use a set ({', '.join(FEATURE_SETS)}) or names "
                f"<feature>_<0|45|90|135|mean|range> with <feature> one of "
                f"{', '.join(HARALICK_NAMES)}"
            )
    if len(set(names)) != len(names):
        raise FeatureNameError(f"features {names} name one feature twice")
    return names


@dataclass(frozen=True)
class BlockFeatures:
    """One feature vector per image block.

    Attributes:
        values: float64 array (n_blocks, n_features).
        names: the feature names, one per column.
        grid: where the blocks lie; ``grid.origins_xy()`` gives each block's top-left pixel.
    """

    values: np.ndarray
    names: tuple[str, ...]
    grid: BlockGrid


def features_from_matrices(P: np.ndarray, names: Sequence[str]) -> np.ndarray:
    """Named features of stacks of co-occurrence matrices, one stack per block.

    Args:
        P: co-occurrence matrices (n, 4, Ng, Ng), directions in the order of DIRECTIONS_DEG.
        names: checked feature names (:func:`resolve_features`).

    Returns:
        float64 array (n, len(names)).
    """
    base = tuple(dict.fromkeys(name.rpartition("_")[0] for name in names))
    per_dir = haralick(P, base)  # (n, 4, len(base))
    columns = []
    for name in names:
        feat, _, which = name.rpartition("_")
        values = per_dir[:, :, base.index(feat)]
        if which == "mean":
            columns.append(values.mean(axis=1))
        elif which == "range":
            columns.append(values.max(axis=1) - values.min(axis=1))
        else:
            columns.append(values[:, DIRECTIONS_DEG.index(int(which))])
    return np.stack(columns, axis=1)


def block_features(
    grey_u8: np.ndarray,
    block: int = 32,
    levels: int = 8,
    distance: int = 1,
    features: str | Sequence[str] = "thesis",
    equalise_histogram: bool = True,
) -> BlockFeatures:
    """Texture feature vectors of every ``block`` x ``block`` block of a grey image.

    The image is equalised and quantised as a whole (the thesis's step 1), then cut into blocks
    from its top-left corner; a remainder narrower than a block is left out.

    Args:
        grey_u8: uint8 array (H, W); convert colour with :func:`texture.to_grey` first.
        block: block side in pixels.
        levels: grey levels Ng after quantisation.
        distance: co-occurrence distance d in pixels.
        features: a set name (``"thesis"``, ``"full"``) or feature names.
        equalise_histogram: equalise before quantising (the thesis does).

    Returns:
        :class:`BlockFeatures` with ``values`` of shape (n_blocks, n_features).

    Raises:
        ImageInputError: a colour, 16-bit or empty image, or a block larger than the image.
        FeatureNameError: an unknown feature name.
    """
    check_grey_u8(grey_u8)
    names = resolve_features(features)
    image_q = preprocess(grey_u8, levels, equalise_histogram)
    P, grid = block_glcm(image_q, levels, block, distance)
    return BlockFeatures(features_from_matrices(P, names), names, grid)
