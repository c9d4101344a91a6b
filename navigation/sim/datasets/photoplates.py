"""Doorplates on real photographs: views the simulator did not make (issue 5).

Plate detection and reading are judged on the simulator's corridor and also here, so that they
are not tuned to the renderer's look: a name plate drawn in fonts other than the renderer's
(DejaVu Sans Bold), warped in perspective onto the photographs that ship with scikit-image,
written in the folder + ``labels.jsonl`` form that ``mailbot eval doorplates`` reads (the
fields of :mod:`navigation.sim.datasets.corridor`)::

    {"image": "photoplates_0000.png", "text": "DR. ÁLVARO MUÑOZ",
     "corners": [[x, y], ...  TL, TR, BR, BL in pixels], "glare": false, "visible": true,
     "truth": {"photo": "astronaut", "font": "DejaVuSerif.ttf", ...}}

* Photographs (:data:`PHOTOS`): every real photograph bundled with scikit-image (none needs a
  download), scaled to cover 640 x 480 px (and by up to 1.4 more), cropped at random; view
  ``i`` shows photograph ``i mod len(PHOTOS)``.
* Plates: a light face (grey 150-250, slightly tinted, lit a little unevenly) with a dark
  border (3-10 % of the plate's height), 2.3-2.7 times as wide as high (a 0.30 x 0.12 m
  plate), a person of the world's directory as a plate writes it (title and name in upper
  case, with accents and Ñ) in one of :data:`FONTS` (serif, monospace and Times-like faces
  that ship with matplotlib, so the same on every machine), 120-260 px wide face on, turned
  by yaw +-30, pitch +-15 and roll +-5 degrees before a pinhole of 500-800 px focal length,
  anywhere fully in view. It is composited anti-aliased (warped at four times the resolution
  and averaged down), then the whole view is blurred (sigma 0.3-1.0 px) and noised (sigma
  1-4 grey levels).
* Every fifth view (``photoplates_none_*.png``) is the bare photograph, processed alike and
  labelled with neither text nor corners: whatever is found there is a false detection.

Corners are exact: the plate's outline through the homography that drew it, in OpenCV's
pixel convention (the centre of the top-left pixel is (0, 0)). The same seed gives the same
bytes, with the same library versions.
"""

import functools
import math
from collections.abc import Callable, Iterable
from dataclasses import asdict, dataclass
from pathlib import Path

import cv2
import matplotlib
import numpy as np
from PIL import Image, ImageDraw, ImageFont
from skimage import data as skimage_data

from navigation.errors import UsageError
from navigation.sim.datasets.writer import DatasetSummary, DatasetWriter
from navigation.world import World, default_world

__all__ = [
    "FONTS",
    "KIND",
    "PHOTOS",
    "PlateStyle",
    "composite_plate",
    "font_path",
    "load_photo",
    "plate_face",
    "plate_homography",
    "plate_texts",
    "write_photo_dataset",
]

KIND = "photoplates"
SIZE_PX = (640, 480)  # width, height of every view
PHOTOS = (
    "astronaut",
    "brick",
    "camera",
    "cell",
    "chelsea",
    "clock",
    "coffee",
    "coins",
    "grass",
    "gravel",
    "hubble_deep_field",
    "immunohistochemistry",
    "moon",
    "motorcycle_left",
    "motorcycle_right",
    "page",
    "retina",
    "rocket",
    "text",
)
FONTS = (
    "DejaVuSerif.ttf",
    "DejaVuSerif-Bold.ttf",
    "DejaVuSansMono.ttf",
    "DejaVuSansMono-Bold.ttf",
    "STIXGeneral.ttf",
    "STIXGeneralBol.ttf",
)
PLATE_WIDTH_M = 0.30
_NO_PLATE_EVERY = 5  # the fifth view of every five is a bare photograph
_SUPERSAMPLE = 4  # plates are warped at this many times the view's resolution


@functools.cache
def load_photo(name: str) -> np.ndarray:
    """A photograph bundled with scikit-image, as read-only BGR uint8 (H, W, 3).

    Raises:
        UsageError: a name not in :data:`PHOTOS`.
    """
    if name not in PHOTOS:
        raise UsageError(f"photo {name!r}: use one of {', '.join(PHOTOS)}")
    if name.startswith("motorcycle_"):
        left, right, _ = skimage_data.stereo_motorcycle()
        rgb = left if name == "motorcycle_left" else right
    else:
        rgb = getattr(skimage_data, name)()
    rgb = np.asarray(rgb, dtype=np.uint8)
    bgr = cv2.cvtColor(rgb, cv2.COLOR_GRAY2BGR) if rgb.ndim == 2 else rgb[:, :, 2::-1].copy()
    bgr.setflags(write=False)  # cached: shared by every caller
    return bgr


