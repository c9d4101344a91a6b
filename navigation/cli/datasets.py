"""``mailbot sim ...``: labelled data sets from the simulator."""

import argparse
from pathlib import Path

from navigation.cli._common import print_json, progress_bar
from navigation.sim.chessboard import write_chessboard_dataset
from navigation.sim.datasets.corridor import write_render_dataset
from navigation.sim.datasets.photoplates import write_photo_dataset
from navigation.sim.datasets.texture import write_texture_dataset
from navigation.world import default_world, load_world

__all__ = ["add_parsers"]

KINDS = ("corridor", "doorplates", "positioning", "texture", "chessboard", "photoplates")


def _pattern(text: str) -> tuple[int, int]:
    cols, sep, rows = text.lower().partition("x")
    if not sep or not cols.isdigit() or not rows.isdigit():
        raise argparse.ArgumentTypeError(
            f"pattern {text!r}: write inner corners as COLSxROWS, e.g. 9x6"
        )
    return int(cols), int(rows)


def _dataset(args: argparse.Namespace) -> int:
    bar = progress_bar(f"sim {args.kind}")
    if args.kind == "texture":
        summary = write_texture_dataset(args.out, args.frames, args.seed, bar)
        labels, counts = summary.labels, summary.counts
    elif args.kind == "chessboard":
        summary = write_chessboard_dataset(
            args.out,
            args.frames,
            args.seed,
            pattern=args.pattern,
            square_mm=args.square_mm,
            progress=bar,
        )
        labels, counts = summary.labels, summary.counts
    else:
        world = load_world(args.map) if args.map else default_world()
        if args.kind == "photoplates":
            labels, n = write_photo_dataset(args.out, args.frames, args.seed, world, bar)
        else:
            labels, n = write_render_dataset(
                args.kind, args.out, args.frames, args.seed, world, bar
            )
        counts = {args.kind: n}
    result = {
        "kind": args.kind,
        "out": str(args.out),
        "labels": str(labels),
        "images": counts,
        "seed": args.seed,
    }
    if args.json:
        print_json(result)
    else:
        what = ", ".join(f"{n} {c}" for c, n in counts.items())
        print(f"wrote {what} images and {Path(labels).name} to {args.out}")
    return 0


def add_parsers(groups: argparse._SubParsersAction) -> None:
    sim = groups.add_parser(
        "sim",
        help="simulator: labelled data sets",
        description="The simulator: labelled image data sets for evaluation and tests.",
    )
    sub = sim.add_subparsers(dest="command", metavar="COMMAND", required=True)
    ds = sub.add_parser(
        "dataset",
        help="write simulated images with labels",
        description="Write simulated images and labels.jsonl (one JSON object per image). "
        "The same seed gives the same data. corridor: anywhere along the corridor; "
        "doorplates: in front of an office door, with the plate's text and corners; "
        "positioning: near home, with heading, offset, roll and pitch; texture: photographs "
        "of floor and ceiling, one folder per class; chessboard: calibration views with the "
        "board and camera poses; photoplates: doorplates in other fonts warped onto real "
        "photographs (scikit-image's), every fifth view a bare photograph, with text and "
        "corners as for doorplates.",
    )
    ds.add_argument("--kind", choices=KINDS, required=True, help="what to simulate")
    ds.add_argument(
        "--frames", type=int, default=20, help="images (per class for texture; default 20)"
    )
    ds.add_argument("--seed", type=int, default=0, help="random seed, >= 0 (default 0)")
    ds.add_argument("--out", type=Path, required=True, help="output folder")
    ds.add_argument(
        "--map",
        type=Path,
        help="map file: the corridor; for photoplates, whose names the plates "
        "bear (default: the thesis corridor)",
    )
    ds.add_argument(
        "--pattern",
        type=_pattern,
        default=(9, 6),
        help="chessboard inner corners, COLSxROWS (default 9x6)",
    )
    ds.add_argument("--square-mm", type=float, default=25.0, help="chessboard square, mm")
    ds.add_argument("--json", action="store_true", help="print a JSON summary")
    ds.set_defaults(handler=_dataset)
