"""Tests of navigation.world: the shipped corridor and every rejection of a bad map."""

import math

import numpy as np
import pytest

from navigation.world import WorldError, default_world, load_world

GOOD = """
[corridor]
length_m = 6.0
width_m = 2.5
height_m = 2.5
home = { x_m = 0.6, y_m = 0.0, yaw_deg = 0.0 }

[[doors]]
id = "A"
wall = "left"
center_m = 2.0
width_m = 0.9
height_m = 2.1
room = "1"
plate = { text = "DR. X" }

[[people]]
name = "X"
room = "1"
"""


def test_default_world_is_the_thesis_corridor():
    w = default_world()
    assert (w.length_m, w.width_m, w.height_m) == (6.0, 2.5, 2.5)
    assert w.home == (0.6, 0.0, 0.0)
    offices = [d for d in w.doors if d.kind == "office"]
    assert sorted((d.wall, d.center_m) for d in offices) == [
        ("left", 2.0),
        ("left", 4.0),
        ("right", 2.0),
        ("right", 4.0),
    ]
    (exit_door,) = [d for d in w.doors if d.kind == "exit"]
    assert exit_door.wall == "end"
    for d in w.doors:
        assert (d.width_m, d.height_m) == (0.9, 2.1)
    for d in offices:
        assert (d.plate.width_m, d.plate.height_m, d.plate.center_height_m) == (0.30, 0.12, 1.55)
        assert d.plate.text == d.plate.text.upper()
    texts = " ".join(d.plate.text for d in offices)
    assert "Ñ" in texts and "Á" in texts and "." in texts
    assert set(w.directory()) == {d.room for d in offices}


def test_plate_corners_are_in_reading_order_seen_from_the_corridor():
    w = default_world()
    for door in (d for d in w.doors if d.plate):
        tl, tr, br, bl = w.plate_corners(door)
        # the viewer looks along -n (n: the wall's normal into the corridor); their right is
        # (-n) x up
        normal = np.array([0.0, -1.0, 0.0]) if door.wall == "left" else np.array([0.0, 1.0, 0.0])
        right = np.cross(-normal, [0.0, 0.0, 1.0])
        assert np.dot(tr - tl, right) == pytest.approx(door.plate.width_m)
        assert tl[2] - bl[2] == pytest.approx(door.plate.height_m)
        assert np.allclose(br, tr + (bl - tl))
        assert (tl[2] + bl[2]) / 2 == pytest.approx(1.55)


def test_door_corners_span_the_leaf_and_the_frame():
    w = default_world()
    d = w.door("L2")
    leaf = w.door_corners(d)
    frame = w.door_corners(d, outer=True)
    assert np.allclose(leaf[:, 1], 1.25)
    assert leaf[1, 0] - leaf[0, 0] == pytest.approx(0.9)
    assert frame[1, 0] - frame[0, 0] == pytest.approx(0.9 + 2 * d.frame_m)
    assert leaf[2, 2] == pytest.approx(2.1)


def test_a_good_file_loads(tmp_path):
    path = tmp_path / "m.toml"
    path.write_text(GOOD)
    w = load_world(path)
    assert w.door("A").plate.width_m == 0.30 and w.home[2] == 0.0
    assert w.people[0].room == "1"


def bad(tmp_path, text):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    return path


