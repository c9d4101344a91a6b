"""PNG figures of a texture analysis, as the thesis shows them (Figs. 5.25-5.30).

Each function draws one figure into a file with matplotlib's Agg backend (no window) and returns
the path: distances of single features and pairs, class densities and scatters of the best, the
preprocessing steps, an image's block grid and a map of classified blocks. A figure that cannot
be written raises :class:`texture.errors.OutputError` naming the file.
"""

from collections.abc import Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt
import numpy as np
from scipy.stats import gaussian_kde

from texture.errors import OutputError
from texture.preprocess import equalise, quantise
from texture.selection import Ranked

__all__ = [
    "plot_bd_1d",
    "plot_bd_2d",
    "plot_block_grid",
    "plot_class_map",
    "plot_densities",
    "plot_preprocessing",
    "plot_scatters",
]

_COLOURS = ("tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple", "tab:brown")


def _save(fig: plt.Figure, path: Path) -> Path:
    try:
        fig.tight_layout()
        fig.savefig(path, dpi=110)
    except (OSError, ValueError) as err:  # ValueError: a suffix matplotlib cannot write
        raise OutputError(
            f"{path}: cannot write the figure ({getattr(err, 'strerror', None) or err}); "
            "give a .png path in a writable folder"
        ) from err
    finally:
        plt.close(fig)  # also on failure: pyplot keeps every open figure alive
    return path


def plot_bd_1d(
    ranked: Sequence[Ranked], names: Sequence[str], path: Path, highlight: int = 3
) -> Path:
    """Bar chart of every single feature's distance, in feature order (Fig. 5.27).

    Args:
        ranked: the single features ranked best first (:func:`texture.rank_singles`).
        names: the feature names, by feature index.
        path: the PNG file to write.
        highlight: this many best features are drawn in red.

    Returns:
        ``path``.

    Raises:
        OutputError: the file cannot be written.
    """
    bd = np.zeros(len(names))
    for r in ranked:
        bd[r.features[0]] = r.bd
    best = {r.features[0] for r in ranked[:highlight]}
    fig, ax = plt.subplots(figsize=(max(6.0, 0.3 * len(names)), 4))
    colours = ["tab:red" if f in best else "tab:blue" for f in range(len(names))]
    ax.bar(np.arange(1, len(names) + 1), bd, color=colours)
    ax.set_xticks(np.arange(1, len(names) + 1), names, rotation=90, fontsize=7)
    ax.set_ylabel("Bhattacharyya distance")
    ax.set_title(f"Single features (best {highlight} in red)")
    return _save(fig, path)


def plot_bd_2d(ranked: Sequence[Ranked], names: Sequence[str], path: Path, top: int = 20) -> Path:
    """Bar chart of the best ``top`` feature pairs (Fig. 5.28).

    Args:
        ranked: the feature pairs ranked best first (:func:`texture.rank_pairs`).
        names: the feature names, by feature index.
        path: the PNG file to write.
        top: how many of the best pairs to show.

    Returns:
        ``path``.

    Raises:
        OutputError: the file cannot be written.
    """
    shown = list(ranked[:top])
    labels = [f"{names[a]}, {names[b]}" for a, b in (r.features for r in shown)]
    fig, ax = plt.subplots(figsize=(8, 4.5))
    ax.bar(np.arange(1, len(shown) + 1), [r.bd for r in shown], color="tab:blue")
    ax.set_xticks(np.arange(1, len(shown) + 1), labels, rotation=90, fontsize=7)
    ax.set_ylabel("Bhattacharyya distance")
    ax.set_title(f"Best {len(shown)} of {len(ranked)} feature pairs")
    return _save(fig, path)


def plot_densities(
    Xs: np.ndarray,
    y: np.ndarray,
    classes: Sequence[str],
    features: Sequence[int],
    names: Sequence[str],
    path: Path,
) -> Path:
    """Kernel density of each class along each of the given single features (Fig. 5.29).

    Args:
        Xs: standardised samples (n, d).
        y: class index of each sample (n,).
        classes: the class names, by index.
        features: the feature indices to draw, one panel each.
        names: the feature names, by feature index.
        path: the PNG file to write.

    Returns:
        ``path``.

    Raises:
        OutputError: the file cannot be written.
    """
    fig, axes = plt.subplots(1, len(features), figsize=(4 * len(features), 3.4), squeeze=False)
    for ax, f in zip(axes[0], features, strict=True):
        lo, hi = np.percentile(Xs[:, f], [0.5, 99.5])
        pad = 0.1 * (hi - lo + 1e-9)
        grid = np.linspace(lo - pad, hi + pad, 300)
        for c, name in enumerate(classes):
            values = Xs[y == c, f]
            if np.ptp(values) > 0:
                ax.plot(grid, gaussian_kde(values)(grid), color=_COLOURS[c % 6], label=name)
            else:
                ax.axvline(values[0], color=_COLOURS[c % 6], label=f"{name} (constant)")
        ax.set_xlabel(f"{names[f]} (standardised)")
        ax.set_ylabel("density")
        ax.legend(fontsize=8)
    return _save(fig, path)


