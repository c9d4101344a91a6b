"""Bad files and bad output folders through every command (issue 11, items 7-9, 11-13).

Images with a name that is not UTF-8, images too large to decode, truncated ones, 1 x 1 ones;
labels that name files outside their folder; ``--out`` naming a file, a folder mailbot did not
write, a place that cannot be written; runs interrupted halfway. Each command must answer with
one ``error:`` line naming the file and what to do (or, for a good file of an odd name, do its
work), and leave no half-written folder behind.

A name that is not UTF-8 once crashed OpenCV (a segfault): those commands run in a process of
their own, so that a relapse fails the test instead of ending the test run.
"""

import csv
import json
import os
import shutil
import struct
import subprocess
import sys
import zlib
from pathlib import Path

import cv2
import numpy as np
import pytest

from navigation.cli.main import main
from navigation.errors import DatasetError
from navigation.eval.dataset import read_dataset
from navigation.io import MARKER
from navigation.sim.datasets.corridor import write_render_dataset
from vision.camera import THESIS_CAMERA

ROOT = Path(__file__).resolve().parent.parent
BAD_NAME = b"bad\xff\xfe.png"
SHOWN = "bad\\xff\\xfe.png"  # how a message prints it


def mailbot(*argv, cwd: Path | None = None) -> subprocess.CompletedProcess:
    """``mailbot ARGV`` in a process of its own (arguments may be bytes: any file name)."""
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    return subprocess.run(
        [sys.executable, "-m", "navigation.cli.entry", *argv],
        capture_output=True,
        timeout=600,
        env=env,
        cwd=cwd,
    )


def one_error_line(code: int, err: str) -> str:
    """The command failed with exactly one line on stderr, an ``error:`` one."""
    assert code == 1, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), err
    return lines[0]


def run(capfd, *argv) -> tuple[int, str, str]:
    """``mailbot ARGV`` here; what reached file descriptors 1 and 2 (libraries included)."""
    code = main([str(a) for a in argv])
    out, err = capfd.readouterr()
    return code, out, err


def huge_png(path: Path, width: int = 20000, height: int = 20000) -> Path:
    """A file that says it is a 20000 x 20000 PNG (1.2 GB decoded) in a few bytes."""

    def chunk(kind: bytes, body: bytes) -> bytes:
        crc = zlib.crc32(kind + body)
        return struct.pack(">I", len(body)) + kind + body + struct.pack(">I", crc)

    ihdr = struct.pack(">IIBBBBB", width, height, 8, 2, 0, 0, 0)
    data = chunk(b"IHDR", ihdr) + chunk(b"IDAT", zlib.compress(b"\0")) + chunk(b"IEND", b"")
    path.write_bytes(b"\x89PNG\r\n\x1a\n" + data)
    return path


@pytest.fixture(scope="module")
def plates(tmp_path_factory) -> Path:
    """Two simulated doorplate views (640 x 480) with labels."""
    out = tmp_path_factory.mktemp("plates") / "set"
    write_render_dataset("doorplates", out, 1, 4)
    return out


@pytest.fixture(scope="module")
def photo(plates) -> Path:
    """A good 640 x 480 JPEG photograph."""
    path = plates.parent / "photo.jpg"
    cv2.imwrite(str(path), cv2.imread(str(plates / "doorplates_0000.png")))
    return path


