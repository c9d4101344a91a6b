"""``mailbot replay``: today's perception over a recording's frames, each decision compared with
the one the run recorded.

For every ``look`` of ``/mission`` (a frame taken to correct the pose) the frame's view is made
again (:func:`vision.positioning.corridor_view` with the recording's camera) and measured
(:func:`navigation.mission.looking.measure`) at the fused pose the mission had when it took
the frame (the last ``/estimate`` at or before it: the tick's prediction, which the mission
measured against); the verdict, the number of door edges, the heading and the offset with
their standard deviations are compared. For every ``read`` (a frame taken at a door) the plate
is found and read again with the same OCR engine and matched against the map's directory; the
kind (the directory's verdict, no plate, glare), the text, the person, the score and the
corners are compared. Whether the fusion used a look's measurements is recorded but not
replayed: it depends on the fuser's state, which the recording does not hold.

Agreement is within :class:`ReplayTolerances`: the precision the recording keeps (headings to
1e-6 rad, offsets to 1e-5 m, scores to 1e-4, corners as computed), so that the same code on
the same pixels agrees exactly. The pixels are the same only when the frames were recorded
losslessly (PNG); a JPEG frame is not the frame the mission decided on, and the compression
alone moves offsets by centimetres and changes letters of a read, so a replay of JPEG frames
says so (:attr:`Replay.lossless`) and its disagreements include the compression's.

::

    replay = replay_recording(Path("run.mcap"), engine="template", workers=1)
    replay.agrees, replay.counts()  # False, {"look": (14, 14), "read": (0, 3), "all": (14, 17)}
    write_replay(replay, Path("out/replay"))  # replay.json, report.md, frames/*.png

The map is ``world`` (default: the thesis corridor), checked against the recording
(:func:`~navigation.eval.recordings.check_fits`); the engine is ``engine``, else the
recording's metadata's ``engine``, else :data:`DEFAULT_ENGINE`.
"""

import logging
import math
import unicodedata
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from navigation.errors import RecordError, UsageError
from navigation.eval.recordings import PoseTrack, check_fits, frame_suffix, load_recording
from navigation.geometry import Pose
from navigation.io import NewRunFolder
from navigation.mission.looking import measure
from navigation.mission.records import pose_json, rounded
from navigation.parallel import run_all
from navigation.perception.plates import PlateReader, directory_from_world
from navigation.record.reader import Frame, RecordedRun
from navigation.report.markdown import pct, table
from navigation.world import World, default_world
from vision.camera import THESIS_CAMERA, CameraModel
from vision.positioning.corridor import corridor_view

__all__ = [
    "COMMAND",
    "DEFAULT_ENGINE",
    "ENGINES",
    "KINDS",
    "Comparison",
    "Difference",
    "Replay",
    "ReplayTolerances",
    "replay_recording",
    "write_replay",
]

log = logging.getLogger(__name__)

COMMAND = "replay"
"""The command whose run folders :func:`write_replay` writes."""

ENGINES = ("tesseract", "template")
DEFAULT_ENGINE = "tesseract"
"""The engine of a recording whose metadata does not name one (the mission's default)."""

KINDS = ("look", "read")
"""The decisions replayed, as ``/mission`` names them."""

_LOOK_FIELDS = ("verdict", "edges", "heading_rad", "heading_sd_rad", "offset_m", "offset_sd_m")
_READ_FIELDS = ("kind", "text", "person", "score", "corners")


@dataclass(frozen=True)
class ReplayTolerances:
    """How far a replayed number may be from the recorded one and agree. The defaults are
    the recording's precision (it rounds a look's heading to 6 decimals, its offset to 5, a
    read's score to 4), so the same code on the same pixels agrees; a verdict, a number of
    edges, a kind, a text and a person agree only when equal.

    Attributes:
        heading_rad: a look's heading and its sd, rad.
        offset_m: a look's offset and its sd, m.
        score: a read's match score.
        corners_px: each coordinate of a read's plate corners, px.
    """

    heading_rad: float = 1e-6
    offset_m: float = 1e-5
    score: float = 1e-4
    corners_px: float = 1e-6

    def __post_init__(self) -> None:
        for name in ("heading_rad", "offset_m", "score", "corners_px"):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and math.isfinite(value) and value >= 0):
                raise UsageError(f"ReplayTolerances.{name} = {value!r}: give a finite number >= 0")

    def of(self, name: str) -> float:
        """The tolerance of a field (0 for the fields compared for equality)."""
        if name.startswith("heading"):
            return self.heading_rad
        if name.startswith("offset"):
            return self.offset_m
        return {"score": self.score, "corners": self.corners_px}.get(name, 0.0)


