"""Who may use the daemon's HTTP API: staff tokens in its database, and the operator's token file.

Two kinds of secret open the API (``Authorization: Bearer SECRET``, or the login address's
``?token=SECRET``):

* **the operator's token**, in a file of its own (``mailbot serve --token-file FILE``):
  :func:`operator_token` makes it at the first start (mode 0600, in a folder of mode 0700)
  and reads it at every later one; a file that group or others may read is refused.
  :func:`verify_operator` compares a secret with it.
* **tokens** that ``mailbot token create`` gives out, each with a role (``operator`` or
  ``staff``) and a name saying whose it is; ``mailbot token revoke`` withdraws one, and the
  daemon refuses it from its next request on. :class:`TokenStore` keeps them in the queue's
  database (schema version 3, table ``tokens``), and keeps only a SHA-256 of each secret:
  the secret is shown once, when it is made, and a copy of the database opens nothing.

A secret is ``secrets.token_urlsafe(32)``: 256 random bits, 43 characters of ``A-Z a-z 0-9 - _``.
A secret is compared in constant time (:func:`hmac.compare_digest`), and :meth:`TokenStore.check`
compares it with every row, so the time it takes says nothing of which rows it resembles.

::

    with TokenStore.open("mailbot.db") as store:
        token, secret = store.create("staff", name="Recepción")  # give `secret` to Recepción
        store.check(secret)  # -> token, until store.revoke(token.id)
"""

import dataclasses
import hashlib
import logging
import os
import re
import secrets
import shlex
import sqlite3
import stat
import time
from dataclasses import dataclass
from hmac import compare_digest
from pathlib import Path
from typing import Any

from navigation.daemon.queue import Queue
from navigation.errors import DaemonError, UsageError

__all__ = ["ROLES", "Token", "TokenStore", "operator_token", "verify_operator"]

log = logging.getLogger(__name__)

ROLES = ("operator", "staff")

# secrets.token_urlsafe(32): 32 random bytes in unpadded base64url
_SECRET_BYTES = 32
_SECRET = re.compile(r"[A-Za-z0-9_-]{43}")
# more than any token file holds: a larger one is not read whole
_MAX_FILE_BYTES = 4096

_COLUMNS = "id, name, role, created_at, revoked_at"


@dataclass(frozen=True)
class Token:
    """One token of the HTTP API (never its secret).

    Attributes:
        id: the token's number.
        name: whose it is ("" when not given).
        role: one of :data:`ROLES`.
        created_at: when it was made, Unix time (s).
        revoked_at: when it was revoked, Unix time (s); None while it is valid.
    """

    id: int
    name: str
    role: str
    created_at: float
    revoked_at: float | None

    def as_dict(self) -> dict[str, Any]:
        """The fields, for JSON."""
        return dataclasses.asdict(self)


