"""Tests of navigation.report: the run folder, the trials folder and the markdown helper."""

import dataclasses
import json
import math

import cv2
import matplotlib.pyplot as plt
import numpy as np
import pytest

from navigation.errors import DatasetWriteError, UsageError
from navigation.io import MARKER
from navigation.mission.fsm import Event, State
from navigation.mission.records import ReadRecord, TransitionRecord
from navigation.perception.plates import ReadKind
from navigation.report.markdown import num, pct, table
from navigation.report.mission import annotate_keyframe, write_run
from navigation.report.trials import write_trials
from navigation.sim.records import KeyFrame, MissionRecord, TrackPoint, summarise
from navigation.world import default_world

GREY = 128
PLATE = ((200.0, 200.0), (440.0, 200.0), (440.0, 280.0), (200.0, 280.0))
SEGMENT = (50.0, 400.0, 250.0, 400.0)

STEPS = [  # t_s, source, event, target
    (0.0, State.IDLE, Event.START, State.CENTRING),
    (3.0, State.CENTRING, Event.CENTRED, State.CRUISING),
    (6.0, State.CRUISING, Event.AT_DOOR, State.TURNING),
    (8.0, State.TURNING, Event.FACING_DOOR, State.READING),
    (9.5, State.READING, Event.RIGHT_NAME, State.DELIVERING),
    (15.0, State.DELIVERING, Event.TAKEN, State.DONE),
]


def grey_frame(kind: str, caption: str = "", **kw) -> KeyFrame:
    return KeyFrame(1.0, kind, caption, np.full((480, 640), GREY, np.uint8), **kw)


def mission() -> MissionRecord:
    transitions = tuple(
        TransitionRecord(t, s, e, g, f"why {i}") for i, (t, s, e, g) in enumerate(STEPS)
    )
    track = []
    for i in range(61):
        t = 0.25 * i
        state = [g for when, _, _, g in STEPS if when <= t][-1]
        x = 0.6 + 0.14 * min(t, 10.0)
        track.append(
            TrackPoint(t, state, (x, 0.0, 0.0), (1.02 * x, 0.01 * t, 0.01), (x + 0.01, -0.01, 0.0))
        )
    return MissionRecord(
        recipient="Álvaro Muñoz",
        expected_door="L2",
        success=True,
        reason="delivered",
        door_id="L2",
        time_s=15.0,
        wall_time_s=1.5,
        distance_m=1.4,
        final_pose_error=(0.01, -0.01, 0.005),
        centring_error=(math.radians(0.8), 0.02),
        transitions=transitions,
        track=tuple(track),
        readings=(
            ReadRecord(9.5, "L2", ReadKind.MATCH, "DR. ALVARO MUNOZ", "Álvaro Muñoz", 0.95, 3, 3),
        ),
        keyframes=(
            grey_frame("centring", "centred", segments=(SEGMENT,)),
            grey_frame("plate", "DR. ÁLVARO MUÑOZ", plate_corners=PLATE, text="read: DR ALVARO"),
        ),
        seed=5,
    )


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    out = tmp_path_factory.mktemp("run") / "mission"  # not there yet: write_run creates it
    rec = mission()
    return rec, out, write_run(rec, default_world(), out)


def empty(rec: MissionRecord, **changes) -> MissionRecord:
    return dataclasses.replace(rec, **changes)


# --- write_run ------------------------------------------------------------------------------


def test_write_run_writes_every_file(run):
    _, out, paths = run
    expected = {
        "summary.json",
        "trajectory.png",
        "timeline.png",
        "keyframes/00_centring.png",
        "keyframes/01_plate.png",
    }
    assert {p.relative_to(out).as_posix() for p in paths.values()} == expected
    on_disk = {p.relative_to(out).as_posix() for p in out.rglob("*") if p.is_file()}
    assert on_disk == {*expected, MARKER}
    assert set(paths) == {
        "summary",
        "trajectory",
        "timeline",
        "keyframes/00_centring.png",
        "keyframes/01_plate.png",
    }


