"""Tests of texture.preprocess: grey conversion, histogram equalisation and quantisation.

Expected values are worked out by hand: the BT.601 luma weights OpenCV uses for BGR -> grey,
the equalisation of an image with a few equally frequent grey values, and floor(v * Ng / 256).
"""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from texture import ImageInputError, equalise, preprocess, quantise, to_grey

# --- to_grey --------------------------------------------------------------------------------


def test_to_grey_bgr_uses_luma_weights():
    # BGR pixels: blue, green, red and (B, G, R) = (10, 20, 30).
    bgr = np.array([[[255, 0, 0], [0, 255, 0], [0, 0, 255], [10, 20, 30]]], dtype=np.uint8)
    # Y = 0.114 B + 0.587 G + 0.299 R, rounded: 29.07, 149.685, 76.245, 21.85.
    assert to_grey(bgr).tolist() == [[29, 150, 76, 22]]


def test_to_grey_bgra_ignores_alpha():
    bgra = np.array([[[255, 0, 0, 0], [0, 0, 255, 255]]], dtype=np.uint8)
    grey = to_grey(bgra)
    assert grey.dtype == np.uint8
    assert grey.tolist() == [[29, 76]]


def test_to_grey_returns_grey_input_itself():
    grey = np.arange(12, dtype=np.uint8).reshape(3, 4)
    assert to_grey(grey) is grey


def test_to_grey_rejects_two_channels():
    with pytest.raises(ImageInputError, match=r"\(4, 5, 2\)"):
        to_grey(np.zeros((4, 5, 2), dtype=np.uint8))


def test_rejects_non_array():
    with pytest.raises(ImageInputError, match="got list"):
        to_grey([[0, 1], [2, 3]])


def test_rejects_16_bit_with_remedy():
    with pytest.raises(ImageInputError, match="16-bit") as info:
        to_grey(np.zeros((4, 4), dtype=np.uint16))
    assert "8-bit" in str(info.value)


def test_rejects_other_dtype():
    with pytest.raises(ImageInputError, match="float64"):
        to_grey(np.zeros((4, 4), dtype=np.float64))


def test_rejects_empty_image():
    with pytest.raises(ImageInputError, match=r"empty \(shape \(0, 4\)\)"):
        to_grey(np.zeros((0, 4), dtype=np.uint8))


def test_quantise_rejects_colour_naming_shape_and_remedy():
    with pytest.raises(ImageInputError, match=r"\(6, 7, 3\)") as info:
        quantise(np.zeros((6, 7, 3), dtype=np.uint8))
    assert "to_grey" in str(info.value)


def test_image_input_error_is_a_value_error():
    with pytest.raises(ValueError):
        to_grey(np.zeros((2, 2), dtype=np.int32))


# --- equalise -------------------------------------------------------------------------------


def test_equalise_four_equally_frequent_values():
    # Cumulative counts 1, 2, 3, 4 of 4 pixels, minimum 1: (cdf - 1) * 255 / 3.
    image = np.array([[0, 100], [200, 255]], dtype=np.uint8)
    assert equalise(image).tolist() == [[0, 85], [170, 255]]


def test_equalise_two_values_spread_to_the_full_range():
    image = np.array([[10, 10, 20], [20, 10, 20]], dtype=np.uint8)
    assert equalise(image).tolist() == [[0, 0, 255], [255, 0, 255]]


def test_equalise_rejects_colour():
    with pytest.raises(ImageInputError, match=r"\(3, 3, 3\)"):
        equalise(np.zeros((3, 3, 3), dtype=np.uint8))


# --- quantise -------------------------------------------------------------------------------


def test_quantise_eight_levels_bins_of_32():
    values = np.arange(256, dtype=np.uint8).reshape(16, 16)
    q = quantise(values, 8)
    assert q.dtype == np.uint8
    # 0-31 -> 0, 32-63 -> 1, ..., 224-255 -> 7.
    assert q.ravel().tolist() == [v // 32 for v in range(256)]


@settings(max_examples=40, deadline=None)
@given(levels=st.integers(2, 256))
def test_quantise_equal_width_bins(levels):
    values = np.arange(256, dtype=np.uint8).reshape(1, 256)
    expected = [int(np.floor(v * levels / 256)) for v in range(256)]
    q = quantise(values, levels)
    assert q.ravel().tolist() == expected
    assert q.max() == levels - 1


@pytest.mark.parametrize("levels", [1, 257])
def test_quantise_rejects_levels_out_of_range(levels):
    with pytest.raises(ImageInputError, match=f"levels = {levels}"):
        quantise(np.zeros((2, 2), dtype=np.uint8), levels)


# --- preprocess -----------------------------------------------------------------------------


def test_preprocess_equalises_then_quantises():
    image = np.array([[0, 100], [200, 255]], dtype=np.uint8)
    # Equalised to 0, 85, 170, 255 (above), then floor(v * 8 / 256).
    assert preprocess(image, 8).tolist() == [[0, 2], [5, 7]]


def test_preprocess_without_equalisation_only_quantises():
    image = np.array([[0, 100], [200, 255]], dtype=np.uint8)
    assert preprocess(image, 8, equalise_histogram=False).tolist() == [[0, 3], [6, 7]]


def test_preprocess_accepts_bgr():
    # Two grey values (29 and 76 after conversion), equalised to 0 and 255.
    bgr = np.array([[[255, 0, 0], [0, 0, 255]]], dtype=np.uint8)
    assert preprocess(bgr, 4).tolist() == [[0, 3]]


def test_preprocess_rejects_16_bit():
    with pytest.raises(ImageInputError, match="16-bit"):
        preprocess(np.zeros((4, 4), dtype=np.uint16))
