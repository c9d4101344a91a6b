"""Benchmark: ``mailbot replay`` of a recorded delivery, on one core.

Records the default simulated delivery (``mailbot simulate``'s: seed 0, to María Núñez,
tesseract) into ``run.mcap`` as ``mailbot simulate`` does (``--frames png``, the default,
lossless, or ``jpeg``), then times ``mailbot replay run.mcap --workers 1`` as a process (start-up,
reading the recording, every look's view and measurement and every read's plate and OCR, the
report on stdout). Everything runs pinned to one core, OpenCV, BLAS and OpenMP on one thread:
the recording too, because OpenCV's Canny gives a pixel or two of another edge map on another
number of threads, and the replay is exact only on the same (``docs/replay.md``).

Bar (issue 14): the replay of a 40 s delivery in at most 10 s on one core. The delivery's own
length is scaled to 40 s of mission time (its start-up scaled too, so the figure errs long).

    .venv/bin/python bench/replay.py [--runs N] [--frames jpeg|png]
"""

import os

for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "OMP_THREAD_LIMIT"):
    os.environ[var] = "1"

import argparse
import json
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import cv2

from navigation.cli.simulate import DEFAULT_RECIPIENT
from navigation.sim.delivery import run_delivery
from navigation.sim.scenario import make_scenario
from navigation.world import default_world

ROOT = Path(__file__).resolve().parents[1]
MISSION_S = 40.0
BAR_S = 10.0


def record(path: Path, frames: str) -> float:
    """Record the default delivery into ``path`` (as ``mailbot simulate`` does); its mission
    time, s."""
    scenario = make_scenario(default_world(), 0, DEFAULT_RECIPIENT)
    result = run_delivery(
        scenario, engine="tesseract", recording=path, record_options={"frames": frames}
    )
    print(
        f"recorded the default delivery (to {scenario.recipient}, seed 0): "
        f"{'delivered' if result.success else 'not delivered'}, {result.time_s:.1f} s of "
        f"mission time, {path.stat().st_size / 1e6:.1f} MB ({frames} frames)"
    )
    return result.time_s


def replay_once(path: Path) -> tuple[float, float, dict]:
    """One ``mailbot replay`` (on this process's core): wall seconds, CPU seconds, its JSON."""
    paths = [str(ROOT), *filter(None, [os.environ.get("PYTHONPATH")])]
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(paths)}  # this checkout's mailbot
    argv = [sys.executable, "-m", "navigation.cli.entry", "replay", str(path), "--workers", "1"]
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    done = subprocess.run(
        [*argv, "--json"],
        env=env,
        capture_output=True,
        text=True,
        check=False,
    )
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu_s = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    if done.returncode not in (0, 3):
        sys.exit(f"mailbot replay failed ({done.returncode}): {done.stderr.strip()}")
    return wall, cpu_s, json.loads(done.stdout)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=3, help="replays timed (default 3)")
    parser.add_argument(
        "--frames",
        choices=("jpeg", "png"),
        default="png",
        help="how the frames are recorded (default png, [record] frames's default)",
    )
    args = parser.parse_args()
    cores = sorted(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else [0]
    load = ", ".join(f"{x:.2f}" for x in os.getloadavg())
    print(f"machine: {os.cpu_count()} CPUs ({len(cores)} usable), load average {load}")
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {cores[0]})  # one core, every thread, the replay's too
    cv2.setNumThreads(1)
    with tempfile.TemporaryDirectory(prefix="mailbot-bench-replay-") as tmp:
        path = Path(tmp) / "run.mcap"
        mission_s = record(path, args.frames)
        walls, cpus = [], []
        for _ in range(args.runs):
            wall, cpu_s, result = replay_once(path)
            walls.append(wall)
            cpus.append(cpu_s)
    s = result["summary"]
    print(
        f"replayed {s['look']['compared']} looks and {s['read']['compared']} reads of "
        f"{result['frames']} frames: {s['all']['agree']}/{s['all']['compared']} agree "
        f"(frames {'PNG' if result['frames_lossless'] else 'JPEG: compression differences'})"
    )
    wall = statistics.median(walls)
    scaled = wall * MISSION_S / mission_s
    ok = scaled <= BAR_S
    print(
        f"mailbot replay --workers 1 on one core: {wall:.2f} s wall (median of {args.runs}; "
        f"{statistics.median(cpus):.2f} s CPU) for {mission_s:.1f} s of mission; "
        f"{scaled:.2f} s per {MISSION_S:.0f} s delivery (bar <= {BAR_S:.0f} s: "
        f"{'PASS' if ok else 'FAIL'})"
    )
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
