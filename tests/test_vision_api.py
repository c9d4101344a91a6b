"""The public face of vision: every name it exports is the module's own object, and the
perception of a rendered frame works through it alone."""

import numpy as np

import vision
from navigation.sim.render import Renderer, pose_facing
from navigation.world import default_world


def test_every_exported_name_is_there():
    for name in vision.__all__:
        assert getattr(vision, name) is not None, name
    assert vision.corridor_view.__module__ == "vision.positioning.corridor"
    assert vision.detect_plate.__module__ == "vision.plate.detect"


def test_a_frame_perceived_through_the_package_alone():
    world = default_world()
    door = world.door("L2")
    frame = Renderer(world).render(pose_facing(world, door, 1.5), np.random.default_rng(0))
    plate = vision.detect_plate(frame.image)
    assert plate.found and plate.readable
    crop = vision.rectify_plate(frame.image, np.array(plate.corners_px))
    occupants = [
        vision.Occupant(p.name, p.title, p.room, door.plate.text if p.room == door.room else "")
        for p in world.people
    ]
    with vision.make_engine("tesseract") as engine:
        match = vision.Directory(occupants).match(engine.read(crop).text)
    assert match.kind == vision.MatchKind.MATCH and match.person.name == "Álvaro Muñoz"
    view = vision.corridor_view(Renderer(world).render(world.home, np.random.default_rng(1)).image)
    assert view.heading_deg is not None and abs(view.heading_deg.value) < 1.0
