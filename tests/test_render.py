"""Tests of the simulated corridor camera: geometry against the camera model, truth, options."""

import math

import cv2
import numpy as np
import pytest

from navigation.sim.atlas import plate_texture
from navigation.sim.render import RenderOptions, pose_facing
from vision.camera import THESIS_CAMERA
from vision.mount import CameraMount

CLEAN = RenderOptions(noise_sigma=0.0)


def grey(frame):
    return cv2.cvtColor(frame.image, cv2.COLOR_BGR2GRAY).astype(float)


def project_map(renderer, pts, pose, mount=CameraMount()):
    return THESIS_CAMERA.project(mount.map_to_camera(np.asarray(pts, float), *pose))


def crossing(profile: np.ndarray, start: int, stop: int) -> float:
    """Sub-pixel position where profile crosses halfway between its levels at start and stop."""
    a, b = profile[start], profile[stop]
    half = (a + b) / 2
    step = 1 if stop > start else -1
    for i in range(start, stop, step):
        lo, hi = profile[i], profile[i + step]
        if (lo - half) * (hi - half) <= 0 and lo != hi:
            return i + step * (half - lo) / (hi - lo)
    raise AssertionError("no crossing")


def test_image_size_type_and_determinism(renderer, world):
    a = renderer.render(world.home, np.random.default_rng(3))
    b = renderer.render(world.home, np.random.default_rng(3))
    c = renderer.render(world.home, np.random.default_rng(4))
    assert a.image.shape == (480, 640, 3) and a.image.dtype == np.uint8
    assert np.array_equal(a.image, b.image) and not np.array_equal(a.image, c.image)


@pytest.mark.parametrize("door_id", ["L4", "R4", "EXIT"])
@pytest.mark.parametrize("which", [0, 1])
def test_projected_door_frame_edge_lands_on_the_rendered_edge(renderer, world, door_id, which):
    pose = (0.6, 0.05, math.radians(1))
    frame = renderer.render(pose, options=CLEAN)
    g = grey(frame)
    door = world.door(door_id)
    outer = world.door_corners(door, outer=True)
    bottom, top = (outer[0], outer[3]) if which == 0 else (outer[1], outer[2])
    away = (outer[0] - outer[1]) if which == 0 else (outer[1] - outer[0])
    away = 0.05 * away / np.linalg.norm(away)  # 5 cm along the wall, off the frame
    errors = []
    for z in np.linspace(0.3, 1.9, 9):
        p = bottom + (top - bottom) * (z / top[2])
        v = project_map(renderer, [p], pose)[0][1]
        row = round(v)
        # the edge's point that projects onto this pixel row
        pts = (
            bottom[None]
            + (top - bottom)[None] * (np.linspace(z - 0.05, z + 0.05, 401) / top[2])[:, None]
        )
        uv = project_map(renderer, pts, pose)
        k = np.argmin(np.abs(uv[:, 1] - row))
        u_true = uv[k, 0]
        u_wall = project_map(renderer, [pts[k] + away], pose)[0][0]
        side = 1 if u_wall > u_true else -1
        start, stop = round(u_true) + side * 5, round(u_true) - side * 5
        assert min(start, stop) >= 0 and max(start, stop) < 640
        errors.append(crossing(g[row], start, stop) - u_true)
    assert np.max(np.abs(errors)) < 1.0, errors


def test_projected_plate_corner_lands_on_the_rendered_corner(renderer, world):
    door = world.door("L2")
    pose = pose_facing(world, door, 1.6)
    frame = renderer.render(pose, options=CLEAN)
    g = grey(frame)
    tl, tr, _, bl = project_map(renderer, world.plate_corners(door), pose)
    # left edge: crossings along rows, from the door leaf (left) into the dark border
    rows = np.linspace(tl[1] + 4, bl[1] - 4, 6)
    left_pts = [(crossing(g[round(r)], int(tl[0]) - 6, int(tl[0]) + 2), round(r)) for r in rows]
    cols = np.linspace(tl[0] + 6, tr[0] - 6, 6)
    top_pts = [(round(c), crossing(g[:, round(c)], int(tl[1]) - 6, int(tl[1]) + 2)) for c in cols]
    (a1, b1) = np.polyfit([y for _, y in left_pts], [x for x, _ in left_pts], 1)  # x = a y + b
    (a2, b2) = np.polyfit([x for x, _ in top_pts], [y for _, y in top_pts], 1)  # y = a x + b
    y = (a2 * b1 + b2) / (1 - a2 * a1)
    x = a1 * y + b1
    assert np.hypot(x - tl[0], y - tl[1]) < 1.0


def test_truth_matches_the_camera_model(renderer, world):
    pose = (1.0, -0.2, math.radians(10))
    frame = renderer.render(pose)
    ideal = THESIS_CAMERA.without_distortion()
    for plate in frame.truth.plates:
        door = world.door(plate.door_id)
        pc = CameraMount().map_to_camera(world.plate_corners(door), *pose)
        expected = THESIS_CAMERA.project(pc)
        got = np.array(plate.corners_px, float)
        # far outside the view the distortion polynomial folds back; the truth says NaN there
        uv_ideal = ideal.project(pc)
        near = (pc[:, 2] > 0.05) & (np.abs(uv_ideal[:, 0] - 320) < 640)
        near &= np.abs(uv_ideal[:, 1] - 240) < 480
        assert np.isnan(got[~near]).all()
        assert np.allclose(got[near], expected[near])
        inside = near & (expected[:, 0] >= 0) & (expected[:, 0] <= 639)
        inside &= (expected[:, 1] >= 0) & (expected[:, 1] <= 479)
        assert plate.visible == bool(inside.all())
        assert plate.cut_off == bool(inside.any() and not inside.all())


