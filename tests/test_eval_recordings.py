"""Recordings as evaluation items (:mod:`navigation.eval.recordings`): ``mailbot eval
positioning|doorplates`` of a recorded simulated delivery against ``mailbot export`` of it, the
labels a recording gives (from ``/truth``, and from the map and the fused pose without it),
a folder of recordings, and every error branch.

The deliveries are recorded here as :mod:`tests.test_record` records one: the production
:class:`MissionRecorder` on a real :class:`Recording`, beside ``run_delivery``'s own observers.
:func:`record_delivery` and :func:`copy_recording` (a recording rewritten message by message
with the plain ``mcap`` library: without a topic, with changed bytes) are used by
``test_replay.py`` too. Expected labels are computed here from the map file's text, the
recorded poses and the mission's own plate detections.
"""

import json
import math
import shutil
import tomllib
from collections.abc import Callable
from pathlib import Path

import cv2
import numpy as np
import pytest
from mcap.reader import make_reader
from mcap.writer import Writer

import navigation.sim.delivery as delivery_module
from navigation.cli.main import main
from navigation.errors import DatasetError, RecordError, WorldError
from navigation.eval.recordings import (
    check_fits,
    export_frames,
    frame_labels,
    read_items,
    recorded_mount,
    recordings_in,
)
from navigation.geometry import Pose, as_pose
from navigation.record.observer import MissionRecorder
from navigation.record.reader import read_recording
from navigation.record.writer import Recording
from navigation.sim.delivery import Observers, Recorder, run_delivery
from navigation.sim.render import RenderOptions
from navigation.sim.scenario import Scenario
from navigation.world import default_world, load_world
from vision.camera import THESIS_CAMERA
from vision.mount import CameraMount

ROOT = Path(__file__).resolve().parent.parent
START_NS = 1_700_000_000_000_000_000
CORRIDOR = ROOT / "navigation" / "data" / "corridor.toml"


# --- making recordings -------------------------------------------------------------------------


def record_delivery(
    path: Path,
    scenario: Scenario,
    *,
    engine: str,
    truth: bool = True,
    lossless: bool = False,
    metadata: dict | None = None,
):
    """Record a simulated delivery into ``path`` in virtual time; its MissionRecord.

    Args:
        truth: record ``/truth`` (the board's true pose), as a simulated run does.
        lossless: frames as PNG (``[record] frames``'s default) instead of JPEG.
    """
    frames = "png" if lossless else "jpeg"
    with pytest.MonkeyPatch.context() as mp:
        with Recording.open(path, start_unix_ns=START_NS, metadata=metadata, frames=frames) as rec:

            def observers(*observers):  # run_delivery's, with the MissionRecorder after them
                sim = next(o for o in observers if isinstance(o, Recorder))
                board = sim.board
                recorder = MissionRecorder(
                    rec,
                    THESIS_CAMERA,
                    odom_origin=sim.start,
                    truth=(lambda: as_pose(board.true_pose(), "true pose")) if truth else None,
                )
                return Observers(*observers, recorder)

            mp.setattr(delivery_module, "Observers", observers)
            record = run_delivery(scenario, engine=engine)
        assert rec.dropped == {}
    return record


def copy_recording(
    src: Path,
    dst: Path,
    *,
    keep: Callable[[str, object], bool] = lambda topic, message: True,
    change: Callable[[str, bytes], bytes] = lambda topic, data: data,
    metadata: dict | None = None,
) -> Path:
    """``src`` rewritten into ``dst`` by the plain mcap library: the messages ``keep`` keeps,
    their bytes through ``change``, the metadata replaced by ``metadata`` when given."""
    with src.open("rb") as f, dst.open("wb") as out:
        reader = make_reader(f)
        writer = Writer(out)
        writer.start(library="test_eval_recordings")
        for m in reader.iter_metadata():
            writer.add_metadata(m.name, dict(metadata if metadata is not None else m.metadata))
        schemas: dict[int, int] = {}
        channels: dict[int, int] = {}
        for schema, channel, message in reader.iter_messages(log_time_order=False):
            if not keep(channel.topic, message):
                continue
            if schema.id not in schemas:
                schemas[schema.id] = writer.register_schema(
                    schema.name, schema.encoding, schema.data
                )
            if channel.id not in channels:
                channels[channel.id] = writer.register_channel(
                    channel.topic, channel.message_encoding, schemas[schema.id]
                )
            writer.add_message(
                channels[channel.id],
                message.log_time,
                change(channel.topic, message.data),
                message.publish_time,
                message.sequence,
            )
        writer.finish()
    return dst


