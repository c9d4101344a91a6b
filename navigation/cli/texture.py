"""``mailbot texture ...``: reports, training and classification of surface textures."""

import argparse
import re
import time
from pathlib import Path
from typing import TYPE_CHECKING

from navigation.cli._common import OUT_FOLDER, SEED, emit, progress_bar, whole
from navigation.errors import UsageError

if TYPE_CHECKING:
    from navigation.config import TextureConfig
    from texture.dataset import TextureParams

__all__ = ["add_parsers"]


_CLASS_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.-]*")


def _class_pairs(values: list[str] | None, flag: str) -> dict[str, Path]:
    from texture.errors import DatasetError

    pairs: dict[str, Path] = {}
    for value in values or []:
        name, sep, folder = value.partition("=")
        if not sep or not name or not folder:
            raise DatasetError(
                f"{flag} {value!r}: write it as {flag} NAME=DIR, e.g. floor=img/floor"
            )
        if not _CLASS_NAME.fullmatch(name):
            raise DatasetError(
                f"{flag} {value!r}: a class name is letters, digits, '_', '-' or '.' (it names "
                "report files), e.g. floor"
            )
        if name in pairs:
            raise DatasetError(f"{flag} {name} is given twice; give each class once")
        pairs[name] = Path(folder)
    return pairs


def _settings(args: argparse.Namespace) -> "TextureConfig":
    from navigation.config import override

    return override(
        args.config_data.texture,
        block_px=args.block,
        levels=args.levels,
        distance_px=args.distance,
        features=args.features,
        k=args.k,
    )


def _params(cfg: "TextureConfig") -> "TextureParams":
    from texture.dataset import TextureParams
    from texture.features import resolve_features

    return TextureParams(
        cfg.block_px, cfg.levels, cfg.distance_px, resolve_features(cfg.features), cfg.equalise
    )


def _report(args: argparse.Namespace) -> int:
    from navigation.config import override
    from navigation.io import NewRunFolder
    from texture.analysis import AnalysisSettings, analyse
    from texture.dataset import build_dataset
    from texture.report import write_report

    cfg = override(_settings(args), folds=args.folds, seed=args.seed)
    params = _params(cfg)
    started = time.perf_counter()
    class_dirs = _class_pairs(args.cls, "--class")
    test_dirs = _class_pairs(args.test, "--test")
    new = NewRunFolder(args.out, "texture report", [*class_dirs.values(), *test_dirs.values()])
    new.check()  # before the features: a folder it cannot write is found at once
    limit = args.config_data.io.image_limit()
    data = build_dataset(class_dirs, params, progress_bar("features"), limit=limit)
    test = (
        build_dataset(test_dirs, params, progress_bar("test features"), 1, limit)
        if test_dirs
        else None
    )
    settings = AnalysisSettings(
        cfg.k,
        cfg.top_1d,
        cfg.top_2d,
        cfg.sfs_max,
        cfg.select_features,
        cfg.folds,
        cfg.seed,
        cfg.confidence,
    )
    analysis = analyse(data, settings, test)
    with new as out:
        written = write_report(data, analysis, out.path, test, limit)
    written = [new.final(p) for p in written]
    names = params.features
    best_loo = analysis.loo[0]
    cv_all = analysis.cv["all features"].pooled
    summary = {
        "out": str(args.out),
        "n_samples": data.n_samples,
        "classes": list(data.classes),
        "best_1d": {"features": [names[analysis.bd_1d[0].features[0]]], "bd": analysis.bd_1d[0].bd},
        "best_loo": {"features": [names[f] for f in best_loo.features], "error": best_loo.error},
        "cv_all_features": {"error": cv_all.error, "ci": [cv_all.ci_low, cv_all.ci_high]},
        "files": [p.name for p in written],
        "elapsed_s": round(time.perf_counter() - started, 2),
    }
    emit(
        summary,
        json=args.json,
        line=lambda: (
            f"{data.n_samples} blocks, classes {', '.join(data.classes)}; best single "
            f"feature {summary['best_1d']['features'][0]} (BD {analysis.bd_1d[0].bd:.2f}); "
            f"best LOO error {100 * best_loo.error:.1f} % with "
            f"{', '.join(summary['best_loo']['features'][:6])}; "
            f"{analysis.cv['all features'].folds}-fold CV error {100 * cv_all.error:.1f} % "
            f"[{100 * cv_all.ci_low:.1f}, {100 * cv_all.ci_high:.1f}]\n"
            f"report: {Path(args.out) / 'report.md'}"
        ),
    )
    return 0


def _train(args: argparse.Namespace) -> int:
    from navigation.io import check_out_file, new_file
    from texture.dataset import build_dataset
    from texture.model import train

    check_out_file(args.model, "--model")
    cfg = _settings(args)
    params = _params(cfg)
    if args.select is not None and args.select > len(params.features):  # before the work
        raise UsageError(
            f"--select {args.select}: choose 1 to {len(params.features)} of the features"
        )
    limit = args.config_data.io.image_limit()
    classes = _class_pairs(args.cls, "--class")
    data = build_dataset(classes, params, progress_bar("features"), limit=limit)
    model = train(data, cfg.k, select=args.select)
    with new_file(args.model) as partial:  # an earlier model stays whole until this one is
        model.save(partial)
    result = {
        "model": str(args.model),
        "classes": list(model.classes),
        "n_samples": data.n_samples,
        "features": list(model.feature_names),
        "k": model.k,
    }
    emit(
        result,
        json=args.json,
        line=(
            f"trained on {data.n_samples} blocks of {', '.join(model.classes)} with "
            f"{len(model.feature_names)} features ({', '.join(model.feature_names[:6])}"
            f"{', ...' if len(model.feature_names) > 6 else ''}); saved {args.model}"
        ),
    )
    return 0


