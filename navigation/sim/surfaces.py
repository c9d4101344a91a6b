"""Procedural floor and ceiling textures of the corridor, and a model of photographing them.

Two surfaces of the thesis corridor, as grey images of a camera looking straight at them:

- :func:`carpet`, the floor: loop pile, so fine-grained that neighbouring pixels are only weakly
  correlated, with fibre streaks along a random lay direction and faint mottling.
- :func:`ceiling_tiles`, the ceiling: lighter acoustic mineral-fibre tiles with a smooth stipple,
  sparse dark fissures and pinholes, and dark seams on a square grid of ``tile_m``.

They feed the floor/ceiling texture classifier (GLCM features of 32 x 32 blocks; the classes differ
mainly in the correlation of neighbouring pixels, not only in brightness) and the corridor
renderer, which maps them onto the floor and ceiling planes. Sizes are drawn in metres and
converted with ``px_per_m``, so a lower scale shows what a camera further away would see; a detail
finer than the pixels can show is drawn as fine as they can, with its contrast reduced in
proportion, as a pixel averaging over it would see it.

Every random component is synthesised in the Fourier domain and is therefore periodic: a carpet
image tiles seamlessly in both directions, and a ceiling image does too along a side that is a
whole number of tiles (``tile_m * px_per_m`` divides it).

:func:`photograph` adds what a camera adds: uneven lighting (a linear gradient and a vignette), a
random exposure gain, Gaussian sensor noise and clipping to ``uint8``.

All functions are pure: the only state they touch is the :class:`numpy.random.Generator` passed
in, so the same generator state gives the same image. Between calls the appearance varies as real
surfaces do (brightness, pile scale, streak direction, fissure density, tile offset), so a
classifier has real work to do. Images are ``uint8`` grey arrays of shape ``(height, width)``.

Errors: :class:`~navigation.errors.UsageError` (a ``ValueError``) for a bad value (a size
below one pixel, a negative scale), :class:`~navigation.errors.ArgumentTypeError` (a
``UsageError`` and a ``TypeError``) for an argument of the wrong type (a float size, a legacy
``RandomState``).

::

    rng = np.random.default_rng(7)
    floor = carpet(480, 640, rng)                      # uint8 (480, 640)
    photo = photograph(ceiling_tiles(480, 640, rng), rng)
"""

import math
from collections.abc import Callable
from statistics import NormalDist

import numpy as np

from navigation._validate import is_number, is_whole
from navigation.errors import ArgumentTypeError, UsageError

__all__ = ["SURFACES", "carpet", "ceiling_tiles", "photograph"]

# Ranges, as (low, high), from which each call draws its appearance. Grey levels are in 0..255.
_CARPET_LEVEL = (60.0, 125.0)
_CARPET_PILE_M = (2.0e-3, 6.0e-3)  # loop pitch
_CARPET_PILE_CONTRAST = (14.0, 24.0)  # std of the pile, grey levels
_CARPET_STREAK_M = (8.0e-3, 30.0e-3)  # length of a fibre streak (its Gaussian sigma)
_CARPET_STREAK_CONTRAST = (3.0, 14.0)
_CARPET_MOTTLE_M = (20.0e-3, 60.0e-3)
_CARPET_MOTTLE_CONTRAST = (2.0, 6.0)

_CEILING_LEVEL = (175.0, 220.0)
_CEILING_STIPPLE_M = (3.0e-3, 8.0e-3)  # sigma of the smooth stipple of the tile face
_CEILING_STIPPLE_CONTRAST = (3.0, 10.0)
_CEILING_SHADING_M = 0.1
_CEILING_SHADING_CONTRAST = (1.0, 4.0)
_CEILING_FISSURE_WIGGLE_M = (6.0e-3, 15.0e-3)  # how sharply a fissure bends
_CEILING_FISSURE_WIDTH_M = (1.0e-3, 2.5e-3)
_CEILING_FISSURE_COVER = (0.1, 0.8)  # fraction of the face where fissures occur
_CEILING_FISSURE_DEPTH = (40.0, 90.0)
_CEILING_PINHOLE_PER_M2 = (300.0, 3000.0)
_CEILING_PINHOLE_M = (1.5e-3, 3.0e-3)
_CEILING_PINHOLE_DEPTH = (30.0, 60.0)
_CEILING_SEAM_M = (6.0e-3, 15.0e-3)  # width of the shadow gap between two tiles
_CEILING_SEAM_DEPTH = (40.0, 90.0)
_CEILING_TILE_JITTER = (0.0, 5.0)  # std of the level from one tile to the next
_MIN_TILE_PX = 8.0
_MIN_LINE_PX = 1.5  # narrower lines are drawn this wide, with their contrast reduced

