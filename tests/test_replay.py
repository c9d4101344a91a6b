"""``mailbot replay`` (:mod:`navigation.eval.replay`) over a recorded simulated delivery: the
same code agrees with every recorded look and read; another OCR engine than the recorded one
(the configuration sets no perception threshold, so the engine is the switch) shows exactly
the reads it changes, which are found here by reading the frames with that engine directly;
frames recorded as JPEG are flagged; frames the recorder dropped are reported, not replayed;
and every error branch is one line and exit code 1.

The delivery is recorded with lossless (PNG) frames, so that the replay sees the pixels the
mission decided on (:func:`test_eval_recordings.record_delivery`).
"""

import json
from pathlib import Path

import cv2
import numpy as np
import pytest
from test_eval_recordings import alvaro, copy_recording, one_error_line, record_delivery

from navigation.cli.main import main
from navigation.errors import RecordError, UsageError
from navigation.eval.replay import ReplayTolerances, replay_recording
from navigation.io import MARKER
from navigation.perception.plates import PlateReader, directory_from_world
from navigation.record.reader import read_recording
from navigation.world import default_world

ROOT = Path(__file__).resolve().parent.parent


@pytest.fixture(scope="module")
def lossless(tmp_path_factory) -> Path:
    """A delivery to door L2 read with tesseract, its frames recorded as PNG."""
    path = tmp_path_factory.mktemp("replay") / "run.mcap"
    record_delivery(
        path, alvaro(), engine="tesseract", lossless=True, metadata={"engine": "tesseract"}
    )
    return path


def replay_cli(capsys, *argv: str) -> tuple[int, dict]:
    code = main(["replay", *argv, "--workers", "1", "--json"])
    return code, json.loads(capsys.readouterr().out)


def test_the_same_code_agrees_with_every_look_and_read(lossless, tmp_path, capsys):
    run = read_recording(lossless)
    looks = sum(e.kind == "look" for e in run.events)
    reads = sum(e.kind == "read" for e in run.events)
    assert looks > 5 and reads >= 3
    out = tmp_path / "replay"
    code, result = replay_cli(capsys, str(lossless), "--out", str(out))
    assert code == 0
    assert result["frames_lossless"] is True and result["engine"] == "tesseract"
    s = result["summary"]
    assert (s["look"]["agree"], s["look"]["compared"]) == (looks, looks)
    assert (s["read"]["agree"], s["read"]["compared"]) == (reads, reads)
    assert s["all"]["agreement"] == 1.0 and result["disagreements"] == []
    saved = json.loads((out / "replay.json").read_text(encoding="utf-8"))
    assert len(saved["comparisons"]) == looks + reads
    assert all(c["agrees"] for c in saved["comparisons"])
    assert {c["kind"] for c in saved["comparisons"]} == {"look", "read"}
    report = (out / "report.md").read_text(encoding="utf-8")
    assert f"| all | {looks + reads} | {looks + reads} | 100.0 % |" in report
    assert "None: every decision replayed as it was recorded" in report
    assert not (out / "frames").exists()


def test_another_engine_shows_exactly_the_reads_it_changes(lossless, tmp_path, capsys):
    run = read_recording(lossless)
    frames = {f.seq: f for f in run.frames}
    reader = PlateReader(directory_from_world(default_world()), "template")
    expected = {}
    for e in (e for e in run.events if e.kind == "read"):
        got = reader.read(frames[e.seq].image)
        person = got.match.person.name if got.match and got.match.person else None
        fields = {
            name
            for name, mine, theirs in (
                ("kind", got.kind.value, e.data["kind"]),
                ("text", got.text, e.data["text"]),
                ("person", person, e.data["person"]),
            )
            if mine != theirs
        }
        if fields:
            expected[e.seq] = (fields, got.text)
    assert expected, "template reads these plates as tesseract does: pick another delivery"
    out = tmp_path / "replay"
    code, result = replay_cli(capsys, str(lossless), "--engine", "template", "--out", str(out))
    assert code == 3
    listed = {d["seq"]: d for d in result["disagreements"]}
    assert set(listed) == set(expected)
    for seq, (fields, text) in expected.items():
        d = listed[seq]
        assert d["kind"] == "read" and d["t_s"] == frames[seq].t_s
        named = {x["field"] for x in d["differences"]}
        assert fields <= named <= fields | {"score"}  # the plate is found where it was
        assert d["replayed"]["text"] == text and "corners" not in named
        assert (out / "frames" / f"read_{seq:05d}.png").is_file()
    s = result["summary"]
    assert s["look"]["agree"] == s["look"]["compared"]  # the engine reads; it does not look
    reads = s["read"]["compared"]
    assert s["read"]["agree"] == reads - len(expected)
    report = (out / "report.md").read_text(encoding="utf-8")
    assert all(f"frames/read_{seq:05d}.png" in report for seq in expected)
    picture = cv2.imread(str(out / "frames" / f"read_{min(expected):05d}.png"))
    assert picture.shape[0] > 480 and picture.shape[1] == 640  # the frame and its band


