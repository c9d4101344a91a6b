"""Tests of navigation.io: RunFolder, the one writer of files in run and report folders;
NewRunFolder, which writes a run folder whole or not at all; single output files."""

import json
import math
import os
import pickle
import stat
import tempfile
import threading
from pathlib import Path

import cv2
import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt
import numpy as np
import pytest

from navigation.errors import DatasetWriteError
from navigation.io import (
    MARKER,
    NewRunFolder,
    RunFolder,
    check_out_file,
    check_run_folder,
    new_file,
    read_image,
)


def test_the_folder_and_its_parents_are_created(tmp_path):
    out = RunFolder(tmp_path / "a" / "b")
    assert out.path == tmp_path / "a" / "b" and out.path.is_dir()
    assert out / "x.md" == tmp_path / "a" / "b" / "x.md"
    assert out.folder("keyframes").path.is_dir()


def test_text_is_utf8_whatever_the_locale(tmp_path):
    path = RunFolder(tmp_path).text("report.md", "DR. ÁLVARO MUÑOZ\n")
    assert path == tmp_path / "report.md"
    assert path.read_bytes() == "DR. ÁLVARO MUÑOZ\n".encode()


def test_json_keeps_accents_indents_and_ends_with_a_newline(tmp_path):
    out = RunFolder(tmp_path)
    path = out.json("a.json", {"name": "Núñez", "n": [1]})
    assert path.read_text(encoding="utf-8") == '{\n  "name": "Núñez",\n  "n": [\n    1\n  ]\n}\n'
    one = out.json("b.json", {"n": [1]}, indent=1)
    assert one.read_text(encoding="utf-8") == '{\n "n": [\n  1\n ]\n}\n'


def test_json_refuses_nan_unless_allowed(tmp_path):
    out = RunFolder(tmp_path)
    with pytest.raises(ValueError, match="Out of range float"):
        out.json("a.json", {"x": math.nan})
    path = out.json("b.json", {"x": math.nan}, allow_nan=True)
    assert path.read_text(encoding="utf-8") == '{\n  "x": NaN\n}\n'


def test_an_image_round_trips_into_a_new_subfolder(tmp_path):
    image = np.arange(48, dtype=np.uint8).reshape(4, 4, 3)
    path = RunFolder(tmp_path).image("annotated/x.png", image)
    assert path == tmp_path / "annotated" / "x.png"
    assert np.array_equal(read_image(path), image)


def test_an_image_opencv_does_not_encode_raises_naming_the_file(tmp_path, monkeypatch):
    monkeypatch.setattr(cv2, "imencode", lambda *a, **k: (False, None))
    with pytest.raises(DatasetWriteError, match=r"x\.png: OpenCV could not encode the image"):
        RunFolder(tmp_path).image("x.png", np.zeros((4, 4), np.uint8))


def test_an_image_opencv_refuses_raises_naming_the_file(tmp_path):
    with pytest.raises(DatasetWriteError, match=r"x\.nosuchformat: OpenCV could not encode") as e:
        RunFolder(tmp_path).image("x.nosuchformat", np.zeros((4, 4), np.uint8))
    assert isinstance(e.value.__cause__, cv2.error)


def test_an_image_file_that_cannot_be_written_names_it(tmp_path):
    (tmp_path / "x.png").mkdir()
    with pytest.raises(DatasetWriteError, match=r"x\.png: cannot write .*give another folder"):
        RunFolder(tmp_path).image("x.png", np.zeros((4, 4), np.uint8))


def test_an_image_of_a_name_that_is_not_utf8_is_written(tmp_path):
    image = np.arange(12, dtype=np.uint8).reshape(3, 4)
    path = RunFolder(tmp_path).image(os.fsdecode(b"bad\xff.png"), image)
    assert [os.fsencode(p.name) for p in tmp_path.iterdir()] == [b"bad\xff.png"]
    assert np.array_equal(read_image(path, colour="grey"), image)


def test_a_figure_is_saved_and_closed(tmp_path):
    fig, ax = plt.subplots()
    ax.plot([0, 1], [0, 1])
    path = RunFolder(tmp_path).figure("f.png", fig, bbox_inches="tight")
    assert cv2.imread(str(path)) is not None
    assert not plt.fignum_exists(fig.number)


