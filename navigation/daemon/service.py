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
import dataclasses
import logging
import sys
import tempfile
import threading
from collections.abc import Callable
from datetime import UTC, datetime
from pathlib import Path

import numpy as np

from mbase_driver import IrReading, MBase, Pose2D, SimulatedBoard
from mbase_driver.clock import Clock
from navigation.config import Config
from navigation.daemon.camera import Grabber
from navigation.daemon.hub import Hub
from navigation.daemon.notify import Notifier
from navigation.daemon.parts import Parts, ServeOptions, SimParts
from navigation.daemon.queue import Delivery, Queue
from navigation.daemon.sources import CallableSource, FrameSource, open_source, parse_source
from navigation.daemon.speech import Announcer
from navigation.daemon.trips import COMMAND, TripRun, in_door_order
from navigation.errors import CameraError, DaemonError
from navigation.perception.plates import PlateReader, directory_from_world
from navigation.sim.delivery import SimCamera, SimPeople
from navigation.sim.scenario import make_scenario
from vision.positioning.corridor import corridor_view

__all__ = ["COMMAND", "ServeOptions", "serve"]

log = logging.getLogger(__name__)

_POLL_S = 0.5  # how often the idle daemon looks at the queue
_FIRST_FRAME_S = 10.0  # longest wait for the camera's first frame at start-up
_SWITCH_S = 0.0005  # the interpreter's switch interval in the daemon


def serve(
    options: ServeOptions,
    config: Config,
    notifier: Notifier,
    web: Callable[[Parts], contextlib.AbstractContextManager] | None = None,
) -> None:
    """Run the daemon until a signal ends it (raised in the main thread); ``web``, given the
    daemon's parts once they are open, starts what serves them (the HTTP API), stopped before
    they close.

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
        parts = _open(options, config, stack, Hub())
        if web is not None:
            stack.enter_context(web(parts))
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


def _open(options: ServeOptions, config: Config, stack: contextlib.ExitStack, hub: Hub) -> Parts:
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
        sim = SimParts(board, people)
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
    grabber = stack.enter_context(Grabber(open_, (width, height), name=name))  # entering starts it
    first = grabber.first(_FIRST_FRAME_S)
    # the first read costs ten times the next (the engine's models): paid before READY
    reader.read(first.image)
    announcer = stack.enter_context(Announcer(config.daemon.voice, speaker=not options.sim))
    hub.on_stop(base.stop)
    hub.set_live(lambda: _live(base, grabber))
    return Parts(queue, base, grabber, reader, announcer, hub, sim)


def _camera_opener(
    options: ServeOptions, config: Config, sim: SimParts | None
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
        self, options: ServeOptions, config: Config, notifier: Notifier, parts: Parts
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
        self._say("idle", "idle")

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
            self._say("stopped", "stopped")

    def _loop(self) -> None:
        while True:
            self.notifier.watchdog()
            state, waiting = self._why_not()
            if waiting:
                self._say(f"waiting: {waiting}", state)
                _pause(_POLL_S)
                continue
            jobs = self.queue.take(self.config.daemon.tray_slots)
            if not jobs:
                self._say("idle", "idle")
                _pause(_POLL_S)
                continue
            for job in jobs:
                self.parts.hub.publish("job", job.as_dict())
            self._trip(jobs)

    def _say(self, status: str, state: str) -> None:
        """A new status (and the state word the web side shows): to the database, systemd,
        the hub and the log (each change once)."""
        if status == self._status:
            return
        self._status = status
        log.info("%s", status)
        self.queue.set_status(status)
        self.notifier.status(status)
        self.parts.hub.set_status(state, status)

    def _why_not(self) -> tuple[str, str]:
        """Why no trip may start now, with the state word ("" when one may)."""
        hub = self.parts.hub
        if hub.estop:
            return "estop", f"{hub.estop_why}; an operator resumes"
        homing = self.queue.needs_homing()
        if homing:
            return "needs_homing", (
                f"the robot must be put at home ({homing}); then run `mailbot robot homed`"
            )
        return "waiting", self._not_ready()

    def _not_ready(self) -> str:
        """What of the base and the camera keeps a trip from starting ("" when nothing)."""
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
        people = in_door_order(self.options.world, jobs)
        stamp = datetime.now(UTC).strftime("%Y%m%dT%H%M%SZ")
        folder = self.options.runs.resolve() / f"trip-{stamp}-{jobs[0].id:05d}"
        count = f"{len(jobs)} deliver{'y' if len(jobs) == 1 else 'ies'}"
        self._say(f"on a trip: {', '.join(people)} ({count})", "trip")
        with tempfile.TemporaryDirectory(prefix="mailbot-trip-") as speech:
            run = TripRun(
                self.parts,
                self.config,
                self.options,
                self.notifier,
                jobs,
                people,
                folder,
                Path(speech),
            )
            try:
                run.go()
            except BaseException:  # a signal: what is known of the trip, quickly
                run.settle()
                run.write(figures=False)
                raise
            run.settle()
            run.write()
        self._say("idle", "idle")


def _live(base: MBase, grabber: Grabber) -> dict:
    """The base's and the camera's figures, for the hub's snapshot."""
    battery = base.battery()
    stats = base.stats()
    camera = grabber.stats()
    return {
        "battery_v": None if battery is None else round(battery.volts, 2),
        "link": {"up": stats.link_up, **dataclasses.asdict(stats)},
        "camera": {
            "fps": round(camera.fps, 1),
            "age_s": None if camera.age_s is None else round(camera.age_s, 3),
            "reconnects": camera.reconnects,
        },
    }


def _pause(seconds: float) -> None:
    """Wait in the main thread (a signal ends the wait at once)."""
    threading.Event().wait(seconds)
