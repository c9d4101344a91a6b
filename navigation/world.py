"""The world the robot works in: a corridor, its doors, doorplates, rooms and people.

Read from a TOML map file (``navigation/data/corridor.toml`` is the thesis's corridor and the
default); every field is checked, and a missing or contradictory one is an error naming the file
and the field. Geometry is in the map frame (REP-103: x along the corridor from the home end,
y to the left, z up), in metres.
"""

import itertools
import math
import tomllib
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from navigation._validate import positive
from navigation.errors import WorldError
from navigation.geometry import Pose

__all__ = ["Door", "Person", "Plate", "World", "WorldError", "default_world", "load_world"]

WALLS = ("left", "right", "end")


@dataclass(frozen=True)
class Plate:
    """A doorplate: a light rectangle with a dark border and the occupant's name."""

    text: str
    width_m: float = 0.30
    height_m: float = 0.12
    center_height_m: float = 1.55


@dataclass(frozen=True)
class Door:
    """A door in a wall, in its frame, perhaps with a plate centred on it.

    Attributes:
        id: unique name.
        wall: "left" (y = +width/2), "right" (y = -width/2) or "end" (x = length).
        center_m: centre along the wall: x for side walls, y for the end wall.
        width_m, height_m: the door leaf.
        frame_m: width of the frame around the leaf.
        room: the room behind it ("" for none).
        kind: "office" or "exit".
        plate: its doorplate, or None.
    """

    id: str
    wall: str
    center_m: float
    width_m: float
    height_m: float
    frame_m: float
    room: str
    kind: str
    plate: Plate | None


@dataclass(frozen=True)
class Person:
    name: str
    title: str
    room: str


@dataclass(frozen=True)
class World:
    """The corridor and everything in it."""

    name: str
    length_m: float
    width_m: float
    height_m: float
    home: Pose
    lights_x_m: tuple[float, ...]
    doors: tuple[Door, ...]
    people: tuple[Person, ...]
    source: str = "<memory>"

    def door(self, door_id: str) -> Door:
        for d in self.doors:
            if d.id == door_id:
                return d
        raise WorldError(f"{self.source}: no door {door_id!r}")

    def wall_y(self, wall: str) -> float:
        return self.width_m / 2 if wall == "left" else -self.width_m / 2

    def door_corners(self, door: Door, outer: bool = False) -> np.ndarray:
        """Map-frame corners (4, 3) of a door's leaf (or frame's outside): bottom-near,
        bottom-far, top-far, top-near, where near/far are along the wall's direction."""
        half = door.width_m / 2 + (door.frame_m if outer else 0.0)
        top = door.height_m + (door.frame_m if outer else 0.0)
        a, b = door.center_m - half, door.center_m + half
        return self._on_wall(door.wall, np.array([[a, 0.0], [b, 0.0], [b, top], [a, top]]))

    def plate_corners(self, door: Door) -> np.ndarray:
        """Map-frame corners (4, 3) of a door's plate, in image reading order as seen from
        the corridor: top-left, top-right, bottom-right, bottom-left."""
        p = door.plate
        if p is None:
            raise WorldError(f"{self.source}: door {door.id!r} has no plate")
        zc, hw, hh = p.center_height_m, p.width_m / 2, p.height_m / 2
        # a viewer facing the wall has on the right: +x at the left wall (facing +y), -x at the
        # right wall (facing -y), -y at the end wall (facing +x)
        right = {"left": 1.0, "right": -1.0, "end": -1.0}[door.wall]
        c = door.center_m
        pts = [
            [c - right * hw, zc + hh],
            [c + right * hw, zc + hh],
            [c + right * hw, zc - hh],
            [c - right * hw, zc - hh],
        ]
        return self._on_wall(door.wall, np.array(pts))

    def _on_wall(self, wall: str, along_z: np.ndarray) -> np.ndarray:
        along, z = along_z[:, 0], along_z[:, 1]
        if wall == "end":
            return np.stack([np.full_like(along, self.length_m), along, z], axis=1)
        return np.stack([along, np.full_like(along, self.wall_y(wall)), z], axis=1)

    def directory(self) -> dict[str, Person]:
        """Room -> occupant."""
        return {p.room: p for p in self.people}


def _need(table: dict, key: str, kind: type, where: str) -> Any:
    if key not in table:
        raise WorldError(f"{where}: missing field {key!r}")
    value = table[key]
    ok = (isinstance(value, kind) and not isinstance(value, bool)) or (
        kind is float and isinstance(value, int) and not isinstance(value, bool)
    )
    if not ok:
        raise WorldError(f"{where}: {key} = {value!r} should be a {kind.__name__}")
    return float(value) if kind is float else value


def _positive(value: object, key: str, where: str) -> float:
    return positive(value, f"{where}: {key}", error=WorldError)


