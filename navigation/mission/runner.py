"""The delivery mission, closed loop: the state machine of :mod:`navigation.mission_fsm` driven
by odometry, the camera and the plate reader, commanding the base through the driver.

One thread runs :meth:`Mission.run`: every ``tick_s`` it reads the odometry, looks for what
preempts the current state (emergency stop, cancel, link lost, an obstacle, the state's
timeout), then lets the state act: a velocity command and, when its goal is reached, the event
that moves the mission on. The same code runs on the robot (a real camera, ``MBase`` on
``/dev/ttyUSB0``, real time) and in :mod:`navigation.simulate` (a rendered camera, the simulated
board, virtual time).

What each state does:

* **centring**, in look-and-move cycles near home: standing still, ``look_frames`` camera
  frames measure heading and lateral offset and correct the pose fused with odometry
  (:class:`navigation.controllers.PoseFuser`); centred when the fused pose and the last frame
  are within the tolerances; else a move: with an offset, turn towards a point on the
  centre line ``centring_lead_m`` ahead (at least twice the offset), drive there and turn
  along the corridor; with a heading error only, a slow open-loop turn by the measured
  angle (odometry's heading comes in whole degrees, too coarse for the last half degree);
  then look again.
* **cruising**: follow the centre line to the next door not yet read (from the map, in order),
  correcting the pose from a frame every ``cruising_frame_s``, and stop at its x.
* **turning to a door**: turn to face its wall, back off to the reading distance.
* **reading the plate**: ``reading_frames`` frames, each read (plate, OCR, directory); the
  person most frames agree on (a majority) wins: the recipient, or another office; no
  majority, glare or no plate is *unreadable*. The first frame also says which door this is
  by its frame's edges (:mod:`navigation.door_check`), logged beside the read.
* **re-approaching**: move sideways along the wall by ``reapproach_step_m`` (alternately
  either way) and face the plate again: a new angle, for a highlight moves with the
  viewpoint; at most ``max_reapproaches`` times per door.
* **turning back**: back onto the centre line at the door's x, facing along the corridor.
* **delivering**: stopped, announce, wait for the mail to be taken (or the state's timeout).
* **returning home**: turn round, follow the centre line back (the frames, looking back,
  still correct the pose), turn to the home heading.
* **waiting** for an obstacle to clear (``obstacle_clear_s`` without one) or for the link;
  then resume what was interrupted, re-planned from where the robot is.

Every transition is kept (:class:`navigation.mission_log.TransitionRecord`) and logged with its
cause and time; an observer can watch ticks, frames and reads (for progress and run folders).
"""

import logging
import math
import threading
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from mbase_driver import MBase
from mbase_driver.clock import Clock
from navigation.geometry import Pose, wrap_angle
from navigation.mission.control import (
    STOP,
    VelocityCommand,
    at_stop,
    at_target,
    drive_to_command,
    is_centred,
    is_facing,
    line_follow_command,
    turn_command,
)
from navigation.mission.fsm import ENDS, TABLE, Event, State, Transition, step
from navigation.mission.fusion import PoseFuser, vision_measurements
from navigation.mission.params import MissionParams
from navigation.mission.plan import doors_along, reading_pose
from navigation.mission.records import ReadRecord, TransitionRecord
from navigation.perception.doors import DoorSighting, door_in_view, offset_from_door_edges
from navigation.perception.measurement import Measurement
from navigation.perception.plates import PlateReader, Reading, ReadKind
from navigation.world import Door, World
from vision.camera import THESIS_CAMERA, CameraModel
from vision.positioning.corridor import CorridorView, corridor_view

__all__ = ["Mission", "MissionObserver", "MissionOutcome"]

log = logging.getLogger(__name__)


class MissionObserver:
    """Hooks for watching a mission (progress, run folders); each does nothing by default."""

    def on_transition(self, record: TransitionRecord) -> None: ...

    def on_tick(self, t_s: float, state: State, estimate: Pose, odom: Pose) -> None: ...

    def on_view(self, t_s: float, state: State, image: np.ndarray, view: CorridorView) -> None: ...

    def on_read(self, t_s: float, door: Door, image: np.ndarray, reading: Reading) -> None: ...

    def on_centred(self, t_s: float, estimate: Pose) -> None: ...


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


