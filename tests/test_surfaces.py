"""Tests of navigation.sim.surfaces: procedural carpet and ceiling textures, the photo model."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from navigation.errors import ArgumentTypeError, NavigationError, UsageError
from navigation.sim.surfaces import SURFACES, carpet, ceiling_tiles, photograph

GENERATORS = [carpet, ceiling_tiles]
SEEDS = range(8)


def rng(seed: int) -> np.random.Generator:
    return np.random.default_rng(seed)


def lag1_correlation(image: np.ndarray) -> float:
    """Correlation coefficient of horizontally adjacent pixels of the whole image."""
    x = image.astype(np.float64)
    left, right = x[:, :-1] - x.mean(), x[:, 1:] - x.mean()
    return float(np.sum(left * right) / np.sqrt(np.sum(left**2) * np.sum(right**2)))


def dark_line_centres(profile: np.ndarray) -> np.ndarray:
    """Sub-pixel centres of the dips of ``profile`` that go clearly below its median.

    A dip is a run of values below halfway from the median to the minimum; its centre is the
    centroid of its depth below that level. Dips touching either end are dropped, as their centre
    may lie outside the profile.
    """
    level = 0.5 * (np.median(profile) + profile.min())
    dark = np.flatnonzero(profile < level)
    runs = np.split(dark, np.flatnonzero(np.diff(dark) > 1) + 1)
    inner = [run for run in runs if run[0] > 0 and run[-1] < profile.size - 1]
    return np.array([np.average(run, weights=level - profile[run]) for run in inner])


def wrap_jump_ratio(image: np.ndarray, axis: int) -> float:
    """RMS step across the wrap-around edge over the RMS step between neighbouring pixels."""
    x = image.astype(np.float64)
    inner = np.diff(x, axis=axis)
    across = np.take(x, 0, axis=axis) - np.take(x, -1, axis=axis)
    return float(np.sqrt(np.mean(across**2) / np.mean(inner**2)))


# --- shape, dtype, determinism -------------------------------------------------------------


@pytest.mark.parametrize("generate", GENERATORS)
def test_shape_and_dtype(generate):
    image = generate(48, 80, rng(0))
    assert image.shape == (48, 80)
    assert image.dtype == np.uint8
    photo = photograph(image, rng(1))
    assert photo.shape == (48, 80)
    assert photo.dtype == np.uint8


@settings(max_examples=25, deadline=None)
@given(
    generate=st.sampled_from(GENERATORS),
    height_px=st.integers(1, 40),
    width_px=st.integers(1, 40),
    px_per_m=st.floats(50.0, 2000.0),
    seed=st.integers(0, 2**32 - 1),
)
def test_any_size_and_scale_gives_that_size_deterministically(
    generate, height_px, width_px, px_per_m, seed
):
    first = generate(height_px, width_px, rng(seed), px_per_m=px_per_m)
    again = generate(height_px, width_px, rng(seed), px_per_m=px_per_m)
    assert first.shape == (height_px, width_px)
    assert first.dtype == np.uint8
    np.testing.assert_array_equal(first, again)


@pytest.mark.parametrize("generate", GENERATORS)
def test_same_seed_same_image_different_seed_different_image(generate):
    np.testing.assert_array_equal(generate(64, 96, rng(3)), generate(64, 96, rng(3)))
    assert not np.array_equal(generate(64, 96, rng(3)), generate(64, 96, rng(4)))
    shared = rng(5)
    assert not np.array_equal(generate(64, 96, shared), generate(64, 96, shared))


def test_photograph_is_deterministic_and_leaves_its_input_alone():
    surface = ceiling_tiles(64, 96, rng(0))
    before = surface.copy()
    np.testing.assert_array_equal(photograph(surface, rng(1)), photograph(surface, rng(1)))
    assert not np.array_equal(photograph(surface, rng(1)), photograph(surface, rng(2)))
    np.testing.assert_array_equal(surface, before)


def test_surfaces_maps_floor_to_carpet_and_ceiling_to_tiles():
    assert {"floor": carpet, "ceiling": ceiling_tiles} == SURFACES


# --- what the texture classifier relies on -------------------------------------------------


def test_carpet_is_much_less_correlated_between_neighbours_than_ceiling():
    floor = [lag1_correlation(carpet(240, 320, rng(seed))) for seed in SEEDS]
    ceiling = [lag1_correlation(ceiling_tiles(240, 320, rng(seed))) for seed in SEEDS]
    assert max(floor) < min(ceiling)
    assert np.mean(ceiling) - np.mean(floor) > 0.3


def test_photographs_keep_carpet_less_correlated_than_ceiling():
    floor = [lag1_correlation(photograph(carpet(240, 320, rng(s)), rng(s + 99))) for s in SEEDS]
    ceiling = [
        lag1_correlation(photograph(ceiling_tiles(240, 320, rng(s)), rng(s + 99))) for s in SEEDS
    ]
    assert max(floor) < min(ceiling)


def test_ceiling_is_brighter_than_carpet():
    floor = [carpet(96, 128, rng(seed)).mean() for seed in SEEDS]
    ceiling = [ceiling_tiles(96, 128, rng(seed)).mean() for seed in SEEDS]
    assert max(floor) < min(ceiling)


def test_appearance_varies_between_calls():
    floor = [carpet(96, 128, rng(seed)).mean() for seed in SEEDS]
    ceiling = [ceiling_tiles(96, 128, rng(seed)).mean() for seed in SEEDS]
    assert np.ptp(floor) > 15.0
    assert np.ptp(ceiling) > 10.0


# --- geometry for the renderer -------------------------------------------------------------


@pytest.mark.parametrize(("px_per_m", "tile_m"), [(400.0, 0.6), (333.0, 0.3), (500.0, 0.25)])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_tile_seams_are_dark_lines_one_tile_apart(px_per_m, tile_m, seed):
    tile_px = tile_m * px_per_m
    side_px = int(3 * tile_px) + 8  # at least two seams away from the edges, whatever the offset
    image = ceiling_tiles(side_px, side_px, rng(seed), px_per_m=px_per_m, tile_m=tile_m)
    image = image.astype(np.float64)
    for profile in (image.mean(axis=0), image.mean(axis=1)):
        centres = dark_line_centres(profile)
        assert centres.size >= 2
        np.testing.assert_allclose(np.diff(centres), tile_px, atol=1.5)


def test_tile_offset_varies_between_calls():
    first_seam_px = [
        dark_line_centres(ceiling_tiles(64, 640, rng(seed)).mean(axis=0))[0] for seed in SEEDS
    ]
    assert np.ptp(first_seam_px) > 60.0


def test_carpet_tiles_seamlessly():
    # At close range the pile is smooth, so a break at the edge would show. One pair of rows or
    # columns is a small sample, hence the median over seeds.
    images = [carpet(128, 192, rng(seed), px_per_m=2000.0) for seed in range(5)]
    assert np.median([wrap_jump_ratio(image, axis=0) for image in images]) < 1.25
    assert np.median([wrap_jump_ratio(image, axis=1) for image in images]) < 1.25
    # The measure does detect a break: a crop that is not one period has one.
    crops = [carpet(128, 256, rng(seed), px_per_m=2000.0)[:, :192] for seed in range(5)]
    assert np.median([wrap_jump_ratio(crop, axis=1) for crop in crops]) > 1.8


def test_ceiling_of_whole_tiles_tiles_seamlessly():
    images = [ceiling_tiles(240, 480, rng(seed), px_per_m=400.0, tile_m=0.6) for seed in range(5)]
    assert np.median([wrap_jump_ratio(image, axis=0) for image in images]) < 1.25
    assert np.median([wrap_jump_ratio(image, axis=1) for image in images]) < 1.25
    crops = [ceiling_tiles(240, 600, rng(seed))[:, :480] for seed in range(5)]
    assert np.median([wrap_jump_ratio(crop, axis=1) for crop in crops]) > 1.8


# --- photograph -----------------------------------------------------------------------------


def flat(level: int, shape: tuple[int, int] = (60, 80)) -> np.ndarray:
    return np.full(shape, level, dtype=np.uint8)


def test_photograph_without_vignette_or_noise_lights_a_flat_surface_with_a_plane():
    photo = photograph(flat(100), rng(0), vignette=0.0, noise_sigma=0.0, gain_range=(1.0, 1.0))
    x = photo.astype(float)
    assert abs(x.mean() - 100.0) < 0.5
    assert np.abs(np.diff(x, n=2, axis=0)).max() <= 1.0
    assert np.abs(np.diff(x, n=2, axis=1)).max() <= 1.0
    assert np.ptp(x) <= 2 * 0.25 * 100.0 + 1.0


def test_photograph_vignette_darkens_the_corners():
    photo = photograph(flat(200), rng(0), vignette=0.5, noise_sigma=0.0, gain_range=(1.0, 1.0))
    x = photo.astype(float)
    corners = x[[0, 0, -1, -1], [0, -1, 0, -1]]
    assert corners.max() < 0.65 * 200.0
    assert abs(x[29:31, 39:41].mean() - 200.0) < 3.0


def test_photograph_gain_scales_the_brightness():
    photo = photograph(flat(100), rng(0), vignette=0.0, noise_sigma=0.0, gain_range=(0.5, 0.5))
    assert abs(photo.mean() - 50.0) < 0.5
    means = [
        photograph(flat(100), rng(seed), vignette=0.0, noise_sigma=0.0).mean() for seed in SEEDS
    ]
    assert 70.0 - 0.5 < min(means) < max(means) < 120.0 + 0.5


def test_photograph_noise_has_the_requested_sigma():
    surface = flat(128, (200, 200))
    clean = photograph(surface, rng(0), noise_sigma=0.0).astype(float)
    noisy = photograph(surface, rng(0), noise_sigma=5.0).astype(float)
    assert abs(np.std(noisy - clean) - 5.0) < 0.3


def test_photograph_clips_to_uint8_range():
    photo = photograph(flat(250), rng(0), vignette=0.0, noise_sigma=20.0, gain_range=(1.2, 1.2))
    assert photo.max() == 255
    assert photo.dtype == np.uint8


# --- argument errors ------------------------------------------------------------------------


@pytest.mark.parametrize("generate", GENERATORS)
@pytest.mark.parametrize(
    ("args", "kwargs", "error", "match"),
    [
        ((0, 10), {}, ValueError, r"height_px .* got 0"),
        ((10, -3), {}, ValueError, r"width_px .* got -3"),
        ((4.0, 10), {}, TypeError, r"height_px must be an integer .* got 4\.0"),
        ((10, True), {}, TypeError, r"width_px must be an integer"),
        ((10, 10), {"px_per_m": 0.0}, ValueError, r"px_per_m must be positive, got 0"),
        ((10, 10), {"px_per_m": -400.0}, ValueError, r"px_per_m must be positive, got -400"),
        ((10, 10), {"px_per_m": float("nan")}, ValueError, r"px_per_m must be finite"),
        ((10, 10), {"px_per_m": float("inf")}, ValueError, r"px_per_m must be finite"),
        ((10, 10), {"px_per_m": "400"}, TypeError, r"px_per_m must be a number"),
    ],
)
def test_surface_argument_errors(generate, args, kwargs, error, match):
    with pytest.raises(error, match=match):
        generate(*args, rng(0), **kwargs)


@pytest.mark.parametrize("generate", GENERATORS)
@pytest.mark.parametrize("bad_rng", [np.random.RandomState(0), 0, None])
def test_surface_rejects_anything_but_a_generator(generate, bad_rng):
    with pytest.raises(TypeError, match=r"default_rng"):
        generate(10, 10, bad_rng)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"tile_m": 0.0}, r"tile_m must be positive, got 0"),
        ({"tile_m": -0.6}, r"tile_m must be positive, got -0\.6"),
        ({"tile_m": 0.01}, r"tile_m \* px_per_m = 4 px is too small"),
        ({"tile_m": 0.6, "px_per_m": 10.0}, r"6 px is too small.*increase tile_m or px_per_m"),
    ],
)
def test_ceiling_tile_size_errors(kwargs, match):
    with pytest.raises(ValueError, match=match):
        ceiling_tiles(10, 10, rng(0), **kwargs)


@pytest.mark.parametrize(
    ("surface", "error", "match"),
    [
        ([[1, 2], [3, 4]], TypeError, r"surface must be a numpy array, got list"),
        (np.zeros((4, 4, 3), np.uint8), ValueError, r"shape \(4, 4, 3\).*cvtColor"),
        (np.zeros((0, 5), np.uint8), ValueError, r"non-empty .* shape \(0, 5\)"),
        (np.zeros((4, 4), np.float64), ValueError, r"must be uint8, got float64"),
        (np.zeros((4, 4), np.uint16), ValueError, r"must be uint8, got uint16"),
    ],
)
def test_photograph_rejects_bad_surfaces(surface, error, match):
    with pytest.raises(error, match=match):
        photograph(surface, rng(0))


@pytest.mark.parametrize(
    ("kwargs", "error", "match"),
    [
        ({"vignette": -0.1}, ValueError, r"vignette must be in \[0, 1\], got -0\.1"),
        ({"vignette": 1.5}, ValueError, r"vignette must be in \[0, 1\], got 1\.5"),
        ({"vignette": "0.3"}, TypeError, r"vignette must be a number"),
        ({"noise_sigma": -1.0}, ValueError, r"noise_sigma must be at least 0 .* got -1"),
        ({"noise_sigma": float("nan")}, ValueError, r"noise_sigma must be finite"),
        ({"gain_range": (0.0, 1.0)}, ValueError, r"0 < low <= high, got \(0, 1\)"),
        ({"gain_range": (1.2, 0.7)}, ValueError, r"0 < low <= high, got \(1\.2, 0\.7\)"),
        ({"gain_range": (1.0,)}, TypeError, r"gain_range must be a pair"),
        ({"gain_range": 1.0}, TypeError, r"gain_range must be a pair"),
        ({"gain_range": (float("nan"), 1.0)}, ValueError, r"gain_range\[0\] must be finite"),
    ],
)
def test_photograph_parameter_errors(kwargs, error, match):
    with pytest.raises(error, match=match):
        photograph(flat(10), rng(0), **kwargs)


def test_photograph_rejects_anything_but_a_generator():
    with pytest.raises(TypeError, match=r"default_rng"):
        photograph(flat(10), np.random.RandomState(0))


@pytest.mark.parametrize(
    ("call", "error"),
    [
        (lambda: carpet(0, 10, rng(0)), UsageError),
        (lambda: carpet(4.0, 10, rng(0)), ArgumentTypeError),
        (lambda: ceiling_tiles(10, 10, rng(0), tile_m=0.01), UsageError),
        (lambda: ceiling_tiles(10, 10, np.random.RandomState(0)), ArgumentTypeError),
        (lambda: photograph([[1]], rng(0)), ArgumentTypeError),
        (lambda: photograph(flat(10), rng(0), vignette=2.0), UsageError),
        (lambda: photograph(flat(10), rng(0), gain_range=1.0), ArgumentTypeError),
    ],
)
def test_the_errors_are_the_packages(call, error):
    """UsageError is a ValueError; ArgumentTypeError also a TypeError, as before."""
    with pytest.raises(error) as info:
        call()
    assert isinstance(info.value, NavigationError)
    assert isinstance(info.value, TypeError) == (error is ArgumentTypeError)
    assert isinstance(info.value, ValueError)
