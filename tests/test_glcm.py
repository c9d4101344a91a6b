"""Tests of texture.glcm: co-occurrence matrices of whole images and of blocks.

References: Haralick's (1973) Fig. 2 / the thesis's Fig. 4.2 counted by hand, scikit-image's
``graycomatrix`` and mahotas's ``cooccurence``, and pair counts worked out by hand.
"""

import mahotas
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from skimage.feature import graycomatrix

from texture import DIRECTIONS_DEG, ImageInputError, block_glcm, glcm
from texture.glcm import block_grid

FIG_4_2 = np.array([[0, 0, 1, 1], [0, 0, 1, 1], [0, 2, 2, 2], [2, 2, 3, 3]])

# scikit-image measures angles with the row axis pointing down, so its pi/4 pairs a pixel with
# the one below-right, which is Haralick's 135 degrees, and its 3*pi/4 is Haralick's 45 degrees.
# These are its angles in the order of DIRECTIONS_DEG = (0, 45, 90, 135).
SKIMAGE_ANGLES = [0.0, 3 * np.pi / 4, np.pi / 2, np.pi / 4]

# mahotas's directions 0, 1, 2, 3 are 0, 135, 90 and 45 degrees of our convention; for each of
# our directions, the mahotas direction index.
MAHOTAS_DIRECTION = {0: 0, 45: 3, 90: 2, 135: 1}


def skimage_glcm(image, levels, distance=1):
    """(4, levels, levels) symmetric counts in our direction order, from scikit-image."""
    P = graycomatrix(image, [distance], SKIMAGE_ANGLES, levels=levels, symmetric=True)
    return np.moveaxis(P[:, :, 0, :], -1, 0).astype(np.int64)


def mahotas_glcm(image, levels, distance=1):
    """(4, levels, levels) symmetric counts in our direction order, from mahotas."""
    out = []
    for deg in DIRECTIONS_DEG:
        cmat = np.zeros((levels, levels), dtype=np.int32)
        mahotas.features.texture.cooccurence(
            image, MAHOTAS_DIRECTION[deg], output=cmat, symmetric=True, distance=distance
        )
        out.append(cmat)
    return np.array(out, dtype=np.int64)


# --- hand-counted matrices ------------------------------------------------------------------


def test_fig_4_2_horizontal():
    P = glcm(FIG_4_2, 4, normed=False)
    np.testing.assert_array_equal(P[0], [[4, 2, 1, 0], [2, 4, 0, 0], [1, 0, 6, 1], [0, 0, 1, 2]])


def test_fig_4_2_diagonal_45_pairs_up_right():
    # One-way pairs (pixel, its up-right neighbour): (0,0) x2, (0,1), (1,1), (2,1) x2, (2,2) x2,
    # (3,2); each counted as (i, j) and (j, i).
    P = glcm(FIG_4_2, 4, normed=False)
    np.testing.assert_array_equal(P[1], [[4, 1, 0, 0], [1, 2, 2, 0], [0, 2, 4, 1], [0, 0, 1, 0]])


def test_fig_4_2_vertical():
    # One-way pairs (pixel, the one above): (0,0) x3, (1,1) x2, (2,0) x2, (2,1) x2, (2,2),
    # (3,2) x2.
    P = glcm(FIG_4_2, 4, normed=False)
    np.testing.assert_array_equal(P[2], [[6, 0, 2, 0], [0, 4, 2, 0], [2, 2, 2, 2], [0, 0, 2, 0]])


def test_fig_4_2_diagonal_135_pairs_up_left():
    # One-way pairs (pixel, its up-left neighbour): (0,0), (1,0), (1,1), (2,0) x3, (2,1),
    # (3,2) x2.
    P = glcm(FIG_4_2, 4, normed=False)
    np.testing.assert_array_equal(P[3], [[2, 1, 3, 0], [1, 2, 1, 0], [3, 1, 0, 2], [0, 0, 2, 0]])


def test_counts_are_int64_and_normed_is_float_summing_to_one():
    counts = glcm(FIG_4_2, 4, normed=False)
    assert counts.dtype == np.int64
    assert counts.shape == (4, 4, 4)
    P = glcm(FIG_4_2, 4)
    assert P.dtype == np.float64
    # 4 x 3 horizontal and vertical pairs, 3 x 3 diagonal ones, each counted twice.
    np.testing.assert_array_equal(counts.sum(axis=(1, 2)), [24, 18, 24, 18])
    np.testing.assert_allclose(P[0], np.array(counts[0]) / 24, rtol=0, atol=1e-15)
    np.testing.assert_allclose(P[1], np.array(counts[1]) / 18, rtol=0, atol=1e-15)