_MAX_LIGHT_GRADIENT = 0.25  # relative change of lighting from the centre to the edge
_STANDARD_NORMAL = NormalDist()


def carpet(
    height_px: int, width_px: int, rng: np.random.Generator, *, px_per_m: float = 400.0
) -> np.ndarray:
    """Draw a loop-pile carpet floor as seen from straight above.

    The pile is fine, nearly white noise at the loop pitch (2-6 mm); fibre streaks are the same
    noise stretched to about 1-3 cm along a random lay direction; a faint mottle a few centimetres
    across gives the wear. Level, pile pitch, contrasts and streak direction vary between calls.
    The image is periodic: it tiles seamlessly.

    Args:
        height_px: height of the image in pixels, at least 1.
        width_px: width of the image in pixels, at least 1.
        rng: source of all randomness; the same state gives the same image.
        px_per_m: scale of the image on the floor, pixels per metre; positive.

    Returns:
        uint8 grey image, shape (height_px, width_px).

    Raises:
        UsageError: a size below 1, or ``px_per_m`` not a positive finite number.
        ArgumentTypeError: a size that is not an integer, ``px_per_m`` not a number, or
            ``rng`` not a ``numpy.random.Generator``.
    """
    shape = (_check_size("height_px", height_px), _check_size("width_px", width_px))
    _check_rng(rng)
    px_per_m = _check_positive("px_per_m", px_per_m, "400.0")

    level = rng.uniform(*_CARPET_LEVEL)
    pile_px = rng.uniform(*_CARPET_PILE_M) * px_per_m
    pile_contrast = rng.uniform(*_CARPET_PILE_CONTRAST)
    streak_px = rng.uniform(*_CARPET_STREAK_M) * px_per_m
    streak_angle_rad = rng.uniform(0.0, math.pi)
    streak_contrast = rng.uniform(*_CARPET_STREAK_CONTRAST)
    mottle_px = rng.uniform(*_CARPET_MOTTLE_M) * px_per_m
    mottle_contrast = rng.uniform(*_CARPET_MOTTLE_CONTRAST)

    # A loop is a blob about a quarter of the pitch in sigma; loops finer than a pixel average
    # out inside it and lose contrast.
    loop_sigma_px = 0.25 * pile_px
    visible = min(1.0, pile_px)
    pile = _random_field(rng, shape, loop_sigma_px)
    streaks = _random_field(rng, shape, streak_px, loop_sigma_px, streak_angle_rad)
    mottle = _random_field(rng, shape, mottle_px)
    image = (
        level
        + (visible * pile_contrast) * pile
        + (visible * streak_contrast) * streaks
        + mottle_contrast * mottle
    )
    return _to_uint8(image)