@dataclass(frozen=True)
class Difference:
    """A field whose replayed value is not the recorded one (beyond its tolerance)."""

    field: str
    recorded: Any
    replayed: Any

    def to_json(self) -> dict:
        return {"field": self.field, "recorded": self.recorded, "replayed": self.replayed}


@dataclass(frozen=True)
class Comparison:
    """One decision, recorded and replayed.

    Attributes:
        kind: "look" or "read".
        seq: the frame's sequence number.
        t_s: the frame's mission time, s.
        recorded: the recorded fields (the ``/mission`` event's data).
        replayed: the same fields, replayed (rounded as the recording rounds them).
        differences: the fields that do not agree, in the order of the fields.
        frame: the frame (its bytes as recorded).
        pose: the fused pose a look was measured at (None for a read).
        segments: the replayed view's door edges (x0, y0, x1, y1), px, for the pictures.
    """

    kind: str
    seq: int
    t_s: float
    recorded: Mapping[str, Any]
    replayed: Mapping[str, Any]
    differences: tuple[Difference, ...]
    frame: Frame = field(repr=False)
    pose: Pose | None = None
    segments: tuple[tuple[float, float, float, float], ...] = field(default=(), repr=False)

    @property
    def agrees(self) -> bool:
        """Every field agrees."""
        return not self.differences

    def to_json(self) -> dict:
        return {
            "kind": self.kind,
            "seq": self.seq,
            "t_s": self.t_s,
            "agrees": self.agrees,
            "pose": pose_json(self.pose),
            "recorded": dict(self.recorded),
            "replayed": dict(self.replayed),
            "differences": [d.to_json() for d in self.differences],
        }


@dataclass(frozen=True)
class Replay:
    """A recording replayed.

    Attributes:
        path: the recording.
        map_source: the map's file (``corridor.toml`` for the thesis corridor).
        engine: the OCR engine of the reads.
        lossless: every frame was recorded losslessly (PNG): the replay sees the pixels the
            mission saw.
        tolerances: what agreeing meant.
        comparisons: every look and read, in the order of the frames.
        missing: frames of looks and reads that the recording does not hold (the recorder
            dropped them), by sequence number: not replayed.
        frames: frames in the recording.
        duration_s: the recording's mission time, s.
    """

    path: Path
    map_source: str
    engine: str
    lossless: bool
    tolerances: ReplayTolerances
    comparisons: tuple[Comparison, ...]
    missing: tuple[int, ...]
    frames: int
    duration_s: float

    @property
    def agrees(self) -> bool:
        """Every decision replayed agrees."""
        return all(c.agrees for c in self.comparisons)

    @property
    def disagreements(self) -> tuple[Comparison, ...]:
        return tuple(c for c in self.comparisons if not c.agrees)

    def counts(self) -> dict[str, tuple[int, int]]:
        """(agreeing, compared) per kind ("look", "read") and for "all"."""
        out = {}
        for kind in (*KINDS, "all"):
            these = [c for c in self.comparisons if kind in ("all", c.kind)]
            out[kind] = (sum(c.agrees for c in these), len(these))
        return out

    def summary(self) -> dict:
        """The figures: per kind and in all, agreeing, compared and their share."""
        return {
            kind: {"agree": a, "compared": n, "agreement": a / n if n else None}
            for kind, (a, n) in self.counts().items()
        }

    def to_json(self) -> dict:
        """``replay.json``: the setting, the summary, every comparison, the disagreements'
        sequence numbers."""
        return {
            "recording": str(self.path),
            "map": self.map_source,
            "engine": self.engine,
            "frames_lossless": self.lossless,
            "frames": self.frames,
            "duration_s": self.duration_s,
            "tolerances": {
                "heading_rad": self.tolerances.heading_rad,
                "offset_m": self.tolerances.offset_m,
                "score": self.tolerances.score,
                "corners_px": self.tolerances.corners_px,
            },
            "summary": self.summary(),
            "disagreements": [c.seq for c in self.disagreements],
            "missing_frames": list(self.missing),
            "comparisons": [c.to_json() for c in self.comparisons],
        }


# --- one decision (a worker's job) -----------------------------------------------------------


@dataclass(frozen=True)
class _Job:
    kind: str
    seq: int
    frame: bytes
    recorded: Mapping[str, Any]
    pose: Pose | None
    world: World
    camera: CameraModel
    engine: str
    tolerances: ReplayTolerances


