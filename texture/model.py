"""A trained texture classifier: standardiser, kNN training set, and how to make features.

Saved as a NumPy ``.npz`` archive without pickles: arrays ``X`` (standardised training samples),
``y``, ``mean``, ``scale`` and a JSON string ``meta`` (format version, class names, feature
names, block size, levels, distance, equalisation, k, selected feature columns).
"""

import json
import zipfile
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from texture._validate import check_k
from texture.dataset import TextureDataset, TextureParams
from texture.errors import ModelError
from texture.features import block_features, resolve_features
from texture.knn import Standardiser, knn_predict
from texture.selection import forward_select

__all__ = ["BlockClassification", "TextureModel", "classify_blocks", "train"]

FORMAT = "mailbot-texture-model/1"


@dataclass(frozen=True)
class TextureModel:
    """Everything needed to classify the blocks of a new image.

    Attributes:
        params: how the feature vectors were made (all columns of the training data).
        classes: class names, indexed by label.
        columns: indices into ``params.features`` that the classifier uses.
        standardiser: mean and scale of the training data, over ``columns``.
        X: standardised training samples (n, len(columns)).
        y: training labels (n,).
        k: neighbours that vote.
    """

    params: TextureParams
    classes: tuple[str, ...]
    columns: tuple[int, ...]
    standardiser: Standardiser
    X: np.ndarray
    y: np.ndarray
    k: int

    @property
    def feature_names(self) -> tuple[str, ...]:
        """The names of the features the classifier uses, in column order."""
        return tuple(self.params.features[c] for c in self.columns)

    def save(self, path: Path) -> None:
        """Write the model as an ``.npz`` archive without pickles (see the module docstring).

        Args:
            path: the file to write; it is replaced if it exists.

        Raises:
            OSError: the file cannot be written.
        """
        meta = {
            "format": FORMAT,
            "classes": list(self.classes),
            "features": list(self.params.features),
            "columns": list(self.columns),
            "block_px": self.params.block_px,
            "levels": self.params.levels,
            "distance_px": self.params.distance_px,
            "equalise": self.params.equalise,
            "k": self.k,
        }
        with Path(path).open("wb") as fh:
            np.savez_compressed(
                fh,
                X=self.X,
                y=self.y,
                mean=self.standardiser.mean,
                scale=self.standardiser.scale,
                meta=np.array(json.dumps(meta)),
            )

    @classmethod
    def load(cls, path: Path) -> "TextureModel":
        """Read a model written by :meth:`save`.

        Args:
            path: the ``.npz`` file.

        Returns:
            The model, with its arrays' shapes checked against its metadata.

        Raises:
            ModelError: a missing or damaged file, or one of another format.
        """
        path = Path(path)
        try:
            data = np.load(path, allow_pickle=False)
            if not isinstance(data, np.lib.npyio.NpzFile):
                raise ValueError("a single array, not an .npz archive")
            with data:
                meta = json.loads(str(data["meta"]))
                arrays = {k: data[k] for k in ("X", "y", "mean", "scale")}
        except FileNotFoundError as err:
            raise ModelError(
                f"{path}: no such model file; train one with `mailbot texture train`"
            ) from err
        except (OSError, ValueError, KeyError, zipfile.BadZipFile) as err:
            raise ModelError(
                f"{path}: not a texture model (.npz from `mailbot texture train`); train one"
            ) from err
        if not isinstance(meta, dict) or meta.get("format") != FORMAT:
            found = meta.get("format") if isinstance(meta, dict) else type(meta).__name__
            raise ModelError(f"{path}: model format {found!r}, expected {FORMAT!r}; retrain it")
        try:
            params = TextureParams(
                int(meta["block_px"]),
                int(meta["levels"]),
                int(meta["distance_px"]),
                resolve_features(meta["features"]),
                bool(meta["equalise"]),
            )
            columns = tuple(int(c) for c in meta["columns"])
            model = cls(
                params,
                tuple(str(c) for c in meta["classes"]),
                columns,
                Standardiser(arrays["mean"], arrays["scale"]),
                arrays["X"],
                arrays["y"],
                int(meta["k"]),
            )
        except (KeyError, TypeError, ValueError) as err:
            raise ModelError(f"{path}: damaged model ({err!r}); retrain it") from err
        n = len(columns)
        shapes_ok = (
            model.X.ndim == 2
            and model.X.shape[1] == n
            and len(model.y) == len(model.X)
            and model.standardiser.mean.shape == (n,)
            and model.standardiser.scale.shape == (n,)
            and all(0 <= c < len(params.features) for c in columns)
        )
        if not shapes_ok:
            raise ModelError(f"{path}: damaged model (array shapes do not agree); retrain it")
        return model


def train(
    dataset: TextureDataset,
    k: int = 1,
    columns: Sequence[int] | None = None,
    select: int | None = None,
) -> TextureModel:
    """Fit the standardiser on the training data and keep it for kNN.

    Args:
        dataset: the training data.
        k: neighbours that vote, 1 .. n_samples - 1.
        columns: feature columns to use; all by default.
        select: instead of ``columns``, keep this many features chosen by forward selection
            with the Bhattacharyya criterion on the training data.

    Returns:
        The model: the training samples of the chosen columns, standardised, and the scaler.

    Raises:
        ModelError: k or select out of range, or both columns and select given.
    """
    check_k(k, dataset.n_samples, ModelError)
    if select is not None:
        if columns is not None:
            raise ModelError("give feature columns or a number to select, not both")
        if not 1 <= select <= dataset.X.shape[1]:
            raise ModelError(f"select = {select}: choose 1 to {dataset.X.shape[1]} of the features")
        X_all = Standardiser.fit(dataset.X).apply(dataset.X)
        columns = forward_select(X_all, dataset.y, select)[-1].features
    cols = tuple(range(dataset.X.shape[1])) if columns is None else tuple(int(c) for c in columns)
    X = dataset.X[:, cols]
    scaler = Standardiser.fit(X)
    Xs = scaler.apply(X)
    return TextureModel(dataset.params, dataset.classes, cols, scaler, Xs, dataset.y, k)


@dataclass(frozen=True)
class BlockClassification:
    """Classes of the blocks of one image.

    Attributes:
        labels: int (rows, cols), class index of every block.
        classes: class names.
        block_px: block side, px.
        shares: fraction of blocks in each class, by name.
    """

    labels: np.ndarray
    classes: tuple[str, ...]
    block_px: int
    shares: dict[str, float]


def classify_blocks(model: TextureModel, grey_u8: np.ndarray) -> BlockClassification:
    """Classify every block of a grey image with a trained model (pure: array in, result out).

    Args:
        model: a trained model.
        grey_u8: uint8 grey image (H, W), at least one block in size.

    Returns:
        The class of every block and the share of each class.

    Raises:
        ImageInputError: an image that is not 8-bit grey or is smaller than a block.
    """
    p = model.params
    bf = block_features(grey_u8, p.block_px, p.levels, p.distance_px, p.features, p.equalise)
    X = model.standardiser.apply(bf.values[:, list(model.columns)])
    labels = knn_predict(model.X, model.y, X, model.k)
    counts = np.bincount(labels, minlength=len(model.classes))
    shares = {c: float(counts[i] / len(labels)) for i, c in enumerate(model.classes)}
    grid = labels.reshape(bf.grid.rows, bf.grid.cols)
    return BlockClassification(grid, model.classes, p.block_px, shares)
