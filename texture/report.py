"""Write a texture analysis to a folder: report.md, report.json, CSV tables and PNG figures.

The JSON holds at least ``n_samples``, ``classes``, ``features``, ``bd_1d``
(``[{"features": [name], "bd": x}]``), ``bd_2d`` (``[{"features": [a, b], "bd": x}]``) and
``loo`` (``[{"features": [...], "error": x}]``), each sorted best first.
"""

import csv
import json
from pathlib import Path
from typing import Any

import numpy as np

from texture import plots
from texture.analysis import TextureAnalysis, standardised
from texture.dataset import TextureDataset, read_grey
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
    """The machine-readable report (what report.json holds)."""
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


def _write_csv(path: Path, header: list[str], rows: list[list[Any]]) -> Path:
    with path.open("w", newline="") as fh:
        writer = csv.writer(fh)
        writer.writerow(header)
        writer.writerows(rows)
    return path


def _pct(x: float) -> str:
    return f"{100 * x:.1f} %"


def _ridge(row: dict[str, Any]) -> str:
    return " (ridge)" if row["regularised"] else ""


def _subset(names: list[str], n_features: int) -> str:
    if len(names) == n_features > 6:
        return f"all {n_features} features"
    if len(names) > 6:
        return f"{len(names)} features: {', '.join(names[:6])}, ..."
    return ", ".join(names)


def _markdown(rep: dict[str, Any], figures: list[Path]) -> str:
    lines = [
        "# Texture classification report",
        "",
        f"{rep['n_samples']} blocks of {rep['params']['block_px']} px from {rep['n_images']} "
        f"images; classes: "
        + ", ".join(f"{c} ({n})" for c, n in rep["class_counts"].items())
        + f". Ng = {rep['params']['levels']}, d = {rep['params']['distance_px']} px, "
        f"kNN with k = {rep['settings']['k']}. Features: {len(rep['features'])}.",
        "",
        "## Bhattacharyya distance, single features (best first)",
        "",
        "| rank | feature | BD |",
        "|---:|---|---:|",
    ]
    lines += [
        f"| {i} | {r['features'][0]} | {r['bd']:.3f}{_ridge(r)} |"
        for i, r in enumerate(rep["bd_1d"], 1)
    ]
    lines += [
        "",
        f"## Bhattacharyya distance, pairs (best 20 of {len(rep['bd_2d'])}; all in bd_2d.csv)",
        "",
        "| rank | pair | BD |",
        "|---:|---|---:|",
    ]
    lines += [
        f"| {i} | {', '.join(r['features'])} | {r['bd']:.3f}{_ridge(r)} |"
        for i, r in enumerate(rep["bd_2d"][:20], 1)
    ]
    lines += [
        "",
        "## Forward selection by BD",
        "",
        "| size | features | BD | LOO error |",
        "|---:|---|---:|---:|",
    ]
    lines += [
        f"| {len(st['features'])} | {', '.join(st['features'])} | {st['bd']:.3f} | "
        f"{_pct(st['loo_error'])} |"
        for st in rep["sfs"]
    ]
    lines += [
        "",
        "## Leave-one-out error of kNN (eq. 4.10), best first",
        "",
        "| features | chosen as | error | misclassified |",
        "|---|---|---:|---:|",
    ]
    lines += [
        f"| {_subset(r['features'], len(rep['features']))} | {r['source']} | {_pct(r['error'])} | "
        f"{r['errors']} / {r['n']} |"
        for r in rep["loo"]
    ]
    level = f"{100 * rep['settings']['confidence']:g} %"
    grouped = all(cv["grouped_by_image"] for cv in rep["cv"].values())
    lines += [
        "",
        "Leave-one-out tests each block against all others, including blocks of the same "
        "photograph, and the subsets were chosen on the same data, so it is optimistic (as the "
        "thesis notes).",
        "",
        "## Stratified cross-validation",
        "",
        (
            "The folds keep every photograph whole (no block of a test photograph was trained "
            "on), and the standardisation and any feature selection are fitted on the training "
            "folds only. The block interval treats blocks as independent; the image interval "
            "(a bootstrap over photographs) does not, and is the one to trust."
            if grouped
            else "**A class has a single photograph, so the folds split photographs: blocks "
            "of one photograph were both trained and tested on, and these errors are as "
            "optimistic as leave-one-out.** Record more photographs per class."
        ),
        "",
        f"| method | folds | grouped by image | error | {level} interval (blocks) | "
        f"{level} interval (images) |",
        "|---|---:|---|---:|---|---|",
    ]
    for name, cv in rep["cv"].items():
        image = (
            "-"
            if cv["image_ci"] is None
            else (f"{_pct(cv['image_ci'][0])} - {_pct(cv['image_ci'][1])}")
        )
        lines.append(
            f"| {name} | {cv['folds']} | {'yes' if cv['grouped_by_image'] else 'no'} | "
            f"{_pct(cv['error'])} | {_pct(cv['ci'][0])} - {_pct(cv['ci'][1])} | {image} |"
        )
    if rep["test"]:
        lines += [
            "",
            f"## Independent test set ({rep['test']['n_samples']} blocks)",
            "",
            f"| features | error | {level} interval |",
            "|---|---:|---|",
        ]
        for name, e in rep["test"]["results"].items():
            lines.append(
                f"| {name} | {_pct(e['error'])} | {_pct(e['ci'][0])} - {_pct(e['ci'][1])} |"
            )
    lines += ["", "## Figures", ""]
    lines += [f"![{f.stem}]({f.name})" for f in figures]
    return "\n".join(lines) + "\n"