def test_distance_two_of_fig_4_2():
    # One-way horizontal pairs two apart: (0,1) x4 in rows 0 and 1, (0,2) and (2,2) in row 2,
    # (2,3) x2 in row 3.
    P = glcm(FIG_4_2, 4, distance=2, normed=False)
    np.testing.assert_array_equal(P[0], [[0, 4, 1, 0], [4, 0, 0, 0], [1, 0, 2, 2], [0, 0, 2, 0]])


@pytest.mark.parametrize(("height", "width"), [(32, 32), (7, 11)])
@pytest.mark.parametrize("distance", [1, 3])
def test_pair_counts_never_cross_the_border(height, width, distance):
    image = np.zeros((height, width), dtype=np.uint8)
    P = glcm(image, 2, distance=distance, normed=False)
    h, w, d = height, width, distance
    expected = [2 * h * (w - d), 2 * (h - d) * (w - d), 2 * (h - d) * w, 2 * (h - d) * (w - d)]
    np.testing.assert_array_equal(P[:, 0, 0], expected)
    assert P.sum() == sum(expected)


def test_large_image_counts_exactly():
    # 4096 x 4097 alternating columns 0, 1, 0, ...: the horizontal matrix has 2**24 pairs (more
    # than a float32 histogram counts exactly), the vertical one just fewer.
    h, w = 4096, 4097
    image = np.tile((np.arange(w) % 2).astype(np.uint8), (h, 1))
    P = glcm(image, 2, normed=False)
    zeros, ones = (w + 1) // 2, w // 2  # columns holding 0 and 1
    # Horizontal and diagonal neighbours always differ; vertical ones are always equal.
    np.testing.assert_array_equal(P[0], [[0, h * (w - 1)], [h * (w - 1), 0]])
    np.testing.assert_array_equal(P[1], [[0, (h - 1) * (w - 1)], [(h - 1) * (w - 1), 0]])
    np.testing.assert_array_equal(P[2], [[2 * (h - 1) * zeros, 0], [0, 2 * (h - 1) * ones]])
    np.testing.assert_array_equal(P[3], [[0, (h - 1) * (w - 1)], [(h - 1) * (w - 1), 0]])


# --- reference libraries --------------------------------------------------------------------


@st.composite
def quantised_images(draw, max_side=12, max_levels=16):
    levels = draw(st.integers(2, max_levels))
    height = draw(st.integers(2, max_side))
    width = draw(st.integers(2, max_side))
    values = draw(
        st.lists(st.integers(0, levels - 1), min_size=height * width, max_size=height * width)
    )
    distance = draw(st.integers(1, min(height, width) - 1))
    image = np.array(values, dtype=np.uint8).reshape(height, width)
    return image, levels, distance


@settings(max_examples=60, deadline=None)
@given(quantised_images())
def test_matches_skimage_graycomatrix(case):
    image, levels, distance = case
    P = glcm(image, levels, distance=distance, normed=False)
    expected = skimage_glcm(image, levels, distance)
    # scikit-image steps round(d sin a), round(d cos a) pixels, so its diagonal neighbour at a
    # distance d > 1 is not Haralick's (d, d) one: compare its diagonals at d = 1 only.
    compared = [0, 1, 2, 3] if distance == 1 else [0, 2]
    np.testing.assert_array_equal(P[compared], expected[compared])


@settings(max_examples=60, deadline=None)
@given(quantised_images())
def test_matches_mahotas_cooccurence(case):
    image, levels, distance = case
    P = glcm(image, levels, distance=distance, normed=False)
    np.testing.assert_array_equal(P, mahotas_glcm(image, levels, distance))


@settings(max_examples=30, deadline=None)
@given(quantised_images())
def test_normed_matches_skimage_normed(case):
    image, levels, _ = case
    P = glcm(image, levels)
    expected = graycomatrix(image, [1], SKIMAGE_ANGLES, levels=levels, symmetric=True, normed=True)
    np.testing.assert_allclose(P, np.moveaxis(expected[:, :, 0, :], -1, 0), rtol=1e-12)


@pytest.mark.parametrize("levels", [100, 150, 256])
def test_many_levels_match_skimage(levels):
    image = np.random.default_rng(levels).integers(0, levels, size=(40, 33), dtype=np.uint8)
    np.testing.assert_array_equal(glcm(image, levels, normed=False), skimage_glcm(image, levels))


def test_accepts_any_integer_dtype():
    image = FIG_4_2.astype(np.int32)
    np.testing.assert_array_equal(glcm(image, 4, normed=False), skimage_glcm(FIG_4_2, 4))


