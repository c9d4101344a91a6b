"""One trip of the onboard daemon: its control thread, its handovers, its record.

:class:`TripRun` runs a :class:`~navigation.mission.trip.Trip` in the thread
``mailbot-control`` while the main thread (:meth:`TripRun.go`) commits each handover to the
queue as it comes (the robot waits at the door, stopped, until then); afterwards
(:meth:`TripRun.settle`) the deliveries still on the tray are failed (the trip came home) or
put back (it ended away from home), and :meth:`TripRun.write` writes the trip's run folder.
:class:`Watch` is the trip's observer in the control thread: the watchdog, the tick times,
the announcements, the handovers handed over; never the database.
"""

import contextlib
import logging
import math
import queue as queues
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from mbase_driver import Pose2D
from mbase_driver.clock import Clock
from navigation.config import Config
from navigation.daemon.hub import Hub
from navigation.daemon.notify import Notifier
from navigation.daemon.parts import Parts, ServeOptions
from navigation.daemon.queue import Delivery
from navigation.daemon.speech import Announcer
from navigation.errors import NavigationError
from navigation.geometry import Pose, as_pose, compose, invert
from navigation.io import NewRunFolder, staged
from navigation.mission.fsm import Event, State
from navigation.mission.looking import Look
from navigation.mission.records import TransitionRecord
from navigation.mission.runner import MissionOutcome
from navigation.mission.trip import ConfirmButton, Handover, Trip, TripObserver
from navigation.perception.plates import Reading
from navigation.record.observer import RECORDING, recording_of
from navigation.sim.delivery import Observers, Recorder
from navigation.world import Door, World

__all__ = ["COMMAND", "Ticks", "TripRun", "Watch", "in_door_order"]

log = logging.getLogger(__name__)

COMMAND = "serve"
"""The command whose run folders the trips are (``--runs DIR/trip-...``)."""

_JOIN_S = 1.0  # longest wait for a stopped trip's thread


@dataclass
class Ticks:
    """The control loop's tick times, monotonic seconds, for its period and jitter."""

    times_s: list[float] = field(default_factory=list)

    def summary(self, tick_s: float) -> dict:
        t = np.asarray(self.times_s)
        if len(t) < 3:
            return {"ticks": len(t)}
        deviation_ms = np.abs(np.diff(t) - tick_s) * 1000.0
        return {
            "ticks": len(t),
            "period_median_ms": round(float(np.median(np.diff(t))) * 1000.0, 3),
            "jitter_p50_ms": round(float(np.percentile(deviation_ms, 50)), 3),
            "jitter_p99_ms": round(float(np.percentile(deviation_ms, 99)), 3),
            "jitter_max_ms": round(float(deviation_ms.max()), 3),
        }


class Watch(TripObserver):
    """The daemon's eyes on a trip, from the control thread: the watchdog, the tick times, the
    announcements, and the handovers passed to the main thread (never the database here)."""

    def __init__(
        self,
        notifier: Notifier,
        announcer: Announcer,
        speech_dir: Path,
        hear: Callable[[str], None] | None,
        hub: Hub,
    ) -> None:
        self.hub = hub
        self.notifier = notifier
        self.announcer = announcer
        self.speech_dir = speech_dir
        self.hear = hear
        self.ticks = Ticks()
        self.handovers: queues.SimpleQueue[tuple[Handover, threading.Event]] = queues.SimpleQueue()
        self.spoken: list[str] = []

    def on_tick(self, t_s: float, state: State, estimate: Pose, odom: Pose) -> None:
        self.ticks.times_s.append(time.monotonic())
        self.notifier.watchdog()
        self.hub.tick(state.name, (estimate.x_m, estimate.y_m, math.degrees(estimate.yaw_rad)))

    def on_transition(self, record: TransitionRecord) -> None:
        self.hub.publish("transition", record.to_json())

    def on_view(self, t_s: float, state: State, image: np.ndarray, look: Look) -> None:
        edges = look.view.edges
        segments = [(e.segment.x0, e.segment.y0, e.segment.x1, e.segment.y1) for e in edges]
        self.hub.set_seen(segments=segments, plate=None)

    def on_read(self, t_s: float, door: Door, image: np.ndarray, reading: Reading) -> None:
        self.hub.set_seen(plate=reading.corners_px)
        match = reading.match
        person = match.person.name if match is not None and match.person is not None else None
        self.hub.publish("read", {"door": door.id, "text": reading.text, "person": person})

    def on_arrival(self, t_s: float, person: str, door: Door) -> None:
        text = f"Correo para {person}"
        wav = None
        if self.hear is not None:  # the simulated robot speaks to a file, its people hear it
            wav = self.speech_dir / f"{len(self.spoken):02d}_{door.id}.wav"
        self.spoken.append(text)
        hear = self.hear
        self.announcer.say(text, wav, None if hear is None else lambda _t, _p: hear(person))

    def on_handover(self, handover: Handover) -> threading.Event:
        recorded = threading.Event()
        self.handovers.put((handover, recorded))
        return recorded


