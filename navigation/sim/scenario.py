"""Simulated deliveries: the simulated board on a real pty, the production driver, the rendered
camera, the mission; in virtual time (faster than real time, the same on every run) or live.

    scenario = make_scenario(default_world(), seed=3)           # randomised, or exact fields
    record = run_delivery(scenario)                             # a MissionRecord

A scenario fixes everything a run depends on: the world (names on the plates), the recipient,
the start pose, the lighting, which plate shows a highlight and from where, whether the
recipient is in to take the mail, an obstacle and when it stands in the way, a link outage.
Randomised scenarios (``make_scenario``) draw the start heading (+-15 deg) and lateral offset
(+-0.4 m), the recipient, the exposure and noise, the occupants' names (from a pool with
accents and Ñ), and, in one trial of five, a highlight on the recipient's plate.

The highlight is a specular reflection of a ceiling lamp: seen from the head-on reading
position (within ``glare_reach_m`` of the plate's normal) and not from the side, so the
mission's re-approach, which moves along the wall, gets rid of it, as on a real glossy plate.
"""

import math
from dataclasses import dataclass, replace

import numpy as np

from navigation._validate import whole
from navigation.geometry import Pose
from navigation.sim.render import RenderOptions
from navigation.world import Person, World

__all__ = ["Obstacle", "Scenario", "make_scenario"]

_FIRST = (
    "Álvaro",
    "María",
    "Iñigo",
    "Sofía",
    "Begoña",
    "Joaquín",
    "Ramón",
    "Lucía",
    "Núria",
    "Andrés",
    "Inés",
    "José",
    "Ángela",
    "Martín",
    "Elena",
    "Óscar",
    "Carmen",
    "Ignacio",
)
_LAST = (
    "Muñoz",
    "Núñez",
    "Ibáñez",
    "Peña",
    "Castaño",
    "Ordóñez",
    "García",
    "Martínez",
    "López",
    "Jiménez",
    "Sánchez",
    "Gómez",
    "Díaz",
    "Hernández",
    "Ruiz",
    "Álvarez",
    "Rodríguez",
    "Fernández",
    "Moreno",
    "Romero",
)
_TITLES = ("Dr.", "Ing.", "Prof.", "Lic.", "Dra.")


@dataclass(frozen=True)
class Obstacle:
    """Something in the robot's way: a point at (x_m, y_m) from ``from_s`` to ``until_s``
    (mission time), seen by the IR sensors within ``range_m`` ahead."""

    x_m: float
    y_m: float
    from_s: float = 0.0
    until_s: float = math.inf
    range_m: float = 0.5


@dataclass(frozen=True)
class Scenario:
    """Everything a simulated delivery depends on.

    Attributes:
        world: the map, with the names on its plates.
        recipient: the person to deliver to (need not be on any door).
        start_pose: the true start pose in the map (x_m, y_m, yaw_rad).
        options: how the camera takes pictures (exposure, noise).
        glare_door: a door whose plate shows a highlight from head on, or None.
        glare_reach_m: how far from the plate's normal the highlight is seen.
        present: the recipient is in and takes the mail (else nobody confirms).
        take_after_s: how long the recipient takes to come for the mail.
        obstacle: something in the way for a while, or None.
        link_outage: (from_s, seconds) when the board goes silent, or None.
        cancel_at_s, estop_at_s: mission time when someone cancels the mission or presses
            the emergency stop, or None.
        seed: the seed of the camera noise and the board's slip.
    """

    world: World
    recipient: str
    start_pose: Pose
    options: RenderOptions = RenderOptions()
    glare_door: str | None = None
    glare_reach_m: float = 0.12
    present: bool = True
    take_after_s: float = 3.0
    obstacle: Obstacle | None = None
    link_outage: tuple[float, float] | None = None
    cancel_at_s: float | None = None
    estop_at_s: float | None = None
    seed: int = 0

    def __post_init__(self) -> None:
        object.__setattr__(self, "start_pose", Pose(*self.start_pose))

    @property
    def expected_door(self) -> str | None:
        """The door of the recipient's office, from the map; None when on no door."""
        rooms = {p.name: p.room for p in self.world.people}
        room = rooms.get(self.recipient)
        return next((d.id for d in self.world.doors if d.plate and d.room == room), None)


def _random_names(world: World, rng: np.random.Generator) -> World:
    """The world with new occupants' names on its plates (titles, accents, Ñ)."""
    doors, people = [], []
    firsts = rng.permutation(len(_FIRST))
    lasts = rng.permutation(len(_LAST))
    k = 0
    for door in world.doors:
        if door.plate is None:
            doors.append(door)
            continue
        first, last = _FIRST[firsts[k]], _LAST[lasts[k]]
        title = _TITLES[int(rng.integers(len(_TITLES)))]
        k += 1
        people.append(Person(f"{first} {last}", title, door.room))
        text = f"{title} {first} {last}".upper()
        doors.append(replace(door, plate=replace(door.plate, text=text)))
    return replace(world, doors=tuple(doors), people=tuple(people))


def make_scenario(
    world: World, seed: int, recipient: str | None = None, *, randomise_names: bool = True
) -> Scenario:
    """A randomised scenario (see the module docstring); the same seed, the same scenario.

    Args:
        world: the map.
        seed: a non-negative integer.
        recipient: the person; drawn from the map's people when None (after new names).
        randomise_names: put new occupants' names on the plates (not when a recipient is
            given).

    Raises:
        UsageError: a negative or non-integer seed.
    """
    seed = whole(seed, "seed")
    rng = np.random.default_rng(seed)
    if randomise_names and recipient is None:
        world = _random_names(world, rng)
    if recipient is None:
        recipient = world.people[int(rng.integers(len(world.people)))].name
    hx, hy, hyaw = world.home
    start = Pose(hx, hy + float(rng.uniform(-0.4, 0.4)), hyaw + math.radians(rng.uniform(-15, 15)))
    options = RenderOptions(
        noise_sigma=float(rng.uniform(1.5, 3.5)),
        gain=float(rng.uniform(0.75, 1.25)),
        ambient=float(rng.uniform(0.45, 0.65)),
        lamp=float(rng.uniform(0.45, 0.65)),
    )
    glare = rng.random() < 0.2
    s = Scenario(world, recipient, start, options, seed=seed)
    return replace(s, glare_door=s.expected_door if glare else None)
