"""Tests of texture.features: feature names, feature sets and block feature vectors.

Block features are checked against mahotas's Haralick features of each block, quantised here
independently (OpenCV's ``equalizeHist``, then floor(v * Ng / 256)). mahotas's entropies are in
bits: they are multiplied by ln 2; its IMC2 is converted through the mutual information,
I_bits = -ln(1 - imc2^2) / 2, ours = sqrt(1 - exp(-2 ln 2 I_bits)). mahotas's 14th feature is not
Haralick's maximal correlation coefficient, so mcc is checked against its definition instead.
"""

import math

import cv2
import mahotas
import numpy as np
import pytest
import skimage.data

from texture import (
    FEATURE_SETS,
    FeatureNameError,
    ImageInputError,
    block_features,
    resolve_features,
)

LN2 = math.log(2)
MAHOTAS_ROWS = [0, 3, 2, 1]  # mahotas's directions are 0, 135, 90, 45 degrees of ours
MAHOTAS_DIRECTION = [0, 3, 2, 1]  # mahotas direction index for our 0, 45, 90, 135
NAMES_13 = [
    "asm",
    "con",
    "cor",
    "var",
    "idm",
    "savg",
    "svar",
    "sent",
    "ent",
    "dvar",
    "dent",
    "imc1",
    "imc2",
]


def mahotas_in_nats(feats: np.ndarray) -> np.ndarray:
    out = np.array(feats, dtype=np.float64)
    out[..., [7, 8, 10]] *= LN2
    i_bits = -np.log1p(-(out[..., 12] ** 2)) / 2
    out[..., 12] = np.sqrt(-np.expm1(-2 * LN2 * i_bits))
    return out


def mcc_by_definition(P: np.ndarray) -> float:
    """sqrt of the second largest eigenvalue of Q(i,j) = sum_k p(i,k) p(j,k) / (px(i) py(k))."""
    p = P / P.sum()
    px, py = p.sum(axis=1), p.sum(axis=0)
    p = p[px > 0][:, py > 0]
    px, py = px[px > 0], py[py > 0]
    if px.size < 2:
        return 0.0
    Q = (p / px[:, None] / py[None, :]) @ p.T
    return math.sqrt(max(np.sort(np.linalg.eigvals(Q).real)[::-1][1], 0.0))


def reference_block_features(block_q: np.ndarray, distance: int = 1) -> dict[str, float]:
    """Every feature name of the ``full`` set for one quantised block, from mahotas."""
    per_dir = mahotas_in_nats(
        mahotas.features.haralick(block_q, distance=distance, use_x_minus_y_variance=True)
    )[MAHOTAS_ROWS]
    mcc = []
    for direction in MAHOTAS_DIRECTION:
        cmat = mahotas.features.texture.cooccurence(
            block_q, direction, symmetric=True, distance=distance
        )
        mcc.append(mcc_by_definition(cmat.astype(np.float64)))
    table = dict(zip(NAMES_13, per_dir.T, strict=True))
    table["mcc"] = np.array(mcc)
    out = {}
    for name, values in table.items():
        for deg, value in zip((0, 45, 90, 135), values, strict=True):
            out[f"{name}_{deg}"] = value
        out[f"{name}_mean"] = values.mean()
        out[f"{name}_range"] = values.max() - values.min()
    return out


def quantise_by_hand(grey: np.ndarray, levels: int, equalise: bool = True) -> np.ndarray:
    if equalise:
        grey = cv2.equalizeHist(grey)
    return (grey.astype(np.int64) * levels) // 256


@pytest.fixture(scope="module")
def photo_640x480() -> np.ndarray:
    """480 rows x 640 columns of real texture: camera on the left, gravel on the right."""
    return np.hstack([skimage.data.camera()[:480, :512], skimage.data.gravel()[:480, :128]])


# --- names ----------------------------------------------------------------------------------


def test_thesis_set_is_table_5_4():
    assert FEATURE_SETS["thesis"] == (
        "asm_0",
        "asm_45",
        "asm_90",
        "asm_135",
        "con_0",
        "con_45",
        "con_90",
        "con_135",
        "cor_0",
        "cor_45",
        "cor_90",
        "cor_135",
        "ent_0",
        "ent_45",
        "ent_90",
        "ent_135",
        "asm_mean",
        "con_mean",
        "cor_mean",
        "ent_mean",
    )


def test_full_set_has_84_names():
    names = [*NAMES_13, "mcc"]
    full = FEATURE_SETS["full"]
    assert len(full) == 84
    assert len(set(full)) == 84
    assert full[:56] == tuple(f"{f}_{d}" for f in names for d in (0, 45, 90, 135))
    assert full[56:70] == tuple(f"{f}_mean" for f in names)
    assert full[70:] == tuple(f"{f}_range" for f in names)