# ("turn", yaw_rad), ("drive", (x_m, y_m)), ("follow", x_m) or ("spin", (w_rad_s, until_s))
_Leg = tuple[str, object]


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
        self.state = State.IDLE
        self._start = world.home if start_pose is None else Pose(*start_pose)
        # the start's y and yaw are unknown to the robot: it assumes the centre line
        self.fuser = PoseFuser(Pose(self._start.x_m, 0.0, 0.0), params.fusion)
        self._cancel = threading.Event()
        self._estop = threading.Event()
        self._transitions: list[TransitionRecord] = []
        self._readings: list[ReadRecord] = []
        self._t0 = 0.0
        self._entered = 0.0
        self._resume: State | None = None
        self._pending: list[Door] = []
        self._door: Door | None = None
        self._attempts: dict[str, int] = {}
        self._legs: list[_Leg] = []
        self._next_frame = 0.0
        self._fixes = 0
        self._votes: list[Reading] = []
        self._clear_since: float | None = None
        self._delivered_at: str | None = None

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
        self._go(Event.START, f"recipient {self.recipient}")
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

    def _now(self) -> float:
        return self.clock.now() - self._t0

    def _go(self, event: Event, detail: str = "") -> None:
        source = self.state
        target, row = step(source, event, self._resume)
        self._enter(target, row, detail)

    def _enter(self, target: State, row: Transition, detail: str) -> None:
        source = self.state
        waiting = (State.WAITING_OBSTACLE, State.WAITING_LINK)
        if target in waiting and source not in waiting:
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
        if target in (
            State.READING,
            State.DELIVERING,
            *ENDS,
            State.WAITING_OBSTACLE,
            State.WAITING_LINK,
        ):
            self.base.stop()
        getattr(self, f"_enter_{target.name.lower()}", lambda: None)()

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
        obstacle = ir is not None and ir.obstacle
        if obstacle and (self.state, Event.OBSTACLE) in TABLE:
            seen = ir.analog_obstacle + ir.digital_obstacle
            return self._go(
                Event.OBSTACLE, "IR sensor " + ", ".join(str(i) for i, o in enumerate(seen) if o)
            )
        if self.clock.now() - self._entered > self.params.timeout_s(self.state):
            return self._go(Event.TIMEOUT, f"after {self.params.timeout_s(self.state):g} s")
        handler = getattr(self, f"_do_{self.state.name.lower()}")
        command = handler(pose, odom, obstacle)
        if command is not None and self.state not in ENDS:
            self.base.set_velocity(command.v_m_s, command.w_rad_s)

    # --- vision ----------------------------------------------------------------------------

    def _look(self, odom, period_s: float) -> CorridorView | None:
        """A camera frame now and then; its heading and offset correct the pose (the fuser
        leaves outliers out). The view when a frame was taken, else None."""
        if self.clock.now() < self._next_frame or odom is None:
            return None
        self._next_frame = self.clock.now() + period_s
        image = self.camera()
        view = corridor_view(image, self.camera_model)
        heading, offset = vision_measurements(view)
        along = math.cos(self.fuser.pose.yaw_rad)
        if abs(along) > 0.9:
            # the door edges it sees against the map's: the lateral offset by geometry,
            # preferred to the view's own (from the floor-wall lines, which a door frame or
            # low contrast can mislead); looking either way along the corridor
            by_doors = offset_from_door_edges(
                view,
                self.world,
                camera_x_m=self.fuser.pose.x_m,
                direction=1 if along > 0 else -1,
            )
            offset = by_doors or offset
        if math.cos(self.fuser.pose.yaw_rad) < 0:
            # looking back along the corridor: the view's heading is from the -x axis, its
            # offset to the camera's left, which is the map's right
            if heading is not None:
                heading = Measurement(wrap_angle(math.pi + heading.value), heading.sd)
            if offset is not None:
                offset = Measurement(-offset.value, offset.sd)
        self._measured = (heading, offset)
        if heading is not None or offset is not None:
            fix = self.fuser.correct(odom, heading, offset)  # the fuser's gate: outliers out
            if fix.heading_used and fix.offset_used:
                self._fixes += 1
        self.observer.on_view(self._now(), self.state, image, view)
        return view

    # --- legs: turn, then drive, then turn -----------------------------------------------

    def _route(self, pose: Pose, xy: tuple[float, float], final_yaw: float) -> list[_Leg]:
        """Turn towards the point, or away from it to back up when that turns less, drive
        there, turn to yaw."""
        dx, dy = xy[0] - pose.x_m, xy[1] - pose.y_m
        if math.hypot(dx, dy) <= 2 * self.params.control.position_tolerance_m:
            return [("turn", final_yaw)]
        bearing = math.atan2(dy, dx)
        backward = wrap_angle(bearing + math.pi)

        def turning(heading: float) -> float:
            return abs(wrap_angle(heading - pose.yaw_rad)) + abs(wrap_angle(final_yaw - heading))

        if turning(backward) < turning(bearing):
            bearing = backward  # less turning when backing up there
        return [("turn", bearing), ("drive", xy), ("turn", final_yaw)]

    def _follow_legs(self, pose: Pose) -> VelocityCommand | None:
        """The command of the current leg; None when every leg is done."""
        c = self.params.control
        while self._legs:
            kind, goal = self._legs[0]
            if kind == "turn":
                if not is_facing(pose.yaw_rad, goal, c):
                    return turn_command(pose.yaw_rad, goal, c)
            elif kind == "spin":  # open loop: turn at w until the given time
                w, until = goal
                if self.clock.now() < until - 1e-9:
                    return VelocityCommand(0.0, w)
            elif kind == "follow":  # the centre line, either way, to x = goal
                if not at_stop(pose, goal, c):
                    way = 1 if math.cos(pose.yaw_rad) >= 0 else -1
                    return line_follow_command(pose, c, stop_x_m=goal, direction=way)
            elif not at_target(pose, goal, c):
                return drive_to_command(pose, goal, c)
            self._legs.pop(0)
        return None

    # --- the states ------------------------------------------------------------------------

    def _do_idle(self, pose, odom, obstacle) -> VelocityCommand:
        return STOP

    def _enter_centring(self) -> None:
        self._fixes = 0
        self._looked = 0
        self._unsure = 0
        self._measured: tuple = (None, None)
        self._view: CorridorView | None = None
        self._pending = list(doors_along(self.world, self.world.home[0] - 1e-6))
        for door in self._pending:
            self._attempts[door.id] = 0

    def _do_centring(self, pose, odom, obstacle) -> VelocityCommand | None:
        if self._legs:  # moving
            command = self._follow_legs(pose)
            if command is not None:
                return command
            self._looked = 0  # arrived: stand still a frame period, then look
            self._next_frame = self.clock.now() + self.params.centring_frame_s
            return STOP
        view = self._look(odom, self.params.centring_frame_s)
        if view is None:
            return STOP
        self._looked += 1
        self._view = view
        if self._looked < self.params.look_frames:
            return STOP
        pose = self.fuser.pose
        if self._fixes and self._centred(pose, view):
            self.observer.on_centred(self._now(), pose)
            self._go(
                Event.CENTRED,
                f"y {pose.y_m * 100:+.1f} cm, yaw "
                f"{math.degrees(pose.yaw_rad):+.2f} deg (estimated)",
            )
            return None
        self._legs = self._centring_move(pose)
        self._looked = 0
        return STOP

    def _centring_move(self, pose: Pose) -> list[_Leg]:
        """The move after a look: onto the centre line ahead, or turn the heading error out."""
        c, p = self.params.control, self.params
        if not self._fixes:  # no frame measured both yet: look again, then from elsewhere
            return self._new_viewpoint(pose)
        if abs(pose.y_m) > c.centred_offset_m:
            lead = max(p.centring_lead_m, 2 * abs(pose.y_m))
            # stay near home, short of the first door: back onto the line when ahead of it
            ahead = pose.x_m + lead <= self._start.x_m + p.centring_room_m
            target = pose.x_m + lead if ahead else pose.x_m - lead
            return self._route(pose, (target, 0.0), 0.0)
        if abs(pose.yaw_rad) > math.radians(3):
            return [("turn", 0.0)]
        if abs(pose.yaw_rad) > c.centred_heading_rad / 2:
            w = -math.copysign(p.fine_turn_rad_s, pose.yaw_rad)
            return [("spin", (w, self.clock.now() + abs(pose.yaw_rad) / p.fine_turn_rad_s))]
        # the pose is centred, the last frame not: look again, then from elsewhere (a
        # view's error depends on where it is taken from)
        return self._new_viewpoint(pose)

    def _new_viewpoint(self, pose: Pose) -> list[_Leg]:
        """Nothing after a look; after two such looks, a quarter metre on along the
        corridor, facing along it (back, when that would leave centring's room)."""
        self._unsure += 1
        if self._unsure < 2:
            return []
        self._unsure = 0
        room = self._start.x_m + self.params.centring_room_m
        step = 0.25 if pose.x_m + 0.25 <= room else -0.25
        return self._route(pose, (pose.x_m + step, pose.y_m), 0.0)

    def _centred(self, pose: Pose, view: CorridorView) -> bool:
        """Centred: the fused pose, and what the frame just taken measured, within tolerance
        (odometry's heading comes in whole degrees, so the fused yaw alone may be off by
        half a degree between frames)."""
        c = self.params.control
        heading, offset = self._measured
        if not is_centred(pose, c) or heading is None or offset is None:
            return False
        # a single view is noisier than the fused pose: 1.6 times the tolerance (0.8 deg and
        # 3.2 cm by default, inside the mission's bar of 1 deg and 5 cm)
        return (
            abs(heading.value) <= 1.6 * c.centred_heading_rad
            and abs(offset.value) <= 1.6 * c.centred_offset_m
        )

    def _do_cruising(self, pose, odom, obstacle) -> VelocityCommand | None:
        if not self._pending:
            self._go(Event.NO_MORE_DOORS, "every door read")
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
        self._legs = self._route(self.fuser.pose, (rp.pose.x_m, rp.pose.y_m), rp.pose.yaw_rad)

    def _do_turning(self, pose, odom, obstacle) -> VelocityCommand | None:
        command = self._follow_legs(pose)
        if command is None:
            self._go(Event.FACING_DOOR, f"door {self._door.id}")
        return command

    def _enter_reading(self) -> None:
        self._votes = []
        self._sighting = None

    def _do_reading(self, pose, odom, obstacle) -> VelocityCommand | None:
        if self.clock.now() < self._next_frame:
            return STOP
        self._next_frame = self.clock.now() + self.params.reading_frame_s
        image = self.camera()
        if not self._votes:
            self._sighting = self._door_seen(image)
        reading = self.reader.read(image)
        self._votes.append(reading)
        self.observer.on_read(self._now(), self._door, image, reading)
        if len(self._votes) < self.params.reading_frames:
            return STOP
        return self._vote()

    def _door_seen(self, image: np.ndarray) -> DoorSighting | None:
        """The door frame straight ahead, from the first frame at a door."""
        door, pose = self._door, self.fuser.pose
        distance = abs(self.world.wall_y(door.wall) - pose.y_m)
        view = corridor_view(image, self.camera_model)
        return door_in_view(
            view,
            self.world,
            door.wall,
            camera_x_m=pose.x_m,
            distance_m=distance,
            yaw_rad=pose.yaw_rad,
            camera=self.camera_model,
        )

    def _where(self) -> str:
        """What the door frame in view said about the door, for the log."""
        s, door = self._sighting, self._door
        if s is None:
            return "; its frame not in view"
        if s.door is None:
            return f"; a frame at x {s.x_m:.2f} m, no door of the map"
        if s.door is not door:
            return f"; the frame in view is door {s.door.id}'s (x {s.x_m:.2f} m), not {door.id}'s"
        return f"; its frame seen at x {s.x_m:.2f} m (map {door.center_m:.2f})"

    def _vote(self) -> None:
        door = self._door
        people = Counter(
            r.match.person.name
            for r in self._votes
            if r.kind == ReadKind.MATCH and r.match.person is not None
        )
        kinds = Counter(r.kind for r in self._votes)
        n = len(self._votes)
        best = people.most_common(1)
        texts = [r.text for r in self._votes if r.text]
        text = Counter(texts).most_common(1)[0][0] if texts else ""
        if best and best[0][1] * 2 > n:
            person, votes = best[0]
            status = ReadKind.MATCH
        else:
            person, votes = None, 0
            status = kinds.most_common(1)[0][0] if kinds else ReadKind.NO_PLATE
            status = ReadKind.AMBIGUOUS if status == ReadKind.MATCH else status
        score = max((r.match.score for r in self._votes if r.match is not None), default=0.0)
        self._readings.append(
            ReadRecord(round(self._now(), 3), door.id, status, text, person, float(score), votes, n)
        )
        where = self._where()
        if person is None:
            self._go(
                Event.UNREADABLE,
                f"door {door.id}: "
                + ", ".join(f"{k} x{v}" for k, v in kinds.most_common())
                + where,
            )
        elif person == self.recipient:
            self._delivered_at = door.id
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
        side = 1 if k % 2 else -1
        shift = side * self.params.reapproach_step_m * ((k + 1) // 2)
        xy = (rp.pose.x_m + shift, rp.pose.y_m)
        plate = self.world.plate_corners(door).mean(axis=0)
        face = math.atan2(plate[1] - xy[1], plate[0] - xy[0])
        self._legs = self._route(self.fuser.pose, xy, face)

    def _do_reapproaching(self, pose, odom, obstacle) -> VelocityCommand | None:
        door = self._door
        if self._attempts[door.id] > self.params.max_reapproaches:
            self._go(
                Event.RETRIES_EXHAUSTED,
                f"door {door.id}: {self.params.max_reapproaches} re-approaches",
            )
            return None
        command = self._follow_legs(pose)
        if command is None:
            self._go(Event.IN_POSITION, f"door {door.id}, attempt {self._attempts[door.id]}")
        return command

    def _enter_turning_back(self) -> None:
        if self._door is not None and self._pending and self._pending[0] is self._door:
            self._pending.pop(0)
        x = self.fuser.pose.x_m if self._door is None else self._door.center_m
        self._legs = self._route(self.fuser.pose, (x, 0.0), 0.0)

    def _do_turning_back(self, pose, odom, obstacle) -> VelocityCommand | None:
        command = self._follow_legs(pose)
        if command is None:
            self._go(Event.BACK_ON_LINE, f"x {pose.x_m:.2f} m")
        return command

    def _enter_delivering(self) -> None:
        log.info("mail for %s: please take it (door %s)", self.recipient, self._door.id)

    def _do_delivering(self, pose, odom, obstacle) -> VelocityCommand | None:
        if self.mail_taken():
            self._go(Event.TAKEN, f"at door {self._door.id}")
            return None
        return STOP

    def _enter_returning(self) -> None:
        hx, _, hyaw = self.world.home
        x = self.fuser.pose.x_m
        way = math.pi if hx < x else 0.0
        self._legs = [("turn", way), ("follow", hx), ("turn", hyaw)]

    def _do_returning(self, pose, odom, obstacle) -> VelocityCommand | None:
        if self._legs and self._legs[0][0] == "follow":
            self._look(odom, self.params.cruising_frame_s)
            pose = self.fuser.pose
        command = self._follow_legs(pose)
        if command is None:
            self._go(Event.AT_HOME, f"recipient {self.recipient} on no door")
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
