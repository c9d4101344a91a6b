"""Benchmark: whole simulated deliveries, mission time against wall-clock time, on one core.

Each delivery runs the simulated board on a pty, the production driver, the rendered camera,
perception, OCR and the mission in virtual time (navigation.sim.delivery.run_delivery), all in
this one process pinned to one core, OpenCV and BLAS on one thread. The reference is real
time: the speed-up is mission seconds per wall-clock second.

Bar (issue 6): at least 5x faster than real time for a whole delivery including rendering.

    .venv/bin/python bench/mission.py [--runs N]
"""

import os

for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[var] = "1"

import argparse
import sys

import cv2
import numpy as np

from navigation.sim.delivery import run_delivery
from navigation.sim.scenario import make_scenario
from navigation.world import default_world


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=4, help="deliveries (default 4)")
    args = parser.parse_args()
    cv2.setNumThreads(1)
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {min(os.sched_getaffinity(0))})  # one core, every thread
    world = default_world()
    people = [p.name for p in world.people]
    speedups, mission, wall = [], 0.0, 0.0
    for i in range(args.runs):
        scenario = make_scenario(world, 100 + i, people[i % len(people)])
        record = run_delivery(scenario)
        speedups.append(record.speedup)
        mission += record.time_s
        wall += record.wall_time_s
        print(
            f"  to {scenario.recipient:18s} door {record.door_id or '-':3s}: "
            f"{record.time_s:5.1f} s of mission time in {record.wall_time_s:5.1f} s "
            f"({record.speedup:.1f}x)"
        )
    overall = mission / wall
    ok = overall >= 5
    print(
        f"whole deliveries, {args.runs} runs: {mission:.0f} s of mission time in {wall:.0f} s "
        f"of wall time: {overall:.1f}x real time (median {np.median(speedups):.1f}x; "
        f"bar >= 5x: {'PASS' if ok else 'FAIL'})"
    )
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
