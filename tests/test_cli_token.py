"""`mailbot token create | list | revoke` on a real SQLite file, in-process."""

import json
import re
import time

import pytest

from navigation.cli import token as token_cmd
from navigation.cli.main import main
from navigation.daemon.queue import Queue
from navigation.daemon.tokens import ROLES, TokenStore

FIELDS = {"id", "name", "role", "created_at", "revoked_at"}


def run(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def when(unix_s: float) -> str:
    return time.strftime("%Y-%m-%d %H:%M:%S", time.localtime(unix_s))


def test_create_prints_the_secret_once(capsys, tmp_path):
    db = tmp_path / "mailbot.db"
    code, out, err = run(
        capsys, "token", "create", "--role", "staff", "--name", "Recepción", "--db", str(db)
    )
    assert code == 0 and err == ""
    first, second = out.splitlines()
    match = re.fullmatch(r"token #1 \(staff, Recepción\): ([A-Za-z0-9_-]{43})", first)
    assert match, first
    assert second.startswith("the secret is shown only now") and "mailbot token revoke 1" in second
    with TokenStore.open(db) as store:  # the secret printed is the token's
        assert store.check(match[1]).name == "Recepción"


def test_create_json_holds_the_token_and_its_secret(capsys, tmp_path):
    db = str(tmp_path / "mailbot.db")
    code, out, _ = run(capsys, "token", "create", "--role", "operator", "--db", db, "--json")
    made = json.loads(out)
    assert code == 0 and set(made) == FIELDS | {"secret"}
    assert (made["id"], made["name"], made["role"], made["revoked_at"]) == (
        1,
        "",
        "operator",
        None,
    )
    with TokenStore.open(db) as store:
        assert store.check(made["secret"]).as_dict() == {
            k: v for k, v in made.items() if k != "secret"
        }
    code, out, _ = run(capsys, "token", "create", "--role", "operator", "--db", db)
    assert out.startswith("token #2 (operator): ")


def test_list_and_revoke(capsys, tmp_path):
    db = str(tmp_path / "mailbot.db")
    code, out, _ = run(capsys, "token", "list", "--db", db)
    assert (code, out) == (0, "no tokens\n")
    run(capsys, "token", "create", "--role", "staff", "--name", "Recepción", "--db", db)
    run(capsys, "token", "create", "--role", "operator", "--db", db)
    code, out, _ = run(capsys, "token", "revoke", "2", "--db", db)
    assert (code, out) == (0, "revoked token #2 (operator); the daemon refuses it from now on\n")
    code, out, _ = run(capsys, "token", "list", "--db", db, "--json")
    listed = json.loads(out)
    assert code == 0 and all(set(t) == FIELDS for t in listed)
    assert [(t["id"], t["name"], t["role"]) for t in listed] == [
        (1, "Recepción", "staff"),
        (2, "", "operator"),
    ]
    assert listed[0]["revoked_at"] is None and listed[1]["revoked_at"] >= listed[1]["created_at"]
    code, out, _ = run(capsys, "token", "list", "--db", db)
    assert out.splitlines() == [
        f"#1 staff    Recepción: created {when(listed[0]['created_at'])}",
        f"#2 operator (no name): created {when(listed[1]['created_at'])}, "
        f"revoked {when(listed[1]['revoked_at'])}",
    ]


def test_revoke_json(capsys, tmp_path):
    db = str(tmp_path / "mailbot.db")
    run(capsys, "token", "create", "--role", "staff", "--name", "Recepción", "--db", db)
    code, out, _ = run(capsys, "token", "revoke", "1", "--db", db, "--json")
    revoked = json.loads(out)
    assert code == 0 and set(revoked) == FIELDS
    assert (revoked["id"], revoked["name"]) == (1, "Recepción")
    assert revoked["revoked_at"] >= revoked["created_at"]


def test_the_secret_is_in_creates_output_only(capsys, tmp_path):
    db = tmp_path / "mailbot.db"
    outputs = []
    _, out, _ = run(capsys, "token", "create", "--role", "staff", "--db", str(db), "--json")
    secret = json.loads(out)["secret"]
    for argv in (["list"], ["list", "--json"], ["revoke", "1", "--json"], ["list"]):
        outputs.append(run(capsys, "token", *argv, "--db", str(db)))
    assert all(code == 0 for code, _, _ in outputs)
    assert not any(secret in out + err for _, out, err in outputs)
    assert not any(secret.encode() in p.read_bytes() for p in tmp_path.iterdir())


@pytest.mark.parametrize(
    ("argv", "words"),
    [
        (["token", "revoke", "9"], "no token 9 in "),
        (["token", "revoke", "1"], "token 1 was already revoked, at "),
    ],
)
def test_errors_are_one_line(capsys, tmp_path, argv, words):
    db = tmp_path / "mailbot.db"
    with TokenStore.open(db) as store:
        store.revoke(store.create("staff")[0].id)
    code, out, err = run(capsys, *argv, "--db", str(db))
    assert code == 1 and out == ""
    assert err.startswith("error: ") and words in err and err.count("\n") == 1


def test_a_database_that_cannot_be_opened_is_one_line(capsys, tmp_path):
    (tmp_path / "afile").write_text("x")
    code, out, err = run(capsys, "token", "list", "--db", str(tmp_path / "afile" / "q.db"))
    assert code == 1 and out == ""
    assert err.startswith("error: ") and "cannot open" in err and err.count("\n") == 1


@pytest.mark.parametrize(
    "argv",
    [
        ["token", "create"],
        ["token", "create", "--role", "admin"],
        ["token", "revoke", "0"],
        ["token", "revoke", "one"],
    ],
)
def test_bad_arguments_are_usage_errors(capsys, tmp_path, argv):
    with pytest.raises(SystemExit) as exit_:
        main([*argv, "--db", str(tmp_path / "mailbot.db")])
    assert exit_.value.code == 2
    assert not (tmp_path / "mailbot.db").exists()


def test_the_tokens_share_the_queues_database(capsys, tmp_path, monkeypatch):
    monkeypatch.delenv("STATE_DIRECTORY", raising=False)
    monkeypatch.setenv("XDG_STATE_HOME", str(tmp_path))
    assert run(capsys, "queue", "add", "María Núñez")[0] == 0
    assert run(capsys, "token", "create", "--role", "staff")[0] == 0
    db = tmp_path / "mailbot" / "mailbot.db"
    with Queue.open(db) as queue, TokenStore.open(db) as store:
        assert [j.recipient for j in queue.deliveries()] == ["María Núñez"]
        assert [t.role for t in store.tokens()] == ["staff"]


def test_the_commands_roles_are_the_stores():
    assert token_cmd._ROLES == ROLES
