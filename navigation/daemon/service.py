"""The onboard daemon: deliveries from the queue, carried out in trips, until it is stopped.

:func:`serve` opens the database, the base (STOP first), the camera and the plate reader, tells
systemd it is ready, then loops: while deliveries are queued and the robot may go (homed,
the link up, the battery above ``[daemon] min_battery_v``, the camera delivering frames), it
takes up to ``[daemon] tray_slots`` of them and runs one :class:`~navigation.mission.trip.Trip`
for their recipients; otherwise it says why it waits (the queue's status, the log).

Threads: the main thread supervises (the database, the run folders, signals); each trip's
control loop runs in the thread ``mailbot-control``, which never waits on the database: a
handover is handed to the main thread, which commits it and sets the event the robot waits for
at the door. The camera has its grabber thread, speech its own.

Stopping: SIGTERM and SIGINT arrive in the main thread (:mod:`navigation.cli.signals`): the trip
gets an emergency stop (STOP on the wire at once), its thread is joined, the deliveries still on
the tray become ``interrupted`` and are queued again once (:meth:`Queue.interrupt`), and the base
is closed with its STOP confirmed. After a crash the next start does the same
(:meth:`Queue.recover`); a real robot then waits for ``mailbot robot homed``, the simulated one
starts at home.

With ``sim`` the base is the simulated board on a real pty, the camera renders the corridor from
its true pose, and the simulated people answer the announcements with the confirmation button.
"""

import concurrent.futures
import contextlib
import logging
import math
import queue as queues
import sys
import tempfile
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path

import numpy as np

from mbase_driver import IrReading, MBase, Pose2D, SimulatedBoard
from mbase_driver.clock import Clock
from navigation.config import Config
from navigation.daemon.camera import (
    CallableSource,
    FrameSource,
    Grabber,
    open_source,
    parse_source,
)
from navigation.daemon.notify import Notifier
from navigation.daemon.queue import Delivery, Queue
from navigation.daemon.speech import Announcer
from navigation.errors import CameraError, DaemonError, NavigationError
from navigation.geometry import Pose, compose, invert
from navigation.io import NewRunFolder
from navigation.mission.fsm import Event, State
from navigation.mission.runner import MissionOutcome
from navigation.mission.trip import ConfirmButton, Handover, Trip, TripObserver
from navigation.perception.plates import PlateReader, directory_from_world
from navigation.sim.delivery import Observers, Recorder, SimCamera, SimPeople
from navigation.sim.scenario import make_scenario
from navigation.world import Door, World
from vision.camera import CameraModel
from vision.positioning.corridor import corridor_view

__all__ = ["COMMAND", "ServeOptions", "serve"]

log = logging.getLogger(__name__)

COMMAND = "serve"
"""The command whose run folders the trips are (``--runs DIR/trip-...``)."""

_POLL_S = 0.5  # how often the idle daemon looks at the queue
_FIRST_FRAME_S = 10.0  # longest wait for the camera's first frame at start-up
_JOIN_S = 1.0  # longest wait for a stopped trip's thread
_SWITCH_S = 0.0005  # the interpreter's switch interval in the daemon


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
class _Sim:
    """The simulated robot's parts: its board and its people."""

    board: SimulatedBoard
    people: SimPeople


@dataclass
class _Parts:
    """What the daemon runs on, opened in order and closed in reverse."""

    queue: Queue
    base: MBase
    grabber: Grabber
    reader: PlateReader
    announcer: Announcer
    sim: _Sim | None = None


@dataclass
class _Ticks:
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


class _Watch(TripObserver):
    """The daemon's eyes on a trip, from the control thread: the watchdog, the tick times, the
    announcements, and the handovers passed to the main thread (never the database here)."""

    def __init__(
        self,
        notifier: Notifier,
        announcer: Announcer,
        speech_dir: Path,
        hear: Callable[[str], None] | None,
    ) -> None:
        self.notifier = notifier
        self.announcer = announcer
        self.speech_dir = speech_dir
        self.hear = hear
        self.ticks = _Ticks()
        self.handovers: queues.SimpleQueue[tuple[Handover, threading.Event]] = queues.SimpleQueue()
        self.spoken: list[str] = []

    def on_tick(self, t_s: float, state: State, estimate: Pose, odom: Pose) -> None:
        self.ticks.times_s.append(time.monotonic())
        self.notifier.watchdog()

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