def test_a_figure_that_cannot_be_saved_is_closed_all_the_same(tmp_path):
    fig, _ = plt.subplots()
    (tmp_path / "taken.png").mkdir()  # a folder where the file should go
    with pytest.raises(DatasetWriteError, match=r"taken\.png: cannot write the figure"):
        RunFolder(tmp_path).figure("taken.png", fig)
    assert not plt.fignum_exists(fig.number)


def test_a_file_where_the_folder_should_be(tmp_path):
    blocker = tmp_path / "taken"
    blocker.write_text("x")
    with pytest.raises(DatasetWriteError, match="taken: is a file, not a folder") as e:
        RunFolder(blocker)
    assert isinstance(e.value, OSError)
    with pytest.raises(DatasetWriteError, match=r"taken/below: cannot create the folder"):
        RunFolder(blocker / "below")


def test_a_text_that_cannot_be_written_names_the_file_and_a_remedy(tmp_path):
    (tmp_path / "report.md").mkdir()
    with pytest.raises(DatasetWriteError, match=r"report\.md: cannot write .*give another folder"):
        RunFolder(tmp_path).text("report.md", "x")


def test_a_finished_file_is_moved_in_by_a_rename(tmp_path):
    source = tmp_path / "beside.mcap"
    source.write_bytes(b"recorded")
    inode = source.stat().st_ino
    path = RunFolder(tmp_path / "run").move("run.mcap", source)
    assert path == tmp_path / "run" / "run.mcap" and path.read_bytes() == b"recorded"
    assert path.stat().st_ino == inode and not source.exists()  # renamed, not copied


@pytest.mark.skipif(
    not Path("/dev/shm").is_dir()
    or Path("/dev/shm").stat().st_dev == Path(tempfile.gettempdir()).stat().st_dev,
    reason="needs /dev/shm on another file system than the temporary folder",
)
def test_a_finished_file_on_another_file_system_is_copied_then_removed(tmp_path):
    with tempfile.NamedTemporaryFile(dir="/dev/shm", delete=False) as file:
        file.write(b"recorded")
    source = Path(file.name)
    path = RunFolder(tmp_path / "run").move("run.mcap", source)
    assert path.read_bytes() == b"recorded" and not source.exists()


def test_a_file_that_cannot_be_moved_in_names_it_and_stays(tmp_path):
    with pytest.raises(DatasetWriteError, match=r"nothing\.mcap: cannot move it into the run"):
        RunFolder(tmp_path / "run").move("run.mcap", tmp_path / "nothing.mcap")
    source = tmp_path / "kept.mcap"
    source.write_bytes(b"recorded")
    (tmp_path / "run" / "run.mcap").mkdir(parents=True)  # a folder where the file should go
    with pytest.raises(DatasetWriteError, match=r"kept\.mcap: cannot move it into the run"):
        RunFolder(tmp_path / "run").move("run.mcap", source)
    assert source.read_bytes() == b"recorded"


def test_a_run_folder_is_a_value_for_worker_processes(tmp_path):
    out = RunFolder(tmp_path / "run")
    again = pickle.loads(pickle.dumps(out))
    assert again == out and again.path == tmp_path / "run"


def test_the_json_it_writes_loads_back(tmp_path):
    data = {"summary": {"trials": 3, "who": "Begoña"}, "trials": [{"t_s": 1.5}]}
    path = RunFolder(tmp_path).json("trials.json", data)
    assert json.loads(path.read_text(encoding="utf-8")) == data


# --- run folders, whole or not at all ---------------------------------------------------------


def _tree(folder):
    files = (p for p in folder.rglob("*") if p.is_file())
    return {p.relative_to(folder).as_posix(): p.read_bytes() for p in files}


def _write(target, command="eval positioning", text="new", **kw):
    """One run writing report.md; while it writes, the target has not changed."""
    new = NewRunFolder(target, command, **kw)
    before = _tree(target) if target.exists() else None
    with new as out:
        written = out.text("report.md", text)
        assert written.parent == new.partial
        assert (_tree(target) if target.exists() else None) == before
    return new, written


