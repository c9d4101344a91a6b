"""Benchmark: the one reader of image files (texture.imagefile), what its checks cost and spare.

1. Cost: reading a camera-sized image (640 x 480, PNG and JPEG) through read_image_file (file
   opened by Python, header and structure walked to the end, decoder's stderr caught, then
   cv2.imdecode) against cv2.imread of the same file: N rounds, each timing one read of each,
   medians and the median of the rounds' differences.
2. Refusal: a real 20000 x 20000 PNG (grey, 400 Mpx, a few hundred kB compressed) given to
   read_image_file with the default limit, in a fresh process: time to the error and growth of
   the peak resident set (ru_maxrss) over the process's peak before it. cv2.imread of the same
   file, for comparison, takes the 400 MB the pixels need.
3. At the limit (--at-limit, slow): peak resident set of `mailbot read` and `mailbot texture
   classify` on an image of the default limit's size (7071 x 7071, 50.0 Mpx), each in its own
   process; the figures behind the default of [io] max_image_pixels.

Bars (issue 11, item 8): the reader's checks cost at most 1 ms a camera image over cv2.imread;
a 400 Mpx PNG is refused in under 0.5 s, the peak resident set growing by at most 20 MB; at
the limit, each command's peak below 4 GiB (half of a robot PC with 8 GB).

    .venv/bin/python bench/image_files.py [--reads 200] [--at-limit]
"""

import argparse
import subprocess
import sys
import tempfile
import time
import zlib
from pathlib import Path

import cv2
import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from texture.imagefile import DEFAULT_LIMIT, read_image_file

COST_BAR_MS = 1.0
REFUSAL_BAR_S = 0.5
REFUSAL_BAR_MB = 20.0
AT_LIMIT_BAR_GB = 4.0


def camera_image(seed: int = 0) -> np.ndarray:
    """A 640 x 480 BGR image with texture (smoothed noise), as a camera frame compresses."""
    noise = np.random.default_rng(seed).integers(0, 256, (480, 640, 3), dtype=np.uint8)
    return cv2.GaussianBlur(noise, (0, 0), 1.5)


def paired_ms(ours, theirs, path: Path, reads: int) -> tuple[float, float, float]:
    """Medians (ms) of ``ours(path)``, ``theirs(path)`` and of their difference, the two timed
    one after the other in each round (so that the machine's load falls on both alike)."""
    ours(path), theirs(path)  # warm: the file in the page cache, OpenCV's decoders loaded
    a, b = [], []
    for _ in range(reads):
        for read, times in ((ours, a), (theirs, b)):
            start = time.perf_counter()
            read(path)
            times.append(time.perf_counter() - start)
    a_ms, b_ms = 1000 * np.array(a), 1000 * np.array(b)
    return float(np.median(a_ms)), float(np.median(b_ms)), float(np.median(a_ms - b_ms))


