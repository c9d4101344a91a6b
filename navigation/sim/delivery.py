"""A simulated delivery: the simulated board on a real pty, the production driver, the
rendered camera and the mission, in virtual time (the same on every run) or live.

    record = run_delivery(make_scenario(default_world(), seed=3))   # a MissionRecord
"""

import contextlib
import inspect
import itertools
import logging
import math
import threading
import time
import weakref
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from mbase_driver import (
    BaseConfig,
    Faults,
    IrReading,
    MBase,
    Pose2D,
    SimBoardConfig,
    SimulatedBoard,
)
from mbase_driver.clock import Clock, VirtualClock
from navigation.errors import UsageError
from navigation.geometry import Pose, as_pose, compose
from navigation.mission.fsm import State
from navigation.mission.looking import Look
from navigation.mission.params import MissionParams
from navigation.mission.records import TransitionRecord
from navigation.mission.runner import Mission, MissionObserver, MissionOutcome
from navigation.mission.trip import ConfirmButton, Handover, Trip, TripObserver
from navigation.perception.plates import PlateReader, Reading, directory_from_world
from navigation.record.observer import recording_of
from navigation.sim.records import KeyFrame, MissionRecord, TrackPoint
from navigation.sim.render import Renderer
from navigation.sim.scenario import Scenario
from navigation.world import Door
from vision.camera import THESIS_CAMERA
from vision.positioning.corridor import CorridorView

__all__ = ["FaultScript", "Observers", "Recorder", "SimCamera", "SimPeople", "run_delivery"]

log = logging.getLogger(__name__)


class SimCamera:
    """Renders what the camera sees from the board's true pose, with the scenario's light and
    the highlight where it is seen."""

    def __init__(self, scenario: Scenario, board: SimulatedBoard) -> None:
        self.scenario = scenario
        self.board = board
        self.renderer = Renderer(scenario.world, seed=scenario.seed)
        self.rng = np.random.default_rng(scenario.seed + 1)
        door = scenario.glare_door
        self.glare: Door | None = None if door is None else scenario.world.door(door)

    def __call__(self) -> np.ndarray:
        p = self.board.true_pose()
        options = self.scenario.options
        if (
            self.glare is not None
            and abs(p.x_m - self.glare.center_m) <= self.scenario.glare_reach_m
        ):
            options = replace(options, glare=(self.glare.id,))
        return self.renderer.render((p.x_m, p.y_m, p.yaw_rad), self.rng, options).image


class _ScenarioClock:
    """Time since the scenario started: its zero is set when the driver is up, and the
    obstacle's times and the record's duration count from there."""

    def __init__(self, clock: Clock) -> None:
        self._clock = clock
        self._zero_s = 0.0

    def start(self) -> None:
        """Now is the scenario's zero."""
        self._zero_s = self._clock.now()

    def now_s(self) -> float:
        """Seconds since the scenario's zero (the clock's own time before :meth:`start`)."""
        return self._clock.now() - self._zero_s


def _ir_source(scenario: Scenario, since_start: _ScenarioClock) -> Callable:
    """The IR sensors: an obstacle within range ahead (+-25 deg) reads high."""
    ob = scenario.obstacle

    def read(pose: Pose2D) -> IrReading:
        if ob is None:
            return IrReading()
        t = since_start.now_s()
        dx, dy = ob.x_m - pose.x_m, ob.y_m - pose.y_m
        bearing = math.remainder(math.atan2(dy, dx) - pose.yaw_rad, math.tau)
        ahead = math.hypot(dx, dy) <= ob.range_m and abs(bearing) <= math.radians(25)
        if ob.from_s <= t < ob.until_s and ahead:
            return IrReading((200, 2600, 200), (0, 0))
        return IrReading()

    return read