def alvaro(seed: int = 5) -> Scenario:
    """The delivery of tests/test_record.py: to the first door (L2), a short one."""
    return Scenario(
        default_world(), "Álvaro Muñoz", (0.6, 0.2, math.radians(8)), RenderOptions(), seed=seed
    )


@pytest.fixture(scope="module")
def recorded(tmp_path_factory) -> dict[str, Path]:
    """A recorded delivery with /truth ("truth"), the same without /truth ("map"), and a
    folder holding both as run folders ("both")."""
    base = tmp_path_factory.mktemp("recordings")
    both = base / "both"
    (both / "truth").mkdir(parents=True)
    (both / "map").mkdir()
    truth = both / "truth" / "run.mcap"
    record_delivery(truth, alvaro(), engine="template", metadata={"map": "corridor.toml"})
    plain = copy_recording(truth, both / "map" / "run.mcap", keep=lambda t, m: t != "/truth")
    return {"truth": truth, "map": plain, "both": both}


def without_times(value):
    """A result with its timings left out (they differ run by run)."""
    if isinstance(value, dict):
        return {
            k: without_times(v)
            for k, v in value.items()
            if k not in ("time_ms", "elapsed_s", "median_ms")
        }
    if isinstance(value, list):
        return [without_times(v) for v in value]
    return value


def one_error_line(capsys) -> str:
    err = capsys.readouterr().err
    assert err.startswith("error: ") and err.count("\n") == 1 and "Traceback" not in err, err
    return err


# --- a recording and its export give the same figures ------------------------------------------


@pytest.mark.parametrize("which", ["truth", "map"])
def test_eval_of_a_recording_equals_eval_of_its_export(recorded, tmp_path, capsys, which):
    run = recorded[which]
    frames = tmp_path / "frames"
    assert main(["export", str(run), "--frames", str(frames), "--json"]) == 0
    exported = json.loads(capsys.readouterr().out)
    summaries = {}
    assert exported["frames"] == len(read_recording(run).frames)
    for evaluation, extra in (
        ("positioning", []),
        ("doorplates", ["--engine", "template"]),
    ):
        results = []
        for source, out in (
            (run, tmp_path / f"{evaluation}-mcap"),
            (frames, tmp_path / evaluation),
        ):
            argv = ["eval", evaluation, str(source), "--out", str(out), "--workers", "1"]
            assert main([*argv, *extra, "--json"]) == 0, capsys.readouterr().err
            capsys.readouterr()
            results.append(json.loads((out / "results.json").read_text(encoding="utf-8")))
        of_mcap, of_folder = (without_times(r) for r in results)
        assert of_mcap == of_folder
        assert len(of_mcap["images"]) == exported["frames"]
        summaries[evaluation] = of_mcap["summary"]
    scored = summaries["positioning"]
    if which == "truth":  # truth labels score the verdict (heading, roll and pitch labelled)
        assert scored["verdict_scored"] > 0
    else:
        assert scored["verdict_scored"] == 0


def test_the_figures_score_what_the_labels_say(recorded, tmp_path):
    """Positioning errors over the frames looking along the corridor; doorplates: the plates
    the mission read are plates to find, found and matched."""
    run = read_recording(recorded["truth"])
    looks = [e for e in run.events if e.kind == "look"]
    reads = [e for e in run.events if e.kind == "read"]
    from navigation.eval.doorplates import evaluate_doorplates
    from navigation.eval.positioning import evaluate_positioning

    pos = evaluate_positioning(recorded["truth"], tmp_path / "p", workers=1)
    heading = pos["summary"]["errors"]["heading_deg"]
    assert heading["n"] == len(looks) and heading["median_abs"] < 0.5
    plates = evaluate_doorplates(
        recorded["truth"], tmp_path / "d", default_world(), engines=("template",), workers=1
    )
    s = plates["summary"]
    assert s["plates_to_find"] >= len(reads) and s["recall"] == 1.0
    assert s["median_corner_error_px"] < 1.5


