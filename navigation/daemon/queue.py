"""The delivery queue: deliveries and their append-only events, in SQLite.

One database file holds every delivery request and every change of its state, with its time and
cause. A state change is committed (WAL, ``synchronous=FULL``) before the robot acts on it, so a
crash or a power loss finds the truth on disk: :meth:`Queue.recover` turns a delivery left
``running`` into ``interrupted`` and queues it again once (``attempts`` counts the trips it was
on; a second interruption fails it).

States and the changes allowed::

    queued ──> running ──> delivered | failed | interrupted
       │                                          │
       └──> cancelled      interrupted ──> queued (once) | failed

Any number of processes may use one database at once (the daemon and ``mailbot queue``
commands): every write takes the write lock at its start (``BEGIN IMMEDIATE``) and waits for
it up to ``busy_timeout_s``, so no change is lost and none fails with "database is locked".

The schema has a version (``PRAGMA user_version``) and migrations from each version to the
next; a database of a newer version than this code knows is refused, never changed. The same
file holds the daemon's other tables: ``robot`` (version 2) and the HTTP API's ``tokens``
(version 3, :mod:`navigation.daemon.tokens`).
"""

import contextlib
import dataclasses
import difflib
import sqlite3
import time
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from navigation.errors import QueueError
from navigation.world import Person

__all__ = ["STATES", "Delivery", "Event", "Queue"]

STATES = ("queued", "running", "delivered", "failed", "cancelled", "interrupted")
_ENDS = ("delivered", "failed", "cancelled")
_ALLOWED = {
    "queued": ("running", "cancelled"),
    "running": ("delivered", "failed", "interrupted"),
    "interrupted": ("queued", "failed"),
}
# a delivery interrupted this many times is failed instead of queued again
MAX_ATTEMPTS = 2

# version n is reached by applying MIGRATIONS[n - 1] to version n - 1 (0: an empty file)
MIGRATIONS = (
    """
    CREATE TABLE deliveries (
        id INTEGER PRIMARY KEY,
        recipient TEXT NOT NULL,
        sender TEXT NOT NULL DEFAULT '',
        note TEXT NOT NULL DEFAULT '',
        key TEXT UNIQUE,
        state TEXT NOT NULL,
        attempts INTEGER NOT NULL DEFAULT 0,
        reason TEXT NOT NULL DEFAULT '',
        door TEXT NOT NULL DEFAULT '',
        run TEXT NOT NULL DEFAULT '',
        created_at REAL NOT NULL,
        finished_at REAL
    );
    CREATE INDEX deliveries_by_state ON deliveries (state, id);
    CREATE TABLE events (
        id INTEGER PRIMARY KEY,
        delivery INTEGER NOT NULL REFERENCES deliveries (id),
        at REAL NOT NULL,
        state TEXT NOT NULL,
        cause TEXT NOT NULL
    );
    CREATE INDEX events_by_delivery ON events (delivery, id);
    CREATE TRIGGER events_are_not_changed BEFORE UPDATE ON events
        BEGIN SELECT RAISE(ABORT, 'events are append-only'); END;
    CREATE TRIGGER events_are_not_deleted BEFORE DELETE ON events
        BEGIN SELECT RAISE(ABORT, 'events are append-only'); END;
    """,
    # 2: what the daemon knows of the robot itself (whether it must be homed by hand)
    """
    CREATE TABLE robot (
        key TEXT PRIMARY KEY,
        value TEXT NOT NULL,
        at REAL NOT NULL,
        cause TEXT NOT NULL
    );
    """,
    # 3: the HTTP API's tokens (navigation.daemon.tokens): a SHA-256 of each secret, never
    # the secret itself
    """
    CREATE TABLE tokens (
        id INTEGER PRIMARY KEY,
        name TEXT NOT NULL DEFAULT '',
        role TEXT NOT NULL CHECK (role IN ('operator', 'staff')),
        digest TEXT NOT NULL UNIQUE,
        created_at REAL NOT NULL,
        revoked_at REAL
    );
    """,
    # 4: who asked for a delivery (the page's "role:name"), so that staff cancel only theirs
    """
    ALTER TABLE deliveries ADD COLUMN requested_by TEXT NOT NULL DEFAULT '';
    """,
)
SCHEMA_VERSION = len(MIGRATIONS)

_COLUMNS = (
    "id, recipient, sender, note, key, state, attempts, reason, door, run, created_at, "
    "finished_at, requested_by"
)