def serve(options: ServeOptions, config: Config, notifier: Notifier) -> None:
    """Run the daemon until a signal ends it (raised in the main thread).

    Raises:
        QueueError: the database cannot be used.
        CameraError: the camera cannot be opened or gives no first frame.
        DaemonError: a map without people.
        MBaseError: the base cannot be opened.
        KeyboardInterrupt: SIGINT, or :class:`~navigation.cli.signals.Terminated`, after the
            daemon stopped the base and put the trip's deliveries back.
    """
    if not options.world.people:
        raise DaemonError(
            f"the map {options.world.source} has no people: nobody to deliver to; give "
            "--map a map with a directory"
        )
    _check_queued(options)
    # a thread that wakes (the control loop, every tick) waits for the interpreter's lock at
    # most this long, not the default 5 ms, behind the camera's and the vision's threads
    sys.setswitchinterval(_SWITCH_S)
    with contextlib.ExitStack() as stack:
        parts = _open(options, config, stack)
        daemon = _Daemon(options, config, notifier, parts)
        daemon.start_up()
        daemon.loop()


def _check_queued(options: ServeOptions) -> None:
    """Every queued delivery is for someone in the map (else the map is not the one they were
    queued with).

    Raises:
        DaemonError: naming the deliveries and what to do.
    """
    names = {p.name for p in options.world.people}
    with Queue.open(options.db, options.world.people) as queue:
        strangers = [
            job
            for state in ("queued", "running")
            for job in queue.deliveries(state)
            if job.recipient not in names
        ]
    if strangers:
        listed = ", ".join(f"#{job.id} ({job.recipient})" for job in strangers)
        raise DaemonError(
            f"deliveries {listed} are for people not in the map {options.world.source}: start "
            "with the map they were queued with (--map), or cancel them (mailbot queue cancel ID)"
        )


def _open(options: ServeOptions, config: Config, stack: contextlib.ExitStack) -> _Parts:
    """Open the database, the base (STOP), the camera and the reader, each closed by
    ``stack``; the camera's first frame is waited for."""
    queue = stack.enter_context(Queue.open(options.db, options.world.people))
    width, height = options.camera_model.size
    sim = None
    if options.sim:
        clock = Clock()
        people = SimPeople(clock, options.absent, config.daemon.confirm_input)
        board = SimulatedBoard(
            config.sim_board,
            people.pressing(lambda pose: IrReading()),
            Pose2D(*options.world.home),
            clock=clock,
        )
        stack.enter_context(board)
        sim = _Sim(board, people)
        port = board.port
    else:
        port = options.port or config.base.port
    if options.camera == "sim" and sim is None:
        raise DaemonError("--camera sim renders from the simulated base: add --sim")
    # what costs a processor's time (the renderer's textures, the first run of the line
    # finder) is done beside what waits (the base's session start, the OCR engine's models)
    with concurrent.futures.ThreadPoolExecutor(1, thread_name_prefix="mailbot-start") as pool:
        opener = pool.submit(_camera_opener, options, config, sim)
        base = stack.enter_context(MBase.open(port, config.base))
        base.ensure_stopped()  # STOP at start-up, confirmed by the board's reports
        reader = stack.enter_context(
            contextlib.closing(PlateReader(directory_from_world(options.world), options.engine))
        )
        open_, name = opener.result()
    grabber = stack.enter_context(Grabber(open_, (width, height), name=name).start())
    first = grabber.first(_FIRST_FRAME_S)
    # the first read costs ten times the next (the engine's models): paid before READY
    reader.read(first.image)
    announcer = stack.enter_context(Announcer(config.daemon.voice, speaker=not options.sim).start())
    return _Parts(queue, base, grabber, reader, announcer, sim)


def _camera_opener(
    options: ServeOptions, config: Config, sim: _Sim | None
) -> tuple[Callable[[], FrameSource], str]:
    """How the grabber opens the camera, and its name; the line finder run once (its first
    run costs ten times the next: caches), on a frame of the renderer's or a blank one."""
    width, height = options.camera_model.size
    if options.camera == "sim":
        scenario = make_scenario(options.world, config.sim_board.seed, options.world.people[0].name)
        render = SimCamera(scenario, sim.board)
        corridor_view(render(), options.camera_model)
        return (lambda: CallableSource(render, options.fps)), "sim"
    corridor_view(np.zeros((height, width, 3), np.uint8), options.camera_model)
    spec = parse_source(options.camera)
    # a recording (a video file, a folder) is played again and again, as a camera would go
    # on seeing the corridor
    return (lambda: open_source(spec, (width, height), options.fps, loop=True)), spec.text


