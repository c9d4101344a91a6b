"""Benchmark: the onboard daemon, ``mailbot serve --sim``, as a process, in real time.

Four figures, each with its bar (issue 12) and the reference it is set against:

1. Start-up: from starting the process to systemd's READY=1 (the base up, its STOP confirmed,
   the camera's first frame, perception warmed up), received on a real notification socket,
   over ``--starts`` starts; then SIGTERM when idle to its exit. Bars: READY <= 3 s, exit
   <= 2 s, the largest of the starts. Reference: the bare interpreter's start (``python -c
   pass``), whose time is in every start.
2. Deliveries: ``--deliveries`` deliveries to recipients drawn at random (seeded) from the
   map's people, queued before the daemon starts, carried out in trips of ``[daemon]
   tray_slots``. Bar: >= 95 % delivered. Reference: the same recipients delivered one by one
   by ``mailbot simulate``'s code (``run_delivery``, virtual time), same success measure.
3. Control-loop jitter while a second process hammers the queue's database in a tight loop
   (lists, a delivery's events, the robot's status, and a write transaction each round): the
   deviation of each tick's period from ``[mission] tick_s``, from the trips' tracks (ms
   resolution), pooled. Bar: p99 <= 10 ms. Reference: a bare thread sleeping ``tick_s`` on
   the same machine at the same time.
4. SIGTERM while the robot drives: the time to the process's exit (the STOP is on the wire
   before; the test suite checks that). Bar: <= 2 s.

    .venv/bin/python bench/daemon.py [--deliveries 20] [--starts 5] [--seed 0]
"""

import argparse
import json
import multiprocessing
import os
import signal
import socket
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np

from navigation.daemon.queue import Queue
from navigation.world import default_world

READY_BAR_S = 3.0
EXIT_BAR_S = 2.0
SUCCESS_BAR = 0.95
JITTER_BAR_MS = 10.0
TICK_S = 0.1
ROOT = Path(__file__).resolve().parent.parent


class Daemon:
    """``mailbot serve --sim`` with a notification socket; times measured here."""

    def __init__(self, folder: Path, name: str) -> None:
        self.folder = folder
        self.db = folder / "mailbot.db"
        self.log = folder / f"{name}.log"
        address = folder / f"{name}.notify"
        self.sock = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
        self.sock.bind(str(address))
        env = {**os.environ, "NOTIFY_SOCKET": str(address)}
        argv = [sys.executable, "-m", "navigation.cli.entry", "serve", "--sim", "--listen", "off"]
        argv += ["--db", str(self.db), "--runs", str(folder / "trips")]
        self.t0 = time.monotonic()
        with self.log.open("wb") as out:
            self.proc = subprocess.Popen(argv, stdout=out, stderr=subprocess.STDOUT, env=env)

    def ready_s(self, timeout_s: float = 60.0) -> float:
        self.sock.settimeout(timeout_s)
        while True:
            if b"READY=1" in self.sock.recv(4096).split(b"\n"):
                return time.monotonic() - self.t0

    def terminate_s(self) -> float:
        t = time.monotonic()
        self.proc.send_signal(signal.SIGTERM)
        code = self.proc.wait(30)
        self.sock.close()
        if code != 0:
            raise SystemExit(f"the daemon exited {code} on SIGTERM; see {self.log}")
        return time.monotonic() - t

    def text(self) -> str:
        return self.log.read_text(encoding="utf-8", errors="replace")


def bare_start_s() -> float:
    t = time.monotonic()
    subprocess.run([sys.executable, "-c", "pass"], check=True)
    return time.monotonic() - t


def start_up(starts: int) -> tuple[list[float], list[float]]:
    ready, exits = [], []
    for i in range(starts):
        with tempfile.TemporaryDirectory(prefix="mailbot-bench-") as folder:
            daemon = Daemon(Path(folder), f"start{i}")
            ready.append(daemon.ready_s())
            exits.append(daemon.terminate_s())
    return ready, exits


