"""The mission observer that records a run: :class:`MissionRecorder` turns each hook of
:class:`~navigation.mission.runner.MissionObserver` (and of
:class:`~navigation.mission.trip.TripObserver`) into messages of a
:class:`~navigation.record.writer.Recording`.

It runs in the control loop, so it only picks out what each message needs (a few numbers, the
door edges' ends) and hands it to the recording's queue; the JPEG and the JSON are made in the
recording's thread. The frames are handed over as the mission gives them, not copied: the
mission never changes a frame after its observer has it (each is a fresh array from the
camera, the daemon's grabber's are read-only), and the recording does not change them either.

::

    recorder = MissionRecorder(rec, camera_model, odom_origin=start, truth=board_truth)
    mission = Mission(..., observer=Observers(recorder, ...))
    outcome = mission.run()
    recorder.outcome(outcome)
"""

import contextlib
import logging
import math
import time
from collections.abc import Callable, Iterator, Mapping
from pathlib import Path
from typing import Any

import numpy as np

from mbase_driver import BatteryState, IrState, MBase
from mbase_driver.clock import Clock
from navigation.errors import RecordError
from navigation.geometry import Pose, compose
from navigation.mission.fsm import State
from navigation.mission.looking import Look
from navigation.mission.records import TransitionRecord, rounded
from navigation.mission.runner import MissionOutcome
from navigation.mission.trip import Handover, TripObserver
from navigation.perception.plates import Reading
from navigation.record.writer import Recording, RecordingLogHandler
from navigation.world import Door
from vision.camera import THESIS_CAMERA, CameraModel
from vision.mount import CameraMount

__all__ = ["RECORDING", "MissionRecorder", "recording_of"]

RECORDING = "run.mcap"  # a run's recording, in its run folder

log = logging.getLogger(__name__)

# the loggers a run's /log takes (the robot's own; not the web server's or a library's)
_LOGGERS = ("navigation", "mbase_driver", "vision")
_CLOSE_S = 10.0

_ORIGIN = Pose(0.0, 0.0, 0.0)


class MissionRecorder(TripObserver):
    """Records a mission (a delivery or a trip) as it runs.

    At construction it writes the camera's calibration and the static transform
    base_link -> camera (mission time 0). Then:

    * ``on_tick`` -> ``/odom`` (in the map frame), ``/estimate``, ``/tf`` map -> base_link
      (the estimate), and, when given, ``/truth``, ``/ir`` (each new report) and
      ``/battery`` (at most every ``battery_period_s``);
    * ``on_view`` -> ``/camera/image``, ``/perception`` (door edges), ``/mission`` "look";
    * ``on_read`` -> ``/camera/image``, ``/perception`` (plate, text), ``/mission`` "read";
    * ``on_transition``, ``on_centred``, ``on_arrival``, ``on_handover`` -> ``/mission``;
    * ``on_command`` -> ``/cmd_vel``.

    Args:
        recording: where it goes (open, its thread started).
        camera_model: the camera's, for ``/camera/calibration``.
        odom_origin: the odometry's origin in the map (the odometry the mission gives
            ``on_tick`` is the base's own; the map's start pose for a first trip).
        mount: where the camera sits on the robot, for base_link -> camera.
        truth: the robot's true pose in the map now (simulation), or None.
        ir: the base's latest IR report (``MBase.ir``), or None.
        battery: the base's latest battery report (``MBase.battery``), or None.
        battery_period_s: the shortest time between two ``/battery`` messages, s.
    """

    def __init__(
        self,
        recording: Recording,
        camera_model: CameraModel = THESIS_CAMERA,
        *,
        odom_origin: Pose = _ORIGIN,
        mount: CameraMount = CameraMount(),
        truth: Callable[[], Pose | None] | None = None,
        ir: Callable[[], IrState | None] | None = None,
        battery: Callable[[], BatteryState | None] | None = None,
        battery_period_s: float = 1.0,
    ) -> None:
        self.recording = recording
        self.odom_origin = Pose(*odom_origin)
        self.truth = truth
        self.ir = ir
        self.battery = battery
        self.battery_period_s = battery_period_s
        self.frames = 0  # frames recorded: the next one's sequence number
        self._ir_stamp: float | None = None
        self._battery_t_s = -math.inf
        recording.calibration(camera_model, 0.0)
        recording.transform(0.0, "base_link", "camera", mount.T_base_cam())

    def _frame(self, t_s: float, image: np.ndarray) -> int:
        """Record a frame; its sequence number."""
        seq = self.frames
        self.frames += 1
        self.recording.image(t_s, image, seq)
        return seq

    # --- the mission's hooks ---------------------------------------------------------------

    def on_tick(self, t_s: float, state: State, estimate: Pose, odom: Pose) -> None:
        rec = self.recording
        rec.pose("/odom", t_s, compose(self.odom_origin, odom))
        rec.pose("/estimate", t_s, estimate)
        rec.transform(t_s, "map", "base_link", estimate)
        if self.truth is not None:
            true = self.truth()
            if true is not None:
                rec.pose("/truth", t_s, true)
        if self.ir is not None:
            ir = self.ir()
            if ir is not None and ir.stamp_s != self._ir_stamp:
                self._ir_stamp = ir.stamp_s
                rec.ir(t_s, ir)
        if self.battery is not None and t_s - self._battery_t_s >= self.battery_period_s:
            battery = self.battery()
            if battery is not None:
                self._battery_t_s = t_s
                rec.battery(t_s, battery.volts)

    def on_view(self, t_s: float, state: State, image: np.ndarray, look: Look) -> None:
        seq = self._frame(t_s, image)
        edges = look.view.edges
        segments = [(e.segment.x0, e.segment.y0, e.segment.x1, e.segment.y1) for e in edges]
        self.recording.annotations(t_s, seq, segments=segments)
        heading, offset = look.heading, look.offset
        data = {
            "state": state.name,
            "heading_rad": None if heading is None else rounded(heading.value, 6),
            "heading_sd_rad": None if heading is None else rounded(heading.sd, 6),
            "offset_m": None if offset is None else rounded(offset.value, 5),
            "offset_sd_m": None if offset is None else rounded(offset.sd, 5),
            "heading_used": look.heading_used,
            "offset_used": look.offset_used,
            "verdict": look.view.verdict.value,
            "edges": len(edges),
        }
        self.recording.mission(t_s, "look", data, seq)

    def on_read(self, t_s: float, door: Door, image: np.ndarray, reading: Reading) -> None:
        seq = self._frame(t_s, image)
        corners = reading.corners_px
        self.recording.annotations(t_s, seq, quad=corners, text=reading.text or None)
        match = reading.match
        person = match.person.name if match is not None and match.person is not None else None
        data = {
            "door": door.id,
            "kind": reading.kind.value,
            "text": reading.text,
            "person": person,
            "score": None if match is None else rounded(match.score, 4),
            "corners": None if corners is None else [[float(x), float(y)] for x, y in corners],
        }
        self.recording.mission(t_s, "read", data, seq)

    def on_transition(self, record: TransitionRecord) -> None:
        data = record.to_json()
        del data["t_s"]
        self.recording.mission(record.t_s, "transition", data)

    def on_command(self, t_s: float, v_m_s: float, w_rad_s: float) -> None:
        self.recording.cmd_vel(t_s, v_m_s, w_rad_s)

    def on_centred(self, t_s: float, estimate: Pose) -> None:
        x, y, yaw = estimate
        self.recording.mission(t_s, "centred", {"x_m": x, "y_m": y, "yaw_rad": yaw})

    def on_arrival(self, t_s: float, person: str, door: Door) -> None:
        self.recording.mission(t_s, "arrival", {"person": person, "door": door.id})

    def on_handover(self, handover: Handover) -> None:
        self.recording.mission(handover.t_s, "handover", handover.to_json())
        return None

    # --- after the run -------------------------------------------------------------------

    def outcome(self, outcome: MissionOutcome) -> None:
        """Record how the mission ended (a ``/mission`` "outcome" at its end time)."""
        data = {
            "state": outcome.state.name,
            "success": outcome.success,
            "reason": outcome.reason,
            "door": outcome.door_id,
        }
        self.recording.mission(outcome.time_s, "outcome", data)


