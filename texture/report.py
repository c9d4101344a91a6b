"""Write a texture analysis to a folder: report.md, report.json, CSV tables and PNG figures.

The JSON holds at least ``n_samples``, ``classes``, ``features``, ``bd_1d``
(``[{"features": [name], "bd": x}]``), ``bd_2d`` (``[{"features": [a, b], "bd": x}]``) and
``loo`` (``[{"features": [...], "error": x}]``), each sorted best first. Text files are
UTF-8 (file names that are not are shown with ``\\xff`` escapes,
:func:`texture.imagefile.shown_name`); a file that cannot be written raises
:class:`texture.errors.OutputError` naming it.
"""

import csv
import json
from pathlib import Path
from typing import Any

import numpy as np

from texture import plots
from texture._markdown import section, table
from texture.analysis import TextureAnalysis, standardised
from texture.dataset import TextureDataset, read_grey
from texture.errors import OutputError
from texture.imagefile import DEFAULT_LIMIT, ImageLimit, shown_name
from texture.knn import CrossValidation, Evaluation

__all__ = ["report_dict", "write_report"]


def _names(data: TextureDataset, features: tuple[int, ...]) -> list[str]:
    return [data.params.features[f] for f in features]


def _evaluation(e: Evaluation, classes: tuple[str, ...]) -> dict[str, Any]:
    return {
        "error": e.error,
        "accuracy": 1 - e.error,
        "n": e.n,
        "ci": [e.ci_low, e.ci_high],
        "confidence": e.confidence,
        "confusion": {"classes": list(classes), "counts": e.confusion.tolist()},
    }


def _cv(cv: CrossValidation, data: TextureDataset) -> dict[str, Any]:
    out = _evaluation(cv.pooled, data.classes)
    out["folds"] = cv.folds
    out["fold_errors"] = list(cv.fold_errors)
    out["grouped_by_image"] = cv.grouped
    out["image_ci"] = None if cv.image_ci is None else list(cv.image_ci)
    if cv.selected:
        out["selected_per_fold"] = [_names(data, s) for s in cv.selected]
    return out


def report_dict(
    data: TextureDataset, analysis: TextureAnalysis, test: TextureDataset | None = None
) -> dict[str, Any]:
    """The machine-readable report (what report.json holds, without its ``figures``).

    Args:
        data: the training data set the analysis ran on.
        analysis: the result of :func:`texture.analyse` on ``data``.
        test: the independent test set, if the analysis had one.

    Returns:
        A JSON-ready dict; feature subsets are given by name, lists are sorted best first.
    """
    p = data.params
    s = analysis.settings
    return {
        "n_samples": data.n_samples,
        "n_images": len(data.images),
        "classes": list(data.classes),
        "class_counts": {c: int(n) for c, n in zip(data.classes, np.bincount(data.y), strict=True)},
        "features": list(p.features),
        "params": {
            "block_px": p.block_px,
            "levels": p.levels,
            "distance_px": p.distance_px,
            "equalise": p.equalise,
        },
        "settings": {
            "k": s.k,
            "top_1d": s.top_1d,
            "top_2d": s.top_2d,
            "sfs_max": s.sfs_max,
            "select_features": s.select_features,
            "folds": s.folds,
            "seed": s.seed,
            "confidence": s.confidence,
        },
        "bd_1d": [
            {"features": _names(data, r.features), "bd": r.bd, "regularised": r.regularised}
            for r in analysis.bd_1d
        ],
        "bd_2d": [
            {"features": _names(data, r.features), "bd": r.bd, "regularised": r.regularised}
            for r in analysis.bd_2d
        ],
        "loo": [
            {
                "features": _names(data, r.features),
                "error": r.error,
                "errors": r.errors,
                "n": r.n,
                "source": r.source,
            }
            for r in analysis.loo
        ],
        "sfs": [
            {"features": _names(data, st.features), "bd": st.bd, "loo_error": st.loo_error}
            for st in analysis.sfs
        ],
        "selected": _names(data, analysis.selected),
        "cv": {name: _cv(cv, data) for name, cv in analysis.cv.items()},
        "test": (
            {
                "n_samples": test.n_samples,
                "results": {n: _evaluation(e, data.classes) for n, e in analysis.test.items()},
            }
            if test is not None
            else None
        ),
    }


def _unwritable(path: Path, err: OSError) -> OutputError:
    return OutputError(
        f"{path}: cannot write it ({err.strerror or err}); check the path and its permissions"
    )


def _write_text(path: Path, text: str) -> Path:
    try:
        path.write_text(text, encoding="utf-8", errors="backslashreplace")
    except OSError as err:
        raise _unwritable(path, err) from err
    return path


