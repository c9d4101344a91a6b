"""``mailbot sim ...``: data sets from the simulator."""

import argparse
from pathlib import Path

from navigation.cli_common import print_json, progress_bar
from navigation.sim_datasets import DATASET_KINDS, write_texture_dataset

__all__ = ["add_parsers"]


def _dataset(args: argparse.Namespace) -> int:
    summary = write_texture_dataset(
        args.out, args.frames, args.seed, progress_bar(f"sim {args.kind}")
    )
    result = {
        "kind": args.kind,
        "out": str(summary.out_dir),
        "labels": str(summary.labels),
        "images": summary.counts,
        "seed": args.seed,
    }
    if args.json:
        print_json(result)
    else:
        counts = ", ".join(f"{n} {c}" for c, n in summary.counts.items())
        print(f"wrote {counts} images and {summary.labels.name} to {summary.out_dir}")
    return 0


def add_parsers(groups: argparse._SubParsersAction) -> None:
    sim = groups.add_parser(
        "sim", help="simulator: labelled data sets",
        description="The simulator: labelled image data sets for evaluation and tests.",
    )  # fmt: skip
    sub = sim.add_subparsers(dest="command", metavar="COMMAND", required=True)
    ds = sub.add_parser(
        "dataset", help="write simulated images with labels",
        description="Write simulated images and labels.jsonl (one JSON object per image). "
        "The same seed gives the same data. Kind texture: photographs of floor (carpet) and "
        "ceiling (acoustic tiles), one folder per class.",
    )  # fmt: skip
    ds.add_argument("--kind", choices=DATASET_KINDS, required=True, help="what to simulate")
    ds.add_argument("--frames", type=int, default=20, help="images per class (default 20)")
    ds.add_argument("--seed", type=int, default=0, help="random seed, >= 0 (default 0)")
    ds.add_argument("--out", type=Path, required=True, help="output folder")
    ds.add_argument("--json", action="store_true", help="print a JSON summary")
    ds.set_defaults(handler=_dataset)
