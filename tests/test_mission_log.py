"""Tests of navigation.mission.records and navigation.sim.records: JSON of the records, and the
summary of trials."""

import dataclasses
import json
import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from navigation.errors import UsageError
from navigation.mission.fsm import Event, State
from navigation.mission.records import ReadRecord, TransitionRecord
from navigation.perception.plates import ReadKind
from navigation.sim.records import KeyFrame, MissionRecord, TrackPoint, summarise

Z95 = 1.959963984540054  # the standard normal's 97.5 % quantile


def record(**changes) -> MissionRecord:
    base = MissionRecord(
        recipient="Álvaro Muñoz",
        expected_door="L2",
        success=True,
        reason="delivered",
        door_id="L2",
        time_s=10.0,
        wall_time_s=2.0,
        distance_m=3.0,
        final_pose_error=None,
        centring_error=None,
        transitions=(),
        track=(),
        readings=(),
        keyframes=(),
    )
    return dataclasses.replace(base, **changes)


def wilson(successes: int, n: int) -> tuple[float, float]:
    """The Wilson score interval in closed form."""
    p = successes / n
    centre = p + Z95**2 / (2 * n)
    half = Z95 * math.sqrt(p * (1 - p) / n + Z95**2 / (4 * n**2))
    return (centre - half) / (1 + Z95**2 / n), (centre + half) / (1 + Z95**2 / n)


# --- records to JSON --------------------------------------------------------------------------


def test_transition_json_rounds_time_to_a_millisecond():
    t = TransitionRecord(1.23456, State.CRUISING, Event.AT_DOOR, State.TURNING, "a door", "L2")
    assert t.source is State.CRUISING and t.event is Event.AT_DOOR  # enums until to_json
    assert t.to_json() == {
        "t_s": 1.235,
        "source": "CRUISING",
        "event": "AT_DOOR",
        "target": "TURNING",
        "why": "a door",
        "detail": "L2",
    }


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (("CRUISING", Event.AT_DOOR, State.TURNING), r"source = 'CRUISING': give a State"),
        ((State.CRUISING, "AT_DOOR", State.TURNING), r"event = 'AT_DOOR': give an Event"),
        ((State.CRUISING, Event.AT_DOOR, Event.AT_DOOR), r"target = .*: give a State"),
    ],
)
def test_transition_record_takes_only_the_enums(args, message):
    with pytest.raises(UsageError, match=message):
        TransitionRecord(0.0, *args, "why")


def test_track_point_json_in_metres_and_degrees():
    p = TrackPoint(
        2.00049,
        State.CRUISING,
        (1.234567, -0.5, math.pi / 2),
        [1, 0, -math.pi / 4],
        (0.0, 0.0, math.radians(10.0004)),
    )
    j = p.to_json()
    assert j["t_s"] == 2.0 and j["state"] == "CRUISING"
    assert j["true"] == {"x_m": 1.2346, "y_m": -0.5, "yaw_deg": 90.0}
    assert j["odom"] == {"x_m": 1.0, "y_m": 0.0, "yaw_deg": -45.0}
    assert j["est"]["yaw_deg"] == 10.0
    assert p.odom == (1.0, 0.0, -math.pi / 4)  # a list becomes a tuple of floats
    assert all(isinstance(v, float) for v in p.odom)


@given(
    st.floats(-100, 100, allow_nan=False),
    st.floats(-100, 100, allow_nan=False),
    st.floats(-10, 10, allow_nan=False),
)
def test_track_point_json_is_within_the_rounding(x, y, yaw):
    j = TrackPoint(0.0, State.IDLE, (x, y, yaw), (x, y, yaw), (x, y, yaw)).to_json()["true"]
    assert abs(j["x_m"] - x) <= 0.5e-4 + 1e-12
    assert abs(j["y_m"] - y) <= 0.5e-4 + 1e-12
    assert abs(j["yaw_deg"] - yaw * 180 / math.pi) <= 0.5e-3 + 1e-9


def test_track_point_rejects_a_pose_of_two_numbers():
    with pytest.raises(UsageError, match="odom"):
        TrackPoint(0.0, State.IDLE, (0, 0, 0), (0, 0), (0, 0, 0))


