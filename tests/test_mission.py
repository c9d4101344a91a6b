"""The mission in closed loop: simulated deliveries through the real driver over a pty, the
rendered camera and the plate reader, in virtual time; and every failure path."""

import math
import weakref
from dataclasses import replace
from types import SimpleNamespace

import numpy as np
import pytest
from collector import collector_off

import navigation.mission.runner as runner
import navigation.sim.delivery as delivery_module
from navigation.errors import ConfigError, InvalidTransition
from navigation.geometry import Pose
from navigation.mission.centring import Centring
from navigation.mission.fsm import ACTIVE, TABLE, Event, State
from navigation.mission.legs import Drive, Turn
from navigation.mission.looking import Look
from navigation.mission.params import MissionParams
from navigation.mission.reading import PlateReading
from navigation.perception.doors import DoorSighting
from navigation.perception.measurement import Measurement
from navigation.perception.plates import PlateReader, Reading, ReadKind, directory_from_world
from navigation.sim.delivery import run_delivery
from navigation.sim.render import RenderOptions
from navigation.sim.scenario import Obstacle, Scenario, make_scenario
from navigation.world import Person, default_world
from vision.directory import Match, MatchKind, Occupant
from vision.positioning.corridor import Estimate

WORLD = default_world()
FIRST = "Álvaro Muñoz"  # door L2, the first one the robot reads


def _path(record) -> list[tuple[State, State]]:
    return [(t.source, t.target) for t in record.transitions]


def _check_rows(record) -> None:
    """Every logged transition is a row of the table (resumes aside), in time order."""
    times = [t.t_s for t in record.transitions]
    assert times == sorted(times)
    for t in record.transitions:
        row = TABLE[(t.source, t.event)]
        assert row.why == t.why
        assert row.target == "resume" or row.target is t.target


def _scenario(**kw) -> Scenario:
    base = Scenario(WORLD, FIRST, (0.6, 0.2, math.radians(8)), RenderOptions(), seed=5)
    return replace(base, **kw)


@pytest.fixture(scope="module")
def delivery():
    return run_delivery(_scenario())


def test_a_delivery_to_the_first_door_ends_at_it(delivery):
    r = delivery
    assert r.success and r.door_id == "L2" == r.expected_door
    assert _path(r) == [
        (State.IDLE, State.CENTRING),
        (State.CENTRING, State.CRUISING),
        (State.CRUISING, State.TURNING),
        (State.TURNING, State.READING),
        (State.READING, State.DELIVERING),
        (State.DELIVERING, State.DONE),
    ]
    _check_rows(r)
    assert r.readings[0].person == FIRST and r.readings[0].votes == 3
    # the door was known from the map and odometry, and its frame in view said the same
    read = next(t for t in r.transitions if t.source is State.READING)
    assert "its frame seen at x 2.0" in read.detail or "its frame seen at x 1.9" in read.detail


def test_after_centring_the_true_pose_meets_the_bar(delivery):
    heading, offset = delivery.centring_error
    assert heading <= math.radians(1.0)
    assert offset <= 0.05


def test_the_robot_stopped_facing_the_plate_at_the_reading_distance(delivery):
    x, y, yaw = delivery.track[-1].true
    assert x == pytest.approx(2.0, abs=0.05)  # the door's x
    assert yaw == pytest.approx(math.pi / 2, abs=math.radians(3))  # facing the left wall
    # 1.5 m from the plate on the wall at y = 1.25
    assert 1.25 - y == pytest.approx(1.5, abs=0.05)


def test_the_same_scenario_repeats_exactly(delivery):
    again = run_delivery(_scenario())
    assert [t.true for t in again.track] == [t.true for t in delivery.track]
    assert again.transitions == delivery.transitions
    assert again.readings == delivery.readings


