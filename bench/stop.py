"""Benchmark: when does the STOP that holds reach the board after the caller falls silent?

A caller drives (0.2 m/s, a command every 50 ms for 0.5 s), then falls silent; the driver's
command watchdog must stop the base. The simulated board is the independent witness: it runs
in this process and stamps every command it receives; the driver and its caller run in a child
process (`--child`), on the board's pty, and report the monotonic time of their last velocity
command (CLOCK_MONOTONIC is the same clock in both processes). A try's figure is the time from
that last command to the STOP after which no velocity command reaches the board.

Three scenarios of ``--tries`` tries each:

(a) 5 % of the bytes to the board have one bit flipped (the board's fault injection);
(b) four busy-loop processes on the machine's cores (started and ended here);
(c) both.

The faults are set once the child's session has started (the session commands must reach the
board, or the base never moves). The board's thread runs at a real-time priority where the OS
allows it (as root, or with an RLIMIT_RTPRIO): a real board has a processor of its own, and a
witness that waits for a busy core stamps frames late (at ordinary priority it was seen taking
7 STOPs, written 15 ms apart, at one instant). The driver's process starts with ordinary
scheduling and gets only what the driver asks for itself. The machine's load average is
printed beside each scenario: other work on the machine adds to the busy loops. Bar (issue
11): p99 <= 0.6 s in each scenario.

    .venv/bin/python bench/stop.py [--tries 60]
"""

import argparse
import contextlib
import json
import logging
import os
import random
import subprocess
import sys
import time

import numpy as np

from mbase_driver import Faults, SimBoardConfig, SimulatedBoard
from mbase_driver.codec import RotVel, Stop, TransVel

BAR_S = 0.6
DRIVE_S = 0.5
SPEED_M_S = 0.2
BUSY_LOOPS = 4


def child(port: str, tries: int) -> int:
    """The system under test: open the base, wait for "go", then ``tries`` times drive and fall
    silent; print one JSON list of (first command, last command, its return) per try, in
    monotonic seconds."""
    from mbase_driver import BaseConfig, MBase

    logging.getLogger("mbase_driver").setLevel(logging.ERROR)  # each try logs its watchdog stop
    rng = random.Random(2)
    times = []
    with MBase.open(port, BaseConfig(open_timeout_s=10.0)) as base:
        print("ready", flush=True)
        sys.stdin.readline()  # "go": the faults are set
        for _ in range(tries):
            first = time.monotonic()
            end = first + DRIVE_S
            while True:
                last = time.monotonic()
                base.set_velocity(SPEED_M_S, 0.0)
                returned = time.monotonic()
                if last >= end:
                    break
                time.sleep(0.05)
            times.append((first, last, returned))
            # silent: the watchdog stops the base; wait for the reports to show it at rest
            deadline = time.monotonic() + 10.0
            while time.monotonic() < deadline:
                base.wait_for_report(0.2)
                w = base.wheel_speeds()
                if time.monotonic() - last > 1.0 and w.left_m_s == 0.0 and w.right_m_s == 0.0:
                    break
            time.sleep(rng.uniform(0.05, 0.25))
    print(json.dumps(times), flush=True)
    return 0


def stop_delays(received: list, times: list[tuple[float, float, float]]) -> list[float]:
    """For each try, seconds from its last command to the STOP that holds: the first STOP
    after which no velocity command other than zero arrives before the next try starts (inf if
    none held)."""
    out = []
    for i, (_, last, _) in enumerate(times):
        end = times[i + 1][0] if i + 1 < len(times) else float("inf")
        window = [r for r in received if last < r.stamp_s < end]
        held = float("inf")
        for j, r in enumerate(window):
            if isinstance(r.command, Stop):
                later = window[j + 1 :]
                if not any(
                    isinstance(c.command, TransVel | RotVel) and c.command.value != 0 for c in later
                ):
                    held = r.stamp_s - last
                    break
        out.append(held)
    return out


@contextlib.contextmanager
def witness_priority():
    """Threads started inside run at SCHED_RR priority 10 if the OS allows; the calling thread
    returns to ordinary scheduling afterwards (so the processes it starts do too). Yields
    whether it was allowed."""
    try:
        os.sched_setscheduler(0, os.SCHED_RR, os.sched_param(10))
        allowed = True
    except (AttributeError, OSError):
        allowed = False
    try:
        yield allowed
    finally:
        if allowed:
            os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))


def scenario(name: str, tries: int, flip_prob: float, busy: int) -> bool:
    load_before = os.getloadavg()[0]
    loops = [subprocess.Popen([sys.executable, "-c", "while True: pass"]) for _ in range(busy)]
    try:
        with witness_priority() as realtime:
            board = SimulatedBoard(SimBoardConfig(seed=7)).start()
        if not realtime:
            print("(the board's thread runs at ordinary priority: its stamps may be late)")
        with board:
            drv = subprocess.Popen(
                [sys.executable, __file__, "--child", board.port, "--tries", str(tries)],
                stdin=subprocess.PIPE,
                stdout=subprocess.PIPE,
                text=True,
            )
            try:
                if drv.stdout.readline().strip() != "ready":
                    raise RuntimeError("the driver's process did not start its session")
                board.set_faults(Faults(flip_prob=flip_prob, to_host=False))
                drv.stdin.write("go\n")
                drv.stdin.flush()
                times = json.loads(drv.stdout.readline())
                drv.wait(60)
            finally:
                drv.kill()
            board.set_faults(Faults())
            received = board.received()
            bad = board.bad_commands
    finally:
        for p in loops:
            p.kill()
            p.wait(10)
    delays = np.array(stop_delays(received, times))
    p50, p99 = np.percentile(delays, [50, 99])
    call_ms = max(returned - last for _, last, returned in times) * 1000
    passed = bool(p99 <= BAR_S)
    print(
        f"{name:36s}: STOP after the last command: median {p50 * 1000:5.1f} ms, "
        f"p99 {p99 * 1000:5.1f} ms, max {delays.max() * 1000:5.1f} ms over {len(delays)} "
        f"tries, {int((delays > BAR_S).sum())} over {BAR_S} s ({bad} bad frames at the board; "
        f"the longest last set_velocity call {call_ms:.1f} ms; load average before "
        f"{load_before:.1f}, after {os.getloadavg()[0]:.1f})  "
        f"(bar p99 <= {BAR_S} s: {'PASS' if passed else 'FAIL'})",
        flush=True,
    )
    return passed


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tries", type=int, default=60, help="tries per scenario")
    parser.add_argument("--child", metavar="PORT", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child:
        return child(args.child, args.tries)
    ok = True
    for name, flip, busy in (
        ("(a) 5 % of command bytes corrupted", 0.05, 0),
        (f"(b) {BUSY_LOOPS} busy loops", 0.0, BUSY_LOOPS),
        ("(c) both", 0.05, BUSY_LOOPS),
    ):
        ok &= scenario(name, args.tries, flip, busy)
    print("bar: p99 <= 0.6 s in every scenario:", "PASS" if ok else "FAIL")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