def plot_scatters(
    Xs: np.ndarray,
    y: np.ndarray,
    classes: Sequence[str],
    pairs: Sequence[tuple[int, ...]],
    names: Sequence[str],
    path: Path,
) -> Path:
    """Scatter plots of the samples in the best feature pairs (Fig. 5.30).

    Args:
        Xs: standardised samples (n, d).
        y: class index of each sample (n,).
        classes: the class names, by index.
        pairs: the feature index pairs to draw, one panel each.
        names: the feature names, by feature index.
        path: the PNG file to write.

    Returns:
        ``path``.

    Raises:
        OutputError: the file cannot be written.
    """
    cols = min(2, len(pairs))
    rows = int(np.ceil(len(pairs) / cols))
    fig, axes = plt.subplots(rows, cols, figsize=(4.5 * cols, 3.8 * rows), squeeze=False)
    for ax, (a, b) in zip(axes.ravel(), pairs, strict=False):
        for c, name in enumerate(classes):
            sel = y == c
            ax.scatter(Xs[sel, a], Xs[sel, b], s=4, alpha=0.5, color=_COLOURS[c % 6], label=name)
        ax.set_xlabel(names[a])
        ax.set_ylabel(names[b])
        ax.legend(fontsize=8, markerscale=3)
    for ax in axes.ravel()[len(pairs) :]:
        ax.axis("off")
    return _save(fig, path)


def plot_block_grid(grey_u8: np.ndarray, block_px: int, title: str, path: Path) -> Path:
    """An image with its grid of blocks, each one training sample (Fig. 5.26).

    Args:
        grey_u8: uint8 grey image (H, W).
        block_px: block side, px.
        title: the figure's title.
        path: the PNG file to write.

    Returns:
        ``path``.

    Raises:
        OutputError: the file cannot be written.
    """
    h, w = grey_u8.shape
    fig, ax = plt.subplots(figsize=(6.4, 6.4 * h / w + 0.4))
    ax.imshow(grey_u8, cmap="gray", vmin=0, vmax=255)
    for x in range(0, (w // block_px) * block_px + 1, block_px):
        ax.axvline(x - 0.5, color="yellow", lw=0.6)
    for yy in range(0, (h // block_px) * block_px + 1, block_px):
        ax.axhline(yy - 0.5, color="yellow", lw=0.6)
    ax.set_title(title)
    ax.axis("off")
    return _save(fig, path)


def plot_preprocessing(
    grey_u8: np.ndarray, levels: int, title: str, equalise_histogram: bool, path: Path
) -> Path:
    """The image, equalised (if the analysis did), and quantised to ``levels`` (Fig. 5.25).

    Args:
        grey_u8: uint8 grey image (H, W).
        levels: grey levels Ng of the quantised panel.
        title: the start of each panel's title.
        equalise_histogram: whether the analysis equalised before quantising.
        path: the PNG file to write.

    Returns:
        ``path``.

    Raises:
        OutputError: the file cannot be written.
    """
    eq = equalise(grey_u8) if equalise_histogram else grey_u8
    q = quantise(eq, levels)
    fig, axes = plt.subplots(1, 3, figsize=(12, 3.6))
    for ax, img, sub, vmax in (
        (axes[0], grey_u8, "as recorded", 255),
        (axes[1], eq, "histogram equalised" if equalise_histogram else "not equalised", 255),
        (axes[2], q, f"quantised, Ng = {levels}", levels - 1),
    ):
        ax.imshow(img, cmap="gray", vmin=0, vmax=vmax)
        ax.set_title(f"{title}: {sub}", fontsize=9)
        ax.axis("off")
    return _save(fig, path)


def plot_class_map(
    grey_u8: np.ndarray, labels: np.ndarray, classes: Sequence[str], block_px: int, path: Path
) -> Path:
    """The image with each block tinted by its class, and a legend with the class shares.

    Args:
        grey_u8: uint8 grey image (H, W).
        labels: class index of every block, int (rows, cols).
        classes: the class names, by index.
        block_px: block side, px.
        path: the PNG file to write.

    Returns:
        ``path``.

    Raises:
        OutputError: the file cannot be written.
    """
    h, w = grey_u8.shape
    fig, ax = plt.subplots(figsize=(6.4, 6.4 * h / w + 0.6))
    ax.imshow(grey_u8, cmap="gray", vmin=0, vmax=255)
    rgba = np.zeros((*labels.shape, 4))
    for c in range(len(classes)):
        rgba[labels == c] = matplotlib.colors.to_rgba(_COLOURS[c % 6], alpha=0.35)
    extent = (-0.5, labels.shape[1] * block_px - 0.5, labels.shape[0] * block_px - 0.5, -0.5)
    ax.imshow(rgba, extent=extent, interpolation="nearest")
    ax.set_xlim(-0.5, w - 0.5)
    ax.set_ylim(h - 0.5, -0.5)
    counts = np.bincount(labels.ravel(), minlength=len(classes))
    handles = [
        matplotlib.patches.Patch(
            color=_COLOURS[c % 6], label=f"{name}: {100 * counts[c] / labels.size:.1f} %"
        )
        for c, name in enumerate(classes)
    ]
    ax.legend(handles=handles, loc="lower right", fontsize=8)
    ax.axis("off")
    return _save(fig, path)