class TripRun:
    """One trip: its thread, its handovers, what becomes of its deliveries.

    Args:
        parts: what the daemon runs on (the queue, the base, the camera, ...).
        config: the configuration (``[daemon]``, ``[mission]``).
        options: ``mailbot serve``'s options (the map, the camera model, the progress lines).
        notifier: systemd's, for the control loop's watchdog.
        jobs: the trip's deliveries, ``running``.
        people: their recipients, each once, in door order.
        folder: the trip's run folder, to be.
        speech_dir: where the simulated robot's announcements are written meanwhile.
    """

    def __init__(
        self,
        parts: Parts,
        config: Config,
        options: ServeOptions,
        notifier: Notifier,
        jobs: list[Delivery],
        people: Sequence[str],
        folder: Path,
        speech_dir: Path,
    ) -> None:
        self.config = config
        self.options = options
        self.queue = parts.queue
        self.jobs = jobs
        self.folder = folder
        self.speech_dir = speech_dir
        self.parts = parts
        sim = parts.sim
        odom = parts.base.odometry()
        odom0 = Pose(0.0, 0.0, 0.0) if odom is None else Pose(odom.x_m, odom.y_m, odom.yaw_rad)
        home = Pose(*options.world.home)
        self.recorder = Recorder(
            None if sim is None else sim.board, compose(home, invert(odom0)), options.progress
        )
        self.watch = Watch(
            notifier,
            parts.announcer,
            speech_dir,
            None if sim is None else sim.people.hear,
            parts.hub,
        )
        clock = Clock()
        # the trip's recording, beside its run folder until the folder is written (a daemon
        # killed meanwhile leaves it there, readable to its last chunk)
        self.recording = staged(folder, RECORDING)
        self._taping = contextlib.ExitStack()
        truth = None if sim is None else (lambda: as_pose(sim.board.true_pose(), "the true pose"))
        self.taping = self._taping.enter_context(
            recording_of(
                self.recording,
                parts.base,
                clock,
                options.camera_model,
                odom_origin=compose(home, invert(odom0)),
                truth=truth,
                metadata={
                    "recipients": ", ".join(people),
                    "folder": str(folder),
                    "engine": options.engine,
                },
                options=config.record.options(),
            )
        )
        confirm = config.daemon.confirm_input
        self.trip = Trip(
            options.world,
            people,
            parts.base,
            parts.grabber,
            parts.reader,
            clock,
            config.mission_params(),
            ConfirmButton(parts.base, confirm),
            Observers(self.recorder, self.watch, self.taping),
            home,
            options.camera_model,
            confirm,
            confirm_timeout_s=config.daemon.confirm_timeout_s,
        )
        self.outcome: MissionOutcome | None = None
        self.error: BaseException | None = None
        self.thread = threading.Thread(target=self._control, name="mailbot-control", daemon=True)
        self.wall0 = time.perf_counter()

    def _control(self) -> None:
        try:
            self.outcome = self.trip.run()
        except BaseException as err:  # captured: the main thread reports it
            self.error = err
            log.error("the trip's control loop failed: %s", err)

    def go(self) -> None:
        """Run the trip, committing its handovers, until its thread ends (STOP from the web
        side stops it at once, from the caller's thread)."""
        hub = self.parts.hub
        hub.set_trip({"recipients": list(self.trip.recipients), "folder": str(self.folder)})
        unhook = hub.on_stop(self.trip.emergency_stop)
        if hub.estop:  # pressed since the daemon looked
            self.trip.emergency_stop()
        self.thread.start()
        try:
            while self.thread.is_alive():
                self._commit(timeout_s=0.2)
        except BaseException:
            self.trip.emergency_stop()  # STOP on the wire now, from this thread
            self.thread.join(_JOIN_S)
            raise
        finally:
            unhook()

    def _commit(self, timeout_s: float) -> None:
        """Commit the handovers that came (waiting up to ``timeout_s`` for one)."""
        try:
            handover, recorded = self.watch.handovers.get(timeout=timeout_s)
        except queues.Empty:
            return
        queue = self.queue
        for job in self.jobs:
            if job.recipient != handover.person:
                continue
            if handover.taken:
                state, cause = "delivered", f"taken at door {handover.door_id}"
            else:
                state, cause = (
                    "failed",
                    (
                        f"nobody confirmed at door {handover.door_id} within "
                        f"{self.config.daemon.confirm_timeout_s:g} s; the mail came back"
                    ),
                )
            moved = queue.move(job.id, state, cause, door=handover.door_id, run=str(self.folder))
            self.parts.hub.publish("job", moved.as_dict())
        recorded.set()

    def settle(self) -> None:
        """After the trip (or its stop): the handovers left are committed; the deliveries
        still running failed (at home: nobody of that name on the doors) or are put back (the
        trip ended away from home); the simulated robot is carried home."""
        while not self.watch.handovers.empty():
            self._commit(timeout_s=0.0)
        try:
            self._put_away()
        finally:
            self.parts.hub.set_trip(None)
            for job in self.jobs:
                self.parts.hub.publish("job", self.queue.get(job.id).as_dict())

    def _put_away(self) -> None:
        """The deliveries still running: failed at home, or put back."""
        queue = self.queue
        left = [job for job in self.jobs if queue.get(job.id).state == "running"]
        outcome = self.outcome
        home = outcome is not None and outcome.transitions[-1].event in (
            Event.AT_HOME,
            Event.BACK_HOME,
        )
        if home:
            for job in left:
                queue.move(
                    job.id,
                    "failed",
                    f"no door on the trip read as {job.recipient}; the mail came back",
                    run=str(self.folder),
                )
            return
        why = (
            f"the trip ended away from home: {outcome.reason}"
            if outcome is not None
            else f"the trip stopped: {self.error or 'the daemon was stopped'}"
        )
        queue.interrupt([job.id for job in left], why)
        sim = self.parts.sim
        if sim is not None:
            sim.board.place(Pose2D(*self.options.world.home))
            queue.homed("--sim: the simulated robot was carried home")

    def write(self, figures: bool = True) -> None:
        """The trip's run folder (a failure to write it is logged, the daemon goes on);
        without ``figures`` only its summary.json, announcements and recording (a stop is
        quick)."""
        outcome = self.outcome
        if outcome is not None:
            self.taping.outcome(outcome)
        self._taping.close()  # the recording finished (again: nothing)
        if outcome is None:
            if self.recording.exists():
                log.warning("the trip's recording is in %s", self.recording)
            return
        record = self.recorder.record(
            outcome,
            recipient=", ".join(self.trip.recipients),
            expected_door=None,
            time_s=outcome.time_s,
            wall_time_s=time.perf_counter() - self.wall0,
            estimate=self.trip.fuser.pose,
            start_pose=self.options.world.home,
            handovers=self.trip.handovers,
        )
        queue = self.queue
        extra = {
            "trip": {
                "deliveries": [queue.get(job.id).as_dict() for job in self.jobs],
                "announcements": self.watch.spoken,
                "control_loop": self.watch.ticks.summary(self.trip.params.tick_s),
            }
        }
        files: dict[str, bytes | Path] = {
            f"speech/{p.name}": p.read_bytes() for p in sorted(self.speech_dir.glob("*.wav"))
        }
        if self.recording.exists():
            files[RECORDING] = self.recording
        try:
            if figures:
                from navigation.report.mission import write_run  # matplotlib: not at start-up

                write_run(
                    record,
                    self.options.world,
                    self.folder,
                    command=COMMAND,
                    extra=extra,
                    files=files,
                )
                return
            with NewRunFolder(self.folder, COMMAND) as out:
                summary = {k: v for k, v in record.to_json().items() if k != "keyframes"}
                out.json("summary.json", {**summary, **extra})
                for name, data in files.items():
                    if isinstance(data, Path):
                        out.move(name, data)
                    else:
                        out.data(name, data)
        except NavigationError as err:
            log.error("the trip's run folder was not written: %s", err)
            if self.recording.exists():
                log.warning("the trip's recording is in %s", self.recording)


def in_door_order(world: World, jobs: Sequence[Delivery]) -> list[str]:
    """The jobs' recipients (each once), in the order the robot passes their doors (by the
    map's directory; people without a door last)."""
    doors = {d.room: d for d in world.doors if d.room}
    order = []
    for person in dict.fromkeys(job.recipient for job in jobs):
        room = next((p.room for p in world.people if p.name == person), None)
        door = doors.get(room)
        order.append((math.inf if door is None else door.center_m, person))
    return [person for _, person in sorted(order, key=lambda o: o[0])]
