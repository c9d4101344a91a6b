"""Tests of the simulated data sets: the texture set, the one writer, every kind through it."""

import json
import subprocess
import sys

import cv2
import numpy as np
import pytest
from waiting import wait_until

from navigation.errors import DatasetWriteError, UsageError
from navigation.io import MARKER
from navigation.sim.datasets import KINDS, write_dataset
from navigation.sim.datasets.texture import texture_image, write_texture_dataset
from navigation.sim.datasets.writer import DatasetSummary, DatasetWriter


def test_same_seed_same_bytes_other_seed_other_images(tmp_path):
    a = write_texture_dataset(tmp_path / "a", frames=1, seed=5)
    b = write_texture_dataset(tmp_path / "b", frames=1, seed=5)
    c = write_texture_dataset(tmp_path / "c", frames=1, seed=6)
    for name in ("floor/floor_0000.png", "ceiling/ceiling_0000.png"):
        assert (a.out_dir / name).read_bytes() == (b.out_dir / name).read_bytes()
        assert (a.out_dir / name).read_bytes() != (c.out_dir / name).read_bytes()


def test_labels_one_json_object_per_image(tmp_path):
    summary = write_texture_dataset(tmp_path, frames=2, seed=0)
    records = [json.loads(line) for line in summary.labels.read_text(encoding="utf-8").splitlines()]
    assert [r["image"] for r in records] == [
        "floor/floor_0000.png",
        "floor/floor_0001.png",
        "ceiling/ceiling_0000.png",
        "ceiling/ceiling_0001.png",
    ]
    assert [r["class"] for r in records] == ["floor", "floor", "ceiling", "ceiling"]
    assert summary.counts == {"floor": 2, "ceiling": 2}
    for r in records:
        image = cv2.imread(str(tmp_path / r["image"]), cv2.IMREAD_UNCHANGED)
        assert image.shape == (480, 640) and image.dtype == np.uint8
        # the label's seed regenerates the image exactly
        assert np.array_equal(image, texture_image(r["class"], r["seed"]))


def test_ceiling_photographs_are_brighter_than_floor():
    floors = [texture_image("floor", s).mean() for s in range(4)]
    ceilings = [texture_image("ceiling", s).mean() for s in range(4)]
    assert max(floors) < min(ceilings)


def test_frames_must_be_positive(tmp_path):
    with pytest.raises(ValueError, match="frames = 0"):
        write_texture_dataset(tmp_path, frames=0, seed=0)


def test_seed_must_be_non_negative(tmp_path):
    with pytest.raises(ValueError, match="seed = -1"):
        write_texture_dataset(tmp_path, frames=1, seed=-1)


