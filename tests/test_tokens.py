"""The HTTP API's tokens: the store in a real SQLite file, the operator's token file on disk."""

import hashlib
import os
import re
import sqlite3
import stat
import subprocess
import sys
from pathlib import Path

import pytest

from navigation.daemon import tokens
from navigation.daemon.queue import MIGRATIONS, SCHEMA_VERSION, Queue
from navigation.daemon.tokens import ROLES, Token, TokenStore, operator_token, verify_operator
from navigation.errors import DaemonError, UsageError

SECRET = re.compile(r"[A-Za-z0-9_-]{43}")


class Clock:
    """A clock that stands still until told to move (Unix seconds)."""

    def __init__(self, now_s: float) -> None:
        self.now_s = now_s

    def __call__(self) -> float:
        return self.now_s


@pytest.fixture
def clock():
    return Clock(1_000.0)


@pytest.fixture
def store(tmp_path, clock):
    with TokenStore.open(tmp_path / "mailbot.db", clock=clock) as s:
        yield s


# --- the store ------------------------------------------------------------------------------


def test_create_check_revoke_round_trip(store, clock):
    token, secret = store.create("staff", name="Recepción")
    assert token == Token(id=1, name="Recepción", role="staff", created_at=1_000.0, revoked_at=None)
    assert SECRET.fullmatch(secret)
    assert store.check(secret) == token
    clock.now_s = 1_500.0
    revoked = store.revoke(token.id)
    assert revoked == Token(1, "Recepción", "staff", 1_000.0, 1_500.0)
    assert store.check(secret) is None
    assert store.tokens() == [revoked]


def test_each_token_has_its_own_secret_and_role(store):
    (staff, staff_secret), (operator, operator_secret) = (
        store.create("staff", name="a"),
        store.create("operator"),
    )
    assert staff_secret != operator_secret
    assert store.check(staff_secret).role == "staff"
    assert store.check(operator_secret) == operator
    assert operator.name == "" and [t.id for t in store.tokens()] == [staff.id, operator.id]
    assert operator.as_dict() == {
        "id": operator.id,
        "name": "",
        "role": "operator",
        "created_at": 1_000.0,
        "revoked_at": None,
    }


@pytest.mark.parametrize("secret", ["", "x" * 43, "not a token at all", "clave-ñ\udcff"])
def test_an_unknown_secret_is_none(store, secret):
    _, real = store.create("staff")
    assert store.check(secret) is None
    assert store.check(real[:-1]) is None and store.check(real + "x") is None


def test_revoking_one_token_leaves_the_others(store):
    _, first = store.create("staff", name="first")
    second, _ = store.create("staff", name="second")
    _, third = store.create("operator", name="third")
    store.revoke(second.id)
    assert store.check(first).name == "first" and store.check(third).name == "third"


def test_the_database_holds_a_digest_not_the_secret(tmp_path):
    path = tmp_path / "mailbot.db"
    with TokenStore.open(path) as store:
        _, secret = store.create("staff", name="Recepción")
        # while open, a copy of the files (the WAL too) holds no secret either
        held = b"".join(p.read_bytes() for p in tmp_path.iterdir())
        assert secret.encode() not in held
    held = b"".join(p.read_bytes() for p in tmp_path.iterdir())
    assert secret.encode() not in held
    raw = sqlite3.connect(path)
    assert raw.execute("SELECT digest FROM tokens").fetchall() == [
        (hashlib.sha256(secret.encode()).hexdigest(),)
    ]
    raw.close()


def test_a_token_made_or_revoked_elsewhere_counts_at_once(tmp_path):
    path = tmp_path / "mailbot.db"
    with TokenStore.open(path) as daemon, TokenStore.open(path) as command:
        assert daemon.check("x" * 43) is None  # the daemon has its copy of the table now
        token, secret = command.create("staff")
        assert daemon.check(secret) == token
        command.revoke(token.id)
        assert daemon.check(secret) is None


def test_a_store_sees_its_own_changes_at_once(store):
    assert store.check("x" * 43) is None
    token, secret = store.create("staff")
    assert store.check(secret) == token
    store.revoke(token.id)
    assert store.check(secret) is None


