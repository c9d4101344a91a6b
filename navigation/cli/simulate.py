"""``mailbot simulate``: a delivery in simulation, or randomised trials of many.

The simulated board runs on a real pty, the production driver talks to it, the camera is
rendered from the simulator's true pose and the mission does the rest (see
:mod:`navigation.sim.delivery`). Virtual time by default (faster than real time, the same result
for the same seed); ``--realtime`` to watch it live.

Exit codes: 0 delivered (or trials run), 1 bad input, 3 the mission did not deliver.
"""

import argparse
import dataclasses
import json
from pathlib import Path
from typing import TYPE_CHECKING

from navigation.cli._common import (
    OUT_FOLDER,
    SEED,
    WORKERS,
    add_scheduler,
    emit,
    progress_bar,
    whole,
)
from navigation.errors import UsageError

if TYPE_CHECKING:
    from navigation.sim.records import MissionRecord
    from navigation.world import World

__all__ = ["add_parsers", "find_person", "mission_doc"]

NOT_DELIVERED = 3
DEFAULT_RECIPIENT = "María Núñez"
TRIALS = whole(1, "give at least 1 trial", most=1_000_000)


def find_person(world: "World", name: str) -> str:
    """The map's person called ``name`` (case, accents, titles and dots do not matter).

    Raises:
        UsageError: nobody of that name in the map, naming who is.
    """
    from vision.directory import canonical

    want = canonical(name)
    for p in world.people:
        if want in (canonical(p.name), canonical(f"{p.title} {p.name}")):
            return p.name
    known = ", ".join(p.name for p in world.people)
    raise UsageError(
        f"--to {name!r}: nobody of that name in the map {world.source} "
        f"(its people: {known}); give one of them or another --map"
    )


def _trial(job: tuple) -> "MissionRecord":
    """One randomised trial, without its images and track (a worker process's job)."""
    from navigation.sim.delivery import run_delivery
    from navigation.sim.scenario import make_scenario

    world, seed, engine, cfg = job
    record = run_delivery(make_scenario(world, seed), engine=engine, **_settings(cfg))
    return dataclasses.replace(record, keyframes=(), track=())


def _settings(cfg) -> dict:
    """run_delivery's keyword arguments from the configuration file."""
    return {
        "params": cfg.mission_params(),
        "base_config": cfg.base,
        "board_config": cfg.sim_board,
        "record_options": cfg.record.options(),
    }


def _say(line: str) -> None:
    print(line, flush=True)


def _simulate(args: argparse.Namespace) -> int:
    from navigation.io import check_run_folder
    from navigation.report.mission import COMMAND
    from navigation.world import default_world, load_world

    world = load_world(args.map) if args.map else default_world()
    # before the mission: a run folder that cannot be written is found at once, not after it
    check_run_folder(args.out, COMMAND, [args.map] if args.map else [])
    if args.trials is not None:
        if args.to is not None:
            raise UsageError(
                "--to and --trials: trials draw their recipients; give one or the other"
            )
        return _trials(args, world)
    return _deliver(args, world)


def _trials(args: argparse.Namespace, world: "World") -> int:
    """``--trials N``: N randomised missions in worker processes, their summary and report."""
    from navigation.parallel import run_all
    from navigation.report.trials import write_trials
    from navigation.sim.records import summarise

    cfg = args.config_data
    jobs = [(world, args.seed + i, args.engine, cfg) for i in range(args.trials)]
    records = run_all(
        _trial, jobs, args.workers, progress_bar("trials", "trial"), scheduler=args.scheduler
    )
    paths = write_trials(records, args.out)
    summary = summarise(records).to_json()
    emit(
        {"summary": summary, "files": {k: str(v) for k, v in paths.items()}},
        json=args.json,
        line=lambda: _trials_text(summary, paths),
    )
    return 0


def _deliver(args: argparse.Namespace, world: "World") -> int:
    """One mission to ``--to``, its run folder and verdict; exit code 3 when not delivered."""
    from navigation.io import staged
    from navigation.record.observer import RECORDING
    from navigation.report.mission import write_run
    from navigation.sim.delivery import run_delivery
    from navigation.sim.scenario import make_scenario

    out = args.out
    recipient = find_person(world, args.to or DEFAULT_RECIPIENT)
    scenario = make_scenario(world, args.seed, recipient)
    if not args.json:
        x, y, yaw = scenario.start_pose
        print(
            f"delivering to {recipient} (door {scenario.expected_door or 'none'}); start "
            f"x {x:.2f} m, y {y:+.2f} m, yaw {yaw * 57.29578:+.1f} deg; "
            f"{'real' if args.realtime else 'virtual'} time"
        )
    recording = staged(out, RECORDING)
    try:
        record = run_delivery(
            scenario,
            realtime=args.realtime,
            engine=args.engine,
            progress=None if args.json else _say,
            recording=recording,
            **_settings(args.config_data),
        )
        paths = write_run(record, world, out, files={RECORDING: recording})
    finally:
        recording.unlink(missing_ok=True)  # moved into the run, or the run failed
    verdict = f"delivered at door {record.door_id}" if record.success else "not delivered"
    emit(
        lambda: json.loads(paths["summary"].read_text()),
        json=args.json,
        line=lambda: (
            f"{verdict}: {record.reason}; {record.time_s:.1f} s of mission time in "
            f"{record.wall_time_s:.1f} s ({record.speedup:.1f}x), {record.distance_m:.1f} m; "
            f"run folder {out}"
        ),
    )
    return 0 if record.success else NOT_DELIVERED