class FaultScript(MissionObserver):
    """What goes wrong during a scenario, at mission time: the board falls silent for the
    link outage, someone cancels the mission, someone presses the emergency stop.

    The mission takes its observers when it is made, and the script presses the mission's
    buttons, so one of the two is bound after the other: the script is made complete but for
    the buttons, which :meth:`connect` hands it once the mission exists and before it runs.
    The mission holds the script; the script holds the buttons weakly when they are the
    mission's methods, so the two make no reference cycle (which only a full collection
    frees, with the camera's and the reader's memory behind it).

    Args:
        board: the simulated board (its faults are set every tick while there is an outage).
        outage: (from_s, seconds) of the link outage, or None.
        cancel_at_s: mission time of the cancel, or None.
        estop_at_s: mission time of the emergency stop, or None.
    """

    def __init__(
        self,
        board: SimulatedBoard,
        outage: tuple[float, float] | None = None,
        cancel_at_s: float | None = None,
        estop_at_s: float | None = None,
    ) -> None:
        self.board = board
        self.outage = outage
        self._cancel_at_s = cancel_at_s
        self._estop_at_s = estop_at_s
        self._cancel: Callable[[], Callable[[], None] | None] | None = None
        self._estop: Callable[[], Callable[[], None] | None] | None = None

    def connect(self, cancel: Callable[[], None], estop: Callable[[], None]) -> None:
        """The buttons to press: the mission's ``cancel`` and ``emergency_stop`` (bound
        methods are held weakly, other callables as they are)."""
        self._cancel, self._estop = _weakly(cancel), _weakly(estop)

    def on_tick(self, t_s: float, state: State, estimate: Pose, odom: Pose) -> None:
        if self.outage is not None:  # the board falls silent for a while
            start, length = self.outage
            self.board.set_faults(Faults(silent=start <= t_s < start + length))
        if self._cancel_at_s is not None and t_s >= self._cancel_at_s:
            self._cancel_at_s = None
            self._press(self._cancel, "cancel")
        if self._estop_at_s is not None and t_s >= self._estop_at_s:
            self._estop_at_s = None
            self._press(self._estop, "emergency stop")

    @staticmethod
    def _press(button: Callable[[], Callable[[], None] | None] | None, name: str) -> None:
        if button is None:
            raise UsageError(f"FaultScript: the {name} is due but unconnected; call connect()")
        press = button()
        if press is not None:  # None: its mission is gone, nothing left to press
            press()


def _weakly(func: Callable[[], None]) -> Callable[[], Callable[[], None] | None]:
    """A reference to ``func`` that does not keep its object alive when it is a bound method:
    call it for ``func``, or None once the object is gone."""
    if inspect.ismethod(func):
        return weakref.WeakMethod(func)
    return lambda: func


