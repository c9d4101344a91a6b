"""Benchmark: how long the ``mailbot`` command takes to start, against ``python -c pass``.

Runs ``python -c pass`` and each command below through the installed console script of this
interpreter's environment (``Path(sys.executable).parent / "mailbot"``), every one ``--runs``
times, interleaved (one round runs each command once, so that a load that comes and goes on the
machine falls on all of them alike). Prints the median wall time of each, its difference to
``python -c pass``, and PASS or FAIL against the bar.

Bar (issue 10): ``mailbot --help``, every ``mailbot X --help``, ``mailbot config`` and
``mailbot mission diagram`` (the commands that need no image library) within 0.25 s of
``python -c pass``. Exit code 1 when a command fails the bar (or does not exit 0).

Which modules the command imports is checked deterministically by tests/test_cli.py; this
measures the seconds.

    PYTHONPATH=. .venv/bin/python bench/cli_startup.py [--runs 15] [--bar-s 0.25]
"""

import argparse
import statistics
import subprocess
import sys
import time
from pathlib import Path

from navigation.cli.main import build_parser

BAR_S = 0.25


def commands() -> list[tuple[str, ...]]:
    """``--help``, each top-level command's ``--help``, and the two commands that run."""
    parser = build_parser()
    (groups,) = (a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return [
        ("--help",),
        *((name, "--help") for name in groups.choices),
        ("config",),
        ("mission", "diagram"),
    ]


def run_once(argv: list[str]) -> float:
    """Seconds of wall time from start to exit of ``argv``.

    Raises:
        SystemExit: the command did not exit 0 (its stderr is shown).
    """
    started = time.perf_counter()
    done = subprocess.run(argv, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, check=False)
    elapsed_s = time.perf_counter() - started
    if done.returncode != 0:
        sys.exit(f"{' '.join(argv)} exited {done.returncode}: {done.stderr.decode()}")
    return elapsed_s


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--runs", type=int, default=15, help="runs of each command (default 15)")
    ap.add_argument("--bar-s", type=float, default=BAR_S, help="allowed start-up, s over python")
    args = ap.parse_args()
    script = Path(sys.executable).parent / "mailbot"
    if not script.exists():
        sys.exit(f"{script} does not exist: install the project (pip install -e .) first")
    baseline = (sys.executable, "-c", "pass")
    runs = {baseline: [], **{(str(script), *c): [] for c in commands()}}
    for _ in range(args.runs):
        for argv, times in runs.items():
            times.append(run_once(list(argv)))
    base_s = statistics.median(runs.pop(baseline))
    print(f"python -c pass: median {1000 * base_s:.0f} ms over {args.runs} runs")
    print(f"bar: within {1000 * args.bar_s:.0f} ms of it\n")
    failed = 0
    for argv, times in runs.items():
        median_s = statistics.median(times)
        over_s = median_s - base_s
        verdict = "PASS" if over_s <= args.bar_s else "FAIL"
        failed += verdict == "FAIL"
        name = " ".join(["mailbot", *argv[1:]])
        print(f"{name:34s} median {1000 * median_s:6.0f} ms  {1000 * over_s:+6.0f} ms  {verdict}")
    print(f"\n{'FAIL' if failed else 'PASS'}: {len(runs) - failed} of {len(runs)} within the bar")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
