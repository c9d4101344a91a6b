"""What a simulated delivery leaves behind: its track, key frames and record, and the summary
of many trials. Pure records, no I/O (:mod:`navigation.report.mission` writes them).
"""

import math
import re
import statistics
from collections import Counter
from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import numpy as np

from navigation.errors import UsageError
from navigation.geometry import Pose
from navigation.mission.fsm import State
from navigation.mission.records import (
    ReadRecord,
    TransitionRecord,
    checked_pose,
    pose_json,
    rounded,
)
from navigation.mission.trip import Handover
from texture.stats import wilson_interval

__all__ = ["KeyFrame", "MissionRecord", "TrackPoint", "TrialsSummary", "summarise"]


@dataclass(frozen=True)
class TrackPoint:
    """Where the robot was, thought it was, and what state it was in, at one instant.

    Attributes:
        t_s: simulated time, s.
        state: the mission state.
        true: the simulator's pose (x_m, y_m, yaw_rad), map frame; None on a real robot.
        odom: the base's odometry, already put into the map frame by the runner.
        est: the mission's estimate (odometry corrected by what the camera sees).
    """

    t_s: float
    state: State
    true: Pose
    odom: Pose
    est: Pose

    def __post_init__(self) -> None:
        object.__setattr__(self, "true", checked_pose(self.true, "true", optional=True))
        for name in ("odom", "est"):
            object.__setattr__(self, name, checked_pose(getattr(self, name), name))

    def to_json(self) -> dict:
        return {
            "t_s": rounded(self.t_s, 3),
            "state": self.state.name,
            "true": pose_json(self.true),
            "odom": pose_json(self.odom),
            "est": pose_json(self.est),
        }


@dataclass(frozen=True, eq=False)
class KeyFrame:
    """A camera frame worth keeping, with what perception found in it.

    Compared by identity (it holds an array).

    Attributes:
        t_s: simulated time, s.
        kind: what it shows: "centring", "plate", "delivery", ... (names its file).
        caption: a line to write on it (any Unicode: "DR. ÁLVARO MUÑOZ").
        image: uint8, (H, W) grey or (H, W, 3) BGR.
        segments: line segments found, (x1, y1, x2, y2) in pixels.
        plate_corners: the plate's corners TL, TR, BR, BL, (x, y) in pixels, or None.
        text: what was read, written under the caption.
    """

    t_s: float
    kind: str
    caption: str
    image: np.ndarray
    segments: tuple[tuple[float, float, float, float], ...] = ()
    plate_corners: tuple[tuple[float, float], ...] | None = None
    text: str = ""

    def __post_init__(self) -> None:
        img = self.image
        if not isinstance(img, np.ndarray):
            raise UsageError(
                f"key frame {self.kind!r}: image is a {type(img).__name__}; give a numpy array"
            )
        if img.dtype != np.uint8:
            raise UsageError(
                f"key frame {self.kind!r}: image is {img.dtype}; convert it to uint8 first"
            )
        if not (img.ndim == 2 or (img.ndim == 3 and img.shape[2] == 3)) or min(img.shape[:2]) < 1:
            raise UsageError(
                f"key frame {self.kind!r}: image of shape {img.shape}; give "
                "(H, W) grey or (H, W, 3) BGR"
            )
        segments = tuple(tuple(float(v) for v in s) for s in self.segments)
        if any(len(s) != 4 for s in segments):
            raise UsageError(f"key frame {self.kind!r}: segments must be (x1, y1, x2, y2)")
        object.__setattr__(self, "segments", segments)
        if self.plate_corners is not None:
            corners = tuple(tuple(float(v) for v in c) for c in self.plate_corners)
            if len(corners) < 3 or any(len(c) != 2 for c in corners):
                raise UsageError(
                    f"key frame {self.kind!r}: plate_corners must be 3 or more (x, y) points"
                )
            object.__setattr__(self, "plate_corners", corners)

    def file_name(self, index: int) -> str:
        """Its file in a run folder: ``keyframes/NN_kind.png`` (NN from 00, the kind made
        safe for a file name)."""
        safe = re.sub(r"[^A-Za-z0-9_-]+", "-", self.kind).strip("-") or "frame"
        return f"keyframes/{index:02d}_{safe}.png"

    def to_json(self, index: int) -> dict:
        """Time, kind, caption and file name (the image itself goes to the file)."""
        return {
            "t_s": rounded(self.t_s, 3),
            "kind": self.kind,
            "caption": self.caption,
            "file": self.file_name(index),
        }


