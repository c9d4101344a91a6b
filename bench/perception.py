"""Benchmark: perception per 640 x 480 frame, and reading a plate in-process vs pytesseract.

1. Lines, corners and plate candidates together: vision.positioning.corridor_view (Canny,
   Hough, door edges, verdict, estimates) plus vision.plate.detect_plate (Harris corners,
   rectangle hypotheses) on rendered corridor and doorplate views; median and p90 per frame.
2. A plate read: OCR of a rectified plate crop with Tesseract in-process (tesserocr), and, in
   the same run, the reference pytesseract (a process per read); median per read and ratio.

Bars (issue 5): lines, corners and plate candidates <= 15 ms median per frame; a plate read
<= 30 ms in-process.

    .venv/bin/python bench/perception.py [--frames N]
"""

import os

for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[var] = "1"

import argparse
import math
import sys
import time

import cv2
import numpy as np

from navigation.sim.render import Renderer, pose_facing
from navigation.world import default_world
from vision.ocr import PytesseractEngine, TesserocrEngine
from vision.plate import detect_plate, rectify_plate
from vision.positioning import corridor_view


def timed(fn, *args) -> float:
    t0 = time.perf_counter()
    fn(*args)
    return (time.perf_counter() - t0) * 1000


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=60)
    args = parser.parse_args()
    cv2.setNumThreads(1)
    world = default_world()
    renderer = Renderer(world)
    rng = np.random.default_rng(0)
    doors = [d for d in world.doors if d.plate]
    frames = []
    for i in range(args.frames):
        if i % 2:
            pose = (
                float(rng.uniform(0.5, 4.5)),
                float(rng.uniform(-0.3, 0.3)),
                math.radians(rng.uniform(-15, 15)),
            )
        else:
            x, y, yaw = pose_facing(world, doors[i % len(doors)], float(rng.uniform(1.3, 1.9)))
            pose = (x, y, yaw + math.radians(rng.uniform(-20, 20)))
        frames.append(renderer.render(pose, np.random.default_rng(i)))
    for f in frames[:3]:
        corridor_view(f.image)
        detect_plate(f.image)
    per_frame = []
    for f in frames:
        t0 = time.perf_counter()
        corridor_view(f.image)
        detect_plate(f.image)
        per_frame.append((time.perf_counter() - t0) * 1000)
    med, p90 = np.percentile(per_frame, [50, 90])
    ok = med <= 15
    print(
        f"lines + corners + plate candidates, {len(frames)} frames: median {med:.1f} ms, "
        f"p90 {p90:.1f} ms  (bar median <= 15 ms: {'PASS' if ok else 'FAIL'})"
    )

    crops = []
    for f in frames[::2]:
        plate = next((p for p in f.truth.plates if p.visible), None)
        if plate is not None:
            crops.append(rectify_plate(f.image, np.array(plate.corners_px), (300, 120)))
    with TesserocrEngine() as fast:
        for c in crops[:2]:
            fast.read(c)
        t_fast = [timed(fast.read, c) for c in crops]
    slow = PytesseractEngine()
    t_slow = [timed(slow.read, c) for c in crops[:10]]
    f_med, s_med = float(np.median(t_fast)), float(np.median(t_slow))
    ok_read = f_med <= 30
    ok &= ok_read
    print(
        f"plate read ({len(crops)} crops of 300 x 120): tesserocr in-process median "
        f"{f_med:.1f} ms (bar <= 30 ms: {'PASS' if ok_read else 'FAIL'}); pytesseract "
        f"{s_med:.1f} ms ({s_med / f_med:.1f}x slower)"
    )
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
