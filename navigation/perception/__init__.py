"""Glue between :mod:`vision` and the mission: reading a doorplate against the map's directory,
and telling which door the robot faces.

::

    reader = PlateReader(directory_from_world(world), engine="tesseract")
    reading = reader.read(frame)        # Reading: kind, person, text, detection
"""

from navigation._lazy import attach

_NAMES = {
    **dict.fromkeys(
        ["PlateReader", "ReadKind", "Reading", "directory_from_world"],
        "navigation.perception.plates",
    ),
    **dict.fromkeys(
        ["DoorSighting", "door_in_view", "offset_from_door_edges"], "navigation.perception.doors"
    ),
    "Measurement": "navigation.perception.measurement",
}
__all__ = sorted(_NAMES)
__getattr__, __dir__ = attach(__name__, _NAMES)
