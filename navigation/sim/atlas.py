"""The texture atlas of the simulated corridor: every surface the renderer paints, in one image
that a single ``cv2.remap`` samples (:mod:`navigation.sim.render` casts the rays).

From top to bottom: the floor (carpet) and the ceiling (acoustic tiles), both periodic and
padded by wrapping so that they tile; the four walls with their doors, frames, handles and
skirting painted in; each doorplate at two levels of detail. Each piece is a :class:`Region`
with its texels per metre; every piece is padded by :data:`PAD` texels.
"""

from dataclasses import dataclass, field

import cv2
import numpy as np
from matplotlib import font_manager
from PIL import Image, ImageDraw, ImageFont

from navigation.sim.surfaces import carpet, ceiling_tiles
from navigation.world import World

__all__ = ["PAD", "PLATE_PPM", "Atlas", "Region", "build_atlas", "plate_texture"]

_WALL_PPM = 300.0  # texels per metre on walls
_FLOOR_PPM = 220.0
PLATE_PPM = (1400.0, 470.0)  # two detail levels for plates
PAD = 2

# BGR colours
_WALL = (178, 200, 214)
_FRAME = (52, 48, 46)
_LEAF = (58, 96, 138)
_EXIT_LEAF = (70, 110, 80)
_PLATE = (236, 238, 240)
_PLATE_BORDER = (28, 28, 28)
_TEXT = (18, 18, 18)


@dataclass
class Region:
    """A piece of the atlas: its top-left texel (inside the padding), its size in texels, its
    texels per metre, and whether it repeats (floor, ceiling) or ends (walls, plates)."""

    x0: int
    y0: int
    w: int
    h: int
    ppm: float
    wrap: bool


@dataclass
class Atlas:
    """The atlas image (BGR uint8) and its pieces by name: "floor", "ceiling", "left",
    "right", "end", "home" and "plate:DOOR:LEVEL"."""

    image: np.ndarray
    regions: dict[str, Region] = field(default_factory=dict)


def _font_path() -> str:
    return font_manager.findfont(font_manager.FontProperties(family="DejaVu Sans", weight="bold"))


def plate_texture(text: str, width_m: float, height_m: float, ppm: float) -> np.ndarray:
    """A doorplate (BGR): light face, dark border, the name centred in a real font."""
    w, h = max(8, round(width_m * ppm)), max(4, round(height_m * ppm))
    img = Image.new("RGB", (w, h), _PLATE[::-1])
    draw = ImageDraw.Draw(img)
    border = max(1, round(0.006 * ppm))
    draw.rectangle([0, 0, w - 1, h - 1], outline=_PLATE_BORDER[::-1], width=border)
    margin = 0.12 * w
    size = int(h * 0.42)
    font = ImageFont.truetype(_font_path(), size)
    while size > 6 and draw.textlength(text, font=font) > w - 2 * margin:
        size -= 1
        font = ImageFont.truetype(_font_path(), size)
    draw.text((w / 2, h / 2), text, fill=_TEXT[::-1], font=font, anchor="mm")
    return np.ascontiguousarray(np.array(img)[:, :, ::-1])


def _grain(h: int, w: int, rng: np.random.Generator, scale_px: float, amp: float) -> np.ndarray:
    small = rng.standard_normal((max(2, int(h / scale_px)), max(2, int(w / scale_px))))
    return cv2.resize(small.astype(np.float32), (w, h), interpolation=cv2.INTER_CUBIC) * amp