def font_path(name: str) -> Path:
    """The file of one of :data:`FONTS`, from matplotlib's own fonts."""
    return Path(matplotlib.get_data_path()) / "fonts" / "ttf" / name


def plate_texts(world: World) -> tuple[str, ...]:
    """What the plates of the world's people say: title and name in upper case.

    Raises:
        UsageError: a world without people.
    """
    texts = tuple(f"{p.title} {p.name}".strip().upper() for p in world.people)
    if not texts:
        raise UsageError(f"{world.source}: the map has no people to write on plates")
    return texts


@dataclass(frozen=True)
class PlateStyle:
    """How a plate looks.

    Attributes:
        font: one of :data:`FONTS`.
        aspect: width over height.
        face_bgr, border_bgr, text_bgr: colours, 0-255.
        border_frac: the border's width over the plate's height.
        margin_frac: the least space beside the writing, over the plate's width.
        text_frac: the font size over the plate's height, unless the writing must be smaller
            to fit between the margins.
        shade: the face's brightness changes by up to this fraction from the centre to the
            left and right edges, ``shade_deg`` giving the direction (0: left to right).
    """

    font: str
    aspect: float
    face_bgr: tuple[int, int, int]
    border_bgr: tuple[int, int, int]
    text_bgr: tuple[int, int, int]
    border_frac: float
    margin_frac: float
    text_frac: float
    shade: float = 0.0
    shade_deg: float = 0.0


def _style(rng: np.random.Generator) -> PlateStyle:
    def colour(lo: float, hi: float, tint: float) -> tuple[int, int, int]:
        grey = rng.uniform(lo, hi)
        return tuple(int(np.clip(round(grey + rng.uniform(-tint, tint)), 0, 255)) for _ in "bgr")

    return PlateStyle(
        font=FONTS[int(rng.integers(len(FONTS)))],
        aspect=float(rng.uniform(2.3, 2.7)),
        face_bgr=colour(150, 250, 10),
        border_bgr=colour(15, 80, 12),
        text_bgr=colour(0, 60, 10),
        border_frac=float(rng.uniform(0.03, 0.10)),
        margin_frac=float(rng.uniform(0.06, 0.14)),
        text_frac=float(rng.uniform(0.30, 0.42)),
        shade=float(rng.uniform(0.0, 0.08)),
        shade_deg=float(rng.uniform(0, 360)),
    )


def plate_face(text: str, style: PlateStyle, width_px: int) -> np.ndarray:
    """The plate, face on: BGR uint8 (round(width_px / aspect), width_px, 3), the border on
    its outermost pixels and the writing centred.

    Raises:
        UsageError: a plate narrower than 16 px, or a font not in :data:`FONTS`.
    """
    if width_px < 16:
        raise UsageError(f"width_px = {width_px}: draw the plate at least 16 px wide")
    if style.font not in FONTS:
        raise UsageError(f"font {style.font!r}: use one of {', '.join(FONTS)}")
    w = int(width_px)
    h = max(4, round(w / style.aspect))
    img = Image.new("RGB", (w, h), style.face_bgr[::-1])
    draw = ImageDraw.Draw(img)
    draw.rectangle(
        [0, 0, w - 1, h - 1],
        outline=style.border_bgr[::-1],
        width=max(1, round(style.border_frac * h)),
    )
    room = w * (1 - 2 * style.margin_frac)
    size = max(6, int(style.text_frac * h))
    font = ImageFont.truetype(str(font_path(style.font)), size)
    length = draw.textlength(text, font=font)
    while size > 6 and length > room:
        size = max(6, min(size - 1, int(size * room / length)))
        font = ImageFont.truetype(str(font_path(style.font)), size)
        length = draw.textlength(text, font=font)
    draw.text((w / 2, h / 2), text, fill=style.text_bgr[::-1], font=font, anchor="mm")
    face = np.asarray(img, dtype=np.float32)[:, :, ::-1]
    yy, xx = np.mgrid[0:h, 0:w].astype(np.float32)
    a = math.radians(style.shade_deg)
    light = 1 + style.shade * ((xx - w / 2) * math.cos(a) + (yy - h / 2) * math.sin(a)) / (w / 2)
    return np.clip(np.rint(face * light[:, :, None]), 0, 255).astype(np.uint8)