_READERS: dict[tuple[World, str], PlateReader] = {}  # per process: the engines stay open


def _reader(world: World, engine: str) -> PlateReader:
    key = (world, engine)
    if key not in _READERS:
        _READERS[key] = PlateReader(directory_from_world(world), engine)
    return _READERS[key]


def _decode(data: bytes, seq: int) -> np.ndarray:
    image = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_COLOR)
    if image is None:
        raise RecordError(f"frame {seq} is no image OpenCV decodes (JPEG or PNG)")
    return image


def _replay(job: _Job) -> tuple[dict, list[Difference], tuple]:
    """Replay one decision: its replayed fields, its differences, the view's door edges."""
    image = _decode(job.frame, job.seq)
    if job.kind == "look":
        view = corridor_view(image, job.camera)
        heading, offset = measure(view, job.world, job.pose)
        raw = {
            "verdict": view.verdict.value,
            "edges": len(view.edges),
            "heading_rad": None if heading is None else heading.value,
            "heading_sd_rad": None if heading is None else heading.sd,
            "offset_m": None if offset is None else offset.value,
            "offset_sd_m": None if offset is None else offset.sd,
        }
        shown = {
            k: rounded(v, 6 if k.startswith("heading") else 5) if k in _LOOK_FIELDS[2:] else v
            for k, v in raw.items()
        }
        segments = tuple(
            (e.segment.x0, e.segment.y0, e.segment.x1, e.segment.y1) for e in view.edges
        )
        fields = _LOOK_FIELDS
    else:
        reading = _reader(job.world, job.engine).read(image)
        m = reading.match
        corners = reading.corners_px
        raw = {
            "kind": reading.kind.value,
            "text": reading.text,
            "person": None if m is None or m.person is None else m.person.name,
            "score": None if m is None else m.score,
            "corners": None if corners is None else [[float(x), float(y)] for x, y in corners],
        }
        shown = {**raw, "score": rounded(raw["score"], 4)}
        segments = ()
        fields = _READ_FIELDS
    differences = [
        Difference(name, job.recorded.get(name), shown[name])
        for name in fields
        if not _agree(job.recorded.get(name), raw[name], job.tolerances.of(name))
    ]
    return shown, differences, segments


def _agree(recorded: Any, replayed: Any, tolerance: float) -> bool:
    """Equal, or numbers (or lists of them) within ``tolerance`` of each other."""
    if recorded is None or replayed is None:
        return recorded is None and replayed is None
    if isinstance(recorded, list | tuple) and isinstance(replayed, list | tuple):
        return len(recorded) == len(replayed) and all(
            _agree(a, b, tolerance) for a, b in zip(recorded, replayed, strict=True)
        )
    numbers = (int, float)
    if (
        isinstance(recorded, numbers)
        and isinstance(replayed, numbers)
        and not isinstance(recorded, bool)
        and not isinstance(replayed, bool)
        and tolerance > 0
    ):
        return abs(float(recorded) - float(replayed)) <= tolerance
    return recorded == replayed


# --- the recording ---------------------------------------------------------------------------


def _engine(run: RecordedRun, engine: str | None) -> str:
    if engine is None:
        engine = run.metadata.get("engine") or DEFAULT_ENGINE
        where = f"{run.path}: its metadata's engine"
    else:
        where = "engine"
    if engine not in ENGINES:
        raise UsageError(f"{where} {engine!r}: use one of {', '.join(ENGINES)}")
    return engine


