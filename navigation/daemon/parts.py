"""What the onboard daemon is told and what it runs on: :class:`ServeOptions` (``mailbot serve``'s
options), :class:`Parts` (the database, the base, the camera, the reader, the voice, opened by
:func:`navigation.daemon.service.serve`) and, in simulation, :class:`SimParts`."""

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from mbase_driver import MBase, SimulatedBoard
from navigation.daemon.camera import Grabber
from navigation.daemon.hub import Hub
from navigation.daemon.queue import Queue
from navigation.daemon.speech import Announcer
from navigation.perception.plates import PlateReader
from navigation.sim.delivery import SimPeople
from navigation.world import World
from vision.camera import CameraModel

__all__ = ["Parts", "ServeOptions", "SimParts"]


@dataclass(frozen=True)
class ServeOptions:
    """What ``mailbot serve`` was told.

    Attributes:
        db: the queue's database file.
        runs: the folder the trips' run folders go into.
        world: the map.
        port: the base's serial port (ignored with ``sim``).
        camera: the camera source (``parse_source``'s forms; ``sim`` renders).
        camera_model: the camera's intrinsics, distortion and size.
        sim: the simulated board and camera instead of the robot's.
        absent: in ``sim``, people who do not answer the robot.
        engine: the OCR engine.
        fps: the camera's frame rate, frames/s.
        progress: called with a line of text for the log of each trip (None: logging only).
    """

    db: Path
    runs: Path
    world: World
    port: str | None
    camera: str
    camera_model: CameraModel
    sim: bool = False
    absent: tuple[str, ...] = ()
    engine: str = "tesseract"
    fps: float = 15.0
    progress: Callable[[str], None] | None = None


@dataclass
class SimParts:
    """The simulated robot's parts: its board and its people."""

    board: SimulatedBoard
    people: SimPeople


@dataclass
class Parts:
    """What the daemon runs on, opened in order and closed in reverse."""

    queue: Queue
    base: MBase
    grabber: Grabber
    reader: PlateReader
    announcer: Announcer
    hub: Hub
    sim: SimParts | None = None