def big_png(path: Path, width: int, height: int) -> None:
    """A valid grey PNG, written in strips (never held in memory)."""

    def chunk(kind: bytes, data: bytes) -> bytes:
        crc = zlib.crc32(kind + data).to_bytes(4, "big")
        return len(data).to_bytes(4, "big") + kind + data + crc

    packer = zlib.compressobj(9)
    row = b"\x00" + bytes(range(256)) * (width // 256) + bytes(width % 256)  # filter 0, a ramp
    body = bytearray()
    for start in range(0, height, 100):
        body += packer.compress(row * min(100, height - start))
    body += packer.flush()
    ihdr = width.to_bytes(4, "big") + height.to_bytes(4, "big") + bytes([8, 0, 0, 0, 0])
    path.write_bytes(
        b"\x89PNG\r\n\x1a\n"
        + chunk(b"IHDR", ihdr)
        + chunk(b"IDAT", bytes(body))
        + chunk(b"IEND", b"")
    )


_REFUSE = """
import resource, sys, time
sys.path.insert(0, sys.argv[1])
from texture.errors import ImageFileError
from texture.imagefile import read_image_file
import cv2
before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
start = time.perf_counter()
if sys.argv[3] == "opencv":
    cv2.imread(sys.argv[2], cv2.IMREAD_UNCHANGED)
else:
    try:
        read_image_file(sys.argv[2])
    except ImageFileError:
        pass
elapsed = time.perf_counter() - start
print(elapsed, (resource.getrusage(resource.RUSAGE_SELF).ru_maxrss - before) / 1024)
"""


def refusal(path: Path, how: str) -> tuple[float, float]:
    """Seconds and peak-RSS growth (MB) of reading ``path`` in a fresh process."""
    done = subprocess.run(
        [sys.executable, "-c", _REFUSE, str(ROOT), str(path), how],
        capture_output=True,
        text=True,
        check=True,
        timeout=600,
    )
    seconds, grown_mb = done.stdout.split()
    return float(seconds), float(grown_mb)


_PEAK = (
    "import resource, subprocess, sys; done = subprocess.run(sys.argv[1:], capture_output=True);"
    " print(done.returncode, resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss)"
)


def peak_gb(*argv: str) -> tuple[float, float, int]:
    """Peak resident set (GB), seconds and exit code of `mailbot ARGV` in its own process
    (measured by a process whose only child it is)."""
    start = time.perf_counter()
    done = subprocess.run(
        [sys.executable, "-c", _PEAK, sys.executable, "-m", "navigation.cli.entry", *argv],
        capture_output=True,
        text=True,
        check=True,
        timeout=3600,
        env={"PYTHONPATH": str(ROOT), "PATH": "/usr/bin:/bin"},
    )
    seconds = time.perf_counter() - start
    code, peak_kb = done.stdout.split()
    return int(peak_kb) / 1024**2, seconds, int(code)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--reads", type=int, default=200, help="reads per format (default 200)")
    parser.add_argument(
        "--at-limit", action="store_true", help="also the commands on a 50 Mpx image (minutes)"
    )
    args = parser.parse_args()
    passed = True
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        image = camera_image()
        print(f"1. reading a 640 x 480 camera image, median of {args.reads} reads")
        for suffix in (".png", ".jpg"):
            path = folder / f"camera{suffix}"
            cv2.imwrite(str(path), image)
            ours, theirs, cost = paired_ms(
                read_image_file,
                lambda p: cv2.imread(str(p), cv2.IMREAD_UNCHANGED),
                path,
                args.reads,
            )
            ok = cost <= COST_BAR_MS
            passed &= ok
            print(
                f"   {suffix[1:].upper():4} {path.stat().st_size / 1024:6.0f} kB: read_image_file "
                f"{ours:6.2f} ms, cv2.imread {theirs:6.2f} ms, difference {cost:+.2f} ms "
                f"(bar <= {COST_BAR_MS:.0f} ms: {'PASS' if ok else 'FAIL'})"
            )

        huge = folder / "huge.png"
        big_png(huge, 20000, 20000)
        print(
            f"2. a 20000 x 20000 grey PNG ({huge.stat().st_size / 1024:.0f} kB), default limit "
            f"{DEFAULT_LIMIT.max_pixels:,} px, each in a fresh process"
        )
        seconds, grown = refusal(huge, "ours")
        ok = seconds <= REFUSAL_BAR_S and grown <= REFUSAL_BAR_MB
        passed &= ok
        print(
            f"   read_image_file: refused in {seconds * 1000:.1f} ms, peak RSS +{grown:.1f} MB "
            f"(bar < {REFUSAL_BAR_S} s and <= {REFUSAL_BAR_MB:.0f} MB: {'PASS' if ok else 'FAIL'})"
        )
        seconds, grown = refusal(huge, "opencv")
        print(f"   cv2.imread:      decoded in {seconds * 1000:.0f} ms, peak RSS +{grown:.0f} MB")

        if args.at_limit:
            side = int(DEFAULT_LIMIT.max_pixels**0.5)
            at_limit = folder / "limit.png"
            big_png(at_limit, side, side)
            print(f"3. commands on a {side} x {side} image ({side * side / 1e6:.1f} Mpx)")
            model = folder / "model.npz"
            train = folder / "train"
            subprocess.run(
                [
                    sys.executable,
                    "-m",
                    "navigation.cli.entry",
                    "sim",
                    "dataset",
                    "--kind",
                    "texture",
                    "--frames",
                    "2",
                    "--out",
                    str(train),
                ],
                check=True,
                capture_output=True,
                env={"PYTHONPATH": str(ROOT)},
            )
            subprocess.run(
                [
                    sys.executable,
                    "-m",
                    "navigation.cli.entry",
                    "texture",
                    "train",
                    "--class",
                    f"floor={train / 'floor'}",
                    "--class",
                    f"ceiling={train / 'ceiling'}",
                    "--model",
                    str(model),
                ],
                check=True,
                capture_output=True,
                env={"PYTHONPATH": str(ROOT)},
            )
            commands = {
                "read": ["read", str(at_limit), "--engine", "template"],
                "texture classify": [
                    "texture",
                    "classify",
                    str(at_limit),
                    "--model",
                    str(model),
                    "--out",
                    str(folder / "map.png"),
                ],
            }
            for name, argv in commands.items():
                gb, seconds, code = peak_gb(*argv)
                ok = code == 0 and gb < AT_LIMIT_BAR_GB
                passed &= ok
                print(
                    f"   {name}: peak RSS {gb:.2f} GB in {seconds:.0f} s, exit {code} "
                    f"(bar < {AT_LIMIT_BAR_GB:.0f} GB: {'PASS' if ok else 'FAIL'})"
                )
    print("bars:", "PASS" if passed else "FAIL")
    return 0 if passed else 1


if __name__ == "__main__":
    sys.exit(main())
