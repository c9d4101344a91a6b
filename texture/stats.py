"""Confidence intervals of rates: Wilson's score interval and a bootstrap over groups.

* :func:`wilson_interval`: k events in n independent trials (an error rate of a classifier,
  the success rate of simulated missions).
* :func:`grouped_bootstrap_interval`: an error rate when samples come in groups that are alike
  (the blocks of one photograph), with whole groups resampled within each class.
"""

from math import sqrt

import numpy as np

from texture.errors import ParameterError

__all__ = ["grouped_bootstrap_interval", "wilson_interval"]

_BOOTSTRAP_DRAWS = 2000


def wilson_interval(k: int, n: int, confidence: float = 0.95) -> tuple[float, float]:
    """Wilson score interval of the rate of ``k`` events in ``n`` trials.

    Args:
        k: events counted (errors, successes), 0 .. n.
        n: trials, at least 1.
        confidence: level of the interval, strictly between 0 and 1.

    Returns:
        (low, high), within [0, 1]; low is exactly 0 when k = 0 and high exactly 1 when k = n.

    Raises:
        ParameterError: no trials, k outside 0 .. n, or a confidence outside (0, 1).
    """
    if n <= 0:
        raise ParameterError(f"n = {n} trials: an interval needs at least one trial")
    if not 0 <= k <= n:
        raise ParameterError(f"k = {k} must lie between 0 and n = {n}")
    if not 0 < confidence < 1:
        raise ParameterError(f"confidence = {confidence} must lie strictly between 0 and 1")
    from scipy.stats import norm  # here: SciPy's statistics take most of a second to import

    z = float(norm.ppf(0.5 + confidence / 2))
    p = k / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    # at no events or all events the interval ends exactly at the observed rate
    low = 0.0 if k == 0 else max(0.0, centre - half)
    high = 1.0 if k == n else min(1.0, centre + half)
    return low, high


def grouped_bootstrap_interval(
    wrong: np.ndarray, y: np.ndarray, groups: np.ndarray, confidence: float, seed: int
) -> tuple[float, float]:
    """Percentile interval of an error rate with whole groups resampled, within each class.

    Args:
        wrong: bool (n,), True where a sample was misclassified.
        y: class label of each sample (n,); every sample of a group has the same class.
        groups: group (source image) of each sample (n,).
        confidence: level of the interval.
        seed: seed of the resampling, for a reproducible interval.

    Returns:
        (low, high) percentiles of the resampled error rates.
    """
    rng = np.random.default_rng(seed)
    images = np.unique(groups)
    err = np.array([wrong[groups == g].sum() for g in images], dtype=float)
    cnt = np.array([(groups == g).sum() for g in images], dtype=float)
    cls = np.array([y[groups == g][0] for g in images])
    draws = _BOOTSTRAP_DRAWS
    tot_err = np.zeros(draws)
    tot_cnt = np.zeros(draws)
    for c in np.unique(cls):
        members = np.flatnonzero(cls == c)
        pick = rng.choice(members, size=(draws, len(members)), replace=True)
        tot_err += err[pick].sum(axis=1)
        tot_cnt += cnt[pick].sum(axis=1)
    rates = tot_err / tot_cnt
    tail = (1 - confidence) / 2 * 100
    low, high = np.percentile(rates, [tail, 100 - tail])
    return float(low), float(high)
