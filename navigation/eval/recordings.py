"""Recordings as evaluation items: the frames of ``run.mcap`` files, labelled with what the
recording knows, in the form the offline evaluations (``mailbot eval ...``) read and
``mailbot export`` writes (a folder of images and ``labels.jsonl``, see
:mod:`navigation.eval.dataset`).

Where each frame's labels come from:

* **truth**: a simulated run records ``/truth``, the robot's true pose at every tick; a frame
  is labelled from the true pose at its time (interpolated between the ticks around it) and
  the camera's mount (the recording's static transform base_link -> camera): exact labels.
* **map**: otherwise the map is the label, with the fused pose (``/estimate``) the mission had
  when it took the frame, the prediction of that tick, before the frame corrected it. Only
  once the mission has centred (its ``centred`` event): before, the robot's offset and heading
  are what it is measuring, not something it knows.
* **none**: a frame that neither gives (before centring, or a recording without poses).

The label fields are those of the simulator's data sets (:mod:`navigation.sim.datasets.corridor`):

* positioning, for frames whose camera looks along the corridor (within :data:`ALONG_DEG`
  either way): ``heading_deg`` and ``offset_m`` of the camera against the corridor, as the
  view measures them (looking back towards home, the heading from -x and the offset to the
  camera's left, the map's right); with truth also ``roll_deg`` and ``pitch_deg`` of the
  mount, so that the verdict is scored too (the map-based labels leave them out: the mount
  the robot was told of is not a measurement);
* doorplates, when a map is given: at a door the mission read (a ``read`` frame), that door's
  plate: ``door``, ``text``, and ``corners`` (projected from the pose, TL, TR, BR, BL) with
  ``visible: true`` when the whole plate is in view, else ``visible: false``; on other frames
  the nearest plate wholly in view within :data:`READ_DISTANCE_M` and :data:`READ_ANGLE_DEG`
  of its normal (the envelope of the simulator's doorplate views) is a plate to find; a plate
  only partly in view, or further off, makes the frame ``visible: false`` (it counts for
  neither); a frame with no plate in view has no doorplate fields (whatever is found there is
  a false detection). Without a pose the frame is ``visible: false``. Map-based corners carry
  the fused pose's error (a few pixels). Glare is not recorded, so no frame is labelled
  glared.

Besides them each label says ``recording``, ``seq``, ``t_s``, ``role`` (``look``, ``read`` or
``frame``), ``labels`` (``truth``, ``map`` or ``none``) and the ``pose`` used; the evaluations
ignore these.

An input (:func:`recordings_in`) is a recording (any file: one that is not MCAP is named as
such), or a folder with neither images nor ``labels.jsonl`` at its top that holds ``.mcap``
files anywhere below it (a folder of run folders). Frames are named
``<recording>_<seq>.<jpg|png>``, the recording's path below the folder with ``/`` made ``_``.
:func:`read_items` writes the frames and labels into a temporary folder, exactly as
:func:`export_frames` does, and reads them back with :func:`~navigation.eval.dataset.
read_dataset`, so that an evaluation of a recording and of its export are the same.

The map: the evaluations and commands take ``--map`` as they always have (default: the thesis
corridor). A recording whose metadata names a map (key ``map``) of another file name gives a
warning; what decides is :func:`check_fits`: the doors and people the recording names must be
the map's, and its poses inside the corridor.
"""

import bisect
import json
import logging
import math
import struct
import tempfile
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from mcap.exceptions import McapError
from mcap.records import Channel, Message
from mcap.stream_reader import StreamReader
from scipy.spatial.transform import Rotation
from zstandard import ZstdError

from navigation.errors import DatasetError, DatasetWriteError, RecordError, WorldError
from navigation.eval.dataset import LABELS, Field, Labelled, read_dataset
from navigation.geometry import Pose, wrap_angle
from navigation.io import NewRunFolder, RunFolder
from navigation.mission.records import pose_json
from navigation.record.reader import Frame, RecordedRun, TimedPose, read_recording
from navigation.world import Door, World, default_world
from texture.imagefile import IMAGE_SUFFIXES
from vision.camera import THESIS_CAMERA, CameraModel
from vision.mount import OPTICAL_FROM_BODY, CameraMount

