"""The delivery mission, closed loop: :class:`Mission` drives the table of :mod:`.fsm` with
odometry, the camera and the plate reader, commanding the base through the driver.

One thread runs :meth:`Mission.run`: every ``tick_s`` it reads the odometry, looks for what
preempts the current state (emergency stop, cancel, link lost, an obstacle, the state's
timeout), then lets the state's handler act (a velocity command, and the event that moves the
mission on). Each active state has an entry and a tick handler, in a table checked against the
fsm's at construction; state-local data lives in the state's object (:class:`.Centring`,
:class:`.PlateReading`). What each state does, and why: ``docs/mission-design.md``.
"""

import logging
import math
import threading
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from mbase_driver import IrState, MBase, Odometry
from mbase_driver.clock import Clock
from navigation.errors import InvalidTransition
from navigation.geometry import Pose
from navigation.mission.centring import Centring
from navigation.mission.control import STOP, VelocityCommand, at_stop, line_follow_command
from navigation.mission.fsm import ACTIVE, ENDS, TABLE, Event, State, Transition, step
from navigation.mission.fusion import PoseFuser
from navigation.mission.legs import Follow, Leg, Turn, follow_legs, route
from navigation.mission.looking import Look, measure
from navigation.mission.params import MissionParams
from navigation.mission.plan import doors_along, reading_pose
from navigation.mission.reading import PlateReading
from navigation.mission.records import ReadRecord, TransitionRecord
from navigation.perception.doors import DoorSighting, door_in_view
from navigation.perception.plates import PlateReader, Reading
from navigation.world import Door, World
from vision.camera import THESIS_CAMERA, CameraModel
from vision.positioning.corridor import corridor_view

__all__ = ["Mission", "MissionObserver", "MissionOutcome"]

log = logging.getLogger(__name__)

# states that stand still: the base is stopped on entry, not a tick later
_STOPPED_ON_ENTRY = (
    frozenset({State.READING, State.DELIVERING, State.WAITING_OBSTACLE, State.WAITING_LINK}) | ENDS
)
_WAITING = (State.WAITING_OBSTACLE, State.WAITING_LINK)
# the doors to read are those from home on: one at exactly home's x too, float rounding aside
_HOME_SLACK_M = 1e-6

# a state's handlers, functions of the class called with the mission: on entry (None: nothing
# to do), and each tick (mission, pose, odometry or None, obstacle seen) -> a velocity command,
# or None when it fired an event or must not command
Enter = Callable[["Mission"], None]
Tick = Callable[["Mission", Pose, Odometry | None, bool], VelocityCommand | None]


class MissionObserver:
    """Hooks for watching a mission (progress, run folders); each does nothing by default."""

    def on_transition(self, record: TransitionRecord) -> None: ...

    def on_tick(self, t_s: float, state: State, estimate: Pose, odom: Pose) -> None: ...

    def on_view(self, t_s: float, state: State, image: np.ndarray, look: Look) -> None:
        """A frame taken to correct the pose: what vision made of it (``look.view``), what it
        measured, and whether the fusion used it."""

    def on_command(self, t_s: float, v_m_s: float, w_rad_s: float) -> None:
        """The velocity sent to the base this tick (before the driver's limits)."""

    def on_read(self, t_s: float, door: Door, image: np.ndarray, reading: Reading) -> None: ...

    def on_centred(self, t_s: float, estimate: Pose) -> None: ...

    def on_arrival(self, t_s: float, person: str, door: Door) -> None:
        """At ``person``'s door, the plate read: the mail is offered (announce it here)."""


@dataclass(frozen=True)
class MissionOutcome:
    """How a mission ended.

    Attributes:
        state: DONE, FAILED or CANCELLED.
        success: delivered (DONE).
        reason: the cause of the last transition.
        door_id: the door it delivered at (None unless delivered).
        transitions: every transition, in order.
        readings: every vote at a door, in order.
        time_s: mission time, start to end.
    """

    state: State
    success: bool
    reason: str
    door_id: str | None
    transitions: tuple[TransitionRecord, ...]
    readings: tuple[ReadRecord, ...]
    time_s: float


def check_handlers(handlers: dict[State, tuple[Enter | None, Tick]]) -> None:
    """The handler table covers exactly the active states of the fsm's table.

    Raises:
        InvalidTransition: a state of :data:`.fsm.ACTIVE` without handlers, or handlers for a
            state that is not active, naming them.
    """
    missing = sorted(s.name for s in ACTIVE - handlers.keys())
    extra = sorted(s.name for s in handlers.keys() - ACTIVE)
    if missing or extra:
        raise InvalidTransition(
            "the mission's handlers do not match fsm.ACTIVE: "
            + (f"no handlers for {', '.join(missing)}" if missing else "")
            + ("; " if missing and extra else "")
            + (f"handlers for {', '.join(extra)}, which is not active" if extra else "")
            + "; add or remove them in Mission._state_handlers"
        )


