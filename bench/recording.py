"""Benchmark: what recording a run (``run.mcap``) costs the mission's control loop (issue 14).

Simulated deliveries to María Núñez (the default, door R2; seeds from ``--seed``) in real
time, ``--pairs`` pairs, each pair one run without a recording and one with it, in turn (so a
drift of the machine's load falls on both). An observer after the run's own takes
``time.perf_counter()`` at every tick and counts the frames the mission took (its looks and
its reads). Figures:

1. The control loop: the deviation of each tick's period from ``[mission] tick_s`` (0.1 s),
   pooled over the runs of each kind. Bar: p99 with the recording <= p99 without it + 1 ms.
   The runs without are the reference.
2. Frames dropped: the frames the mission took against the ``/camera/image`` messages in the
   file. Bar: 0 in every run.

Also printed: each recording's size and its messages, and the CPU the writer's thread used.

    .venv/bin/python bench/recording.py [--pairs 2] [--seed 0]

Prints the machine, its load average and the library versions; exits 1 if a bar fails. About
3 minutes with the default pairs.
"""

import argparse
import importlib.metadata
import os
import platform
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from navigation.mission.runner import MissionObserver
from navigation.record import summary
from navigation.sim.delivery import run_delivery
from navigation.sim.scenario import make_scenario
from navigation.world import default_world

TICK_S = 0.1
JITTER_SLACK_MS = 1.0
RECIPIENT = "María Núñez"


@dataclass
class Ticks(MissionObserver):
    """The tick times (perf_counter, s) and the frames the mission took."""

    times_s: list[float] = field(default_factory=list)
    frames: int = 0

    def on_tick(self, t_s, state, estimate, odom) -> None:
        self.times_s.append(time.perf_counter())

    def on_view(self, t_s, state, image, look) -> None:
        self.frames += 1

    def on_read(self, t_s, door, image, reading) -> None:
        self.frames += 1


def deviations_ms(times_s: list[float]) -> np.ndarray:
    return np.abs(np.diff(np.array(times_s)) - TICK_S) * 1000.0


def one_run(seed: int, recording: Path | None) -> tuple[Ticks, bool]:
    ticks = Ticks()
    record = run_delivery(
        make_scenario(default_world(), seed, RECIPIENT),
        realtime=True,
        recording=recording,
        observers=[ticks],
    )
    return ticks, record.success


def machine() -> str:
    import cv2

    versions = ", ".join(f"{name} {importlib.metadata.version(name)}" for name in ("mcap", "numpy"))
    versions += f", OpenCV {cv2.__version__}"
    cpu = platform.machine()
    try:
        lines = Path("/proc/cpuinfo").read_text(encoding="utf-8").splitlines()
        cpu = next(line.split(":", 1)[1].strip() for line in lines if line.startswith("model name"))
    except (OSError, StopIteration):
        pass
    return (
        f"machine: {os.cpu_count()} cores ({cpu}), load average {os.getloadavg()[0]:.2f} at "
        f"start; Python {platform.python_version()}, {versions}"
    )


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--pairs", type=int, default=2, help="runs of each kind")
    parser.add_argument("--seed", type=int, default=0, help="the first run's seed")
    args = parser.parse_args()
    print(machine())
    without, with_, dropped, sizes = [], [], [], []
    with tempfile.TemporaryDirectory(prefix="mailbot-bench-recording-") as tmp:
        for i in range(args.pairs):
            seed = args.seed + i
            ticks, ok = one_run(seed, None)
            without.append(deviations_ms(ticks.times_s))
            path = Path(tmp) / f"run-{i}.mcap"
            ticks, ok_recorded = one_run(seed, path)
            with_.append(deviations_ms(ticks.times_s))
            info = summary(path)
            images = next(c.messages for c in info.channels if c.topic == "/camera/image")
            dropped.append(ticks.frames - images)
            sizes.append((path.stat().st_size, info.messages, info.duration_s))
            print(
                f"pair {i + 1} (seed {seed}): delivered {ok} / {ok_recorded}; recording "
                f"{path.stat().st_size / 1e6:.1f} MB, {info.messages} messages over "
                f"{info.duration_s:.1f} s, frames {images} of {ticks.frames} taken"
            )
    off, on = np.concatenate(without), np.concatenate(with_)
    p99_off, p99_on = float(np.percentile(off, 99)), float(np.percentile(on, 99))
    ok_jitter = p99_on <= p99_off + JITTER_SLACK_MS
    print(
        f"control-loop period deviation, {len(on)} periods recorded vs {len(off)} not: p99 "
        f"{p99_on:.2f} ms vs {p99_off:.2f} ms (difference {p99_on - p99_off:+.2f} ms; median "
        f"{np.median(on):.2f} vs {np.median(off):.2f} ms; max {on.max():.1f} vs "
        f"{off.max():.1f} ms)  (bar difference <= {JITTER_SLACK_MS:g} ms: "
        f"{'PASS' if ok_jitter else 'FAIL'})"
    )
    ok_dropped = all(d == 0 for d in dropped)
    print(
        f"frames dropped by the recording: {', '.join(str(d) for d in dropped)} in the "
        f"{len(dropped)} recorded runs  (bar 0: {'PASS' if ok_dropped else 'FAIL'})"
    )
    print(f"load average {os.getloadavg()[0]:.2f} at the end")
    return 0 if ok_jitter and ok_dropped else 1


if __name__ == "__main__":
    sys.exit(main())
