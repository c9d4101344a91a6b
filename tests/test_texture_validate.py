"""Tests of texture._validate: one test per error branch, each checking type and message.

The public functions that call these checks have their own tests of the same messages
(test_preprocess.py, test_glcm.py, test_knn.py, test_analysis.py, test_model.py).
"""

from __future__ import annotations

import numpy as np
import pytest

from texture import _validate
from texture.errors import DatasetError, ImageInputError, ModelError, ParameterError

GREY = np.zeros((4, 5), dtype=np.uint8)

# --- images ------------------------------------------------------------------------------------


def test_check_u8_accepts_grey_and_colour():
    _validate.check_u8(GREY, "image")
    _validate.check_u8(np.zeros((4, 5, 3), dtype=np.uint8), "image")


def test_check_u8_rejects_a_non_array():
    with pytest.raises(ImageInputError, match="photo must be a numpy array, got list"):
        _validate.check_u8([[0, 1]], "photo")


def test_check_u8_rejects_16_bit_with_the_remedy():
    with pytest.raises(ImageInputError, match=r"photo is 16-bit; convert it to 8-bit first"):
        _validate.check_u8(np.zeros((2, 2), dtype=np.uint16), "photo")


def test_check_u8_rejects_another_dtype():
    with pytest.raises(ImageInputError, match=r"photo has dtype float32; an 8-bit \(uint8\)"):
        _validate.check_u8(np.zeros((2, 2), dtype=np.float32), "photo")


def test_check_u8_rejects_an_empty_image():
    with pytest.raises(ImageInputError, match=r"photo is empty \(shape \(0, 3\)\)"):
        _validate.check_u8(np.zeros((0, 3), dtype=np.uint8), "photo")


def test_check_grey_u8_rejects_colour_naming_the_remedy():
    with pytest.raises(ImageInputError, match=r"image has shape \(4, 5, 3\); .* texture\.to_grey"):
        _validate.check_grey_u8(np.zeros((4, 5, 3), dtype=np.uint8))


@pytest.mark.parametrize("levels", [1, 257])
def test_check_levels_rejects_levels_outside_2_to_256(levels):
    _validate.check_levels(2)
    _validate.check_levels(256)
    with pytest.raises(ImageInputError, match=f"levels = {levels} is out of range; use 2 to 256"):
        _validate.check_levels(levels)


def test_check_quantised_accepts_values_below_levels():
    _validate.check_quantised(np.array([[0, 3], [2, 1]]), 4)


@pytest.mark.parametrize(
    ("image", "shape"), [([[0, 1]], "None"), (np.zeros((2, 2, 1), dtype=int), r"\(2, 2, 1\)")]
)
def test_check_quantised_rejects_what_is_not_a_2d_array(image, shape):
    with pytest.raises(ImageInputError, match=rf"must be a 2-D array, got shape {shape}"):
        _validate.check_quantised(image, 4)


def test_check_quantised_rejects_non_integer_levels():
    with pytest.raises(ImageInputError, match="dtype float64; grey levels must be integers"):
        _validate.check_quantised(np.zeros((2, 2)), 4)


def test_check_quantised_rejects_levels_out_of_range():
    with pytest.raises(ImageInputError, match="levels = 300 is out of range"):
        _validate.check_quantised(np.zeros((2, 2), dtype=int), 300)


@pytest.mark.parametrize(("low", "high"), [(0, 4), (-1, 2)])
def test_check_quantised_rejects_values_outside_0_to_levels_minus_1(low, high):
    image = np.array([[low, high]])
    with pytest.raises(ImageInputError, match=rf"values {low} \.\. {high}, outside 0 \.\. 3"):
        _validate.check_quantised(image, 4)


# --- neighbours, folds, samples ----------------------------------------------------------------


@pytest.mark.parametrize("k", [0, 6])
@pytest.mark.parametrize("error", [ParameterError, DatasetError, ModelError])
def test_check_k_rejects_k_outside_1_to_n_minus_1_with_the_callers_error(k, error):
    _validate.check_k(5, 6, error)
    with pytest.raises(error, match=f"k = {k} must be at least 1 and below the 6 samples"):
        _validate.check_k(k, 6, error)


@pytest.mark.parametrize("error", [ParameterError, DatasetError])
def test_check_folds_rejects_fewer_than_two_with_the_callers_error(error):
    _validate.check_folds(2, error)
    with pytest.raises(error, match="folds = 1: cross-validation needs at least 2 folds"):
        _validate.check_folds(1, error)


def test_as_samples_makes_a_1d_array_one_column_of_float64():
    X = _validate.as_samples([1, 2, 3])
    assert X.dtype == np.float64 and X.shape == (3, 1)


def test_check_samples_returns_float_columns_and_label_array():
    X, y = _validate.check_samples([1, 2, 3], [0, 1, 0], 1)
    assert X.shape == (3, 1) and X.dtype == np.float64 and y.tolist() == [0, 1, 0]


def test_check_samples_rejects_labels_of_another_length():
    with pytest.raises(ParameterError, match=r"samples \(3, 1\) and labels \(2,\) do not match"):
        _validate.check_samples([1, 2, 3], [0, 1], 1)


def test_check_samples_rejects_k_as_large_as_the_data():
    with pytest.raises(ParameterError, match="k = 3 must be at least 1 and below the 3 samples"):
        _validate.check_samples([1, 2, 3], [0, 1, 0], 3)


def test_check_samples_rejects_non_finite_samples():
    with pytest.raises(ParameterError, match=r"^samples hold NaN or infinite values$"):
        _validate.check_samples([1, np.nan, 3], [0, 1, 0], 1)


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_check_finite_names_what_holds_the_bad_value(bad):
    _validate.check_finite(np.ones(3), "test samples")
    with pytest.raises(ParameterError, match=r"^test samples hold NaN or infinite values$"):
        _validate.check_finite(np.array([1.0, bad]), "test samples")
