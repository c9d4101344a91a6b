"""Tests of navigation.sim_datasets: reproducible labelled texture images."""

import json

import cv2
import numpy as np
import pytest

from navigation.errors import DatasetWriteError
from navigation.sim.datasets.texture import texture_image, write_texture_dataset


def test_same_seed_same_bytes_other_seed_other_images(tmp_path):
    a = write_texture_dataset(tmp_path / "a", frames=1, seed=5)
    b = write_texture_dataset(tmp_path / "b", frames=1, seed=5)
    c = write_texture_dataset(tmp_path / "c", frames=1, seed=6)
    for name in ("floor/floor_0000.png", "ceiling/ceiling_0000.png"):
        assert (a.out_dir / name).read_bytes() == (b.out_dir / name).read_bytes()
        assert (a.out_dir / name).read_bytes() != (c.out_dir / name).read_bytes()


def test_labels_one_json_object_per_image(tmp_path):
    summary = write_texture_dataset(tmp_path, frames=2, seed=0)
    records = [json.loads(line) for line in summary.labels.read_text().splitlines()]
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
    with pytest.raises(DatasetWriteError, match="cannot write the data set"):
        write_texture_dataset(blocker / "out", frames=1, seed=0)


def test_a_second_run_replaces_the_first_runs_images(tmp_path):
    write_texture_dataset(tmp_path, frames=3, seed=1)
    write_texture_dataset(tmp_path, frames=1, seed=2)
    assert sorted(p.name for p in (tmp_path / "floor").iterdir()) == ["floor_0000.png"]
    assert len((tmp_path / "labels.jsonl").read_text().splitlines()) == 2