def _wall_texture(world: World, rng: np.random.Generator, length_m: float, wall: str) -> np.ndarray:
    """A wall ``length_m`` long: paint with a grain, a skirting board, and its doors (frame,
    leaf with a grain, handle) painted in."""
    w, h = round(length_m * _WALL_PPM), round(world.height_m * _WALL_PPM)
    base = np.empty((h, w, 3), np.float32)
    base[:] = _WALL
    base += _grain(h, w, rng, 40, 5.0)[..., None] + _grain(h, w, rng, 3, 2.0)[..., None]
    # a darker skirting board
    skirt = round(0.08 * _WALL_PPM)
    base[h - skirt :] *= 0.7
    for door in (d for d in world.doors if d.wall == wall):
        a = door.center_m + (length_m / 2 if wall in ("end", "home") else 0.0)
        half = door.width_m / 2
        f = door.frame_m

        def cols(lo, hi):
            return slice(max(0, round(lo * _WALL_PPM)), min(w, round(hi * _WALL_PPM)))

        def rows(z_lo, z_hi):
            return slice(
                max(0, round((world.height_m - z_hi) * _WALL_PPM)),
                min(h, round((world.height_m - z_lo) * _WALL_PPM)),
            )

        base[rows(0, door.height_m + f), cols(a - half - f, a + half + f)] = _FRAME
        leaf = _LEAF if door.kind == "office" else _EXIT_LEAF
        r, c = rows(0, door.height_m), cols(a - half, a + half)
        region = base[r, c]
        region[:] = leaf
        gh, gw = region.shape[:2]
        region += _grain(gh, gw, rng, 6, 6.0)[..., None] * np.array([0.6, 0.8, 1.0])
        # a handle
        side = 1 if wall != "right" else -1
        hx = a + side * (half - 0.08)
        base[rows(1.0, 1.04), cols(hx - 0.06, hx + 0.06)] = (160, 165, 170)
    return np.clip(base, 0, 255).astype(np.uint8)


def build_atlas(world: World, rng: np.random.Generator) -> Atlas:
    """Every texture of the world, drawn from ``rng`` in a fixed order (the same generator
    state, the same atlas), stacked into one padded image."""
    pieces: list[tuple[str, np.ndarray, float, bool]] = []
    floor_n = round(5.12 * _FLOOR_PPM / 16) * 16
    grey = carpet(floor_n, floor_n, rng, px_per_m=_FLOOR_PPM).astype(np.float32)
    pieces.append(("floor", np.stack([grey * 1.0, grey * 0.92, grey * 0.82], -1), _FLOOR_PPM, True))
    tiles = 8
    ceil_n = round(tiles * 0.6 * _FLOOR_PPM)
    grey = ceiling_tiles(ceil_n, ceil_n, rng, px_per_m=ceil_n / (tiles * 0.6), tile_m=0.6)
    grey = grey.astype(np.float32)
    pieces.append(
        ("ceiling", np.stack([grey, grey, grey * 0.98], -1), ceil_n / (tiles * 0.6), True)
    )
    pieces.append(("left", _wall_texture(world, rng, world.length_m, "left"), _WALL_PPM, False))
    pieces.append(("right", _wall_texture(world, rng, world.length_m, "right"), _WALL_PPM, False))
    pieces.append(("end", _wall_texture(world, rng, world.width_m, "end"), _WALL_PPM, False))
    pieces.append(("home", _wall_texture(world, rng, world.width_m, "home"), _WALL_PPM, False))
    for door in world.doors:
        if door.plate is None:
            continue
        for level, ppm in enumerate(PLATE_PPM):
            tex = plate_texture(door.plate.text, door.plate.width_m, door.plate.height_m, ppm)
            pieces.append((f"plate:{door.id}:{level}", tex, ppm, False))
    width = max(p[1].shape[1] for p in pieces) + 2 * PAD
    height = sum(p[1].shape[0] + 2 * PAD for p in pieces)
    atlas = Atlas(np.zeros((height, width, 3), np.uint8))
    y = 0
    for name, tex, ppm, wrap in pieces:
        tex = np.clip(tex, 0, 255).astype(np.uint8)
        mode = cv2.BORDER_WRAP if wrap else cv2.BORDER_REPLICATE
        padded = cv2.copyMakeBorder(tex, PAD, PAD, PAD, PAD, mode)
        atlas.image[y : y + padded.shape[0], : padded.shape[1]] = padded
        atlas.regions[name] = Region(0, y, tex.shape[1], tex.shape[0], ppm, wrap)
        y += padded.shape[0]
    return atlas
