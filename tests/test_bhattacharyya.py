"""Tests of texture.bhattacharyya: distances between Gaussian classes and of feature subsets.

References: the 1-D closed form
BD = (m1 - m2)^2 / (4 (s1^2 + s2^2)) + 1/2 ln((s1^2 + s2^2) / (2 s1 s2)), its sum over
independent features, and in 2-D -ln of the integral of sqrt(p1 p2) taken on a fine grid.
"""

import math
from itertools import combinations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.stats import multivariate_normal, special_ortho_group

from texture import bhattacharyya
from texture.bhattacharyya import ClassStats, class_stats, subset_distances


def bd_1d(m1: float, s1: float, m2: float, s2: float) -> float:
    """Closed-form Bhattacharyya distance of N(m1, s1^2) and N(m2, s2^2)."""
    v = s1**2 + s2**2
    return (m1 - m2) ** 2 / (4 * v) + 0.5 * math.log(v / (2 * s1 * s2))


def one(m1, S1, m2, S2):
    """bhattacharyya() of a single pair -> (float, bool)."""
    bd, reg = bhattacharyya(np.asarray(m1), np.asarray(S1), np.asarray(m2), np.asarray(S2))
    return float(bd), bool(reg)


# --- closed forms ---------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("m1", "s1", "m2", "s2"),
    [(0.0, 1.0, 1.0, 1.0), (0.0, 1.0, 0.0, 2.0), (-3.0, 0.5, 4.0, 2.5), (1e3, 10.0, 1e3, 10.0)],
)
def test_1d_closed_form(m1, s1, m2, s2):
    bd, reg = one([m1], [[s1**2]], [m2], [[s2**2]])
    assert bd == pytest.approx(bd_1d(m1, s1, m2, s2), rel=1e-12, abs=1e-15)
    assert reg is False


def test_1d_equal_variances_is_an_eighth_of_the_squared_mahalanobis_distance():
    # s1 = s2 = 1, m2 - m1 = 2: 4 / 8 = 0.5 and the log term vanishes.
    assert one([0.0], [[1.0]], [2.0], [[1.0]])[0] == pytest.approx(0.5, rel=1e-15)


@settings(max_examples=50, deadline=None)
@given(
    m1=st.floats(-100, 100),
    m2=st.floats(-100, 100),
    s1=st.floats(0.01, 100),
    s2=st.floats(0.01, 100),
)
def test_1d_closed_form_property(m1, m2, s1, s2):
    bd, _ = one([m1], [[s1**2]], [m2], [[s2**2]])
    assert bd == pytest.approx(bd_1d(m1, s1, m2, s2), rel=1e-9, abs=1e-12)


def test_independent_features_add_up():
    # Diagonal covariances: the distance is the sum of the 1-D distances of the features.
    m1, s1 = np.array([0.0, 1.0, -2.0]), np.array([1.0, 0.5, 3.0])
    m2, s2 = np.array([0.5, 1.0, 2.0]), np.array([2.0, 0.5, 1.0])
    bd, _ = one(m1, np.diag(s1**2), m2, np.diag(s2**2))
    expected = sum(bd_1d(*args) for args in zip(m1, s1, m2, s2, strict=True))
    assert bd == pytest.approx(expected, rel=1e-12)


def test_2d_against_numerical_integral():
    m1, S1 = np.array([0.0, 0.0]), np.array([[1.0, 0.6], [0.6, 2.0]])
    m2, S2 = np.array([1.0, -0.5]), np.array([[1.5, -0.3], [-0.3, 0.8]])
    x = np.linspace(-9.0, 9.0, 721)
    grid = np.stack(np.meshgrid(x, x, indexing="ij"), axis=-1)
    p1 = multivariate_normal(m1, S1).pdf(grid)
    p2 = multivariate_normal(m2, S2).pdf(grid)
    step = x[1] - x[0]
    expected = -math.log(np.sum(np.sqrt(p1 * p2)) * step * step)
    bd, reg = one(m1, S1, m2, S2)
    assert bd == pytest.approx(expected, rel=1e-8)
    assert reg is False


def test_batched_pairs():
    m1 = np.array([[[0.0], [1.0]], [[2.0], [3.0]], [[4.0], [5.0]]])  # (3, 2, 1)
    s1 = np.array([[1.0, 2.0], [0.5, 1.0], [3.0, 0.1]])
    m2 = np.zeros((3, 2, 1))
    s2 = np.ones((3, 2))
    bd, reg = bhattacharyya(m1, s1[..., None, None] ** 2, m2, s2[..., None, None] ** 2)
    assert bd.shape == (3, 2)
    assert reg.shape == (3, 2)
    assert not reg.any()
    expected = [[bd_1d(m1[a, b, 0], s1[a, b], 0.0, 1.0) for b in range(2)] for a in range(3)]
    np.testing.assert_allclose(bd, expected, rtol=1e-12)