def test_resolve_set_names_lists_and_comma_strings():
    assert resolve_features("thesis") == FEATURE_SETS["thesis"]
    assert resolve_features("full") == FEATURE_SETS["full"]
    assert resolve_features("cor_0, ent_90") == ("cor_0", "ent_90")
    assert resolve_features(["mcc_range", "asm_45"]) == ("mcc_range", "asm_45")


def test_resolve_rejects_unknown_name():
    with pytest.raises(FeatureNameError, match="'asm_30'") as info:
        resolve_features(["asm_0", "asm_30"])
    assert "thesis" in str(info.value)


def test_resolve_rejects_duplicates():
    with pytest.raises(FeatureNameError, match="twice") as info:
        resolve_features("cor_0,ent_90,cor_0")
    assert "cor_0" in str(info.value)


@pytest.mark.parametrize("spec", [[], "", " , "])
def test_resolve_rejects_no_features(spec):
    with pytest.raises(FeatureNameError, match="no features"):
        resolve_features(spec)


# --- block features -------------------------------------------------------------------------


def test_640x480_gives_300_blocks(photo_640x480):
    bf = block_features(photo_640x480)
    assert bf.values.shape == (300, 20)
    assert bf.values.dtype == np.float64
    assert bf.names == FEATURE_SETS["thesis"]
    assert (bf.grid.rows, bf.grid.cols, bf.grid.n_blocks) == (15, 20, 300)
    assert bf.grid.origins_xy()[21].tolist() == [32, 32]
    assert np.isfinite(bf.values).all()


@pytest.mark.parametrize("block_index", [0, 37, 150, 279, 299])
def test_thesis_features_equal_mahotas_of_the_block(photo_640x480, block_index):
    bf = block_features(photo_640x480)
    q = quantise_by_hand(photo_640x480, 8)
    r, c = divmod(block_index, 20)
    expected = reference_block_features(q[32 * r : 32 * r + 32, 32 * c : 32 * c + 32])
    got = dict(zip(bf.names, bf.values[block_index], strict=True))
    assert got == pytest.approx({name: expected[name] for name in bf.names}, rel=1e-9, abs=1e-12)


@pytest.mark.parametrize(
    ("levels", "distance", "equalise"), [(8, 1, True), (16, 2, True), (8, 1, False)]
)
def test_full_features_equal_mahotas_of_the_block(photo_640x480, levels, distance, equalise):
    bf = block_features(photo_640x480, 32, levels, distance, "full", equalise_histogram=equalise)
    assert bf.values.shape == (300, 84)
    q = quantise_by_hand(photo_640x480, levels, equalise)
    for block_index in (3, 199):  # one block of camera, one of gravel (x >= 512)
        r, c = divmod(block_index, 20)
        expected = reference_block_features(q[32 * r : 32 * r + 32, 32 * c : 32 * c + 32], distance)
        got = dict(zip(bf.names, bf.values[block_index], strict=True))
        # mcc near 0 loses digits to the square root; elsewhere the match is to 1e-9.
        assert got == pytest.approx(expected, rel=1e-9, abs=1e-9)


def test_named_features_in_the_order_asked(photo_640x480):
    names = ["mcc_90", "ent_mean", "con_range"]
    bf = block_features(photo_640x480, 64, features=names)
    assert bf.names == tuple(names)
    assert bf.values.shape == (70, 3)  # 7 rows x 10 columns of 64 px blocks
    q = quantise_by_hand(photo_640x480, 8)
    expected = reference_block_features(q[64:128, 128:192])  # block 12: row 1, column 2
    assert bf.values[12].tolist() == pytest.approx([expected[n] for n in names], rel=1e-9)


# --- errors ---------------------------------------------------------------------------------


def test_block_features_rejects_colour(photo_640x480):
    colour = np.dstack([photo_640x480] * 3)
    with pytest.raises(ImageInputError, match=r"\(480, 640, 3\)") as info:
        block_features(colour)
    assert "to_grey" in str(info.value)


def test_block_features_rejects_16_bit(photo_640x480):
    with pytest.raises(ImageInputError, match="16-bit"):
        block_features(photo_640x480.astype(np.uint16) * 256)


def test_block_features_rejects_block_larger_than_image(photo_640x480):
    with pytest.raises(ImageInputError, match=r"block size 512 px .* \(640 x 480 px\)"):
        block_features(photo_640x480, block=512)


def test_block_features_rejects_unknown_feature(photo_640x480):
    with pytest.raises(FeatureNameError, match="'contrast_0'"):
        block_features(photo_640x480, features=["contrast_0"])


def test_block_features_rejects_duplicate_features(photo_640x480):
    with pytest.raises(FeatureNameError, match="twice"):
        block_features(photo_640x480, features=["asm_0", "asm_0"])


def test_block_features_rejects_empty_feature_list(photo_640x480):
    with pytest.raises(FeatureNameError, match="no features"):
        block_features(photo_640x480, features=[])