@contextlib.contextmanager
def recording_of(
    path: Path,
    base: MBase,
    clock: Clock,
    camera_model: CameraModel,
    *,
    odom_origin: Pose = _ORIGIN,
    truth: Callable[[], Pose | None] | None = None,
    metadata: Mapping[str, str] | None = None,
    options: Mapping[str, Any] | None = None,
) -> Iterator[MissionRecorder]:
    """A run recorded to ``path`` (``run.mcap``): the recorder to observe the mission with,
    the base's link bytes on ``/serial`` and the robot's log on ``/log``; closed at the end.

    Enter it just before the mission runs: its time zero is the mission's (``clock.now()``
    now), so the mission's times, the link's and the log's agree. A recording that fails
    (a full disk) is logged and the run goes on; what was written up to then stays readable.

    Args:
        path: the file to write (beside the run folder until the run is written).
        base: the driver (its link bytes, IR and battery reports).
        clock: the mission's clock.
        camera_model: the camera's (``/camera/calibration``).
        odom_origin: the odometry's origin in the map.
        truth: the true pose in the map now (simulation), or None.
        metadata: more keys for the recording's metadata (the recipients, a seed).
        options: the recording's options (``[record]``: ``frames``, ``jpeg_quality``).
    """
    t0 = clock.now()
    rec = Recording.open(path, start_unix_ns=time.time_ns(), metadata=metadata, **(options or {}))
    recorder = MissionRecorder(
        rec,
        camera_model,
        odom_origin=odom_origin,
        truth=truth,
        ir=base.ir,
        battery=base.battery,
    )
    untap = base.tap(lambda stamp_s, direction, data: rec.serial(stamp_s - t0, direction, data))
    handler = RecordingLogHandler(rec, now_s=lambda: clock.now() - t0)
    handler.setFormatter(logging.Formatter("%(message)s"))
    for name in _LOGGERS:
        logging.getLogger(name).addHandler(handler)
    try:
        yield recorder
    finally:
        for name in _LOGGERS:
            logging.getLogger(name).removeHandler(handler)
        untap()
        try:
            rec.close(_CLOSE_S)
        except RecordError as err:
            log.error("the run's recording is incomplete: %s", err)
        if any(rec.dropped.values()):
            log.warning("the recording dropped messages: %s", dict(rec.dropped))