@dataclass(frozen=True)
class Delivery:
    """One delivery request and where it stands.

    Attributes:
        id: the job's number.
        recipient: the person, as the map's directory writes the name.
        sender, note: who sends it, and a note for the recipient ("" when not given).
        key: the client's idempotency key (None when not given).
        state: one of :data:`STATES`.
        attempts: the trips it has been taken on.
        reason: why it ended or waits ("" while nothing needs saying).
        door: the door it was delivered at ("" before).
        run: the trip's run folder ("" before).
        created_at, finished_at: Unix times, seconds (finished_at None while not ended).
        requested_by: who asked for it through the API (``"staff:Recepción"``; "" otherwise).
    """

    id: int
    recipient: str
    sender: str
    note: str
    key: str | None
    state: str
    attempts: int
    reason: str
    door: str
    run: str
    created_at: float
    finished_at: float | None
    requested_by: str = ""

    def as_dict(self) -> dict[str, Any]:
        """The fields, for JSON."""
        return dataclasses.asdict(self)


@dataclass(frozen=True)
class Event:
    """One change of a delivery's state: when (Unix time, s), to what, and why."""

    delivery: int
    at: float
    state: str
    cause: str


class Queue:
    """The delivery queue in one SQLite file (see the module's text)."""

    def __init__(
        self,
        connection: sqlite3.Connection,
        path: Path,
        people: Sequence[Person] = (),
        clock: Any = time.time,
    ) -> None:
        self._db = connection
        self.path = path
        self._people = tuple(people)
        self._clock = clock

    @classmethod
    def open(
        cls,
        path: Path | str,
        people: Sequence[Person] = (),
        busy_timeout_s: float = 30.0,
        clock: Any = time.time,
    ) -> "Queue":
        """Open (or create) the queue's database, migrated to this code's schema.

        Args:
            path: the database file; its folder is made if missing.
            people: the map's directory; when given, :meth:`add` refuses other recipients.
            busy_timeout_s: how long a write waits for another process's write lock.
            clock: the time source, Unix seconds.

        Raises:
            QueueError: a file that cannot be opened or is not a mailbot queue, or one made by
                a newer mailbot.
        """
        path = Path(path)
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            db = sqlite3.connect(path, timeout=busy_timeout_s, isolation_level=None)
        except (OSError, sqlite3.Error) as err:
            raise QueueError(
                f"{path}: cannot open the queue's database ({err}); give a writable path with --db"
            ) from err
        try:
            _check_version(db, path)  # before anything is written: a newer file is left alone
            db.execute("PRAGMA journal_mode=WAL")
            db.execute("PRAGMA synchronous=FULL")
            db.execute("PRAGMA foreign_keys=ON")
            _migrate(db)
        except sqlite3.DatabaseError as err:
            db.close()
            raise QueueError(
                f"{path}: not a mailbot queue database ({err}); give another --db"
            ) from err
        except QueueError:
            db.close()
            raise
        return cls(db, path, people, clock)

    def close(self) -> None:
        """Close the database (every change is already committed)."""
        self._db.close()

    def __enter__(self) -> "Queue":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    @contextlib.contextmanager
    def transaction(self) -> Iterator[sqlite3.Connection]:
        """One transaction holding the write lock from its start (``BEGIN IMMEDIATE``),
        committed at the end, rolled back on an error; the connection to write with (the
        token store's writes take it too)."""
        self._db.execute("BEGIN IMMEDIATE")
        try:
            yield self._db
        except BaseException:
            self._db.execute("ROLLBACK")
            raise
        self._db.execute("COMMIT")

    def _event(self, db: sqlite3.Connection, job: int, state: str, cause: str) -> None:
        db.execute(
            "INSERT INTO events (delivery, at, state, cause) VALUES (?, ?, ?, ?)",
            (job, self._clock(), state, cause),
        )

    # --- requests ---------------------------------------------------------------------------

    def add(
        self,
        recipient: str,
        sender: str = "",
        note: str = "",
        key: str | None = None,
        requested_by: str = "",
    ) -> Delivery:
        """Queue a delivery to ``recipient`` (as the directory writes the name, when known).

        Args:
            recipient: the person; case, accents and titles do not matter.
            sender, note: who sends it; a note.
            key: an idempotency key: an ``add`` with a key already used returns that job.
            requested_by: who asks, through the API (``"staff:Recepción"``).

        Raises:
            QueueError: a recipient not in the directory (with the closest names), or an
                empty one.
        """
        name = self._recipient(recipient)
        with self.transaction() as db:
            if key is not None:
                found = db.execute(
                    f"SELECT {_COLUMNS} FROM deliveries WHERE key = ?", (key,)
                ).fetchone()
                if found is not None:
                    return Delivery(*found)
            job = db.execute(
                "INSERT INTO deliveries (recipient, sender, note, key, state, created_at, "
                "requested_by) VALUES (?, ?, ?, ?, 'queued', ?, ?)",
                (name, sender, note, key, self._clock(), requested_by),
            ).lastrowid
            self._event(db, job, "queued", "requested" + (f" by {sender}" if sender else ""))
        return self.get(job)

    def _recipient(self, recipient: str) -> str:
        from vision.directory import canonical  # accents, case, dots and titles folded

        if not canonical(recipient):
            raise QueueError(f"recipient {recipient!r}: give a person's name")
        if not self._people:
            return recipient.strip()
        for person in self._people:
            if canonical(recipient) in (
                canonical(person.name),
                canonical(f"{person.title} {person.name}"),
            ):
                return person.name
        close = self.closest(recipient)
        hint = (
            f"did you mean {' or '.join(close)}?"
            if close
            else f"the directory has {', '.join(p.name for p in self._people)}"
        )
        raise QueueError(f"recipient {recipient!r} is not in the map's directory; {hint}")

    def closest(self, recipient: str) -> list[str]:
        """The directory's names closest to ``recipient`` (at most 3; accents and case free)."""
        from vision.directory import canonical

        names = {canonical(p.name): p.name for p in self._people}
        close = difflib.get_close_matches(canonical(recipient), names, n=3, cutoff=0.5)
        return [names[c] for c in close]

    def get(self, job: int) -> Delivery:
        """One delivery.

        Raises:
            QueueError: no delivery of that number.
        """
        row = self._db.execute(f"SELECT {_COLUMNS} FROM deliveries WHERE id = ?", (job,)).fetchone()
        if row is None:
            raise QueueError(f"no delivery {job} in {self.path}; `mailbot queue list` shows them")
        return Delivery(*row)

    def deliveries(self, state: str | None = None) -> list[Delivery]:
        """The deliveries, oldest first; only those in ``state`` when given."""
        if state is not None and state not in STATES:
            raise QueueError(f"state {state!r}: use one of {', '.join(STATES)}")
        where, args = ("WHERE state = ?", (state,)) if state else ("", ())
        rows = self._db.execute(f"SELECT {_COLUMNS} FROM deliveries {where} ORDER BY id", args)
        return [Delivery(*row) for row in rows]

    def events(self, job: int) -> list[Event]:
        """Every change of a delivery's state, in order."""
        rows = self._db.execute(
            "SELECT delivery, at, state, cause FROM events WHERE delivery = ? ORDER BY id", (job,)
        )
        return [Event(*row) for row in rows]

    # --- changes of state -------------------------------------------------------------------

    def move(
        self, job: int, state: str, cause: str, *, door: str | None = None, run: str | None = None
    ) -> Delivery:
        """Change a delivery's state, committed with its event before this returns.

        Args:
            job: the delivery.
            state: the new state (one the table above allows from the present one).
            cause: why, for the event and (in an end state or ``interrupted``) the reason.
            door, run: the door it was delivered at; the trip's run folder.

        Raises:
            QueueError: an unknown delivery, or a change the table does not allow.
        """
        if state not in STATES:
            raise QueueError(f"state {state!r}: use one of {', '.join(STATES)}")
        with self.transaction() as db:
            self._change(db, job, state, cause, door=door, run=run)
        return self.get(job)

    def _change(
        self,
        db: sqlite3.Connection,
        job: int,
        state: str,
        cause: str,
        door: str | None = None,
        run: str | None = None,
    ) -> None:
        """One change of state inside a write transaction: checked against the table, the
        columns it implies set (attempts, reason, finished_at), and its event."""
        row = db.execute("SELECT state FROM deliveries WHERE id = ?", (job,)).fetchone()
        if row is None:
            raise QueueError(f"no delivery {job} in {self.path}")
        if state not in _ALLOWED.get(row[0], ()):
            raise QueueError(
                f"delivery {job} is {row[0]}: it cannot become {state}"
                + (" (it has ended)" if row[0] in _ENDS else "")
            )
        sets = ["state = ?"]
        args: list[Any] = [state]
        if state == "running":
            sets.append("attempts = attempts + 1")
        if state in (*_ENDS, "interrupted"):
            sets.append("reason = ?")
            args.append(cause)
        if state in _ENDS:
            sets.append("finished_at = ?")
            args.append(self._clock())
        for column, value in (("door", door), ("run", run)):
            if value is not None:
                sets.append(f"{column} = ?")
                args.append(value)
        db.execute(f"UPDATE deliveries SET {', '.join(sets)} WHERE id = ?", (*args, job))
        self._event(db, job, state, cause)

    def cancel(self, job: int) -> Delivery:
        """Cancel a queued delivery (one on a trip cannot be: the robot carries it).

        Raises:
            QueueError: an unknown delivery, or one not queued.
        """
        return self.move(job, "cancelled", "cancelled by request")

    def take(self, slots: int) -> list[Delivery]:
        """The oldest queued deliveries, up to ``slots``, moved to ``running`` in one
        transaction (a trip's load)."""
        with self.transaction() as db:
            jobs = [
                row[0]
                for row in db.execute(
                    "SELECT id FROM deliveries WHERE state = 'queued' ORDER BY id LIMIT ?",
                    (slots,),
                )
            ]
            for job in jobs:
                self._change(db, job, "running", "taken on a trip")
        return [self.get(job) for job in jobs]

    def recover(self) -> list[Delivery]:
        """After a crash: deliveries left ``running`` become ``interrupted``, then are queued
        again, or failed once they have been on :data:`MAX_ATTEMPTS` trips; and the robot,
        stopped somewhere on a trip, needs homing (:meth:`needs_homing`) before the next.

        Returns:
            The deliveries that were running, as they are now.
        """
        running = [d.id for d in self.deliveries("running")]
        return self.interrupt(running, "the daemon stopped during its trip")

    def interrupt(self, jobs: Sequence[int], cause: str) -> list[Delivery]:
        """Deliveries of a trip that ended away from home (stopped, failed on the way, or the
        daemon gone): each that is still ``running`` becomes ``interrupted``, then queued again
        or failed as in :meth:`recover`; and the robot needs homing, in one transaction.

        Returns:
            Those deliveries, as they are now.
        """
        done = []
        with self.transaction() as db:
            for job in jobs:
                row = db.execute(
                    "SELECT attempts FROM deliveries WHERE id = ? AND state = 'running'", (job,)
                ).fetchone()
                if row is None:
                    continue
                self._change(db, job, "interrupted", cause)
                if row[0] < MAX_ATTEMPTS:
                    self._change(db, job, "queued", "queued again after an interruption")
                else:
                    self._change(db, job, "failed", f"interrupted on {row[0]} trips")
                done.append(job)
            if done:
                self._set_robot(db, "needs_homing", "yes", cause)
        return [self.get(job) for job in done]

    # --- the robot ----------------------------------------------------------------------------

    def _set_robot(self, db: sqlite3.Connection, key: str, value: str, cause: str) -> None:
        db.execute(
            "INSERT INTO robot (key, value, at, cause) VALUES (?, ?, ?, ?) ON CONFLICT (key) "
            "DO UPDATE SET value = excluded.value, at = excluded.at, cause = excluded.cause",
            (key, value, self._clock(), cause),
        )

    def needs_homing(self) -> str:
        """Why the robot must be put at home and confirmed (``mailbot robot homed``) before
        its next trip; "" when it need not."""
        row = self._db.execute(
            "SELECT value, cause FROM robot WHERE key = 'needs_homing'"
        ).fetchone()
        return row[1] if row and row[0] == "yes" else ""

    def homed(self, cause: str = "the operator confirmed the robot at home") -> None:
        """The robot stands at home again: the next trip may start."""
        with self.transaction() as db:
            self._set_robot(db, "needs_homing", "no", cause)

    def set_status(self, text: str) -> None:
        """What the daemon is doing or waiting for ("idle", "on a trip: ...", "waiting: ..."),
        for ``mailbot queue list`` and the web page."""
        with self.transaction() as db:
            self._set_robot(db, "status", text, "the daemon")

    def status(self) -> tuple[str, float] | None:
        """The daemon's last status and its Unix time, or None when no daemon ever ran."""
        row = self._db.execute("SELECT value, at FROM robot WHERE key = 'status'").fetchone()
        return None if row is None else (row[0], row[1])