__all__ = [
    "ALONG_DEG",
    "COMMAND",
    "READ_ANGLE_DEG",
    "READ_DISTANCE_M",
    "RECORDING_SUFFIX",
    "ExportSummary",
    "PoseTrack",
    "Source",
    "check_fits",
    "export_frames",
    "frame_labels",
    "frame_suffix",
    "load_recording",
    "read_items",
    "read_sources",
    "recorded_mount",
    "recordings_in",
]

log = logging.getLogger(__name__)

RECORDING_SUFFIX = ".mcap"
COMMAND = "export"
"""The command whose run folders :func:`export_frames` writes (:class:`~navigation.io.
NewRunFolder`)."""

ALONG_DEG = 25.0
"""A frame's camera looks along the corridor within this many degrees of either way along it
(the mission's own rule for the door edges' offset: |cos yaw| > 0.9)."""

READ_DISTANCE_M = 2.0
READ_ANGLE_DEG = 30.0
"""A plate wholly in view is one to find on a frame the mission did not read it on when the
camera is at most this far from it (horizontally) and this far off its normal: the envelope
the simulator's doorplate views are drawn from."""

_FRONT_M = 0.05  # a corner nearer the camera's plane than this is behind it
_CORRIDOR_MARGIN_M = 0.5  # a pose this far outside the map's corridor: another building
_PNG = b"\x89PNG\r\n\x1a\n"
_JPEG = b"\xff\xd8\xff"
_NORMALS = {"left": (0.0, -1.0), "right": (0.0, 1.0), "end": (-1.0, 0.0)}  # into the corridor
# what mcap's stream reader raises for a file cut short or damaged past the header
_UNREADABLE = (McapError, ZstdError, struct.error, ValueError, KeyError, RuntimeError, EOFError)


# --- inputs ----------------------------------------------------------------------------------


def recordings_in(source: Path) -> tuple[Path, ...] | None:
    """The recordings an evaluation input names, or None when it is a folder of images.

    Args:
        source: a file (a recording, ``.mcap`` or not), a ``.mcap`` path, or a folder.

    Returns:
        ``(source,)`` for a file or a ``.mcap`` path (missing ones too: reading names them);
        for a folder with neither images nor ``labels.jsonl`` at its top, the ``.mcap`` files
        anywhere below it, sorted (None when there are none); None for any other folder or
        path (an image folder, read as today).
    """
    source = Path(source)
    if source.is_file() or (source.suffix.lower() == RECORDING_SUFFIX and not source.is_dir()):
        return (source,)
    if not source.is_dir():
        return None
    top = [p for p in source.iterdir() if p.is_file()]
    if any(p.name == LABELS or p.suffix.lower() in IMAGE_SUFFIXES for p in top):
        return None
    found = sorted(p for p in source.rglob(f"*{RECORDING_SUFFIX}") if p.is_file())
    return tuple(found) or None


def load_recording(path: Path) -> RecordedRun:
    """A recording with its frames.

    Raises:
        RecordError: the file is missing, not MCAP, damaged, no mailbot recording
            (:func:`~navigation.record.reader.read_recording`), or has no camera frames.
    """
    run = read_recording(Path(path))
    if not run.frames:
        raise RecordError(
            f"{path}: a recording without camera frames (no /camera/image messages): nothing "
            "to evaluate or replay; record a run with its camera, or give another recording"
        )
    return run


def frame_suffix(frame: Frame, path: Path) -> str:
    """The file suffix of a recorded frame's bytes: ``.jpg`` or ``.png``.

    Raises:
        RecordError: the bytes are neither JPEG nor PNG.
    """
    if frame.data.startswith(_JPEG):
        return ".jpg"
    if frame.data.startswith(_PNG):
        return ".png"
    raise RecordError(
        f"{path}: frame {frame.seq} at {frame.t_s:.3f} s is neither JPEG nor PNG (it starts "
        f"with {frame.data[:8]!r}); give a recording mailbot wrote"
    )