def plate_homography(
    width_px: float,
    aspect: float,
    yaw_deg: float,
    pitch_deg: float,
    roll_deg: float,
    focal_px: float,
    centre_px: tuple[float, float] = (0.0, 0.0),
) -> np.ndarray:
    """The homography (3, 3) from the unit plate (s right, t down, both 0-1, the outline's
    corners at 0 and 1) to pixels: a 0.30 m plate ``width_px`` wide face on, turned about its
    vertical axis (yaw), its horizontal axis (pitch) and the line of sight (roll), seen
    through a pinhole of ``focal_px`` whose principal point is ``centre_px``, where the
    plate's centre is seen."""
    w_m = PLATE_WIDTH_M
    h_m = w_m / aspect
    y, p, r = (math.radians(v) for v in (yaw_deg, pitch_deg, roll_deg))
    ry = np.array([[math.cos(y), 0, math.sin(y)], [0, 1, 0], [-math.sin(y), 0, math.cos(y)]])
    rx = np.array([[1, 0, 0], [0, math.cos(p), -math.sin(p)], [0, math.sin(p), math.cos(p)]])
    rz = np.array([[math.cos(r), -math.sin(r), 0], [math.sin(r), math.cos(r), 0], [0, 0, 1]])
    rot = rz @ rx @ ry
    distance_m = focal_px * w_m / width_px
    k = np.array([[focal_px, 0, centre_px[0]], [0, focal_px, centre_px[1]], [0, 0, 1]])
    extrinsic = np.column_stack([rot[:, 0], rot[:, 1], [0.0, 0.0, distance_m]])
    unit_to_m = np.array([[w_m, 0, -w_m / 2], [0, h_m, -h_m / 2], [0, 0, 1]])
    return k @ extrinsic @ unit_to_m


def _apply(h: np.ndarray, points: np.ndarray) -> np.ndarray:
    p = np.column_stack([points, np.ones(len(points))]) @ h.T
    return p[:, :2] / p[:, 2:]


UNIT_CORNERS = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])  # TL, TR, BR, BL


def composite_plate(photo: np.ndarray, face: np.ndarray, homography: np.ndarray) -> np.ndarray:
    """The photograph with the plate drawn where ``homography`` (unit plate to pixels) puts
    it, anti-aliased: warped at four times the resolution, then averaged down.

    Args:
        photo: BGR uint8 (H, W, 3).
        face: the plate face on, BGR uint8 (h, w, 3) (:func:`plate_face`).
        homography: (3, 3), from :func:`plate_homography`; the plate must lie in the view.

    Returns:
        A new BGR uint8 (H, W, 3) image.

    Raises:
        UsageError: images that are not BGR uint8, or a plate not wholly in the view.
    """
    for what, img in (("photo", photo), ("face", face)):
        if img.dtype != np.uint8 or img.ndim != 3 or img.shape[2] != 3:
            raise UsageError(f"{what}: {img.dtype} {img.shape}; give a BGR uint8 (H, W, 3) image")
    height, width = photo.shape[:2]
    fh, fw = face.shape[:2]
    corners = _apply(homography, UNIT_CORNERS)
    if (corners < -0.5).any() or (corners > np.array([width, height]) - 0.5).any():
        raise UsageError(f"corners {corners.round(1).tolist()}: the plate is not wholly in view")
    x0, y0 = (max(0, math.floor(v) - 2) for v in corners.min(axis=0))
    x1 = min(width, math.ceil(corners[:, 0].max()) + 3)
    y1 = min(height, math.ceil(corners[:, 1].max()) + 3)
    n = _SUPERSAMPLE
    # face pixel (u, v) -> unit plate; view pixel x -> fine pixel n (x - x0) + (n - 1) / 2
    face_to_unit = np.array([[1 / fw, 0, 0.5 / fw], [0, 1 / fh, 0.5 / fh], [0, 0, 1]])
    view_to_fine = np.array([[n, 0, (n - 1) / 2 - n * x0], [0, n, (n - 1) / 2 - n * y0], [0, 0, 1]])
    rgba = np.dstack([face.astype(np.float32), np.ones((fh, fw), np.float32)])
    fine = cv2.warpPerspective(
        rgba,
        view_to_fine @ homography @ face_to_unit,
        (n * (x1 - x0), n * (y1 - y0)),
        flags=cv2.INTER_LINEAR,
        borderMode=cv2.BORDER_CONSTANT,
        borderValue=0,
    )
    # colour and coverage fall to 0 alike outside the face: a premultiplied plate
    small = cv2.resize(fine, (x1 - x0, y1 - y0), interpolation=cv2.INTER_AREA)
    out = photo.copy()
    roi = out[y0:y1, x0:x1].astype(np.float32)
    alpha = small[:, :, 3:]
    out[y0:y1, x0:x1] = np.clip(np.rint(roi * (1 - alpha) + small[:, :, :3]), 0, 255)
    return out


