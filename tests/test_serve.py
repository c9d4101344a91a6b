"""``mailbot serve --sim`` as users run it: a real process with the simulated board on a pty, the
rendered camera, real SQLite, ``mailbot queue`` processes, systemd's notification socket, and
signals. Real time: the trips take what they take; every wait is for an event, with a bound.
"""

import json
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import cv2
import numpy as np
import pytest
from waiting import wait_until

from mbase_driver import Pose2D, SimulatedBoard
from mbase_driver.capture import TO_BOARD, replay
from mbase_driver.codec import Stop
from navigation.daemon.queue import Queue
from navigation.record import read_recording
from navigation.sim.render import Renderer
from navigation.world import default_world

TRIP_S = 240.0  # bound on a trip of the thesis corridor in real time (about 70 s)


def mailbot(*args: str, env: dict | None = None) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "navigation.cli.entry", *args],
        capture_output=True,
        text=True,
        timeout=60,
        env=env,
    )


class Daemon:
    """A ``mailbot serve --sim`` process, its notification socket, log and capture."""

    def __init__(
        self, tmp: Path, name: str, *extra: str, sim: bool = True, config: str = ""
    ) -> None:
        self.tmp = tmp
        self.db = tmp / "mailbot.db"
        self.runs = tmp / "trips"
        self.capture = tmp / f"{name}.mbcap"
        self.log = tmp / f"{name}.log"
        config_text, config = config, tmp / f"{name}.toml"
        config.write_text(f'[base]\ncapture = "{self.capture}"\n{config_text}', encoding="utf-8")
        self.sock = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
        self.sock.bind(str(tmp / f"{name}.notify"))
        # systemd's WatchdogSec=2: the daemon must say WATCHDOG=1 at least every 0.5 s
        env = {
            **os.environ,
            "NOTIFY_SOCKET": str(tmp / f"{name}.notify"),
            "WATCHDOG_USEC": "2000000",
        }
        args = ["--config", str(config), "serve", *(["--sim"] if sim else []), "--db", str(self.db)]
        args += ["--runs", str(self.runs), "--listen", "127.0.0.1:0", *extra]
        with self.log.open("wb") as out:
            self.proc = subprocess.Popen(
                [sys.executable, "-m", "navigation.cli.entry", *args],
                stdout=out,
                stderr=subprocess.STDOUT,
                env=env,
            )

    def messages(self, timeout_s: float) -> list[str]:
        """The next datagram to the notification socket, split into its lines."""
        self.sock.settimeout(timeout_s)
        return self.sock.recv(4096).decode().splitlines()

    def ready(self, timeout_s: float = 60.0) -> list[str]:
        """Wait for READY=1 (the process must not end first)."""
        while True:
            try:
                lines = self.messages(timeout_s)
            except TimeoutError:
                pytest.fail(f"no READY=1 within {timeout_s} s; log:\n{self.text()}")
            if "READY=1" in lines:
                return lines

    def drain(self) -> None:
        """Forget the messages sent so far."""
        self.sock.setblocking(False)
        try:
            while True:
                self.sock.recv(4096)
        except BlockingIOError:
            pass
        finally:
            self.sock.setblocking(True)

    def watchdog_within(self, timeout_s: float) -> bool:
        """Whether a WATCHDOG=1 comes within ``timeout_s`` (other messages are skipped)."""
        deadline = time.monotonic() + timeout_s
        while (left := deadline - time.monotonic()) > 0:
            try:
                if "WATCHDOG=1" in self.messages(left):
                    return True
            except TimeoutError:
                return False
        return False

    def text(self) -> str:
        return self.log.read_text(encoding="utf-8", errors="replace")

    def stop(self, sig: int = signal.SIGTERM, timeout_s: float = 20.0) -> int:
        self.proc.send_signal(sig)
        try:
            return self.proc.wait(timeout_s)
        finally:
            self.sock.close()

    def kill(self) -> None:
        if self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait(10)
        self.sock.close()


@pytest.fixture
def daemons(tmp_path):
    started: list[Daemon] = []

    def start(name: str, *extra: str, **options) -> Daemon:
        daemon = Daemon(tmp_path, name, *extra, **options)
        started.append(daemon)
        return daemon

    yield start
    for daemon in started:
        daemon.kill()


def add(db: Path, name: str) -> int:
    done = mailbot("queue", "add", name, "--db", str(db), "--json")
    assert done.returncode == 0, done.stderr
    return json.loads(done.stdout)["id"]


