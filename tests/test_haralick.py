"""Tests of texture.haralick: the 14 Haralick features of co-occurrence matrices.

References: mahotas's ``haralick`` / ``haralick_features`` (13 features), scikit-image's
``graycoprops`` where it overlaps, the maximal correlation coefficient straight from its
definition, and small matrices whose features follow by hand.

mahotas's entropies are in bits and ours in nats: its sum entropy, entropy and difference entropy
are multiplied by ln 2 here. IMC1 is a ratio of entropies, so the base cancels. IMC2 is Linfoot's
coefficient sqrt(1 - exp(-2 I)) of the mutual information I; mahotas puts I in bits into it, so its
value is turned back into I_bits = -ln(1 - imc2^2) / 2 and then into ours with I = I_bits ln 2.
"""

import math
import re

import mahotas
import numpy as np
import pytest
import skimage.data
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.stats import entropy as scipy_entropy
from skimage.feature import graycomatrix, graycoprops

from texture import (
    HARALICK_LONG_NAMES,
    HARALICK_NAMES,
    FeatureNameError,
    ImageInputError,
    glcm,
    haralick,
    preprocess,
)

LN2 = math.log(2)
PHOTOGRAPHS = ["camera", "brick", "grass", "gravel"]
# Rows of mahotas's (4, 13) result for our directions 0, 45, 90, 135 (its order is 0, 135, 90, 45).
MAHOTAS_ROWS = [0, 3, 2, 1]
# Our direction order (0, 45, 90, 135) as scikit-image angles: its pi/4 is our 135 degrees.
SKIMAGE_ANGLES = [0.0, 3 * np.pi / 4, np.pi / 2, np.pi / 4]
FIG_4_2 = np.array([[0, 0, 1, 1], [0, 0, 1, 1], [0, 2, 2, 2], [2, 2, 3, 3]])


def mahotas_in_nats(feats: np.ndarray) -> np.ndarray:
    """mahotas's 13 features (..., 13) with the entropies and IMC2 converted to natural logs."""
    out = np.array(feats, dtype=np.float64)
    out[..., [7, 8, 10]] *= LN2  # sum entropy, entropy, difference entropy
    i_bits = -np.log1p(-(out[..., 12] ** 2)) / 2
    out[..., 12] = np.sqrt(-np.expm1(-2 * LN2 * i_bits))
    return out


def mcc_by_definition(P: np.ndarray) -> float:
    """sqrt of the second largest eigenvalue of Q(i,j) = sum_k p(i,k) p(j,k) / (px(i) py(k))."""
    p = P / P.sum()
    px, py = p.sum(axis=1), p.sum(axis=0)
    rows, cols = px > 0, py > 0
    p = p[rows][:, cols]
    px, py = px[rows], py[cols]
    if px.size < 2:
        return 0.0  # Q is 1 x 1: no second eigenvalue
    Q = (p / px[:, None] / py[None, :]) @ p.T
    eig = np.sort(np.linalg.eigvals(Q).real)[::-1]
    return math.sqrt(max(eig[1], 0.0))


@pytest.fixture(scope="module", params=PHOTOGRAPHS)
def photo_q(request) -> np.ndarray:
    """A photograph shipping with scikit-image, equalised and quantised to 8 levels."""
    q = preprocess(getattr(skimage.data, request.param)(), 8)
    assert q.max() == 7  # mahotas sizes its matrices by the largest grey level
    return q


# --- against mahotas and scikit-image on photographs ----------------------------------------


def test_matches_mahotas_on_photographs(photo_q):
    ours = haralick(glcm(photo_q, 8))
    expected = mahotas_in_nats(
        mahotas.features.haralick(photo_q, use_x_minus_y_variance=True)[MAHOTAS_ROWS]
    )
    # mahotas's 14th feature (from np.corrcoef of the matrix's rows) is a different quantity from
    # Haralick's maximal correlation coefficient, so only the first 13 are compared; mcc is
    # checked against its definition below.
    assert ours.shape == (4, 14)
    np.testing.assert_allclose(ours[:, :13], expected, rtol=1e-9, atol=1e-12)