def test_summary_json_has_the_transitions_in_order_and_the_key_frame_files(run):
    _, out, paths = run
    j = json.loads(paths["summary"].read_text(encoding="utf-8"))
    assert j["recipient"] == "Álvaro Muñoz"
    assert [(t["t_s"], t["source"], t["event"], t["target"]) for t in j["transitions"]] == [
        (t, s.name, e.name, g.name) for t, s, e, g in STEPS
    ]
    assert [t["why"] for t in j["transitions"]] == [f"why {i}" for i in range(len(STEPS))]
    assert [k["file"] for k in j["keyframes"]] == [
        "keyframes/00_centring.png",
        "keyframes/01_plate.png",
    ]
    assert all((out / k["file"]).is_file() for k in j["keyframes"])
    assert len(j["track"]) == 61 and j["track"][-1]["true"]["x_m"] == 2.0
    assert j["centring_error"]["heading_deg"] == 0.8
    assert j["speedup"] == 10.0
    assert j["readings"][0]["status"] == "match"


def test_figures_are_images_of_a_sensible_size(run):
    _, _, paths = run
    for key in ("trajectory", "timeline"):
        image = cv2.imread(str(paths[key]))
        assert image is not None, key
        h, w = image.shape[:2]
        assert 600 <= w <= 2500 and 300 <= h <= 2000, (key, image.shape)
        assert image.std() > 10  # drawn on, not blank


def test_key_frame_files_are_the_annotated_images(run):
    rec, _, paths = run
    for i, frame in enumerate(rec.keyframes):
        image = cv2.imread(str(paths[frame.file_name(i)]))
        assert image.shape == (480, 640, 3)
        assert np.array_equal(image, annotate_keyframe(frame))  # PNG is lossless


def test_a_record_with_no_key_frames_track_or_transitions_still_writes(tmp_path):
    rec = empty(
        mission(),
        keyframes=(),
        track=(),
        transitions=(),
        readings=(),
        door_id=None,
        success=False,
        reason="could not centre",
        centring_error=None,
        final_pose_error=None,
    )
    paths = write_run(rec, default_world(), tmp_path / "bare")
    assert set(paths) == {"summary", "trajectory", "timeline"}
    assert not (tmp_path / "bare" / "keyframes").exists()
    for key in ("trajectory", "timeline"):
        assert cv2.imread(str(paths[key])) is not None
    j = json.loads(paths["summary"].read_text(encoding="utf-8"))
    assert j["track"] == [] and j["keyframes"] == [] and j["transitions"] == []
    assert j["failure_cause"] == "could not centre"


def test_a_track_without_transitions_gives_a_timeline_and_nothing_is_printed(tmp_path, capsys):
    rec = empty(mission(), transitions=())
    paths = write_run(rec, default_world(), tmp_path)
    assert cv2.imread(str(paths["timeline"])) is not None
    assert plt.get_fignums() == []  # every figure closed
    assert capsys.readouterr() == ("", "")


def test_write_run_into_a_file_is_a_clear_error(tmp_path):
    blocker = tmp_path / "taken"
    blocker.write_text("x")
    with pytest.raises(DatasetWriteError, match="taken: is a file") as info:
        write_run(mission(), default_world(), blocker)
    assert isinstance(info.value, OSError)
    with pytest.raises(DatasetWriteError, match="cannot create the folder"):
        write_run(mission(), default_world(), blocker / "below")


# --- annotate_keyframe ----------------------------------------------------------------------


def test_annotation_draws_the_plate_polygon_and_the_segments():
    out = annotate_keyframe(grey_frame("plate", plate_corners=PLATE, segments=(SEGMENT,)))
    assert out.shape == (480, 640, 3) and out.dtype == np.uint8
    b, g, r = (int(v) for v in out[200, 320])  # middle of the plate's top edge
    assert r > 200 and b < 80 and g < 80
    b, g, r = (int(v) for v in out[240, 200])  # middle of its left edge
    assert r > 200 and b < 80
    b, g, r = (int(v) for v in out[400, 150])  # on the segment
    assert g > 150 and r < 80 and b < 80
    assert (out[240, 320] == GREY).all()  # inside the plate: untouched
    assert (out[450, 600] == GREY).all()  # far from everything: untouched
    assert (out[:40, :300] == GREY).all()  # no caption: nothing written


def test_annotation_writes_the_caption_and_text():
    plain = annotate_keyframe(grey_frame("plate"))
    written = annotate_keyframe(grey_frame("plate", "DR. ÁLVARO MUÑOZ", text="read: DR ALVARO"))
    changed = np.any(plain != written, axis=2)
    rows = np.flatnonzero(changed.any(axis=1))
    assert rows.size and rows.min() < 20 and rows.max() < 120  # two lines, at the top
    assert changed[:120, :320].mean() > 0.1
    assert not changed[200:].any()


