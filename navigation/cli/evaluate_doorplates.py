"""``mailbot eval doorplates DIR --out OUT``: the doorplate evaluation's command line."""

import argparse
from pathlib import Path

from navigation.cli._common import print_json, progress_bar
from navigation.eval.doorplates import evaluate_doorplates
from navigation.world import default_world, load_world

__all__ = ["add_doorplates"]


def _doorplates(args: argparse.Namespace) -> int:
    world = load_world(args.map) if args.map else default_world()
    engines = tuple(args.engine) if args.engine else ("tesseract", "template")
    results = evaluate_doorplates(
        args.dir,
        args.out,
        world,
        engines=engines,
        workers=args.workers,
        progress=progress_bar("doorplates"),
    )
    s = results["summary"]
    if args.json:
        print_json({"out": str(args.out), **s})
        return 0

    def pct(x):
        return "-" if x is None else f"{100 * x:.1f} %"

    err = s["median_corner_error_px"]
    err_txt = "-" if err is None else f"{err:.2f} px"
    print(
        f"{s['views']} views, {s['plates_to_find']} plates to find: recall {pct(s['recall'])}, "
        f"precision {pct(s['precision'])}, median corner error {err_txt}; "
        f"glare flagged {pct(s['glare_flagged'])}"
    )
    for e, m in s["engines"].items():
        cer = "-" if m["cer"] is None else f"{m['cer']:.3f}"
        print(
            f"  {e}: name match {pct(m['name_match_accuracy'])}, CER {cer}, exact reads "
            f"{pct(m['exact_reads'])}, wrong person {m['wrong_person']}"
        )
    print(f"report: {Path(args.out) / 'report.md'}, page: {Path(args.out) / 'index.html'}")
    return 0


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
    p.add_argument("dir", type=Path, metavar="DIR", help="folder of images (and labels.jsonl)")
    p.add_argument("--out", type=Path, required=True, help="output folder")
    p.add_argument(
        "--map", type=Path, help="map file with the occupants (default: the thesis corridor)"
    )
    p.add_argument(
        "--engine",
        action="append",
        choices=("tesseract", "template"),
        help="OCR engine to evaluate; repeat for several (default: both)",
    )
    p.add_argument(
        "--workers", type=int, default=None, help="worker processes (default: one per core)"
    )
    p.add_argument("--json", action="store_true", help="print the summary as JSON")
    p.set_defaults(handler=_doorplates)