def test_matches_skimage_graycoprops_on_photographs(photo_q):
    ours = dict(zip(HARALICK_NAMES, haralick(glcm(photo_q, 8)).T, strict=True))
    P = graycomatrix(photo_q, [1], SKIMAGE_ANGLES, levels=8, symmetric=True, normed=True)

    def prop(name):
        return graycoprops(P, name)[0]

    np.testing.assert_allclose(ours["con"], prop("contrast"), rtol=1e-9)
    np.testing.assert_allclose(ours["idm"], prop("homogeneity"), rtol=1e-9)
    np.testing.assert_allclose(ours["asm"], prop("ASM"), rtol=1e-9)
    np.testing.assert_allclose(ours["cor"], prop("correlation"), rtol=1e-9)
    np.testing.assert_allclose(ours["ent"], prop("entropy"), rtol=1e-9)  # natural log, both
    np.testing.assert_allclose(ours["var"], prop("variance"), rtol=1e-9)
    # For a symmetric matrix the mean of i + j is twice the mean of i.
    np.testing.assert_allclose(ours["savg"], 2 * prop("mean"), rtol=1e-9)


def test_mcc_matches_definition_on_photographs(photo_q):
    P = glcm(photo_q, 8)
    ours = haralick(P, ["mcc"])[:, 0]
    expected = [mcc_by_definition(P[k]) for k in range(4)]
    np.testing.assert_allclose(ours, expected, rtol=1e-9)


def test_counts_give_the_features_of_mahotas(photo_q):
    # Un-normalised counts are normalised inside.
    ours = haralick(glcm(photo_q, 8, normed=False))
    expected = mahotas_in_nats(
        mahotas.features.haralick(photo_q, use_x_minus_y_variance=True)[MAHOTAS_ROWS]
    )
    np.testing.assert_allclose(ours[:, :13], expected, rtol=1e-9, atol=1e-12)


@st.composite
def symmetric_counts(draw):
    ng = draw(st.integers(2, 8))
    upper = draw(st.lists(st.integers(0, 6), min_size=ng * ng, max_size=ng * ng))
    C = np.array(upper, dtype=np.int64).reshape(ng, ng)
    C = C + C.T
    if C.sum() == 0:
        C[0, 0] = 2
    return C


@settings(max_examples=80, deadline=None)
@given(symmetric_counts())
def test_random_matrices_match_mahotas_and_mcc_definition(C):
    ours = haralick(C)
    expected = mahotas_in_nats(
        mahotas.features.texture.haralick_features([C.copy()], use_x_minus_y_variance=True)[0]
    )
    np.testing.assert_allclose(ours[:13], expected, rtol=1e-9, atol=1e-9)
    # sqrt amplifies rounding of an eigenvalue near 0, hence the absolute tolerance.
    np.testing.assert_allclose(ours[13], mcc_by_definition(C.astype(float)), rtol=1e-7, atol=2e-7)


def test_stack_of_any_shape_and_feature_subset_in_order():
    rng = np.random.default_rng(3)
    C = rng.integers(0, 5, size=(2, 3, 6, 6))
    C = C + np.swapaxes(C, -1, -2)
    out = haralick(C, ["mcc", "asm", "ent"])
    assert out.shape == (2, 3, 3)
    for a in range(2):
        for b in range(3):
            m = mahotas_in_nats(
                mahotas.features.texture.haralick_features([C[a, b]], use_x_minus_y_variance=True)
            )[0]
            expected = [mcc_by_definition(C[a, b].astype(float)), m[0], m[8]]
            np.testing.assert_allclose(out[a, b], expected, rtol=1e-9)


# --- hand cases -----------------------------------------------------------------------------


def test_fig_4_2_by_hand():
    P = glcm(FIG_4_2, 4, normed=False)[0]  # [[4,2,1,0],[2,4,0,0],[1,0,6,1],[0,0,1,2]], sum 24
    f = dict(zip(HARALICK_NAMES, haralick(P), strict=True))
    # asm: (16 + 4 + 1 + 4 + 16 + 1 + 36 + 1 + 1 + 4) / 24^2.
    assert f["asm"] == pytest.approx(84 / 576, rel=1e-15)
    # con: 4 pairs at |i-j| = 1 (weight 1), 2 at |i-j| = 2 (weight 4), 2 at |i-j| = 1 again.
    assert f["con"] == pytest.approx(14 / 24, rel=1e-15)
    # idm: 16 on the diagonal, 6 at |i-j| = 1 halved, 2 at |i-j| = 2 divided by 5.
    assert f["idm"] == pytest.approx((16 + 3 + 0.4) / 24, rel=1e-15)
    # Row sums 7, 6, 8, 3: mu = 31 / 24; savg = 2 mu for a symmetric matrix.
    assert f["savg"] == pytest.approx(62 / 24, rel=1e-15)
    assert f["var"] == pytest.approx((6 + 4 * 8 + 9 * 3) / 24 - (31 / 24) ** 2, rel=1e-14)
    counts = np.array([4, 2, 1, 2, 4, 1, 6, 1, 1, 2]) / 24
    assert f["ent"] == pytest.approx(-np.sum(counts * np.log(counts)), rel=1e-14)