def test_a_run_folder_appears_whole_with_its_marker(tmp_path):
    target = tmp_path / "a" / "run"
    new, written = _write(target)
    assert new.partial == target.with_name(f"run.partial-{os.getpid()}")
    assert new.final(written) == target / "report.md"
    assert (target / "report.md").read_text(encoding="utf-8") == "new"
    marker = json.loads((target / MARKER).read_text(encoding="utf-8"))
    assert marker == {"command": "eval positioning", "pid": os.getpid()}
    assert sorted(p.name for p in target.parent.iterdir()) == ["run"]


def test_an_earlier_run_of_the_same_command_is_replaced_whole(tmp_path):
    target = tmp_path / "run"
    with NewRunFolder(target, "eval positioning") as out:
        out.text("old.md", "old")
        out.image("annotated/x.png", np.zeros((2, 2), np.uint8))
    _write(target)
    assert sorted(_tree(target)) == [MARKER, "report.md"]  # nothing of the old run is left
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run"]


def test_an_empty_folder_is_taken(tmp_path):
    target = tmp_path / "made-by-hand"
    target.mkdir()
    _write(target)
    assert sorted(_tree(target)) == [MARKER, "report.md"]


def test_a_folder_mailbot_did_not_write_is_refused_and_left_alone(tmp_path):
    target = tmp_path / "photos"
    target.mkdir()
    (target / "holiday.jpg").write_bytes(b"precious")
    with pytest.raises(DatasetWriteError, match=r"photos: a folder that mailbot did not write"):
        NewRunFolder(target, "eval positioning")
    assert _tree(target) == {"holiday.jpg": b"precious"}


def test_a_run_of_another_command_is_refused_and_left_alone(tmp_path):
    target = tmp_path / "data"
    with NewRunFolder(target, "sim dataset") as out:
        out.text("labels.jsonl", "{}\n")
    before = _tree(target)
    with pytest.raises(DatasetWriteError, match=r"holds a `sim dataset` run .* `calibrate` run"):
        NewRunFolder(target, "calibrate")
    assert _tree(target) == before


def test_a_marker_that_is_not_json_is_not_taken_for_this_command(tmp_path):
    (tmp_path / MARKER).write_text("{broken", encoding="utf-8")
    with pytest.raises(DatasetWriteError, match="holds a run of mailbot, which this `k` run"):
        NewRunFolder(tmp_path, "k")


def test_a_file_is_refused_as_a_run_folder(tmp_path):
    (tmp_path / "taken").write_text("x", encoding="utf-8")
    with pytest.raises(DatasetWriteError, match="taken: is a file, not a folder"):
        NewRunFolder(tmp_path / "taken", "k")


def test_a_run_folder_that_holds_an_input_is_refused(tmp_path):
    target = tmp_path / "run"
    with NewRunFolder(target, "k") as out:
        out.text("photo.png", "input")
    with pytest.raises(DatasetWriteError, match=r"run: holds .*photo\.png, which this run reads"):
        NewRunFolder(target, "k", inputs=[target / "photo.png"])
    with pytest.raises(DatasetWriteError, match="which this run reads"):
        NewRunFolder(target, "k", inputs=[target])
    NewRunFolder(target, "k", inputs=[target / "not-there.png", tmp_path / "elsewhere"])


def test_an_error_inside_leaves_the_earlier_run_whole_and_no_half_folder(tmp_path):
    target = tmp_path / "run"
    _write(target, text="old")
    before = _tree(target)
    with (
        pytest.raises(RuntimeError, match="halfway"),
        NewRunFolder(target, "eval positioning") as out,
    ):
        out.text("report.md", "half")
        raise RuntimeError("halfway")
    assert _tree(target) == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run"]


def test_an_error_inside_a_first_run_leaves_nothing(tmp_path):
    with pytest.raises(KeyboardInterrupt), NewRunFolder(tmp_path / "run", "k") as out:
        out.text("report.md", "half")
        raise KeyboardInterrupt
    assert list(tmp_path.iterdir()) == []


def test_a_target_taken_meanwhile_keeps_the_finished_run_beside_it(tmp_path):
    target = tmp_path / "run"
    new = NewRunFolder(target, "k")
    with (
        pytest.raises(DatasetWriteError, match=r"did not write .*the finished run is in .*partial"),
        new as out,
    ):
        out.text("report.md", "done")
        target.mkdir()
        (target / "theirs.txt").write_text("someone else's", encoding="utf-8")
    assert _tree(target) == {"theirs.txt": b"someone else's"}
    assert (new.partial / "report.md").read_text(encoding="utf-8") == "done"


