"""``mailbot eval ...``: offline evaluation on folders of recorded or simulated images.

``eval positioning DIR --out OUT``: door edges, the thesis's verdict, heading, offset, roll and
pitch per image, against the labels where they exist (:mod:`navigation.eval_positioning`).

Each subcommand is a function ``add(sub)`` that adds its parser to the ``eval`` group and sets
its handler; :data:`SUBCOMMANDS` lists them in the order ``mailbot eval --help`` shows them. To
add one (e.g. ``doorplates``), write its ``add_...`` function (here or in its own module) and
append it to :data:`SUBCOMMANDS`.
"""

import argparse
import math
from collections.abc import Callable
from pathlib import Path

from navigation.cli._common import print_json, progress_bar
from navigation.cli.camera import load_camera
from navigation.cli.evaluate_doorplates import add_doorplates
from navigation.eval.positioning import evaluate_positioning
from navigation.world import default_world, load_world
from vision.camera import THESIS_CAMERA
from vision.mount import CameraMount
from vision.positioning.corridor import CorridorGeometry, PositioningParams, Tolerances

__all__ = ["SUBCOMMANDS", "add_parsers", "add_positioning"]


def _positive(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not (math.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f"{text}: use a positive number")
    return value


def _workers(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a whole number") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"{text}: use at least 1 worker")
    return value


def _positioning(args: argparse.Namespace) -> int:
    camera = load_camera(args.camera) if args.camera else THESIS_CAMERA
    world = load_world(args.map) if args.map else default_world()
    corridor = CorridorGeometry(world.width_m, world.height_m)
    mount = CameraMount(z_m=args.camera_height_m)
    tol = args.tolerance_deg
    params = PositioningParams(tolerances=Tolerances(tol, tol, tol))
    results = evaluate_positioning(
        args.dir,
        args.out,
        camera=camera,
        mount=mount,
        corridor=corridor,
        params=params,
        workers=args.workers,
        progress=progress_bar("positioning"),
    )
    s = results["summary"]
    if args.json:
        print_json({"out": str(args.out), "report": str(Path(args.out) / "report.md"), **s})
        return 0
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
    print("; ".join(parts))
    print(f"report: {Path(args.out) / 'report.md'}, page: {Path(args.out) / 'index.html'}")
    return 0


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
    p.add_argument("dir", type=Path, metavar="DIR", help="folder of images (and labels.jsonl)")
    p.add_argument("--out", type=Path, required=True, help="output folder")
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
    p.add_argument(
        "--camera-height-m",
        type=_positive,
        default=CameraMount().z_m,
        help="camera height above the floor, m (default 1.2)",
    )
    p.add_argument(
        "--tolerance-deg",
        type=_positive,
        default=Tolerances().heading_deg,
        help="heading, roll and pitch tolerance of 'well positioned', degrees (default 2)",
    )
    p.add_argument(
        "--workers", type=_workers, default=None, help="worker processes (default: one per core)"
    )
    p.add_argument("--json", action="store_true", help="print the summary as JSON")
    p.set_defaults(handler=_positioning)


SUBCOMMANDS: list[Callable[[argparse._SubParsersAction], None]] = [
    add_positioning,
    add_doorplates,
]


def add_parsers(groups: argparse._SubParsersAction) -> None:
    ev = groups.add_parser(
        "eval",
        help="offline evaluation on folders of images",
        description="Offline evaluation on folders of recorded or simulated images with "
        "labels.jsonl (one JSON object per image, every field but image optional).",
    )
    sub = ev.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for add in SUBCOMMANDS:
        add(sub)