def test_diagonal_matrix_is_perfectly_correlated():
    d = np.array([0.1, 0.2, 0.3, 0.4])
    f = dict(zip(HARALICK_NAMES, haralick(np.diag(d)), strict=True))
    assert f["mcc"] == pytest.approx(1.0, abs=1e-12)
    assert f["cor"] == pytest.approx(1.0, abs=1e-12)
    assert f["con"] == 0.0
    assert f["idm"] == pytest.approx(1.0, abs=1e-15)
    assert f["asm"] == pytest.approx(0.3, rel=1e-14)
    # p(i,i) = d_i: HXY = HX = H(d), HXY1 = HXY2 = 2 H(d).
    h = -sum(x * math.log(x) for x in d)
    assert f["ent"] == pytest.approx(h, rel=1e-14)
    assert f["imc1"] == pytest.approx(-1.0, rel=1e-12)
    assert f["imc2"] == pytest.approx(math.sqrt(1 - math.exp(-2 * h)), rel=1e-12)
    assert f["dvar"] == 0.0
    assert f["dent"] == 0.0


def test_outer_product_is_uncorrelated():
    px = np.array([0.1, 0.2, 0.3, 0.4])
    py = np.array([0.25, 0.25, 0.4, 0.1])
    f = dict(zip(HARALICK_NAMES, haralick(np.outer(px, py)), strict=True))
    assert f["mcc"] == pytest.approx(0.0, abs=1e-7)
    assert f["imc1"] == pytest.approx(0.0, abs=1e-12)
    # sqrt(1 - exp(-2 x)) of a rounding error x ~ 1e-16 is ~ 1e-8.
    assert f["imc2"] == pytest.approx(0.0, abs=1e-7)
    assert f["cor"] == pytest.approx(0.0, abs=1e-12)
    # HXY of independent p: H(px) + H(py).
    assert f["ent"] == pytest.approx(scipy_entropy(px) + scipy_entropy(py), rel=1e-12)


def test_single_grey_level_gives_finite_documented_values():
    P = np.zeros((8, 8))
    P[2, 2] = 5.0
    f = dict(zip(HARALICK_NAMES, haralick(P), strict=True))
    expected = {
        "asm": 1.0,
        "con": 0.0,
        "cor": 1.0,
        "var": 0.0,
        "idm": 1.0,
        "savg": 4.0,
        "svar": 0.0,
        "sent": 0.0,
        "ent": 0.0,
        "dvar": 0.0,
        "dent": 0.0,
        "imc1": 0.0,
        "imc2": 0.0,
        "mcc": 0.0,
    }
    assert np.isfinite(list(f.values())).all()
    assert f == pytest.approx(expected, abs=1e-15)


def test_levels_that_never_occur_change_nothing():
    # mahotas sizes the matrix by the largest level; zero rows and columns add nothing.
    C = np.array([[4, 2, 0], [2, 6, 0], [0, 0, 0]])
    ours = haralick(C)
    expected = mahotas_in_nats(
        mahotas.features.texture.haralick_features([C[:2, :2].copy()], use_x_minus_y_variance=True)
    )[0]
    np.testing.assert_allclose(ours[:13], expected, rtol=1e-12, atol=1e-15)
    assert ours[13] == pytest.approx(mcc_by_definition(C.astype(float)), rel=1e-9)


def test_every_feature_has_a_long_name():
    assert list(HARALICK_LONG_NAMES) == list(HARALICK_NAMES)
    assert len(HARALICK_NAMES) == 14


# --- errors ---------------------------------------------------------------------------------


@pytest.mark.parametrize("shape", [(5,), (3, 4), (1, 1)])
def test_rejects_non_square_stacks(shape):
    with pytest.raises(ImageInputError, match=re.escape(f"got {shape}")):
        haralick(np.ones(shape))


def test_rejects_negative_entries_naming_them():
    P = np.array([[1.0, -0.5], [-0.5, 1.0]])
    with pytest.raises(ImageInputError, match="negative") as info:
        haralick(P)
    # The package's errors name the offending value (texture/errors.py).
    assert "-0.5" in str(info.value)


def test_rejects_unknown_feature_name():
    with pytest.raises(FeatureNameError, match="'entropy'") as info:
        haralick(np.eye(2), ["asm", "entropy"])
    assert "ent" in str(info.value)


def test_rejects_an_empty_matrix():
    P = np.stack([np.eye(3), np.zeros((3, 3))])
    with pytest.raises(ImageInputError, match="sums to zero"):
        haralick(P)