# --- the labels --------------------------------------------------------------------------------


def _plate_texts() -> dict[str, str]:
    """The plates of the map file, read from its TOML text here."""
    data = tomllib.loads(CORRIDOR.read_text(encoding="utf-8"))
    return {d["id"]: d["plate"]["text"] for d in data["doors"] if "plate" in d}


def test_truth_labels_are_the_true_pose_and_the_plates_the_mission_read(recorded):
    run = read_recording(recorded["truth"])
    labels = frame_labels(run, default_world())
    assert [x["seq"] for x in labels] == [f.seq for f in run.frames]
    assert all(x["labels"] == "truth" for x in labels)
    truth = {p.t_s: p.pose for p in run.poses["/truth"]}
    events = {e.seq: e for e in run.events if e.seq is not None}
    texts = _plate_texts()
    for label in labels:
        event = events[label["seq"]]
        assert label["role"] == event.kind and label["image"] == f"run_{label['seq']:05d}.jpg"
        pose = truth[label["t_s"]]  # virtual time: a frame's time is its tick's
        if event.kind == "look":  # along the corridor: the camera's heading and offset
            assert label["heading_deg"] == pytest.approx(math.degrees(pose.yaw_rad), abs=1e-9)
            assert label["offset_m"] == pytest.approx(pose.y_m, abs=1e-12)
            assert label["roll_deg"] == pytest.approx(0, abs=1e-9)
            assert label["pitch_deg"] == pytest.approx(0, abs=1e-9)
        else:  # facing the door it read: its plate, where the mission found it
            assert "heading_deg" not in label
            assert label["door"] == event.data["door"] == "L2"
            assert label["text"] == texts["L2"] and label["visible"] is True
            error = np.linalg.norm(np.subtract(label["corners"], event.data["corners"]), axis=1)
            assert np.median(error) < 1.5
    assert recorded_mount(run.path) == pytest.approx(CameraMount())


def test_map_labels_come_from_the_fused_pose_once_centred(recorded):
    run = read_recording(recorded["map"])
    labels = frame_labels(run, default_world())
    centred = next(e.t_s for e in run.events if e.kind == "centred")
    estimate = {p.t_s: p.pose for p in run.poses["/estimate"]}
    events = {e.seq: e for e in run.events if e.seq is not None}
    before = [x for x in labels if x["t_s"] < centred]
    assert before and all(x["labels"] == "none" and "heading_deg" not in x for x in before)
    assert all(x["visible"] is False and "corners" not in x for x in before)
    after = [x for x in labels if x["t_s"] >= centred]
    assert after and all(x["labels"] == "map" for x in after)
    for label in after:
        pose = estimate[label["t_s"]]
        if events[label["seq"]].kind == "look":
            assert label["heading_deg"] == pytest.approx(math.degrees(pose.yaw_rad), abs=1e-9)
            assert label["offset_m"] == pytest.approx(pose.y_m, abs=1e-12)
            assert "roll_deg" not in label and "pitch_deg" not in label
        else:  # the plate from the fused pose: within the pose's error of the mission's find
            corners = events[label["seq"]].data["corners"]
            assert label["text"] == _plate_texts()["L2"]
            error = np.linalg.norm(np.subtract(label["corners"], corners), axis=1)
            assert np.median(error) < 10


def _tiny_recording(path: Path, mount: CameraMount, poses: list[Pose]) -> Path:
    """A recording of one grey frame per pose, each with its /truth, and the mount's
    transform (no mission)."""
    with Recording.open(path, start_unix_ns=START_NS) as rec:
        rec.calibration(THESIS_CAMERA)
        rec.transform(0.0, "base_link", "camera", mount.T_base_cam())
        for seq, pose in enumerate(poses):
            t = 0.5 * seq
            rec.pose("/truth", t, pose)
            rec.image(t, np.full((480, 640, 3), 128, np.uint8), seq)
    return path