def ceiling_tiles(
    height_px: int,
    width_px: int,
    rng: np.random.Generator,
    *,
    px_per_m: float = 400.0,
    tile_m: float = 0.6,
) -> np.ndarray:
    """Draw a suspended ceiling of acoustic tiles as seen from straight below.

    The tile face is light with a smooth stipple (3-8 mm) and slow shading; dark fissures are
    the zero-crossings of a random field, shown in patches covering 10-80 % of the face; pinholes
    are isolated dark dots, spread over their neighbours as a lens would; the seams are dark
    shadow gaps on a square grid of ``tile_m``, offset at random, and each tile has its own
    slightly different level. The image is periodic along a side that is a whole number of tiles
    long.

    Args:
        height_px: height of the image in pixels, at least 1.
        width_px: width of the image in pixels, at least 1.
        rng: source of all randomness; the same state gives the same image.
        px_per_m: scale of the image on the ceiling, pixels per metre; positive.
        tile_m: side of a square tile in metres; ``tile_m * px_per_m`` must be at least 8
            pixels.

    Returns:
        uint8 grey image, shape (height_px, width_px).

    Raises:
        UsageError: a size below 1, ``px_per_m`` or ``tile_m`` not a positive finite number,
            or a tile under 8 pixels.
        ArgumentTypeError: a size that is not an integer, a scale not a number, or ``rng``
            not a ``numpy.random.Generator``.
    """
    shape = (_check_size("height_px", height_px), _check_size("width_px", width_px))
    _check_rng(rng)
    px_per_m = _check_positive("px_per_m", px_per_m, "400.0")
    tile_px = _check_positive("tile_m", tile_m, "0.6") * px_per_m
    if tile_px < _MIN_TILE_PX:
        raise UsageError(
            f"tile_m * px_per_m = {tile_px:g} px is too small for the seams to show; a tile needs"
            f" at least {_MIN_TILE_PX:g} px, so increase tile_m or px_per_m"
        )
    level = rng.uniform(*_CEILING_LEVEL)
    stipple_px = rng.uniform(*_CEILING_STIPPLE_M) * px_per_m
    stipple_contrast = rng.uniform(*_CEILING_STIPPLE_CONTRAST)
    shading_contrast = rng.uniform(*_CEILING_SHADING_CONTRAST)
    wiggle_px = rng.uniform(*_CEILING_FISSURE_WIGGLE_M) * px_per_m
    fissure_px = rng.uniform(*_CEILING_FISSURE_WIDTH_M) * px_per_m
    fissure_cover = rng.uniform(*_CEILING_FISSURE_COVER)
    fissure_depth = rng.uniform(*_CEILING_FISSURE_DEPTH)
    pinholes_per_px = rng.uniform(*_CEILING_PINHOLE_PER_M2) / px_per_m**2
    pinhole_px = rng.uniform(*_CEILING_PINHOLE_M) * px_per_m
    pinhole_depth = rng.uniform(*_CEILING_PINHOLE_DEPTH)
    seam_px = rng.uniform(*_CEILING_SEAM_M) * px_per_m
    seam_depth = rng.uniform(*_CEILING_SEAM_DEPTH)
    tile_jitter = rng.uniform(*_CEILING_TILE_JITTER)
    offset_px = rng.uniform(0.0, tile_px, size=2)  # of the seams, y then x

    stipple = _random_field(rng, shape, stipple_px)
    shading = _random_field(rng, shape, _CEILING_SHADING_M * px_per_m)
    face = level + stipple_contrast * stipple + shading_contrast * shading
    face -= _fissures(rng, shape, wiggle_px, fissure_px, fissure_cover, fissure_depth)
    face -= _pinholes(rng, shape, pinholes_per_px, pinhole_px, pinhole_depth)
    levels, seams = _tiles(rng, shape, tile_px, offset_px, seam_px, tile_jitter, seam_depth)
    face += levels
    face -= seams
    return _to_uint8(face)


def _fissures(
    rng: np.random.Generator,
    shape: tuple[int, int],
    wiggle_px: float,
    fissure_px: float,
    cover: float,
    depth: float,
) -> np.ndarray:
    """How much darker the fissures make the face (float32, ``shape``).

    The zero-crossings of a smooth field are long, winding, branching lines. Dividing by the
    field's typical slope (1 / wiggle_px per pixel) makes them fissure_px wide; a second field
    keeps them to patches that cover the fraction ``cover`` of the face.
    """
    carrier = _random_field(rng, shape, wiggle_px)
    fissure_px, fissure_contrast = _drawable(fissure_px)
    lines = np.exp(-np.square(carrier * (2.0 * wiggle_px / fissure_px)))
    where = _random_field(rng, shape, 2.0 * wiggle_px)
    threshold = _STANDARD_NORMAL.inv_cdf(1.0 - cover)
    patches = np.clip((where - threshold) / 0.3, 0.0, 1.0)
    return (fissure_contrast * depth) * lines * patches