def replay_recording(
    path: Path,
    world: World | None = None,
    *,
    engine: str | None = None,
    workers: int | None = None,
    progress: Callable[[Iterable, int], Iterable] | None = None,
    tolerances: ReplayTolerances = ReplayTolerances(),
    scheduler: str | None = None,
) -> Replay:
    """Replay every look and read of a recording with today's perception.

    Args:
        path: the recording (``run.mcap``).
        world: the map the run was in (default: the thesis corridor).
        engine: the OCR engine to read with (default: the recording's metadata's ``engine``,
            else :data:`DEFAULT_ENGINE`).
        workers: processes (default: one per core).
        progress: wraps the frames' iterable, given their count (a progress bar).
        tolerances: what agreeing means.
        scheduler: a Dask scheduler's address, to replay on its workers (each job carries its
            frame); see :func:`navigation.parallel.run_all`.

    Returns:
        Each decision recorded and replayed.

    Raises:
        RecordError: the recording cannot be read, has no frames, has no looks or reads, or
            looks without the fused pose (``/estimate``).
        WorldError: the recording does not fit the map.
        UsageError: an unknown engine (given, or in the metadata), a scheduler that cannot be
            used.
        DatasetError: workers < 1.
    """
    path = Path(path)
    run = load_recording(path)
    world = world or default_world()
    check_fits(run, world)
    engine = _engine(run, engine)
    events = [e for e in run.events if e.kind in KINDS and e.seq is not None]
    if not events:
        raise RecordError(
            f"{path}: a recording without looks or reads (no mission decided on its frames: a "
            "drive by hand?): nothing to replay; evaluate its frames with `mailbot eval` instead"
        )
    estimate = PoseTrack(run.poses.get("/estimate", ()))
    if any(e.kind == "look" for e in events) and not estimate:
        raise RecordError(
            f"{path}: looks without the fused pose (/estimate): they cannot be measured again; "
            "give a recording of a mission"
        )
    frames = {f.seq: f for f in run.frames}
    camera = run.calibration or THESIS_CAMERA
    lossless = all(frame_suffix(f, path) == ".png" for f in run.frames)
    jobs, kept, missing = [], [], []
    for e in sorted(events, key=lambda e: e.seq):
        frame = frames.get(e.seq)
        if frame is None:
            missing.append(e.seq)
            continue
        pose = None
        if e.kind == "look":
            pose = estimate.latest(frame.t_s) or estimate.poses[0].pose
        recorded = dict(e.data)
        jobs.append(
            _Job(e.kind, e.seq, frame.data, recorded, pose, world, camera, engine, tolerances)
        )
        kept.append((e, frame, pose))
    if missing:
        log.warning(
            "%s: %d frame(s) of looks or reads not in the recording (dropped when it was "
            "written): %s",
            path,
            len(missing),
            ", ".join(map(str, missing)),
        )
    results = run_all(_replay, jobs, workers, progress, scheduler=scheduler)
    comparisons = tuple(
        Comparison(e.kind, e.seq, frame.t_s, dict(e.data), shown, tuple(diffs), frame, pose, segs)
        for (e, frame, pose), (shown, diffs, segs) in zip(kept, results, strict=True)
    )
    return Replay(
        path,
        world.source,
        engine,
        lossless,
        tolerances,
        comparisons,
        tuple(missing),
        len(run.frames),
        run.duration_s,
    )


# --- the run folder --------------------------------------------------------------------------

_RECORDED, _REPLAYED, _WHITE, _RED = (0, 220, 255), (255, 200, 40), (255, 255, 255), (60, 60, 240)
_LINE_PX = 20


_MARKS = {"\u0301": "'", "\u0300": "`", "\u0303": "~", "\u0308": '"', "\u0302": "^"}


def _ascii(text: str) -> str:
    """What OpenCV's fonts can draw: an accent after its letter (``Á`` as ``A'``, ``Ñ`` as
    ``N~``, so that a read with and one without it differ in the picture too), other letters
    as ``?``."""
    out = []
    for ch in unicodedata.normalize("NFD", text):
        if unicodedata.combining(ch):
            out.append(_MARKS.get(ch, ""))
        else:
            out.append(ch if ch.isascii() else "?")
    return "".join(out)


def _look_text(values: Mapping[str, Any]) -> str:
    def number(key: str, scale: float, unit: str, fmt: str) -> str:
        v = values.get(key)
        return "-" if v is None else f"{v * scale:{fmt}}{unit}"

    return (
        f"{values.get('verdict')}, {values.get('edges')} edges, heading "
        f"{number('heading_rad', 180 / math.pi, ' deg', '+.4f')}, offset "
        f"{number('offset_m', 100, ' cm', '+.3f')}"
    )


def _read_text(values: Mapping[str, Any]) -> str:
    return f"{values.get('kind')}: '{values.get('text')}' -> {values.get('person') or '-'}"