def test_a_recipient_on_no_door_is_reported_and_the_robot_returns_home():
    people = (*WORLD.people, Person("Joaquín Ordóñez", "Dr.", "9.99"))
    world = replace(WORLD, people=people)
    with PlateReader(directory_from_world(world)) as reader:
        r = run_delivery(_scenario(world=world, recipient="Joaquín Ordóñez"), reader=reader)
    assert not r.success and r.door_id is None and r.expected_door is None
    assert r.reason == "back home without delivering"
    assert [x.door_id for x in r.readings] == ["L2", "R2", "L4", "R4"]
    assert all(x.status is ReadKind.MATCH and x.person != "Joaquín Ordóñez" for x in r.readings)
    assert (State.CRUISING, State.RETURNING) in _path(r) and _path(r)[-1] == (
        State.RETURNING,
        State.FAILED,
    )
    # home within 20 cm: looking back towards home, the camera sees no door edges ahead, so
    # the way back runs on odometry
    x, y, _ = r.track[-1].true
    assert math.hypot(x - 0.6, y) < 0.2
    _check_rows(r)


def test_glare_on_the_plate_makes_the_robot_move_and_read_again():
    r = run_delivery(_scenario(glare_door="L2"))
    assert r.success and r.door_id == "L2"
    assert [x.status for x in r.readings] == [ReadKind.GLARE, ReadKind.MATCH]
    assert (State.READING, State.REAPPROACHING) in _path(r)
    assert (State.REAPPROACHING, State.READING) in _path(r)
    _check_rows(r)


def test_a_plate_that_stays_unreadable_is_given_up_after_the_retries():
    # the highlight is seen from everywhere: every re-approach fails
    params = MissionParams(max_reapproaches=1)
    two = replace(WORLD, doors=tuple(d for d in WORLD.doors if d.id in ("L2", "R2", "EXIT")))
    r = run_delivery(
        _scenario(world=two, glare_door="L2", glare_reach_m=9.0, recipient="María Núñez"),
        params=params,
    )
    assert r.success and r.door_id == "R2"
    assert [x.status for x in r.readings][:2] == [ReadKind.GLARE, ReadKind.GLARE]
    assert (State.REAPPROACHING, State.TURNING_BACK) in _path(r)
    assert any(t.event is Event.RETRIES_EXHAUSTED for t in r.transitions)


def test_an_ambiguous_reading_is_not_taken_for_the_recipient():
    # two occupants whose names differ only in an accent: the plate cannot tell them apart
    people = (Person("Ana Peña", "Dr.", "2.01"), Person("Ana Pena", "Dr.", "2.02"))
    doors = []
    for d in WORLD.doors:
        if d.id == "L2":
            d = replace(d, plate=replace(d.plate, text="DR. ANA PEÑA"))
        if d.id in ("L2", "EXIT"):
            doors.append(d)
    world = replace(WORLD, doors=tuple(doors), people=people)
    with PlateReader(directory_from_world(world)) as reader:
        r = run_delivery(
            _scenario(world=world, recipient="Ana Peña"),
            params=MissionParams(max_reapproaches=1),
            reader=reader,
        )
    assert not r.success
    assert {x.status for x in r.readings} == {ReadKind.AMBIGUOUS}
    assert any(t.event is Event.UNREADABLE for t in r.transitions)
    assert _path(r)[-1] == (State.RETURNING, State.FAILED)


def test_virtual_time_runs_faster_than_real_time(delivery):
    # the bar (5x on one core) is measured by bench/mission.py; here only that it is faster
    assert delivery.time_s > delivery.wall_time_s


def test_an_obstacle_stops_the_robot_until_it_is_gone():
    ob = Obstacle(1.1, 0.0, from_s=0.0, until_s=6.0)
    r = run_delivery(_scenario(obstacle=ob))
    assert r.success
    waits = [t for t in r.transitions if t.target is State.WAITING_OBSTACLE]
    assert waits, _path(r)
    resumed = next(t for t in r.transitions if t.source is State.WAITING_OBSTACLE)
    assert resumed.event == Event.CLEARED and resumed.target == waits[0].source
    assert resumed.t_s >= 6.0 + 1.0 - 0.11  # gone at 6 s, then clear for 1 s