def write_report(
    data: TextureDataset,
    analysis: TextureAnalysis,
    out_dir: Path,
    test: TextureDataset | None = None,
) -> list[Path]:
    """Write report.md, report.json, the CSV tables and the figures into ``out_dir``.

    Returns:
        The paths written.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    rep = report_dict(data, analysis, test)
    names = data.params.features
    Xs = standardised(data)
    written: list[Path] = []

    written.append(
        _write_csv(
            out / "bd_1d.csv",
            ["feature", "bd", "regularised"],
            [[r["features"][0], r["bd"], r["regularised"]] for r in rep["bd_1d"]],
        )
    )
    written.append(
        _write_csv(
            out / "bd_2d.csv",
            ["feature_a", "feature_b", "bd", "regularised"],
            [[*r["features"], r["bd"], r["regularised"]] for r in rep["bd_2d"]],
        )
    )
    written.append(
        _write_csv(
            out / "loo.csv",
            ["features", "source", "error", "errors", "n"],
            [
                [" ".join(r["features"]), r["source"], r["error"], r["errors"], r["n"]]
                for r in rep["loo"]
            ],
        )
    )
    written.append(
        _write_csv(
            out / "sfs.csv",
            ["size", "features", "bd", "loo_error"],
            [
                [len(s["features"]), " ".join(s["features"]), s["bd"], s["loo_error"]]
                for s in rep["sfs"]
            ],
        )
    )
    written.append(
        _write_csv(
            out / "cv_folds.csv",
            ["method", "fold", "error"],
            [
                [name, i, e]
                for name, cv in rep["cv"].items()
                for i, e in enumerate(cv["fold_errors"], 1)
            ],
        )
    )
    written.append(
        _write_csv(
            out / "samples.csv",
            ["class", "image", "x", "y", *names],
            [
                [data.classes[c], data.images[g].name, int(o[0]), int(o[1]), *row]
                for c, g, o, row in zip(data.y, data.groups, data.origins_xy, data.X, strict=True)
            ],
        )
    )

    figures = [
        plots.plot_bd_1d(analysis.bd_1d, names, out / "bd_1d.png", analysis.settings.top_1d),
    ]
    top_single = [r.features[0] for r in analysis.bd_1d[: max(1, analysis.settings.top_1d)]]
    figures.append(
        plots.plot_densities(
            Xs, data.y, data.classes, top_single, names, out / "density_best_1d.png"
        )
    )
    if analysis.bd_2d:
        figures.append(plots.plot_bd_2d(analysis.bd_2d, names, out / "bd_2d.png"))
        top_pairs = [r.features for r in analysis.bd_2d[: max(1, analysis.settings.top_2d)]]
        figures.append(
            plots.plot_scatters(
                Xs, data.y, data.classes, top_pairs, names, out / "scatter_best_2d.png"
            )
        )
    for c, name in enumerate(data.classes):
        first = data.images[int(data.groups[np.flatnonzero(data.y == c)[0]])]
        grey = read_grey(first)
        figures.append(
            plots.plot_preprocessing(
                grey,
                data.params.levels,
                f"{name} ({first.name})",
                data.params.equalise,
                out / f"preprocessing_{name}.png",
            )
        )
        figures.append(
            plots.plot_block_grid(
                grey, data.params.block_px, f"{name}: {first.name}", out / f"blocks_{name}.png"
            )
        )
    rep["figures"] = [f.name for f in figures]
    written += figures

    json_path = out / "report.json"
    json_path.write_text(json.dumps(rep, indent=2) + "\n")
    md_path = out / "report.md"
    md_path.write_text(_markdown(rep, figures))
    return [md_path, json_path, *written]
