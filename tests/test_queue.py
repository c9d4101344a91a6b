"""The delivery queue in SQLite: requests, states and their events, recovery after a crash,
schema versions, and several processes at once (real SQLite files, real processes)."""

import signal
import sqlite3
import subprocess
import sys
import textwrap

import pytest

from navigation.daemon.queue import MAX_ATTEMPTS, MIGRATIONS, SCHEMA_VERSION, Queue
from navigation.errors import QueueError
from navigation.world import default_world

PEOPLE = default_world().people


class Clock:
    """A clock that gives 100.0, 101.0, ... (times known in advance)."""

    def __init__(self) -> None:
        self.now = 99.0

    def __call__(self) -> float:
        self.now += 1.0
        return self.now


@pytest.fixture
def queue(tmp_path):
    with Queue.open(tmp_path / "state" / "mailbot.db", people=PEOPLE, clock=Clock()) as q:
        yield q


def test_a_request_is_queued_with_its_event(queue):
    job = queue.add("maria nunez", sender="Recepción", note="2 sobres")
    assert (job.id, job.recipient, job.sender, job.note) == (
        1,
        "María Núñez",
        "Recepción",
        "2 sobres",
    )
    assert (job.state, job.attempts, job.reason, job.finished_at) == ("queued", 0, "", None)
    assert job.created_at == 100.0
    assert [(e.state, e.cause, e.at) for e in queue.events(job.id)] == [
        ("queued", "requested by Recepción", 101.0)
    ]
    assert queue.deliveries() == [job] and queue.deliveries("queued") == [job]
    assert queue.deliveries("running") == []


@pytest.mark.parametrize("name", ["ING. MARÍA NÚÑEZ", "maría  núñez", "Maria Nunez"])
def test_a_recipient_is_found_whatever_its_case_accents_and_title(queue, name):
    assert queue.add(name).recipient == "María Núñez"


def test_an_unknown_recipient_is_refused_with_the_closest_names(queue):
    with pytest.raises(QueueError, match=r"'Maria Nunes' is not in .*did you mean María Núñez\?"):
        queue.add("Maria Nunes")
    with pytest.raises(QueueError, match=r"'Zzyzx' is not in .*the directory has Álvaro Muñoz"):
        queue.add("Zzyzx")
    with pytest.raises(QueueError, match=r"recipient '  ': give a person's name"):
        queue.add("  ")
    assert queue.deliveries() == []


def test_without_a_directory_any_name_is_taken(tmp_path):
    with Queue.open(tmp_path / "q.db") as q:
        assert q.add("  Someone Else ").recipient == "Someone Else"


def test_a_repeated_key_returns_the_same_job(queue):
    first = queue.add("María Núñez", key="reception-17")
    again = queue.add("Álvaro Muñoz", key="reception-17")  # the first request stands
    other = queue.add("María Núñez", key="reception-18")
    assert again == first and other.id == first.id + 1
    assert len(queue.deliveries()) == 2


def test_a_trip_takes_the_oldest_queued_and_each_ends_with_its_reason(queue):
    jobs = [queue.add(p.name) for p in PEOPLE]
    taken = queue.take(slots=2)
    assert [j.id for j in taken] == [jobs[0].id, jobs[1].id]
    assert {(j.state, j.attempts) for j in taken} == {("running", 1)}
    done = queue.move(taken[0].id, "delivered", "the recipient pressed the button", door="R2")
    failed = queue.move(taken[1].id, "failed", "no confirmation within 60 s", run="runs/t1")
    assert (done.state, done.door, done.reason) == (
        "delivered",
        "R2",
        "the recipient pressed the button",
    )
    assert (failed.state, failed.run, failed.reason) == (
        "failed",
        "runs/t1",
        "no confirmation within 60 s",
    )
    assert done.finished_at is not None and failed.finished_at > done.finished_at
    assert [e.state for e in queue.events(done.id)] == ["queued", "running", "delivered"]
    assert [j.id for j in queue.deliveries("queued")] == [j.id for j in jobs[2:]]