def test_an_obstacle_that_stays_fails_the_mission_with_the_base_stopped():
    params = MissionParams(timeouts_s=((State.WAITING_OBSTACLE, 3.0),))
    r = run_delivery(_scenario(obstacle=Obstacle(1.1, 0.0)), params=params)
    assert not r.success and r.reason == "the obstacle stayed"
    assert r.track[-1].true == pytest.approx(r.track[-5].true, abs=1e-3)  # stopped


def test_when_the_link_is_lost_the_mission_waits_and_goes_on():
    r = run_delivery(_scenario(link_outage=(4.0, 1.5)))
    assert r.success and r.door_id == "L2"
    assert any(t.target is State.WAITING_LINK for t in r.transitions)
    back = next(t for t in r.transitions if t.source is State.WAITING_LINK)
    assert back.event == Event.LINK_BACK


def test_a_link_that_stays_down_fails_the_mission():
    params = MissionParams(timeouts_s=((State.WAITING_LINK, 2.0),))
    r = run_delivery(_scenario(link_outage=(3.0, 100.0)), params=params)
    assert not r.success and r.reason == "the base stayed silent"


def test_cancel_ends_the_mission_and_stops_the_base():
    r = run_delivery(_scenario(cancel_at_s=4.0))
    assert _path(r)[-1][1] == State.CANCELLED and r.transitions[-1].event == Event.CANCEL
    assert r.transitions[-1].t_s == pytest.approx(4.0, abs=0.11)
    assert not r.success


def test_emergency_stop_ends_the_mission_and_stops_the_base():
    r = run_delivery(_scenario(estop_at_s=12.0))
    last = r.transitions[-1]
    assert last.event is Event.ESTOP and last.target is State.CANCELLED
    assert last.t_s == pytest.approx(12.0, abs=0.11)
    assert not r.success


def test_nobody_taking_the_mail_still_delivers_at_the_right_door():
    params = MissionParams(timeouts_s=((State.DELIVERING, 2.0),))
    r = run_delivery(_scenario(present=False), params=params)
    assert r.success and r.door_id == "L2"
    assert r.reason == "delivered at the right door; nobody confirmed"


def test_randomised_scenarios_repeat_by_seed_and_differ_between_seeds():
    a, b, c = make_scenario(WORLD, 4), make_scenario(WORLD, 4), make_scenario(WORLD, 5)
    assert a == b and a != c
    _, hy, hyaw = WORLD.home
    for s in (make_scenario(WORLD, k) for k in range(30)):
        assert abs(s.start_pose[1] - hy) <= 0.4
        assert abs(s.start_pose[2] - hyaw) <= math.radians(15)
        assert s.recipient in {p.name for p in s.world.people}
        assert s.expected_door is not None


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("tick_s", 0.0),
        ("cruising_frame_s", -1.0),
        ("reading_distance_m", math.nan),
        ("look_frames", 0),
        ("reading_frames", 1.5),
        ("max_reapproaches", -1),
        ("centring_lead_m", 0.0),
        ("fine_turn_rad_s", -0.1),
        ("obstacle_clear_s", math.inf),
    ],
)
def test_bad_mission_parameters_name_themselves(field, value):
    with pytest.raises(ConfigError, match=field):
        MissionParams(**{field: value})


def test_a_bad_seed_is_a_usage_error():
    from navigation.errors import UsageError

    with pytest.raises(UsageError, match="seed"):
        make_scenario(WORLD, -1)


def test_in_real_time_the_same_mission_runs_on_the_real_clock():
    # cancelled after 1.5 s: the real clock's waits and the driver in real time
    r = run_delivery(_scenario(cancel_at_s=1.5), realtime=True)
    assert r.transitions[-1].event == Event.CANCEL
    assert 1.4 <= r.time_s < 5.0
    assert r.wall_time_s >= 1.4  # it took real time


