"""Rectified doorplate crops with known text, for the OCR tests and ``bench/ocr.py``.

Two sources, both with exact labels:

* :func:`flat_plate`: a plate drawn straight, the way ``navigation.sim.atlas.plate_texture`` draws
  it (DejaVu Sans Bold), or the same layout in another font.
* :func:`camera_crops`: plates on the doors of a long corridor, photographed by the simulated
  camera (``navigation.sim.render.Renderer``) from in front of each door, then rectified with
  ``cv2.getPerspectiveTransform`` from the ground-truth corners, at the size the camera sees.
"""

import dataclasses
from functools import cache

import cv2
import numpy as np
from matplotlib import font_manager
from PIL import Image, ImageDraw, ImageFont

from navigation.sim.atlas import plate_texture
from navigation.sim.render import Renderer, RenderOptions, pose_facing
from navigation.world import Person, Plate, World, default_world

# (title, name, room): the four of the default corridor and twenty more, with Ñ, Ü and accents
DEFAULT_PEOPLE = tuple((p.title, p.name, p.room) for p in default_world().people)
EXTRA_PEOPLE = (
    ("Dra.", "Rocío Castaño", "3.01"),
    ("Ing.", "José Ángel Piña", "3.02"),
    ("Prof.", "Ramón Ordóñez", "3.03"),
    ("Lic.", "Óscar Yáñez", "3.04"),
    ("Dr.", "Jesús Briones", "3.05"),
    ("Sra.", "Inés Muñiz", "3.06"),
    ("Dr.", "Íñigo López", "3.07"),
    ("Ing.", "Lucía España", "3.08"),
    ("Prof.", "Andrés Núñez", "3.09"),
    ("Dra.", "Verónica Acuña", "3.10"),
    ("Lic.", "Julián Agüero", "3.11"),
    ("Ing.", "Mónica Patiño", "3.12"),
    ("Dr.", "Tomás Zúñiga", "3.13"),
    ("Prof.", "César Baños", "3.14"),
    ("Dra.", "Elena Montañés", "3.15"),
    ("Sr.", "Rubén Treviño", "3.16"),
    ("Ing.", "Ángela Ríos", "3.17"),
    ("Lic.", "Iván Peñalver", "3.18"),
    ("Dr.", "Nicolás Oñate", "3.19"),
    ("Prof.", "Susana Álvarez", "3.20"),
)
PEOPLE = DEFAULT_PEOPLE + EXTRA_PEOPLE


def plate_text(title: str, name: str) -> str:
    """The text on a plate: title and name in upper case ("DR. ÁLVARO MUÑOZ")."""
    return f"{title} {name}".upper() if title else name.upper()


DEFAULT_TEXTS = tuple(d.plate.text for d in default_world().doors if d.plate is not None)
TEXTS = tuple(plate_text(t, n) for t, n, _ in PEOPLE)
assert TEXTS[:4] == DEFAULT_TEXTS  # the default world's plates say what its directory says

# fonts by short name: (family, weight); all ship with matplotlib except the condensed one
FONTS = {
    "dejavu-sans-bold": ("DejaVu Sans", "bold"),
    "dejavu-serif-bold": ("DejaVu Serif", "bold"),
    "dejavu-sans-mono-bold": ("DejaVu Sans Mono", "bold"),
    "stix-bold": ("STIXGeneral", "bold"),
}


@cache
def font_path(font: str) -> str:
    family, weight = FONTS[font]
    prop = font_manager.FontProperties(family=family, weight=weight)
    return font_manager.findfont(prop, fallback_to_default=False)