def test_the_recorded_mount_turns_the_labels(tmp_path):
    """A camera rolled, pitched, turned and set off the centre: labels by the formulas of the
    simulator's data sets (heading = yaw + mount yaw; offset = the camera's y), looking back
    from -x and to the camera's left; a frame facing a wall has none."""
    mount = CameraMount(0.1, 0.05, 1.1, math.radians(2), math.radians(3), math.radians(1))
    poses = [Pose(1.0, 0.2, 0.1), Pose(3.0, -0.3, math.pi - 0.05), Pose(2.0, 0.0, math.pi / 2)]
    path = _tiny_recording(tmp_path / "run.mcap", mount, poses)
    found = recorded_mount(path)
    for name in ("x_m", "y_m", "z_m", "roll_rad", "pitch_rad", "yaw_rad"):
        assert getattr(found, name) == pytest.approx(getattr(mount, name), abs=1e-12)
    ahead, back, wall = frame_labels(read_recording(path))
    _, y, yaw = poses[0]
    assert ahead["heading_deg"] == pytest.approx(math.degrees(yaw) + 1.0)
    assert ahead["offset_m"] == pytest.approx(y + 0.1 * math.sin(yaw) + 0.05 * math.cos(yaw))
    assert ahead["roll_deg"] == pytest.approx(2.0) and ahead["pitch_deg"] == pytest.approx(3.0)
    _, y, yaw = poses[1]
    assert back["heading_deg"] == pytest.approx(math.degrees(yaw - math.pi) + 1.0)
    assert back["offset_m"] == pytest.approx(-(y + 0.1 * math.sin(yaw) + 0.05 * math.cos(yaw)))
    assert "heading_deg" not in wall and wall["role"] == "frame"


def test_a_recording_without_a_mount_takes_the_default(tmp_path, recorded):
    path = copy_recording(recorded["truth"], tmp_path / "run.mcap", keep=lambda t, m: t != "/tf")
    assert recorded_mount(path) == CameraMount()


# --- inputs ------------------------------------------------------------------------------------