def _parse(data: dict, source: str) -> World:
    c = data.get("corridor")
    if not isinstance(c, dict):
        raise WorldError(f"{source}: missing the [corridor] table")
    where = f"{source} [corridor]"
    length = _positive(_need(c, "length_m", float, where), "length_m", where)
    width = _positive(_need(c, "width_m", float, where), "width_m", where)
    height = _positive(_need(c, "height_m", float, where), "height_m", where)
    home = _need(c, "home", dict, where)
    hx = _need(home, "x_m", float, where + " home")
    hy = _need(home, "y_m", float, where + " home")
    hyaw = math.radians(_need(home, "yaw_deg", float, where + " home"))
    if not (0 < hx < length and abs(hy) < width / 2):
        raise WorldError(f"{where}: home ({hx}, {hy}) is outside the corridor")
    lights = tuple(float(v) for v in c.get("lights_x_m", []))
    doors = [
        _door(d, f"{source} doors[{i}]", source, (length, width, height))
        for i, d in enumerate(data.get("doors", []))
    ]
    _check_doors(doors, source)
    return World(
        str(c.get("name", "corridor")),
        length,
        width,
        height,
        Pose(hx, hy, hyaw),
        lights,
        tuple(doors),
        _people(data, source, {d.room for d in doors if d.room}),
        source,
    )


def _door(d: dict, where: str, source: str, box: tuple[float, float, float]) -> Door:
    """One ``[[doors]]`` table, checked against the corridor's (length, width, height)."""
    length, width, height = box
    door_id = _need(d, "id", str, where)
    w = f"{source} door {door_id!r}"
    wall = _need(d, "wall", str, w)
    if wall not in WALLS:
        raise WorldError(f"{w}: wall = {wall!r}; use one of {', '.join(WALLS)}")
    center = _need(d, "center_m", float, w)
    dw = _positive(_need(d, "width_m", float, w), "width_m", w)
    dh = _positive(_need(d, "height_m", float, w), "height_m", w)
    frame = float(d.get("frame_m", 0.07))
    span = width if wall == "end" else length
    lo, hi = (-width / 2, width / 2) if wall == "end" else (0.0, length)
    if center - dw / 2 - frame < lo or center + dw / 2 + frame > hi:
        raise WorldError(f"{w}: center_m = {center} puts the door outside its wall ({span} m)")
    if dh + frame > height:
        raise WorldError(f"{w}: height_m = {dh} (+ frame) is higher than the ceiling")
    kind = d.get("kind", "office")
    if kind not in ("office", "exit"):
        raise WorldError(f"{w}: kind = {kind!r}; use office or exit")
    plate = _plate(_need(d, "plate", dict, w), f"{w} plate", dw, dh) if "plate" in d else None
    return Door(door_id, wall, center, dw, dh, frame, str(d.get("room", "")), kind, plate)


def _plate(p: dict, where: str, door_width_m: float, door_height_m: float) -> Plate:
    """A door's ``plate`` table, checked to fit on the door."""
    plate = Plate(
        _need(p, "text", str, where),
        _positive(float(p.get("width_m", 0.30)), "width_m", where),
        _positive(float(p.get("height_m", 0.12)), "height_m", where),
        float(p.get("center_height_m", 1.55)),
    )
    if plate.width_m > door_width_m or plate.center_height_m + plate.height_m / 2 > door_height_m:
        raise WorldError(f"{where}: the plate does not fit on the door")
    if not plate.text.strip():
        raise WorldError(f"{where}: text is empty")
    return plate


def _check_doors(doors: list[Door], source: str) -> None:
    """Door ids are unique, and the doors of a wall do not overlap."""
    ids = [d.id for d in doors]
    for dup in {i for i in ids if ids.count(i) > 1}:
        raise WorldError(f"{source}: door id {dup!r} is used twice")
    for wall in WALLS:
        on = sorted((d for d in doors if d.wall == wall), key=lambda d: d.center_m)
        for a, b in itertools.pairwise(on):
            if a.center_m + a.width_m / 2 + a.frame_m > b.center_m - b.width_m / 2 - b.frame_m:
                raise WorldError(
                    f"{source}: doors {a.id!r} and {b.id!r} overlap on the {wall} wall"
                )


def _people(data: dict, source: str, rooms: set[str]) -> tuple[Person, ...]:
    """The ``[[people]]``, each in a room that has a door."""
    people = []
    for i, p in enumerate(data.get("people", [])):
        w = f"{source} people[{i}]"
        person = Person(_need(p, "name", str, w), str(p.get("title", "")), _need(p, "room", str, w))
        if person.room not in rooms:
            raise WorldError(f"{w}: room {person.room!r} of {person.name!r} has no door")
        people.append(person)
    return tuple(people)


def load_world(path: Path) -> World:
    """Read and check a map file.

    Raises:
        WorldError: naming the file and the field.
    """
    path = Path(path)
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except OSError as err:
        raise WorldError(f"{path}: cannot read the map ({err.strerror})") from err
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as err:
        raise WorldError(f"{path}: not a valid TOML map ({err})") from err
    return _parse(data, str(path))


def default_world() -> World:
    """The thesis's corridor, shipped as navigation/data/corridor.toml."""
    text = resources.files("navigation").joinpath("data/corridor.toml").read_text("utf-8")
    return _parse(tomllib.loads(text), "corridor.toml")