def recorded_mount(path: Path) -> CameraMount:
    """The camera's mount on the robot from the recording's static transform base_link ->
    camera (``/tf``, written at the start), or the default mount when it has none.

    Args:
        path: a recording that :func:`~navigation.record.reader.read_recording` reads.
    """
    channels: dict[int, str] = {}
    try:
        with Path(path).open("rb") as file:
            for record in StreamReader(file).records:
                if isinstance(record, Channel):
                    channels[record.id] = record.topic
                elif isinstance(record, Message) and channels.get(record.channel_id) == "/tf":
                    msg = json.loads(record.data)
                    if (msg["parent_frame_id"], msg["child_frame_id"]) == ("base_link", "camera"):
                        return _mount(msg)
    except (*_UNREADABLE, OSError):  # cut short before it, or unreadable: read_recording says
        pass
    log.warning("%s: no base_link -> camera transform recorded; the default mount is taken", path)
    return CameraMount()


def _mount(msg: Mapping) -> CameraMount:
    """The mount of a ``foxglove.FrameTransform`` base_link -> camera (the optical frame)."""
    t, q = msg["translation"], msg["rotation"]
    optical = Rotation.from_quat([q["x"], q["y"], q["z"], q["w"]]).as_matrix()
    body = optical @ OPTICAL_FROM_BODY  # the mount's R_z(yaw) R_y(pitch) R_x(roll)
    yaw, pitch, roll = Rotation.from_matrix(body).as_euler("ZYX")
    return CameraMount(
        float(t["x"]), float(t["y"]), float(t["z"]), float(roll), float(pitch), float(yaw)
    )


# --- the map ---------------------------------------------------------------------------------


def check_fits(run: RecordedRun, world: World) -> None:
    """Check that a recording was made in ``world``: the doors its events name are the map's,
    the people it read are the map's, and its poses lie inside the map's corridor.

    Raises:
        WorldError: naming the recording, the map and what does not fit.
    """
    where = f"{run.path}: the recording does not fit the map {world.source}"
    remedy = "give the map the robot ran in (--map)"
    doors = {d.id for d in world.doors}
    named = {
        str(e.data["door"])
        for e in run.events
        if e.kind in ("read", "arrival", "outcome", "handover") and e.data.get("door") is not None
    }
    if named - doors:
        raise WorldError(
            f"{where}: it names door(s) {', '.join(sorted(named - doors))}, which the map has "
            f"not (its doors: {', '.join(sorted(doors))}); {remedy}"
        )
    people = {p.name for p in world.people}
    read = {str(e.data["person"]) for e in run.events if e.kind == "read" and e.data.get("person")}
    if read - people:
        raise WorldError(
            f"{where}: it read {', '.join(sorted(read - people))} on the plates, who are not "
            f"in the map (its people: {', '.join(sorted(people))}); {remedy}"
        )
    m = _CORRIDOR_MARGIN_M
    half = world.width_m / 2
    for topic in ("/truth", "/estimate"):
        for p in run.poses.get(topic, ()):
            x, y = p.pose.x_m, p.pose.y_m
            if not (-m <= x <= world.length_m + m and -half - m <= y <= half + m):
                raise WorldError(
                    f"{where}: its {topic} at {p.t_s:.2f} s is x {x:.2f} m, y {y:+.2f} m, "
                    f"outside the map's corridor ({world.length_m:g} x {world.width_m:g} m); "
                    f"{remedy}"
                )
    _compare_names(run, world)


def _compare_names(run: RecordedRun, world: World) -> None:
    """Warn when the recording's metadata names a map of another file than ``world``'s."""
    recorded = run.metadata.get("map")
    if recorded and Path(recorded).name != Path(world.source).name:
        log.warning(
            "%s: recorded with the map %s; evaluated against %s", run.path, recorded, world.source
        )


# --- poses at a frame ------------------------------------------------------------------------


class PoseTrack:
    """The poses of one topic of a recording, found by time (the labels' and the replay's
    one lookup)."""

    def __init__(self, poses: Sequence[TimedPose]) -> None:
        self.poses = tuple(poses)
        self.times = [p.t_s for p in self.poses]

    def __bool__(self) -> bool:
        return bool(self.poses)

    def latest(self, t_s: float) -> Pose | None:
        """The last pose at or before ``t_s`` (the mission's estimate when it took a frame)."""
        i = bisect.bisect_right(self.times, t_s) - 1
        return self.poses[i].pose if i >= 0 else None

    def at(self, t_s: float) -> Pose:
        """The pose at ``t_s``, interpolated between the two around it (the first or last
        outside them)."""
        i = bisect.bisect_left(self.times, t_s)
        if i < len(self.times) and self.times[i] == t_s:
            return self.poses[i].pose
        if i == 0:
            return self.poses[0].pose
        if i == len(self.times):
            return self.poses[-1].pose
        a, b = self.poses[i - 1], self.poses[i]
        f = (t_s - a.t_s) / (b.t_s - a.t_s)
        yaw = a.pose.yaw_rad + f * wrap_angle(b.pose.yaw_rad - a.pose.yaw_rad)
        return Pose(
            a.pose.x_m + f * (b.pose.x_m - a.pose.x_m),
            a.pose.y_m + f * (b.pose.y_m - a.pose.y_m),
            wrap_angle(yaw),
        )


