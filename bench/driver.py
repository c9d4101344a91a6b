"""Benchmark: frame decoder throughput, and command latency from set_velocity to the board.

1. Decoder: frames per second of mbase_driver.codec.FrameDecoder on a stream of motor and IR
   reports fed in 4 KiB chunks, clean and with 1 % of the bytes corrupted; against, in the same
   run, a byte-at-a-time state machine of the kind the vendor's driver uses (the reference).
2. Latency: from MBase.set_velocity() to the arrival of the last byte of the command at the
   simulated board over a real pty (median and p99), for a changed speed and turn rate (two
   frames, which the 15 ms pacing must separate) and for a changed speed only (one frame).

Bars (issue 3): at least 50,000 frames/s decoded; p99 latency below 15 ms + 2 ms.

    .venv/bin/python bench/driver.py [--commands N]
"""

import argparse
import random
import sys
import time

import numpy as np

from mbase_driver import BaseConfig, MBase, SimulatedBoard, codec
from mbase_driver.codec import AnalogReport, FrameDecoder, MotorReport, RotVel, TransVel


def naive_decode(data: bytes) -> int:
    """Reference: a byte-by-byte state machine (header, length, payload, checksum)."""
    state, length, payload, frames = 0, 0, bytearray(), 0
    for b in data:
        if state == 0:
            state = 1 if b == 0xFA else 0
        elif state == 1:
            state = 2 if b == 0xFB else (1 if b == 0xFA else 0)
        elif state == 2:
            length, payload, state = b, bytearray(), 3 if 0 < b <= 196 else 0
        elif state == 3:
            payload.append(b)
            if len(payload) == length:
                state = 4
        else:
            if b == (length + sum(payload)) & 0xFF:
                frames += 1
            state = 0
    return frames


def stream(n_pairs: int, corrupt: float, seed: int = 0) -> bytes:
    rng = np.random.default_rng(seed)
    frames = []
    for i in range(n_pairs):
        m = MotorReport(i % 1000, i % 3000, i % 360 - 180, 100, 102, 3500)
        frames.append(codec.frame(codec.encode_report(m)))
        frames.append(codec.frame(codec.encode_report(AnalogReport((200, 300, 1600), (0, 1)))))
    data = np.frombuffer(b"".join(frames), dtype=np.uint8).copy()
    if corrupt:
        hit = rng.random(len(data)) < corrupt
        data[hit] ^= (1 << rng.integers(0, 8, hit.sum())).astype(np.uint8)
    return data.tobytes()


def decoder_rate(data: bytes) -> tuple[float, int]:
    best = 0.0
    for _ in range(3):
        decoder = FrameDecoder()
        t0 = time.perf_counter()
        for i in range(0, len(data), 4096):
            decoder.feed(data[i : i + 4096])
        dt = time.perf_counter() - t0
        best = max(best, decoder.stats.frames / dt)
    return best, decoder.stats.frames


def latency(n: int, two_frames: bool) -> np.ndarray:
    rng = random.Random(1)
    out = []
    with SimulatedBoard() as board, MBase.open(board.port, BaseConfig(open_timeout_s=3)) as base:
        time.sleep(0.3)
        v_mm, w_deg = 100, 0
        for _ in range(n):
            v_mm = 100 + (v_mm - 99) % 300  # always a new value
            if two_frames:
                w_deg = (w_deg + 7) % 60 - 30
            before = len(board.received())
            t0 = time.monotonic()
            base.set_velocity(v_mm / 1000, np.radians(w_deg))
            want = {TransVel(v_mm), RotVel(w_deg)} if two_frames else {TransVel(v_mm)}
            while True:
                got = board.received()[before:]
                seen = {r.command for r in got} & want
                if seen == want:
                    last = max(r.stamp_s for r in got if r.command in want)
                    break
                time.sleep(0.0002)
            out.append(last - t0)
            time.sleep(rng.uniform(0.04, 0.12))  # a 10 Hz-ish control loop
        base.stop()
    return np.array(out) * 1000


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--commands", type=int, default=200, help="commands per latency run")
    args = parser.parse_args()
    ok = True
    clean = stream(50_000, 0.0)
    noisy = stream(50_000, 0.01)
    for name, data in (("clean", clean), ("1 % bytes corrupted", noisy)):
        rate, frames = decoder_rate(data)
        t0 = time.perf_counter()
        ref_frames = naive_decode(data)
        ref_rate = ref_frames / (time.perf_counter() - t0)
        passed = rate >= 50_000
        ok &= passed
        print(
            f"decoder, {name:20s}: {rate:10,.0f} frames/s ({frames:,} frames)  reference "
            f"byte-at-a-time {ref_rate:9,.0f} frames/s  ratio {rate / ref_rate:5.1f}x  "
            f"(bar >= 50,000: {'PASS' if passed else 'FAIL'})"
        )
    for label, two in (("speed and turn (2 frames)", True), ("speed only (1 frame)", False)):
        ms = latency(args.commands, two)
        p50, p99 = np.percentile(ms, [50, 99])
        passed = p99 < 17.0
        ok &= passed
        print(
            f"latency set_velocity -> last byte at the board, {label}: median {p50:5.2f} ms, "
            f"p99 {p99:5.2f} ms, max {ms.max():5.2f} ms over {len(ms)}  "
            f"(bar p99 < 17 ms: {'PASS' if passed else 'FAIL'})"
        )
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
