"""``mailbot eval ...``: offline evaluation on folders of recorded or simulated images.

``eval positioning DIR --out OUT``: door edges, the thesis's verdict, heading, offset, roll and
pitch per image, against the labels where they exist (:mod:`navigation.eval.positioning`).

``eval doorplates DIR --out OUT``: plate detection, corner error, OCR and name matching per
view (:mod:`navigation.eval.doorplates`).

Each subcommand is a function ``add_...(sub)`` that adds its parser to the ``eval`` group and
sets its handler; :data:`SUBCOMMANDS` lists them in the order ``mailbot eval --help`` shows
them. To add one, write its ``add_...`` function and append it to :data:`SUBCOMMANDS`.
"""

import argparse
from collections.abc import Callable
from pathlib import Path

from navigation.cli._common import (
    OUT_FOLDER,
    WORKERS,
    add_scheduler,
    emit,
    load_camera,
    progress_bar,
    up_to,
)

__all__ = ["SUBCOMMANDS", "add_doorplates", "add_parsers", "add_positioning"]

ENGINES = ("tesseract", "template")
_INPUT = (
    "folder of images (and labels.jsonl), a recording (run.mcap) or a folder of recordings "
    "(their frames labelled by /truth, else by the map and the fused pose)"
)


def _add_scheduler(p: argparse.ArgumentParser) -> None:
    add_scheduler(
        p,
        "the evaluation",
        "; the workers read DIR and write OUT: both at the same path on every machine",
    )


def _files(out: Path) -> str:
    return f"report: {Path(out) / 'report.md'}, page: {Path(out) / 'index.html'}"


def _positioning(args: argparse.Namespace) -> int:
    from navigation.eval.positioning import evaluate_positioning
    from navigation.world import default_world, load_world
    from vision.camera import THESIS_CAMERA
    from vision.mount import CameraMount
    from vision.positioning.corridor import CorridorGeometry, PositioningParams, Tolerances

    camera = load_camera(args.camera) if args.camera else THESIS_CAMERA
    world = load_world(args.map) if args.map else default_world()
    corridor = CorridorGeometry(world.width_m, world.height_m)
    # the defaults are the library's, read here so that building the parser imports no vision
    height_m = CameraMount().z_m if args.camera_height_m is None else args.camera_height_m
    tol = Tolerances().heading_deg if args.tolerance_deg is None else args.tolerance_deg
    mount = CameraMount(z_m=height_m)
    params = PositioningParams(tolerances=Tolerances(tol, tol, tol))
    results = evaluate_positioning(
        args.dir,
        args.out,
        camera=camera,
        mount=mount,
        corridor=corridor,
        params=params,
        workers=args.workers,
        scheduler=args.scheduler,
        progress=progress_bar("positioning"),
        limit=args.config_data.io.image_limit(),
    )
    s = results["summary"]
    emit(
        {"out": str(args.out), "report": str(Path(args.out) / "report.md"), **s},
        json=args.json,
        line=lambda: _positioning_text(s, args.out),
    )
    return 0


def _positioning_text(s: dict, out: Path) -> str:
    parts = [f"{s['images']} images"]
    if s["verdict_accuracy"] is not None:
        right = round(s["verdict_accuracy"] * s["verdict_scored"])
        parts.append(
            f"verdict right in {100 * s['verdict_accuracy']:.1f} % ({right}/{s['verdict_scored']})"
        )
    for key, name, unit, scale in (
        ("heading_deg", "heading", "deg", 1),
        ("offset_m", "offset", "cm", 100),
        ("roll_deg", "roll", "deg", 1),
    ):
        st = s["errors"][key]
        if st is not None:
            parts.append(
                f"{name} error median {st['median_abs'] * scale:.2f} {unit} "
                f"(90 % {st['p90_abs'] * scale:.2f})"
            )
    parts.append(f"{s['time_ms']['median']:.1f} ms per frame")
    return "; ".join(parts) + "\n" + _files(out)