def jobs(db: Path) -> dict[int, object]:
    with Queue.open(db) as queue:
        return {job.id: job for job in queue.deliveries()}


def states(db: Path, job: int) -> list[str]:
    with Queue.open(db) as queue:
        return [event.state for event in queue.events(job)]


def commands_to_board(capture: Path) -> list[str]:
    lines, _ = replay(capture)
    return [line.text for line in lines if line.direction == TO_BOARD.decode()]


def test_three_deliveries_are_one_trip_in_corridor_order_each_confirmed(daemons, tmp_path):
    # queued before the daemon starts (the queue needs no daemon), out of corridor order
    db = tmp_path / "mailbot.db"
    ids = [add(db, name) for name in ("Iñigo Ibáñez", "Álvaro Muñoz", "María Núñez")]
    daemon = daemons("serve")
    daemon.ready()
    wait_until(
        lambda: all(j.state not in ("queued", "running") for j in jobs(daemon.db).values()),
        TRIP_S,
        what="the three deliveries ended",
    )
    got = jobs(daemon.db)
    assert [got[i].state for i in ids] == ["delivered"] * 3, daemon.text()
    assert [got[i].door for i in ids] == ["L4", "L2", "R2"]
    assert len({got[i].run for i in ids}) == 1  # one trip
    assert all(got[i].attempts == 1 for i in ids)
    for i in ids:
        assert states(daemon.db, i) == ["queued", "running", "delivered"]
    # corridor order: the handovers came L2, R2, then L4
    with Queue.open(daemon.db) as queue:
        delivered_at = {i: queue.events(i)[-1].at for i in ids}
    assert delivered_at[ids[1]] < delivered_at[ids[2]] < delivered_at[ids[0]]
    run = Path(got[ids[0]].run)
    wait_until(lambda: (run / "summary.json").exists(), 60, what="the trip's run folder")
    summary = json.loads((run / "summary.json").read_text(encoding="utf-8"))
    assert [h["door"] for h in summary["handovers"]] == ["L2", "R2", "L4"]
    assert all(h["taken"] for h in summary["handovers"])
    assert summary["trip"]["announcements"] == [
        "Correo para Álvaro Muñoz",
        "Correo para María Núñez",
        "Correo para Iñigo Ibáñez",
    ]
    assert summary["transitions"][-1]["target"] == "DONE"  # back home
    assert (run / "trajectory.png").exists() and (run / "timeline.png").exists()
    # the trip's recording, moved into its folder: whole, with the handovers and the truth
    recorded = read_recording(run / "run.mcap")
    assert recorded.complete and recorded.frames
    handed = [e.data for e in recorded.events if e.kind == "handover"]
    assert [h["door"] for h in handed] == ["L2", "R2", "L4"]
    assert recorded.poses["/truth"] and recorded.serial
    assert not list(daemon.runs.glob("*.run.mcap"))  # nothing left beside the folders
    assert daemon.stop() == 0


def test_kill_9_in_the_middle_of_a_trip_then_restart_retries_it_once(daemons):
    first = daemons("first")
    first.ready()
    job = add(first.db, "María Núñez")
    wait_until(lambda: "CENTRING -> CRUISING" in first.text(), 60, what="the robot on its way")
    wait_until(lambda: list(first.runs.glob("*.run.mcap")), 30, what="the trip's recording")
    (staged,) = first.runs.glob("*.run.mcap")
    # a few frames into the file's chunks (each 256 KiB before compression)
    wait_until(lambda: staged.stat().st_size > 200_000, 60, what="the recording's first chunks")
    first.proc.send_signal(signal.SIGKILL)
    first.proc.wait(10)
    assert jobs(first.db)[job].state == "running"  # as the crash left it
    cut = read_recording(staged)  # the killed trip's recording, readable to its last chunk
    assert not cut.complete and cut.frames and cut.poses["/estimate"]
    second = daemons("second")
    second.ready()
    wait_until(
        lambda: jobs(second.db)[job].state not in ("queued", "running"), TRIP_S, what="the retry"
    )
    assert len(jobs(second.db)) == 1  # nothing lost, nothing doubled
    got = jobs(second.db)[job]
    assert (got.state, got.door, got.attempts) == ("delivered", "R2", 2), second.text()
    assert states(second.db, job) == [
        "queued",
        "running",
        "interrupted",
        "queued",
        "running",
        "delivered",
    ]
    # the restarted session's first words to the board include STOP, before any motion
    sent = commands_to_board(second.capture)
    first_motion = next(i for i, t in enumerate(sent) if t.startswith("TransVel") and "0)" not in t)
    assert any(t.startswith("Stop") for t in sent[:first_motion])
    assert second.stop() == 0


