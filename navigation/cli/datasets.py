"""``mailbot sim ...``: labelled data sets from the simulator."""

import argparse
from pathlib import Path

from navigation.cli._common import (
    OUT_FOLDER,
    SEED,
    SQUARE_MM,
    board_pattern,
    print_json,
    progress_bar,
    whole,
)

__all__ = ["add_parsers"]

# the kinds' names, for --kind, without importing the library: a test checks they are the
# names of navigation.sim.datasets.KINDS, in its order
_KINDS = ("corridor", "doorplates", "positioning", "texture", "chessboard", "photoplates")


def _dataset(args: argparse.Namespace) -> int:
    # the library only here: `mailbot` starts without OpenCV and NumPy
    from navigation.io import check_run_folder
    from navigation.sim.datasets import KINDS, write_dataset
    from navigation.sim.datasets.writer import COMMAND
    from navigation.world import default_world, load_world

    check_run_folder(args.out, COMMAND)  # before the renderer is built
    takes = KINDS[args.kind].options
    options: dict = {"progress": progress_bar(f"sim {args.kind}")}
    if "world" in takes:
        options["world"] = load_world(args.map) if args.map else default_world()
    if "pattern" in takes:
        options.update(pattern=args.pattern, square_mm=args.square_mm)
    summary = write_dataset(args.kind, args.out, args.frames, args.seed, **options)
    if args.json:
        print_json(
            {
                "kind": args.kind,
                "out": str(args.out),
                "labels": str(summary.labels),
                "images": summary.counts,
                "seed": args.seed,
            }
        )
    else:
        what = ", ".join(f"{n} {c}" for c, n in summary.counts.items())
        print(f"wrote {what} images and {summary.labels.name} to {args.out}")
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
    ds.add_argument("--kind", choices=_KINDS, required=True, help="what to simulate")
    ds.add_argument(
        "--frames",
        type=whole(1, "give at least 1 image", most=1_000_000),
        default=20,
        help="images (per class for texture; default 20)",
    )
    ds.add_argument("--seed", type=SEED, default=0, help="random seed, >= 0 (default 0)")
    ds.add_argument("--out", type=Path, required=True, help=OUT_FOLDER)
    ds.add_argument(
        "--map",
        type=Path,
        help="map file: the corridor; for photoplates, whose names the plates "
        "bear (default: the thesis corridor)",
    )
    ds.add_argument(
        "--pattern",
        type=board_pattern,
        default=(9, 6),
        help="chessboard inner corners, COLSxROWS (default 9x6)",
    )
    ds.add_argument("--square-mm", type=SQUARE_MM, default=25.0, help="chessboard square, mm")
    ds.add_argument("--json", action="store_true", help="print a JSON summary")
    ds.set_defaults(handler=_dataset)
