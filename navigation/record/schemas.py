"""The recording's channels, their JSON schemas and their messages: a pure codec (no files, no
threads), shared by the writer's thread and the reader.

Every channel is JSON (``message_encoding="json"``) with a JSON schema
(``schema_encoding="jsonschema"``). The standard types are Foxglove's own schemas, shipped in
``schemas/`` byte for byte as ``foxglove/schemas`` publishes them (``schemas/jsonschema/``), so
Foxglove draws them as it draws any other recording. The rest are ours, ``mailbot.*``, defined
in this module (:data:`MAILBOT_SCHEMAS`). Times in messages are Foxglove's
``{"sec": int, "nsec": int}``; bytes are base64.

The channels (:data:`CHANNELS`)::

    /camera/image        foxglove.CompressedImage    every frame the mission took, JPEG
    /camera/calibration  foxglove.CameraCalibration  the camera model, once at the start
    /odom                foxglove.PoseInFrame        the odometry in the map frame, each tick
    /estimate            foxglove.PoseInFrame        the fused pose, each tick
    /truth               foxglove.PoseInFrame        the true pose (simulation only), each tick
    /tf                  foxglove.FrameTransform     map -> base_link (the estimate), each tick;
                                                     base_link -> camera, at the start
    /perception          foxglove.ImageAnnotations   what vision found in a frame: door edges
                                                     (LINE_LIST), the plate (LINE_LOOP), the text
    /cmd_vel             mailbot.VelocityCommand     the velocity commanded, each tick
    /ir                  mailbot.Ir                  the IR sensors, when the base reports them
    /battery             mailbot.Battery             the battery, at most once a second
    /mission             mailbot.MissionEvent        transitions, looks, reads, arrivals, ...
    /log                 foxglove.Log                the log records
    /serial              mailbot.SerialBytes         the raw bytes of the base's link

A frame's messages share its time stamp (Foxglove draws the annotations over the image they
belong to) and its sequence number: the MCAP message's ``sequence`` on ``/camera/image`` and
``/perception``, and ``seq`` in the ``look`` and ``read`` events of ``/mission``.

Our schemas, in short (every message also has ``timestamp``)::

    mailbot.VelocityCommand  v_m_s, w_rad_s                     (m/s, rad/s, counter-clockwise)
    mailbot.Ir               stamp_s, analog_v[3], analog_obstacle[3], digital_obstacle[2]
    mailbot.Battery          volts
    mailbot.MissionEvent     kind, seq (a frame's, or null), data (an object, by kind)
    mailbot.SerialBytes      direction (">" host to board, "<" board to host), data (base64)

A mission event's ``data``, by ``kind``:

* ``transition``: source, event, target (names), why, detail (as
  :meth:`navigation.mission.records.TransitionRecord.to_json`, less ``t_s``);
* ``look``: state, heading_rad, heading_sd_rad, offset_m, offset_sd_m (null when not
  measured), heading_used, offset_used, verdict, edges (the number of door edges);
* ``read``: door, kind (``ReadKind``), text, person (the directory's verdict, or null), score,
  corners ([[x, y], ...] TL, TR, BR, BL in pixels, or null);
* ``centred``: x_m, y_m, yaw_rad (the estimate);
* ``arrival``: person, door;
* ``handover``: person, door, taken, t_s, waited_s;
* ``outcome``: state, success, reason, door (the mission's end).
"""

import base64
import json
import logging
import math
from collections.abc import Mapping, Sequence
from functools import cache
from importlib import resources

import numpy as np
from scipy.spatial.transform import Rotation

from navigation.geometry import Pose
from vision.camera import CameraModel

__all__ = [
    "CHANNELS",
    "FOXGLOVE_SCHEMAS",
    "MAILBOT_SCHEMAS",
    "MESSAGE_ENCODING",
    "POSE_TOPICS",
    "SCHEMA_ENCODING",
    "battery_json",
    "camera_calibration",
    "compressed_image",
    "foxglove_level",
    "frame_transform",
    "image_annotations",
    "ir_json",
    "log_json",
    "matrix_quaternion",
    "mission_event",
    "nanoseconds",
    "pose_in_frame",
    "schema",
    "schema_data",
    "serial_json",
    "time_json",
    "velocity_command",
    "yaw_quaternion",
]

MESSAGE_ENCODING = "json"
SCHEMA_ENCODING = "jsonschema"

CHANNELS: Mapping[str, str] = {
    "/camera/image": "foxglove.CompressedImage",
    "/camera/calibration": "foxglove.CameraCalibration",
    "/odom": "foxglove.PoseInFrame",
    "/estimate": "foxglove.PoseInFrame",
    "/truth": "foxglove.PoseInFrame",
    "/tf": "foxglove.FrameTransform",
    "/perception": "foxglove.ImageAnnotations",
    "/cmd_vel": "mailbot.VelocityCommand",
    "/ir": "mailbot.Ir",
    "/battery": "mailbot.Battery",
    "/mission": "mailbot.MissionEvent",
    "/log": "foxglove.Log",
    "/serial": "mailbot.SerialBytes",
}
"""Every topic of a recording and its schema's name."""

