"""Benchmark: frames per second of the simulated corridor camera, on one core.

Renders 640 x 480 frames of the default corridor from poses along the centre line and in front
of doors, with noise, and with glare and motion blur; OpenCV and the BLAS are held to one
thread. For scale it also times, in the same run, OpenCV's own cost of the one remap that each
frame needs (the floor of this design).

Bar (issue 4): at least 20 frames per second at 640 x 480 on one core.

    .venv/bin/python bench/render.py [--frames N]
"""

import os

for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[var] = "1"

import argparse
import sys
import time

import cv2
import numpy as np

from navigation.sim.render import Renderer, RenderOptions, pose_facing
from navigation.world import default_world


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=100)
    args = parser.parse_args()
    cv2.setNumThreads(1)
    world = default_world()
    t0 = time.perf_counter()
    renderer = Renderer(world)
    renderer.render(world.home)
    setup_s = time.perf_counter() - t0
    rng = np.random.default_rng(0)
    poses = [
        (0.6 + 4.8 * i / args.frames, rng.uniform(-0.3, 0.3), rng.uniform(-0.25, 0.25))
        for i in range(args.frames)
    ]
    doors = [d for d in world.doors if d.plate]
    ok = True
    for label, opts, pose_list in (
        ("corridor, noise", RenderOptions(), poses),
        (
            "at doors, glare + motion blur",
            RenderOptions(glare="all", motion_blur_px=7),
            [pose_facing(world, doors[i % len(doors)], 1.3) for i in range(args.frames)],
        ),
    ):
        t0 = time.perf_counter()
        for i, pose in enumerate(pose_list):
            renderer.render(pose, np.random.default_rng(i), opts)
        fps = len(pose_list) / (time.perf_counter() - t0)
        passed = fps >= 20
        ok &= passed
        print(
            f"{label:32s}: {fps:6.1f} frames/s  (bar >= 20: {'PASS' if passed else 'FAIL'}, "
            f"{fps / 20:4.2f}x)"
        )
    mx = np.random.default_rng(1).uniform(0, 600, (480, 640)).astype(np.float32)
    src = renderer._atlas.image
    t0 = time.perf_counter()
    for _ in range(50):
        cv2.remap(src, mx, mx, cv2.INTER_LINEAR)
    remap_ms = (time.perf_counter() - t0) / 50 * 1000
    print(
        f"reference: one cv2.remap of the texture atlas takes {remap_ms:.1f} ms; "
        f"set-up of the renderer {setup_s:.2f} s"
    )
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
