"""Tests of the plate-reading pipeline and `mailbot read`, on rendered views with known plates."""

import json
import math

import cv2
import numpy as np
import pytest

from navigation.cli.main import main
from navigation.perception.plates import PlateReader, directory_from_world
from navigation.sim.render import RenderOptions, pose_facing
from vision.ocr import available_engines

TESSERACT = "tesseract" in available_engines()


def test_directory_from_the_map(world):
    d = directory_from_world(world)
    assert {o.room for o in d.occupants} == {"2.01", "2.02", "2.03", "2.04"}
    assert {o.plate_text for o in d.occupants} == {x.plate.text for x in world.doors if x.plate}


@pytest.mark.parametrize("engine", ["tesseract", "template"])
@pytest.mark.parametrize("door_id", ["L2", "R2", "L4", "R4"])
def test_reads_every_plate_of_the_corridor(world, renderer, engine, door_id):
    if engine == "tesseract" and not TESSERACT:
        pytest.skip("Tesseract is not installed (apt-get install tesseract-ocr-spa)")
    door = world.door(door_id)
    x, y, yaw = pose_facing(world, door, 1.4)
    frame = renderer.render((x, y, yaw + math.radians(8)), np.random.default_rng(2))
    with PlateReader(directory_from_world(world), engine) as reader:
        reading = reader.read(frame.image)
    assert reading.kind == "match"
    assert reading.match.room == door.room
    truth = next(p for p in frame.truth.plates if p.door_id == door_id)
    err = np.linalg.norm(np.array(reading.corners_px) - np.array(truth.corners_px), axis=1)
    assert np.median(err) < 2.0


def test_glare_is_flagged_not_read(world, renderer):
    door = world.door("R2")
    frame = renderer.render(
        pose_facing(world, door, 1.5), np.random.default_rng(0), RenderOptions(glare=("R2",))
    )
    with PlateReader(directory_from_world(world), "template") as reader:
        reading = reader.read(frame.image)
    assert reading.kind == "glare" and reading.advice in ("move", "change exposure")
    assert reading.text == "" and reading.match is None


def test_no_plate_is_a_result(world, renderer):
    frame = renderer.render((5.0, 0.0, 0.0), np.random.default_rng(0))  # facing the exit door
    with PlateReader(directory_from_world(world), "template") as reader:
        reading = reader.read(frame.image)
    assert reading.kind == "no plate" and not reading.found and reading.reason


def test_read_command(capsys, tmp_path, world, renderer):
    door = world.door("L4")
    image = tmp_path / "door.png"
    cv2.imwrite(str(image), renderer.render(pose_facing(world, door, 1.5)).image)
    code = main(["read", str(image), "--engine", "template", "--json"])
    out, err = capsys.readouterr()
    assert code == 0, err
    result = json.loads(out)
    assert result["kind"] == "match" and result["room"] == "2.03"
    assert result["person"] == "Iñigo Ibáñez" and len(result["corners"]) == 4
    code = main(["read", str(image), "--engine", "template"])
    out, _ = capsys.readouterr()
    assert "Iñigo Ibáñez, room 2.03" in out and "corners:" in out


def test_read_command_without_a_plate(capsys, tmp_path, renderer):
    image = tmp_path / "wall.png"
    cv2.imwrite(str(image), renderer.render((5.0, 0.0, 0.0)).image)
    assert main(["read", str(image), "--engine", "template"]) == 0
    assert "no plate found" in capsys.readouterr().out


def test_read_command_errors(capsys, tmp_path):
    bad = tmp_path / "x.png"
    bad.write_text("not an image")
    assert main(["read", str(bad)]) == 1
    err = capsys.readouterr().err
    assert err.startswith("error: ") and "x.png" in err and "not a readable image" in err
    bad_map = tmp_path / "m.toml"
    bad_map.write_text("[corridor]\n")
    good = tmp_path / "g.png"
    cv2.imwrite(str(good), np.zeros((480, 640, 3), np.uint8))
    assert main(["read", str(good), "--directory", str(bad_map)]) == 1
    assert "m.toml" in capsys.readouterr().err