class Recorder(MissionObserver):
    """Keeps the track (true, odometry, estimate), the key frames, the true centring error and
    the progress lines of a delivery or a trip, and makes its record.

    Args:
        board: the simulated board, for the true pose; None on a real robot (no truth: the
            track's true poses and the centring error stay None).
        start: the start pose in the map (the odometry's origin).
        progress: called with a line of text at every transition and read, or None.
    """

    def __init__(
        self, board: SimulatedBoard | None, start: Pose, progress: Callable[[str], None] | None
    ) -> None:
        self.board = board
        self.start = start
        self.progress = progress
        self.track: list[TrackPoint] = []
        self.keyframes: list[KeyFrame] = []
        self.centring_error: tuple[float, float] | None = None
        self._views = 0
        self._last_view: tuple | None = None

    def _say(self, text: str) -> None:
        if self.progress is not None:
            self.progress(text)

    def _true(self) -> Pose | None:
        if self.board is None:
            return None
        p = self.board.true_pose()
        return Pose(p.x_m, p.y_m, p.yaw_rad)

    def on_transition(self, record: TransitionRecord) -> None:
        p = self._true()
        detail = f" ({record.detail})" if record.detail else ""
        where = (
            ""
            if p is None
            else f"  [true x {p.x_m:.2f} y {p.y_m:+.2f} yaw {math.degrees(p.yaw_rad):+.1f}]"
        )
        self._say(
            f"{record.t_s:7.1f} s  {record.source.name} -> {record.target.name}: {record.why}"
            f"{detail}{where}"
        )

    def on_tick(self, t_s: float, state: State, estimate: Pose, odom: Pose) -> None:
        o = compose(self.start, odom)
        self.track.append(
            TrackPoint(
                t_s,
                state,
                self._true(),
                (o.x_m, o.y_m, o.yaw_rad),
                (estimate.x_m, estimate.y_m, estimate.yaw_rad),
            )
        )

    def on_view(self, t_s: float, state: State, image: np.ndarray, look: Look) -> None:
        view = look.view
        self._views += 1
        self._last_view = (t_s, image, view)
        if state == State.CENTRING and self._views == 1:
            self._keep(t_s, "centring", "first view: " + _describe(view), image, view)

    def on_centred(self, t_s: float, estimate: Pose) -> None:
        p = self._true()
        if p is not None:
            self.centring_error = (abs(p.yaw_rad), abs(p.y_m))
        if self._last_view is not None:
            t, image, view = self._last_view
            self._keep(t, "centring", "centred: " + _describe(view), image, view)

    def on_read(self, t_s: float, door: Door, image: np.ndarray, reading: Reading) -> None:
        person = reading.match.person.name if reading.match and reading.match.person else "-"
        caption = f"door {door.id}: {reading.kind}"
        self.keyframes.append(
            KeyFrame(
                t_s,
                "plate",
                caption,
                image,
                plate_corners=reading.corners_px,
                text=f"{reading.text} -> {person}",
            )
        )
        self._say(f"{t_s:7.1f} s  read door {door.id}: {reading.kind} {reading.text!r} -> {person}")

    def on_arrival(self, t_s: float, person: str, door: Door) -> None:
        self._say(f"{t_s:7.1f} s  mail for {person} at door {door.id}")

    def record(
        self,
        outcome: MissionOutcome,
        *,
        recipient: str,
        expected_door: str | None,
        time_s: float,
        wall_time_s: float,
        estimate: Pose,
        seed: int | None = None,
        start_pose: Pose | None = None,
        handovers: tuple[Handover, ...] = (),
    ) -> MissionRecord:
        """The record of what was kept: the outcome, distance (true, else by odometry), the
        final estimate's error against the truth (None without one) and the track."""
        track = tuple(self.track)
        which = "true" if track and track[0].true is not None else "odom"
        distance = float(
            sum(
                math.hypot(
                    getattr(b, which)[0] - getattr(a, which)[0],
                    getattr(b, which)[1] - getattr(a, which)[1],
                )
                for a, b in itertools.pairwise(track)
            )
        )
        end = self._true()
        error = None
        if end is not None:
            error = (
                estimate.x_m - end.x_m,
                estimate.y_m - end.y_m,
                math.remainder(estimate.yaw_rad - end.yaw_rad, math.tau),
            )
        return MissionRecord(
            recipient=recipient,
            expected_door=expected_door,
            success=outcome.success,
            reason=outcome.reason,
            door_id=outcome.door_id,
            time_s=time_s,
            wall_time_s=wall_time_s,
            distance_m=distance,
            final_pose_error=error,
            centring_error=self.centring_error,
            transitions=outcome.transitions,
            track=track,
            readings=outcome.readings,
            keyframes=tuple(self.keyframes),
            seed=seed,
            start_pose=start_pose,
            handovers=handovers,
        )

    def _keep(self, t_s, kind, caption, image, view: CorridorView) -> None:
        segs = tuple((e.segment.x0, e.segment.y0, e.segment.x1, e.segment.y1) for e in view.edges)
        segs += tuple((c.x0, c.y0, c.x1, c.y1) for c in view.corridor_lines)
        self.keyframes.append(KeyFrame(t_s, kind, caption, image, segments=segs))


class Observers(TripObserver):
    """Several observers as one, each hook called on each in order (the fault script first:
    an outage, cancel or stop due at a tick happens before the tick is recorded)."""

    def __init__(self, *observers: MissionObserver) -> None:
        self.observers = observers

    def on_transition(self, record: TransitionRecord) -> None:
        for o in self.observers:
            o.on_transition(record)

    def on_tick(self, t_s: float, state: State, estimate: Pose, odom: Pose) -> None:
        for o in self.observers:
            o.on_tick(t_s, state, estimate, odom)

    def on_view(self, t_s: float, state: State, image: np.ndarray, look: Look) -> None:
        for o in self.observers:
            o.on_view(t_s, state, image, look)

    def on_command(self, t_s: float, v_m_s: float, w_rad_s: float) -> None:
        for o in self.observers:
            o.on_command(t_s, v_m_s, w_rad_s)

    def on_read(self, t_s: float, door: Door, image: np.ndarray, reading: Reading) -> None:
        for o in self.observers:
            o.on_read(t_s, door, image, reading)

    def on_centred(self, t_s: float, estimate: Pose) -> None:
        for o in self.observers:
            o.on_centred(t_s, estimate)

    def on_arrival(self, t_s: float, person: str, door: Door) -> None:
        for o in self.observers:
            o.on_arrival(t_s, person, door)

    def on_handover(self, handover: Handover) -> threading.Event | None:
        """Each observer's; the first event returned (to wait for) is returned."""
        events = [o.on_handover(handover) for o in self.observers if isinstance(o, TripObserver)]
        return next((e for e in events if e is not None), None)