def test_sigterm_while_driving_stops_the_base_and_puts_the_job_back(daemons):
    daemon = daemons("term")
    daemon.ready()
    job = add(daemon.db, "Álvaro Muñoz")
    wait_until(lambda: "IDLE -> CENTRING" in daemon.text(), 60, what="the trip started")
    daemon.drain()  # the waiting loop's; from now on the main thread only waits for the trip
    assert daemon.watchdog_within(10.0)  # from the trip's control loop
    assert daemon.stop(signal.SIGTERM) == 0, daemon.text()
    sent = commands_to_board(daemon.capture)
    last_motion = max(i for i, t in enumerate(sent) if t.startswith(("TransVel", "RotVel")))
    assert any(t.startswith("Stop") for t in sent[last_motion:])
    assert states(daemon.db, job) == ["queued", "running", "interrupted", "queued"]
    assert "Traceback" not in daemon.text()
    # the trip cut short left its summary (no figures: a stop must be quick)
    (trip,) = daemon.runs.iterdir()
    summary = json.loads((trip / "summary.json").read_text(encoding="utf-8"))
    assert summary["transitions"][-1]["target"] == "CANCELLED"
    assert summary["trip"]["deliveries"][0]["state"] == "queued"
    assert not (trip / "trajectory.png").exists()
    assert read_recording(trip / "run.mcap").complete  # closed before the folder was written


@pytest.mark.parametrize(
    ("args", "words"),
    [
        (["--sim", "--port", "/dev/ttyS0"], "--sim and --port"),
        (["--camera", "sim"], "--camera sim renders from the simulated base: add --sim"),
        (["--absent", "Ana"], "--absent is for the simulated people: add --sim"),
        (["--sim", "--listen", "8080"], "--listen '8080': give HOST:PORT"),
        (["--sim", "--listen", "off", "--tls-cert", "c.pem"], "with --listen off"),
        (["--sim", "--tls-cert", "c.pem"], "--tls-cert without --tls-key"),
        (["--sim", "--tls-cert", "c.pem", "--tls-key", "k.pem"], "--tls-cert c.pem: no such file"),
    ],
)
def test_serve_refuses_options_that_do_not_go_together(tmp_path, args, words):
    done = mailbot("serve", "--db", str(tmp_path / "q.db"), *args)
    assert done.returncode == 1, done.stderr
    assert words in done.stderr and "Traceback" not in done.stderr
    assert not (tmp_path / "q.db").exists()  # refused before anything was opened


@pytest.mark.parametrize(
    ("args", "words"),
    [
        (["--camera", "/dev/video9"], "/dev/video9"),
        (["--db", "/proc/no-such-dir/mailbot.db"], "/proc/no-such-dir/mailbot.db"),
    ],
)
def test_a_bad_camera_or_database_is_one_error_line(tmp_path, args, words):
    done = mailbot("serve", "--sim", "--db", str(tmp_path / "q.db"), "--runs", str(tmp_path), *args)
    assert done.returncode == 1
    assert done.stderr.count("\n") == 1 and done.stderr.startswith("error: ")
    assert words in done.stderr and "Traceback" not in done.stderr


def test_deliveries_for_people_not_in_the_map_refuse_the_start(tmp_path):
    db = tmp_path / "q.db"
    with Queue.open(db, default_world().people) as queue:
        queue.add("María Núñez")
    other = tmp_path / "other.toml"
    text = (Path(__file__).parent.parent / "navigation/data/corridor.toml").read_text("utf-8")
    other.write_text(text.replace("María Núñez", "Marta Núñez"), encoding="utf-8")
    done = mailbot("serve", "--sim", "--db", str(db), "--map", str(other), "--runs", str(tmp_path))
    assert done.returncode == 1
    assert done.stderr.startswith("error: deliveries #1 (María Núñez) are for people not in")
    assert done.stderr.count("\n") == 1


def robot_status(db: Path) -> str:
    with Queue.open(db) as queue:
        status = queue.status()
    return "" if status is None else status[0]


