"""``mailbot queue ...``: delivery requests in the daemon's database, whether or not it runs.

``queue add NAME``, ``queue list``, ``queue show ID``, ``queue cancel ID``, and ``robot homed``
(the operator confirms the robot stands at home again, after a trip cut short); every one takes
``--db FILE`` (default: ``$STATE_DIRECTORY/mailbot.db`` under systemd's ``StateDirectory=``, else
``$XDG_STATE_HOME/mailbot/mailbot.db``, else ``~/.local/state/mailbot/mailbot.db``) and
``--json``.
"""

import argparse
import os
import time
from pathlib import Path

from navigation.cli._common import emit, whole

__all__ = ["add_parsers", "default_db"]

_STATES = ("queued", "running", "delivered", "failed", "cancelled", "interrupted")


def default_db() -> Path:
    """Where the queue's database is when ``--db`` is not given (see the module's text)."""
    if os.environ.get("STATE_DIRECTORY"):  # systemd: StateDirectory=mailbot
        return Path(os.environ["STATE_DIRECTORY"].split(":")[0]) / "mailbot.db"
    base = os.environ.get("XDG_STATE_HOME") or Path.home() / ".local" / "state"
    return Path(base) / "mailbot" / "mailbot.db"


def _open(args: argparse.Namespace, with_directory: bool = False):
    from navigation.daemon.queue import Queue

    people = ()
    if with_directory:
        from navigation.world import default_world, load_world

        people = (load_world(args.map) if args.map else default_world()).people
    return Queue.open(args.db or default_db(), people=people)


def _when(unix_s: float) -> str:
    return time.strftime("%Y-%m-%d %H:%M:%S", time.localtime(unix_s))


def _line(job) -> str:
    extra = f"; {job.reason}" if job.reason else ""
    door = f" at door {job.door}" if job.door else ""
    sender = f" from {job.sender}" if job.sender else ""
    return f"#{job.id} {job.state:11s} {job.recipient}{sender}{door}{extra}"


def _add(args: argparse.Namespace) -> int:
    with _open(args, with_directory=True) as queue:
        job = queue.add(args.recipient, sender=args.sender, note=args.note, key=args.key)
    emit(job.as_dict(), json=args.json, line=f"queued {_line(job)}")
    return 0


def _list(args: argparse.Namespace) -> int:
    with _open(args) as queue:
        jobs, status = queue.deliveries(args.state), queue.status()
    robot = [] if status is None else [f"robot: {status[0]} (since {_when(status[1])})"]
    emit(
        [j.as_dict() for j in jobs],
        json=args.json,
        line=lambda: "\n".join(robot + ([_line(j) for j in jobs] or ["no deliveries"])),
    )
    return 0


def _show(args: argparse.Namespace) -> int:
    with _open(args) as queue:
        job, events = queue.get(args.id), queue.events(args.id)
    emit(
        {
            **job.as_dict(),
            "events": [{"at": e.at, "state": e.state, "cause": e.cause} for e in events],
        },
        json=args.json,
        line=lambda: "\n".join(
            [_line(job)] + [f"  {_when(e.at)}  {e.state:11s} {e.cause}" for e in events]
        ),
    )
    return 0


def _cancel(args: argparse.Namespace) -> int:
    with _open(args) as queue:
        job = queue.cancel(args.id)
    emit(job.as_dict(), json=args.json, line=f"cancelled {_line(job)}")
    return 0


def _homed(args: argparse.Namespace) -> int:
    with _open(args) as queue:
        was = queue.needs_homing()
        queue.homed()
    emit(
        {"needed_homing": was},
        json=args.json,
        line=f"the robot is at home ({was}); the next trip may start"
        if was
        else "the robot is at home (it did not need homing)",
    )
    return 0


def add_parsers(groups: argparse._SubParsersAction) -> None:
    queue = groups.add_parser(
        "queue",
        help="delivery requests: add, list, show, cancel",
        description="The daemon's delivery queue (an SQLite file); works whether or not the "
        "daemon runs.",
    )
    sub = queue.add_subparsers(dest="command", metavar="COMMAND", required=True)
    db_help = f"the queue's database (default {default_db()})"

    def common(p: argparse.ArgumentParser) -> None:
        p.add_argument("--db", type=Path, help=db_help)
        p.add_argument("--json", action="store_true", help="print JSON on stdout")

    add = sub.add_parser("add", help="request a delivery", description="Queue a delivery.")
    add.add_argument("recipient", help="the person, as on the map (case and accents free)")
    add.add_argument("--sender", default="", help="who sends it")
    add.add_argument("--note", default="", help="a note for the recipient")
    add.add_argument("--key", help="idempotency key: the same key returns the same job")
    add.add_argument(
        "--map",
        type=Path,
        help="map whose directory names the people (default: the thesis corridor)",
    )
    common(add)
    add.set_defaults(handler=_add)

    ls = sub.add_parser("list", help="the deliveries", description="List the deliveries.")
    ls.add_argument("--state", choices=_STATES, help="only those in this state")
    common(ls)
    ls.set_defaults(handler=_list)

    job_id = whole(1, "give a delivery's number (see `mailbot queue list`)")
    for name, words, description, handler in (
        (
            "show",
            "one delivery and its events",
            "One delivery and every change of its state.",
            _show,
        ),
        ("cancel", "cancel a queued delivery", "Cancel a delivery that is still queued.", _cancel),
    ):
        one = sub.add_parser(name, help=words, description=description)
        one.add_argument("id", type=job_id, help="the delivery's number")
        common(one)
        one.set_defaults(handler=handler)

    robot = groups.add_parser(
        "robot",
        help="the robot's state in the daemon's database: homed",
        description="What the daemon knows of the robot itself.",
    )
    rsub = robot.add_subparsers(dest="command", metavar="COMMAND", required=True)
    homed = rsub.add_parser(
        "homed",
        help="confirm the robot stands at home again",
        description="After a trip cut short (a crash, a power loss) the robot is not where "
        "the map says: put it at home, facing along the corridor, then confirm it here; "
        "the next trip waits for this.",
    )
    common(homed)
    homed.set_defaults(handler=_homed)