def _describe(view: CorridorView) -> str:
    h = view.heading_deg
    o = view.offset_m
    return (
        f"{view.verdict.value}; heading {'?' if h is None else f'{h.value:+.2f} deg'}, "
        f"offset {'?' if o is None else f'{o.value * 100:+.1f} cm'}"
    )


def run_delivery(
    scenario: Scenario,
    *,
    realtime: bool = False,
    params: MissionParams = MissionParams(),
    base_config: BaseConfig = BaseConfig(),
    board_config: SimBoardConfig = SimBoardConfig(),
    engine: str = "tesseract",
    progress: Callable[[str], None] | None = None,
    reader: PlateReader | None = None,
    trip: Sequence[str] = (),
    confirm_timeout_s: float = 60.0,
    recording: Path | None = None,
    record_options: Mapping[str, Any] | None = None,
    observers: Sequence[MissionObserver] = (),
) -> MissionRecord:
    """One delivery in simulation: board on a pty, driver, camera, mission.

    Args:
        scenario: what the run depends on.
        realtime: run in real time (to watch it) instead of virtual time.
        params: the mission's parameters.
        base_config: the driver's configuration (its port is ignored).
        board_config: the simulated board's (its seed is the scenario's).
        engine: the OCR engine, "tesseract" or "template".
        progress: called with a line of text at every transition and read.
        reader: a plate reader to reuse (its directory must be the scenario world's).
        trip: instead of the scenario's recipient, a trip with these (:class:`.Trip`): the
            people confirm with the button on digital input 0 (:class:`.SimPeople`; none of
            them when the scenario's recipient is not present), the robot comes home.
        confirm_timeout_s: a trip's wait for each confirmation.
        recording: record the run to this file (MCAP, :mod:`navigation.record`: frames,
            poses with the truth, perception, commands, the link's bytes, the log).
        record_options: the recording's options (``[record]``: how frames are stored).
        observers: more observers of the mission, after the run's own (a benchmark's).

    Returns:
        The mission's record, with the true pose and time of every tick.
    """
    clock: Clock = Clock() if realtime else VirtualClock()
    sim_cfg = replace(board_config, seed=scenario.seed)
    wall0 = time.perf_counter()
    own_reader = reader is None
    reader = reader or PlateReader(directory_from_world(scenario.world), engine)
    setup = _Setup(
        reader,
        params,
        base_config,
        sim_cfg,
        progress,
        tuple(trip),
        confirm_timeout_s,
        recording,
        dict(record_options or {}),
        tuple(observers),
    )
    try:
        return _run(scenario, clock, setup, wall0)
    finally:
        if own_reader:
            reader.close()


@dataclass(frozen=True)
class _Setup:
    """What a simulated run is made of besides its scenario and clock."""

    reader: PlateReader
    params: MissionParams
    base_config: BaseConfig
    board_config: SimBoardConfig
    progress: Callable[[str], None] | None
    trip: tuple[str, ...]
    confirm_timeout_s: float
    recording: Path | None
    record_options: dict[str, Any]
    observers: tuple[MissionObserver, ...]