def test_the_text_lists_each_disagreement_with_its_frame(lossless, capsys):
    code = main(["replay", str(lossless), "--engine", "template", "--workers", "1"])
    out = capsys.readouterr().out
    assert code == 3
    assert out.startswith(f"replayed {lossless} (map corridor.toml, engine template, frames PNG)")
    assert "  read frame " in out and " -> " in out and "note:" not in out


def test_jpeg_frames_are_flagged(lossless, tmp_path, capsys):
    def jpeg(topic: str, data: bytes) -> bytes:
        if topic != "/camera/image":
            return data
        import base64

        msg = json.loads(data)
        png = np.frombuffer(base64.b64decode(msg["data"]), np.uint8)
        _, out = cv2.imencode(".jpg", cv2.imdecode(png, cv2.IMREAD_COLOR))
        msg.update(data=base64.b64encode(out.tobytes()).decode(), format="jpeg")
        return json.dumps(msg).encode()

    path = copy_recording(lossless, tmp_path / "run.mcap", change=jpeg)
    replay = replay_recording(path, workers=1)
    assert replay.lossless is False and replay.to_json()["frames_lossless"] is False
    main(["replay", str(path), "--workers", "1"])
    assert "note: the frames are JPEG" in capsys.readouterr().out


def test_a_frame_the_recorder_dropped_is_reported_not_replayed(lossless, tmp_path):
    run = read_recording(lossless)
    read = next(e for e in run.events if e.kind == "read")
    path = copy_recording(
        lossless,
        tmp_path / "run.mcap",
        keep=lambda t, m: not (t == "/camera/image" and m.sequence == read.seq),
    )
    replay = replay_recording(path, workers=1)
    assert replay.missing == (read.seq,) and replay.agrees
    assert read.seq not in {c.seq for c in replay.comparisons}
    assert len(replay.comparisons) == sum(e.kind in ("look", "read") for e in run.events) - 1


def test_two_workers_replay_as_one(lossless):
    one = replay_recording(lossless, workers=1)
    two = replay_recording(lossless, workers=2)
    assert [c.to_json() for c in one.comparisons] == [c.to_json() for c in two.comparisons]


# --- errors ------------------------------------------------------------------------------------


def test_a_file_that_is_not_mcap_is_one_error_line(tmp_path, capsys):
    path = tmp_path / "run.mcap"
    path.write_bytes(b"\x89PNG\r\n\x1a\n not a recording")
    assert main(["replay", str(path)]) == 1
    assert "not an MCAP file" in one_error_line(capsys)


def test_a_recording_without_frames_is_one_error_line(lossless, tmp_path, capsys):
    path = copy_recording(lossless, tmp_path / "run.mcap", keep=lambda t, m: t != "/camera/image")
    assert main(["replay", str(path)]) == 1
    assert "without camera frames" in one_error_line(capsys)


def test_a_recording_without_looks_or_reads_is_one_error_line(lossless, tmp_path, capsys):
    path = copy_recording(lossless, tmp_path / "run.mcap", keep=lambda t, m: t != "/mission")
    assert main(["replay", str(path)]) == 1
    assert "without looks or reads" in one_error_line(capsys)


def test_looks_without_the_fused_pose_are_one_error_line(lossless, tmp_path, capsys):
    path = copy_recording(lossless, tmp_path / "run.mcap", keep=lambda t, m: t != "/estimate")
    assert main(["replay", str(path)]) == 1
    assert "without the fused pose (/estimate)" in one_error_line(capsys)


def test_a_map_the_recording_does_not_fit_is_one_error_line(lossless, tmp_path, capsys):
    text = (ROOT / "navigation" / "data" / "corridor.toml").read_text(encoding="utf-8")
    other = tmp_path / "other.toml"
    other.write_text(text.replace('"L2"', '"L9"'), encoding="utf-8")
    assert main(["replay", str(lossless), "--map", str(other)]) == 1
    err = one_error_line(capsys)
    assert "does not fit the map" in err and "door(s) L2" in err


def test_an_out_folder_that_is_not_mailbots_is_refused_before_the_work(lossless, tmp_path, capsys):
    out = tmp_path / "mine"
    out.mkdir()
    (out / "notes.txt").write_text("mine")
    assert main(["replay", str(lossless), "--out", str(out)]) == 1
    assert "mailbot did not write" in one_error_line(capsys)
    assert sorted(p.name for p in out.iterdir()) == ["notes.txt"]
    assert MARKER not in {p.name for p in out.iterdir()}


def test_an_unknown_engine_in_the_metadata_is_named(lossless, tmp_path):
    path = copy_recording(lossless, tmp_path / "run.mcap", metadata={"engine": "easyocr"})
    with pytest.raises(UsageError, match="metadata's engine 'easyocr': use one of"):
        replay_recording(path, workers=1)
    with pytest.raises(UsageError, match="engine 'easyocr'"):
        replay_recording(lossless, engine="easyocr")


def test_bad_tolerances_are_named():
    with pytest.raises(UsageError, match="heading_rad = -1"):
        ReplayTolerances(heading_rad=-1)


def test_a_missing_recording_is_a_record_error(tmp_path):
    with pytest.raises(RecordError, match="cannot read the recording"):
        replay_recording(tmp_path / "none.mcap")