def _write_csv(path: Path, header: list[str], rows: list[list[Any]]) -> Path:
    try:
        with path.open("w", encoding="utf-8", newline="", errors="backslashreplace") as fh:
            writer = csv.writer(fh)
            writer.writerow(header)
            writer.writerows(rows)
    except OSError as err:
        raise _unwritable(path, err) from err
    return path


def _pct(x: float) -> str:
    return f"{100 * x:.1f} %"


def _span(low: float, high: float) -> str:
    return f"{_pct(low)} - {_pct(high)}"


def _ridge(row: dict[str, Any]) -> str:
    return " (ridge)" if row["regularised"] else ""


def _subset(names: list[str], n_features: int) -> str:
    if len(names) == n_features > 6:
        return f"all {n_features} features"
    if len(names) > 6:
        return f"{len(names)} features: {', '.join(names[:6])}, ..."
    return ", ".join(names)


def _summary(rep: dict[str, Any]) -> list[str]:
    return [
        "# Texture classification report",
        "",
        f"{rep['n_samples']} blocks of {rep['params']['block_px']} px from {rep['n_images']} "
        f"images; classes: "
        + ", ".join(f"{c} ({n})" for c, n in rep["class_counts"].items())
        + f". Ng = {rep['params']['levels']}, d = {rep['params']['distance_px']} px, "
        f"kNN with k = {rep['settings']['k']}. Features: {len(rep['features'])}.",
    ]


def _distances(rep: dict[str, Any]) -> list[str]:
    singles = [
        [i, r["features"][0], f"{r['bd']:.3f}{_ridge(r)}"] for i, r in enumerate(rep["bd_1d"], 1)
    ]
    pairs = [
        [i, ", ".join(r["features"]), f"{r['bd']:.3f}{_ridge(r)}"]
        for i, r in enumerate(rep["bd_2d"][:20], 1)
    ]
    return [
        *section(
            "Bhattacharyya distance, single features (best first)",
            table(["rank", "feature", "BD"], singles, "rlr"),
        ),
        *section(
            f"Bhattacharyya distance, pairs (best 20 of {len(rep['bd_2d'])}; all in bd_2d.csv)",
            table(["rank", "pair", "BD"], pairs, "rlr"),
        ),
    ]


def _selection(rep: dict[str, Any]) -> list[str]:
    sfs = [
        [len(st["features"]), ", ".join(st["features"]), f"{st['bd']:.3f}", _pct(st["loo_error"])]
        for st in rep["sfs"]
    ]
    loo = [
        [
            _subset(r["features"], len(rep["features"])),
            r["source"],
            _pct(r["error"]),
            f"{r['errors']} / {r['n']}",
        ]
        for r in rep["loo"]
    ]
    return [
        *section(
            "Forward selection by BD",
            table(["size", "features", "BD", "LOO error"], sfs, "rlrr"),
        ),
        *section(
            "Leave-one-out error of kNN (eq. 4.10), best first",
            table(["features", "chosen as", "error", "misclassified"], loo, "llrr"),
            [
                "Leave-one-out tests each block against all others, including blocks of the same "
                "photograph, and the subsets were chosen on the same data, so it is optimistic "
                "(as the thesis notes)."
            ],
        ),
    ]


def _cross_validation(rep: dict[str, Any], level: str) -> list[str]:
    grouped = all(cv["grouped_by_image"] for cv in rep["cv"].values())
    caveat = (
        "The folds keep every photograph whole (no block of a test photograph was trained "
        "on), and the standardisation and any feature selection are fitted on the training "
        "folds only. The block interval treats blocks as independent; the image interval "
        "(a bootstrap over photographs) does not, and is the one to trust."
        if grouped
        else "**A class has a single photograph, so the folds split photographs: blocks "
        "of one photograph were both trained and tested on, and these errors are as "
        "optimistic as leave-one-out.** Record more photographs per class."
    )
    header = [
        "method",
        "folds",
        "grouped by image",
        "error",
        f"{level} interval (blocks)",
        f"{level} interval (images)",
    ]
    rows = [
        [
            name,
            cv["folds"],
            "yes" if cv["grouped_by_image"] else "no",
            _pct(cv["error"]),
            _span(*cv["ci"]),
            "-" if cv["image_ci"] is None else _span(*cv["image_ci"]),
        ]
        for name, cv in rep["cv"].items()
    ]
    return section("Stratified cross-validation", [caveat], table(header, rows, "lrlrll"))


def _test_set(rep: dict[str, Any], level: str) -> list[str]:
    rows = [[name, _pct(e["error"]), _span(*e["ci"])] for name, e in rep["test"]["results"].items()]
    return section(
        f"Independent test set ({rep['test']['n_samples']} blocks)",
        table(["features", "error", f"{level} interval"], rows, "lrl"),
    )