class TokenStore:
    """Staff tokens in the daemon's database (schema version 3, table ``tokens``): only a
    SHA-256 of each secret is stored; a secret is shown once, when created.

    Any number of processes may use one database at once, as with :class:`Queue`: a token
    made or revoked by ``mailbot token`` counts at the daemon's next :meth:`check`. A store
    is used from the thread that opened it (sqlite3's rule); open one per thread.

    :meth:`check` compares with a copy of the table in memory, read again whenever the
    database has changed since (SQLite's ``PRAGMA data_version``: a few microseconds a
    check, where reading the table was a query each time).
    """

    def __init__(self, queue: Queue, clock: Any = time.time) -> None:
        self._queue = queue
        # the queue's connection: one file, one connection, its migrations already run
        self._db: sqlite3.Connection = queue._db
        self.path = queue.path
        self._clock = clock
        self._rows: list[tuple] | None = None  # the table as check() last read it
        self._version: int | None = None  # the database's data_version then

    @classmethod
    def open(
        cls, path: Path | str, busy_timeout_s: float = 30.0, clock: Any = time.time
    ) -> "TokenStore":
        """Open (or create) the daemon's database, migrated to this code's schema.

        Args:
            path: the database file (the queue's); its folder is made if missing.
            busy_timeout_s: how long a write waits for another process's write lock.
            clock: the time source, Unix seconds.

        Raises:
            QueueError: a file that cannot be opened or is not a mailbot database, or one
                made by a newer mailbot.
        """
        return cls(Queue.open(path, busy_timeout_s=busy_timeout_s, clock=clock), clock)

    def close(self) -> None:
        """Close the database (every change is already committed)."""
        self._queue.close()

    def __enter__(self) -> "TokenStore":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def create(self, role: str, name: str = "") -> tuple[Token, str]:
        """Make a token.

        Args:
            role: one of :data:`ROLES`: ``operator`` may do everything, ``staff`` may request
                deliveries, see the queue, cancel their own and press STOP.
            name: whose it is, for the list and the page ("Recepción").

        Returns:
            The token, and its secret: shown now and never again (only its digest is kept).

        Raises:
            UsageError: a role not in :data:`ROLES`.
        """
        if role not in ROLES:
            raise UsageError(f"role {role!r}: use one of {', '.join(ROLES)}")
        secret = secrets.token_urlsafe(_SECRET_BYTES)
        with self._queue.transaction() as db:
            token_id = db.execute(
                "INSERT INTO tokens (name, role, digest, created_at) VALUES (?, ?, ?, ?)",
                (name.strip(), role, _digest(secret), self._clock()),
            ).lastrowid
        self._rows = None  # this connection's own change: data_version does not count it
        log.info("made token #%d (%s, %r) in %s", token_id, role, name.strip(), self.path)
        return self._get(token_id), secret

    def _get(self, token_id: int) -> Token:
        row = self._db.execute(
            f"SELECT {_COLUMNS} FROM tokens WHERE id = ?", (token_id,)
        ).fetchone()
        return Token(*row)

    def tokens(self) -> list[Token]:
        """Every token, revoked ones too, oldest first."""
        rows = self._db.execute(f"SELECT {_COLUMNS} FROM tokens ORDER BY id")
        return [Token(*row) for row in rows]

    def revoke(self, token_id: int) -> Token:
        """Withdraw a token: :meth:`check` refuses its secret from now on (in every process).

        Returns:
            The token, revoked.

        Raises:
            UsageError: no token of that number, or one already revoked.
        """
        with self._queue.transaction() as db:
            row = db.execute("SELECT revoked_at FROM tokens WHERE id = ?", (token_id,)).fetchone()
            if row is None:
                raise UsageError(
                    f"no token {token_id} in {self.path}; `mailbot token list` shows them"
                )
            if row[0] is not None:
                when = time.strftime("%Y-%m-%d %H:%M:%S", time.localtime(row[0]))
                raise UsageError(
                    f"token {token_id} was already revoked, at {when}; nothing changed"
                )
            db.execute("UPDATE tokens SET revoked_at = ? WHERE id = ?", (self._clock(), token_id))
        self._rows = None
        log.info("revoked token #%d in %s", token_id, self.path)
        return self._get(token_id)

    def check(self, secret: str) -> Token | None:
        """The token whose secret this is.

        The secret's digest is compared with every row's, each in constant time, with no early
        exit: how long this takes depends on the number of tokens, not on the secret.

        Args:
            secret: what a client sent (any text; a real secret is 43 ASCII characters).

        Returns:
            The token, or None for a secret unknown or revoked.
        """
        digest = _digest(secret)
        found = None
        for *fields, stored in self._table():
            if compare_digest(digest, stored):
                found = Token(*fields)
        if found is None or found.revoked_at is not None:
            return None
        return found

    def _table(self) -> list[tuple]:
        """The tokens' rows (their fields and digest), read again when another connection
        has committed since the last read (this one's own changes clear the copy)."""
        (version,) = self._db.execute("PRAGMA data_version").fetchone()
        if self._rows is None or version != self._version:
            self._rows = self._db.execute(f"SELECT {_COLUMNS}, digest FROM tokens").fetchall()
            self._version = version
        return self._rows


def _digest(secret: str) -> str:
    """The SHA-256 of a secret, in hex, as the ``tokens`` table keeps it."""
    # surrogatepass: any str hashes (a secret from a request may hold anything); a real
    # secret is ASCII
    return hashlib.sha256(secret.encode("utf-8", "surrogatepass")).hexdigest()