def test_read_record_json():
    r = ReadRecord(5.0, "L2", ReadKind.MATCH, "DR. ALVARO MUNOZ", "Álvaro Muñoz", 0.912345, 3, 4)
    j = r.to_json()
    assert j["status"] == "match" and type(j["status"]) is str
    assert j["score"] == 0.9123
    assert (j["votes"], j["frames"], j["person"]) == (3, 4, "Álvaro Muñoz")


@pytest.mark.parametrize("status", ["matched", "match"])
def test_read_record_takes_only_a_read_kind(status):
    with pytest.raises(UsageError, match=rf"'{status}'.*ReadKind.*NO_PLATE"):
        ReadRecord(5.0, "L2", status, "", None, 0.0, 0, 1)


def test_read_kinds_are_the_json_strings():
    assert [k.value for k in ReadKind] == ["match", "ambiguous", "unknown", "no plate", "glare"]
    assert ReadKind.NO_PLATE == "no plate" and f"{ReadKind.GLARE}" == "glare"


def test_read_record_rejects_more_votes_than_frames():
    with pytest.raises(UsageError, match="votes = 3"):
        ReadRecord(5.0, "L2", ReadKind.MATCH, "", None, 0.0, 3, 2)


def test_keyframe_json_and_file_name():
    k = KeyFrame(4.0004, "plate read", "DR. ÁLVARO MUÑOZ", np.zeros((4, 5), np.uint8))
    assert k.file_name(3) == "keyframes/03_plate-read.png"
    assert k.to_json(3) == {
        "t_s": 4.0,
        "kind": "plate read",
        "caption": "DR. ÁLVARO MUÑOZ",
        "file": "keyframes/03_plate-read.png",
    }
    same = KeyFrame(4.0004, "plate read", "DR. ÁLVARO MUÑOZ", np.zeros((4, 5), np.uint8))
    assert k == k and k != same  # by identity: arrays do not compare to one bool


@pytest.mark.parametrize(
    ("image", "message"),
    [
        (np.zeros((4, 5), np.float32), "float32; convert it to uint8"),
        (np.zeros((4, 5, 4), np.uint8), r"\(4, 5, 4\)"),
        (np.zeros((0, 5), np.uint8), r"\(0, 5\)"),
        ([[0, 1]], "list"),
    ],
)
def test_keyframe_rejects_bad_images(image, message):
    with pytest.raises(UsageError, match=message):
        KeyFrame(0.0, "plate", "", image)


def test_keyframe_rejects_bad_corners_and_segments():
    img = np.zeros((4, 5), np.uint8)
    with pytest.raises(UsageError, match="plate_corners"):
        KeyFrame(0.0, "plate", "", img, plate_corners=((0, 0), (1, 1)))
    with pytest.raises(UsageError, match="segments"):
        KeyFrame(0.0, "plate", "", img, segments=((0, 0, 1),))


def test_mission_record_speedup_cause_and_json():
    t = TransitionRecord(0.0, State.IDLE, Event.START, State.CENTRING, "a recipient was given")
    r = record(
        success=False,
        reason="could not centre",
        door_id=None,
        time_s=30.00049,
        wall_time_s=1.5,
        final_pose_error=(0.01, -0.02, math.radians(-3)),
        centring_error=(-math.radians(2.5), 0.0312345),
        transitions=[t],
        seed=7,
        start_pose=(0.6, 0.1, math.radians(5)),
    )
    assert r.speedup == pytest.approx(20.0003267)
    assert r.failure_cause == "could not centre"
    assert r.transitions == (t,)  # a list becomes a tuple
    j = r.to_json()
    json.dumps(j, allow_nan=False)
    assert j["speedup"] == 20.0
    assert j["time_s"] == 30.0
    assert j["failure_cause"] == "could not centre" and j["success"] is False
    assert j["right_door"] is False
    assert j["final_pose_error"] == {"dx_m": 0.01, "dy_m": -0.02, "dyaw_deg": -3.0}
    assert j["centring_error"] == {"heading_deg": 2.5, "offset_m": 0.0312}  # magnitudes
    assert j["start_pose"] == {"x_m": 0.6, "y_m": 0.1, "yaw_deg": 5.0}
    assert j["transitions"] == [t.to_json()]
    assert j["track"] == [] and j["keyframes"] == []
    assert "track" not in r.to_json(compact=True) and "keyframes" not in r.to_json(compact=True)


def test_mission_record_success_has_no_failure_cause():
    assert record().failure_cause is None
    assert record().right_door