def _run(scenario: Scenario, clock: Clock, setup: _Setup, wall0: float) -> MissionRecord:
    """Start the board, the driver and the camera, run the mission to its end, stop them."""
    with contextlib.ExitStack() as stack:
        if isinstance(clock, VirtualClock):
            stack.enter_context(clock)
        stack.enter_context(clock.participant())
        since_start = _ScenarioClock(clock)
        people = SimPeople(clock, absent=() if scenario.present else None)
        board = SimulatedBoard(
            setup.board_config,
            people.pressing(_ir_source(scenario, since_start)),
            Pose2D(*scenario.start_pose),
            clock=clock,
        )
        stack.enter_context(board)
        base = stack.enter_context(MBase.open(board.port, setup.base_config, clock=clock))
        since_start.start()
        recorder = Recorder(board, scenario.start_pose, setup.progress)
        faults = FaultScript(board, scenario.link_outage, scenario.cancel_at_s, scenario.estop_at_s)
        camera = SimCamera(scenario, board)
        common = (scenario.world,)
        observers: list[MissionObserver] = [faults, recorder, *([people] if setup.trip else [])]
        taping = None
        if setup.recording is not None:  # last: what it records is what the others saw
            taped = recording_of(
                setup.recording,
                base,
                clock,
                THESIS_CAMERA,
                odom_origin=Pose(*scenario.start_pose),
                truth=lambda: as_pose(board.true_pose(), "the true pose"),
                metadata={
                    "recipient": ", ".join(setup.trip) or scenario.recipient,
                    "seed": str(scenario.seed),
                    "engine": "template" if setup.reader.engine.name == "template" else "tesseract",
                },
                options=setup.record_options,
            )
            taping = stack.enter_context(taped)
            observers.append(taping)
        observers += setup.observers
        if setup.trip:
            mission: Mission = Trip(
                *common,
                setup.trip,
                base,
                camera,
                setup.reader,
                clock,
                setup.params,
                ConfirmButton(base, people.input_index),
                Observers(*observers),
                scenario.start_pose,
                button_input=people.input_index,
                confirm_timeout_s=setup.confirm_timeout_s,
            )
        else:
            mission = Mission(
                *common,
                scenario.recipient,
                base,
                camera,
                setup.reader,
                clock,
                setup.params,
                _Taker(scenario, clock),
                Observers(*observers),
                start_pose=scenario.start_pose,
            )
        faults.connect(mission.cancel, mission.emergency_stop)
        outcome = mission.run()
        if taping is not None:
            taping.outcome(outcome)
        return recorder.record(
            outcome,
            recipient=", ".join(setup.trip) or scenario.recipient,
            expected_door=None if setup.trip else scenario.expected_door,
            time_s=since_start.now_s(),
            wall_time_s=time.perf_counter() - wall0,
            estimate=mission.fuser.pose,
            seed=scenario.seed,
            start_pose=scenario.start_pose,
            handovers=mission.handovers if isinstance(mission, Trip) else (),
        )


class SimPeople(TripObserver):
    """The people of the simulated floor, with the confirmation button: whoever the robot
    offers mail to (:meth:`on_arrival`, or :meth:`hear` of an announcement) presses it
    ``press_after_s`` later and holds it ``hold_s``; the absent never do.

    Args:
        clock: the simulation's clock.
        absent: the people who do not answer (None: nobody answers).
        input_index: the base's digital input the button is wired to.
        press_after_s, hold_s: when they press, and for how long.
    """

    def __init__(
        self,
        clock: Clock,
        absent: Sequence[str] | None = (),
        input_index: int = 0,
        press_after_s: float = 1.0,
        hold_s: float = 0.5,
    ) -> None:
        self.clock = clock
        self.absent = None if absent is None else frozenset(absent)
        self.input_index = input_index
        self.press_after_s = press_after_s
        self.hold_s = hold_s
        self._lock = threading.Lock()
        self._presses: list[float] = []  # when each press starts, clock time

    def hear(self, person: str) -> None:
        """``person`` is told their mail is here: they press the button, unless absent."""
        if self.absent is None or person in self.absent:
            return
        with self._lock:
            self._presses.append(self.clock.now() + self.press_after_s)

    def on_arrival(self, t_s: float, person: str, door: Door) -> None:
        self.hear(person)

    def pressed(self) -> bool:
        """Whether someone holds the button down now."""
        now = self.clock.now()
        with self._lock:
            self._presses = [t for t in self._presses if now < t + self.hold_s]
            return any(t <= now for t in self._presses)

    def pressing(self, ir: Callable[[Pose2D], IrReading]) -> Callable[[Pose2D], IrReading]:
        """The board's IR source ``ir`` with the button on its digital input."""

        def read(pose: Pose2D) -> IrReading:
            reading = ir(pose)
            if not self.pressed():
                return reading
            digital = list(reading.digital)
            digital[self.input_index] = 1
            return IrReading(reading.analog_raw, (digital[0], digital[1]))

        return read


class _Taker:
    """The recipient, who takes the mail ``take_after_s`` after the robot starts delivering."""

    def __init__(self, scenario: Scenario, clock: Clock) -> None:
        self.scenario = scenario
        self.clock = clock
        self._since: float | None = None

    def __call__(self) -> bool:
        if not self.scenario.present:
            return False
        if self._since is None:
            self._since = self.clock.now()
        return self.clock.now() - self._since >= self.scenario.take_after_s