def _check_version(db: sqlite3.Connection, path: Path) -> None:
    """Refuse a database of a schema this code does not know."""
    version = db.execute("PRAGMA user_version").fetchone()[0]
    if version > SCHEMA_VERSION:
        raise QueueError(
            f"{path}: a queue of schema version {version}, made by a newer mailbot (this one "
            f"knows {SCHEMA_VERSION}); upgrade mailbot or give another --db"
        )


def _migrate(db: sqlite3.Connection) -> None:
    """Bring the database to :data:`SCHEMA_VERSION`, one migration a transaction."""
    version = db.execute("PRAGMA user_version").fetchone()[0]
    for target in range(version + 1, SCHEMA_VERSION + 1):
        db.execute("BEGIN IMMEDIATE")
        try:
            for statement in _statements(MIGRATIONS[target - 1]):
                db.execute(statement)
            db.execute(f"PRAGMA user_version = {target}")
        except BaseException:
            db.execute("ROLLBACK")
            raise
        db.execute("COMMIT")


def _statements(script: str) -> list[str]:
    """The statements of a migration script (``executescript`` would commit on its own)."""
    out: list[str] = []
    current = ""
    for line in script.strip().splitlines():
        current += line + "\n"
        if sqlite3.complete_statement(current):
            out.append(current.strip())
            current = ""
    return out