def test_no_wall_time_is_an_infinite_speedup_and_null_in_json():
    r = record(wall_time_s=0.0)
    assert r.speedup == math.inf
    assert r.to_json()["speedup"] is None


@pytest.mark.parametrize("name", ["time_s", "wall_time_s", "distance_m"])
def test_mission_record_rejects_negative_or_nan_durations(name):
    with pytest.raises(UsageError, match=name):
        record(**{name: -1.0})
    with pytest.raises(UsageError, match=name):
        record(**{name: math.nan})


def test_mission_record_rejects_malformed_errors():
    with pytest.raises(UsageError, match="final_pose_error"):
        record(final_pose_error=(0.0, 0.0))
    with pytest.raises(UsageError, match="centring_error"):
        record(centring_error=(0.0, 0.0, 0.0))


# --- summarise ------------------------------------------------------------------------------


def six_trials() -> list[MissionRecord]:
    deg = math.radians
    return [
        record(time_s=10.0, wall_time_s=2.0, centring_error=(deg(1.0), 0.01)),
        record(time_s=20.0, wall_time_s=2.0, centring_error=(deg(2.0), 0.03)),
        record(time_s=40.0, wall_time_s=5.0, centring_error=(deg(0.5), 0.02)),
        record(
            success=False,
            reason="could not centre",
            door_id=None,
            expected_door="R2",
            time_s=30.0,
            wall_time_s=3.0,
        ),
        # the recipient has no office: stopping nowhere is the right door, but not a delivery
        record(
            success=False,
            reason="recipient absent",
            door_id=None,
            expected_door=None,
            time_s=60.0,
            wall_time_s=4.0,
            centring_error=(deg(4.0), 0.05),
        ),
        record(
            success=False,
            reason="could not centre",
            door_id=None,
            expected_door="L4",
            time_s=31.0,
            wall_time_s=0.0,
        ),
    ]


def test_summarise_by_hand():
    s = summarise(six_trials())
    assert (s.trials, s.successes, s.right_doors) == (6, 3, 4)
    assert s.success_rate == 0.5
    assert s.success_ci == pytest.approx(wilson(3, 6), abs=1e-12)
    assert s.right_door_rate == pytest.approx(4 / 6)
    assert s.right_door_ci == pytest.approx(wilson(4, 6), abs=1e-12)
    assert s.time_median_s == 20.0
    assert s.time_p90_s == pytest.approx(36.0)  # 20 + 0.8 (40 - 20): position 0.9 (3 - 1)
    assert s.speedup_median == 10.0  # of 5, 8, 10, 10, 15; the infinite one left out
    assert s.centring_n == 4
    assert s.heading_max_deg == pytest.approx(4.0)
    assert s.heading_median_deg == pytest.approx(1.5)
    assert s.offset_max_cm == pytest.approx(5.0)
    assert s.offset_median_cm == pytest.approx(2.5)
    assert s.failures == {"could not centre": 2, "recipient absent": 1}
    assert s.failures_by_cause[0] == ("could not centre", 2)  # most frequent first


def test_summary_json():
    j = summarise(six_trials()).to_json()
    json.dumps(j, allow_nan=False)
    low, high = wilson(3, 6)
    assert j["success_ci95"] == [round(low, 4), round(high, 4)]
    assert j["time_p90_s"] == 36.0
    assert j["offset_median_cm"] == 2.5
    assert j["heading_max_deg"] == 4.0
    assert j["failures"] == {"could not centre": 2, "recipient absent": 1}


def test_summarise_all_delivered_and_none_delivered():
    good = summarise([record(), record(time_s=12.0)])
    assert good.success_ci[1] == 1.0 and good.success_ci[0] == pytest.approx(wilson(2, 2)[0])
    assert good.failures == {}
    assert good.centring_n == 0 and good.heading_max_deg is None
    bad = summarise([record(success=False, reason="could not get home", door_id=None)])
    assert bad.success_ci[0] == 0.0
    assert bad.time_median_s is None and bad.time_p90_s is None
    assert bad.to_json()["time_median_s"] is None


def test_summarise_one_delivery_p90_is_its_time():
    s = summarise([record(time_s=17.5)])
    assert s.time_median_s == s.time_p90_s == 17.5


def test_summarise_nothing_is_an_error():
    with pytest.raises(UsageError, match="no trials"):
        summarise([])