def test_a_folder_of_two_recordings_evaluates_both(recorded, tmp_path, capsys):
    frames = len(read_recording(recorded["truth"]).frames)
    assert recordings_in(recorded["both"]) == (recorded["map"], recorded["truth"])
    out = tmp_path / "eval"
    argv = ["eval", "positioning", str(recorded["both"]), "--out", str(out), "--workers", "1"]
    assert main([*argv, "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["images"] == 2 * frames
    names = [r["image"] for r in json.loads((out / "results.json").read_text())["images"]]
    assert names == [f"map_run_{i:05d}.jpg" for i in range(frames)] + [
        f"truth_run_{i:05d}.jpg" for i in range(frames)
    ]


def test_a_folder_of_images_is_read_as_before(tmp_path):
    cv2.imwrite(str(tmp_path / "a.png"), np.zeros((480, 640, 3), np.uint8))
    (tmp_path / "old.mcap").write_bytes(b"")  # beside images: the folder is an image folder
    assert recordings_in(tmp_path) is None
    assert [i.name for i in read_items(tmp_path, ())] == ["a.png"]


def test_the_items_images_live_as_long_as_the_items(recorded):
    items = read_items(recorded["truth"], ())
    folder = items[0].path.parent
    assert all(i.path.is_file() for i in items)
    del items
    assert not folder.exists()


# --- errors ------------------------------------------------------------------------------------


def test_a_file_that_is_not_mcap_is_one_error_line(tmp_path, capsys):
    notes = tmp_path / "run.mcap"
    notes.write_text("notes, not a recording\n")
    assert main(["eval", "positioning", str(notes), "--out", str(tmp_path / "o")]) == 1
    assert "not an MCAP file" in one_error_line(capsys)


def test_a_recording_without_frames_is_one_error_line(recorded, tmp_path, capsys):
    path = copy_recording(
        recorded["truth"], tmp_path / "run.mcap", keep=lambda t, m: t != "/camera/image"
    )
    assert main(["eval", "doorplates", str(path), "--out", str(tmp_path / "o")]) == 1
    assert "without camera frames" in one_error_line(capsys)
    with pytest.raises(RecordError, match="without camera frames"):
        read_items(path, ())


def test_a_frame_neither_jpeg_nor_png_is_named(recorded, tmp_path):
    def gif(topic: str, data: bytes) -> bytes:
        if topic != "/camera/image":
            return data
        msg = json.loads(data)
        msg["data"] = "R0lGODlhAQABAAAAACw="  # GIF89a...
        return json.dumps(msg).encode()

    path = copy_recording(recorded["truth"], tmp_path / "run.mcap", change=gif)
    with pytest.raises(RecordError, match=r"frame 0 at 0\.000 s is neither JPEG nor PNG"):
        read_items(path, ())


def test_export_into_a_non_empty_folder_is_refused_unless_forced(recorded, tmp_path, capsys):
    frames = tmp_path / "frames"
    frames.mkdir()
    (frames / "mine.txt").write_text("a file of mine")
    argv = ["export", str(recorded["truth"]), "--frames", str(frames)]
    assert main(argv) == 1
    assert "not empty" in one_error_line(capsys) and (frames / "mine.txt").exists()
    assert main([*argv, "--force"]) == 1  # not mailbot's: never replaced
    assert "mailbot did not write" in one_error_line(capsys)
    (frames / "mine.txt").unlink()
    assert main(argv) == 0  # empty: taken
    capsys.readouterr()
    assert main(argv) == 1  # an earlier export: only with --force
    assert "not empty" in one_error_line(capsys)
    assert main([*argv, "--force"]) == 0
    assert "wrote" in capsys.readouterr().out
    assert len((frames / "labels.jsonl").read_text().splitlines()) == len(
        list(frames.glob("*.jpg"))
    )


def _map_text(change: Callable[[str], str]) -> str:
    return change(CORRIDOR.read_text(encoding="utf-8"))


def test_a_map_without_the_recorded_doors_is_one_error_line(recorded, tmp_path, capsys):
    other = tmp_path / "other.toml"
    other.write_text(_map_text(lambda t: t.replace('"L2"', '"L9"')), encoding="utf-8")
    argv = ["eval", "doorplates", str(recorded["truth"]), "--out", str(tmp_path / "o")]
    assert main([*argv, "--map", str(other)]) == 1
    err = one_error_line(capsys)
    assert "does not fit the map" in err and "door(s) L2" in err and "--map" in err


def test_a_map_of_other_people_does_not_fit(recorded):
    world = default_world()
    people = tuple(
        p if p.name != "Álvaro Muñoz" else type(p)("Otro Nombre", p.title, p.room)
        for p in world.people
    )
    from dataclasses import replace

    with pytest.raises(WorldError, match="it read Álvaro Muñoz on the plates, who are not"):
        check_fits(read_recording(recorded["truth"]), replace(world, people=people))


def test_poses_outside_the_maps_corridor_do_not_fit(tmp_path):
    path = _tiny_recording(tmp_path / "run.mcap", CameraMount(), [Pose(9.0, 0.0, 0.0)])
    with pytest.raises(WorldError, match=r"/truth at 0.00 s is x 9.00 m.*outside the map"):
        export_frames(path, tmp_path / "frames", load_world(CORRIDOR))


def test_a_recording_of_another_camera_is_refused(recorded, tmp_path, capsys):
    from dataclasses import replace

    camera = tmp_path / "camera.json"
    replace(THESIS_CAMERA, fx=600.0).save_json(camera)
    argv = ["eval", "positioning", str(recorded["truth"]), "--out", str(tmp_path / "o")]
    assert main([*argv, "--camera", str(camera)]) == 1
    assert "taken with the camera 640 x 480 px, fx 677.852" in one_error_line(capsys)
    with pytest.raises(DatasetError, match="--camera"):
        read_items(recorded["truth"], (), camera=replace(THESIS_CAMERA, fx=600.0))


def test_export_of_a_folder_without_recordings_is_named(tmp_path):
    cv2.imwrite(str(tmp_path / "a.png"), np.zeros((4, 4, 3), np.uint8))
    with pytest.raises(DatasetError, match="no recording"):
        export_frames(tmp_path, tmp_path.parent / "frames-out")


def test_a_copy_keeps_what_it_is_told(recorded, tmp_path):
    """The test helper itself: a copy without /truth reads as the recording less /truth."""
    a, b = read_recording(recorded["truth"]), read_recording(recorded["map"])
    assert "/truth" in a.poses and "/truth" not in b.poses
    assert [f.data for f in a.frames] == [f.data for f in b.frames]
    assert a.events == b.events and a.metadata == b.metadata
    shutil.copy(recorded["truth"], tmp_path / "same.mcap")
    assert read_recording(tmp_path / "same.mcap").frames == a.frames