class _Daemon:
    """The supervisor: the main thread's loop over the queue and the trips."""

    def __init__(
        self, options: ServeOptions, config: Config, notifier: Notifier, parts: _Parts
    ) -> None:
        self.options = options
        self.config = config
        self.notifier = notifier
        self.parts = parts
        self.queue = parts.queue
        self._status = ""

    def start_up(self) -> None:
        """Crash recovery, then READY."""
        again = self.queue.recover()
        if again:
            log.warning(
                "the last daemon stopped during a trip: deliveries %s put back",
                ", ".join(f"#{d.id} ({d.state})" for d in again),
            )
        if self.parts.sim is not None and self.queue.needs_homing():
            self.queue.homed("--sim: the simulated robot starts at home")
        self.notifier.ready("idle")
        self._say("idle")

    def loop(self) -> None:
        """Trips while there are deliveries and the robot may go; forever. However it ends
        (a signal anywhere, between taking the deliveries and starting their trip too), the
        deliveries left running are put back."""
        try:
            self._loop()
        finally:
            running = [job.id for job in self.queue.deliveries("running")]
            if running:
                self.queue.interrupt(running, "the daemon was stopped during the trip")
            self._say("stopped")

    def _loop(self) -> None:
        while True:
            self.notifier.watchdog()
            waiting = self._why_not()
            if waiting:
                self._say(f"waiting: {waiting}")
                _pause(_POLL_S)
                continue
            jobs = self.queue.take(self.config.daemon.tray_slots)
            if not jobs:
                self._say("idle")
                _pause(_POLL_S)
                continue
            self._trip(jobs)

    def _say(self, status: str) -> None:
        """A new status: to the database, systemd and the log (each change once)."""
        if status == self._status:
            return
        self._status = status
        log.info("%s", status)
        self.queue.set_status(status)
        self.notifier.status(status)

    def _why_not(self) -> str:
        """Why no trip may start now ("" when one may)."""
        homing = self.queue.needs_homing()
        if homing:
            return f"the robot must be put at home ({homing}); then run `mailbot robot homed`"
        base = self.parts.base
        if not base.link_up:
            return f"the base does not answer on {base.url}: check the cable and its power"
        battery = base.battery()
        least = self.config.daemon.min_battery_v
        if battery is None:
            return "no battery report from the base yet"
        if battery.volts < least:
            return (
                f"battery {battery.volts:.2f} V, below [daemon] min_battery_v = {least:g} V: "
                "charge it"
            )
        try:
            self.parts.grabber.newest(self.parts.grabber.max_age_s)
        except CameraError as err:
            return str(err)
        return ""

    # --- a trip ----------------------------------------------------------------------------

    def _trip(self, jobs: list[Delivery]) -> None:
        """One trip for ``jobs`` (running), its handovers committed as they come, its run
        folder written at the end."""
        people = _in_door_order(self.options.world, jobs)
        stamp = datetime.now(UTC).strftime("%Y%m%dT%H%M%SZ")
        folder = self.options.runs.resolve() / f"trip-{stamp}-{jobs[0].id:05d}"
        count = f"{len(jobs)} deliver{'y' if len(jobs) == 1 else 'ies'}"
        self._say(f"on a trip: {', '.join(people)} ({count})")
        with tempfile.TemporaryDirectory(prefix="mailbot-trip-") as speech:
            run = _TripRun(self, jobs, people, folder, Path(speech))
            try:
                run.go()
            except BaseException:  # a signal: what is known of the trip, quickly
                run.settle()
                run.write(figures=False)
                raise
            run.settle()
            run.write()
        self._say("idle")