POSE_TOPICS = ("/odom", "/estimate", "/truth")
"""The topics of planar poses in the map frame."""

FOXGLOVE_SCHEMAS = (
    "foxglove.CameraCalibration",
    "foxglove.CompressedImage",
    "foxglove.FrameTransform",
    "foxglove.ImageAnnotations",
    "foxglove.Log",
    "foxglove.PoseInFrame",
)
"""Foxglove's schemas that ship in ``schemas/`` (``foxglove.X`` is ``schemas/X.json``)."""

_JSON_SCHEMA = "https://json-schema.org/draft/2020-12/schema"
_TIME = {
    "type": "object",
    "title": "time",
    "properties": {
        "sec": {"type": "integer", "minimum": 0},
        "nsec": {"type": "integer", "minimum": 0, "maximum": 999999999},
    },
    "required": ["sec", "nsec"],
    "description": "Log time of the message (the recording's start plus mission time)",
}


def _ours(title: str, description: str, properties: Mapping[str, dict]) -> dict:
    """A ``mailbot.*`` schema: an object with a timestamp and ``properties``, all required."""
    props = {"timestamp": _TIME, **properties}
    return {
        "$schema": _JSON_SCHEMA,
        "title": title,
        "description": description,
        "type": "object",
        "properties": props,
        "required": list(props),
    }


def _numbers(n: int, kind: str, description: str) -> dict:
    return {
        "type": "array",
        "items": {"type": kind},
        "minItems": n,
        "maxItems": n,
        "description": description,
    }


MAILBOT_SCHEMAS: Mapping[str, dict] = {
    "mailbot.VelocityCommand": _ours(
        "mailbot.VelocityCommand",
        "The velocity the mission sent to the base (before the driver's limits)",
        {
            "v_m_s": {"type": "number", "description": "Forward speed, m/s"},
            "w_rad_s": {
                "type": "number",
                "description": "Yaw rate, rad/s, counter-clockwise positive",
            },
        },
    ),
    "mailbot.Ir": _ours(
        "mailbot.Ir",
        "The base's infrared sensors (mbase_driver.IrState)",
        {
            "stamp_s": {
                "type": "number",
                "description": "The driver's clock time of the report, s",
            },
            "analog_v": _numbers(3, "number", "The three analog sensors, volts"),
            "analog_obstacle": _numbers(3, "boolean", "Whether each analog sensor sees something"),
            "digital_obstacle": _numbers(2, "boolean", "The two digital inputs, pressed or not"),
        },
    ),
    "mailbot.Battery": _ours(
        "mailbot.Battery",
        "The base's battery",
        {"volts": {"type": "number", "description": "Battery voltage, V"}},
    ),
    "mailbot.MissionEvent": _ours(
        "mailbot.MissionEvent",
        "Something the mission did or decided: kind is transition, look, read, centred, "
        "arrival, handover or outcome; data's fields depend on it (navigation/record/schemas.py)",
        {
            "kind": {"type": "string", "description": "What happened"},
            "seq": {
                "type": ["integer", "null"],
                "description": "The sequence number of the frame it belongs to, or null",
            },
            "data": {"type": "object", "description": "What the mission knew of it"},
        },
    ),
    "mailbot.SerialBytes": _ours(
        "mailbot.SerialBytes",
        "Bytes that crossed the base's serial link, as mbase_driver's capture records them",
        {
            "direction": {
                "type": "string",
                "enum": [">", "<"],
                "description": "> host to board, < board to host",
            },
            "data": {"type": "string", "contentEncoding": "base64", "description": "The bytes"},
        },
    ),
}
"""Our own schemas, by name."""


@cache
def schema_data(name: str) -> bytes:
    """The schema ``name`` as the bytes a recording stores: Foxglove's file as published, ours
    as indented JSON.

    Raises:
        KeyError: no such schema here.
    """
    if name in MAILBOT_SCHEMAS:
        return json.dumps(MAILBOT_SCHEMAS[name], indent=2).encode()
    if name not in FOXGLOVE_SCHEMAS:
        raise KeyError(f"no schema {name!r}: the recording's are {', '.join(CHANNELS.values())}")
    file = name.removeprefix("foxglove.") + ".json"
    return resources.files("navigation.record").joinpath("schemas", file).read_bytes()


def schema(name: str) -> dict:
    """The schema ``name`` as a JSON object (a fresh copy)."""
    return json.loads(schema_data(name))


# --- the pieces of messages --------------------------------------------------------------


