"""Tests of outline verification (vision.plate.verify): the percentile it uses against numpy's,
the upright warp, the quick look that turns down blank hypotheses, and the measures and score
of a drawn plate against a blank panel and a dark one."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from test_doorplate import place, plate_image

from vision.corners import sobel_sums
from vision.plate import PlateParams
from vision.plate.verify import CROP, Measures, blank, inspect, percentile, score, warp

QUAD = np.array([[180.0, 140.0], [420.0, 160.0], [420.0, 240.0], [180.0, 262.0]])
PARAMS = PlateParams()


@settings(max_examples=100, deadline=None)
@given(
    st.lists(st.integers(0, 255), min_size=1, max_size=300),
    st.sampled_from([0, 1, 20, 50, 90, 99.5, 100]),
)
def test_percentile_is_numpys_to_the_last_bit(values, q):
    a = np.array(values, np.uint8).reshape(1, -1)
    assert percentile(a, q) == float(np.percentile(a, q))


def test_warp_puts_the_outline_on_the_crops_edges():
    img = np.zeros((100, 200), np.uint8)
    img[20:60, 40:140] = 200  # pixels 40-139 x 20-59: the outline at 39.5 .. 139.5, 19.5 .. 59.5
    quad = np.array([[39.5, 19.5], [139.5, 19.5], [139.5, 59.5], [39.5, 59.5]])
    crop = warp(img, quad, (50, 20), None)
    assert crop.shape == (20, 50) and (crop == 200).all()
    wider = warp(img, quad + np.array([[-2, 0], [2, 0], [2, 0], [-2, 0]]), (52, 20), None)
    assert (wider[:, 0] < 100).all() and (wider[:, 1:-1] == 200).all()


def test_a_blank_panel_is_blank_and_a_plate_is_not():
    assert blank(place(plate_image(text=(), border=0.0), QUAD.tolist()), QUAD, PARAMS)
    assert not blank(place(plate_image(), QUAD.tolist()), QUAD, PARAMS)


def test_a_saturated_panel_is_not_turned_down_as_blank():
    # glare may have washed its writing out: it is looked at closely
    img = place(plate_image(text=(), border=0.0, face=255), QUAD.tolist(), noise=0.0)
    assert not blank(img, QUAD, PARAMS)


def measures(img: np.ndarray) -> Measures:
    sx, sy = sobel_sums(img)
    return inspect(img, QUAD, sx, sy, PARAMS)


def test_a_drawn_plates_measures():
    m = measures(place(plate_image(border=0.05), QUAD.tolist()))
    assert m.support.shape == (4,) and m.support.min() >= 0.9
    assert m.contrast == pytest.approx(225 - 30, abs=25)  # the face against its border
    assert 0.02 < m.ink < 0.3 and m.clean > 0.95
    assert not m.glare.glare and m.glare.saturated_frac == 0.0
    assert score(m, PARAMS) > 0.9


def test_a_dark_panel_scores_low():
    # hardly lighter than the wall (110, mottled), and nothing on it
    m = measures(place(plate_image(text=(), border=0.0, face=115), QUAD.tolist()))
    assert m.contrast < PARAMS.min_contrast and m.ink == 0.0
    assert score(m, PARAMS) < score(measures(place(plate_image(), QUAD.tolist())), PARAMS)


def test_a_score_is_support_times_contrast_times_cleanness():
    m = Measures(np.array([1.0, 1.0, 0.5, 0.5]), 20.0, 0.1, 0.8, None)  # type: ignore[arg-type]
    assert score(m, PARAMS) == pytest.approx(0.75 * (0.5 + 0.5 * 0.5) * 0.8)
    full = Measures(np.ones(4), 80.0, 0.1, 1.0, None)  # type: ignore[arg-type]
    assert score(full, PARAMS) == pytest.approx(1.0)


def test_the_verification_crop_is_a_plates_shape():
    assert CROP[0] / CROP[1] == 2.5
