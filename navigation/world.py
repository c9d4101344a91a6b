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


# the keys of each table of a map, and the tables at its top
_KEYS = {
    "map": ("corridor", "doors", "people"),
    "corridor": ("name", "length_m", "width_m", "height_m", "home", "lights_x_m"),
    "home": ("x_m", "y_m", "yaw_deg"),
    "door": ("id", "wall", "center_m", "width_m", "height_m", "frame_m", "room", "kind", "plate"),
    "plate": ("text", "width_m", "height_m", "center_height_m"),
    "person": ("name", "title", "room"),
}
# no corridor of a building is longer than this, nor a coordinate further out (metres)
_FARTHEST_M = 10_000.0


def _known(table: dict, what: str, where: str) -> None:
    """Every key of ``table`` is one a ``what`` table has (a misspelt key is not ignored)."""
    for key in table:
        if key not in _KEYS[what]:
            raise WorldError(
                f"{where}: unknown key {key!r}; a {what} table has {', '.join(_KEYS[what])}"
            )


def _need(table: dict, key: str, kind: type, where: str, default: Any = None) -> Any:
    """``table[key]`` of type ``kind`` (``default`` when absent, unless None); a number is
    finite and within a building's size."""
    if key not in table:
        if default is not None:
            return default
        raise WorldError(f"{where}: missing field {key!r}; add it (see the thesis map)")
    value = table[key]
    ok = (isinstance(value, kind) and not isinstance(value, bool)) or (
        kind is float and isinstance(value, int) and not isinstance(value, bool)
    )
    if not ok:
        raise WorldError(f"{where}: {key} = {value!r} should be a {kind.__name__}")
    if kind is float:
        value = float(value)
        if not (math.isfinite(value) and abs(value) <= _FARTHEST_M):
            raise WorldError(
                f"{where}: {key} = {value!r}; use a finite number within {_FARTHEST_M:g}"
            )
    return value


def _positive(value: object, key: str, where: str) -> float:
    return positive(value, f"{where}: {key}", error=WorldError)


def _parse(data: dict, source: str) -> World:
    _known(data, "map", source)
    c = data.get("corridor")
    if not isinstance(c, dict):
        raise WorldError(
            f"{source}: missing the [corridor] table; a map has [corridor], [[doors]] and "
            "[[people]] (see the thesis map, navigation/data/corridor.toml)"
        )
    where = f"{source} [corridor]"
    _known(c, "corridor", where)
    length = _positive(_need(c, "length_m", float, where), "length_m", where)
    width = _positive(_need(c, "width_m", float, where), "width_m", where)
    height = _positive(_need(c, "height_m", float, where), "height_m", where)
    home = _need(c, "home", dict, where)
    _known(home, "home", where + " home")
    hx = _need(home, "x_m", float, where + " home")
    hy = _need(home, "y_m", float, where + " home")
    hyaw = math.radians(_need(home, "yaw_deg", float, where + " home"))
    if not (0 < hx < length and abs(hy) < width / 2):
        raise WorldError(f"{where}: home ({hx}, {hy}) is outside the corridor")
    lights = _need(c, "lights_x_m", list, where, default=[])
    lights = tuple(_need({"lights_x_m": x}, "lights_x_m", float, where) for x in lights)
    doors = [
        _door(d, f"{source} doors[{i}]", source, (length, width, height))
        for i, d in enumerate(_tables(data, "doors", source))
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
    _known(d, "door", w)
    wall = _need(d, "wall", str, w)
    if wall not in WALLS:
        raise WorldError(f"{w}: wall = {wall!r}; use one of {', '.join(WALLS)}")
    center = _need(d, "center_m", float, w)
    dw = _positive(_need(d, "width_m", float, w), "width_m", w)
    dh = _positive(_need(d, "height_m", float, w), "height_m", w)
    frame = _need(d, "frame_m", float, w, default=0.07)
    span = width if wall == "end" else length
    lo, hi = (-width / 2, width / 2) if wall == "end" else (0.0, length)
    if center - dw / 2 - frame < lo or center + dw / 2 + frame > hi:
        raise WorldError(f"{w}: center_m = {center} puts the door outside its wall ({span} m)")
    if dh + frame > height:
        raise WorldError(f"{w}: height_m = {dh} (+ frame) is higher than the ceiling")
    kind = _need(d, "kind", str, w, default="office")
    if kind not in ("office", "exit"):
        raise WorldError(f"{w}: kind = {kind!r}; use office or exit")
    plate = _plate(_need(d, "plate", dict, w), f"{w} plate", dw, dh) if "plate" in d else None
    room = _need(d, "room", str, w, default="")
    return Door(door_id, wall, center, dw, dh, frame, room, kind, plate)


def _plate(p: dict, where: str, door_width_m: float, door_height_m: float) -> Plate:
    """A door's ``plate`` table, checked to fit on the door."""
    _known(p, "plate", where)
    plate = Plate(
        _need(p, "text", str, where),
        _positive(_need(p, "width_m", float, where, default=0.30), "width_m", where),
        _positive(_need(p, "height_m", float, where, default=0.12), "height_m", where),
        _need(p, "center_height_m", float, where, default=1.55),
    )
    if plate.width_m > door_width_m or plate.center_height_m + plate.height_m / 2 > door_height_m:
        raise WorldError(f"{where}: the plate does not fit on the door")
    if not plate.text.strip():
        raise WorldError(f"{where}: text is empty")
    return plate


def _tables(data: dict, key: str, source: str) -> list[dict]:
    """The ``[[key]]`` array of tables (none when absent)."""
    tables = data.get(key, [])
    if not (isinstance(tables, list) and all(isinstance(t, dict) for t in tables)):
        raise WorldError(f"{source}: {key} must be an array of tables, written [[{key}]]")
    return tables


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
    for i, p in enumerate(_tables(data, "people", source)):
        w = f"{source} people[{i}]"
        _known(p, "person", w)
        title = _need(p, "title", str, w, default="")
        person = Person(_need(p, "name", str, w), title, _need(p, "room", str, w))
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
        raise WorldError(
            f"{path}: cannot read the map ({err.strerror}); give the path of a map file"
        ) from err
    except UnicodeDecodeError as err:
        raise WorldError(f"{path}: not UTF-8 ({err.reason}); save the map as UTF-8") from err
    except tomllib.TOMLDecodeError as err:
        raise WorldError(f"{path}: not valid TOML ({err}); fix the line it names") from err
    return _parse(data, str(path))


def default_world() -> World:
    """The thesis's corridor, shipped as navigation/data/corridor.toml."""
    text = resources.files("navigation").joinpath("data/corridor.toml").read_text("utf-8")
    return _parse(tomllib.loads(text), "corridor.toml")
