"""Tests of vision's argument checks (vision._validate): the predicates' truth tables, and one
test per error branch, each with the error class its caller names and the message it gives."""

import math

import numpy as np
import pytest

from vision._validate import (
    is_number,
    is_whole,
    measure,
    number,
    positive,
    px_at_least,
    whole_px,
)
from vision.errors import CameraModelError, ParameterError


@pytest.mark.parametrize(
    ("value", "expected"),
    [
        *((v, True) for v in (3, 2.5, np.float32(1.5), np.float64(-1.0), math.nan)),
        *((v, False) for v in (True, False, "3", None, np.int64(3))),
    ],
)
def test_is_number(value, expected):
    # as in the checks this replaced, numpy integers do not count as numbers
    assert is_number(value) is expected


@pytest.mark.parametrize(
    ("value", "expected"),
    [
        *((v, True) for v in (3, -2, np.int64(3), np.uint8(7))),
        *((v, False) for v in (3.0, True, "3", None)),
    ],
)
def test_is_whole(value, expected):
    assert is_whole(value) is expected


def test_number_accepts_a_number_and_rejects_anything_else():
    number(np.float32(0.5), "fx")
    with pytest.raises(ParameterError, match=r"^fx = True must be a number$"):
        number(True, "fx")


def test_number_raises_the_callers_error():
    with pytest.raises(CameraModelError, match=r"^fx = '600' must be a number$"):
        number("600", "fx", CameraModelError)


def test_positive_rejects_what_is_not_a_number():
    with pytest.raises(ParameterError, match=r"^width_m = None must be a number$"):
        positive(None, "width_m")


@pytest.mark.parametrize("value", [0, -1.5, math.inf, math.nan])
def test_positive_rejects_zero_negative_and_non_finite(value):
    with pytest.raises(ParameterError, match=r"^width_m = .*: use a positive number$"):
        positive(value, "width_m")
    positive(0.01, "width_m")


def test_whole_px_rejects_a_fraction_or_a_bool():
    whole_px(np.int32(-4), "width_px")
    for value in (640.0, True):
        with pytest.raises(CameraModelError, match="must be a whole number of pixels"):
            whole_px(value, "width_px", CameraModelError)


def test_px_at_least_gives_an_int():
    got = px_at_least(np.int64(3), "nms_px", 1)
    assert got == 3 and type(got) is int


def test_px_at_least_rejects_what_is_not_whole():
    with pytest.raises(ParameterError, match=r"^nms_px = 2.5; give a whole number of pixels >= 1$"):
        px_at_least(2.5, "nms_px", 1)


def test_px_at_least_rejects_a_value_below_the_least():
    expected = r"^border_px = -1; give a whole number of pixels >= 0$"
    with pytest.raises(ParameterError, match=expected):
        px_at_least(-1, "border_px", 0)


def test_measure_takes_what_float_takes():
    assert measure("2.5", "size_m", "give a size") == 2.5
    assert measure(0, "size_px", "give a size", allow_zero=True) == 0.0


def test_measure_rejects_what_is_not_a_number():
    with pytest.raises(CameraModelError, match=r"^dpi = 'x' is not a number; give dpi$") as info:
        measure("x", "dpi", "give dpi", error=CameraModelError)
    assert isinstance(info.value.__cause__, ValueError)


@pytest.mark.parametrize("value", [0.0, -1.0, math.inf, math.nan])
def test_measure_rejects_zero_negative_and_non_finite(value):
    with pytest.raises(ParameterError, match=r"must be finite and > 0; give a size$"):
        measure(value, "size_m", "give a size")


@pytest.mark.parametrize("value", [-0.5, math.inf])
def test_measure_with_zero_allowed_rejects_negative_and_non_finite(value):
    with pytest.raises(ParameterError, match=r"must be finite and >= 0; give a size$"):
        measure(value, "size_px", "give a size", allow_zero=True)