def test_door_edges_at_home_are_near_vertical_and_sided(renderer, world):
    frame = renderer.render(world.home, options=CLEAN)
    visible = [e for e in frame.truth.door_edges if e.visible]
    assert {e.door_id for e in visible} >= {"L4", "R4", "EXIT"}
    for e in visible:
        dx, dy = e.p1_px[0] - e.p0_px[0], e.p1_px[1] - e.p0_px[1]
        assert abs(math.degrees(math.atan2(abs(dy), abs(dx)))) > 75
    for door_id in ("L4", "R4", "EXIT"):
        leaf = [e for e in visible if e.door_id == door_id and e.kind == "leaf"]
        sides = {e.side: e.p0_px[0] for e in leaf}
        if len(sides) == 2:
            assert sides["left"] < sides["right"]


def test_edges_behind_the_camera_are_not_visible(renderer, world):
    frame = renderer.render((5.5, 0.0, 0.0), options=CLEAN)  # past the x = 2 and 4 doors
    for e in frame.truth.door_edges:
        if e.door_id in ("L2", "R2"):
            assert not e.visible and e.p0_px is None


def test_cut_off_plate(renderer, world):
    door = world.door("L2")
    frame = renderer.render(pose_facing(world, door, 0.9), options=CLEAN)
    plate = next(p for p in frame.truth.plates if p.door_id == "L2")
    assert plate.cut_off and not plate.visible  # too close: its top is out of view


def test_glare_saturates_the_plate(renderer, world):
    door = world.door("R2")
    pose = pose_facing(world, door, 1.6)
    plain = renderer.render(pose, options=CLEAN)
    glare = renderer.render(pose, options=RenderOptions(noise_sigma=0.0, glare=("R2",)))
    plate = next(p for p in glare.truth.plates if p.door_id == "R2")
    assert plate.glare
    quad = np.array(plate.corners_px, np.int32)
    mask = np.zeros((480, 640), np.uint8)
    cv2.fillConvexPoly(mask, quad, 1)
    inside = mask.astype(bool)
    assert (grey(glare)[inside] >= 250).mean() > 0.2
    assert (grey(plain)[inside] >= 250).mean() < 0.01
    outside = ~cv2.dilate(mask, np.ones((9, 9), np.uint8)).astype(bool)
    assert np.array_equal(glare.image[outside], plain.image[outside])


def test_noise_level(renderer, world):
    pose = world.home
    clean = grey(renderer.render(pose, options=CLEAN))
    noisy = grey(renderer.render(pose, np.random.default_rng(1), RenderOptions(noise_sigma=4.0)))
    # the grey of three independent channels: sigma / sqrt(3) weighted, about 2.3 to 2.6
    sd = float(np.std((noisy - clean)[100:380, 200:440]))
    assert 2.0 < sd < 2.8


def test_motion_blur_softens_edges(renderer, world):
    pose = (0.6, 0.1, math.radians(3))
    sharp = grey(renderer.render(pose, options=CLEAN))
    blur = grey(renderer.render(pose, options=RenderOptions(noise_sigma=0.0, motion_blur_px=9)))
    gx_sharp = np.abs(np.diff(sharp, axis=1)).max()
    gx_blur = np.abs(np.diff(blur, axis=1)).max()
    assert gx_blur < 0.5 * gx_sharp


def test_gain_scales_brightness(renderer, world):
    a = grey(renderer.render(world.home, options=CLEAN)).mean()
    b = grey(renderer.render(world.home, options=RenderOptions(noise_sigma=0.0, gain=0.5))).mean()
    assert b == pytest.approx(a / 2, rel=0.03)


def test_floor_and_ceiling_differ_in_texture(renderer, world):
    g = grey(renderer.render(world.home, options=CLEAN))
    floor, ceiling = g[440:470, 250:390], g[5:30, 250:390]

    def lag1(x):
        a, b = x[:, :-1] - x.mean(), x[:, 1:] - x.mean()
        return (a * b).sum() / np.sqrt((a * a).sum() * (b * b).sum())

    assert ceiling.mean() > floor.mean()
    assert lag1(floor) < lag1(ceiling)


def test_plate_texture_uses_a_real_font():
    tex = plate_texture("Ñ", 0.3, 0.12, 1000)
    assert tex.shape == (120, 300, 3)
    dark = (cv2.cvtColor(tex, cv2.COLOR_BGR2GRAY) < 100)[10:-10, 10:-10]
    assert dark.sum() > 200  # the glyph is drawn
    # the tilde sits above the N: dark pixels in the upper part of the glyph's box
    ys, _ = np.nonzero(dark)
    assert ys.min() < 0.35 * 100


def test_camera_mount_pitch_moves_the_horizon(renderer, world):
    level = renderer.render(world.home, options=CLEAN)
    down = renderer.render(world.home, options=CLEAN, mount=CameraMount(pitch_rad=math.radians(5)))
    e_level = next(e for e in level.truth.door_edges if e.door_id == "EXIT" and e.kind == "frame")
    e_down = next(e for e in down.truth.door_edges if e.door_id == "EXIT" and e.kind == "frame")
    assert e_down.p1_px[1] < e_level.p1_px[1]  # tipped down: things move up in the image