def test_the_table_is_read_again_only_after_a_change(tmp_path):
    path = tmp_path / "mailbot.db"
    with TokenStore.open(path) as daemon, TokenStore.open(path) as command:
        _, secret = command.create("staff")
        reads = []
        daemon._db.set_trace_callback(
            lambda sql: reads.append(sql) if sql.startswith("SELECT") else None
        )
        for _ in range(5):
            daemon.check(secret)
        assert len(reads) == 1
        command.create("staff", name="another")
        daemon.check(secret)
        assert len(reads) == 2


def test_a_role_not_known_is_refused(store):
    with pytest.raises(UsageError, match=r"role 'admin': use one of operator, staff"):
        store.create("admin")
    assert store.tokens() == []
    assert ROLES == ("operator", "staff")


def test_revoking_an_unknown_token_is_refused(store):
    with pytest.raises(UsageError, match=r"no token 7 in .*mailbot\.db; `mailbot token list`"):
        store.revoke(7)


def test_revoking_a_token_twice_is_refused_and_keeps_the_first_time(store, clock):
    token, _ = store.create("staff")
    store.revoke(token.id)
    clock.now_s = 2_000.0
    with pytest.raises(UsageError, match=r"token 1 was already revoked, at .*nothing changed"):
        store.revoke(token.id)
    assert store.tokens()[0].revoked_at == 1_000.0


def test_the_table_refuses_a_role_it_does_not_know(store):
    raw = sqlite3.connect(store.path)
    with pytest.raises(sqlite3.IntegrityError, match="CHECK"):
        raw.execute("INSERT INTO tokens (role, digest, created_at) VALUES ('admin', 'd', 1.0)")
    raw.close()


def test_check_compares_every_row_in_constant_time(store, monkeypatch):
    made = [store.create(role) for role in ("staff", "operator", "staff")]
    store.revoke(made[2][0].id)
    calls = []

    def counting(a, b):
        calls.append((a, b))
        return real(a, b)

    real = tokens.compare_digest
    monkeypatch.setattr(tokens, "compare_digest", counting)
    # the first row matches: the other rows are compared all the same
    for secret in (made[0][1], "unknown", made[2][1]):
        calls.clear()
        store.check(secret)
        assert len(calls) == 3, secret
    assert {b for _, b in calls} == {hashlib.sha256(s.encode()).hexdigest() for _, s in made}


def test_a_database_of_schema_2_is_migrated_with_its_jobs(tmp_path):
    path = tmp_path / "mailbot.db"
    raw = sqlite3.connect(path)
    raw.executescript(MIGRATIONS[0])
    raw.executescript(MIGRATIONS[1])
    raw.execute(
        "INSERT INTO deliveries (recipient, state, created_at) VALUES ('someone', 'queued', 5.0)"
    )
    raw.execute("PRAGMA user_version = 2")
    raw.commit()
    raw.close()
    with TokenStore.open(path) as store:
        assert store.tokens() == []
        _, secret = store.create("staff")
        assert store.check(secret) is not None
    with Queue.open(path) as queue:
        assert [(j.id, j.recipient, j.state) for j in queue.deliveries()] == [
            (1, "someone", "queued")
        ]
    raw = sqlite3.connect(path)
    assert raw.execute("PRAGMA user_version").fetchone()[0] == SCHEMA_VERSION
    raw.close()


# --- the operator's token file --------------------------------------------------------------


def test_the_operator_token_file_is_made_0600_in_a_folder_0700(tmp_path):
    path = tmp_path / "etc" / "operator.token"
    token = operator_token(path)
    assert SECRET.fullmatch(token)
    assert path.read_text() == token + "\n"
    assert stat.S_IMODE(path.stat().st_mode) == 0o600
    assert stat.S_IMODE(path.parent.stat().st_mode) == 0o700
    assert operator_token(path) == token  # read back, not made again


def test_a_token_file_written_by_hand_is_read(tmp_path):
    path = tmp_path / "operator.token"
    path.write_text("  " + "A" * 21 + "-_" + "z9" * 10 + "\n\n")
    path.chmod(0o600)
    assert operator_token(path) == "A" * 21 + "-_" + "z9" * 10


def test_an_existing_folder_keeps_its_mode(tmp_path):
    folder = tmp_path / "shared"
    folder.mkdir(mode=0o755)
    folder.chmod(0o755)
    operator_token(folder / "operator.token")
    assert stat.S_IMODE(folder.stat().st_mode) == 0o755


