"""A simulated delivery: the simulated board on a real pty, the production driver, the
rendered camera and the mission, in virtual time (the same on every run) or live.

    record = run_delivery(make_scenario(default_world(), seed=3))   # a MissionRecord
"""

import contextlib
import itertools
import logging
import math
import time
from collections.abc import Callable
from dataclasses import replace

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
from navigation.geometry import Pose, compose
from navigation.mission.fsm import State
from navigation.mission.params import MissionParams
from navigation.mission.records import TransitionRecord
from navigation.mission.runner import Mission, MissionObserver
from navigation.perception.plates import PlateReader, Reading, directory_from_world
from navigation.sim.records import KeyFrame, MissionRecord, TrackPoint
from navigation.sim.render import Renderer
from navigation.sim.scenario import Scenario
from navigation.world import Door
from vision.positioning.corridor import CorridorView

__all__ = ["run_delivery"]

log = logging.getLogger(__name__)


class _Camera:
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


def _ir_source(scenario: Scenario, clock: Clock, t0: list[float]) -> Callable:
    """The IR sensors: an obstacle within range ahead (+-25 deg) reads high."""
    ob = scenario.obstacle

    def read(pose: Pose2D) -> IrReading:
        if ob is None:
            return IrReading()
        t = clock.now() - t0[0]
        dx, dy = ob.x_m - pose.x_m, ob.y_m - pose.y_m
        bearing = math.remainder(math.atan2(dy, dx) - pose.yaw_rad, math.tau)
        ahead = math.hypot(dx, dy) <= ob.range_m and abs(bearing) <= math.radians(25)
        if ob.from_s <= t < ob.until_s and ahead:
            return IrReading((200, 2600, 200), (0, 0))
        return IrReading()

    return read


class _Recorder(MissionObserver):
    """Keeps the track (true, odometry, estimate), key frames and progress lines; silences the
    board during the scenario's link outage, cancels or stops the mission when it says."""

    def __init__(
        self,
        board: SimulatedBoard,
        start: Pose,
        progress: Callable[[str], None] | None,
        outage: tuple[float, float] | None = None,
    ) -> None:
        self.board = board
        self.outage = outage
        self.mission: Mission | None = None
        self.cancel_at_s: float | None = None
        self.estop_at_s: float | None = None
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

    def on_transition(self, record: TransitionRecord) -> None:
        p = self.board.true_pose()
        detail = f" ({record.detail})" if record.detail else ""
        where = f"true x {p.x_m:.2f} y {p.y_m:+.2f} yaw {math.degrees(p.yaw_rad):+.1f}"
        self._say(
            f"{record.t_s:7.1f} s  {record.source.name} -> {record.target.name}: {record.why}"
            f"{detail}  [{where}]"
        )

    def on_tick(self, t_s: float, state: State, estimate: Pose, odom: Pose) -> None:
        if self.outage is not None:  # the board falls silent for a while
            start, length = self.outage
            self.board.set_faults(Faults(silent=start <= t_s < start + length))
        if self.cancel_at_s is not None and t_s >= self.cancel_at_s:
            self.cancel_at_s = None
            self.mission.cancel()
        if self.estop_at_s is not None and t_s >= self.estop_at_s:
            self.estop_at_s = None
            self.mission.emergency_stop()
        p = self.board.true_pose()
        o = compose(self.start, odom)
        self.track.append(
            TrackPoint(
                t_s,
                state,
                (p.x_m, p.y_m, p.yaw_rad),
                (o.x_m, o.y_m, o.yaw_rad),
                (estimate.x_m, estimate.y_m, estimate.yaw_rad),
            )
        )

    def on_view(self, t_s: float, state: State, image: np.ndarray, view: CorridorView) -> None:
        self._views += 1
        self._last_view = (t_s, image, view)
        if state == State.CENTRING and self._views == 1:
            self._keep(t_s, "centring", "first view: " + _describe(view), image, view)

    def on_centred(self, t_s: float, estimate: Pose) -> None:
        p = self.board.true_pose()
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

    def _keep(self, t_s, kind, caption, image, view: CorridorView) -> None:
        segs = tuple((e.segment.x0, e.segment.y0, e.segment.x1, e.segment.y1) for e in view.edges)
        segs += tuple((c.x0, c.y0, c.x1, c.y1) for c in view.corridor_lines)
        self.keyframes.append(KeyFrame(t_s, kind, caption, image, segments=segs))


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

    Returns:
        The mission's record, with the true pose and time of every tick.
    """
    clock: Clock = Clock() if realtime else VirtualClock()
    sim_cfg = replace(board_config, seed=scenario.seed)
    t0 = [0.0]
    start = scenario.start_pose
    wall0 = time.perf_counter()
    own_reader = reader is None
    reader = reader or PlateReader(directory_from_world(scenario.world), engine)
    try:
        with contextlib.ExitStack() as stack:
            if isinstance(clock, VirtualClock):
                stack.enter_context(clock)
            stack.enter_context(clock.participant())
            board = SimulatedBoard(
                sim_cfg, _ir_source(scenario, clock, t0), Pose2D(*scenario.start_pose), clock=clock
            )
            stack.enter_context(board)
            base = stack.enter_context(MBase.open(board.port, base_config, clock=clock))
            t0[0] = clock.now()
            recorder = _Recorder(board, start, progress, scenario.link_outage)
            recorder.cancel_at_s, recorder.estop_at_s = scenario.cancel_at_s, scenario.estop_at_s
            taken = _Taker(scenario, clock)
            camera = _Camera(scenario, board)
            mission = Mission(
                scenario.world,
                scenario.recipient,
                base,
                camera,
                reader,
                clock,
                params,
                taken,
                recorder,
                start_pose=scenario.start_pose,
            )
            recorder.mission = mission
            outcome = mission.run()
            end = board.true_pose()
            est = mission.fuser.pose
            sim_time = clock.now() - t0[0]
    finally:
        if own_reader:
            reader.close()
    track = tuple(recorder.track)
    distance = float(
        sum(
            math.hypot(b.true[0] - a.true[0], b.true[1] - a.true[1])
            for a, b in itertools.pairwise(track)
        )
    )
    error = (
        est.x_m - end.x_m,
        est.y_m - end.y_m,
        math.remainder(est.yaw_rad - end.yaw_rad, math.tau),
    )
    return MissionRecord(
        recipient=scenario.recipient,
        expected_door=scenario.expected_door,
        success=outcome.success,
        reason=outcome.reason,
        door_id=outcome.door_id,
        time_s=sim_time,
        wall_time_s=time.perf_counter() - wall0,
        distance_m=distance,
        final_pose_error=error,
        centring_error=recorder.centring_error,
        transitions=outcome.transitions,
        track=track,
        readings=outcome.readings,
        keyframes=tuple(recorder.keyframes),
        seed=scenario.seed,
        start_pose=scenario.start_pose,
    )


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
