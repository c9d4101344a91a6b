"""The MCAP recording: written through :class:`Recording` and read back with the plain ``mcap``
reader and with ours; a file cut by ``kill -9``; the bounded queue while the writer's thread
is stuck; bad files; and :class:`MissionRecorder` over a real simulated delivery.

Expected values are computed here independently: quaternions from the yaw's half-angle
formula, rotations by quaternion by the Hamilton product, K and P from the camera model's
numbers as written in DESIGN.md.
"""

import base64
import json
import logging
import math
import os
import signal
import subprocess
import sys
import textwrap
import threading
from pathlib import Path

import cv2
import numpy as np
import pytest
from mcap.reader import make_reader
from mcap.writer import Writer
from waiting import wait_until

import navigation.record.writer as writer_module
import navigation.sim.delivery as delivery_module
from mbase_driver import IrState
from navigation.errors import UsageError
from navigation.geometry import Pose, as_pose
from navigation.mission.fsm import State
from navigation.record import RecordError
from navigation.record.observer import MissionRecorder
from navigation.record.reader import read_recording, summary
from navigation.record.schemas import CHANNELS, FOXGLOVE_SCHEMAS, MAILBOT_SCHEMAS, schema
from navigation.record.writer import Recording, RecordingLogHandler
from navigation.sim.delivery import Observers, Recorder, run_delivery
from navigation.sim.render import RenderOptions
from navigation.sim.scenario import Scenario
from navigation.world import default_world
from vision.camera import THESIS_CAMERA
from vision.mount import CameraMount

ROOT = Path(__file__).resolve().parent.parent
START_NS = 1_700_000_000_123_456_789
YAWS = (0.0, 0.5, -1.2, math.pi - 0.01, -math.pi / 2)
SEGMENTS = ((100.0, 400.0, 104.0, 120.0), (520.5, 410.0, 517.0, 130.25))
QUAD = ((250.0, 200.0), (390.0, 202.0), (389.0, 258.0), (251.0, 256.0))
SERIAL = ((">", b"\x02\x10\x00\x03"), ("<", b"\x02\x81\x05\x00\x00\x03"))


