"""Which door the robot faces, from its frame's edges: rendered views against the map."""

import math

import numpy as np
import pytest

from navigation.perception.doors import door_in_view, offset_from_door_edges
from navigation.perception.measurement import Measurement
from navigation.world import default_world
from vision.camera import THESIS_CAMERA
from vision.positioning.corridor import corridor_view

WORLD = default_world()


@pytest.fixture(scope="module")
def renderer(renderer_for):
    return renderer_for(2)


def _seen(view, wall: str, x_m: float, distance_m: float, yaw_rad: float):
    return door_in_view(
        view,
        WORLD,
        wall,
        camera_x_m=x_m,
        distance_m=distance_m,
        yaw_rad=yaw_rad,
        camera=THESIS_CAMERA,
    )


def _facing(renderer, door_id, along_m, distance_m, yaw_off_deg=0.0):
    door = WORLD.door(door_id)
    wy = WORLD.wall_y(door.wall)
    yaw = math.copysign(math.pi / 2, wy) + math.radians(yaw_off_deg)
    pose = (door.center_m + along_m, wy - math.copysign(distance_m, wy), yaw)
    view = corridor_view(renderer.render(pose, np.random.default_rng(4)).image)
    return door, pose, view


@pytest.mark.parametrize(
    ("door_id", "along_m", "distance_m", "yaw_off_deg"),
    [
        ("L2", 0.0, 1.5, 0.0),
        ("L2", 0.12, 1.5, 2.0),
        ("R2", -0.1, 1.6, -2.0),
        ("L4", 0.0, 1.8, 0.0),
        ("R4", 0.1, 1.4, 1.5),
    ],
)
def test_the_door_ahead_is_found_where_the_map_has_it(
    renderer, door_id, along_m, distance_m, yaw_off_deg
):
    door, pose, view = _facing(renderer, door_id, along_m, distance_m, yaw_off_deg)
    seen = _seen(view, door.wall, pose[0], distance_m, pose[2])
    assert seen is not None and seen.door is door
    assert seen.x_m == pytest.approx(door.center_m, abs=0.03)
    assert seen.width_m == pytest.approx(door.width_m + 2 * door.frame_m, abs=0.03)


def test_an_error_in_the_robots_x_shows_as_the_same_error_in_the_door(renderer):
    door, pose, view = _facing(renderer, "L2", 0.0, 1.5)
    told = pose[0] + 0.2  # odometry 20 cm ahead of the truth
    seen = _seen(view, door.wall, told, 1.5, pose[2])
    assert seen.door is door and seen.x_m == pytest.approx(door.center_m + 0.2, abs=0.03)
    far = _seen(view, door.wall, pose[0] + 1.0, 1.5, pose[2])
    assert far is not None and far.door is None  # a frame where the map has no door


def test_a_bare_wall_has_no_door(renderer):
    pose = (3.0, -0.25, math.pi / 2)
    view = corridor_view(renderer.render(pose, np.random.default_rng(5)).image)
    assert _seen(view, "left", 3.0, 1.5, math.pi / 2) is None


def test_a_door_half_out_of_view_is_not_taken_for_one(renderer):
    door, pose, view = _facing(renderer, "L2", 0.6, 1.5)
    assert _seen(view, door.wall, pose[0], 1.5, pose[2]) is None


def test_no_doors_on_the_wall_or_no_distance_gives_none(renderer):
    _, pose, view = _facing(renderer, "L2", 0.0, 1.5)
    assert _seen(view, "end", pose[0], 1.5, pose[2]) is None
    assert _seen(view, "left", pose[0], 0.0, pose[2]) is None


@pytest.mark.parametrize(
    ("x", "y", "yaw_deg"),
    [(0.6, 0.0, 5.0), (0.6, 0.3, -10.0), (0.6, -0.35, 12.0), (1.2, 0.1, 0.0), (1.6, -0.2, 3.0)],
)
def test_the_lateral_offset_from_door_edges_is_the_true_one(renderer, x, y, yaw_deg):
    pose = (x, y, math.radians(yaw_deg))
    view = corridor_view(renderer.render(pose, np.random.default_rng(6)).image)
    found = offset_from_door_edges(view, WORLD, camera_x_m=x)
    assert isinstance(found, Measurement)
    assert found.value == pytest.approx(y, abs=0.02)
    assert 0.01 <= found.sd < 0.05


def test_no_offset_from_too_few_door_edges(renderer):
    # at the far end looking at the exit door, and just short of the second pair of doors
    # (their near edges beyond the field of view): no side-wall door edges ahead enough
    for x in (5.4, 2.6):
        view = corridor_view(renderer.render((x, 0.0, 0.0), np.random.default_rng(7)).image)
        assert offset_from_door_edges(view, WORLD, camera_x_m=x) is None


@pytest.mark.parametrize(("x", "y"), [(5.0, 0.0), (5.2, -0.25), (4.9, 0.3)])
def test_looking_back_the_offset_is_still_the_maps_y(renderer, x, y):
    view = corridor_view(renderer.render((x, y, math.pi), np.random.default_rng(8)).image)
    found = offset_from_door_edges(view, WORLD, camera_x_m=x, direction=-1)
    assert found is not None and found.value == pytest.approx(y, abs=0.02)


def test_a_direction_other_than_either_way_is_refused(renderer):
    from navigation.errors import UsageError

    view = corridor_view(renderer.render((0.6, 0.0, 0.0), np.random.default_rng(8)).image)
    with pytest.raises(UsageError, match="direction = 0"):
        offset_from_door_edges(view, WORLD, camera_x_m=0.6, direction=0)


def test_the_numbers_are_passed_by_name(renderer):
    # camera_x_m, distance_m and yaw_rad are all floats: by position they could be swapped
    _, pose, view = _facing(renderer, "L2", 0.0, 1.5)
    with pytest.raises(TypeError):
        door_in_view(view, WORLD, "left", pose[0], 1.5, pose[2], THESIS_CAMERA)
    with pytest.raises(TypeError):
        offset_from_door_edges(view, WORLD, pose[0])