def test_accents_are_drawn_not_replaced_by_question_marks():
    # cv2.putText draws each byte of a non-ASCII character as "?"
    def caption(text):
        return annotate_keyframe(grey_frame("plate", text))[:60]

    accented = caption("ÑÁÑ")
    assert not np.array_equal(accented, caption("???"))
    assert not np.array_equal(accented, caption("??????"))
    assert not np.array_equal(accented, caption("NAN"))


def test_grey_and_small_images():
    small = KeyFrame(
        0.0,
        "plate",
        "",
        np.full((60, 150), GREY, np.uint8),
        plate_corners=((10, 10), (140, 10), (140, 50), (10, 50)),
    )
    out = annotate_keyframe(small)
    assert out.shape == (180, 450, 3)  # enlarged 3 times to be at least 320 px wide
    assert out[30, 225, 2] > 200  # the top edge, scaled with the image
    assert (out[90, 225] == GREY).all()
    colour = np.zeros((480, 640, 3), np.uint8)
    colour[..., 0] = 255
    out = annotate_keyframe(KeyFrame(0.0, "delivery", "", colour))
    assert np.array_equal(out, colour)  # nothing to draw: the image as it was


# --- write_trials ---------------------------------------------------------------------------


def trials() -> list[MissionRecord]:
    rec = mission()
    return [
        rec,
        empty(rec, time_s=20.0, centring_error=(math.radians(1.5), 0.04)),
        empty(rec, success=False, reason="could not centre", door_id=None, centring_error=None),
        empty(rec, success=False, reason="could not centre", door_id=None, time_s=40.0),
        empty(rec, success=False, reason="recipient absent", door_id="R4", seed=None),
    ]


def test_write_trials_writes_json_markdown_and_figure(tmp_path):
    records = trials()
    paths = write_trials(records, tmp_path / "trials")
    assert set(paths) == {"json", "markdown", "figure"}
    assert {p.name for p in (tmp_path / "trials").iterdir()} == {
        "trials.json",
        "trials.md",
        "trials.png",
        MARKER,
    }
    j = json.loads(paths["json"].read_text(encoding="utf-8"))
    assert j["summary"] == json.loads(json.dumps(summarise(records).to_json()))
    assert j["summary"]["failures"] == {"could not centre": 2, "recipient absent": 1}
    assert len(j["trials"]) == 5
    assert all("track" not in t and "keyframes" not in t for t in j["trials"])
    assert [t["transitions"][0]["event"] for t in j["trials"]] == ["START"] * 5
    md = paths["markdown"].read_text(encoding="utf-8")
    assert "| could not centre | 2 |" in md and "| recipient absent | 1 |" in md
    assert "2 / 5 (40.0 %" in md
    assert md.count("| Álvaro Muñoz |") == 5
    image = cv2.imread(str(paths["figure"]))
    assert image is not None and image.shape[1] >= 800 and image.shape[0] >= 300
    assert plt.get_fignums() == []


def test_write_trials_without_failures(tmp_path):
    paths = write_trials([mission()], tmp_path)
    assert "No failures." in paths["markdown"].read_text(encoding="utf-8")
    assert cv2.imread(str(paths["figure"])) is not None


def test_write_trials_errors(tmp_path):
    with pytest.raises(UsageError, match="no trials"):
        write_trials([], tmp_path / "none")
    assert not (tmp_path / "none").exists()
    with pytest.raises(UsageError, match="MissionRecord"):
        write_trials([{"success": True}], tmp_path / "none")
    blocker = tmp_path / "file.txt"
    blocker.write_text("x")
    with pytest.raises(DatasetWriteError, match="is a file"):
        write_trials(trials(), blocker)


# --- the markdown helper ---------------------------------------------------------------------


def test_a_markdown_table_by_hand():
    text = table(("measure", "value"), [("a|b", 1), ("two\nlines", None)], align="lr")
    assert text == "| measure | value |\n|---|---:|\n| a\\|b | 1 |\n| two lines | None |"
    assert table(("x",), [], align="c") == "| x |\n|:---:|"


def test_markdown_table_errors():
    with pytest.raises(UsageError, match="align = 'l' for 2 columns"):
        table(("a", "b"), [], align="l")
    with pytest.raises(UsageError, match="align = 'lx'"):
        table(("a", "b"), [], align="lx")
    with pytest.raises(UsageError, match="give 2 cells"):
        table(("a", "b"), [(1,)])


def test_percentages_and_numbers():
    assert pct(None) == "-" and pct(0.5) == "50.0 %" and pct(2 / 3, 0) == "67 %"
    assert num(None, ".2f") == "-" and num(1.234, ".1f", " s") == "1.2 s"