# --- properties -----------------------------------------------------------------------------


@st.composite
def gaussians(draw, k=None):
    """A random well-conditioned Gaussian in k dimensions: (mean, covariance)."""
    if k is None:
        k = draw(st.integers(1, 4))
    floats = st.floats(-3, 3)
    mean = np.array(draw(st.lists(floats, min_size=k, max_size=k)))
    L = np.array(draw(st.lists(floats, min_size=k * k, max_size=k * k))).reshape(k, k)
    return mean, L @ L.T + 0.2 * np.eye(k)


@st.composite
def gaussian_pairs(draw):
    k = draw(st.integers(1, 4))
    return draw(gaussians(k)), draw(gaussians(k))


@settings(max_examples=60, deadline=None)
@given(gaussian_pairs())
def test_symmetric_and_non_negative(pair):
    (m1, S1), (m2, S2) = pair
    ab, reg = one(m1, S1, m2, S2)
    ba, _ = one(m2, S2, m1, S1)
    assert ab >= 0.0
    assert ab == pytest.approx(ba, rel=1e-9, abs=1e-12)
    assert reg is False


@settings(max_examples=40, deadline=None)
@given(gaussians())
def test_zero_for_identical_gaussians(gaussian):
    m, S = gaussian
    bd, _ = one(m, S, m.copy(), S.copy())
    assert bd == pytest.approx(0.0, abs=1e-12)


@settings(max_examples=60, deadline=None)
@given(
    gaussian_pairs(),
    st.integers(0, 2**32 - 1),
    st.lists(st.floats(0.2, 5.0), min_size=4, max_size=4),
    st.lists(st.floats(-50, 50), min_size=4, max_size=4),
)
def test_invariant_under_an_affine_change_of_features(pair, seed, scales, shift):
    # x -> A x + b moves a Gaussian (m, S) to (A m + b, A S A^T); A = rotation x scaling.
    (m1, S1), (m2, S2) = pair
    k = m1.size
    R = special_ortho_group.rvs(k, random_state=seed) if k > 1 else np.eye(1)
    A = R @ np.diag(scales[:k])
    b = np.array(shift[:k])
    before, _ = one(m1, S1, m2, S2)
    after, reg = one(A @ m1 + b, A @ S1 @ A.T, A @ m2 + b, A @ S2 @ A.T)
    assert reg is False
    assert after == pytest.approx(before, rel=1e-7, abs=1e-10)


# --- singular covariances -------------------------------------------------------------------


def test_constant_feature_in_one_class_is_finite_and_flagged():
    bd, reg = one([1.0], [[0.0]], [2.0], [[0.25]])
    assert math.isfinite(bd)
    # The ridge keeps S1 tiny: the log term (half the log of S / sqrt(S1 S2)) makes it large.
    assert bd > bd_1d(1.0, 0.5, 2.0, 0.5)
    assert reg is True


def test_same_constant_in_both_classes_is_zero():
    bd, reg = one([3.0], [[0.0]], [3.0], [[0.0]])
    assert bd == 0.0
    assert reg is True


def test_different_constants_are_finite_and_large():
    bd, reg = one([0.0], [[0.0]], [1.0], [[0.0]])
    assert math.isfinite(bd)
    assert bd > 1e6
    assert reg is True


def test_constant_feature_beside_a_varying_one():
    # Feature 2 is constant in class 1 only; feature 1 varies in both.
    S1 = np.array([[1.0, 0.0], [0.0, 0.0]])
    S2 = np.array([[2.0, 0.3], [0.3, 0.5]])
    bd, reg = one([0.0, 1.0], S1, [1.0, 1.5], S2)
    assert math.isfinite(bd)
    assert bd > 0.0
    assert reg is True


def test_collinear_features_in_both_classes():
    # The same feature twice: S1, S2 and S are all singular. Equal classes stay at 0.
    S = np.array([[2.0, 2.0], [2.0, 2.0]])
    bd, reg = one([1.0, 1.0], S, [1.0, 1.0], S)
    assert bd == pytest.approx(0.0, abs=1e-12)
    assert reg is True
    bd, reg = one([1.0, 1.0], S, [2.0, 2.0], 2 * S)
    assert math.isfinite(bd)
    assert reg is True