def _map_file(image: Path, out: Path | None) -> Path:
    """Where ``classify`` writes its map: ``--out``, a PNG file (not a folder: a file flag
    names the file, as ``train --model`` does); by default ``<image stem>_classes.png`` in the
    working folder (beside the caller, not beside the image: a map in a class folder would be
    read as a photograph of that class by the next report)."""
    name = f"{image.stem}_classes.png"
    if out is None:
        return Path(name)
    if out.is_dir():
        raise UsageError(
            f"--out {out}: is a folder; give the name of the PNG file to write, e.g. {out / name}"
        )
    if out.suffix.lower() != ".png":
        raise UsageError(
            f"--out {out}: the class map is one PNG file; give a file name ending in .png, "
            f"e.g. {name}"
        )
    return out


def _classify(args: argparse.Namespace) -> int:
    from navigation.io import check_out_file, new_file
    from texture import plots
    from texture.dataset import read_grey
    from texture.errors import DatasetError, ImageInputError
    from texture.imagefile import shown_name
    from texture.model import TextureModel, classify_blocks

    out_png = _map_file(args.image, args.out)
    check_out_file(out_png, "--out")
    model = TextureModel.load(args.model)
    grey = read_grey(args.image, args.config_data.io.image_limit())
    image = shown_name(args.image)
    try:
        result = classify_blocks(model, grey)
    except ImageInputError as err:
        raise DatasetError(f"{image}: {err}") from err
    with new_file(out_png) as partial:
        plots.plot_class_map(grey, result.labels, result.classes, result.block_px, partial)
    payload = {
        "image": image,
        "blocks": list(result.labels.shape),
        "shares": result.shares,
        "majority": max(result.shares, key=result.shares.get),
        "map": shown_name(out_png),
    }
    shares = ", ".join(f"{c} {100 * s:.1f} %" for c, s in result.shares.items())
    emit(
        payload,
        json=args.json,
        line=f"{image}: {shares} of {result.labels.size} blocks; map {payload['map']}",
    )
    return 0


def _common(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--features",
        help='"thesis", "full", or names like cor_0,ent_90 (default: [texture] features, thesis)',
    )
    p.add_argument(
        "--block",
        type=whole(2, "use a block of at least 2 px", most=4096),
        help="block side in px (default: [texture] block_px, 32)",
    )
    p.add_argument(
        "--levels",
        type=whole(2, "use 2 to 256 levels", most=256),
        help="grey levels Ng (default: [texture] levels, 8)",
    )
    p.add_argument(
        "--distance",
        type=whole(1, "use a distance of at least 1 px", most=1024),
        help="co-occurrence distance, px (default: [texture] distance_px, 1)",
    )
    p.add_argument(
        "--k",
        type=whole(1, "use at least 1 neighbour", most=1000),
        help="neighbours that vote (default: [texture] k, 1)",
    )
    p.add_argument("--json", action="store_true", help="print a JSON summary on stdout")


def add_parsers(groups: argparse._SubParsersAction) -> None:
    tex = groups.add_parser(
        "texture",
        help="texture classifier (floor, ceiling, ...)",
        description="GLCM Haralick features of image blocks, Bhattacharyya feature selection, "
        "kNN with leave-one-out and cross-validated error rates.",
    )
    sub = tex.add_subparsers(dest="command", metavar="COMMAND", required=True)
    cls_help = "a class and its folder of images, NAME=DIR; give it once per class"

    rep = sub.add_parser(
        "report",
        help="analyse a labelled data set and write a report",
        description="Write OUT/report.md, report.json, CSV tables and PNG figures: "
        "Bhattacharyya distances of all single features and pairs, forward selection, "
        "leave-one-out kNN errors, stratified cross-validation and an optional test set.",
    )
    rep.add_argument(
        "--class", dest="cls", action="append", required=True, metavar="NAME=DIR", help=cls_help
    )
    rep.add_argument(
        "--test",
        action="append",
        metavar="NAME=DIR",
        help="held-out test images, NAME=DIR per class",
    )
    rep.add_argument("--out", type=Path, required=True, help=OUT_FOLDER)
    rep.add_argument(
        "--folds",
        type=whole(2, "use at least 2 folds", most=1000),
        help="most cross-validation folds (default: [texture] "
        "folds, 10; fewer when a class has fewer photographs)",
    )
    rep.add_argument(
        "--seed", type=SEED, help="seed of the fold shuffling (default: [texture] seed, 0)"
    )
    _common(rep)
    rep.set_defaults(handler=_report)

    tr = sub.add_parser(
        "train",
        help="train a kNN model and save it",
        description="Train the kNN texture classifier on folders of images and save it (.npz).",
    )
    tr.add_argument(
        "--class", dest="cls", action="append", required=True, metavar="NAME=DIR", help=cls_help
    )
    tr.add_argument("--model", type=Path, required=True, help="model file to write (.npz)")
    tr.add_argument(
        "--select",
        type=whole(1, "choose at least 1 feature"),  # at most: once the features are known
        help="keep N features chosen by forward selection",
    )
    _common(tr)
    tr.set_defaults(handler=_train)

    cl = sub.add_parser(
        "classify",
        help="classify the blocks of an image",
        description="Classify every block of an image; print the share of each class and "
        "write a PNG map of the blocks.",
    )
    cl.add_argument("image", type=Path, help="image file")
    cl.add_argument("--model", type=Path, required=True, help="model from `mailbot texture train`")
    cl.add_argument(
        "--out",
        type=Path,
        metavar="FILE.png",
        help="the PNG map to write, replaced if it exists (default: ./<image stem>_classes.png)",
    )
    cl.add_argument("--json", action="store_true", help="print JSON on stdout")
    cl.set_defaults(handler=_classify)