def verify_operator(secret: str, expected: str) -> bool:
    """Whether ``secret`` is the operator's token, compared in constant time.

    Args:
        secret: what a client sent (any text).
        expected: the operator's token (:func:`operator_token`).

    Returns:
        True when they are the same text.
    """
    return compare_digest(
        secret.encode("utf-8", "surrogatepass"), expected.encode("utf-8", "surrogatepass")
    )


def operator_token(path: Path | str) -> str:
    """The operator's token: read from its file, or made there at the first start.

    A missing file is made (its folder too, mode 0700, when missing) with mode 0600, holding
    a new secret (``secrets.token_urlsafe(32)``) and a newline.

    Args:
        path: the token file (``mailbot serve --token-file``).

    Returns:
        The token, without its newline.

    Raises:
        DaemonError: a file that group or others may read (fix: ``chmod 600 FILE``), that is
            not a regular file, is empty or does not hold a token, or that cannot be read or
            made.
    """
    path = Path(path)
    try:
        return _read_token(path)
    except FileNotFoundError:
        pass
    try:
        return _make_token(path)
    except FileExistsError:  # another process made it meanwhile: use that one
        pass
    try:
        return _read_token(path)
    except FileNotFoundError as err:  # there, yet not to be opened: a link to nothing
        raise DaemonError(
            f"{path}: the operator's token file is a link to a missing file; give a file's "
            "path with --token-file (a missing one is made)"
        ) from err


def _read_token(path: Path) -> str:
    """The token in an existing file (FileNotFoundError when there is none)."""
    try:
        # O_NONBLOCK: a FIFO at the path is opened (then refused), not waited on
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK)
    except FileNotFoundError:
        raise
    except OSError as err:
        raise DaemonError(
            f"{path}: cannot read the operator's token file ({err.strerror}); check its "
            "permissions, or give another --token-file"
        ) from err
    try:
        info = os.fstat(fd)  # of the file opened, not of whatever the path names by now
        if not stat.S_ISREG(info.st_mode):
            raise DaemonError(
                f"{path}: the operator's token file is not a regular file; give a file's "
                "path with --token-file (a missing one is made)"
            )
        mode = stat.S_IMODE(info.st_mode)
        if mode & 0o077:
            raise DaemonError(
                f"{path}: the operator's token file may be read by others (mode {mode:04o}); "
                f"make it the owner's alone: chmod 600 {shlex.quote(str(path))}"
            )
        data = os.read(fd, _MAX_FILE_BYTES)
    except OSError as err:
        raise DaemonError(
            f"{path}: cannot read the operator's token file ({err.strerror})"
        ) from err
    finally:
        os.close(fd)
    # the contents are never quoted in a message: the file may hold a secret
    remedy = "remove it, and the next start makes a new token there"
    if not data.strip():
        raise DaemonError(f"{path}: the operator's token file is empty; {remedy}")
    text = data.decode("ascii", "replace").strip()
    if not _SECRET.fullmatch(text):
        raise DaemonError(
            f"{path}: the operator's token file does not hold a token (43 characters of "
            f"A-Z a-z 0-9 - _ on one line); {remedy}"
        )
    return text


def _make_token(path: Path) -> str:
    """A new token in a new file, mode 0600 (FileExistsError when the file is there)."""
    try:
        path.parent.mkdir(mode=0o700, parents=True, exist_ok=True)
    except OSError as err:
        raise DaemonError(
            f"{path}: cannot make the folder of the operator's token file ({err.strerror}); "
            "give another --token-file"
        ) from err
    try:
        fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
    except FileExistsError:
        raise
    except OSError as err:
        raise DaemonError(
            f"{path}: cannot make the operator's token file ({err.strerror}); give a "
            "writable path with --token-file"
        ) from err
    secret = secrets.token_urlsafe(_SECRET_BYTES)
    try:
        with os.fdopen(fd, "wb") as file:  # closes fd, and writes the whole line
            file.write((secret + "\n").encode("ascii"))
            file.flush()
            os.fsync(file.fileno())
    except OSError as err:
        path.unlink(missing_ok=True)  # a half-written file would stop every later start
        raise DaemonError(
            f"{path}: cannot write the operator's token file ({err.strerror}); free some "
            "space or give another --token-file"
        ) from err
    log.info("made the operator's token file %s", path)
    return secret