@pytest.mark.parametrize("mode", [0o644, 0o640, 0o604])
def test_a_token_file_others_may_read_is_refused(tmp_path, mode):
    path = tmp_path / "operator.token"
    token = operator_token(path)
    path.chmod(mode)
    with pytest.raises(DaemonError, match=rf"mode {mode:04o}.*chmod 600 {re.escape(str(path))}"):
        operator_token(path)
    assert path.read_text() == token + "\n"  # left as it was


def test_an_empty_token_file_is_refused(tmp_path):
    path = tmp_path / "operator.token"
    path.write_text("\n")
    path.chmod(0o600)
    with pytest.raises(DaemonError, match=r"operator\.token: .* is empty; remove it"):
        operator_token(path)


@pytest.mark.parametrize(
    "text", ["short\n", "A" * 44 + "\n", "A" * 42 + "=\n", "A" * 20 + "\n" + "A" * 23 + "\n"]
)
def test_a_token_file_without_a_token_is_refused_without_quoting_it(tmp_path, text):
    path = tmp_path / "operator.token"
    path.write_text(text)
    path.chmod(0o600)
    with pytest.raises(DaemonError, match=r"does not hold a token \(43 characters") as err:
        operator_token(path)
    assert text.strip() not in str(err.value)


@pytest.mark.parametrize("make", [os.mkdir, os.mkfifo], ids=["folder", "fifo"])
def test_a_token_file_that_is_not_a_regular_file_is_refused(tmp_path, make):
    path = tmp_path / "operator.token"
    make(path, 0o600)
    with pytest.raises(DaemonError, match=r"is not a regular file; give a file's path"):
        operator_token(path)


def test_a_link_to_a_missing_token_file_is_refused(tmp_path):
    path = tmp_path / "operator.token"
    path.symlink_to(tmp_path / "missing")
    with pytest.raises(DaemonError, match=r"is a link to a missing file; give a file's path"):
        operator_token(path)


def test_a_token_file_that_cannot_be_read_is_refused(tmp_path):
    (tmp_path / "afile").write_text("x")
    with pytest.raises(DaemonError, match=r"cannot read the operator's token file \(Not a dir"):
        operator_token(tmp_path / "afile" / "operator.token")


def test_a_token_file_whose_folder_cannot_be_made_is_refused(tmp_path):
    (tmp_path / "etc").symlink_to(tmp_path / "missing")
    with pytest.raises(DaemonError, match=r"cannot make the folder of the operator's token"):
        operator_token(tmp_path / "etc" / "operator.token")


@pytest.mark.skipif(not Path("/proc/self").is_dir(), reason="needs Linux's /proc")
def test_a_token_file_that_cannot_be_made_is_refused():
    # /proc takes no new files, not even root's
    with pytest.raises(DaemonError, match=r"cannot make the operator's token file"):
        operator_token("/proc/mailbot-test-operator.token")


def test_a_token_file_that_cannot_be_written_is_removed(tmp_path):
    # a real process whose files may not grow past 10 bytes: the write fails (EFBIG)
    path = tmp_path / "operator.token"
    script = (
        "import resource, signal, sys\n"
        "from navigation.daemon.tokens import operator_token\n"
        "signal.signal(signal.SIGXFSZ, signal.SIG_IGN)\n"
        "resource.setrlimit(resource.RLIMIT_FSIZE, (10, resource.RLIM_INFINITY))\n"
        "operator_token(sys.argv[1])\n"
    )
    done = subprocess.run(
        [sys.executable, "-c", script, str(path)], capture_output=True, text=True, timeout=60
    )
    assert done.returncode == 1
    assert "DaemonError" in done.stderr and "cannot write the operator's token file" in done.stderr
    assert not path.exists()  # the next start makes it whole


def test_verify_operator(tmp_path, monkeypatch):
    expected = operator_token(tmp_path / "operator.token")
    calls = []
    real = tokens.compare_digest
    monkeypatch.setattr(tokens, "compare_digest", lambda a, b: calls.append(1) or real(a, b))
    assert verify_operator(expected, expected)
    assert not verify_operator(expected[:-1], expected)
    assert not verify_operator("", expected)
    assert not verify_operator("ñ" * 43, expected)
    assert len(calls) == 4