def _markdown(rep: dict[str, Any], figures: list[Path]) -> str:
    level = f"{100 * rep['settings']['confidence']:g} %"
    lines = [
        *_summary(rep),
        *_distances(rep),
        *_selection(rep),
        *_cross_validation(rep, level),
        *(_test_set(rep, level) if rep["test"] else []),
        *section("Figures", [f"![{f.stem}]({f.name})" for f in figures]),
    ]
    return "\n".join(lines) + "\n"


def _write_tables(out: Path, rep: dict[str, Any], data: TextureDataset) -> list[Path]:
    """The CSV tables: distances, LOO errors, selection steps, fold errors and every sample."""
    loo = [
        [" ".join(r["features"]), r["source"], r["error"], r["errors"], r["n"]] for r in rep["loo"]
    ]
    sfs = [
        [len(s["features"]), " ".join(s["features"]), s["bd"], s["loo_error"]] for s in rep["sfs"]
    ]
    folds = [
        [name, i, e] for name, cv in rep["cv"].items() for i, e in enumerate(cv["fold_errors"], 1)
    ]
    samples = [
        [data.classes[c], shown_name(data.images[g].name), int(o[0]), int(o[1]), *row]
        for c, g, o, row in zip(data.y, data.groups, data.origins_xy, data.X, strict=True)
    ]
    return [
        _write_csv(
            out / "bd_1d.csv",
            ["feature", "bd", "regularised"],
            [[r["features"][0], r["bd"], r["regularised"]] for r in rep["bd_1d"]],
        ),
        _write_csv(
            out / "bd_2d.csv",
            ["feature_a", "feature_b", "bd", "regularised"],
            [[*r["features"], r["bd"], r["regularised"]] for r in rep["bd_2d"]],
        ),
        _write_csv(out / "loo.csv", ["features", "source", "error", "errors", "n"], loo),
        _write_csv(out / "sfs.csv", ["size", "features", "bd", "loo_error"], sfs),
        _write_csv(out / "cv_folds.csv", ["method", "fold", "error"], folds),
        _write_csv(
            out / "samples.csv", ["class", "image", "x", "y", *data.params.features], samples
        ),
    ]


def _write_figures(
    out: Path, data: TextureDataset, analysis: TextureAnalysis, limit: ImageLimit
) -> list[Path]:
    """The figures: distances, densities and scatters of the best, and each class's first image."""
    names = data.params.features
    settings = analysis.settings
    Xs = standardised(data)
    figures = [plots.plot_bd_1d(analysis.bd_1d, names, out / "bd_1d.png", settings.top_1d)]
    top_single = [r.features[0] for r in analysis.bd_1d[: max(1, settings.top_1d)]]
    figures.append(
        plots.plot_densities(
            Xs, data.y, data.classes, top_single, names, out / "density_best_1d.png"
        )
    )
    if analysis.bd_2d:
        figures.append(plots.plot_bd_2d(analysis.bd_2d, names, out / "bd_2d.png"))
        top_pairs = [r.features for r in analysis.bd_2d[: max(1, settings.top_2d)]]
        figures.append(
            plots.plot_scatters(
                Xs, data.y, data.classes, top_pairs, names, out / "scatter_best_2d.png"
            )
        )
    p = data.params
    for c, name in enumerate(data.classes):
        first = data.images[int(data.groups[np.flatnonzero(data.y == c)[0]])]
        grey = read_grey(first, limit)
        figures.append(
            plots.plot_preprocessing(
                grey,
                p.levels,
                f"{name} ({shown_name(first.name)})",
                p.equalise,
                out / f"preprocessing_{name}.png",
            )
        )
        figures.append(
            plots.plot_block_grid(
                grey, p.block_px, f"{name}: {shown_name(first.name)}", out / f"blocks_{name}.png"
            )
        )
    return figures


def write_report(
    data: TextureDataset,
    analysis: TextureAnalysis,
    out_dir: Path,
    test: TextureDataset | None = None,
    limit: ImageLimit = DEFAULT_LIMIT,
) -> list[Path]:
    """Write report.md, report.json, the CSV tables and the figures into ``out_dir``.

    Every text file is UTF-8.

    Args:
        data: the training data set the analysis ran on.
        analysis: the result of :func:`texture.analyse` on ``data``.
        out_dir: the folder to write into, created if missing; files in it are replaced.
        test: the independent test set, if the analysis had one.
        limit: the largest image read again for the figures (the one the data set was read
            with).

    Returns:
        The paths written: report.md, report.json, the CSV tables, then the figures.

    Raises:
        OutputError: a file that cannot be written.
        DatasetError: a source image that can no longer be read for its figures.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    rep = report_dict(data, analysis, test)
    tables = _write_tables(out, rep, data)
    figures = _write_figures(out, data, analysis, limit)
    rep["figures"] = [f.name for f in figures]
    json_path = _write_text(out / "report.json", json.dumps(rep, indent=2) + "\n")
    md_path = _write_text(out / "report.md", _markdown(rep, figures))
    return [md_path, json_path, *tables, *figures]