def _pinholes(
    rng: np.random.Generator,
    shape: tuple[int, int],
    per_px: float,
    pinhole_px: float,
    depth: float,
) -> np.ndarray:
    """How much darker the pinholes make the face: isolated dots, ``per_px`` of them per pixel,
    spread by the optics (finer than a pixel: fainter)."""
    holes = (rng.random(shape, dtype=np.float32) < per_px).astype(np.float32)
    return (min(1.0, pinhole_px) * depth) * _spread(holes)


def _tiles(
    rng: np.random.Generator,
    shape: tuple[int, int],
    tile_px: float,
    offset_px: np.ndarray,
    seam_px: float,
    jitter: float,
    seam_depth: float,
) -> tuple[np.ndarray, np.ndarray]:
    """What the tiles add to the face, each its own level (std ``jitter``), and how much darker
    the seams between them make it, on the grid of ``tile_px`` shifted by ``offset_px`` (y, x);
    both (``shape``)."""
    seam_px, seam_contrast = _drawable(seam_px)
    row_seam, row_tile = _seam_profile(shape[0], tile_px, offset_px[0], seam_px)
    col_seam, col_tile = _seam_profile(shape[1], tile_px, offset_px[1], seam_px)
    levels = jitter * rng.standard_normal((row_tile.max() + 1, col_tile.max() + 1))
    seams = np.maximum(row_seam[:, None], col_seam[None, :])
    return levels[np.ix_(row_tile, col_tile)], (seam_contrast * seam_depth) * seams


def photograph(
    surface: np.ndarray,
    rng: np.random.Generator,
    *,
    vignette: float = 0.3,
    noise_sigma: float = 3.0,
    gain_range: tuple[float, float] = (0.7, 1.2),
) -> np.ndarray:
    """Simulate a camera photographing a surface.

    The lighting is a linear gradient in a random direction (up to 25 % brighter on one side and
    darker on the other than at the centre) times a vignette that falls off with the square of
    the distance from the centre; the exposure gain is drawn uniformly from ``gain_range``;
    Gaussian sensor noise is added and the result rounded and clipped to ``uint8``.

    Args:
        surface: uint8 grey image, shape (height, width), e.g. from :func:`carpet`.
        rng: source of all randomness; the same state gives the same photo.
        vignette: fraction of the light lost in the image corners, in [0, 1].
        noise_sigma: standard deviation of the sensor noise in grey levels; at least 0.
        gain_range: (low, high) of the exposure gain, ``0 < low <= high``.

    Returns:
        uint8 grey image of the shape of ``surface``.

    Raises:
        UsageError: ``surface`` not a non-empty 2-D uint8 array, or a parameter out of range.
        ArgumentTypeError: ``surface`` not an array, a parameter not a number, or ``rng`` not
            a ``numpy.random.Generator``.
    """
    _check_surface(surface)
    _check_rng(rng)
    vignette = _check_number("vignette", vignette)
    if not 0.0 <= vignette <= 1.0:
        raise UsageError(f"vignette must be in [0, 1], got {vignette:g}; use 0 for no vignette")
    noise_sigma = _check_number("noise_sigma", noise_sigma)
    if noise_sigma < 0.0:
        raise UsageError(
            f"noise_sigma must be at least 0 grey levels, got {noise_sigma:g}; use 0 for no noise"
        )
    gain_low, gain_high = _check_gain_range(gain_range)

    photo = surface * _light(surface.shape, rng, (gain_low, gain_high), vignette)
    if noise_sigma > 0.0:
        photo += noise_sigma * rng.standard_normal(surface.shape, dtype=np.float32)
    return _to_uint8(photo)