# --- labels ----------------------------------------------------------------------------------


def _positioning(pose: Pose, mount: CameraMount, truth: bool) -> dict:
    """heading_deg and offset_m of the camera against the corridor (and with truth the mount's
    roll and pitch), or nothing when it does not look along the corridor."""
    yaw = pose.yaw_rad + mount.yaw_rad
    y = pose.y_m + mount.x_m * math.sin(pose.yaw_rad) + mount.y_m * math.cos(pose.yaw_rad)
    along = math.radians(ALONG_DEG)
    ahead, back = wrap_angle(yaw), wrap_angle(yaw - math.pi)
    if abs(ahead) <= along:
        heading, offset = ahead, y
    elif abs(back) <= along:
        heading, offset = back, -y
    else:
        return {}
    out = {"heading_deg": math.degrees(heading), "offset_m": offset}
    if truth:
        out.update(roll_deg=math.degrees(mount.roll_rad), pitch_deg=math.degrees(mount.pitch_rad))
    return out


@dataclass(frozen=True)
class _PlateView:
    """A plate as the camera sees it from a pose."""

    door: Door
    corners_px: np.ndarray  # (4, 2), NaN where not projected
    whole: bool  # every corner in the image
    seen: bool  # some corner in the image
    distance_m: float  # camera to plate centre, horizontally
    angle_deg: float  # off the plate's normal


def _plate_view(
    world: World, door: Door, camera: CameraModel, mount: CameraMount, pose: Pose
) -> _PlateView:
    corners = world.plate_corners(door)
    pc = mount.map_to_camera(corners, *pose)
    uv = camera.project(pc)
    ideal = camera.without_distortion().project(pc)
    w, h = camera.size
    # far outside the image the distortion polynomial folds back: only rays near the image
    near = (
        (pc[:, 2] > _FRONT_M)
        & (ideal[:, 0] > -0.5 * w)
        & (ideal[:, 0] < 1.5 * w)
        & (ideal[:, 1] > -0.5 * h)
        & (ideal[:, 1] < 1.5 * h)
    )
    uv[~near] = np.nan
    inside = (
        np.isfinite(uv).all(axis=1)
        & (uv[:, 0] >= 0)
        & (uv[:, 0] <= w - 1)
        & (uv[:, 1] >= 0)
        & (uv[:, 1] <= h - 1)
    )
    cam = mount.T_map_cam(*pose)[:2, 3]
    centre = corners.mean(axis=0)[:2]
    d = cam - centre
    distance = float(np.hypot(*d))
    cos = float(np.dot(d, _NORMALS[door.wall]) / distance) if distance > 0 else 1.0
    angle = math.degrees(math.acos(min(1.0, max(-1.0, cos))))
    return _PlateView(door, uv, bool(inside.all()), bool(inside.any()), distance, angle)


def _doorplate(
    world: World,
    camera: CameraModel,
    mount: CameraMount,
    pose: Pose | None,
    read_door: str | None,
) -> dict:
    """The doorplate fields of a frame (see the module docstring)."""
    target = world.door(read_door) if read_door is not None else None
    if target is not None and target.plate is None:
        target = None
    if pose is None:
        out: dict = {"visible": False}
        if target is not None:
            out.update(door=target.id, text=target.plate.text)
        return out
    views = [_plate_view(world, d, camera, mount, pose) for d in world.doors if d.plate is not None]
    if target is not None:
        view = next(v for v in views if v.door.id == target.id)
    else:
        findable = [
            v
            for v in views
            if v.whole and v.distance_m <= READ_DISTANCE_M and v.angle_deg <= READ_ANGLE_DEG
        ]
        view = min(findable, key=lambda v: v.distance_m, default=None)
    if view is None:
        return {"visible": False} if any(v.seen for v in views) else {}
    out = {"door": view.door.id, "text": view.door.plate.text, "visible": view.whole}
    if view.whole:
        out["corners"] = [[float(x), float(y)] for x, y in view.corners_px]
    return out