@dataclass(frozen=True)
class MissionRecord:
    """One simulated delivery, start to end.

    Attributes:
        recipient: whom the mail was for.
        expected_door: the door of the recipient's office, None if they have none.
        success: the mail was delivered (the mission ended DONE).
        reason: why it ended ("delivered", "could not centre", "recipient absent", ...).
        door_id: the door the robot stopped at to deliver, None if it did not.
        time_s: simulated duration, s.
        wall_time_s: real (wall-clock) duration, s.
        distance_m: distance driven (true), m.
        final_pose_error: the estimated final pose minus the true one (x_m, y_m, yaw_rad), or
            None.
        centring_error: (|heading| rad, |offset| m), true, right after centring, or None.
        transitions, track, readings, keyframes: in time order.
        seed: the simulation's seed.
        start_pose: the true pose at the start (x_m, y_m, yaw_rad), if not the home pose.
        handovers: a trip's handovers (:class:`~navigation.mission.trip.Handover`), in order;
            empty for a single delivery.
    """

    recipient: str
    expected_door: str | None
    success: bool
    reason: str
    door_id: str | None
    time_s: float
    wall_time_s: float
    distance_m: float
    final_pose_error: Pose | None
    centring_error: tuple[float, float] | None
    transitions: tuple[TransitionRecord, ...]
    track: tuple[TrackPoint, ...]
    readings: tuple[ReadRecord, ...]
    keyframes: tuple[KeyFrame, ...]
    seed: int | None = None
    start_pose: Pose | None = None
    handovers: tuple[Handover, ...] = ()

    def __post_init__(self) -> None:
        for name in ("time_s", "wall_time_s", "distance_m"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise UsageError(f"{name} = {value}: must be a finite number >= 0")
        for name in ("transitions", "track", "readings", "keyframes", "handovers"):
            object.__setattr__(self, name, tuple(getattr(self, name)))
        object.__setattr__(
            self, "final_pose_error", checked_pose(self.final_pose_error, "final_pose_error", True)
        )
        object.__setattr__(self, "start_pose", checked_pose(self.start_pose, "start_pose", True))
        if self.centring_error is not None:
            ce = tuple(abs(float(v)) for v in self.centring_error)
            if len(ce) != 2:
                raise UsageError(
                    f"centring_error = {self.centring_error!r}: give (|heading| rad, |offset| m)"
                )
            object.__setattr__(self, "centring_error", ce)

    @property
    def speedup(self) -> float:
        """Simulated time over wall-clock time (infinity for no wall-clock time)."""
        return self.time_s / self.wall_time_s if self.wall_time_s > 0 else math.inf

    @property
    def failure_cause(self) -> str | None:
        """None on success, else :attr:`reason`."""
        return None if self.success else self.reason

    @property
    def right_door(self) -> bool:
        """It stopped at the recipient's door, or at none when they have none."""
        return self.door_id == self.expected_door

    def to_json(self, compact: bool = False) -> dict:
        """Everything but the images; ``compact`` leaves out the track and key frames."""
        ce = self.centring_error
        out = {
            "recipient": self.recipient,
            "expected_door": self.expected_door,
            "door_id": self.door_id,
            "success": bool(self.success),
            "right_door": self.right_door,
            "reason": self.reason,
            "failure_cause": self.failure_cause,
            "seed": self.seed,
            "start_pose": pose_json(self.start_pose),
            "time_s": rounded(self.time_s, 3),
            "wall_time_s": rounded(self.wall_time_s, 3),
            "speedup": rounded(self.speedup, 3),
            "distance_m": rounded(self.distance_m, 4),
            "final_pose_error": None
            if self.final_pose_error is None
            else {
                "dx_m": rounded(self.final_pose_error[0], 4),
                "dy_m": rounded(self.final_pose_error[1], 4),
                "dyaw_deg": rounded(math.degrees(self.final_pose_error[2]), 3),
            },
            "centring_error": None
            if ce is None
            else {"heading_deg": rounded(math.degrees(ce[0]), 3), "offset_m": rounded(ce[1], 4)},
            "transitions": [t.to_json() for t in self.transitions],
            "readings": [r.to_json() for r in self.readings],
        }
        if self.handovers:
            out["handovers"] = [h.to_json() for h in self.handovers]
        if not compact:
            out["track"] = [p.to_json() for p in self.track]
            out["keyframes"] = [k.to_json(i) for i, k in enumerate(self.keyframes)]
        return out


@dataclass(frozen=True)
class TrialsSummary:
    """What many simulated deliveries measured.

    Attributes:
        trials, successes: counts.
        success_rate: successes / trials; success_ci: its 95 % Wilson interval.
        right_doors: trials that stopped at the recipient's door (or at none when they have
            none); right_door_rate, right_door_ci: its rate and 95 % Wilson interval.
        time_median_s, time_p90_s: simulated time per delivery, of successes only (None
            without any); p90 interpolates linearly between order statistics.
        speedup_median: median simulated / wall-clock time (None without a finite one).
        centring_n: trials with a centring error;
        heading_max_deg, heading_median_deg: |heading| right after centring, degrees;
        offset_max_cm, offset_median_cm: |offset| right after centring, centimetres
            (None without any).
        failures_by_cause: (cause, count), most frequent first, then by name.
    """

    trials: int
    successes: int
    success_rate: float
    success_ci: tuple[float, float]
    right_doors: int
    right_door_rate: float
    right_door_ci: tuple[float, float]
    time_median_s: float | None
    time_p90_s: float | None
    speedup_median: float | None
    centring_n: int
    heading_max_deg: float | None
    heading_median_deg: float | None
    offset_max_cm: float | None
    offset_median_cm: float | None
    failures_by_cause: tuple[tuple[str, int], ...]

    @property
    def failures(self) -> dict[str, int]:
        """Cause -> number of trials that failed for it."""
        return dict(self.failures_by_cause)

    def to_json(self) -> dict:
        return {
            "trials": self.trials,
            "successes": self.successes,
            "success_rate": rounded(self.success_rate, 4),
            "success_ci95": [rounded(v, 4) for v in self.success_ci],
            "right_doors": self.right_doors,
            "right_door_rate": rounded(self.right_door_rate, 4),
            "right_door_ci95": [rounded(v, 4) for v in self.right_door_ci],
            "time_median_s": rounded(self.time_median_s, 3),
            "time_p90_s": rounded(self.time_p90_s, 3),
            "speedup_median": rounded(self.speedup_median, 3),
            "centring_n": self.centring_n,
            "heading_max_deg": rounded(self.heading_max_deg, 3),
            "heading_median_deg": rounded(self.heading_median_deg, 3),
            "offset_max_cm": rounded(self.offset_max_cm, 2),
            "offset_median_cm": rounded(self.offset_median_cm, 2),
            "failures": self.failures,
        }


def _median(values: Sequence[float]) -> float | None:
    return float(statistics.median(values)) if values else None


def summarise(records: Iterable[MissionRecord]) -> TrialsSummary:
    """The summary of a set of trials (see :class:`TrialsSummary`).

    Raises:
        UsageError: no records.
    """
    records = list(records)
    n = len(records)
    if n == 0:
        raise UsageError("no trials to summarise: run at least one mission")
    successes = sum(bool(r.success) for r in records)
    right = sum(r.right_door for r in records)
    times = [r.time_s for r in records if r.success]
    speedups = [r.speedup for r in records if math.isfinite(r.speedup)]
    centring = [r.centring_error for r in records if r.centring_error is not None]
    headings = [math.degrees(h) for h, _ in centring]
    offsets = [100.0 * o for _, o in centring]
    causes = Counter(r.failure_cause for r in records if not r.success)
    return TrialsSummary(
        trials=n,
        successes=successes,
        success_rate=successes / n,
        success_ci=wilson_interval(successes, n),
        right_doors=right,
        right_door_rate=right / n,
        right_door_ci=wilson_interval(right, n),
        time_median_s=_median(times),
        time_p90_s=float(np.percentile(times, 90)) if times else None,
        speedup_median=_median(speedups),
        centring_n=len(centring),
        heading_max_deg=max(headings) if headings else None,
        heading_median_deg=_median(headings),
        offset_max_cm=max(offsets) if offsets else None,
        offset_median_cm=_median(offsets),
        failures_by_cause=tuple(sorted(causes.items(), key=lambda kv: (-kv[1], kv[0]))),
    )