def _background(name: str, rng: np.random.Generator) -> tuple[np.ndarray, dict]:
    """A 640 x 480 crop of a photograph, scaled to cover the view and by up to 1.4 more."""
    src = load_photo(name)
    h, w = src.shape[:2]
    scale = max(SIZE_PX[0] / w, SIZE_PX[1] / h) * float(rng.uniform(1.0, 1.4))
    nw, nh = max(SIZE_PX[0], math.ceil(w * scale)), max(SIZE_PX[1], math.ceil(h * scale))
    shrink = cv2.INTER_AREA if scale < 1 else cv2.INTER_CUBIC
    resized = cv2.resize(src, (nw, nh), interpolation=shrink)
    x = int(rng.integers(nw - SIZE_PX[0] + 1))
    y = int(rng.integers(nh - SIZE_PX[1] + 1))
    crop = resized[y : y + SIZE_PX[1], x : x + SIZE_PX[0]].copy()
    return crop, {"photo": name, "scale": scale, "crop_x_px": x, "crop_y_px": y}


def _place(rng: np.random.Generator, aspect: float) -> tuple[np.ndarray, dict]:
    """A random view of a plate, wholly in view with 4 px to spare: its homography and pose."""
    pose = {
        "width_px": float(rng.uniform(120, 260)),
        "yaw_deg": float(rng.uniform(-30, 30)),
        "pitch_deg": float(rng.uniform(-15, 15)),
        "roll_deg": float(rng.uniform(-5, 5)),
        "focal_px": float(rng.uniform(500, 800)),
    }
    at_origin = _apply(plate_homography(aspect=aspect, **pose), UNIT_CORNERS)
    margin = 4.0
    lo = margin - at_origin.min(axis=0)
    hi = np.array(SIZE_PX, float) - 1 - margin - at_origin.max(axis=0)
    centre = (float(rng.uniform(lo[0], hi[0])), float(rng.uniform(lo[1], hi[1])))
    pose["centre_px"] = centre
    return plate_homography(aspect=aspect, **pose), pose


def _finish(image: np.ndarray, rng: np.random.Generator) -> tuple[np.ndarray, dict]:
    """A little blur and sensor noise over the whole view."""
    blur = float(rng.uniform(0.3, 1.0))
    noise = float(rng.uniform(1.0, 4.0))
    out = cv2.GaussianBlur(image, (0, 0), blur).astype(np.float32)
    out += rng.normal(0.0, noise, out.shape).astype(np.float32)
    return np.clip(np.rint(out), 0, 255).astype(np.uint8), {"blur_px": blur, "noise": noise}


def _view(i: int, rng: np.random.Generator, texts: tuple[str, ...]) -> tuple[np.ndarray, dict]:
    photo = PHOTOS[i % len(PHOTOS)]
    image, truth = _background(photo, rng)
    if i % _NO_PLATE_EVERY == _NO_PLATE_EVERY - 1:
        image, finish = _finish(image, rng)
        return image, {"image": f"{KIND}_none_{i:04d}.png", "truth": {**truth, **finish}}
    text = texts[int(rng.integers(len(texts)))]
    style = _style(rng)
    homography, pose = _place(rng, style.aspect)
    # drawn at about the fine resolution of the warp, so that the warp hardly magnifies it
    face = plate_face(text, style, round(1.25 * _SUPERSAMPLE * pose["width_px"]))
    image, finish = _finish(composite_plate(image, face, homography), rng)
    corners = _apply(homography, UNIT_CORNERS)
    record = {
        "image": f"{KIND}_{i:04d}.png",
        "text": text,
        "corners": [[float(x), float(y)] for x, y in corners],
        "glare": False,
        "visible": True,
        "truth": {**truth, **asdict(style), **pose, **finish, "homography": homography.tolist()},
    }
    return image, record


def write_photo_dataset(
    out_dir: Path,
    frames: int,
    seed: int,
    *,
    world: World | None = None,
    progress: Callable[[Iterable, int], Iterable] | None = None,
) -> DatasetSummary:
    """Write ``frames`` views (every fifth without a plate) and ``labels.jsonl`` to ``out_dir``.

    Args:
        out_dir: the folder; an earlier data set there is replaced once this one is complete.
        frames: views, >= 1.
        seed: >= 0; the same seed gives the same bytes.
        world: whose people the plates name (default: the thesis corridor).
        progress: wraps the views' iterable, given their count (a progress bar).

    Returns:
        The folder, its labels and the number of views under ``"photoplates"``.

    Raises:
        UsageError: frames < 1, a negative seed, a world without people.
        DatasetWriteError: the folder or a file cannot be written.
    """
    writer = DatasetWriter(out_dir, KIND, frames, seed, progress=progress)
    texts = plate_texts(world or default_world())
    streams = writer.seeds()
    with writer as w:
        for i in w.progress(range(frames)):
            image, record = _view(i, np.random.default_rng(streams[i]), texts)
            w.add(record["image"], image, record)
    return w.summary