def _light(
    shape: tuple[int, int],
    rng: np.random.Generator,
    gain_range: tuple[float, float],
    vignette: float,
) -> np.ndarray:
    """The light on every pixel (float32, ``shape``): a random exposure gain, a linear gradient
    in a random direction and the vignette."""
    height, width = shape
    gain = rng.uniform(*gain_range)
    gradient = rng.uniform(0.0, _MAX_LIGHT_GRADIENT)
    gradient_angle_rad = rng.uniform(0.0, 2.0 * math.pi)

    # Coordinates from the centre, scaled so that the corners are at distance 1.
    half_diagonal_px = max(0.5 * math.hypot(height - 1, width - 1), 1.0)
    y = (np.arange(height, dtype=np.float32) - 0.5 * (height - 1)) / half_diagonal_px
    x = (np.arange(width, dtype=np.float32) - 0.5 * (width - 1)) / half_diagonal_px
    along = math.cos(gradient_angle_rad) * x[None, :] + math.sin(gradient_angle_rad) * y[:, None]
    radius_sq = np.square(x)[None, :] + np.square(y)[:, None]
    return (gain * (1.0 + gradient * along)) * (1.0 - vignette * radius_sq)


SURFACES: dict[str, Callable[..., np.ndarray]] = {"floor": carpet, "ceiling": ceiling_tiles}
"""Surface generators by the part of the corridor they cover."""


def _random_field(
    rng: np.random.Generator,
    shape: tuple[int, int],
    sigma_px: float,
    sigma_across_px: float | None = None,
    angle_rad: float = 0.0,
) -> np.ndarray:
    """Periodic Gaussian noise smoothed by a Gaussian, with zero mean and unit std.

    Args:
        rng: source of the noise.
        shape: (height, width) of the field in pixels.
        sigma_px: sigma of the smoothing kernel along ``angle_rad``, pixels.
        sigma_across_px: sigma across ``angle_rad``; ``sigma_px`` if None (an isotropic
            kernel).
        angle_rad: direction of ``sigma_px`` from the image x axis towards y.

    Returns:
        float32 array of ``shape``; zeros where the field would be constant (a 1 x 1 image).
    """
    if sigma_across_px is None:
        sigma_across_px = sigma_px
    freq_y = np.fft.fftfreq(shape[0]).astype(np.float32)[:, None]
    freq_x = np.fft.rfftfreq(shape[1]).astype(np.float32)[None, :]
    cos, sin = math.cos(angle_rad), math.sin(angle_rad)
    freq_along = cos * freq_x + sin * freq_y
    freq_across = cos * freq_y - sin * freq_x
    transfer = np.exp(
        (-2.0 * math.pi**2)
        * (sigma_px**2 * np.square(freq_along) + sigma_across_px**2 * np.square(freq_across))
    )
    # The spectrum of white noise is white noise, so it is drawn directly, saving an FFT; its
    # coefficients may as well be uniform, as every pixel of the field sums many of them and is
    # Gaussian anyway, and uniform numbers are several times cheaper to draw. The inverse FFT
    # makes the field periodic, hence tileable.
    spectrum = rng.random((*transfer.shape, 2), dtype=np.float32).view(np.complex64)[..., 0]
    spectrum -= 0.5 + 0.5j
    spectrum *= transfer
    field = np.fft.irfft2(spectrum, s=shape)
    field -= field.mean()
    std = float(field.std())
    return field / std if std > 0.0 else field


def _seam_profile(
    length_px: int, tile_px: float, offset_px: float, seam_px: float
) -> tuple[np.ndarray, np.ndarray]:
    """The seam strength (0..1) and the tile index of each pixel along one axis.

    Seams are at ``offset_px + k * tile_px``. Tile indices wrap every ``ceil(length / tile)``
    tiles, so that an image a whole number of tiles long tiles seamlessly.
    """
    position = np.arange(length_px, dtype=np.float64) - offset_px
    phase = np.mod(position, tile_px)
    distance_px = np.minimum(phase, tile_px - phase)
    sigma_px = 0.5 * seam_px
    strength = np.exp(-0.5 * np.square(distance_px / sigma_px)).astype(np.float32)
    tiles = max(1, math.ceil(length_px / tile_px - 1e-9))
    index = np.mod(np.floor(position / tile_px).astype(np.intp), tiles)
    return strength, index


