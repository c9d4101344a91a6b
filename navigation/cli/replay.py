"""``mailbot replay`` and ``mailbot export``: reading recordings (``run.mcap``).

``replay RUN.mcap [--out DIR]``: today's perception over the recorded frames, every look and
read compared with the recorded one (:mod:`navigation.eval.replay`); prints the agreement per
kind and in all and every disagreement; ``--out`` writes a run folder (``replay.json``,
``report.md``, the disagreeing frames with both results drawn).

``export RUN.mcap --frames DIR``: the recording's frames as a labelled folder (the frames as
recorded and ``labels.jsonl``, labelled from ``/truth`` or from the map and the fused pose:
:mod:`navigation.eval.recordings`), for ``mailbot eval`` or a data set.

Exit codes: 0 (replay: every decision agrees), 1 bad input, 3 some decision disagrees (as
``simulate`` gives for a mission that did not deliver).
"""

import argparse
from pathlib import Path

from navigation.cli._common import OUT_FOLDER, WORKERS, add_scheduler, emit, progress_bar

__all__ = ["DISAGREED", "add_parsers"]

DISAGREED = 3
"""``replay``'s exit code when some decision does not replay as recorded."""

# the engines' names, for --engine, without importing the library (navigation.eval.replay's)
_ENGINES = ("tesseract", "template")


def _replay(args: argparse.Namespace) -> int:
    from navigation.eval.replay import COMMAND, replay_recording, write_replay
    from navigation.io import check_run_folder
    from navigation.world import load_world

    if args.out is not None:  # before the work: a folder that cannot take the run, at once
        check_run_folder(args.out, COMMAND, [args.run, *([args.map] if args.map else [])])
    world = load_world(args.map) if args.map else None
    replay = replay_recording(
        args.run,
        world,
        engine=args.engine,
        workers=args.workers,
        progress=progress_bar("replay", "frame"),
        scheduler=args.scheduler,
    )
    paths = write_replay(replay, args.out) if args.out is not None else {}
    emit(
        lambda: {
            **{k: v for k, v in replay.to_json().items() if k != "comparisons"},
            "disagreements": [c.to_json() for c in replay.disagreements],
            "files": {k: str(v) for k, v in paths.items()},
        },
        json=args.json,
        line=lambda: _replay_text(replay, paths),
    )
    return 0 if replay.agrees else DISAGREED


def _replay_text(replay, paths: dict) -> str:
    names = {"look": "looks", "read": "reads"}
    counts = replay.counts()
    parts = [f"{names[k]} {a}/{n}" for k, (a, n) in counts.items() if k in names]
    a, n = counts["all"]
    frames = "PNG" if replay.lossless else "JPEG"
    lines = [
        f"replayed {replay.path} (map {replay.map_source}, engine {replay.engine}, frames "
        f"{frames}): {', '.join(parts)} agree; {a}/{n} ({100 * a / n:.1f} %) in all"
    ]
    for c in replay.disagreements:
        what = "; ".join(f"{d.field} {d.recorded!r} -> {d.replayed!r}" for d in c.differences)
        lines.append(f"  {c.kind} frame {c.seq} at {c.t_s:.2f} s: {what}")
    if replay.missing:
        lines.append(f"  frames not recorded (not replayed): {', '.join(map(str, replay.missing))}")
    if not replay.lossless:
        lines.append(
            "note: the frames are JPEG, not the pixels the mission decided on: the compression "
            "alone can make numbers and reads differ; record lossless (PNG) frames for an "
            "exact replay"
        )
    if paths:
        lines.append(f"report: {paths['report']}")
    return "\n".join(lines)


def _export(args: argparse.Namespace) -> int:
    from navigation.eval.recordings import export_frames
    from navigation.world import default_world, load_world

    world = load_world(args.map) if args.map else default_world()
    summary = export_frames(args.run, args.frames, world, force=args.force)
    counts = ", ".join(f"{n} by {k}" for k, n in summary.labelled.items() if n)
    emit(
        {
            "out": str(summary.out_dir),
            "labels": str(summary.labels),
            "recordings": [str(p) for p in summary.recordings],
            "frames": summary.frames,
            "labelled": summary.labelled,
        },
        json=args.json,
        line=f"wrote {summary.frames} frames of {len(summary.recordings)} recording(s) and "
        f"{summary.labels.name} to {summary.out_dir} (labelled {counts})",
    )
    return 0


def add_parsers(groups: argparse._SubParsersAction) -> None:
    """``replay`` and ``export``."""
    rp = groups.add_parser(
        "replay",
        help="run today's perception over a recording and compare it with what was recorded",
        description="For every look (a frame taken to correct the pose) and read (a frame "
        "taken at a door) of RUN.mcap: make the view and its heading and offset again at the "
        "recorded fused pose, or find and read the plate again with the same OCR engine, and "
        "compare with what the run recorded. Prints the agreement per kind and in all and "
        "every disagreement with both values and the frame. Exact on lossless (PNG) frames; "
        f"JPEG ones differ by the compression too. Exit code {DISAGREED} when something "
        "disagrees.",
    )
    rp.add_argument("run", type=Path, metavar="RUN.mcap", help="the recording")
    rp.add_argument(
        "--out",
        type=Path,
        help=f"run folder for replay.json, report.md and the disagreeing frames; {OUT_FOLDER}",
    )
    rp.add_argument(
        "--map", type=Path, help="map TOML the run was in (default: the thesis corridor)"
    )
    rp.add_argument(
        "--engine",
        choices=_ENGINES,
        help="OCR engine to read with (default: the recording's, else tesseract)",
    )
    rp.add_argument(
        "--workers", type=WORKERS, default=None, help="worker processes (default: one per core)"
    )
    add_scheduler(rp, "the replay", "; the frames go with the jobs")
    rp.add_argument("--json", action="store_true", help="print the summary as JSON")
    rp.set_defaults(handler=_replay)

    ex = groups.add_parser(
        "export",
        help="write a recording's frames as a labelled folder",
        description="Write the frames of RUN.mcap (or of every recording in a folder) as "
        "they were recorded, with labels.jsonl in the form `mailbot eval` reads: labelled "
        "from /truth when the recording has it (simulation), else from the map and the "
        "fused pose once the robot had centred.",
    )
    ex.add_argument("run", type=Path, metavar="RUN.mcap", help="the recording, or a folder of them")
    ex.add_argument(
        "--frames",
        type=Path,
        required=True,
        metavar="DIR",
        help="the folder to write: new or empty (written whole when the command ends)",
    )
    ex.add_argument(
        "--map",
        type=Path,
        help="map TOML the doorplate labels come from (default: the thesis corridor)",
    )
    ex.add_argument(
        "--force",
        action="store_true",
        help="replace an earlier export in DIR (a folder mailbot did not write never is)",
    )
    ex.add_argument("--json", action="store_true", help="print a JSON summary")
    ex.set_defaults(handler=_export)