def flat_plate(text: str, width_px: int = 200, font: str = "dejavu-sans-bold") -> np.ndarray:
    """A doorplate (grey uint8, width_px x 0.4 width_px), light face, dark border, the text
    centred: plate_texture's own drawing for DejaVu Sans Bold, the same layout otherwise."""
    ppm = width_px / 0.30
    if font == "dejavu-sans-bold":
        return cv2.cvtColor(plate_texture(text, 0.30, 0.12, ppm), cv2.COLOR_BGR2GRAY)
    w, h = round(0.30 * ppm), round(0.12 * ppm)
    img = Image.new("L", (w, h), 237)
    draw = ImageDraw.Draw(img)
    draw.rectangle([0, 0, w - 1, h - 1], outline=28, width=max(1, round(0.006 * ppm)))
    size = int(h * 0.42)
    path = font_path(font)
    ft = ImageFont.truetype(path, size)
    while size > 6 and draw.textlength(text, font=ft) > w - 2 * 0.12 * w:
        size -= 1
        ft = ImageFont.truetype(path, size)
    draw.text((w / 2, h / 2), text, fill=18, font=ft, anchor="mm")
    return np.asarray(img).copy()


def _corridor(texts: tuple[str, ...]) -> World:
    """A corridor long enough for a door per text, alternating walls, 2 m apart."""
    base = default_world()
    proto = next(d for d in base.doors if d.plate is not None)
    doors, people = [], []
    for i, text in enumerate(texts):
        wall = "left" if i % 2 == 0 else "right"
        room = f"R{i:02d}"
        doors.append(
            dataclasses.replace(
                proto,
                id=f"D{i:02d}",
                wall=wall,
                center_m=2.0 + 2.0 * (i // 2),
                room=room,
                plate=Plate(text),
            )
        )
        people.append(Person(text, "", room))
    length = 2.0 * (len(texts) // 2 + 2)
    lights = tuple(np.arange(1.0, length, 2.0))
    return dataclasses.replace(
        base, length_m=length, lights_x_m=lights, doors=tuple(doors), people=tuple(people)
    )


def rectify(image_bgr: np.ndarray, corners_px, width_px: int) -> np.ndarray:
    """The plate (grey) cut out of a photograph through its four corners (TL, TR, BR, BL),
    width_px x 0.4 width_px."""
    w, h = width_px, round(width_px * 0.4)
    dst = np.float32([[0, 0], [w, 0], [w, h], [0, h]])
    m = cv2.getPerspectiveTransform(np.float32(corners_px), dst)
    grey = cv2.cvtColor(image_bgr, cv2.COLOR_BGR2GRAY)
    return cv2.warpPerspective(grey, m, (w, h), flags=cv2.INTER_LINEAR)


@dataclasses.dataclass(frozen=True)
class CameraCrop:
    text: str
    crop: np.ndarray
    distance_m: float
    yaw_deg: float
    width_px: float  # the plate's width in the photograph


def camera_crops(
    texts: tuple[str, ...] = TEXTS,
    distances_m: tuple[float, ...] = (1.3, 1.6, 2.0),
    yaws_deg: tuple[float, ...] = (0.0,),
    seed: int = 0,
    upscale: float = 1.0,
) -> list[CameraCrop]:
    """Every text on a door of one corridor, photographed from each distance (robot centre to
    the wall) and yaw away from facing the door, rectified at ``upscale`` x the width seen."""
    world = _corridor(tuple(texts))
    renderer = Renderer(world, seed=seed)
    rng = np.random.default_rng(seed)
    out = []
    for door in world.doors:
        for dist in distances_m:
            for yaw in yaws_deg:
                x, y, th = pose_facing(world, door, dist)
                frame = renderer.render(
                    (x, y, th + np.radians(yaw)), rng, RenderOptions(noise_sigma=2.5)
                )
                truth = next(t for t in frame.truth.plates if t.door_id == door.id)
                if not truth.visible:
                    continue
                width = round(truth.width_px * upscale)
                crop = rectify(frame.image, truth.corners_px, width)
                out.append(CameraCrop(door.plate.text, crop, dist, yaw, truth.width_px))
    return out


def directory_records() -> list[tuple[str, str, str, str]]:
    """(name, title, room, plate text) of every person in :data:`PEOPLE`."""
    return [(n, t, r, plate_text(t, n)) for t, n, r in PEOPLE]


__all__ = [
    "DEFAULT_TEXTS",
    "EXTRA_PEOPLE",
    "FONTS",
    "PEOPLE",
    "TEXTS",
    "CameraCrop",
    "camera_crops",
    "directory_records",
    "flat_plate",
    "plate_text",
    "rectify",
]