def _drawable(width_px: float) -> tuple[float, float]:
    """The width to draw a line of ``width_px`` with, and the factor for its contrast.

    A line narrower than a pixel cannot be drawn narrower, but a pixel that averages over it
    sees it fainter; so it is drawn ``_MIN_LINE_PX`` wide with proportionally less contrast.
    """
    if width_px >= _MIN_LINE_PX:
        return width_px, 1.0
    return _MIN_LINE_PX, width_px / _MIN_LINE_PX


def _spread(points: np.ndarray) -> np.ndarray:
    """Spread single pixels over their 8 neighbours (a binomial 3 x 3 with peak 1), periodically.

    Stands in for the optics, which never image a point as one sharp pixel.
    """
    rows = 0.5 * points + 0.25 * (np.roll(points, 1, axis=0) + np.roll(points, -1, axis=0))
    return 2.0 * rows + (np.roll(rows, 1, axis=1) + np.roll(rows, -1, axis=1))


def _to_uint8(image: np.ndarray) -> np.ndarray:
    return np.clip(np.rint(image), 0, 255).astype(np.uint8)


def _check_surface(surface: object) -> None:
    if not isinstance(surface, np.ndarray):
        raise ArgumentTypeError(
            f"surface must be a numpy array, got {type(surface).__name__}; pass an image from"
            " carpet() or ceiling_tiles()"
        )
    if surface.ndim != 2 or surface.size == 0:
        raise UsageError(
            f"surface must be a non-empty grey image of shape (height, width), got shape"
            f" {surface.shape}; convert colour images with cv2.cvtColor(image, cv2.COLOR_BGR2GRAY)"
        )
    if surface.dtype != np.uint8:
        raise UsageError(
            f"surface must be uint8, got {surface.dtype}; convert it first, e.g. with"
            " np.clip(image, 0, 255).astype(np.uint8)"
        )


def _check_size(name: str, value: object) -> int:
    if not is_whole(value):
        raise ArgumentTypeError(
            f"{name} must be an integer number of pixels, got {value!r}; pass e.g. {name}=480"
        )
    if value < 1:  # type: ignore[operator]
        raise UsageError(f"{name} must be at least 1 pixel, got {value}; pass e.g. {name}=480")
    return int(value)  # type: ignore[call-overload]


def _check_number(name: str, value: object) -> float:
    if not is_number(value):
        raise ArgumentTypeError(f"{name} must be a number, got {value!r}; pass a float")
    number = float(value)  # type: ignore[arg-type]
    if not math.isfinite(number):
        raise UsageError(f"{name} must be finite, got {number}; pass a finite float")
    return number


def _check_positive(name: str, value: object, example: str) -> float:
    number = _check_number(name, value)
    if number <= 0.0:
        raise UsageError(f"{name} must be positive, got {number:g}; pass e.g. {name}={example}")
    return number


def _check_gain_range(gain_range: object) -> tuple[float, float]:
    try:
        low, high = gain_range  # type: ignore[misc]
    except (TypeError, ValueError) as err:
        raise ArgumentTypeError(
            f"gain_range must be a pair (low, high), got {gain_range!r}; pass e.g. (0.7, 1.2)"
        ) from err
    low = _check_number("gain_range[0]", low)
    high = _check_number("gain_range[1]", high)
    if not 0.0 < low <= high:
        raise UsageError(
            f"gain_range must satisfy 0 < low <= high, got ({low:g}, {high:g});"
            " pass e.g. (0.7, 1.2), or (1, 1) for a fixed gain"
        )
    return low, high


def _check_rng(rng: object) -> None:
    if not isinstance(rng, np.random.Generator):
        raise ArgumentTypeError(
            f"rng must be a numpy.random.Generator, got {type(rng).__name__};"
            " pass np.random.default_rng(seed)"
        )
