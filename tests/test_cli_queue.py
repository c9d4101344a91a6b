"""`mailbot queue add | list | show | cancel` on a real SQLite file, in-process."""

import json

import pytest

from navigation.cli import queue as queue_cmd
from navigation.cli.main import main
from navigation.daemon.queue import STATES

FIELDS = {
    "id",
    "recipient",
    "sender",
    "state",
    "attempts",
    "reason",
    "created_at",
    "finished_at",
    "door",
    "run",
}


def run(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_add_list_show_cancel(capsys, tmp_path):
    db = str(tmp_path / "q.db")
    code, out, _ = run(
        capsys,
        "queue",
        "add",
        "maria nunez",
        "--sender",
        "Recepción",
        "--note",
        "2 sobres",
        "--db",
        db,
        "--json",
    )
    job = json.loads(out)
    assert code == 0 and set(job) >= FIELDS
    assert (job["id"], job["recipient"], job["state"]) == (1, "María Núñez", "queued")
    code, out, _ = run(capsys, "queue", "list", "--db", db, "--json")
    assert [j["id"] for j in json.loads(out)] == [1]
    code, out, _ = run(capsys, "queue", "list", "--state", "running", "--db", db)
    assert out == "no deliveries\n"
    code, out, _ = run(capsys, "queue", "show", "1", "--db", db)
    assert out.splitlines()[0] == "#1 queued      María Núñez from Recepción"
    assert out.splitlines()[1].endswith("queued      requested by Recepción")
    code, out, _ = run(capsys, "queue", "cancel", "1", "--db", db, "--json")
    assert json.loads(out)["state"] == "cancelled"


def test_a_repeated_key_gives_the_same_job(capsys, tmp_path):
    db = str(tmp_path / "q.db")
    ids = {
        json.loads(
            run(capsys, "queue", "add", "María Núñez", "--key", "k", "--db", db, "--json")[1]
        )["id"]
        for _ in range(3)
    }
    assert ids == {1}


@pytest.mark.parametrize(
    ("argv", "words"),
    [
        (
            ["queue", "add", "Maria Nunes"],
            "'Maria Nunes' is not in the map's directory; did you mean",
        ),
        (["queue", "show", "5"], "no delivery 5 in"),
        (["queue", "cancel", "5"], "no delivery 5 in"),
    ],
)
def test_errors_are_one_line(capsys, tmp_path, argv, words):
    code, out, err = run(capsys, *argv, "--db", str(tmp_path / "q.db"))
    assert code == 1 and out == ""
    assert err.startswith("error: ") and words in err and err.count("\n") == 1


def test_a_database_that_cannot_be_opened_is_one_line(capsys, tmp_path):
    (tmp_path / "afile").write_text("x")
    code, _, err = run(capsys, "queue", "list", "--db", str(tmp_path / "afile" / "q.db"))
    assert code == 1 and "cannot open the queue's database" in err and "--db" in err


def test_the_default_database_follows_systemd_then_xdg(monkeypatch, tmp_path):
    monkeypatch.setenv("STATE_DIRECTORY", "/var/lib/mailbot")
    assert str(queue_cmd.default_db()) == "/var/lib/mailbot/mailbot.db"
    monkeypatch.delenv("STATE_DIRECTORY")
    monkeypatch.setenv("XDG_STATE_HOME", str(tmp_path))
    assert queue_cmd.default_db() == tmp_path / "mailbot" / "mailbot.db"
    monkeypatch.delenv("XDG_STATE_HOME")
    monkeypatch.setenv("HOME", str(tmp_path))
    assert queue_cmd.default_db() == tmp_path / ".local" / "state" / "mailbot" / "mailbot.db"


def test_the_commands_states_are_the_queues():
    assert queue_cmd._STATES == STATES


def test_robot_homed_clears_what_a_crash_left(capsys, tmp_path):
    from navigation.daemon.queue import Queue

    db = tmp_path / "q.db"
    with Queue.open(db) as q:
        q.add("someone")
        q.take(1)
        q.recover()  # the daemon found a trip cut short
    code, out, _ = run(capsys, "robot", "homed", "--db", str(db))
    assert code == 0 and out.startswith("the robot is at home (the daemon stopped during its trip)")
    code, out, _ = run(capsys, "robot", "homed", "--db", str(db), "--json")
    assert json.loads(out) == {"needed_homing": ""}
