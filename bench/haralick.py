"""Benchmark: texture features of all 300 blocks of one 640 x 480 image.

Runs, in one process on the same image: this project's vectorised features (every block at
once), scikit-image's graycomatrix + graycoprops block by block, and mahotas's haralick block by
block, for the same features; checks that the values agree; prints times and ratios.

Bars (issue 2): at least 10x faster than the scikit-image loop, and faster than mahotas.

    .venv/bin/python bench/haralick.py [--repeats N]
"""

import argparse
import sys
import time

import cv2
import mahotas
import numpy as np
import skimage
import skimage.data
from skimage.feature import graycomatrix, graycoprops

import texture
from texture.features import features_from_matrices
from texture.glcm import DIRECTIONS_DEG, block_glcm

# scikit-image angles in our direction order 0, 45, 90, 135 (its pi/4 is our 135 degrees).
SK_ANGLES = [0.0, 3 * np.pi / 4, np.pi / 2, np.pi / 4]
# mahotas's directions are 0, 135, 90, 45 of ours.
MH_ORDER = [0, 3, 2, 1]


def best_time(fn, repeats: int) -> float:
    fn()
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=7)
    args = parser.parse_args()

    grey = cv2.resize(skimage.data.camera(), (640, 480), interpolation=cv2.INTER_AREA)
    q = texture.preprocess(grey, 8)
    blocks = [q[r : r + 32, c : c + 32] for r in range(0, 480, 32) for c in range(0, 640, 32)]
    assert len(blocks) == 300

    mh13 = [f"{f}_{d}" for f in texture.HARALICK_NAMES[:13] for d in DIRECTIONS_DEG]

    def ours_thesis():
        return texture.block_features(grey, features="thesis").values

    def ours_13():
        P, _ = block_glcm(q, 8)
        return features_from_matrices(P, mh13)

    def skimage_loop():
        out = np.empty((300, 4, 4))
        for b, block in enumerate(blocks):
            G = graycomatrix(block, [1], SK_ANGLES, levels=8, symmetric=True, normed=True)
            for k, prop in enumerate(("ASM", "contrast", "correlation", "entropy")):
                out[b, k] = graycoprops(G, prop)[0]
        return out

    def mahotas_loop():
        return np.array(
            [mahotas.features.haralick(b, use_x_minus_y_variance=True)[MH_ORDER] for b in blocks]
        )

    # The values agree before anything is timed.
    sk = skimage_loop()
    mine = ours_thesis()
    assert np.allclose(mine[:, :16], sk.reshape(300, 16), atol=1e-9), "skimage disagrees"
    mh = mahotas_loop()  # (300, 4, 13)
    mine13 = ours_13().reshape(300, 13, 4).transpose(0, 2, 1)
    same = [0, 1, 2, 3, 4, 5, 6, 9, 11]  # base-free features; entropies differ by ln 2
    assert np.allclose(mine13[:, :, same], mh[:, :, same], atol=1e-9), "mahotas disagrees"
    assert np.allclose(mine13[:, :, 8], mh[:, :, 8] * np.log(2), atol=1e-9)

    t_thesis = best_time(ours_thesis, args.repeats)
    t_13 = best_time(ours_13, args.repeats)
    t_sk = best_time(skimage_loop, max(3, args.repeats // 2))
    t_mh = best_time(mahotas_loop, max(3, args.repeats // 2))

    print("texture features, 300 blocks of 32 x 32 px, one 640 x 480 image (Ng = 8, d = 1)")
    print(
        f"versions: numpy {np.__version__}, OpenCV {cv2.__version__}, scikit-image "
        f"{skimage.__version__}, mahotas {mahotas.__version__}"
    )
    print(f"{'what':58s} {'time':>10s}")
    print(
        f"{'mailbot, thesis set (4 features x 4 dirs + means), incl. preprocessing':58s} "
        f"{t_thesis * 1e3:8.2f} ms"
    )
    print(
        f"{'scikit-image graycomatrix + graycoprops, same 4 x 4, per block':58s} "
        f"{t_sk * 1e3:8.2f} ms"
    )
    print(f"{'mailbot, mahotas 13 features x 4 dirs (quantised input)':58s} {t_13 * 1e3:8.2f} ms")
    print(f"{'mahotas haralick, 13 x 4, per block':58s} {t_mh * 1e3:8.2f} ms")
    r_sk = t_sk / t_thesis
    r_mh = t_mh / t_13
    ok_sk = r_sk >= 10
    ok_mh = r_mh > 1
    print(
        f"ratio scikit-image / mailbot: {r_sk:6.1f}x  (bar >= 10x: {'PASS' if ok_sk else 'FAIL'})"
    )
    print(
        f"ratio mahotas / mailbot:      {r_mh:6.1f}x  (bar > 1x:   {'PASS' if ok_mh else 'FAIL'})"
    )
    return 0 if ok_sk and ok_mh else 1


if __name__ == "__main__":
    sys.exit(main())