class Mission:
    """A delivery to ``recipient`` (a person of the world's directory).

    Args:
        world: the map (doors, plates, home).
        recipient: the person's name as in the map's people.
        base: an open driver.
        camera: takes a frame now (uint8 BGR or grey, the camera model's size).
        reader: reads plates against the world's directory.
        clock: the driver's clock.
        params: the mission's parameters.
        mail_taken: whether the recipient has taken the mail (a button on the robot).
        observer: hooks for progress and records.
        start_pose: where the robot starts in the map; its y and yaw are only roughly known
            (vision corrects them); the world's home pose by default.
        camera_model: the camera's intrinsics and distortion.
        button_input: the base's digital input wired to the recipient's confirmation button
            (not an obstacle sensor, so a press does not stop the robot), or None.

    Raises:
        InvalidTransition: the handler table does not match the fsm's active states (a bug).
    """

    def __init__(
        self,
        world: World,
        recipient: str,
        base: MBase,
        camera: Callable[[], np.ndarray],
        reader: PlateReader,
        clock: Clock,
        params: MissionParams = MissionParams(),
        mail_taken: Callable[[], bool] = lambda: False,
        observer: MissionObserver | None = None,
        start_pose: Pose | None = None,
        camera_model: CameraModel = THESIS_CAMERA,
        button_input: int | None = None,
    ) -> None:
        self.world = world
        self.recipient = recipient
        self.base = base
        self.camera = camera
        self.reader = reader
        self.clock = clock
        self.params = params
        self.mail_taken = mail_taken
        self.observer = observer or MissionObserver()
        self.camera_model = camera_model
        self.button_input = button_input
        self.state = State.IDLE
        self._start = world.home if start_pose is None else Pose(*start_pose)
        # the start's y and yaw are unknown to the robot: it assumes the centre line
        self.fuser = PoseFuser(Pose(self._start.x_m, 0.0, 0.0), params.fusion)
        self._handlers = self._state_handlers()
        check_handlers(self._handlers)
        self._cancel = threading.Event()
        self._estop = threading.Event()
        self._transitions: list[TransitionRecord] = []
        self._readings: list[ReadRecord] = []
        self._t0 = 0.0
        self._resume: State | None = None  # where a waiting state goes back to
        self._pending: list[Door] = []  # doors not yet read, in the order passed
        self._door: Door | None = None  # the door being turned to, read or left
        self._attempts: dict[str, int] = {}  # re-approaches per door
        self._delivered_at: str | None = None
        self._serving: str | None = None  # whose mail is being offered at the door
        # every state's, reset on entry: when it was entered, the legs of its move, when its
        # next camera frame is due, since when no obstacle is seen
        self._entered = 0.0
        self._legs: list[Leg] = []
        self._next_frame = 0.0
        self._clear_since: float | None = None
        # state-local data, created on entering the state
        self._centring = Centring(params, self._start.x_m)
        self._reading = PlateReading()

    def _state_handlers(self) -> dict[State, tuple[Enter | None, Tick]]:
        """Each active state's (entry, tick) handlers: the class's functions, not methods
        bound to this mission (a table of bound methods kept on the mission would make it a
        reference cycle, freed only by a full collection, with the camera's and the reader's
        memory behind it)."""
        cls = type(self)
        return {
            State.CENTRING: (cls._enter_centring, cls._do_centring),
            State.CRUISING: (None, cls._do_cruising),
            State.TURNING: (cls._enter_turning, cls._do_turning),
            State.READING: (cls._enter_reading, cls._do_reading),
            State.REAPPROACHING: (cls._enter_reapproaching, cls._do_reapproaching),
            State.TURNING_BACK: (cls._enter_turning_back, cls._do_turning_back),
            State.DELIVERING: (cls._enter_delivering, cls._do_delivering),
            State.RETURNING: (cls._enter_returning, cls._do_returning),
            State.WAITING_OBSTACLE: (None, cls._do_waiting_obstacle),
            State.WAITING_LINK: (None, cls._do_waiting_link),
        }

    # --- from other threads ----------------------------------------------------------------

    def cancel(self) -> None:
        """End the mission at the next tick (the base is stopped)."""
        self._cancel.set()

    def emergency_stop(self) -> None:
        """Stop the base now and end the mission."""
        self._estop.set()
        self.base.stop()

    # --- the loop ------------------------------------------------------------------------

    def run(self) -> MissionOutcome:
        """Carry the mission out; returns when it is done, failed or cancelled."""
        self._t0 = self.clock.now()
        odom = self.base.odometry()
        if odom is not None:  # the odometry goes on from where it is (a second trip's is not 0)
            start = (odom.x_m, odom.y_m, odom.yaw_rad)
            self.fuser = PoseFuser(self.fuser.pose, self.params.fusion, start)
        self._go(Event.START, self._for_whom())
        next_tick = self.clock.now()
        try:
            while self.state not in ENDS:
                self.clock.settle()  # the board's report of this moment first, every run
                self._tick()
                next_tick += self.params.tick_s
                self.clock.sleep(max(0.0, next_tick - self.clock.now()))
        finally:
            self.base.stop()
        last = self._transitions[-1]
        return MissionOutcome(
            self.state,
            self.state == State.DONE,
            last.why,
            self._delivered_at if self.state == State.DONE else None,
            tuple(self._transitions),
            tuple(self._readings),
            self.clock.now() - self._t0,
        )

    def _for_whom(self) -> str:
        """Whom the mail is for, for the log."""
        return f"recipient {self.recipient}"

    def _wanted(self, person: str) -> bool:
        """Whether the mail is for ``person`` (a plate that names them is delivered at)."""
        return person == self.recipient

    def _nothing_left(self) -> tuple[Event, str] | None:
        """What ends the cruise: no door left to read (the event and its detail), or None."""
        return None if self._pending else (Event.NO_MORE_DOORS, "every door read")

    def _home_event(self) -> tuple[Event, str]:
        """The event of arriving home, and its detail."""
        return Event.AT_HOME, f"{self._for_whom()} on no door"

    def _obstacle(self, ir: IrState | None) -> bool:
        """An IR sensor sees something (the confirmation button's input is not a sensor)."""
        if ir is None:
            return False
        digital = (d for i, d in enumerate(ir.digital_obstacle) if i != self.button_input)
        return any(ir.analog_obstacle) or any(digital)

    def _now(self) -> float:
        return self.clock.now() - self._t0

    def _go(self, event: Event, detail: str = "") -> None:
        """Fire ``event``: the table's next state is entered."""
        target, row = step(self.state, event, self._resume)
        self._enter(target, row, detail)

    def _enter(self, target: State, row: Transition, detail: str) -> None:
        source = self.state
        if target in _WAITING and source not in _WAITING:
            self._resume = source
        record = TransitionRecord(round(self._now(), 3), source, row.event, target, row.why, detail)
        self._transitions.append(record)
        log.info(
            "%.1f s: %s -> %s (%s: %s%s)",
            record.t_s,
            source.name,
            target.name,
            row.event.value,
            row.why,
            f"; {detail}" if detail else "",
        )
        self.observer.on_transition(record)
        self.state = target
        self._entered = self.clock.now()
        self._legs = []
        self._next_frame = self.clock.now()
        self._clear_since = None
        if target in _STOPPED_ON_ENTRY:
            self.base.stop()
        enter = self._handlers[target][0] if target in self._handlers else None
        if enter is not None:
            enter(self)

    def _tick(self) -> None:
        odom = self.base.odometry()
        pose = self.fuser.predict(odom) if odom is not None else self.fuser.pose
        odom_pose = Pose(0.0, 0.0, 0.0) if odom is None else Pose(odom.x_m, odom.y_m, odom.yaw_rad)
        self.observer.on_tick(self._now(), self.state, pose, odom_pose)
        if self._estop.is_set():
            return self._go(Event.ESTOP)
        if self._cancel.is_set():
            return self._go(Event.CANCEL)
        if self.state != State.WAITING_LINK and not self.base.link_up:
            return self._go(Event.LINK_LOST, "the driver stopped the base")
        ir = self.base.ir()
        obstacle = self._obstacle(ir)
        if obstacle and (self.state, Event.OBSTACLE) in TABLE:
            seen = ir.analog_obstacle + ir.digital_obstacle
            return self._go(
                Event.OBSTACLE, "IR sensor " + ", ".join(str(i) for i, o in enumerate(seen) if o)
            )
        if self.clock.now() - self._entered > self.params.timeout_s(self.state):
            return self._go(Event.TIMEOUT, f"after {self.params.timeout_s(self.state):g} s")
        _, tick = self._handlers[self.state]
        command = tick(self, pose, odom, obstacle)
        if command is not None and self.state not in ENDS:
            self.base.set_velocity(command.v_m_s, command.w_rad_s)
            self.observer.on_command(self._now(), command.v_m_s, command.w_rad_s)

    # --- vision and moves ------------------------------------------------------------------

    def _look(self, odom: Odometry | None, period_s: float) -> Look | None:
        """A camera frame every ``period_s``: its heading and offset correct the pose (the
        fuser's gate leaves outliers out). The look when a frame was taken, else None."""
        if self.clock.now() < self._next_frame or odom is None:
            return None
        self._next_frame = self.clock.now() + period_s
        image = self.camera()
        view = corridor_view(image, self.camera_model)
        heading, offset = measure(view, self.world, self.fuser.pose)
        used = (False, False)
        if heading is not None or offset is not None:
            fix = self.fuser.correct(odom, heading, offset)
            used = (fix.heading_used, fix.offset_used)
        look = Look(view, heading, offset, *used)
        self.observer.on_view(self._now(), self.state, image, look)
        return look

    def _route(self, xy: tuple[float, float], final_yaw_rad: float) -> list[Leg]:
        """From the fused pose to ``xy``, ending at ``final_yaw_rad``."""
        return route(self.fuser.pose, xy, final_yaw_rad, self.params.control)

    def _follow(self, pose: Pose) -> VelocityCommand | None:
        """The command of the current leg; None when every leg is done."""
        return follow_legs(self._legs, pose, self.clock.now(), self.params.control)

    # --- the states ------------------------------------------------------------------------

    def _enter_centring(self) -> None:
        self._centring = Centring(self.params, self._start.x_m)
        self._pending = list(doors_along(self.world, self.world.home[0] - _HOME_SLACK_M))
        for door in self._pending:
            self._attempts[door.id] = 0

    def _do_centring(self, pose, odom, obstacle) -> VelocityCommand | None:
        centring = self._centring
        if self._legs:  # moving
            command = self._follow(pose)
            if command is not None:
                return command
            centring.arrived()  # stand still a frame period, then look
            self._next_frame = self.clock.now() + self.params.centring_frame_s
            return STOP
        look = self._look(odom, self.params.centring_frame_s)
        if look is None or not centring.saw(look):
            return STOP
        pose = self.fuser.pose
        if centring.centred(pose):
            self.observer.on_centred(self._now(), pose)
            self._go(
                Event.CENTRED,
                f"y {pose.y_m * 100:+.1f} cm, yaw "
                f"{math.degrees(pose.yaw_rad):+.2f} deg (estimated)",
            )
            return None
        self._legs = centring.move(pose, self.clock.now())
        return STOP

    def _do_cruising(self, pose, odom, obstacle) -> VelocityCommand | None:
        ending = self._nothing_left()
        if ending is not None:
            self._go(*ending)
            return None
        self._look(odom, self.params.cruising_frame_s)
        pose = self.fuser.pose
        door = self._pending[0]
        stop_x = reading_pose(self.world, door, self.params.reading_distance_m).stop_x_m
        if at_stop(pose, stop_x, self.params.control):
            self._door = door
            self._go(Event.AT_DOOR, f"door {door.id} at x {pose.x_m:.2f} m")
            return None
        return line_follow_command(pose, self.params.control, stop_x_m=stop_x)

    def _enter_turning(self) -> None:
        rp = reading_pose(self.world, self._door, self.params.reading_distance_m)
        self._legs = self._route((rp.pose.x_m, rp.pose.y_m), rp.pose.yaw_rad)

    def _do_turning(self, pose, odom, obstacle) -> VelocityCommand | None:
        command = self._follow(pose)
        if command is None:
            self._go(Event.FACING_DOOR, f"door {self._door.id}")
        return command

    def _enter_reading(self) -> None:
        self._reading = PlateReading()

    def _do_reading(self, pose, odom, obstacle) -> VelocityCommand | None:
        if self.clock.now() < self._next_frame:
            return STOP
        self._next_frame = self.clock.now() + self.params.reading_frame_s
        image = self.camera()
        if not self._reading.reads:
            self._reading.sighting = self._door_seen(image)
        reading = self.reader.read(image)
        self._reading.reads.append(reading)
        self.observer.on_read(self._now(), self._door, image, reading)
        if len(self._reading.reads) < self.params.reading_frames:
            return STOP
        return self._vote()

    def _door_seen(self, image: np.ndarray) -> DoorSighting | None:
        """The door frame straight ahead, from the first frame at a door."""
        door, pose = self._door, self.fuser.pose
        distance = abs(self.world.wall_y(door.wall) - pose.y_m)
        return door_in_view(
            corridor_view(image, self.camera_model),
            self.world,
            door.wall,
            camera_x_m=pose.x_m,
            distance_m=distance,
            yaw_rad=pose.yaw_rad,
            camera=self.camera_model,
        )

    def _vote(self) -> None:
        """The reads at the door decide: the recipient, another name, or unreadable."""
        door, verdict = self._door, self._reading.verdict()
        self._readings.append(verdict.record(round(self._now(), 3), door.id))
        where = self._reading.where(door)
        person, votes, n = verdict.person, verdict.votes, verdict.frames
        if person is None:
            kinds = ", ".join(f"{k} x{v}" for k, v in verdict.kinds)
            self._go(Event.UNREADABLE, f"door {door.id}: {kinds}{where}")
        elif self._wanted(person):
            self._delivered_at = door.id
            self._serving = person
            self._go(Event.RIGHT_NAME, f"door {door.id}: {person} ({votes}/{n}){where}")
        else:
            self._go(Event.OTHER_NAME, f"door {door.id}: {person} ({votes}/{n}){where}")

    def _enter_reapproaching(self) -> None:
        door = self._door
        self._attempts[door.id] = self._attempts.get(door.id, 0) + 1
        k = self._attempts[door.id]
        if k > self.params.max_reapproaches:
            return
        rp = reading_pose(self.world, door, self.params.reading_distance_m)
        side = 1 if k % 2 else -1  # alternately either way, a step further every other time
        shift = side * self.params.reapproach_step_m * ((k + 1) // 2)
        xy = (rp.pose.x_m + shift, rp.pose.y_m)
        plate = self.world.plate_corners(door).mean(axis=0)
        face = math.atan2(plate[1] - xy[1], plate[0] - xy[0])
        self._legs = self._route(xy, face)

    def _do_reapproaching(self, pose, odom, obstacle) -> VelocityCommand | None:
        door = self._door
        if self._attempts[door.id] > self.params.max_reapproaches:
            self._go(
                Event.RETRIES_EXHAUSTED,
                f"door {door.id}: {self.params.max_reapproaches} re-approaches",
            )
            return None
        command = self._follow(pose)
        if command is None:
            self._go(Event.IN_POSITION, f"door {door.id}, attempt {self._attempts[door.id]}")
        return command

    def _enter_turning_back(self) -> None:
        if self._door is not None and self._pending and self._pending[0] is self._door:
            self._pending.pop(0)
        x = self.fuser.pose.x_m if self._door is None else self._door.center_m
        self._legs = self._route((x, 0.0), 0.0)

    def _do_turning_back(self, pose, odom, obstacle) -> VelocityCommand | None:
        command = self._follow(pose)
        if command is None:
            self._go(Event.BACK_ON_LINE, f"x {pose.x_m:.2f} m")
        return command

    def _enter_delivering(self) -> None:
        log.info("mail for %s: please take it (door %s)", self._serving, self._door.id)
        self.observer.on_arrival(self._now(), self._serving, self._door)

    def _do_delivering(self, pose, odom, obstacle) -> VelocityCommand | None:
        if self.mail_taken():
            self._go(Event.TAKEN, f"at door {self._door.id}")
            return None
        return STOP

    def _enter_returning(self) -> None:
        hx, _, hyaw = self.world.home
        way = math.pi if hx < self.fuser.pose.x_m else 0.0
        self._legs = [Turn(way), Follow(hx), Turn(hyaw)]

    def _do_returning(self, pose, odom, obstacle) -> VelocityCommand | None:
        if self._legs and isinstance(self._legs[0], Follow):  # frames looking back, too
            self._look(odom, self.params.cruising_frame_s)
            pose = self.fuser.pose
        command = self._follow(pose)
        if command is None:
            self._go(*self._home_event())
        return command

    def _do_waiting_obstacle(self, pose, odom, obstacle) -> VelocityCommand | None:
        now = self.clock.now()
        if obstacle:
            self._clear_since = None
        elif self._clear_since is None:
            self._clear_since = now
        elif now - self._clear_since >= self.params.obstacle_clear_s:
            self._go(Event.CLEARED, f"clear for {self.params.obstacle_clear_s:g} s")
            return None
        return STOP

    def _do_waiting_link(self, pose, odom, obstacle) -> VelocityCommand | None:
        if self.base.link_up:
            self._go(Event.LINK_BACK)
        return None