def test_a_queued_job_can_be_cancelled_and_stays_cancelled(queue):
    job = queue.add("María Núñez")
    assert queue.cancel(job.id).state == "cancelled"
    with pytest.raises(
        QueueError, match=r"delivery 1 is cancelled: it cannot become queued \(it has ended\)"
    ):
        queue.move(job.id, "queued", "again")


def test_a_job_on_a_trip_cannot_be_cancelled(queue):
    job = queue.add("María Núñez")
    queue.take(1)
    with pytest.raises(QueueError, match="delivery 1 is running: it cannot become cancelled"):
        queue.cancel(job.id)


def test_unknown_jobs_and_states_are_refused(queue):
    with pytest.raises(QueueError, match=r"no delivery 7 in .*mailbot queue list"):
        queue.get(7)
    with pytest.raises(QueueError, match="no delivery 7"):
        queue.move(7, "running", "x")
    with pytest.raises(QueueError, match="state 'lost': use one of queued, running"):
        queue.move(queue.add("María Núñez").id, "lost", "x")
    with pytest.raises(QueueError, match="state 'lost': use one of"):
        queue.deliveries("lost")


def test_after_a_crash_a_running_job_is_queued_again_once_then_failed(queue):
    job = queue.add("María Núñez")
    queue.take(1)
    (again,) = queue.recover()
    assert (again.state, again.attempts) == ("queued", 1)
    queue.take(1)
    (failed,) = queue.recover()
    assert (failed.state, failed.attempts) == ("failed", MAX_ATTEMPTS)
    assert failed.reason == f"interrupted on {MAX_ATTEMPTS} trips"
    assert [e.state for e in queue.events(job.id)] == [
        "queued",
        "running",
        "interrupted",
        "queued",
        "running",
        "interrupted",
        "failed",
    ]
    assert queue.recover() == []  # nothing left running


def test_events_are_append_only(queue):
    queue.add("María Núñez")
    raw = sqlite3.connect(queue.path)
    with pytest.raises(sqlite3.IntegrityError, match="events are append-only"):
        raw.execute("UPDATE events SET cause = 'rewritten'")
    with pytest.raises(sqlite3.IntegrityError, match="events are append-only"):
        raw.execute("DELETE FROM events")
    raw.close()


def test_the_database_is_versioned_and_in_wal_mode(queue):
    raw = sqlite3.connect(queue.path)
    assert raw.execute("PRAGMA user_version").fetchone()[0] == SCHEMA_VERSION == 4
    assert raw.execute("PRAGMA journal_mode").fetchone()[0] == "wal"
    raw.close()
    assert queue._db.execute("PRAGMA synchronous").fetchone()[0] == 2  # FULL


def test_a_database_of_a_newer_mailbot_is_refused_and_left_alone(tmp_path):
    path = tmp_path / "q.db"
    raw = sqlite3.connect(path)
    raw.execute("PRAGMA user_version = 99")
    raw.close()
    before = path.read_bytes()
    with pytest.raises(QueueError, match=r"schema version 99, made by a newer mailbot .*upgrade"):
        Queue.open(path)
    assert path.read_bytes() == before


def test_a_file_that_is_not_a_database_is_refused(tmp_path):
    path = tmp_path / "q.db"
    path.write_text("not sqlite at all, just text that is long enough to have a header\n" * 20)
    with pytest.raises(QueueError, match=r"q.db: not a mailbot queue database .*another --db"):
        Queue.open(path)


def test_a_path_that_cannot_be_made_is_refused(tmp_path):
    (tmp_path / "afile").write_text("x")
    with pytest.raises(QueueError, match=r"cannot open the queue's database .*writable path"):
        Queue.open(tmp_path / "afile" / "q.db")


