"""Benchmark: leave-one-out error of 1-NN for 10,000 samples.

Times this project's one-query leave-one-out (texture.loo_error) for 10,000 samples of 1, 2 and
20 features (20: the thesis's feature vector), and, in the same run, scikit-learn's
``cross_val_score(KNeighborsClassifier(1), cv=LeaveOneOut())`` on 2,000 samples (on 10,000 it
takes minutes), checking that both give the same error there.

Bar (issue 2): leave-one-out for 10,000 samples in under one second.

    .venv/bin/python bench/loo.py
"""

import sys
import time

import numpy as np
import sklearn
from sklearn.model_selection import LeaveOneOut, cross_val_score
from sklearn.neighbors import KNeighborsClassifier

from texture import loo_error


def data(n: int, d: int, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    y = rng.integers(0, 2, n)
    X = rng.normal(size=(n, d)) + 0.8 * y[:, None]
    return X, y


def timed(fn) -> tuple[float, float]:
    t0 = time.perf_counter()
    value = fn()
    return time.perf_counter() - t0, value


def main() -> int:
    print(f"leave-one-out 1-NN (scikit-learn {sklearn.__version__}, numpy {np.__version__})")
    ok = True
    for d in (1, 2, 20):
        X, y = data(10_000, d)
        loo_error(X[:100], y[:100])
        t, e = timed(lambda X=X, y=y: loo_error(X, y, 1))
        passed = t < 1.0
        ok &= passed
        print(
            f"  mailbot, 10,000 samples x {d:2d} features: {t:6.3f} s  error {e:.4f}  "
            f"(bar < 1 s: {'PASS' if passed else 'FAIL'})"
        )
    X, y = data(2_000, 20)
    t_ref, acc = timed(
        lambda: cross_val_score(KNeighborsClassifier(1), X, y, cv=LeaveOneOut()).mean()
    )
    t_ours, e = timed(lambda: loo_error(X, y, 1))
    assert abs((1 - acc) - e) < 1e-12, "scikit-learn gives another error"
    print(
        f"  2,000 x 20: scikit-learn cross_val_score {t_ref:.2f} s, mailbot {t_ours:.3f} s, "
        f"ratio {t_ref / t_ours:.0f}x, same error {e:.4f}"
    )
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
