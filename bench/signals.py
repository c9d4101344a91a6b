"""Measurement: does a signal to `mailbot base drive` end with STOP on the wire?

A simulated board in this process is the independent witness: `mailbot base drive` runs in
another process on the board's pty; each try sends SIGINT, SIGTERM or SIGHUP either while the
base drives, or at a random moment of the command's start-up (0-0.4 s after it was started,
while it imports and opens the port). A try passes when the board never moved, or received a
STOP after the signal and stands still; the exit status (as a shell reports it) must be
128 + the signal's number either way.

Bar (issue 11): STOP on the wire before exit, 20/20 for each signal.

    .venv/bin/python bench/signals.py [--tries 20]
"""

import argparse
import random
import signal
import subprocess
import sys
import time
from collections import Counter
from pathlib import Path

from mbase_driver import SimBoardConfig, SimulatedBoard
from mbase_driver.codec import RotVel, Stop, TransVel

MAILBOT = str(Path(sys.executable).parent / "mailbot")
SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)


def one_try(sig: signal.Signals, during_start_up: bool, rng: random.Random) -> tuple[bool, int]:
    """One signal to one `base drive`; (STOP on the wire or never moved, exit code)."""
    with SimulatedBoard(SimBoardConfig()) as board:
        drive = subprocess.Popen(
            [MAILBOT, "base", "drive", "--port", board.port, "--speed", "0.2", "--for", "60"],
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
        try:
            if during_start_up:
                time.sleep(rng.uniform(0.0, 0.4))  # the stimulus: a moment of the start-up
            else:
                deadline = time.monotonic() + 30
                while not board.moving and time.monotonic() < deadline:
                    time.sleep(0.005)
            sent_at = len(board.received())
            drive.send_signal(sig)
            code = drive.wait(30)
        finally:
            drive.kill()
        moved_before = any(
            isinstance(r.command, TransVel | RotVel) and r.command.value != 0
            for r in board.received()[:sent_at]
        )
        stopped = Stop() in [r.command for r in board.received()[sent_at:]]
        deadline = time.monotonic() + 5
        while board.moving and time.monotonic() < deadline:
            time.sleep(0.005)
        ok = (stopped and not board.moving) or (not moved_before and not board.moving)
        return ok, code


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tries", type=int, default=20, help="tries per signal and phase")
    args = parser.parse_args()
    rng = random.Random(0)
    failed = False
    for phase in ("while driving", "during start-up"):
        for sig in SIGNALS:
            results = [one_try(sig, phase == "during start-up", rng) for _ in range(args.tries)]
            passed = sum(ok for ok, _ in results)
            # a shell reports a process killed by signal N as 128 + N, as the command's own
            # exit after handling it; "before the handlers" counts those that Python's
            # start-up had not yet handed to mailbot (the port was not open then)
            early = sum(code < 0 for _, code in results)
            codes = Counter(128 - code if code < 0 else code for _, code in results)
            failed |= passed < args.tries or set(codes) != {128 + sig}
            print(
                f"{phase:16s} {sig.name:8s}: STOP on the wire (or never moved) "
                f"{passed}/{args.tries}; exit status {dict(sorted(codes.items()))}, "
                f"{early} before the handlers"
            )
    print("bar: every try stops the base:", "FAIL" if failed else "PASS")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
