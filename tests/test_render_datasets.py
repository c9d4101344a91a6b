"""Tests of the rendered data sets: reproducible, labelled as evaluation expects."""

import json
import math

import cv2
import numpy as np
import pytest

from navigation.cli.main import main
from navigation.sim.datasets.corridor import write_render_dataset
from navigation.world import default_world
from vision.camera import THESIS_CAMERA
from vision.mount import CameraMount


def records(labels):
    return [json.loads(line) for line in labels.read_text(encoding="utf-8").splitlines()]


def test_same_seed_same_bytes(tmp_path):
    a = write_render_dataset("corridor", tmp_path / "a", 2, 9).labels
    b = write_render_dataset("corridor", tmp_path / "b", 2, 9).labels
    c = write_render_dataset("corridor", tmp_path / "c", 2, 10).labels
    assert (
        a.read_text(encoding="utf-8")
        == b.read_text(encoding="utf-8")
        != c.read_text(encoding="utf-8")
    )
    for name in ("corridor_0000.png", "corridor_0001.png"):
        assert (a.parent / name).read_bytes() == (b.parent / name).read_bytes()


def test_doorplate_labels_are_the_plate_seen_from_the_pose(tmp_path):
    summary = write_render_dataset("doorplates", tmp_path, 6, 4)
    labels, n = summary.labels, summary.images
    world = default_world()
    recs = records(labels)
    assert n == len(recs) == 6
    for r in recs:
        door = world.door(r["door"])
        assert r["text"] == door.plate.text
        pose = r["truth"]["pose"]
        pc = CameraMount().map_to_camera(
            world.plate_corners(door), pose["x_m"], pose["y_m"], math.radians(pose["yaw_deg"])
        )
        expected = THESIS_CAMERA.project(pc)
        if r["visible"]:
            assert np.allclose(r["corners"], expected)
            assert (expected >= 0).all() and (expected[:, 0] < 640).all()
        else:
            assert "corners" not in r
        image = cv2.imread(str(tmp_path / r["image"]))
        assert image.shape == (480, 640, 3)
    assert any(r["visible"] for r in recs)


def test_positioning_labels_are_within_the_ranges(tmp_path):
    labels = write_render_dataset("positioning", tmp_path, 12, 2).labels
    for r in records(labels):
        assert abs(r["heading_deg"]) <= 15 and abs(r["offset_m"]) <= 0.4
        assert abs(r["roll_deg"]) <= 4 and abs(r["pitch_deg"]) <= 4
        assert r["offset_m"] == r["truth"]["pose"]["y_m"]


def test_errors():
    with pytest.raises(ValueError, match="kind 'attic'"):
        write_render_dataset("attic", "/tmp/x", 1, 0)
    with pytest.raises(ValueError, match="frames = 0"):
        write_render_dataset("corridor", "/tmp/x", 0, 0)
    with pytest.raises(ValueError, match="seed = -2"):
        write_render_dataset("corridor", "/tmp/x", 1, -2)


@pytest.mark.parametrize("kind", ["corridor", "doorplates", "positioning", "chessboard"])
def test_sim_dataset_command_every_kind(capsys, tmp_path, kind):
    code = main(
        [
            "sim",
            "dataset",
            "--kind",
            kind,
            "--frames",
            "2",
            "--seed",
            "1",
            "--out",
            str(tmp_path),
            "--json",
        ]
    )
    out, err = capsys.readouterr()
    assert code == 0, err
    assert sum(json.loads(out)["images"].values()) == 2
    assert len(records(tmp_path / "labels.jsonl")) == 2


def test_sim_dataset_with_a_bad_map(capsys, tmp_path):
    bad = tmp_path / "m.toml"
    bad.write_text("[corridor]\nlength_m = 6.0\n")
    code = main(
        [
            "sim",
            "dataset",
            "--kind",
            "corridor",
            "--frames",
            "1",
            "--map",
            str(bad),
            "--out",
            str(tmp_path / "o"),
        ]
    )
    err = capsys.readouterr().err
    assert code == 1 and err.startswith("error: ") and "m.toml" in err and "width_m" in err


def test_doorplate_sets_have_views_without_a_plate_and_the_same_plate_views(tmp_path):
    summary = write_render_dataset("doorplates", tmp_path / "a", 20, 4)
    labels, n = summary.labels, summary.images
    recs = records(labels)
    assert n == len(recs) == 22  # one in ten more, without a plate
    none = [r for r in recs if r["image"].startswith("doorplates_none_")]
    assert len(none) == 2
    for r in none:
        assert r["door"] is None and "text" not in r and "corners" not in r
        # no plate anywhere in the picture, by the truth's own projection
        if r.get("visible", True):
            assert not any(p["visible"] or p["cut_off"] for p in r["truth"]["plates"])
    # the views with a plate are those of a set made before negatives existed: their own
    # seed streams, untouched by the extra views
    few = write_render_dataset("doorplates", tmp_path / "b", 9, 4).labels
    first = [r for r in records(few) if not r["image"].startswith("doorplates_none_")]
    assert [r["image"] for r in first] == [f"doorplates_{i:04d}.png" for i in range(9)]
    assert [r["truth"]["pose"] for r in first] == [r["truth"]["pose"] for r in recs[:9]]


def test_the_commands_kinds_are_the_librarys(capsys):
    from navigation.cli.main import build_parser
    from navigation.sim.datasets import KINDS

    parser = build_parser()
    for kind in KINDS:
        assert parser.parse_args(["sim", "dataset", "--kind", kind, "--out", "o"]).kind == kind
    with pytest.raises(SystemExit):
        parser.parse_args(["sim", "dataset", "--kind", "attic", "--out", "o"])
    choices = ", ".join(repr(k) for k in KINDS)
    assert f"(choose from {choices})" in capsys.readouterr().err


def test_the_dataset_command_imports_no_library_at_module_level():
    import ast
    from pathlib import Path

    import navigation.cli.datasets as module

    tree = ast.parse(Path(module.__file__).read_text(encoding="utf-8"))
    names = {a.name for n in tree.body if isinstance(n, ast.Import) for a in n.names}
    names |= {n.module for n in tree.body if isinstance(n, ast.ImportFrom)}
    assert names == {"argparse", "pathlib", "navigation.cli._common"}


def test_the_dataset_command_prints_one_line_for_every_kind(capsys, tmp_path):
    assert (
        main(["sim", "dataset", "--kind", "doorplates", "--frames", "10", "--out", str(tmp_path)])
        == 0
    )
    out = capsys.readouterr().out
    assert out == f"wrote 11 doorplates images and labels.jsonl to {tmp_path}\n"