def _trials_text(summary: dict, paths: dict) -> str:
    s = summary
    lines = [
        f"{s['successes']}/{s['trials']} delivered ({100 * s['success_rate']:.1f} %), "
        f"right door {s['right_doors']}/{s['trials']}"
    ]
    lines += [
        f"  {key}: {value}"
        for key, value in s.items()
        if key not in ("successes", "trials", "success_rate", "right_doors")
    ]
    lines.append(f"report: {paths['markdown']}")
    return "\n".join(lines)


def _diagram(args: argparse.Namespace) -> int:
    text = mission_doc()
    if args.out:
        from navigation.io import check_out_file, new_file

        check_out_file(args.out, "--out")
        with new_file(args.out) as partial:
            partial.write_text(text, encoding="utf-8")
    else:
        print(text, end="")
    return 0


def mission_doc() -> str:
    """docs/mission.md: the state machine as a mermaid picture, from the table itself."""
    from navigation.mission.fsm import mermaid

    return (
        "# The delivery mission\n\nGenerated from `navigation/mission/fsm.py` by "
        "`mailbot mission diagram --out docs/mission.md`; a test keeps it equal to the "
        "table. How the mission runs it: [mission-design.md](mission-design.md)."
        "\n\n```mermaid\n" + mermaid() + "```\n"
    )


def add_parsers(groups: argparse._SubParsersAction) -> None:
    mission = groups.add_parser(
        "mission",
        help="the mission's state machine",
        description="The delivery mission's state machine, from its table.",
    )
    sub = mission.add_subparsers(dest="action", metavar="ACTION", required=True)
    dia = sub.add_parser(
        "diagram",
        help="print the state machine as a mermaid picture",
        description="Print the mission's state machine as a mermaid "
        "stateDiagram (markdown), generated from its table.",
    )
    dia.add_argument(
        "--out", type=Path, metavar="FILE", help="write it to this file (replaced) instead"
    )
    dia.set_defaults(handler=_diagram)
    sim = groups.add_parser(
        "simulate",
        help="deliver mail in simulation (board on a pty, driver, camera, mission)",
        description="Run a delivery mission against the simulated base (on a real pty, through "
        "the production driver) and the simulated camera: centre in the corridor, drive along "
        "it, stop at each door, read the plate, deliver at the recipient's office. Prints the "
        "progress and writes a run folder (summary.json, trajectory.png, timeline.png, "
        "keyframes/). With --trials, runs randomised trials and reports the success rate. "
        f"Exit code {NOT_DELIVERED} when a single mission does not deliver.",
    )
    sim.add_argument(
        "--to", metavar="NAME", help=f"the recipient, in the map (default {DEFAULT_RECIPIENT!r})"
    )
    sim.add_argument("--map", type=Path, help="map TOML (default: the thesis corridor)")
    sim.add_argument(
        "--seed", type=SEED, default=0, help="seed of the start pose, light, noise (default 0)"
    )
    sim.add_argument(
        "--trials",
        type=TRIALS,
        metavar="N",
        help="run N randomised trials (seeds S, S+1, ...)",
    )
    sim.add_argument(
        "--realtime",
        action="store_true",
        help="real time, to watch it (default: virtual time, faster)",
    )
    sim.add_argument(
        "--engine",
        choices=("tesseract", "template"),
        default="tesseract",
        help="OCR engine (default tesseract)",
    )
    sim.add_argument(
        "--workers",
        type=WORKERS,
        default=None,
        help="processes for --trials (default: every core)",
    )
    add_scheduler(sim, "--trials")
    sim.add_argument(
        "--out",
        type=Path,
        default=Path("out/simulate"),
        help=f"{OUT_FOLDER} (default out/simulate)",
    )
    sim.add_argument("--json", action="store_true", help="print the summary as JSON on stdout")
    sim.set_defaults(handler=_simulate)