def test_a_finished_delivery_is_freed_without_the_cycle_collector(monkeypatch):
    # the mission, its camera's renderer (the big arrays), the reader, driver and board go
    # as soon as run_delivery returns, by reference counts alone: no cycle waits for a full
    # collection (which a long run of deliveries may never reach)
    kept: list[weakref.ref] = []

    class Watched(runner.Mission):
        def __init__(self, *args, **kwargs) -> None:
            super().__init__(*args, **kwargs)
            parts = (self, self.camera.renderer, self.camera.board, self.base, self.reader)
            kept.extend(weakref.ref(p) for p in parts)

    monkeypatch.setattr(delivery_module, "Mission", Watched)
    with collector_off():
        record = run_delivery(_scenario())
        alive = [type(r()).__name__ for r in kept if r() is not None]
    assert record.success and len(kept) == 5
    assert alive == []


def test_a_mission_alone_is_no_reference_cycle():
    mission = runner.Mission(WORLD, FIRST, None, lambda: None, None, _StillClock())
    gone = weakref.ref(mission)
    with collector_off():
        del mission
        alive = gone() is not None
    assert not alive


class _StillClock:
    """A clock that moves only when told (the vision path reads it, nothing waits on it)."""

    def __init__(self) -> None:
        self.t_s = 0.0

    def now(self) -> float:
        return self.t_s


def test_vision_wins_the_pose_back_from_odometry_that_drifted_10_cm(monkeypatch):
    # the mission's vision path (frame, measurements, the fuser's gate) with a camera whose
    # view measures the truth, y = 0: converged on it, then the odometry jumps 10 cm left
    truth = SimpleNamespace(heading_deg=Estimate(0.0, 0.3), offset_m=Estimate(0.0, 0.01), edges=())
    monkeypatch.setattr(runner, "corridor_view", lambda image, model: truth)
    clock = _StillClock()
    mission = runner.Mission(WORLD, FIRST, None, lambda: np.zeros((4, 4), np.uint8), None, clock)

    def frame(odom: Pose) -> float:
        clock.t_s += 1.0
        mission.fuser.predict(odom)
        mission._look(odom, 0.5)
        return mission.fuser.pose.y_m

    for _ in range(10):
        frame(Pose(0.0, 0.0, 0.0))
    assert abs(mission.fuser.pose.y_m) < 0.005
    drifted = Pose(0.0, 0.10, 0.0)
    assert mission.fuser.predict(drifted).y_m == pytest.approx(0.10, abs=0.005)
    ys = [frame(drifted) for _ in range(6)]
    # three frames are outliers to the tight estimate; the fourth is believed
    assert all(y == pytest.approx(0.10, abs=0.005) for y in ys[:3]), ys
    assert all(abs(y) < 0.01 for y in ys[3:]), ys


# --- the handler table, centring's decisions, the vote at a door ---------------------------


def test_every_active_state_has_handlers_checked_at_construction():
    clock = _StillClock()
    mission = runner.Mission(WORLD, FIRST, None, lambda: None, None, clock)
    assert set(mission._state_handlers()) == ACTIVE

    class Forgetful(runner.Mission):
        def _state_handlers(self):
            handlers = super()._state_handlers()
            del handlers[State.REAPPROACHING]
            handlers[State.DONE] = (None, lambda mission, pose, odom, obstacle: None)
            return handlers

    with pytest.raises(InvalidTransition, match=r"no handlers for REAPPROACHING; .*DONE"):
        Forgetful(WORLD, FIRST, None, lambda: None, None, clock)


def _look(heading_deg: float | None, offset_m: float | None, used: bool = True) -> Look:
    def m(value, sd):
        return None if value is None else Measurement(value, sd)

    h = None if heading_deg is None else math.radians(heading_deg)
    return Look(None, m(h, 0.005), m(offset_m, 0.01), used, used)


def test_centring_is_centred_only_with_a_fix_and_both_the_pose_and_the_frame_in_tolerance():
    p = MissionParams()
    c = Centring(p, 0.6)
    on_line = Pose(0.8, 0.0, 0.0)
    assert not c.saw(_look(0.0, 0.0)) and c.saw(_look(0.0, 0.0))  # look_frames = 2
    assert c.fixes == 2 and c.centred(on_line)
    assert not c.centred(Pose(0.8, 0.03, 0.0))  # the pose off by 3 cm
    c.saw(_look(0.0, 0.04))  # the frame off by 4 cm: over 1.6 x 2 cm
    assert not c.centred(on_line)
    c.saw(_look(0.7, 0.03))  # 0.7 deg and 3 cm: within 1.6 x the tolerances
    assert c.centred(on_line)
    unused = Centring(p, 0.6)
    unused.saw(_look(0.0, 0.0, used=False))  # measured, but not used by the fusion
    assert unused.fixes == 0 and not unused.centred(on_line)