def test_check_finds_an_unwritable_place_before_any_work(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("x", encoding="utf-8")
    with pytest.raises(DatasetWriteError, match=r"file/out: cannot create the folder"):
        check_run_folder(blocker / "out", "k")
    check_run_folder(tmp_path / "fresh" / "out", "k")
    assert sorted(p.name for p in (tmp_path / "fresh").iterdir()) == []  # the probe is gone


def test_a_link_to_a_run_folder_stays_a_link_to_the_new_run(tmp_path):
    real = tmp_path / "real"
    _write(real, text="old")
    link = tmp_path / "link"
    link.symlink_to(real)
    new, written = _write(link)
    assert link.is_symlink() and (real / "report.md").read_text(encoding="utf-8") == "new"
    assert new.final(written) == link / "report.md"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["link", "real"]


# --- single output files ---------------------------------------------------------------------


def test_new_file_replaces_the_file_whole(tmp_path):
    path = tmp_path / "m.npz"
    path.write_bytes(b"old")
    with new_file(path) as partial:
        assert partial.parent == tmp_path and partial.suffix == ".npz" and partial != path
        partial.write_bytes(b"new")
        assert path.read_bytes() == b"old"
    assert path.read_bytes() == b"new"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["m.npz"]


def test_new_file_writes_through_a_device_and_leaves_it_a_device():
    # a rename onto /dev/null would put a plain file in its place (as root: for the machine)
    with new_file(Path("/dev/null")) as partial:
        assert partial.parent != Path("/dev")
        partial.write_text("diagram", encoding="utf-8")
    assert stat.S_ISCHR(Path("/dev/null").stat().st_mode)
    assert not partial.exists() and not partial.parent.exists()
    check_out_file(Path("/dev/null"), "--out")  # a device that may be written passes


def test_new_file_writes_through_a_named_pipe(tmp_path):
    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)
    got = []
    reader = threading.Thread(target=lambda: got.append(fifo.read_bytes()), name="fifo-reader")
    reader.start()
    with new_file(fifo) as partial:
        partial.write_bytes(b"through the pipe")
    reader.join(10)
    assert got == [b"through the pipe"]
    assert stat.S_ISFIFO(fifo.stat().st_mode)


def test_new_file_left_by_an_error_leaves_the_old_file(tmp_path):
    path = tmp_path / "m.npz"
    path.write_bytes(b"old")
    with pytest.raises(RuntimeError), new_file(path) as partial:
        partial.write_bytes(b"half")
        raise RuntimeError
    assert path.read_bytes() == b"old"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["m.npz"]


def test_new_file_that_cannot_be_moved_into_place(tmp_path):
    (tmp_path / "m.npz").mkdir()  # a non-empty folder where the file should go
    (tmp_path / "m.npz" / "x").write_text("x", encoding="utf-8")
    with (
        pytest.raises(DatasetWriteError, match=r"m\.npz: cannot write it"),
        new_file(tmp_path / "m.npz") as partial,
    ):
        partial.write_bytes(b"new")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["m.npz"]


@pytest.mark.parametrize(
    ("make", "name", "match"),
    [
        (lambda p: p.mkdir(), "out.png", "--out .*out.png: is a folder; give the name of a file"),
        (lambda p: None, "no/out.png", "the folder .*no does not exist; create it first"),
        (lambda p: p.parent.write_text("x"), "f/out.png", "f is a file, not a folder; give"),
    ],
)
def test_check_out_file_refuses(tmp_path, make, name, match):
    make(tmp_path / name)
    with pytest.raises(DatasetWriteError, match=match):
        check_out_file(tmp_path / name, "--out")


def test_check_out_file_finds_a_folder_that_takes_no_files(tmp_path, monkeypatch):
    def refuse(*args, **kwargs):
        raise PermissionError(13, "Permission denied")

    monkeypatch.setattr(tempfile, "TemporaryFile", refuse)
    with pytest.raises(DatasetWriteError, match=r"--model .*m\.npz: cannot write in .*denied"):
        check_out_file(tmp_path / "m.npz", "--model")
