"""Texture classification: GLCM Haralick features, Bhattacharyya selection, kNN.

What the thesis's Example 4 did to tell floor from ceiling, for any number of surface classes::

    grey = texture.to_grey(bgr)
    bf = texture.block_features(grey, block=32, levels=8, distance=1)   # (n_blocks, 20)
    P = texture.glcm(texture.preprocess(grey), levels=8)                # (4, 8, 8)
    f = texture.haralick(P)                                             # (4, 14)

Errors derive from :class:`texture.TextureError` (see :mod:`texture.errors`).

The classifier's names (kNN, the model, the analysis) import scikit-learn, a second's work: they
are imported on first use (PEP 562), so that reading an image file (:mod:`texture.imagefile`,
which every package uses) does not pay for it.
"""

import importlib

from texture.bhattacharyya import bhattacharyya
from texture.dataset import TextureDataset, TextureParams, build_dataset, read_grey
from texture.errors import (
    DatasetError,
    FeatureNameError,
    ImageFileError,
    ImageInputError,
    ModelError,
    OutputError,
    TextureError,
)
from texture.features import FEATURE_SETS, BlockFeatures, block_features, resolve_features
from texture.glcm import DIRECTIONS_DEG, block_glcm, glcm
from texture.haralick import HARALICK_LONG_NAMES, HARALICK_NAMES, haralick
from texture.preprocess import equalise, preprocess, quantise, to_grey
from texture.selection import forward_select, rank_pairs, rank_singles

_LAZY = {
    **dict.fromkeys(["AnalysisSettings", "TextureAnalysis", "analyse"], "texture.analysis"),
    **dict.fromkeys(["cross_validate", "holdout_error", "loo_error"], "texture.knn"),
    **dict.fromkeys(
        ["BlockClassification", "TextureModel", "classify_blocks", "train"], "texture.model"
    ),
}


def __getattr__(name: str) -> object:
    try:
        module = _LAZY[name]
    except KeyError:
        raise AttributeError(f"module 'texture' has no attribute {name!r}") from None
    return getattr(importlib.import_module(module), name)


def __dir__() -> list[str]:
    return list(__all__)


__all__ = [
    "DIRECTIONS_DEG",
    "FEATURE_SETS",
    "HARALICK_LONG_NAMES",
    "HARALICK_NAMES",
    "BlockFeatures",
    "DatasetError",
    "FeatureNameError",
    "ImageFileError",
    "ImageInputError",
    "ModelError",
    "OutputError",
    "TextureDataset",
    "TextureError",
    "TextureParams",
    "bhattacharyya",
    "block_features",
    "block_glcm",
    "build_dataset",
    "equalise",
    "forward_select",
    "glcm",
    "haralick",
    "preprocess",
    "quantise",
    "rank_pairs",
    "rank_singles",
    "read_grey",
    "resolve_features",
    "to_grey",
]
__all__ += sorted(_LAZY)  # imported on first use (above)