def smooth_image(k: int) -> np.ndarray:
    """A 640 x 480 BGR frame JPEG keeps within a few levels: gradients and a bright box."""
    y, x = np.mgrid[0:480, 0:640]
    image = np.dstack([x * 255 // 639, y * 255 // 479, np.full_like(x, 40 * k % 255)])
    image = image.astype(np.uint8)
    image[150 + 10 * k : 250 + 10 * k, 200:400] = (230, 230, 230)
    return image


def quaternion_of_yaw(yaw: float) -> tuple[float, float, float, float]:
    """(x, y, z, w) of a turn about z, by the half-angle formula."""
    return (0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2))


def rotate(q: dict, v: tuple[float, float, float]) -> np.ndarray:
    """v turned by the unit quaternion q: q v q*, by Hamilton products."""

    def mul(a, b):
        aw, ax, ay, az = a
        bw, bx, by, bz = b
        return (
            aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
        )

    qq = (q["w"], q["x"], q["y"], q["z"])
    conj = (q["w"], -q["x"], -q["y"], -q["z"])
    return np.array(mul(mul(qq, (0.0, *v)), conj)[1:])


def plain_messages(path: Path, topic: str) -> list[tuple]:
    """(message, decoded JSON) of ``topic``, in log-time order, by the plain mcap reader."""
    with path.open("rb") as f:
        reader = make_reader(f)
        return [(m, json.loads(m.data)) for _, _, m in reader.iter_messages(topics=[topic])]


@pytest.fixture(scope="module")
def written(tmp_path_factory) -> Path:
    """A recording of every channel: 3 frames with their annotations, 5 poses on each pose
    topic with the yaws of YAWS, both transforms, commands, IR, battery, events, logs and
    serial bytes."""
    path = tmp_path_factory.mktemp("record") / "run.mcap"
    logger = logging.getLogger("test_record.sample")
    logger.setLevel(logging.DEBUG)
    opened = Recording.open(
        path, start_unix_ns=START_NS, metadata={"recipient": "Ana"}, frames="jpeg"
    )
    with opened as rec:
        handler = RecordingLogHandler(rec, now_s=lambda: 0.25)
        logger.addHandler(handler)
        try:
            rec.calibration(THESIS_CAMERA)
            rec.transform(0.0, "base_link", "camera", CameraMount().T_base_cam())
            for i, yaw in enumerate(YAWS):
                t = 0.1 * (i + 1)
                for k, topic in enumerate(("/odom", "/estimate", "/truth")):
                    rec.pose(topic, t, Pose(0.6 + 0.1 * i, 0.01 * k, yaw))
                rec.transform(t, "map", "base_link", Pose(0.6 + 0.1 * i, 0.01, yaw))
                rec.cmd_vel(t, 0.2, -0.05 * i)
            for seq in range(3):
                t = 1.0 + 0.5 * seq
                rec.image(t, smooth_image(seq), seq)
                rec.annotations(t, seq, segments=SEGMENTS, quad=QUAD, text=f"PLATE {seq}")
                rec.mission(t, "look", {"state": "CRUISING", "edges": 2}, seq)
            rec.ir(2.0, IrState(5.5, (0.4, 2.1, 0.3), (False, True, False), (False, True)))
            rec.battery(2.0, 12.6)
            for t, (way, data) in zip((2.1, 2.2), SERIAL, strict=True):
                rec.serial(t, way, data)
            logger.info("plain %s", "info")
            logger.warning("a warning")
            logger.error("an error")
        finally:
            logger.removeHandler(handler)
    assert rec.dropped == {}
    return path


# --- read back with the plain mcap reader ----------------------------------------------------


def test_every_channel_has_its_schema_encodings_and_count(written):
    with written.open("rb") as f:
        found = make_reader(f).get_summary()
    counts = found.statistics.channel_message_counts
    by_topic = {c.topic: c for c in found.channels.values()}
    assert set(by_topic) == set(CHANNELS)
    for topic, channel in by_topic.items():
        s = found.schemas[channel.schema_id]
        assert (s.name, s.encoding, channel.message_encoding) == (
            CHANNELS[topic],
            "jsonschema",
            "json",
        )
        assert json.loads(s.data)["title"] == CHANNELS[topic]
    got = {t: counts[c.id] for t, c in by_topic.items()}
    assert got == {
        "/camera/image": 3,
        "/camera/calibration": 1,
        "/odom": 5,
        "/estimate": 5,
        "/truth": 5,
        "/tf": 6,
        "/perception": 3,
        "/cmd_vel": 5,
        "/ir": 1,
        "/battery": 1,
        "/mission": 3,
        "/log": 3,
        "/serial": 2,
    }


FOXGLOVE_FIELDS = {  # Foxglove's documented fields of each type
    "foxglove.CameraCalibration": [
        "timestamp",
        "frame_id",
        "width",
        "height",
        "distortion_model",
        "D",
        "K",
        "R",
        "P",
    ],
    "foxglove.CompressedImage": ["timestamp", "frame_id", "data", "format"],
    "foxglove.FrameTransform": [
        "timestamp",
        "parent_frame_id",
        "child_frame_id",
        "translation",
        "rotation",
    ],
    "foxglove.ImageAnnotations": ["circles", "points", "texts"],
    "foxglove.Log": ["timestamp", "level", "message", "name", "file", "line"],
    "foxglove.PoseInFrame": ["timestamp", "frame_id", "pose"],
}


def test_foxglove_schemas_ship_as_published(written):
    with written.open("rb") as f:
        stored = {s.name: s.data for s in make_reader(f).get_summary().schemas.values()}
    assert sorted(FOXGLOVE_FIELDS) == sorted(FOXGLOVE_SCHEMAS)
    for name, fields in FOXGLOVE_FIELDS.items():
        file = ROOT / "navigation/record/schemas" / (name.removeprefix("foxglove.") + ".json")
        assert stored[name] == file.read_bytes()  # in the recording as published
        text = json.loads(file.read_text(encoding="utf-8"))
        assert text["title"] == name and list(text["properties"]) == fields
        assert text["$comment"] == "Generated by https://github.com/foxglove/foxglove-sdk"
    levels = schema("foxglove.Log")["properties"]["level"]["oneOf"]
    assert [(c["title"], c["const"]) for c in levels] == [
        ("UNKNOWN", 0),
        ("DEBUG", 1),
        ("INFO", 2),
        ("WARNING", 3),
        ("ERROR", 4),
        ("FATAL", 5),
    ]


def test_png_frames_are_the_mission_s_pixels_exactly(tmp_path):
    path = tmp_path / "run.mcap"
    frames = [smooth_image(seq) for seq in range(2)]
    with Recording.open(path, start_unix_ns=START_NS) as rec:  # PNG: the default
        for seq, frame in enumerate(frames):
            rec.image(0.5 * seq, frame, seq)
    for (_, msg), frame in zip(plain_messages(path, "/camera/image"), frames, strict=True):
        assert msg["format"] == "png"
        data = np.frombuffer(base64.b64decode(msg["data"]), np.uint8)
        assert np.array_equal(cv2.imdecode(data, cv2.IMREAD_COLOR), frame)


def test_frames_decode_to_the_camera_size_and_match_the_input(written):
    frames = plain_messages(written, "/camera/image")
    assert [m.sequence for m, _ in frames] == [0, 1, 2]
    for seq, (message, msg) in enumerate(frames):
        assert (msg["format"], msg["frame_id"]) == ("jpeg", "camera")
        assert message.log_time == START_NS + round((1.0 + 0.5 * seq) * 1e9)
        assert msg["timestamp"] == {
            "sec": message.log_time // 10**9,
            "nsec": message.log_time % 10**9,
        }
        image = cv2.imdecode(np.frombuffer(base64.b64decode(msg["data"]), np.uint8), 1)
        assert image.shape == (THESIS_CAMERA.height_px, THESIS_CAMERA.width_px, 3)
        error = np.abs(image.astype(int) - smooth_image(seq).astype(int))
        assert error.mean() < 2.0 and np.percentile(error, 99) < 12


def test_poses_are_in_order_with_the_quaternion_of_their_yaw(written):
    for k, topic in enumerate(("/odom", "/estimate", "/truth")):
        poses = plain_messages(written, topic)
        times = [m.log_time for m, _ in poses]
        assert times == sorted(times) and len(times) == len(YAWS)
        for i, ((_, msg), yaw) in enumerate(zip(poses, YAWS, strict=True)):
            assert msg["frame_id"] == "map"
            p = msg["pose"]["position"]
            assert (p["x"], p["y"], p["z"]) == pytest.approx((0.6 + 0.1 * i, 0.01 * k, 0.0))
            q = msg["pose"]["orientation"]
            assert (q["x"], q["y"], q["z"], q["w"]) == pytest.approx(quaternion_of_yaw(yaw))


def test_the_calibration_is_the_camera_models(written):
    [(_, msg)] = plain_messages(written, "/camera/calibration")
    fx, fy, cx, cy = 677.852, 680.841, 309.828, 245.802  # DESIGN.md's thesis camera
    assert (msg["width"], msg["height"], msg["distortion_model"]) == (640, 480, "plumb_bob")
    assert msg["K"] == pytest.approx([fx, 0, cx, 0, fy, cy, 0, 0, 1])
    assert msg["P"] == pytest.approx([fx, 0, cx, 0, 0, fy, cy, 0, 0, 0, 1, 0])
    assert msg["R"] == [1, 0, 0, 0, 1, 0, 0, 0, 1]
    assert msg["D"] == pytest.approx([-0.16807, 0.11262, 0.00008, -0.00223, 0.0])


def test_the_transforms_place_the_robot_and_the_camera(written):
    tfs = [msg for _, msg in plain_messages(written, "/tf")]
    static = [t for t in tfs if t["child_frame_id"] == "camera"]
    assert len(static) == 1 and static[0]["parent_frame_id"] == "base_link"
    cam = static[0]
    assert cam["translation"] == pytest.approx({"x": 0.0, "y": 0.0, "z": 1.2})
    # the optical frame: z forward is the robot's x, x right its -y, y down its -z
    q = cam["rotation"]
    for axis, base in (((0, 0, 1), (1, 0, 0)), ((1, 0, 0), (0, -1, 0)), ((0, 1, 0), (0, 0, -1))):
        assert rotate(q, axis) == pytest.approx(np.array(base), abs=1e-12)
    robot = [t for t in tfs if t["child_frame_id"] == "base_link"]
    assert [t["parent_frame_id"] for t in robot] == ["map"] * len(YAWS)
    for t, yaw in zip(robot, YAWS, strict=True):
        q = t["rotation"]
        assert (q["x"], q["y"], q["z"], q["w"]) == pytest.approx(quaternion_of_yaw(yaw))


def test_annotations_are_stamped_and_numbered_like_their_frame(written):
    frames = plain_messages(written, "/camera/image")
    notes = plain_messages(written, "/perception")
    for (fm, f), (nm, n) in zip(frames, notes, strict=True):
        assert (nm.sequence, nm.log_time) == (fm.sequence, fm.log_time)
        lines, loop = n["points"]
        assert lines["timestamp"] == f["timestamp"] == n["texts"][0]["timestamp"]
        assert (lines["type"], loop["type"]) == (4, 2)  # LINE_LIST, LINE_LOOP
        ends = [(p["x"], p["y"]) for p in lines["points"]]
        assert ends == [e for s in SEGMENTS for e in ((s[0], s[1]), (s[2], s[3]))]
        assert [(p["x"], p["y"]) for p in loop["points"]] == list(QUAD)
        assert n["texts"][0]["text"] == f"PLATE {fm.sequence}"
    looks = plain_messages(written, "/mission")
    assert [msg["seq"] for _, msg in looks] == [m.sequence for m, _ in frames]


def test_logs_carry_foxglove_levels_name_file_and_line(written):
    logs = [msg for _, msg in plain_messages(written, "/log")]
    assert [(m["level"], m["message"]) for m in logs] == [
        (2, "plain info"),
        (3, "a warning"),
        (4, "an error"),
    ]
    assert {m["name"] for m in logs} == {"test_record.sample"}
    assert all(m["file"] == __file__ and m["line"] > 0 for m in logs)
    assert logs[0]["timestamp"] == {"sec": (START_NS + 250_000_000) // 10**9, "nsec": 373456789}


def test_our_messages_carry_their_fields(written):
    [(_, ir)] = plain_messages(written, "/ir")
    assert (ir["stamp_s"], ir["analog_v"], ir["analog_obstacle"], ir["digital_obstacle"]) == (
        5.5,
        [0.4, 2.1, 0.3],
        [False, True, False],
        [False, True],
    )
    [(_, battery)] = plain_messages(written, "/battery")
    assert battery["volts"] == 12.6
    serial = [
        (m["direction"], base64.b64decode(m["data"])) for _, m in plain_messages(written, "/serial")
    ]
    assert serial == list(SERIAL)


# --- the schemas ------------------------------------------------------------------------


def check(value, spec: dict, where: str = "$") -> None:
    """``value`` against a JSON schema, for the keywords our schemas and Foxglove's use; and
    every property the schema names present (Foxglove's list no ``required``: Foxglove's
    own messages carry every field, and so must ours)."""
    kinds = spec.get("type")
    if kinds is not None:
        allowed = [kinds] if isinstance(kinds, str) else kinds
        python = {
            "object": dict,
            "array": list,
            "string": str,
            "integer": int,
            "number": (int, float),
            "boolean": bool,
            "null": type(None),
        }
        ok = any(
            isinstance(value, python[k])
            and not (k in ("integer", "number") and isinstance(value, bool))
            for k in allowed
        )
        assert ok, f"{where}: {value!r} is not {kinds}"
    if "oneOf" in spec:
        assert value in [c["const"] for c in spec["oneOf"]], f"{where}: {value!r} not allowed"
    if "enum" in spec:
        assert value in spec["enum"], f"{where}: {value!r} not in {spec['enum']}"
    if "minimum" in spec:
        assert value >= spec["minimum"], where
    if "maximum" in spec:
        assert value <= spec["maximum"], where
    if spec.get("contentEncoding") == "base64":
        base64.b64decode(value, validate=True)
    if isinstance(value, dict) and "properties" in spec:
        for key in spec.get("required", []):
            assert key in value, f"{where}: no {key}"
        for key, sub in spec["properties"].items():
            assert key in value, f"{where}: no {key}"
            check(value[key], sub, f"{where}.{key}")
    if isinstance(value, list):
        assert spec.get("minItems", 0) <= len(value) <= spec.get("maxItems", math.inf), where
        for i, item in enumerate(value):
            check(item, spec.get("items", {}), f"{where}[{i}]")


def validate(message: dict, name: str) -> None:
    """By ``jsonschema`` where it is installed, and always by :func:`check`."""
    try:
        import jsonschema  # not a dependency: used when present
    except ImportError:
        pass
    else:
        jsonschema.validate(message, schema(name))
    check(message, schema(name))


def test_a_message_of_each_channel_is_valid_by_its_schema(written):
    for topic, name in CHANNELS.items():
        (_, msg), *_ = plain_messages(written, topic)
        validate(msg, name)


def test_the_checker_finds_what_is_wrong():
    image = schema("foxglove.CompressedImage")
    good = {
        "timestamp": {"sec": 1, "nsec": 2},
        "frame_id": "camera",
        "data": "AAE=",
        "format": "jpeg",
    }
    check(good, image)
    for bad in (
        {**good, "frame_id": 3},
        {k: v for k, v in good.items() if k != "format"},
        {**good, "timestamp": {"sec": 1, "nsec": 10**9}},
        {**good, "data": "not base64!"},
    ):
        with pytest.raises((AssertionError, ValueError)):
            check(bad, image)


def test_our_schemas_are_json_schemas_with_every_field_required():
    for name, spec in MAILBOT_SCHEMAS.items():
        assert spec["title"] == name and spec["$schema"].startswith("https://json-schema.org/")
        assert spec["required"] == list(spec["properties"]) and "timestamp" in spec["required"]


# --- read back with ours ------------------------------------------------------------------


def test_read_recording_gives_the_items_typed_in_order(written):
    run = read_recording(written)
    assert run.complete and run.start_unix_ns == START_NS
    assert run.metadata == {"start_unix_ns": str(START_NS), "recipient": "Ana"}
    assert run.calibration == THESIS_CAMERA
    assert [(f.seq, f.t_s) for f in run.frames] == [(0, 1.0), (1, 1.5), (2, 2.0)]
    assert run.frames[1].image.shape == (480, 640, 3)
    for k, topic in enumerate(("/odom", "/estimate", "/truth")):
        got = run.poses[topic]
        assert [p.t_s for p in got] == pytest.approx([0.1 * (i + 1) for i in range(len(YAWS))])
        for i, (p, yaw) in enumerate(zip(got, YAWS, strict=True)):
            assert p.pose == pytest.approx((0.6 + 0.1 * i, 0.01 * k, yaw))
    assert [(e.kind, e.seq) for e in run.events] == [("look", 0), ("look", 1), ("look", 2)]
    assert [c.w_rad_s for c in run.commands] == pytest.approx([-0.05 * i for i in range(5)])
    assert [(s.direction, s.data) for s in run.serial] == list(SERIAL)
    assert run.counts["/log"] == 3 and run.duration_s == pytest.approx(2.2)


def test_summary_lists_channels_counts_and_duration(written):
    s = summary(written)
    assert s.complete and s.messages == 43
    by_topic = {c.topic: c for c in s.channels}
    assert by_topic["/camera/image"].messages == 3
    assert by_topic["/mission"].schema == "mailbot.MissionEvent"
    assert {c.schema_encoding for c in s.channels} == {"jsonschema"}
    assert s.duration_s == pytest.approx(2.2)  # 0.0 (calibration) to 2.2 (serial)


# --- a file cut by kill -9 --------------------------------------------------------------

CHILD = textwrap.dedent(
    """
    import sys, time
    import numpy as np
    from navigation.geometry import Pose
    from navigation.record.writer import Recording

    rng = np.random.default_rng(0)
    rec = Recording.open(sys.argv[1], start_unix_ns=0, chunk_size=64 * 1024, image_queue_size=60)
    for seq in range(60):
        rec.image(0.1 * seq, rng.integers(0, 256, (120, 160, 3), dtype=np.uint8), seq)
        rec.pose("/estimate", 0.1 * seq, Pose(0.1 * seq, 0.0, 0.0))
    rec.mission(5.0, "marker", {})  # the last chunk's, never finished
    time.sleep(120)
    """
)


def test_a_file_cut_by_kill_9_reads_to_its_last_whole_chunk(tmp_path):
    path = tmp_path / "run.mcap"
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    child = subprocess.Popen([sys.executable, "-c", CHILD, str(path)], env=env)
    try:
        # a noise frame of 160 x 120 is some 20 kB of base64 JPEG: 60 of them fill 18 chunks
        wait_until(
            lambda: (
                (path.exists() and path.stat().st_size > 6 * 64 * 1024) or child.poll() is not None
            ),
            60.0,
            what="the child to write six chunks",
        )
        assert child.poll() is None, "the child ended before it was killed"
    finally:
        child.send_signal(signal.SIGKILL)
        child.wait(10)
    run = read_recording(path)
    assert not run.complete
    seqs = [f.seq for f in run.frames]
    assert len(seqs) >= 6 and seqs == list(range(len(seqs)))
    assert all(f.image.shape == (120, 160, 3) for f in run.frames)
    assert "marker" not in [e.kind for e in run.events]
    cut = summary(path)
    assert not cut.complete
    assert {c.topic: c.messages for c in cut.channels}["/camera/image"] == len(seqs)


def test_a_file_cut_inside_its_header_records_is_a_recording_without_channels(tmp_path, written):
    path = tmp_path / "cut.mcap"
    path.write_bytes(written.read_bytes()[:40])
    with pytest.raises(RecordError, match="no mailbot recording"):
        read_recording(path)
    assert not summary(path).complete


# --- the bounded queue --------------------------------------------------------------------


def test_a_full_queue_drops_and_counts_while_the_callers_never_block(tmp_path, monkeypatch):
    entered, release = threading.Event(), threading.Event()
    real = writer_module._image_message

    def held(*args):  # the real encoder, once the test lets it go on
        entered.set()
        release.wait(30)
        return real(*args)

    monkeypatch.setattr(writer_module, "_image_message", held)
    rec = Recording.open(tmp_path / "run.mcap", start_unix_ns=0, queue_size=4, image_queue_size=2)
    frame = smooth_image(0)
    rec.image(0.0, frame, 0)
    wait_until(entered.is_set, 10.0, what="the writer's thread to take the first frame")
    calls_done = threading.Event()

    def calls():  # the writer's thread is stuck in the encoder all along
        for seq in (1, 2, 3):
            rec.image(0.1 * seq, frame, seq)
        for i in range(6):
            rec.pose("/estimate", 0.5 + 0.1 * i, Pose(0.0, 0.0, 0.0))
        calls_done.set()

    caller = threading.Thread(target=calls, name="test-caller")
    caller.start()
    wait_until(calls_done.is_set, 10.0, what="the caller's 9 calls, none blocking")
    assert not release.is_set() and rec.thread.is_alive()
    # frame 0 in the encoder holds one of the 2 image places, frame 1 the other: 2 and 3 go;
    # frame 1 and 3 poses fill the 4 places of the queue: 3 poses go
    assert rec.dropped == {"/camera/image": 2, "/estimate": 3}
    release.set()
    rec.close()
    assert rec.written == {"/camera/image": 2, "/estimate": 3}
    run = read_recording(tmp_path / "run.mcap")
    assert [f.seq for f in run.frames] == [0, 1]


def test_messages_after_close_are_dropped_and_close_again_does_nothing(tmp_path):
    rec = Recording.open(tmp_path / "run.mcap", start_unix_ns=0)
    rec.battery(0.0, 12.0)
    rec.close()
    rec.battery(1.0, 12.0)
    rec.close()
    assert (rec.written, rec.dropped) == ({"/battery": 1}, {"/battery": 1})


def test_a_recording_never_started_is_written_on_close(tmp_path):
    rec = Recording(tmp_path / "run.mcap", start_unix_ns=0)
    rec.cmd_vel(0.5, 0.1, 0.0)
    rec.close()
    assert [c.t_s for c in read_recording(tmp_path / "run.mcap").commands] == [0.5]


# --- the writer's errors --------------------------------------------------------------------


def test_a_frame_that_cannot_be_encoded_is_left_out_and_close_reports_it(tmp_path):
    writer_log = logging.getLogger("navigation.record.writer")
    with Recording.open(tmp_path / "run.mcap", start_unix_ns=0) as rec:
        handler = RecordingLogHandler(rec)
        writer_log.addHandler(handler)  # the writer's own error must not come back to it
        try:
            rec.image(0.0, np.zeros((4, 4), np.float32), 7)
            rec.battery(0.1, 12.0)
            with pytest.raises(RecordError, match="frame 7: a float32 array") as err:
                rec.close()
        finally:
            writer_log.removeHandler(handler)
    assert "uint8 BGR" in str(err.value)
    # the writer's error came back to it as no /log message (close's warning finds it closed)
    assert rec.written == {"/battery": 1} and rec.dropped["/camera/image"] == 1


def test_a_file_that_cannot_be_written_stops_the_writer_and_close_says_so(tmp_path, monkeypatch):
    rec = Recording.open(tmp_path / "run.mcap", start_unix_ns=0, chunk_size=1)

    def full(data):  # the disk fills up after the start (the operating system's answer)
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(rec._file, "write", full)
    for i in range(3):
        rec.battery(0.1 * i, 12.0)
    with pytest.raises(RecordError, match="No space left on device"):
        rec.close()
    assert rec.dropped == {"/battery": 3} and rec.written == {}


def test_a_writer_that_does_not_finish_in_time_is_reported(tmp_path, monkeypatch):
    release = threading.Event()
    monkeypatch.setattr(writer_module, "battery_json", lambda *a: release.wait(30) and {})
    rec = Recording.open(tmp_path / "run.mcap", start_unix_ns=0)
    rec.battery(0.0, 12.0)
    try:
        with pytest.raises(RecordError, match=r"did not finish within 0\.1 s"):
            rec.close(timeout_s=0.1)
    finally:
        release.set()
        rec.thread.join(10)


def test_a_full_disk_at_the_start_is_named():
    with pytest.raises(RecordError, match=r"cannot write the recording .*check the disk"):
        Recording(Path("/dev/full"), start_unix_ns=0)  # every write: no space left on device


def test_a_recording_in_a_missing_folder_cannot_be_created(tmp_path):
    with pytest.raises(RecordError, match="cannot create the recording"):
        Recording(tmp_path / "nowhere" / "run.mcap", start_unix_ns=0)


@pytest.mark.parametrize(
    ("option", "value"),
    [
        ("start_unix_ns", -1),
        ("queue_size", 0),
        ("image_queue_size", 0),
        ("chunk_size", 0),
        ("frames", "gif"),
        ("jpeg_quality", 0),
        ("jpeg_quality", 101),
    ],
)
def test_bad_options_name_themselves(tmp_path, option, value):
    options = {"start_unix_ns": 0, option: value}
    with pytest.raises(UsageError, match=option):
        Recording(tmp_path / "run.mcap", **options)


def test_bad_calls_are_usage_errors(tmp_path):
    with Recording.open(tmp_path / "run.mcap", start_unix_ns=0) as rec:
        with pytest.raises(UsageError, match="pose topic '/pose'"):
            rec.pose("/pose", 0.0, Pose(0.0, 0.0, 0.0))
        with pytest.raises(UsageError, match="serial direction"):
            rec.serial(0.0, "to board", b"x")
        with pytest.raises(UsageError, match="t_s = nan"):
            rec.battery(math.nan, 12.0)
        with pytest.raises(UsageError, match="before the Unix epoch"):
            rec.battery(-1.0, 12.0)


# --- bad files --------------------------------------------------------------------------


def test_a_file_that_is_not_mcap_is_named(tmp_path):
    path = tmp_path / "run.mcap"
    path.write_text("MBCAP1 this is a capture\n", encoding="utf-8")
    for read in (read_recording, summary):
        with pytest.raises(RecordError, match=r"run.mcap: not an MCAP file .*give the run.mcap"):
            read(path)


def test_an_empty_file_is_named(tmp_path):
    path = tmp_path / "run.mcap"
    path.touch()
    with pytest.raises(RecordError, match="the file is empty"):
        read_recording(path)


def test_a_missing_file_is_named(tmp_path):
    with pytest.raises(RecordError, match="cannot read the recording"):
        read_recording(tmp_path / "run.mcap")


def other_mcap(path: Path, schema_name: str, topic: str, data: bytes) -> Path:
    """An MCAP file of one JSON message, written by the plain mcap writer."""
    with path.open("wb") as f:
        w = Writer(f)
        w.start()
        s = w.register_schema(schema_name, "jsonschema", b"{}")
        w.add_message(w.register_channel(topic, "json", s), 1, data, 1)
        w.finish()
    return path


def test_an_mcap_without_our_channels_is_named(tmp_path):
    path = other_mcap(tmp_path / "other.mcap", "std_msgs/String", "/chatter", b'{"data": "hi"}')
    with pytest.raises(
        RecordError, match=r"no mailbot recording: none of its channels \(/chatter\)"
    ):
        read_recording(path)
    assert [(c.topic, c.messages) for c in summary(path).channels] == [("/chatter", 1)]


def test_a_damaged_chunk_is_named(tmp_path, written):
    data = bytearray(written.read_bytes())
    with written.open("rb") as f:
        chunk = make_reader(f).get_summary().chunk_indexes[0]
    start = chunk.chunk_start_offset + chunk.chunk_length // 2
    data[start : start + 64] = b"\xff" * 64
    path = tmp_path / "run.mcap"
    path.write_bytes(bytes(data))
    with pytest.raises(RecordError, match=r"damaged MCAP file \(ZstdError"):
        read_recording(path)


def test_a_message_that_is_not_its_schemas_is_named(tmp_path):
    path = other_mcap(tmp_path / "run.mcap", "mailbot.VelocityCommand", "/cmd_vel", b'{"v": 1}')
    with pytest.raises(RecordError, match=r"/cmd_vel message .* mailbot\.VelocityCommand"):
        read_recording(path)


# --- the mission recorder over a simulated delivery ---------------------------------------------


@pytest.fixture(scope="module")
def delivery(tmp_path_factory):
    """A simulated delivery to the first door (L2) in virtual time, recorded by a
    MissionRecorder beside the simulation's own Recorder (its MissionRecord to check against)."""
    path = tmp_path_factory.mktemp("delivery") / "run.mcap"
    world = default_world()
    scenario = Scenario(world, "Álvaro Muñoz", (0.6, 0.2, math.radians(8)), RenderOptions(), seed=5)
    recorders: list[MissionRecorder] = []
    with Recording.open(path, start_unix_ns=START_NS) as rec:

        def observers(*observers):  # run_delivery's, with the MissionRecorder after them
            sim = next(o for o in observers if isinstance(o, Recorder))
            board = sim.board
            recorder = MissionRecorder(
                rec,
                THESIS_CAMERA,
                odom_origin=sim.start,
                truth=lambda: as_pose(board.true_pose(), "true pose"),
            )
            recorders.append(recorder)
            return Observers(*observers, recorder)

        with pytest.MonkeyPatch.context() as mp:
            mp.setattr(delivery_module, "Observers", observers)
            record = run_delivery(scenario, engine="template")
    assert rec.dropped == {}
    return record, read_recording(path), recorders[0]


def test_the_recorder_records_the_deliverys_transitions(delivery):
    record, run, _ = delivery
    transitions = [e for e in run.events if e.kind == "transition"]
    assert [(e.t_s, e.data["source"], e.data["event"], e.data["target"]) for e in transitions] == [
        (t.t_s, t.source.name, t.event.name, t.target.name) for t in record.transitions
    ]
    assert [e.data["why"] for e in transitions] == [t.why for t in record.transitions]
    assert record.success and transitions[-1].data["target"] == State.DONE.name


def test_the_recorder_records_every_frame_with_its_look_or_read(delivery):
    record, run, recorder = delivery
    looks = [e for e in run.events if e.kind == "look"]
    reads = [e for e in run.events if e.kind == "read"]
    assert looks and reads and len(run.frames) == len(looks) + len(reads) == recorder.frames
    frames = {f.seq: f for f in run.frames}
    for event in looks + reads:
        assert frames[event.seq].t_s == event.t_s
    assert sorted(frames) == list(range(len(frames)))
    assert {e.data["door"] for e in reads} == {r.door_id for r in record.readings} == {"L2"}
    assert len(reads) == sum(r.frames for r in record.readings)
    assert reads[-1].data["person"] == "Álvaro Muñoz"
    assert all(len(e.data["corners"]) == 4 for e in reads if e.data["kind"] == "match")
    assert frames[reads[0].seq].image.shape == (480, 640, 3)
    assert run.calibration == THESIS_CAMERA and run.complete


def test_the_recorder_records_the_track_and_the_truth_near_the_estimate(delivery):
    record, run, _ = delivery
    track = record.track
    for topic, field in (("/truth", "true"), ("/estimate", "est"), ("/odom", "odom")):
        poses = run.poses[topic]
        assert [p.t_s for p in poses] == pytest.approx([t.t_s for t in track], abs=1e-9)
        expected = np.array([getattr(t, field) for t in track])
        assert np.array([p.pose for p in poses]) == pytest.approx(expected, abs=1e-12)
    after = next(t.t_s for t in record.transitions if t.target == State.CRUISING)
    for true, est in zip(run.poses["/truth"], run.poses["/estimate"], strict=True):
        if true.t_s >= after:  # centred: the fused pose follows the truth (its yaw, in turns,
            # by odometry alone: 2.3 cm and 4.6 degrees at worst in this run)
            assert math.hypot(true.pose.x_m - est.pose.x_m, true.pose.y_m - est.pose.y_m) < 0.05
            assert abs(math.remainder(true.pose.yaw_rad - est.pose.yaw_rad, math.tau)) < 0.1
    assert len(run.commands) > 0 and len(run.commands) <= len(track)
    assert [e.kind for e in run.events].count("centred") == 1
    assert [e.data for e in run.events if e.kind == "arrival"] == [
        {"person": "Álvaro Muñoz", "door": "L2"}
    ]