@pytest.mark.parametrize(
    ("change", "message"),
    [
        (lambda s: s.replace("length_m = 6.0\n", ""), "missing field 'length_m'"),
        (
            lambda s: s.replace("width_m = 2.5", 'width_m = "wide"'),
            "width_m = 'wide' should be a float",
        ),
        (
            lambda s: s.replace("height_m = 2.5", "height_m = -1.0"),
            "height_m = -1.0: use a positive finite number",
        ),
        (
            lambda s: s.replace("length_m = 6.0", "length_m = inf"),
            "length_m = inf; use a finite number within 10000",
        ),
        (lambda s: s.replace("width_m = 2.5", "width_m = nan"), "width_m = nan; use a finite"),
        (lambda s: s.replace("length_m = 6.0", "length_m = 1e308"), "length_m = 1e+308; use a"),
        (lambda s: s.replace('room = "1"\npl', 'frame_m = "7 cm"\nroom = "1"\npl'), "frame_m = '7"),
        (lambda s: s.replace("home =", 'lights_x_m = ["3"]\nhome ='), "lights_x_m = '3' should"),
        (
            lambda s: s.replace("home =", "lights_x_m = 3\nhome ="),
            "lights_x_m = 3 should be a list",
        ),
        (lambda s: s.replace('room = "1"\npl', 'frame_mm = 70\nroom = "1"\npl'), "key 'frame_mm'"),
        (lambda s: s.replace('room = "1"\npl', 'kind = 3\nroom = "1"\npl'), "kind = 3 should be"),
        (lambda s: s.replace('"DR. X"', '"DR. X", centre_height_m = 1.5'), "a plate table has"),
        (lambda s: s.replace('name = "X"', 'name = "X"\ntitel = "Dr."'), "key 'titel'; a person"),
        (lambda s: s.replace("yaw_deg = 0.0", "yaw = 0.0"), "unknown key 'yaw'; a home table"),
        (lambda s: s.replace("[[people]]", "[people]", 1), "people must be an array of tables"),
        (lambda s: s + "\n[lights]\nx = 1\n", "unknown key 'lights'; a map table has corridor"),
        (lambda s: s.replace("x_m = 0.6", "x_m = 9.0"), "home (9.0, 0.0) is outside the corridor"),
        (lambda s: s.replace('wall = "left"', 'wall = "roof"'), "wall = 'roof'"),
        (lambda s: s.replace("center_m = 2.0", "center_m = 5.9"), "outside its wall"),
        (lambda s: s.replace("height_m = 2.1", "height_m = 2.49"), "higher than the ceiling"),
        (lambda s: s.replace('text = "DR. X"', 'text = "DR. X", width_m = 1.5'), "does not fit"),
        (lambda s: s.replace('text = "DR. X"', 'text = "  "'), "text is empty"),
        (
            lambda s: s.replace('room = "1"\nplate', 'room = "2"\nplate'),
            "room '1' of 'X' has no door",
        ),
        (lambda s: s.replace('id = "A"\n', ""), "missing field 'id'"),
        (
            lambda s: s + s[s.index("[[doors]]") : s.index("[[people]]")],
            "door id 'A' is used twice",
        ),
        (
            lambda s: s + s[s.index("[[doors]]") : s.index("[[people]]")].replace('"A"', '"B"'),
            "doors 'A' and 'B' overlap on the left wall",
        ),
        (lambda s: s.replace("[corridor]", "[hall]"), "unknown key 'hall'"),
        (lambda s: "", "missing the [corridor] table; a map has"),
        (lambda s: s.replace('wall = "left"', 'wall = "left"\nkind = "closet"'), "kind = 'closet'"),
    ],
)
def test_bad_maps_name_the_file_and_field(tmp_path, change, message):
    path = bad(tmp_path, change(GOOD))
    with pytest.raises(WorldError) as info:
        load_world(path)
    assert message in str(info.value) and "bad.toml" in str(info.value)


def test_missing_file(tmp_path):
    with pytest.raises(WorldError, match="cannot read the map"):
        load_world(tmp_path / "none.toml")


def test_not_toml(tmp_path):
    with pytest.raises(WorldError, match=r"not valid TOML .* fix the line it names"):
        load_world(bad(tmp_path, "[corridor\n"))


def test_a_map_not_in_utf_8_says_so(tmp_path):
    path = tmp_path / "latin1.toml"
    path.write_bytes(b'[corridor]\nname = "pasillo Nu\xf1ez"\n')
    with pytest.raises(WorldError, match=r"latin1.toml: not UTF-8 .*save the map as UTF-8"):
        load_world(path)


def test_a_folder_is_not_a_map(tmp_path):
    with pytest.raises(WorldError, match=r"cannot read the map .*give the path of a map file"):
        load_world(tmp_path)


def test_unknown_door_and_plate_of_a_door_without_one():
    w = default_world()
    with pytest.raises(WorldError, match="no door 'Z9'"):
        w.door("Z9")
    with pytest.raises(WorldError, match="'EXIT' has no plate"):
        w.plate_corners(w.door("EXIT"))


def test_home_yaw_in_radians(tmp_path):
    w = load_world(bad(tmp_path, GOOD.replace("yaw_deg = 0.0", "yaw_deg = 90.0")))
    assert w.home[2] == pytest.approx(math.pi / 2)