def nanoseconds(start_unix_ns: int, t_s: float) -> int:
    """The log time of mission time ``t_s``: ``start_unix_ns + round(t_s * 1e9)``."""
    return start_unix_ns + round(t_s * 1e9)


def time_json(stamp_ns: int) -> dict:
    """Foxglove's time of nanoseconds since the Unix epoch: ``{"sec", "nsec"}``."""
    sec, nsec = divmod(int(stamp_ns), 1_000_000_000)
    return {"sec": sec, "nsec": nsec}


def yaw_quaternion(yaw_rad: float) -> dict:
    """The quaternion of a turn by ``yaw_rad`` about z: ``{"x", "y", "z", "w"}``."""
    return {"x": 0.0, "y": 0.0, "z": math.sin(yaw_rad / 2), "w": math.cos(yaw_rad / 2)}


def matrix_quaternion(R: np.ndarray) -> dict:
    """The quaternion of a rotation matrix (3, 3), ``w >= 0``: ``{"x", "y", "z", "w"}``."""
    x, y, z, w = Rotation.from_matrix(np.asarray(R, dtype=np.float64)).as_quat()
    if w < 0:  # q and -q are the same turn: the one with w >= 0, as ROS writes them
        x, y, z, w = -x, -y, -z, -w
    return {"x": float(x), "y": float(y), "z": float(z), "w": float(w)}


def _vector3(x: float, y: float, z: float) -> dict:
    return {"x": float(x), "y": float(y), "z": float(z)}


def _point2(xy: Sequence[float]) -> dict:
    return {"x": float(xy[0]), "y": float(xy[1])}


def _colour(r: float, g: float, b: float, a: float = 1.0) -> dict:
    return {"r": r, "g": g, "b": b, "a": a}


_EDGE_COLOUR = _colour(0.1, 0.9, 0.2)
_PLATE_COLOUR = _colour(1.0, 0.8, 0.0)
_TEXT_COLOUR = _colour(1.0, 1.0, 1.0)
_TEXT_BACKGROUND = _colour(0.0, 0.0, 0.0, 0.6)
_NONE = _colour(0.0, 0.0, 0.0, 0.0)
_FONT_PX = 18.0
_POINTS, _LINE_LOOP, _LINE_LIST = 1, 2, 4  # foxglove.PointsAnnotationType


# --- Foxglove's messages -----------------------------------------------------------------


def compressed_image(stamp_ns: int, data: bytes, form: str = "jpeg") -> dict:
    """A ``foxglove.CompressedImage`` of encoded bytes ("jpeg" or "png") in the camera's
    frame."""
    return {
        "timestamp": time_json(stamp_ns),
        "frame_id": "camera",
        "data": base64.b64encode(data).decode("ascii"),
        "format": form,
    }


def camera_calibration(stamp_ns: int, camera: CameraModel) -> dict:
    """A ``foxglove.CameraCalibration`` of a camera model: ``plumb_bob`` (k1, k2, p1, p2, k3),
    K row-major, R the identity, P = [K | 0] (a single camera)."""
    K = camera.K
    P = np.hstack([K, np.zeros((3, 1))])
    return {
        "timestamp": time_json(stamp_ns),
        "frame_id": "camera",
        "width": int(camera.width_px),
        "height": int(camera.height_px),
        "distortion_model": "plumb_bob",
        "D": [float(d) for d in camera.dist],
        "K": [float(v) for v in K.ravel()],
        "R": [float(v) for v in np.eye(3).ravel()],
        "P": [float(v) for v in P.ravel()],
    }


def pose_in_frame(stamp_ns: int, pose: Pose, frame_id: str = "map") -> dict:
    """A ``foxglove.PoseInFrame`` of a planar pose (x_m, y_m, yaw_rad) on the floor."""
    return {
        "timestamp": time_json(stamp_ns),
        "frame_id": frame_id,
        "pose": {
            "position": _vector3(pose[0], pose[1], 0.0),
            "orientation": yaw_quaternion(pose[2]),
        },
    }


def frame_transform(stamp_ns: int, parent: str, child: str, transform: Pose | np.ndarray) -> dict:
    """A ``foxglove.FrameTransform``: the pose of ``child`` in ``parent``.

    Args:
        stamp_ns: the log time, ns since the Unix epoch.
        parent, child: the frames' names.
        transform: a planar :class:`Pose` (on the floor, turned about z), or a rigid 4 x 4
            transform ``T_parent_child`` (as :mod:`vision.mount` gives them).
    """
    if isinstance(transform, tuple):
        translation = _vector3(transform[0], transform[1], 0.0)
        rotation = yaw_quaternion(transform[2])
    else:
        T = np.asarray(transform, dtype=np.float64)
        translation = _vector3(*T[:3, 3])
        rotation = matrix_quaternion(T[:3, :3])
    return {
        "timestamp": time_json(stamp_ns),
        "parent_frame_id": parent,
        "child_frame_id": child,
        "translation": translation,
        "rotation": rotation,
    }