def frame_labels(
    run: RecordedRun,
    world: World | None = None,
    mount: CameraMount | None = None,
    prefix: str = "run",
) -> list[dict]:
    """The label of every frame of a recording (see the module docstring), in frame order.

    Args:
        run: the recording.
        world: the map, for the doorplate fields (None: positioning fields only).
        mount: the camera's mount (default: :func:`recorded_mount` of the recording).
        prefix: the frames' names start with it: ``<prefix>_<seq>.<jpg|png>``.

    Returns:
        One JSON object per frame, ``image`` first.

    Raises:
        RecordError: a frame that is neither JPEG nor PNG.
    """
    mount = recorded_mount(run.path) if mount is None else mount
    camera = run.calibration or THESIS_CAMERA
    truth = PoseTrack(run.poses.get("/truth", ()))
    estimate = PoseTrack(run.poses.get("/estimate", ()))
    centred = next((e.t_s for e in run.events if e.kind == "centred"), None)
    roles = {e.seq: e for e in run.events if e.kind in ("look", "read") and e.seq is not None}
    out = []
    for frame in run.frames:
        event = roles.get(frame.seq)
        pose, source = None, "none"
        if truth:
            pose, source = truth.at(frame.t_s), "truth"
        elif estimate and centred is not None and frame.t_s >= centred:
            pose = estimate.latest(frame.t_s)
            source = "map" if pose is not None else "none"
        label: dict = {
            "image": f"{prefix}_{frame.seq:05d}{frame_suffix(frame, run.path)}",
            "recording": str(run.path),
            "seq": frame.seq,
            "t_s": frame.t_s,
            "role": "frame" if event is None else event.kind,
            "labels": source,
            "pose": pose_json(pose),
        }
        if pose is not None:
            label.update(_positioning(pose, mount, source == "truth"))
        if world is not None:
            door = None if event is None or event.kind != "read" else event.data.get("door")
            label.update(_doorplate(world, camera, mount, pose, door))
        out.append(label)
    return out


# --- frames and labels into a folder ---------------------------------------------------------


@dataclass(frozen=True)
class Source:
    """A recording to write out: its file, the name its frames start with, and what it holds."""

    path: Path
    prefix: str
    run: RecordedRun


def read_sources(
    source: Path,
    paths: Sequence[Path],
    world: World | None = None,
    camera: CameraModel | None = None,
) -> tuple[Source, ...]:
    """The recordings of an input, read and checked, each with the prefix of its frames.

    Args:
        source: the input (a recording, or the folder the paths were found in).
        paths: its recordings (:func:`recordings_in`).
        world: when given, each recording must fit it (:func:`check_fits`).
        camera: when given, each recording's camera must be this one.

    Raises:
        RecordError: a recording that cannot be read, or has no frames.
        WorldError: a recording that does not fit the map.
        DatasetError: a recording of another camera than ``camera``.
    """
    source = Path(source)
    out: list[Source] = []
    used: set[str] = set()
    for path in paths:
        path = Path(path)
        run = load_recording(path)
        if world is not None:
            check_fits(run, world)
        if camera is not None and run.calibration is not None and run.calibration != camera:
            raise DatasetError(
                f"{path}: taken with the camera {_camera_text(run.calibration)}, not the one "
                f"given ({_camera_text(camera)}); give the camera file of the camera that took "
                "it (--camera)"
            )
        if path == source:
            prefix = path.stem
        else:
            prefix = "_".join(path.relative_to(source).with_suffix("").parts)
        name, k = prefix, 1
        while name in used:
            k += 1
            name = f"{prefix}-{k}"
        used.add(name)
        out.append(Source(path, name, run))
    return tuple(out)


def _camera_text(camera: CameraModel) -> str:
    return f"{camera.width_px} x {camera.height_px} px, fx {camera.fx:.3f}, fy {camera.fy:.3f}"