def test_a_low_battery_keeps_the_trip_waiting_and_says_why(daemons, tmp_path):
    db = tmp_path / "mailbot.db"
    job = add(db, "María Núñez")
    daemon = daemons("low", "--log-json", config="[sim_board]\nbattery_full_v = 11.2\n")
    daemon.ready()
    wait_until(lambda: "battery" in robot_status(db), 30, what="the waiting status")
    assert daemon.watchdog_within(10.0)  # from the waiting loop
    assert robot_status(db) == (
        "waiting: battery 11.20 V, below [daemon] min_battery_v = 11.5 V: charge it"
    )
    listed = mailbot("queue", "list", "--db", str(db))
    assert listed.stdout.startswith("robot: waiting: battery 11.20 V")
    assert jobs(db)[job].state == "queued"
    assert daemon.stop() == 0
    # --log-json: every line of its log one JSON object
    logged = [json.loads(line) for line in daemon.text().splitlines()]
    waiting = [e for e in logged if e["message"].startswith("waiting: battery")]
    assert waiting and waiting[0]["level"] == "INFO"
    assert waiting[0]["logger"] == "navigation.daemon.service"


@pytest.fixture
def corridor_folder(tmp_path):
    """A folder of frames of the thesis corridor, as a recorded drive would leave."""
    folder = tmp_path / "frames"
    folder.mkdir()
    renderer, rng = Renderer(default_world(), seed=1), np.random.default_rng(1)
    for i, x in enumerate((0.6, 0.8, 1.0)):
        image = renderer.render((x, 0.0, 0.0), rng).image
        cv2.imwrite(str(folder / f"{i:03d}.png"), image)
    return folder


def test_on_a_serial_port_a_crash_leaves_the_robot_waiting_to_be_homed(
    daemons, tmp_path, corridor_folder
):
    # the robot's path: a serial port (the simulated board on a pty, in this process) and a
    # camera that is not the renderer (recorded frames)
    db = tmp_path / "mailbot.db"
    job = add(db, "María Núñez")
    with Queue.open(db) as queue:
        queue.take(1)  # a trip that a crash cut short: the job is left running
    home = default_world().home
    with SimulatedBoard(start_pose=Pose2D(*home)) as board:
        daemon = daemons("robot", "--port", board.port, "--camera", str(corridor_folder), sim=False)
        daemon.ready()
        wait_until(lambda: "homed" in robot_status(db), 30, what="the homing status")
        assert robot_status(db).startswith("waiting: the robot must be put at home")
        assert states(db, job) == ["queued", "running", "interrupted", "queued"]
        assert any(isinstance(c.command, Stop) for c in board.received())  # STOP at start-up
        homed = mailbot("robot", "homed", "--db", str(db))
        assert homed.returncode == 0, homed.stderr
        wait_until(lambda: jobs(db)[job].state == "running", 30, what="the trip after homing")
        stops_before = sum(isinstance(c.command, Stop) for c in board.received())
        assert daemon.stop() == 0, daemon.text()
        assert sum(isinstance(c.command, Stop) for c in board.received()) > stops_before
    assert jobs(db)[job].state in ("queued", "failed")  # put back (or failed: its 2nd trip)


_ADDER = """
import sys
from navigation.daemon.queue import Queue
from navigation.record import read_recording
from navigation.world import default_world
people = default_world().people
with Queue.open(sys.argv[1], people) as queue:
    for i in range(int(sys.argv[3])):
        queue.add(people[i % len(people)].name, sender=sys.argv[2], key=f"{sys.argv[2]}-{i}")
"""


def test_two_processes_racing_100_adds_each_against_a_running_daemon(daemons):
    daemon = daemons("race")
    daemon.ready()
    adders = [
        subprocess.Popen(
            [sys.executable, "-c", _ADDER, str(daemon.db), who, "100"], stderr=subprocess.PIPE
        )
        for who in ("a", "b")
    ]
    for adder in adders:
        _, err = adder.communicate(timeout=120)
        assert adder.returncode == 0, err.decode()
    got = jobs(daemon.db)
    assert len(got) == 200 and len({job.key for job in got.values()}) == 200
    # meanwhile the daemon took deliveries on a trip, and is still at it
    wait_until(lambda: any(j.state == "running" for j in jobs(daemon.db).values()), 30)
    assert daemon.proc.poll() is None
    assert daemon.stop() == 0
    assert "locked" not in daemon.text() and "Traceback" not in daemon.text()
