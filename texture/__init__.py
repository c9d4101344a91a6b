"""Texture classification: GLCM Haralick features, Bhattacharyya selection, kNN.

What the thesis's Example 4 did to tell floor from ceiling, for any number of surface classes::

    grey = texture.to_grey(bgr)
    bf = texture.block_features(grey, block=32, levels=8, distance=1)   # (n_blocks, 20)
    P = texture.glcm(texture.preprocess(grey), levels=8)                # (4, 8, 8)
    f = texture.haralick(P)                                             # (4, 14)

Errors derive from :class:`texture.TextureError` (see :mod:`texture.errors`).
"""

from texture.analysis import AnalysisSettings, TextureAnalysis, analyse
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
from texture.knn import cross_validate, holdout_error, loo_error
from texture.model import BlockClassification, TextureModel, classify_blocks, train
from texture.preprocess import equalise, preprocess, quantise, to_grey
from texture.selection import forward_select, rank_pairs, rank_singles

__all__ = [
    "DIRECTIONS_DEG",
    "FEATURE_SETS",
    "HARALICK_LONG_NAMES",
    "HARALICK_NAMES",
    "AnalysisSettings",
    "BlockClassification",
    "BlockFeatures",
    "DatasetError",
    "FeatureNameError",
    "ImageFileError",
    "ImageInputError",
    "ModelError",
    "OutputError",
    "TextureAnalysis",
    "TextureDataset",
    "TextureError",
    "TextureModel",
    "TextureParams",
    "analyse",
    "bhattacharyya",
    "block_features",
    "block_glcm",
    "build_dataset",
    "classify_blocks",
    "cross_validate",
    "equalise",
    "forward_select",
    "glcm",
    "haralick",
    "holdout_error",
    "loo_error",
    "preprocess",
    "quantise",
    "rank_pairs",
    "rank_singles",
    "read_grey",
    "resolve_features",
    "to_grey",
    "train",
]