def _picture(c: Comparison) -> np.ndarray:
    """The frame with both results drawn: a look's replayed view (its door edges, corridor
    lines and verdict), a read's recorded plate (yellow) and replayed plate (blue); below it
    the recorded and the replayed values, and which fields differ."""
    image = _decode(c.frame.data, c.seq)
    if c.kind == "look":
        for x0, y0, x1, y1 in c.segments:
            cv2.line(image, (round(x0), round(y0)), (round(x1), round(y1)), _REPLAYED, 2)
        describe = _look_text
    else:
        for corners, colour in (
            (c.recorded.get("corners"), _RECORDED),
            (c.replayed["corners"], _REPLAYED),
        ):
            if corners:
                quad = np.round(np.array(corners)).astype(np.int32)
                cv2.polylines(image, [quad], True, colour, 2, cv2.LINE_AA)
        describe = _read_text
    lines = [
        (
            f"{c.kind} {c.seq} at {c.t_s:.2f} s differs in: "
            + ", ".join(d.field for d in c.differences),
            _RED,
        ),
        ("recorded: " + describe(c.recorded), _RECORDED),
        ("replayed: " + describe(c.replayed), _REPLAYED),
    ]
    band = np.zeros((_LINE_PX * len(lines) + 8, image.shape[1], 3), np.uint8)
    for i, (text, colour) in enumerate(lines):
        cv2.putText(
            band,
            _ascii(text),
            (6, 18 + _LINE_PX * i),
            cv2.FONT_HERSHEY_SIMPLEX,
            0.45,
            colour if i else _WHITE,
            1,
            cv2.LINE_AA,
        )
    return np.vstack([image, band])


def _value(v: Any) -> str:
    if isinstance(v, float):
        return f"{v:.6g}"
    if isinstance(v, list):
        return "[" + ", ".join(_value(x) for x in v) + "]"
    return "-" if v is None else str(v)


def _report(replay: Replay, pictures: Mapping[int, str]) -> str:
    rows = []
    names = {"look": "looks", "read": "reads", "all": "all"}
    for kind, (a, n) in replay.counts().items():
        rows.append((names[kind], n, a, pct(a / n if n else None)))
    t = replay.tolerances
    frames = (
        "PNG (lossless: the pixels the mission saw)"
        if replay.lossless
        else "JPEG (lossy: not the pixels the mission decided on; the compression alone can "
        "make a replay differ)"
    )
    lines = [
        f"# Replay of {replay.path.name}",
        "",
        f"`{replay.path}`: {replay.frames} frames, {replay.duration_s:.1f} s of mission time; "
        f"map `{replay.map_source}`, OCR engine {replay.engine}; frames {frames}.",
        "",
        table(("decisions", "compared", "agree", "agreement"), rows, align="lrrr"),
        "",
        f"Agreement within: heading {t.heading_rad:g} rad, offset {t.offset_m:g} m, score "
        f"{t.score:g}, corners {t.corners_px:g} px; verdict, edges, kind, text and person "
        "equal. Whether the fusion used a look is not replayed.",
    ]
    if replay.missing:
        lines += [
            "",
            f"Frames not in the recording (not replayed): {', '.join(map(str, replay.missing))}.",
        ]
    lines += ["", "## Disagreements", ""]
    if not replay.disagreements:
        lines.append("None: every decision replayed as it was recorded.")
    else:
        rows = [
            (
                c.kind,
                c.seq,
                f"{c.t_s:.2f}",
                d.field,
                _value(d.recorded),
                _value(d.replayed),
                f"[png]({pictures[c.seq]})",
            )
            for c in replay.disagreements
            for d in c.differences
        ]
        header = ("kind", "seq", "t (s)", "field", "recorded", "replayed", "frame")
        lines.append(table(header, rows, align="lrrllll"))
    return "\n".join(lines) + "\n"


def write_replay(replay: Replay, out: Path) -> dict[str, Path]:
    """Write a replay's run folder: ``replay.json``, ``report.md`` and each disagreeing frame
    with both results drawn (``frames/<kind>_<seq>.png``).

    Args:
        replay: the replay.
        out: the folder, written whole or not at all (:class:`~navigation.io.NewRunFolder`);
            an earlier replay there is replaced.

    Returns:
        The files by name: ``json``, ``report``, and ``frames`` (the folder of pictures).

    Raises:
        DatasetWriteError: ``out`` cannot take the run (a file, a folder mailbot did not
            write, a run of another command, one that holds the recording), or a file in it
            cannot be written.
    """
    new = NewRunFolder(out, COMMAND, inputs=[replay.path])
    with new as folder:
        pictures = {}
        for c in replay.disagreements:
            name = f"frames/{c.kind}_{c.seq:05d}.png"
            folder.image(name, _picture(c))
            pictures[c.seq] = name
        folder.json("replay.json", replay.to_json())
        folder.text("report.md", _report(replay, pictures))
    out = Path(out)
    return {"json": out / "replay.json", "report": out / "report.md", "frames": out / "frames"}