def test_batch_mixing_singular_and_regular_pairs_is_never_nan():
    m1 = np.array([[0.0], [1.0], [3.0]])
    S1 = np.array([[[1.0]], [[0.0]], [[0.0]]])
    m2 = np.array([[1.0], [2.0], [3.0]])
    S2 = np.array([[[1.0]], [[0.25]], [[0.0]]])
    bd, reg = bhattacharyya(m1, S1, m2, S2)
    assert np.isfinite(bd).all()
    assert reg.tolist() == [False, True, True]
    # The regular pair is not touched by the ridge of the others.
    assert bd[0] == pytest.approx(bd_1d(0.0, 1.0, 1.0, 1.0), rel=1e-12)
    assert bd[2] == 0.0


# --- classes and subsets --------------------------------------------------------------------


def test_class_stats_by_hand():
    X = np.array([[1.0, 2.0], [3.0, 6.0], [10.0, 0.0], [14.0, 0.0], [12.0, 3.0]])
    y = np.array([0, 0, 1, 1, 1])
    stats = class_stats(X, y, 2)
    np.testing.assert_allclose(stats.means, [[2.0, 4.0], [12.0, 1.0]])
    # Deviations from the mean: class 0 (-1, -2), (1, 2) over n - 1 = 1;
    # class 1 (-2, -1), (2, -1), (0, 2) over n - 1 = 2.
    np.testing.assert_allclose(stats.covs[0], [[2.0, 4.0], [4.0, 8.0]])
    np.testing.assert_allclose(stats.covs[1], [[4.0, 0.0], [0.0, 3.0]])


def test_class_stats_of_one_feature_are_matrices():
    X = np.array([[1.0], [3.0], [5.0], [9.0]])
    stats = class_stats(X, np.array([0, 0, 1, 1]), 2)
    assert stats.covs.shape == (2, 1, 1)
    np.testing.assert_allclose(stats.covs[:, 0, 0], [2.0, 8.0])


def test_subset_distances_is_the_worst_pair_of_classes():
    means = np.array([[0.0, 0.0, 5.0], [1.0, 3.0, 5.0], [4.0, 3.5, 0.0]])
    sds = np.array([[1.0, 1.0, 2.0], [0.5, 1.0, 2.0], [1.0, 2.0, 1.0]])
    stats = ClassStats(means, np.array([np.diag(s**2) for s in sds]))
    bd, reg = subset_distances(stats, [[0], [1], [2]])
    for f in range(3):
        pairs = [
            bd_1d(means[a, f], sds[a, f], means[b, f], sds[b, f])
            for a, b in combinations(range(3), 2)
        ]
        assert bd[f] == pytest.approx(min(pairs), rel=1e-12)
    assert not reg.any()
    # Classes 0 and 1 share feature 2's Gaussian.
    assert bd[2] == pytest.approx(0.0, abs=1e-15)


def test_subset_distances_of_pairs_of_independent_features():
    means = np.array([[0.0, 0.0, 0.0], [1.0, 2.0, 0.5], [3.0, 0.0, 1.0]])
    sds = np.ones((3, 3))
    stats = ClassStats(means, np.array([np.diag(s**2) for s in sds]))
    subsets = [[0, 1], [1, 2], [0, 2]]
    bd, _ = subset_distances(stats, subsets)
    for n, subset in enumerate(subsets):
        pairs = [
            sum(bd_1d(means[a, f], 1.0, means[b, f], 1.0) for f in subset)
            for a, b in combinations(range(3), 2)
        ]
        assert bd[n] == pytest.approx(min(pairs), rel=1e-12)


def test_subset_distances_flags_the_regularised_worst_pair():
    # Feature 0 is constant (the same) in classes 0 and 1: their distance, 0, is the smallest.
    means = np.array([[2.0], [2.0], [9.0]])
    covs = np.array([[[0.0]], [[0.0]], [[1.0]]])
    bd, reg = subset_distances(ClassStats(means, covs), [[0]])
    assert bd.tolist() == [0.0]
    assert reg.tolist() == [True]


def test_subset_distances_rejects_subsets_of_different_lengths():
    stats = ClassStats(np.zeros((2, 3)), np.array([np.eye(3)] * 2))
    with pytest.raises(ValueError, match="same number of features"):
        subset_distances(stats, [[0, 1], [2]])


def test_subset_distances_rejects_a_flat_list_naming_it():
    stats = ClassStats(np.zeros((2, 3)), np.array([np.eye(3)] * 2))
    with pytest.raises(ValueError, match="same number of features") as info:
        subset_distances(stats, [0, 1])
    # The package's errors name the offending value (texture/errors.py).
    assert "[0, 1]" in str(info.value)