def test_centring_moves_by_what_is_wrong():
    p = MissionParams()
    c = Centring(p, 0.6, fixes=1)
    # off the line: onto it at least twice the offset ahead, facing along the corridor
    legs = c.move(Pose(0.6, 0.3, 0.0), now_s=10.0)
    assert isinstance(legs[1], Drive) and legs[1] == Drive(0.6 + 0.6, 0.0)
    assert legs[-1] == Turn(0.0)
    # ... or back, when ahead would leave centring's room (1 m from the start)
    assert c.move(Pose(1.3, 0.1, 0.0), now_s=10.0)[1] == Drive(1.3 - 0.5, 0.0)
    # a heading error: turned out closed loop above 3 deg, spun open loop below
    assert c.move(Pose(0.6, 0.0, math.radians(5)), now_s=10.0) == [Turn(0.0)]
    (spin,) = c.move(Pose(0.6, 0.0, math.radians(2)), now_s=10.0)
    assert spin.w_rad_s == -p.fine_turn_rad_s
    assert spin.until_s == pytest.approx(10.0 + 2.0)  # 2 deg at 1 deg/s
    # centred pose, frame not: look again, then a quarter metre on
    assert c.move(Pose(0.6, 0.0, 0.0), now_s=10.0) == []
    assert c.move(Pose(0.6, 0.0, 0.0), now_s=10.0)[1] == Drive(0.85, 0.0)
    assert c.looked == 0


def _read(kind: ReadKind, person: str | None = None, text: str = "", score: float = 0.0):
    match = None
    if kind in (ReadKind.MATCH, ReadKind.AMBIGUOUS, ReadKind.UNKNOWN):
        occupant = None if person is None else Occupant(person, "Dr.", "2.01")
        match = Match(MatchKind(kind.value), occupant, None, score, (), text)
    found, glare = kind is not ReadKind.NO_PLATE, kind is ReadKind.GLARE
    return Reading(found, None, glare, None, None, text, match, "test", 0.0)


def test_the_vote_wants_a_majority():
    a, b = "Ana Peña", "Iñigo Castaño"
    reads = PlateReading([_read(ReadKind.MATCH, a, "ANA", 0.9), _read(ReadKind.GLARE)])
    reads.reads.append(_read(ReadKind.MATCH, a, "ANA", 0.95))
    v = reads.verdict()
    assert (v.status, v.person, v.votes, v.frames, v.text, v.score) == (
        ReadKind.MATCH,
        a,
        2,
        3,
        "ANA",
        0.95,
    )
    split = PlateReading([_read(ReadKind.MATCH, a), _read(ReadKind.MATCH, b)]).verdict()
    assert (split.status, split.person, split.votes) == (ReadKind.AMBIGUOUS, None, 0)
    glare = PlateReading([_read(ReadKind.GLARE), _read(ReadKind.GLARE), _read(ReadKind.NO_PLATE)])
    v = glare.verdict()
    assert v.status is ReadKind.GLARE and v.kinds == ((ReadKind.GLARE, 2), (ReadKind.NO_PLATE, 1))
    assert v.record(5.0, "L2").to_json()["status"] == "glare"


def test_the_log_says_which_door_frame_was_in_view():
    l2, r2 = WORLD.door("L2"), WORLD.door("R2")
    assert PlateReading().where(l2) == "; its frame not in view"
    seen = PlateReading(sighting=DoorSighting(2.01, 1.0, l2))
    assert seen.where(l2) == "; its frame seen at x 2.01 m (map 2.00)"
    assert "door L2's (x 2.01 m), not R2's" in seen.where(r2)
    assert "no door of the map" in PlateReading(sighting=DoorSighting(3.0, 1.0, None)).where(l2)