@pytest.fixture(scope="module")
def camera(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("camera") / "camera.json"
    THESIS_CAMERA.save_json(path)
    return path


@pytest.fixture(scope="module")
def model(tmp_path_factory, texture_train) -> Path:
    path = tmp_path_factory.mktemp("model") / "m.npz"
    classes = ["--class", f"floor={texture_train / 'floor'}"]
    classes += ["--class", f"ceiling={texture_train / 'ceiling'}"]
    assert main(["texture", "train", *classes, "--model", str(path)]) == 0
    return path


@pytest.fixture
def no_decoding(monkeypatch):
    def refuse(*args, **kwargs):
        pytest.fail("an image was decoded that its header should have refused")

    monkeypatch.setattr(cv2, "imdecode", refuse)


def image_commands(image: Path, folder: Path, texture_train: Path, model: Path, camera: Path):
    """Every command that reads an image, on ``image`` (alone in ``folder``)."""
    ceiling = f"ceiling={texture_train / 'ceiling'}"
    return {
        "read": ["read", image, "--engine", "template"],
        "texture classify": ["texture", "classify", image, "--model", model],
        "texture report": [
            "texture",
            "report",
            "--class",
            f"floor={folder}",
            "--class",
            ceiling,
            "--out",
            folder.parent / "report",
        ],
        "calibrate": ["calibrate", image, image, image, "--out", folder.parent / "cal"],
        "measure": [
            "measure",
            image,
            "--camera",
            camera,
            "--distance-m",
            "1",
            "--points",
            "1,1",
            "2,2",
        ],
        "eval doorplates": [
            "eval",
            "doorplates",
            folder,
            "--out",
            folder.parent / "ev",
            "--engine",
            "template",
            "--workers",
            "1",
        ],
        "eval positioning": [
            "eval",
            "positioning",
            folder,
            "--out",
            folder.parent / "ev",
            "--workers",
            "1",
        ],
    }


COMMANDS = (
    "read",
    "texture classify",
    "texture report",
    "calibrate",
    "measure",
    "eval doorplates",
    "eval positioning",
)


# --- a name that is not UTF-8 -----------------------------------------------------------------


@pytest.mark.parametrize(
    "command",
    ["read", "texture classify", "texture report", "eval doorplates", "eval positioning"],
)
def test_a_name_that_is_not_utf8_is_read_in_every_command(
    command, tmp_path, photo, texture_train, model, camera
):
    folder = tmp_path / "floor"
    folder.mkdir()
    name = os.fsencode(folder) + b"/" + BAD_NAME
    source = texture_train / "floor" / "floor_0000.png" if "texture" in command else photo
    shutil.copyfile(source, os.fsdecode(name))
    argv = image_commands(Path(os.fsdecode(name)), folder, texture_train, model, camera)[command]
    done = mailbot(*(os.fsencode(a) for a in argv), cwd=tmp_path)
    err = done.stderr.decode("utf-8", "replace")
    assert done.returncode == 0, err  # not -11: no segfault
    assert "Traceback" not in err
    if command in ("read", "texture classify"):
        assert SHOWN in done.stdout.decode("utf-8")


# --- too large to decode ----------------------------------------------------------------------


@pytest.mark.parametrize("command", COMMANDS)
def test_a_huge_image_is_refused_before_decoding(
    command, tmp_path, texture_train, model, camera, capfd, no_decoding
):
    folder = tmp_path / "in"
    folder.mkdir()
    image = huge_png(folder / "huge.png")
    code, _, err = run(capfd, *image_commands(image, folder, texture_train, model, camera)[command])
    line = one_error_line(code, err)
    assert f"{image}: 20000 x 20000 px (400,000,000 pixels), above the limit of 50,000,000" in line
    assert "raise [io] max_image_pixels" in line


def test_the_limit_is_the_configurations(tmp_path, photo, capfd):
    config = tmp_path / "m.toml"
    config.write_text("[io]\nmax_image_pixels = 300000\n", encoding="utf-8")
    code, _, err = run(capfd, "--config", config, "read", photo, "--engine", "template")
    assert "above the limit of 300,000 ([io] max_image_pixels)" in one_error_line(code, err)


@pytest.mark.parametrize(("value", "words"), [(0, "at least 1"), (1 << 31, "at most")])
def test_the_limit_has_a_range(tmp_path, capfd, value, words):
    config = tmp_path / "m.toml"
    config.write_text(f"[io]\nmax_image_pixels = {value}\n", encoding="utf-8")
    code, _, err = run(capfd, "--config", config, "config")
    line = one_error_line(code, err)
    assert "m.toml" in line and "[io] max_image_pixels" in line and words in line


# --- truncated, missing, too small ------------------------------------------------------------


@pytest.mark.parametrize("command", COMMANDS)
def test_a_truncated_jpeg_is_refused_without_library_noise(
    command, tmp_path, photo, texture_train, model, camera, capfd
):
    folder = tmp_path / "in"
    folder.mkdir()
    image = folder / "half.jpg"
    data = photo.read_bytes()
    image.write_bytes(data[: len(data) // 2])
    code, _out, err = run(
        capfd, *image_commands(image, folder, texture_train, model, camera)[command]
    )
    line = one_error_line(code, err)  # nothing from libjpeg beside it
    assert f"{image}: not a readable image: the file is truncated" in line
    assert not (tmp_path / "report").exists() and not (tmp_path / "ev").exists()


def test_a_missing_image_is_no_such_file(tmp_path, capfd):
    code, _, err = run(capfd, "read", tmp_path / "gone.png")
    assert (
        one_error_line(code, err) == f"error: {tmp_path / 'gone.png'}: no such file; check the path"
    )


@pytest.mark.parametrize(
    "command", ["read", "texture report", "eval doorplates", "eval positioning"]
)
def test_a_1x1_image_in_a_folder_is_named(command, tmp_path, texture_train, model, camera, capfd):
    folder = tmp_path / "in"
    folder.mkdir()
    image = folder / "dot.png"
    cv2.imwrite(str(image), np.zeros((1, 1), np.uint8))
    code, _, err = run(capfd, *image_commands(image, folder, texture_train, model, camera)[command])
    assert str(image) in one_error_line(code, err)


# --- labels name files inside their folder ----------------------------------------------------


def _labelled(tmp_path: Path, *names: str) -> Path:
    folder = tmp_path / "set"
    folder.mkdir(exist_ok=True)
    cv2.imwrite(str(folder / "a.png"), np.zeros((4, 4), np.uint8))
    lines = [json.dumps({"image": n}) for n in names]
    (folder / "labels.jsonl").write_text("\n".join(lines) + "\n", encoding="utf-8")
    return folder


@pytest.mark.parametrize(
    ("name", "words"),
    [
        ("/etc/passwd", "/etc/passwd is an absolute path"),
        ("../outside.png", r"leads out of .*set \('\.\.'\)"),
        ("a/../../outside.png", r"leads out of"),
        ("a\0.png", "'a\\\\x00.png' is not a usable name"),
    ],
)
def test_a_label_naming_a_file_outside_its_folder_is_refused(tmp_path, name, words):
    (tmp_path / "outside.png").write_bytes(b"not for the report")
    folder = _labelled(tmp_path, "a.png", name)
    with pytest.raises(DatasetError, match=rf"labels\.jsonl:2: the image .*{words}"):
        read_dataset(folder, ())


def test_a_label_through_a_link_out_of_the_folder_is_refused(tmp_path):
    cv2.imwrite(str(tmp_path / "elsewhere.png"), np.zeros((4, 4), np.uint8))
    folder = _labelled(tmp_path, "link.png")
    (folder / "link.png").symlink_to(tmp_path / "elsewhere.png")
    with pytest.raises(DatasetError, match=r"link\.png is, through a symbolic link, .*elsewhere"):
        read_dataset(folder, ())
    (folder / "labels.jsonl").unlink()  # unlabelled: every image of the folder, links too
    with pytest.raises(DatasetError, match="copy the file into the folder, or give"):
        read_dataset(folder, ())


def test_links_and_subfolders_inside_the_folder_are_taken(tmp_path):
    folder = _labelled(tmp_path, "a.png", "sub/b.png", "again.png")
    (folder / "sub").mkdir()
    cv2.imwrite(str(folder / "sub" / "b.png"), np.zeros((4, 4), np.uint8))
    (folder / "again.png").symlink_to(folder / "a.png")
    assert [i.name for i in read_dataset(folder, ())] == ["a.png", "sub/b.png", "again.png"]


# --- --out: checked before the work -----------------------------------------------------------


def out_commands(out: Path, plates: Path, texture_train: Path, photo: Path) -> dict:
    """Every command that writes a run folder, to ``out``."""
    classes = [
        "--class",
        f"floor={texture_train / 'floor'}",
        "--class",
        f"ceiling={texture_train / 'ceiling'}",
    ]
    return {
        "sim dataset": ["sim", "dataset", "--kind", "texture", "--frames", "1", "--out", out],
        "eval positioning": ["eval", "positioning", plates, "--out", out, "--workers", "1"],
        "eval doorplates": ["eval", "doorplates", plates, "--out", out, "--workers", "1"],
        "texture report": ["texture", "report", *classes, "--out", out],
        "calibrate": ["calibrate", photo, "--out", out],
        "simulate": ["simulate", "--out", out],
    }


OUT_COMMANDS = (
    "sim dataset",
    "eval positioning",
    "eval doorplates",
    "texture report",
    "calibrate",
    "simulate",
)


@pytest.mark.parametrize("command", OUT_COMMANDS)
def test_out_naming_a_file_is_refused_before_the_work(
    command, tmp_path, plates, texture_train, photo, capfd, monkeypatch
):
    out = tmp_path / "taken"
    out.write_text("a file", encoding="utf-8")
    monkeypatch.setattr(cv2, "imdecode", lambda *a: pytest.fail("work began"))
    code, stdout, err = run(capfd, *out_commands(out, plates, texture_train, photo)[command])
    assert f"{out}: is a file, not a folder" in one_error_line(code, err)
    assert out.read_text(encoding="utf-8") == "a file" and stdout == ""


@pytest.mark.parametrize("command", OUT_COMMANDS)
def test_out_that_cannot_be_created_is_found_before_the_work(
    command, tmp_path, plates, texture_train, photo, capfd, monkeypatch
):
    (tmp_path / "file").write_text("in the way", encoding="utf-8")
    out = tmp_path / "file" / "out"
    monkeypatch.setattr(cv2, "imdecode", lambda *a: pytest.fail("work began"))
    code, stdout, err = run(capfd, *out_commands(out, plates, texture_train, photo)[command])
    assert f"{out}: cannot create the folder" in one_error_line(code, err)
    assert stdout == ""  # simulate: no "delivering to ..."


@pytest.mark.parametrize("command", OUT_COMMANDS)
def test_out_naming_a_folder_mailbot_did_not_write_is_refused_and_left_alone(
    command, tmp_path, plates, texture_train, photo, capfd
):
    out = tmp_path / "mine"
    out.mkdir()
    (out / "notes.txt").write_text("keep me", encoding="utf-8")
    code, _, err = run(capfd, *out_commands(out, plates, texture_train, photo)[command])
    assert f"{out}: a folder that mailbot did not write" in one_error_line(code, err)
    assert [p.name for p in out.iterdir()] == ["notes.txt"]


def test_an_evaluation_refuses_to_replace_the_data_set_it_reads(tmp_path, capfd):
    data = tmp_path / "set"
    write_render_dataset("positioning", data, 1, 0)
    before = sorted(p.name for p in data.iterdir())
    code, _, err = run(capfd, "eval", "positioning", data, "--out", data, "--workers", "1")
    assert f"{data}: holds " in one_error_line(code, err)
    assert sorted(p.name for p in data.iterdir()) == before


# --- whole or not at all ------------------------------------------------------------------------


def _rows(path: Path) -> int:
    with path.open(encoding="utf-8", newline="") as file:
        return sum(1 for _ in csv.reader(file)) - 1


def test_a_reused_report_folder_holds_one_run(tmp_path, texture_train, texture_test, capfd):
    out = tmp_path / "rep"
    floor, ceiling = texture_train / "floor", texture_train / "ceiling"
    argv = ["texture", "report", "--class", f"floor={floor}", "--class", f"ceiling={ceiling}"]
    assert run(capfd, *argv, "--out", out)[0] == 0
    first = json.loads((out / "report.json").read_text(encoding="utf-8"))["n_samples"]
    assert run(capfd, *argv, "--block", "64", "--out", out)[0] == 0
    second = json.loads((out / "report.json").read_text(encoding="utf-8"))["n_samples"]
    assert first == 4 * (640 // 32) * (480 // 32)  # four photographs, 32 px blocks
    assert second == 4 * (640 // 64) * (480 // 64) == _rows(out / "samples.csv")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["rep"]


def test_an_interrupted_report_leaves_the_earlier_one_whole(tmp_path, texture_train, capfd):
    out = tmp_path / "rep"
    floor, ceiling = texture_train / "floor", texture_train / "ceiling"
    argv = ["texture", "report", "--class", f"floor={floor}", "--class", f"ceiling={ceiling}"]
    assert run(capfd, *argv, "--out", out)[0] == 0
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    import texture.report

    def interrupted(*args):
        raise KeyboardInterrupt  # Ctrl-C after the tables and figures, before report.md

    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(texture.report, "_markdown", interrupted)
        code, _, err = run(capfd, *argv, "--block", "64", "--out", out)
    assert code == 130 and err.strip() == "error: interrupted"
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["rep"]


def test_an_interrupted_evaluation_leaves_the_earlier_one_whole(tmp_path, plates, capfd):
    out = tmp_path / "ev"
    argv = ["eval", "positioning", plates, "--out", out, "--workers", "1"]
    assert run(capfd, *argv)[0] == 0
    before = {p.relative_to(out): p.read_bytes() for p in out.rglob("*") if p.is_file()}
    import navigation.eval.positioning

    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(navigation.eval.positioning, "_index_html", lambda *a: 1 / 0)
        with pytest.raises(ZeroDivisionError):
            main([str(a) for a in argv])
    after = {p.relative_to(out): p.read_bytes() for p in out.rglob("*") if p.is_file()}
    assert after == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["ev"]


def test_a_second_data_set_replaces_the_first_one_whole(tmp_path, capfd):
    out = tmp_path / "set"
    base = ["sim", "dataset", "--kind", "positioning", "--out", out]
    assert run(capfd, *base, "--frames", "3", "--seed", "1")[0] == 0
    assert run(capfd, *base, "--frames", "1", "--seed", "2")[0] == 0
    labels = (out / "labels.jsonl").read_text(encoding="utf-8").splitlines()
    images = sorted(p.name for p in out.glob("*.png"))
    assert [json.loads(x)["image"] for x in labels] == images == ["positioning_0000.png"]
    assert json.loads((out / MARKER).read_text(encoding="utf-8"))["command"] == "sim dataset"


# --- single output files ----------------------------------------------------------------------


def test_classify_out_names_the_png_it_replaces_whole(tmp_path, texture_train, model, capfd):
    image = texture_train / "floor" / "floor_0000.png"
    png = tmp_path / "map.png"
    png.write_bytes(b"an earlier map")
    assert run(capfd, "texture", "classify", image, "--model", model, "--out", png)[0] == 0
    assert cv2.imread(str(png)) is not None
    assert [p.name for p in tmp_path.iterdir()] == ["map.png"]


def test_classify_out_naming_a_folder_is_refused_before_the_work(
    tmp_path, texture_train, model, capsys
):
    image = texture_train / "floor" / "floor_0000.png"
    code = main(["texture", "classify", str(image), "--model", str(model), "--out", str(tmp_path)])
    line = one_error_line(code, capsys.readouterr().err)
    assert f"--out {tmp_path}: is a folder; give the name of the PNG file" in line
    assert f"{tmp_path / 'floor_0000_classes.png'}" in line
    assert list(tmp_path.iterdir()) == []


def test_classify_out_without_png_is_refused_before_the_work(
    tmp_path, texture_train, model, capsys
):
    image = texture_train / "floor" / "floor_0000.png"
    code = main(
        ["texture", "classify", str(image), "--model", str(model), "--out", str(tmp_path / "m")]
    )
    err = capsys.readouterr().err
    assert "--out" in one_error_line(code, err) and "ending in .png" in err
    assert list(tmp_path.iterdir()) == []


def test_train_model_naming_a_folder_is_refused_before_training(tmp_path, texture_train, capsys):
    folder = tmp_path / "models"
    folder.mkdir()
    classes = [
        "--class",
        f"floor={texture_train / 'floor'}",
        "--class",
        f"ceiling={texture_train / 'ceiling'}",
    ]
    code = main(["texture", "train", *classes, "--model", str(folder)])
    assert f"--model {folder}: is a folder" in one_error_line(code, capsys.readouterr().err)


def test_mission_diagram_out_naming_a_folder_is_refused(tmp_path, capsys):
    code = main(["mission", "diagram", "--out", str(tmp_path)])
    assert f"--out {tmp_path}: is a folder" in one_error_line(code, capsys.readouterr().err)