class _TripRun:
    """One trip: its thread, its handovers, what becomes of its deliveries."""

    def __init__(
        self,
        daemon: _Daemon,
        jobs: list[Delivery],
        people: Sequence[str],
        folder: Path,
        speech_dir: Path,
    ) -> None:
        self.daemon = daemon
        self.jobs = jobs
        self.folder = folder
        self.speech_dir = speech_dir
        parts, cfg, options = daemon.parts, daemon.config, daemon.options
        self.parts = parts
        sim = parts.sim
        odom = parts.base.odometry()
        odom0 = Pose(0.0, 0.0, 0.0) if odom is None else Pose(odom.x_m, odom.y_m, odom.yaw_rad)
        home = Pose(*options.world.home)
        self.recorder = Recorder(
            None if sim is None else sim.board, compose(home, invert(odom0)), options.progress
        )
        self.watch = _Watch(
            daemon.notifier, parts.announcer, speech_dir, None if sim is None else sim.people.hear
        )
        confirm = cfg.daemon.confirm_input
        self.trip = Trip(
            options.world,
            people,
            parts.base,
            parts.grabber,
            parts.reader,
            Clock(),
            cfg.mission_params(),
            ConfirmButton(parts.base, confirm),
            Observers(self.recorder, self.watch),
            home,
            options.camera_model,
            confirm,
            confirm_timeout_s=cfg.daemon.confirm_timeout_s,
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
        """Run the trip, committing its handovers, until its thread ends."""
        self.thread.start()
        try:
            while self.thread.is_alive():
                self._commit(timeout_s=0.2)
        except BaseException:
            self.trip.emergency_stop()  # STOP on the wire now, from this thread
            self.thread.join(_JOIN_S)
            raise

    def _commit(self, timeout_s: float) -> None:
        """Commit the handovers that came (waiting up to ``timeout_s`` for one)."""
        try:
            handover, recorded = self.watch.handovers.get(timeout=timeout_s)
        except queues.Empty:
            return
        queue = self.daemon.queue
        for job in self.jobs:
            if job.recipient != handover.person:
                continue
            if handover.taken:
                cause = f"taken at door {handover.door_id}"
                queue.move(job.id, "delivered", cause, door=handover.door_id, run=str(self.folder))
            else:
                cause = (
                    f"nobody confirmed at door {handover.door_id} within "
                    f"{self.daemon.config.daemon.confirm_timeout_s:g} s; the mail came back"
                )
                queue.move(job.id, "failed", cause, door=handover.door_id, run=str(self.folder))
        recorded.set()

    def settle(self) -> None:
        """After the trip (or its stop): the handovers left are committed; the deliveries
        still running failed (at home: nobody of that name on the doors) or are put back (the
        trip ended away from home); the simulated robot is carried home."""
        while not self.watch.handovers.empty():
            self._commit(timeout_s=0.0)
        queue = self.daemon.queue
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
            sim.board.place(Pose2D(*self.daemon.options.world.home))
            queue.homed("--sim: the simulated robot was carried home")

    def write(self, figures: bool = True) -> None:
        """The trip's run folder (a failure to write it is logged, the daemon goes on);
        without ``figures`` only its summary.json and announcements (a stop is quick)."""
        outcome = self.outcome
        if outcome is None:
            return
        record = self.recorder.record(
            outcome,
            recipient=", ".join(self.trip.recipients),
            expected_door=None,
            time_s=outcome.time_s,
            wall_time_s=time.perf_counter() - self.wall0,
            estimate=self.trip.fuser.pose,
            start_pose=self.daemon.options.world.home,
            handovers=self.trip.handovers,
        )
        queue = self.daemon.queue
        extra = {
            "trip": {
                "deliveries": [queue.get(job.id).as_dict() for job in self.jobs],
                "announcements": self.watch.spoken,
                "control_loop": self.watch.ticks.summary(self.trip.params.tick_s),
            }
        }
        files = {f"speech/{p.name}": p.read_bytes() for p in sorted(self.speech_dir.glob("*.wav"))}
        try:
            if figures:
                from navigation.report.mission import write_run  # matplotlib: not at start-up

                write_run(
                    record,
                    self.daemon.options.world,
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
                    out.data(name, data)
        except NavigationError as err:
            log.error("the trip's run folder was not written: %s", err)


def _in_door_order(world: World, jobs: Sequence[Delivery]) -> list[str]:
    """The jobs' recipients (each once), in the order the robot passes their doors (by the
    map's directory; people without a door last)."""
    doors = {d.room: d for d in world.doors if d.room}
    order = []
    for person in dict.fromkeys(job.recipient for job in jobs):
        room = next((p.room for p in world.people if p.name == person), None)
        door = doors.get(room)
        order.append((math.inf if door is None else door.center_m, person))
    return [person for _, person in sorted(order, key=lambda o: o[0])]


def _pause(seconds: float) -> None:
    """Wait in the main thread (a signal ends the wait at once)."""
    threading.Event().wait(seconds)
