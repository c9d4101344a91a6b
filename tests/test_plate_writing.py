"""Tests of writing and glare on upright plate crops (vision.plate.writing): the noise
estimate, the marks found (and the shortcut that spares the median where there can be
none), lines of writing, and glare on crops drawn by hand."""

import cv2
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from test_doorplate import plate_image

from vision.plate import Advice, PlateParams
from vision.plate.writing import glare, inner_of, lines_of, noise_sigma, writing


def crop(text=("DR. ANA LI",), noise=2.0, seed=0, **kw) -> np.ndarray:
    """A plate's inside as step 5 looks at it: a drawn plate shrunk to 120 x 48, noisy."""
    img = cv2.resize(plate_image(text, **kw), (120, 48), interpolation=cv2.INTER_AREA)
    rng = np.random.default_rng(seed)
    return inner_of(np.clip(img + rng.normal(0, noise, img.shape), 0, 255).astype(np.uint8))


def writing_in_full(inner: np.ndarray, noise: float) -> tuple[np.ndarray, float]:
    """writing() without its shortcut: the median everywhere."""
    k = max(5, round(0.3 * inner.shape[0]) | 1)
    depth = cv2.medianBlur(inner, k).astype(np.float32) - inner
    ink = (depth > max(4.0 * noise, 8.0)).astype(np.uint8)
    n, labels, stats, _ = cv2.connectedComponentsWithStats(ink, connectivity=8)
    if n <= 1:
        return np.zeros_like(ink), 0.0
    h, w = inner.shape
    x0, y0 = stats[:, cv2.CC_STAT_LEFT], stats[:, cv2.CC_STAT_TOP]
    x1, y1 = x0 + stats[:, cv2.CC_STAT_WIDTH], y0 + stats[:, cv2.CC_STAT_HEIGHT]
    deep = np.bincount(labels[depth >= max(8.0 * noise, 16.0)], minlength=n) > 0
    tall = stats[:, cv2.CC_STAT_HEIGHT] >= max(3.0, 0.12 * h)
    good = (x0 > 0) & (y0 > 0) & (x1 < w) & (y1 < h) & (stats[:, cv2.CC_STAT_AREA] >= 4)
    good &= deep & tall
    good[0] = False
    mask = good[labels].astype(np.uint8)
    return mask, float(mask.mean())


def test_inner_is_the_crop_clear_of_its_outline():
    c = np.zeros((48, 120), np.uint8)
    assert inner_of(c).shape == (40, 110)
    assert inner_of(c).base is c  # a view


@settings(max_examples=50, deadline=None)
@given(st.integers(0, 10_000), st.integers(1, 60), st.integers(2, 90), st.floats(0, 30))
def test_noise_is_the_upper_median_absolute_step(seed, h, w, sigma):
    rng = np.random.default_rng(seed)
    img = np.clip(128 + rng.normal(0, sigma, (h, w)), 0, 255).astype(np.uint8)
    steps = np.abs(np.diff(img.astype(np.float32), axis=1)).ravel()
    expected = float(np.partition(steps, len(steps) // 2)[len(steps) // 2]) / 0.954
    view = np.pad(img, 3)[3:-3, 3:-3]  # a view into a larger image, as the detector gives
    assert noise_sigma(view) == expected


def test_noise_of_white_noise_is_its_sigma():
    rng = np.random.default_rng(1)
    img = np.clip(128 + rng.normal(0, 6.0, (200, 300)), 0, 255).astype(np.uint8)
    # whole grey levels: the median step is 0.954 sigma to within a level
    assert noise_sigma(img) == pytest.approx(6.0, abs=1.0)
    assert noise_sigma(img[:, :1]) == 0.0


def test_writing_is_found_on_a_plate_and_none_on_a_blank_one():
    marks, ink = writing(crop(), 2.0)
    assert marks.dtype == np.uint8 and set(np.unique(marks)) == {0, 1}
    assert 0.02 < ink < 0.4
    marks, ink = writing(crop(text=()), 2.0)
    assert ink == 0.0 and not marks.any() and marks.shape == (40, 110)


def test_a_smooth_shadow_is_no_writing():
    yy, xx = np.mgrid[0:40, 0:110]
    shade = (200 - 60 * np.exp(-((xx - 50) ** 2 + (yy - 20) ** 2) / 400.0)).astype(np.uint8)
    assert writing(shade, 1.0)[1] == 0.0


@settings(max_examples=60, deadline=None)
@given(
    seed=st.integers(0, 10_000),
    text=st.sampled_from([(), ("DR. ANA LI",), ("LI", "2.01")]),
    noise=st.floats(0.0, 8.0),
    ink=st.integers(20, 215),
    border=st.sampled_from([0.0, 0.1]),
    blob=st.booleans(),
)
def test_the_shortcut_never_changes_the_writing(seed, text, noise, ink, border, blob):
    inner = crop(text, noise=noise, seed=seed, ink=ink, border=border)
    if blob:  # a dark smudge: deep below the local maximum, not always below the median
        rng = np.random.default_rng(seed)
        y, x = rng.integers(0, inner.shape[0]), rng.integers(0, inner.shape[1])
        inner = inner.copy()
        cv2.circle(inner, (int(x), int(y)), int(rng.integers(1, 15)), int(ink), -1)
    for sigma in (0.5, noise, 4.0, 40.0):
        got, want = writing(inner, sigma), writing_in_full(inner, sigma)
        assert np.array_equal(got[0], want[0]) and got[1] == want[1]


def test_lines_of_writing_join_accents_and_drop_them_alone():
    marks = np.zeros((40, 100), np.uint8)
    marks[10:20, 30:60] = 1  # a line of capitals
    marks[7:9, 40:44] = 1  # an accent above it, 1 row apart: part of the line
    marks[26:34, 45:70] = 1  # a second line, right of the centre
    marks[37:38, 10:12] = 1  # a speck: under 0.4 of the tallest line
    # each line spans, centred, the columns of its farther end from the centre (50)
    assert lines_of(marks) == [(7, 19, 30.5, 69.5), (26, 33, 30.5, 69.5)]
    assert lines_of(np.zeros((5, 5), np.uint8)) == []


def test_glare_over_a_line_of_writing_with_writing_beside_it_is_move():
    inner = np.full((40, 110), 200, np.uint8)
    marks = np.zeros_like(inner)
    marks[12:28, 10:100:4] = 1  # a line of letters
    inner[marks > 0] = 30
    inner[:, 40:70] = 255  # saturated over the line's height for 30 columns (1.9 lines)
    marks[:, 40:70] = 0
    check = glare(inner, marks, PlateParams())
    assert check.glare and check.advice is Advice.MOVE
    assert check.hidden_run == pytest.approx(30 / 16)
    assert check.saturated_frac == pytest.approx(30 / 110)


def test_a_short_saturated_stretch_is_no_glare():
    inner = np.full((40, 110), 200, np.uint8)
    marks = np.zeros_like(inner)
    marks[12:28, 10:100:4] = 1
    inner[:, 50:60] = 255  # 10 columns: a word space, not hidden letters
    check = glare(inner, marks, PlateParams())
    assert not check.glare and check.hidden_run == pytest.approx(10 / 16)