_ADDER = textwrap.dedent(
    """
    import sys
    from navigation.daemon.queue import Queue
    with Queue.open(sys.argv[1]) as q:
        for i in range(int(sys.argv[3])):
            q.add(f"person {i}", sender=sys.argv[2], key=f"{sys.argv[2]}-{i}")
    """
)


def test_two_processes_adding_at_once_lose_nothing_and_double_nothing(tmp_path):
    path = tmp_path / "q.db"
    Queue.open(path).close()
    adders = [
        subprocess.Popen(
            [sys.executable, "-c", _ADDER, str(path), who, "100"], stderr=subprocess.PIPE
        )
        for who in ("a", "b")
    ]
    errors = [p.communicate(timeout=120)[1].decode() for p in adders]
    assert [p.returncode for p in adders] == [0, 0], errors
    with Queue.open(path) as q:
        jobs = q.deliveries()
        assert len(jobs) == 200
        assert len({j.key for j in jobs}) == 200 and len({j.id for j in jobs}) == 200
        assert sorted(j.key for j in jobs) == sorted(f"{w}-{i}" for w in "ab" for i in range(100))
        assert all(len(q.events(j.id)) == 1 for j in jobs)


def test_a_change_is_on_disk_when_the_call_returns(tmp_path):
    # the state change is committed before the robot acts on it: kill -9 right after it
    path = tmp_path / "q.db"
    code = textwrap.dedent(
        """
        import sys, time
        from navigation.daemon.queue import Queue
        q = Queue.open(sys.argv[1])
        job = q.add("someone")
        q.take(1)
        print(job.id, flush=True)
        time.sleep(600)
        """
    )
    child = subprocess.Popen(
        [sys.executable, "-c", code, str(path)], stdout=subprocess.PIPE, text=True
    )
    try:
        job = int(child.stdout.readline())
    finally:
        child.send_signal(signal.SIGKILL)
        child.wait(30)
    with Queue.open(path) as q:
        assert q.get(job).state == "running"
        assert [e.state for e in q.events(job)] == ["queued", "running"]


def test_a_queue_reopened_keeps_its_jobs_and_schema(tmp_path):
    path = tmp_path / "q.db"
    with Queue.open(path) as q:
        job = q.add("someone", key="k")
    with Queue.open(path) as q:  # already at the schema's version: no migration runs again
        assert q.get(job.id) == job and q.add("else", key="k") == job


def test_after_a_crash_during_a_trip_the_robot_needs_homing_until_confirmed(queue):
    assert queue.needs_homing() == ""
    queue.add("María Núñez")
    assert queue.recover() == [] and queue.needs_homing() == ""  # nothing was on a trip
    queue.take(1)
    queue.recover()
    assert queue.needs_homing() == "the daemon stopped during its trip"
    queue.homed()
    assert queue.needs_homing() == ""


def test_a_database_of_the_first_schema_is_migrated_with_its_jobs(tmp_path):
    path = tmp_path / "q.db"
    raw = sqlite3.connect(path)
    raw.executescript(MIGRATIONS[0])
    raw.execute(
        "INSERT INTO deliveries (recipient, state, created_at) VALUES ('someone', 'queued', 5.0)"
    )
    raw.execute("PRAGMA user_version = 1")
    raw.commit()
    raw.close()
    with Queue.open(path) as q:
        assert [(j.id, j.recipient, j.state) for j in q.deliveries()] == [(1, "someone", "queued")]
        assert q.needs_homing() == ""  # the table version 2 adds is there
        # version 4's column, with its default for the jobs from before
        assert q.get(1).requested_by == ""
        later = q.add("another", requested_by="staff:Recepción")
        assert q.get(later.id).requested_by == "staff:Recepción"
    raw = sqlite3.connect(path)
    assert raw.execute("PRAGMA user_version").fetchone()[0] == SCHEMA_VERSION
    raw.close()