def test_unwritable_destination(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    with pytest.raises(DatasetWriteError, match="file/out: cannot create the folder"):
        write_texture_dataset(blocker / "out", frames=1, seed=0)


def test_a_second_run_replaces_the_first_runs_images(tmp_path):
    write_texture_dataset(tmp_path, frames=3, seed=1)
    write_texture_dataset(tmp_path, frames=1, seed=2)
    assert sorted(p.name for p in (tmp_path / "floor").iterdir()) == ["floor_0000.png"]
    assert len((tmp_path / "labels.jsonl").read_text(encoding="utf-8").splitlines()) == 2


# --- the one writer, and every kind through it ----------------------------------------------


def test_the_writer_writes_images_and_utf8_labels(tmp_path):
    image = np.full((4, 6), 7, np.uint8)
    with DatasetWriter(tmp_path, "plates", frames=2, seed=0) as w:
        w.add("plates_0000.png", image, {"image": "plates_0000.png", "text": "DR. ÁLVARO MUÑOZ"})
        w.add("sub/p.png", image, {"image": "sub/p.png"}, count_as="other")
    s = w.summary
    assert s == DatasetSummary(tmp_path, tmp_path / "labels.jsonl", {"plates": 1, "other": 1})
    assert s.images == 2
    text = s.labels.read_bytes().decode("utf-8")
    assert "DR. ÁLVARO MUÑOZ" in text and "\\u00" not in text
    assert [json.loads(line)["image"] for line in text.splitlines()] == [
        "plates_0000.png",
        "sub/p.png",
    ]
    assert np.array_equal(cv2.imread(str(tmp_path / "sub/p.png"), cv2.IMREAD_UNCHANGED), image)


def _tree(folder):
    """Every file under ``folder`` and its bytes."""
    return {
        p.relative_to(folder).as_posix(): p.read_bytes() for p in folder.rglob("*") if p.is_file()
    }


def test_the_writer_refuses_a_folder_it_did_not_write_and_leaves_it_alone(tmp_path):
    for name in ("k_0000.png", "notes.txt"):
        (tmp_path / name).write_bytes(b"the user's")
    before = _tree(tmp_path)
    with pytest.raises(
        DatasetWriteError, match=r"a folder that mailbot did not write .*new folder"
    ):
        DatasetWriter(tmp_path, "k", 1, 0)
    assert _tree(tmp_path) == before


def test_the_writer_refuses_another_commands_run_folder(tmp_path):
    (tmp_path / MARKER).write_text('{"command": "eval positioning"}\n', encoding="utf-8")
    with pytest.raises(DatasetWriteError, match="holds a `eval positioning` run of mailbot"):
        DatasetWriter(tmp_path, "k", 1, 0)


def test_an_interrupted_data_set_leaves_the_earlier_one_whole(tmp_path):
    out = tmp_path / "set"
    write_texture_dataset(out, frames=2, seed=1)
    before = _tree(out)
    with pytest.raises(KeyboardInterrupt), DatasetWriter(out, "texture", 1, 9) as w:
        w.add("floor/floor_0000.png", np.zeros((4, 4), np.uint8), {"image": "floor/floor_0000.png"})
        raise KeyboardInterrupt  # Ctrl-C halfway
    assert _tree(out) == before  # the old labels still label the old images
    assert sorted(p.name for p in tmp_path.iterdir()) == ["set"]  # no half-written folder


def test_a_killed_writer_leaves_a_partial_folder_beside_the_untouched_target(tmp_path):
    out = tmp_path / "set"
    write_texture_dataset(out, frames=1, seed=1)
    before = _tree(out)
    script = (
        "import sys, time, numpy as np\n"
        "from navigation.sim.datasets.writer import DatasetWriter\n"
        "with DatasetWriter(sys.argv[1], 'texture', 1, 2) as w:\n"
        "    w.add('a.png', np.zeros((4, 4), np.uint8), {'image': 'a.png'})\n"
        "    time.sleep(600)\n"
    )
    child = subprocess.Popen([sys.executable, "-c", script, str(out)])
    partial = tmp_path / f"set.partial-{child.pid}"
    try:
        wait_until(lambda: (partial / "a.png").exists(), 60, what="the child's first image")
    finally:
        child.kill()
        child.wait(timeout=60)
    assert _tree(out) == before
    assert json.loads((partial / MARKER).read_text(encoding="utf-8"))["command"] == "sim dataset"
    assert not (partial / "labels.jsonl").exists()
    # the next run is not disturbed by it, and leaves it for its owner to see
    write_texture_dataset(out, frames=1, seed=3)
    assert partial.is_dir() and _tree(out) != before


def test_an_error_in_the_block_writes_no_labels_and_passes_through(tmp_path):
    with pytest.raises(UsageError, match="a bug"), DatasetWriter(tmp_path, "k", 1, 0):
        raise UsageError("a bug")
    assert not (tmp_path / "labels.jsonl").exists()
    writer = DatasetWriter(tmp_path, "k", 1, 0)
    with pytest.raises(DatasetWriteError, match="cannot write the data set") as e, writer:
        raise PermissionError("no")
    assert isinstance(e.value.__cause__, PermissionError)


@pytest.mark.parametrize(
    ("frames", "seed", "match"),
    [(0, 0, "frames = 0"), (1.5, 0, "frames = 1.5"), (1, -1, "seed = -1"), (1, True, "seed")],
)
def test_the_writer_checks_frames_and_seed_before_touching_the_disk(tmp_path, frames, seed, match):
    with pytest.raises(UsageError, match=match):
        DatasetWriter(tmp_path / "out", "k", frames, seed)
    assert not (tmp_path / "out").exists()


def test_the_writer_is_used_inside_its_block_only(tmp_path):
    w = DatasetWriter(tmp_path, "k", 1, 0)
    with pytest.raises(UsageError, match="inside `with"):
        w.add("k_0000.png", np.zeros((2, 2), np.uint8), {"image": "k_0000.png"})
    with pytest.raises(UsageError, match="after the `with` block"):
        w.summary  # noqa: B018
    with w, pytest.raises(UsageError, match="make them one"):
        w.add("k_0000.png", np.zeros((2, 2), np.uint8), {"image": "k_0001.png"})


def test_the_writers_seeds_are_the_seed_sequences_children():
    w = DatasetWriter("/tmp/never", "k", 3, 7)
    states = [c.generate_state(1)[0] for c in w.seeds()]
    assert states == [c.generate_state(1)[0] for c in np.random.SeedSequence(7).spawn(3)]
    extra = [c.generate_state(1)[0] for c in w.seeds(2, 1)]
    assert extra == [c.generate_state(1)[0] for c in np.random.SeedSequence([7, 1]).spawn(2)]


@pytest.mark.parametrize("kind", list(KINDS))
def test_every_kind_returns_a_summary_through_write_dataset(tmp_path, kind):
    summary = write_dataset(kind, tmp_path, 1, 3)
    assert isinstance(summary, DatasetSummary)
    assert summary.out_dir == tmp_path and summary.labels == tmp_path / "labels.jsonl"
    lines = summary.labels.read_text(encoding="utf-8").splitlines()
    assert len(lines) == summary.images == sum(summary.counts.values())
    for line in lines:
        assert (tmp_path / json.loads(line)["image"]).is_file()


def test_write_dataset_refuses_unknown_kinds_and_options(tmp_path):
    with pytest.raises(UsageError, match="kind 'attic': use one of corridor, doorplates"):
        write_dataset("attic", tmp_path, 1, 0)
    with pytest.raises(UsageError, match="texture data sets take no world; they take progress"):
        write_dataset("texture", tmp_path, 1, 0, world=None)
    assert not any(tmp_path.iterdir())


def test_corridor_labels_keep_accents_as_characters(tmp_path):
    summary = write_dataset("doorplates", tmp_path, 3, 4)
    text = summary.labels.read_bytes().decode("utf-8")
    assert "\\u00" not in text and any(c in text for c in "ÁÍÑÚ")