def add_positioning(sub: argparse._SubParsersAction) -> None:
    """``eval positioning``."""
    p = sub.add_parser(
        "positioning",
        help="door edges, verdict, heading and offset on a folder of images",
        description="For every image of DIR (and its labels.jsonl, if any): the door edges' "
        "angles, the thesis's verdict (well positioned, left-, right-, down- or up-tilted), "
        "and roll, pitch, heading and lateral offset with standard deviations, with their "
        "errors where labelled. Writes OUT/results.json, OUT/report.md (a table like the "
        "thesis's Table 5.3), OUT/index.html and annotated images.",
    )
    p.add_argument("dir", type=Path, metavar="DIR", help=_INPUT)
    p.add_argument("--out", type=Path, required=True, help=OUT_FOLDER)
    p.add_argument(
        "--camera",
        type=Path,
        help="camera file: camera.json of `mailbot calibrate`, or OpenCV YAML "
        "(default: the thesis's calibrated camera, 640 x 480)",
    )
    p.add_argument(
        "--map",
        type=Path,
        help="map file for the corridor's width and height (default: the thesis corridor)",
    )
    # None: the library's default (CameraMount().z_m, Tolerances().heading_deg), in the handler
    p.add_argument(
        "--camera-height-m",
        type=up_to(5.0, "m"),
        help="camera height above the floor, m (default 1.2)",
    )
    p.add_argument(
        "--tolerance-deg",
        type=up_to(90.0, "degrees"),
        help="heading, roll and pitch tolerance of 'well positioned', degrees (default 2)",
    )
    p.add_argument(
        "--workers", type=WORKERS, default=None, help="worker processes (default: one per core)"
    )
    _add_scheduler(p)
    p.add_argument("--json", action="store_true", help="print the summary as JSON")
    p.set_defaults(handler=_positioning)


def _doorplates(args: argparse.Namespace) -> int:
    from navigation.eval.doorplates import evaluate_doorplates
    from navigation.world import default_world, load_world

    world = load_world(args.map) if args.map else default_world()
    engines = tuple(args.engine) if args.engine else ENGINES
    results = evaluate_doorplates(
        args.dir,
        args.out,
        world,
        engines=engines,
        workers=args.workers,
        scheduler=args.scheduler,
        progress=progress_bar("doorplates"),
        limit=args.config_data.io.image_limit(),
    )
    s = results["summary"]
    emit({"out": str(args.out), **s}, json=args.json, line=lambda: _doorplates_text(s, args.out))
    return 0


def _pct(x: float | None) -> str:
    return "-" if x is None else f"{100 * x:.1f} %"


def _doorplates_text(s: dict, out: Path) -> str:
    err = s["median_corner_error_px"]
    err_txt = "-" if err is None else f"{err:.2f} px"
    lines = [
        f"{s['views']} views, {s['plates_to_find']} plates to find: recall {_pct(s['recall'])}, "
        f"precision {_pct(s['precision'])}, median corner error {err_txt}; "
        f"glare flagged {_pct(s['glare_flagged'])}"
    ]
    for e, m in s["engines"].items():
        cer = "-" if m["cer"] is None else f"{m['cer']:.3f}"
        lines.append(
            f"  {e}: name match {_pct(m['name_match_accuracy'])}, CER {cer}, exact reads "
            f"{_pct(m['exact_reads'])}, wrong person {m['wrong_person']}"
        )
    lines.append(_files(out))
    return "\n".join(lines)


def add_doorplates(sub: argparse._SubParsersAction) -> None:
    """``eval doorplates``."""
    p = sub.add_parser(
        "doorplates",
        help="plate detection, corner error, OCR and name matching",
        description="For every image of DIR (and its labels.jsonl: text, corners, glare, "
        "visible): find the plate, compare its corners, read it with each OCR engine and "
        "match it against the directory. Writes OUT/results.json, OUT/report.md, "
        "OUT/index.html, annotated views and crops.",
    )
    p.add_argument("dir", type=Path, metavar="DIR", help=_INPUT)
    p.add_argument("--out", type=Path, required=True, help=OUT_FOLDER)
    p.add_argument(
        "--map", type=Path, help="map file with the occupants (default: the thesis corridor)"
    )
    p.add_argument(
        "--engine",
        action="append",
        choices=ENGINES,
        help="OCR engine to evaluate; repeat for several (default: both)",
    )
    p.add_argument(
        "--workers", type=WORKERS, default=None, help="worker processes (default: one per core)"
    )
    _add_scheduler(p)
    p.add_argument("--json", action="store_true", help="print the summary as JSON")
    p.set_defaults(handler=_doorplates)


SUBCOMMANDS: list[Callable[[argparse._SubParsersAction], None]] = [
    add_positioning,
    add_doorplates,
]


def add_parsers(groups: argparse._SubParsersAction) -> None:
    """``eval``: the group and its :data:`SUBCOMMANDS`."""
    ev = groups.add_parser(
        "eval",
        help="offline evaluation on folders of images and on recordings",
        description="Offline evaluation on folders of recorded or simulated images with "
        "labels.jsonl (one JSON object per image, every field but image optional).",
    )
    sub = ev.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for add in SUBCOMMANDS:
        add(sub)
