"""Tests of navigation.io.RunFolder: the one writer of run and report folders."""

import json
import math
import pickle

import cv2
import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt
import numpy as np
import pytest

from navigation.errors import DatasetWriteError
from navigation.io import RunFolder, read_image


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


def test_an_image_opencv_does_not_write_raises_naming_the_file(tmp_path, monkeypatch):
    monkeypatch.setattr(cv2, "imwrite", lambda *a, **k: False)
    with pytest.raises(DatasetWriteError, match=r"x\.png: OpenCV could not write the image"):
        RunFolder(tmp_path).image("x.png", np.zeros((4, 4), np.uint8))


def test_an_image_opencv_refuses_raises_naming_the_file(tmp_path):
    with pytest.raises(DatasetWriteError, match=r"x\.nosuchformat: OpenCV could not write") as e:
        RunFolder(tmp_path).image("x.nosuchformat", np.zeros((4, 4), np.uint8))
    assert isinstance(e.value.__cause__, cv2.error)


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


def test_a_run_folder_is_a_value_for_worker_processes(tmp_path):
    out = RunFolder(tmp_path / "run")
    again = pickle.loads(pickle.dumps(out))
    assert again == out and again.path == tmp_path / "run"


def test_the_json_it_writes_loads_back(tmp_path):
    data = {"summary": {"trials": 3, "who": "Begoña"}, "trials": [{"t_s": 1.5}]}
    path = RunFolder(tmp_path).json("trials.json", data)
    assert json.loads(path.read_text(encoding="utf-8")) == data