def _points(stamp: dict, kind: int, points: Sequence[Sequence[float]], colour: dict) -> dict:
    return {
        "timestamp": stamp,
        "type": kind,
        "points": [_point2(p) for p in points],
        "outline_color": colour,
        "outline_colors": [],
        "fill_color": _NONE,
        "thickness": 2.0,
    }


def image_annotations(
    stamp_ns: int,
    segments: Sequence[Sequence[float]] = (),
    quad: Sequence[Sequence[float]] | None = None,
    text: str | None = None,
) -> dict:
    """A ``foxglove.ImageAnnotations`` of what vision found in a frame (pixels of the image as
    taken).

    Args:
        stamp_ns: the frame's log time (Foxglove draws annotations on the image of that time).
        segments: door edges, each (x0, y0, x1, y1): one LINE_LIST.
        quad: the plate's corners, (x, y) each, TL, TR, BR, BL: a LINE_LOOP; or None.
        text: what was read, drawn above the plate (or at the top left), or None.
    """
    stamp = time_json(stamp_ns)
    points = []
    if len(segments):
        ends = [p for s in segments for p in ((s[0], s[1]), (s[2], s[3]))]
        points.append(_points(stamp, _LINE_LIST, ends, _EDGE_COLOUR))
    if quad is not None and len(quad):
        points.append(_points(stamp, _LINE_LOOP, quad, _PLATE_COLOUR))
    texts = []
    if text:
        at = (10.0, 10.0 + _FONT_PX) if quad is None or not len(quad) else quad[0]
        texts.append(
            {
                "timestamp": stamp,
                "position": _point2((at[0], max(_FONT_PX, at[1] - 4.0))),
                "text": text,
                "font_size": _FONT_PX,
                "text_color": _TEXT_COLOUR,
                "background_color": _TEXT_BACKGROUND,
            }
        )
    return {"circles": [], "points": points, "texts": texts}


def foxglove_level(levelno: int) -> int:
    """Foxglove's log level of a :mod:`logging` level: DEBUG 1, INFO 2, WARNING 3, ERROR 4,
    FATAL 5 (CRITICAL), UNKNOWN 0 below DEBUG."""
    for least, level in (
        (logging.CRITICAL, 5),
        (logging.ERROR, 4),
        (logging.WARNING, 3),
        (logging.INFO, 2),
        (logging.DEBUG, 1),
    ):
        if levelno >= least:
            return level
    return 0


def log_json(stamp_ns: int, levelno: int, name: str, message: str, file: str, line: int) -> dict:
    """A ``foxglove.Log`` of a log record (``levelno`` as :mod:`logging`'s)."""
    return {
        "timestamp": time_json(stamp_ns),
        "level": foxglove_level(levelno),
        "message": message,
        "name": name,
        "file": file,
        "line": max(0, int(line)),
    }


# --- ours --------------------------------------------------------------------------------


def velocity_command(stamp_ns: int, v_m_s: float, w_rad_s: float) -> dict:
    """A ``mailbot.VelocityCommand``."""
    return {"timestamp": time_json(stamp_ns), "v_m_s": float(v_m_s), "w_rad_s": float(w_rad_s)}


def ir_json(
    stamp_ns: int,
    stamp_s: float,
    analog_v: Sequence[float],
    analog_obstacle: Sequence[bool],
    digital_obstacle: Sequence[bool],
) -> dict:
    """A ``mailbot.Ir`` of an ``mbase_driver.IrState``'s fields."""
    return {
        "timestamp": time_json(stamp_ns),
        "stamp_s": float(stamp_s),
        "analog_v": [float(v) for v in analog_v],
        "analog_obstacle": [bool(o) for o in analog_obstacle],
        "digital_obstacle": [bool(o) for o in digital_obstacle],
    }


def battery_json(stamp_ns: int, volts: float) -> dict:
    """A ``mailbot.Battery``."""
    return {"timestamp": time_json(stamp_ns), "volts": float(volts)}


def mission_event(stamp_ns: int, kind: str, data: Mapping, seq: int | None = None) -> dict:
    """A ``mailbot.MissionEvent`` (``data`` plain JSON types)."""
    return {"timestamp": time_json(stamp_ns), "kind": kind, "seq": seq, "data": dict(data)}


def serial_json(stamp_ns: int, direction: str, data: bytes) -> dict:
    """A ``mailbot.SerialBytes``: ``direction`` ">" or "<"."""
    return {
        "timestamp": time_json(stamp_ns),
        "direction": direction,
        "data": base64.b64encode(data).decode("ascii"),
    }