def _write(sources: Iterable[Source], folder: RunFolder, world: World | None) -> list[dict]:
    """Every frame of the sources as it was recorded, and ``labels.jsonl``; the labels."""
    labels: list[dict] = []
    for src in sources:
        frames = {f.seq: f for f in src.run.frames}
        for label in frame_labels(src.run, world, prefix=src.prefix):
            folder.data(label["image"], frames[label["seq"]].data)
            labels.append(label)
    folder.text(LABELS, "".join(json.dumps(x, ensure_ascii=False) + "\n" for x in labels))
    return labels


class _Items(tuple):
    """Labelled items whose images are in a temporary folder, removed with the items (the
    folder's own finaliser, when the last reference to it goes)."""

    folder: tempfile.TemporaryDirectory


def read_items(
    source: Path,
    fields: Sequence[Field],
    world: World | None = None,
    camera: CameraModel | None = None,
) -> tuple[Labelled, ...]:
    """The items of an evaluation input: a folder of images as
    :func:`~navigation.eval.dataset.read_dataset` reads it, or the frames of a recording or of
    a folder of recordings, labelled (see the module docstring).

    Args:
        source: the folder of images, the recording, or the folder of recordings.
        fields: the label fields the evaluation reads.
        world: the map (recordings only): the doorplate labels come from it and the
            recordings must fit it; None: positioning labels only.
        camera: the camera the evaluation assumes (recordings only): a recording taken with
            another is refused.

    Returns:
        The items, in frame order, recording after recording. Those of recordings have their
        images in a temporary folder that lives as long as the returned tuple.

    Raises:
        DatasetError: an unusable folder of images, or a recording of another camera.
        RecordError: a recording that cannot be read or has no frames.
        WorldError: a recording that does not fit the map.
    """
    paths = recordings_in(source)
    if paths is None:
        return read_dataset(source, fields)
    sources = read_sources(source, paths, world, camera)
    tmp = tempfile.TemporaryDirectory(prefix="mailbot-frames-")
    try:
        folder = RunFolder(Path(tmp.name))
        _write(sources, folder, world)
        items = _Items(read_dataset(folder.path, fields))
    except BaseException:
        tmp.cleanup()
        raise
    items.folder = tmp
    return items


@dataclass(frozen=True)
class ExportSummary:
    """What :func:`export_frames` wrote.

    Attributes:
        out_dir: the folder.
        labels: its ``labels.jsonl``.
        recordings: the recordings read.
        frames: frames written.
        labelled: frames per label source: ``truth``, ``map``, ``none``.
    """

    out_dir: Path
    labels: Path
    recordings: tuple[Path, ...]
    frames: int
    labelled: dict[str, int]


def export_frames(
    source: Path, out_dir: Path, world: World | None = None, *, force: bool = False
) -> ExportSummary:
    """Write the frames of a recording (or of a folder of recordings) as a labelled folder:
    each frame as it was recorded (JPEG or PNG) and ``labels.jsonl``.

    Args:
        source: the recording, or a folder of recordings.
        out_dir: the folder, written whole or not at all (:class:`~navigation.io.
            NewRunFolder`): new or empty; with ``force`` an earlier export there is
            replaced (a folder mailbot did not write never is).
        world: the map the doorplate labels come from (default: the thesis corridor).
        force: replace an earlier export in ``out_dir``.

    Returns:
        What was written.

    Raises:
        DatasetWriteError: ``out_dir`` is not empty (without ``force``), is a file, is a
            folder mailbot did not write or a run of another command, holds ``source``, or
            cannot be written.
        DatasetError: ``source`` holds no recordings (a folder of images).
        RecordError: a recording that cannot be read or has no frames.
        WorldError: a recording that does not fit the map.
    """
    source, out = Path(source), Path(out_dir)
    world = world or default_world()
    if not force and out.is_dir() and any(out.iterdir()):
        raise DatasetWriteError(
            f"{out}: the folder is not empty; give a new or empty folder, or --force to replace "
            "an earlier export there (a folder mailbot did not write is never replaced)"
        )
    new = NewRunFolder(out, COMMAND, inputs=[source])
    paths = recordings_in(source)
    if paths is None:
        raise DatasetError(
            f"{source}: no recording (a .mcap file, or a folder of them); give a run.mcap"
        )
    sources = read_sources(source, paths, world)
    with new as folder:
        labels = _write(sources, folder, world)
    counts = {k: sum(1 for x in labels if x["labels"] == k) for k in ("truth", "map", "none")}
    return ExportSummary(out, out / LABELS, tuple(s.path for s in sources), len(labels), counts)