# --- blocks ---------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("shape", "block_px", "levels", "distance"),
    [
        ((100, 70), 16, 8, 1),  # remainders at the right and the bottom
        ((64, 64), 4, 8, 2),
        ((96, 80), 8, 64, 1),  # 64 levels: 16 blocks per histogram call, 120 blocks
        ((300, 260), 5, 4, 1),  # 3120 blocks: several histogram calls
    ],
)
def test_block_glcm_equals_glcm_of_each_block(shape, block_px, levels, distance):
    rng = np.random.default_rng(sum(shape) + block_px)
    image = rng.integers(0, levels, size=shape, dtype=np.uint8)
    P, grid = block_glcm(image, levels, block_px, distance, normed=False)
    rows, cols = shape[0] // block_px, shape[1] // block_px
    assert (grid.rows, grid.cols, grid.n_blocks) == (rows, cols, rows * cols)
    assert grid.image_shape == shape
    assert P.shape == (rows * cols, 4, levels, levels)
    origins = grid.origins_xy()
    for n in range(rows * cols):
        r, c = divmod(n, cols)
        y, x = r * block_px, c * block_px
        assert origins[n].tolist() == [x, y]
        crop = image[y : y + block_px, x : x + block_px]
        np.testing.assert_array_equal(P[n], mahotas_glcm(crop, levels, distance))


def test_block_glcm_normed_per_block():
    image = np.random.default_rng(7).integers(0, 8, size=(64, 96), dtype=np.uint8)
    P, grid = block_glcm(image, 8, 32)
    assert grid.n_blocks == 6
    assert P.dtype == np.float64
    np.testing.assert_allclose(P.sum(axis=(2, 3)), 1.0, rtol=1e-12)
    crop = image[32:64, 64:96]  # block 5: row 1, column 2
    # 32 * 31 horizontal pairs, each counted twice, as the thesis has it.
    expected = skimage_glcm(crop, 8)[0] / (2 * 32 * 31)
    np.testing.assert_allclose(P[5, 0], expected, rtol=1e-12)


def test_block_grid_origins():
    grid = block_grid((480, 640), 32)
    assert (grid.rows, grid.cols, grid.n_blocks) == (15, 20, 300)
    origins = grid.origins_xy()
    assert origins.shape == (300, 2)
    assert origins[0].tolist() == [0, 0]
    assert origins[1].tolist() == [32, 0]
    assert origins[20].tolist() == [0, 32]
    assert origins[-1].tolist() == [608, 448]


# --- errors ---------------------------------------------------------------------------------


def test_rejects_a_colour_array():
    with pytest.raises(ImageInputError, match=r"2-D array, got shape \(4, 4, 3\)"):
        glcm(np.zeros((4, 4, 3), dtype=np.uint8), 4)


def test_rejects_float_grey_levels():
    with pytest.raises(ImageInputError, match="float64"):
        glcm(np.zeros((4, 4)), 4)


@pytest.mark.parametrize("levels", [1, 300])
def test_rejects_levels_out_of_range(levels):
    with pytest.raises(ImageInputError, match=f"levels = {levels}"):
        glcm(np.zeros((4, 4), dtype=np.uint8), levels)


def test_rejects_values_of_more_levels():
    image = FIG_4_2.copy()
    image[0, 0] = 4
    with pytest.raises(ImageInputError, match=r"values 0 \.\. 4, outside 0 \.\. 3"):
        glcm(image, 4)


def test_rejects_negative_values():
    image = FIG_4_2.copy()
    image[0, 0] = -1
    with pytest.raises(ImageInputError, match=r"values -1 \.\. 3"):
        glcm(image, 4)


@pytest.mark.parametrize("distance", [0, 4])
def test_rejects_distance_leaving_no_pairs(distance):
    with pytest.raises(ImageInputError, match=f"distance {distance} px") as info:
        glcm(FIG_4_2, 4, distance=distance)
    assert "1 to 3" in str(info.value)


def test_block_rejects_block_too_small():
    with pytest.raises(ImageInputError, match="block size 1 px"):
        block_glcm(np.zeros((8, 8), dtype=np.uint8), 2, block_px=1)


def test_block_rejects_block_larger_than_image():
    with pytest.raises(ImageInputError, match=r"block size 64 px .* \(40 x 30 px\)"):
        block_glcm(np.zeros((30, 40), dtype=np.uint8), 2, block_px=64)


def test_block_rejects_distance_of_a_block():
    with pytest.raises(ImageInputError, match=r"distance 8 px .* 8 x 8 px"):
        block_glcm(np.zeros((16, 16), dtype=np.uint8), 2, block_px=8, distance=8)