def hammer(db: str, stop: multiprocessing.Event, counts: multiprocessing.Value) -> None:
    """The queue's database in a tight loop, as many `mailbot queue` commands would use it."""
    with Queue.open(db) as queue:
        while not stop.is_set():
            jobs = queue.deliveries()
            if jobs:
                queue.events(jobs[len(jobs) // 2].id)
            queue.status()
            queue.needs_homing()
            with queue.transaction():  # a write transaction: the lock the daemon's writes take
                pass
            with counts.get_lock():
                counts.value += 1


def sleeper_jitter_ms(stop: threading.Event, out: list[float]) -> None:
    """The reference: a thread that does nothing but keep a ``TICK_S`` schedule."""
    last = time.monotonic()
    next_tick = last
    while not stop.is_set():
        next_tick += TICK_S
        time.sleep(max(0.0, next_tick - time.monotonic()))
        now = time.monotonic()
        out.append(abs(now - last - TICK_S) * 1000.0)
        last = now


def deliveries(n: int, seed: int) -> dict:
    world = default_world()
    rng = np.random.default_rng(seed)
    names = [world.people[int(i)].name for i in rng.integers(len(world.people), size=n)]
    with tempfile.TemporaryDirectory(prefix="mailbot-bench-") as tmp:
        folder = Path(tmp)
        db = folder / "mailbot.db"
        with Queue.open(db, world.people) as queue:
            ids = [queue.add(name).id for name in names]
        stop = multiprocessing.Event()
        counts = multiprocessing.Value("q", 0)
        worker = multiprocessing.Process(target=hammer, args=(str(db), stop, counts))
        worker.start()
        floor: list[float] = []
        stop_floor = threading.Event()
        sleeper = threading.Thread(target=sleeper_jitter_ms, args=(stop_floor, floor))
        sleeper.start()
        daemon = Daemon(folder, "deliveries")
        daemon.ready_s()
        t0 = time.monotonic()
        deadline = t0 + 200.0 * n
        while time.monotonic() < deadline:
            with Queue.open(db) as queue:
                states = [queue.get(i).state for i in ids]
                idle = (queue.status() or ("",))[0] == "idle"
            if idle and all(s not in ("queued", "running") for s in states):
                break  # the last trip is home
            time.sleep(1.0)
        wall_s = time.monotonic() - t0
        stop.set()
        worker.join(10)
        stop_floor.set()
        sleeper.join(5)
        daemon.terminate_s()
        ops = counts.value
        jitter = []
        trips = []
        for path in sorted((folder / "trips").glob("*/summary.json")):
            summary = json.loads(path.read_text(encoding="utf-8"))
            t = np.array([p["t_s"] for p in summary["track"]])
            jitter += list(np.abs(np.diff(t) - TICK_S) * 1000.0)
            trips.append(summary["trip"]["control_loop"])
        with Queue.open(db) as queue:
            final = [queue.get(i) for i in ids]
    return {
        "names": names,
        "delivered": sum(j.state == "delivered" for j in final),
        "failures": [
            f"#{j.id} {j.recipient}: {j.state} {j.reason}" for j in final if j.state != "delivered"
        ],
        "wall_s": wall_s,
        "trips": trips,
        "jitter_ms": jitter,
        "floor_ms": floor,
        "hammer_ops_s": ops / wall_s if wall_s else 0.0,
    }


def reference_successes(names: list[str], seed: int) -> int:
    from navigation.sim.delivery import run_delivery
    from navigation.sim.scenario import make_scenario

    world = default_world()
    ok = 0
    for i, name in enumerate(names):
        record = run_delivery(make_scenario(world, seed + i, name))
        ok += record.success
    return ok


def sigterm_while_driving_s() -> float:
    with tempfile.TemporaryDirectory(prefix="mailbot-bench-") as tmp:
        folder = Path(tmp)
        with Queue.open(folder / "mailbot.db", default_world().people) as queue:
            queue.add("Sofía Peña")
        daemon = Daemon(folder, "sigterm")
        daemon.ready_s()
        deadline = time.monotonic() + 60
        while "CENTRING -> CRUISING" not in daemon.text():
            if time.monotonic() > deadline:
                raise SystemExit(f"the robot never drove; see {daemon.log}")
            time.sleep(0.05)
        time.sleep(1.0)  # well into the cruise
        return daemon.terminate_s()


def verdict(ok: bool) -> str:
    return "PASS" if ok else "FAIL"


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--deliveries", type=int, default=20)
    parser.add_argument("--starts", type=int, default=5)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    print(f"machine: {os.cpu_count()} cores, load average {os.getloadavg()[0]:.2f} at start")
    failed = False

    bare = min(bare_start_s() for _ in range(3))
    ready, exits = start_up(args.starts)
    ok = max(ready) <= READY_BAR_S
    failed |= not ok
    print(
        f"start to READY=1 over {args.starts} starts: median {np.median(ready):.2f} s, max "
        f"{max(ready):.2f} s (bare interpreter {bare:.3f} s, ratio {np.median(ready) / bare:.0f}x)"
        f"  (bar max <= {READY_BAR_S:g} s: {verdict(ok)})"
    )
    ok = max(exits) <= EXIT_BAR_S
    failed |= not ok
    print(
        f"SIGTERM when idle to exit: median {np.median(exits):.2f} s, max {max(exits):.2f} s"
        f"  (bar max <= {EXIT_BAR_S:g} s: {verdict(ok)})"
    )
    term = sigterm_while_driving_s()
    ok = term <= EXIT_BAR_S
    failed |= not ok
    print(f"SIGTERM while driving to exit: {term:.2f} s  (bar <= {EXIT_BAR_S:g} s: {verdict(ok)})")

    run = deliveries(args.deliveries, args.seed)
    n = args.deliveries
    rate = run["delivered"] / n
    ok = rate >= SUCCESS_BAR
    failed |= not ok
    ref = reference_successes(run["names"], args.seed)
    print(
        f"serve --sim: {run['delivered']}/{n} queued deliveries delivered ({100 * rate:.0f} %) "
        f"in {len(run['trips'])} trips, {run['wall_s']:.0f} s; mailbot simulate on the same "
        f"recipients: {ref}/{n}  (bar >= {100 * SUCCESS_BAR:.0f} %: {verdict(ok)})"
    )
    for line in run["failures"]:
        print(f"  not delivered: {line}")
    jitter, floor = np.array(run["jitter_ms"]), np.array(run["floor_ms"])
    p99, floor_p99 = float(np.percentile(jitter, 99)), float(np.percentile(floor, 99))
    ok = p99 <= JITTER_BAR_MS
    failed |= not ok
    print(
        f"control-loop period deviation over {len(jitter)} ticks while the queue was hammered "
        f"({run['hammer_ops_s']:.0f} rounds/s): median {np.median(jitter):.1f} ms, p99 "
        f"{p99:.1f} ms, max {jitter.max():.1f} ms; a bare sleeping thread: p99 {floor_p99:.1f} ms"
        f" (ratio {p99 / max(floor_p99, 0.1):.1f}x)  (bar p99 <= {JITTER_BAR_MS:g} ms: "
        f"{verdict(ok)})"
    )
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
