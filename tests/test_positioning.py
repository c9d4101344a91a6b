"""Tests of the positioning: vanishing directions, offset, door edges and the verdict.

Expected values come from the poses the images were made from: exact 3-D lines through the
camera model (the geometry alone), wireframe corridors drawn with cv2.line through the camera
model with its lens distortion, and frames of the simulated camera (navigation.sim.render) at
known poses. Signs are checked against the mount's convention, not against the method.
"""

import math

import cv2
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from navigation.sim.render import Renderer, RenderOptions
from vision.camera import THESIS_CAMERA, CameraModel
from vision.errors import ImageError, ParameterError
from vision.mount import CameraMount, apply, invert
from vision.positioning import (
    CorridorGeometry,
    PositioningParams,
    Tolerances,
    Verdict,
    corridor_view,
    verdict_for,
)
from vision.positioning.offset import estimate_offset
from vision.positioning.planes import PlaneLines
from vision.positioning.vanishing import FrameFit, euler, fit_frame, residual

CAM = THESIS_CAMERA
W, H, HEIGHT = 2.5, 2.5, 1.2


def camera_pose(heading_deg, roll_deg, pitch_deg, offset_m, x_m=0.6):
    mount = CameraMount(roll_rad=math.radians(roll_deg), pitch_rad=math.radians(pitch_deg))
    return mount, (x_m, offset_m, math.radians(heading_deg))


def R_cam_map(mount, pose) -> np.ndarray:
    return invert(mount.T_map_cam(*pose))[:3, :3]


# --- the geometry alone --------------------------------------------------------------------


def exact_lines(mount, pose, rng) -> PlaneLines:
    """Interpretation planes of random 3-D segments along the map's three axes, exactly."""
    T = invert(mount.T_map_cam(*pose))
    normals, mids = [], []
    for axis in range(3):
        for _ in range(6):
            a = np.array([rng.uniform(2, 6), rng.uniform(-1.2, 1.2), rng.uniform(0, 2.5)])
            b = a.copy()
            b[axis] += rng.uniform(0.5, 1.5) * (1 if axis == 2 else rng.choice([-1, 1]))
            pa, pb = apply(T, np.array([a, b]))
            n = np.cross(pa, pb)
            normals.append(n / np.linalg.norm(n))
            m = pa + pb
            mids.append(m / np.linalg.norm(m))
    k = len(normals)
    return PlaneLines(
        np.array(normals),
        np.array(mids),
        np.full(k, 100.0),
        np.zeros((k, 4)),
        np.zeros((k, 4)),
        np.full(k, 1e-6),
    )


@settings(max_examples=40, deadline=None)
@given(
    heading=st.floats(-30, 30),
    roll=st.floats(-8, 8),
    pitch=st.floats(-8, 8),
    seed=st.integers(0, 99),
)
def test_the_frame_fit_recovers_the_camera_rotation_exactly(heading, roll, pitch, seed):
    mount, pose = camera_pose(heading, roll, pitch, 0.0)
    lines = exact_lines(mount, pose, np.random.default_rng(seed))
    truth = R_cam_map(mount, pose)  # columns: the map's axes in the camera frame
    M0 = truth @ cv2.Rodrigues(np.array([0.01, -0.02, 0.015]))[0]  # a rough first guess
    inlier = math.radians(5)
    fit = fit_frame(lines, M0, inlier, np.ones((len(lines), 3), bool))
    assert np.allclose(fit.M, truth, atol=1e-8)
    # every line is assigned to its own axis, unless it points at two vanishing points
    own = np.repeat(np.arange(3), 6)
    res = np.abs(residual(lines, truth))
    ambiguous = (res < inlier).sum(axis=1) > 1
    assert np.array_equal(fit.family, np.where(ambiguous, -1, own))
    r, p, h = np.degrees(euler(fit.M))
    assert (r, p, h) == pytest.approx((roll, pitch, heading), abs=1e-6)


def test_euler_angles_follow_the_mount_convention():
    # a camera turned left sees the corridor's axis to its right: the vanishing point lies right
    mount, pose = camera_pose(10.0, 0.0, 0.0, 0.0)
    d = R_cam_map(mount, pose)[:, 0]
    assert CAM.fx * d[0] / d[2] + CAM.cx > CAM.cx
    # heading = atan((v_x - c_x) / f_x) for a level camera
    v_x = CAM.fx * d[0] / d[2] + CAM.cx
    assert math.degrees(math.atan((v_x - CAM.cx) / CAM.fx)) == pytest.approx(10.0)
    # looking down: the vanishing point rises above the principal point
    mount, pose = camera_pose(0.0, 0.0, 3.0, 0.0)
    d = R_cam_map(mount, pose)[:, 0]
    assert CAM.fy * d[1] / d[2] + CAM.cy < CAM.cy


def along_lines(offset_m, extra=()) -> tuple[PlaneLines, FrameFit]:
    """Lines along the corridor at the four corners (and extra (y, z) in the map) for a level
    camera at offset_m, exactly."""
    yz = [(W / 2, 0.0), (-W / 2, 0.0), (W / 2, H), (-W / 2, H), *extra]
    normals, mids = [], []
    for y, z in yz:
        a = np.array([3.0, -(y - offset_m), -(z - HEIGHT)])  # optical: x right, y down, z fwd
        a = np.array([a[1], a[2], a[0]])
        b = a + np.array([0.0, 0.0, 2.0])
        n = np.cross(a, b)
        normals.append(n / np.linalg.norm(n))
        m = a + b
        mids.append(m / np.linalg.norm(m))
    k = len(normals)
    lines = PlaneLines(
        np.array(normals),
        np.array(mids),
        np.full(k, 200.0),
        np.zeros((k, 4)),
        np.zeros((k, 4)),
        np.full(k, 1e-8),
    )
    M = np.array([[0.0, -1.0, 0.0], [0.0, 0.0, -1.0], [1.0, 0.0, 0.0]])  # map axes in camera
    return lines, FrameFit(M, np.zeros(k, int), np.eye(3) * 1e-8, 1.0)


@settings(max_examples=30, deadline=None)
@given(offset=st.floats(-0.8, 0.8))
def test_the_offset_from_the_four_corners(offset):
    lines, fit = along_lines(offset)
    off = estimate_offset(lines, fit, W, H, HEIGHT)
    assert off.offset_m == pytest.approx(offset, abs=1e-6)
    assert {c.name for c in off.corners} == {
        "floor-left",
        "floor-right",
        "ceiling-left",
        "ceiling-right",
    }
    floor_left = next(c for c in off.corners if c.name == "floor-left")
    assert (floor_left.y_m, floor_left.z_m) == pytest.approx((W / 2 - offset, -HEIGHT))


def test_the_offset_is_the_floor_rule_by_hand():
    # floor lines only: the distance to each wall is h / tan(-alpha); o = (d_right - d_left) / 2
    lines, fit = along_lines(0.3)
    keep = np.array([0, 1])
    lines = PlaneLines(
        *(getattr(lines, f)[keep] for f in ("normal", "mid", "length", "ideal", "image", "var"))
    )
    fit = FrameFit(fit.M, fit.family[keep], fit.cov, 1.0)
    off = estimate_offset(lines, fit, W, H, HEIGHT)
    d_left, d_right = W / 2 - 0.3, W / 2 + 0.3  # 0.95 m and 1.55 m
    alpha_left = math.atan2(-HEIGHT, d_left)
    assert HEIGHT / math.tan(-alpha_left) == pytest.approx(d_left)
    assert off.offset_m == pytest.approx((d_right - d_left) / 2, abs=1e-6)


def test_a_skirting_board_does_not_move_the_offset_when_both_floor_corners_are_seen():
    skirting = [(W / 2, 0.1), (-W / 2, 0.1)]  # lines 10 cm above the floor along both walls
    lines, fit = along_lines(-0.2, skirting)
    off = estimate_offset(lines, fit, W, H, HEIGHT)
    assert off.offset_m == pytest.approx(-0.2, abs=1e-6)


def test_one_corner_line_alone_is_reported_as_uncertain():
    lines, fit = along_lines(0.1, [(W / 2, 0.1)])
    keep = np.array([0, 4])  # the floor-left corner and a skirting line above it
    lines = PlaneLines(
        *(getattr(lines, f)[keep] for f in ("normal", "mid", "length", "ideal", "image", "var"))
    )
    fit = FrameFit(fit.M, fit.family[keep], fit.cov, 1.0)
    off = estimate_offset(lines, fit, W, H, HEIGHT)
    assert off.sd_m >= 0.04  # the skirting line would put the camera 10 cm off
    assert abs(off.offset_m - 0.1) <= 2 * off.sd_m


def test_the_lower_of_two_parallel_lines_is_the_floor_corner():
    # a skirting board's top, 8 cm up the wall, is the floor corner of a corridor 8 cm less
    # deep: the line beside it on the floor is taken for the corner, not the other way round
    lines, fit = along_lines(0.1, [(W / 2, 0.08), (-W / 2, 0.08)])
    for keep in ([0, 4], [1, 5]):  # the left wall's corner and skirting, then the right's
        off = estimate_offset(lines.take(np.array(keep)), _only(fit, keep), W, H, HEIGHT)
        assert off.offset_m == pytest.approx(0.1, abs=1e-6)
        assert off.sd_m >= 0.03  # the skirting line stays a rival: a preference, not a proof


def _only(fit: FrameFit, keep) -> FrameFit:
    return FrameFit(fit.M, fit.family[np.array(keep)], fit.cov, 1.0)


def test_a_door_top_and_the_ceiling_corner_alone_give_no_offset():
    # the left wall's ceiling corner and a door top 0.33 m below it: each is the ceiling corner
    # of a corridor the camera stands elsewhere in, and no line tells which
    lines, fit = along_lines(0.0, [(W / 2, 2.17)])
    off = estimate_offset(lines.take(np.array([2, 4])), _only(fit, [2, 4]), W, H, HEIGHT)
    assert off.offset_m is None and off.corners == ()
    assert "cannot tell" in off.problem and "+0.00" in off.problem and "-0.42" in off.problem


def test_the_foot_of_a_door_edge_tells_the_corner_from_a_door_top():
    lines, fit = along_lines(0.0, [(W / 2, 2.17)])
    # a vertical edge standing on the floor-right corner 4 m ahead (optical frame)
    foot = np.array([[W / 2, HEIGHT, 4.0]])
    off = estimate_offset(lines.take(np.array([2, 4])), _only(fit, [2, 4]), W, H, HEIGHT, foot)
    assert off.offset_m == pytest.approx(0.0, abs=1e-6)
    assert [c.name for c in off.corners] == ["ceiling-left"]
    # the same foot 3 degrees up its edge (the edge traced short) no longer tells them apart
    short = np.array([[W / 2, HEIGHT - 4.0 * math.tan(math.radians(3)), 4.0]])
    off = estimate_offset(lines.take(np.array([2, 4])), _only(fit, [2, 4]), W, H, HEIGHT, short)
    assert off.offset_m is None


def test_offset_without_lines_along_the_corridor():
    lines, fit = along_lines(0.0)
    none = FrameFit(fit.M, np.full(len(lines), -1), fit.cov, 1.0)
    off = estimate_offset(lines, none, W, H, HEIGHT)
    assert off.offset_m is None and "no lines along" in off.problem
    off = estimate_offset(lines, fit, W, H, 3.0)
    assert off.offset_m is None and "camera height" in off.problem


# --- corridors drawn with cv2.fillPoly -----------------------------------------------------


def _clip(poly: np.ndarray, planes) -> np.ndarray:
    """Sutherland-Hodgman: a polygon (N, d) clipped to the half-spaces (axis, bound, keep)."""
    for axis, bound, keep in planes:
        out = []
        for k in range(len(poly)):
            a, b = poly[k - 1], poly[k]
            ina, inb = keep(a[axis], bound), keep(b[axis], bound)
            if ina != inb:
                t = (bound - a[axis]) / (b[axis] - a[axis])
                out.append(a + t * (b - a))
            if inb:
                out.append(b)
        if not out:
            return np.zeros((0, poly.shape[1]))
        poly = np.array(out)
    return poly


_SUPER = 4  # faces are drawn this many times finer, then averaged down


def _face(img, T, corners_map, grey):
    """Fill a planar face of the map (corners in order) as the distorted camera sees it, on a
    canvas _SUPER times finer than the camera's image."""
    c = np.asarray(corners_map, dtype=np.float64)
    ring = np.concatenate([np.linspace(c[k], c[(k + 1) % len(c)], 300) for k in range(len(c))])
    pc = _clip(apply(T, ring), [(2, 0.05, np.greater_equal)])  # in front of the camera
    if len(pc) < 3:
        return
    box = [
        (0, -1.2, np.greater_equal),
        (0, 1.2, np.less_equal),
        (1, -1.0, np.greater_equal),
        (1, 1.0, np.less_equal),
    ]
    xy = _clip(pc[:, :2] / pc[:, 2:], box)  # near the image, where the lens model holds
    if len(xy) < 3:
        return
    uv = (CAM.normalised_to_pixels(CAM.distort_normalised(xy)) + 0.5) * _SUPER - 0.5
    cv2.fillPoly(img, [np.rint(uv * 16).astype(np.int32)], grey, cv2.LINE_8, shift=4)


def drawn_corridor(heading, roll, pitch, offset, x_m=0.6, seed=0) -> np.ndarray:
    """The corridor as flat grey faces (floor, walls, ceiling, end wall, doors in frames) through
    the distorted camera model, a little noise on top.

    cv2.fillPoly fills the pixels its outline touches, which grows each face by up to 0.8 px
    (with or without LINE_AA) and moves every edge that far into the face drawn before it:
    enough to turn a corner line by 0.2 degrees. Drawn 4 times finer and averaged down, the
    edges lie within about 0.1 px of the faces' true outlines."""
    mount, pose = camera_pose(heading, roll, pitch, offset, x_m)
    T = invert(mount.T_map_cam(*pose))
    img = np.zeros((CAM.height_px * _SUPER, CAM.width_px * _SUPER), np.uint8)
    L, y = 6.0, W / 2
    _face(img, T, [(0, y, 0), (L, y, 0), (L, -y, 0), (0, -y, 0)], 60)  # floor
    _face(img, T, [(0, y, H), (L, y, H), (L, -y, H), (0, -y, H)], 215)  # ceiling
    _face(img, T, [(0, y, 0), (L, y, 0), (L, y, H), (0, y, H)], 150)  # left wall
    _face(img, T, [(0, -y, 0), (L, -y, 0), (L, -y, H), (0, -y, H)], 125)  # right wall
    _face(img, T, [(L, -y, 0), (L, y, 0), (L, y, H), (L, -y, H)], 175)  # end wall
    for wall_y in (y, -y):
        for c in (2.0, 4.0):
            for half, top, grey in ((0.52, 2.17, 35), (0.45, 2.1, 95)):  # frame, then leaf
                _face(
                    img,
                    T,
                    [
                        (c - half, wall_y, 0),
                        (c + half, wall_y, 0),
                        (c + half, wall_y, top),
                        (c - half, wall_y, top),
                    ],
                    grey,
                )
    for half, top, grey in ((0.52, 2.17, 35), (0.45, 2.1, 95)):
        _face(img, T, [(L, -half, 0), (L, half, 0), (L, half, top), (L, -half, top)], grey)
    img = cv2.resize(img, (CAM.width_px, CAM.height_px), interpolation=cv2.INTER_AREA)
    noise = np.random.default_rng(seed).normal(0, 2.0, img.shape)
    return np.clip(img + noise, 0, 255).astype(np.uint8)


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    heading=st.floats(-15, 15),
    roll=st.floats(-4, 4),
    pitch=st.floats(-4, 4),
    offset=st.floats(-0.4, 0.4),
    x=st.floats(0.4, 1.0),
)
def test_drawn_corridors_give_back_their_pose(heading, roll, pitch, offset, x):
    view = corridor_view(drawn_corridor(heading, roll, pitch, offset, x))
    assert view.heading_deg.value == pytest.approx(heading, abs=0.2)
    assert view.roll_deg.value == pytest.approx(roll, abs=0.2)
    assert view.pitch_deg.value == pytest.approx(pitch, abs=0.2)
    if view.offset_m is None:
        # turned far to one side and looking up, only one ceiling corner and the door tops
        # below it: each could be the corner, and the view says it cannot tell
        assert any("cannot tell" in p for p in view.problems)
    else:
        assert view.offset_m.value == pytest.approx(offset, abs=0.05)
    # the vanishing point of the lines along the corridor, by hand
    mount, pose = camera_pose(heading, roll, pitch, offset, x)
    d = R_cam_map(mount, pose)[:, 0]
    vx, vy = CAM.fx * d[0] / d[2] + CAM.cx, CAM.fy * d[1] / d[2] + CAM.cy
    assert view.vanishing_point_px == pytest.approx((vx, vy), abs=3.0)


@pytest.mark.parametrize(
    "pose",
    [
        (11.703125, 0.0, -3.3125, 0.0, 1.0),
        (11.703125, 0.0, -3.0, 0.0, 1.0),  # found by hypothesis
        # one ceiling corner and door tops in view; the far corner of the right wall stands on
        # the floor, its foot tells which line is the corner
        (-10.104403328861464, 0.0, -2.45717791732759, -0.06592354461122413, 0.8218936809674239),
        # the same without a foot: no offset rather than one 0.5 m off
        (
            13.898028622914454,
            -1.4157092299343468,
            -3.0513845711242187,
            0.0719933544084882,
            0.9936243653233665,
        ),
        # a door edge on the end wall traced short, its Canny pixels going on a pixel aside: its
        # end is no foot (taken for one, it put the camera 0.31 m off)
        (
            14.93689664890457,
            -2.711928812340659,
            -3.782755394717468,
            0.3314904748227614,
            0.8532302937682159,
        ),
        # a Hough piece between two door edges 4 px apart, refitted to a few pixels at its end,
        # turned 28 degrees and took the first guess of the heading 6.5 degrees off
        (9.859224730291249, 0.0, 0.8183147583646422, 0.29298245462222416, 0.47101153695149656),
    ],
)
def test_drawn_corridors_that_went_wrong(pose):
    view = corridor_view(drawn_corridor(*pose))
    heading, roll, pitch, offset, _ = pose
    assert view.heading_deg.value == pytest.approx(heading, abs=0.2)
    assert view.roll_deg.value == pytest.approx(roll, abs=0.2)
    assert view.pitch_deg.value == pytest.approx(pitch, abs=0.2)
    if view.offset_m is None:
        assert any("cannot tell" in p for p in view.problems)
    else:
        assert view.offset_m.value == pytest.approx(offset, abs=0.05)


# --- frames of the simulated camera --------------------------------------------------------


@pytest.fixture(scope="module")
def renderer(renderer_for) -> Renderer:
    return renderer_for(5)


def render(renderer, heading=0.0, roll=0.0, pitch=0.0, offset=0.0, x_m=0.6):
    mount, pose = camera_pose(heading, roll, pitch, offset, x_m)
    return renderer.render(pose, np.random.default_rng(1), RenderOptions(), mount).image


def test_a_level_centred_camera_is_well_positioned(renderer):
    view = corridor_view(render(renderer))
    assert view.verdict is Verdict.WELL_POSITIONED
    assert len(view.edge_angles_deg) >= 6
    assert all(abs(a - 90) < 1.0 for a in view.edge_angles_deg)  # Table 5.3: 90 = vertical
    assert np.median(np.abs(np.array(view.edge_angles_deg) - 90)) < 0.2
    for est in (view.heading_deg, view.roll_deg, view.pitch_deg):
        assert abs(est.value) < 0.15 and 0 < est.sd < 0.2
    assert abs(view.offset_m.value) < 0.02
    assert view.vanishing_point_px == pytest.approx((CAM.cx, CAM.cy), abs=3)
    assert {"vertical edges", "corridor lines"} <= set(view.found) and len(view.corners) >= 2
    assert view.problems == ()


def test_the_exit_door_is_a_door_candidate(renderer):
    view = corridor_view(render(renderer))
    facing = [d for d in view.doors if d.wall == "facing"]
    assert len(facing) == 1
    door = facing[0]
    assert 0.85 <= door.width_m <= 1.1  # the leaf is 0.9 m, the frame 1.04 m
    # it is in the middle of the image, left edge first
    assert door.left.ideal.x0 < CAM.cx < door.right.ideal.x0
    assert all(d.left.ideal.midpoint[0] < d.right.ideal.midpoint[0] for d in view.doors)


@pytest.mark.parametrize(
    ("kwargs", "verdict"),
    [
        ({"heading": 8.0}, Verdict.LEFT_TILTED),
        ({"heading": -8.0}, Verdict.RIGHT_TILTED),
        ({"pitch": 3.0}, Verdict.DOWN_TILTED),
        ({"pitch": -3.0}, Verdict.UP_TILTED),
        ({"roll": 3.0}, Verdict.RIGHT_TILTED),
        ({"roll": -3.0}, Verdict.LEFT_TILTED),
        ({"offset": 0.3}, Verdict.WELL_POSITIONED),
    ],
)
def test_rendered_poses_are_measured_and_judged(renderer, kwargs, verdict):
    view = corridor_view(render(renderer, **kwargs))
    assert view.verdict is verdict
    truth = {"heading": 0.0, "roll": 0.0, "pitch": 0.0, "offset": 0.0, **kwargs}
    assert view.heading_deg.value == pytest.approx(truth["heading"], abs=0.15)
    assert view.roll_deg.value == pytest.approx(truth["roll"], abs=0.15)
    assert view.pitch_deg.value == pytest.approx(truth["pitch"], abs=0.15)
    # a skirting board or a ceiling seam can pass for a corner: the sd says how sure it is
    assert abs(view.offset_m.value - truth["offset"]) < max(0.03, 2 * view.offset_m.sd)


def test_the_image_signs_of_roll_pitch_and_heading(renderer):
    # roll right side down: the verticals' tops lean left, angles above 90
    rolled = corridor_view(render(renderer, roll=3.0))
    assert np.median(rolled.edge_angles_deg) == pytest.approx(93.0, abs=0.5)
    # looking down: the vanishing point above the principal point, verticals converge below:
    # left of the image centre they lean with their tops to the left (angles above 90)
    down = corridor_view(render(renderer, pitch=3.0))
    assert down.vanishing_point_px[1] < CAM.cy - 20
    left = [e.angle_deg for e in down.edges if e.ideal.midpoint[0] < CAM.cx - 100]
    right = [e.angle_deg for e in down.edges if e.ideal.midpoint[0] > CAM.cx + 100]
    assert min(left) > 90 > max(right)
    # turned left: the vanishing point right of it, at atan(heading) * fx
    turned = corridor_view(render(renderer, heading=8.0))
    vx = turned.vanishing_point_px[0]
    assert math.degrees(math.atan((vx - CAM.cx) / CAM.fx)) == pytest.approx(8.0, abs=0.15)


def test_grey_and_colour_frames_agree(renderer):
    bgr = render(renderer, heading=4.0)
    a = corridor_view(bgr)
    b = corridor_view(cv2.cvtColor(bgr, cv2.COLOR_BGR2GRAY))
    assert a.heading_deg == b.heading_deg and a.edge_angles_deg == b.edge_angles_deg


def test_a_blank_image_is_unknown_not_an_error():
    view = corridor_view(np.full((480, 640), 128, np.uint8))
    assert view.verdict is Verdict.UNKNOWN
    assert view.heading_deg is None and view.offset_m is None and view.edges == ()
    assert "fewer than two straight lines" in view.problems[0]


def test_vertical_lines_alone_give_edges_but_no_orientation():
    img = np.full((480, 640), 60, np.uint8)
    for x in (100, 250, 400, 520):
        cv2.line(img, (x, 60), (x + 2, 420), 220, 3)
    view = corridor_view(img)
    assert view.verdict is Verdict.UNKNOWN and view.heading_deg is None
    assert len(view.edges) >= 4 and "vertical edges" in view.found
    assert any("along or across" in p for p in view.problems)


# --- the verdict's rules -------------------------------------------------------------------


@pytest.mark.parametrize(
    ("heading", "roll", "pitch", "verdict"),
    [
        (0.0, 0.0, 0.0, "well positioned"),
        (1.9, -1.9, 1.9, "well positioned"),
        (0.0, 0.0, 2.1, "down-tilted"),
        (0.0, 0.0, -2.1, "up-tilted"),
        (5.0, 0.0, 2.5, "down-tilted"),  # pitch is judged first
        (2.5, 0.0, 0.0, "left-tilted"),
        (-2.5, 0.0, 0.0, "right-tilted"),
        (2.5, 3.0, 0.0, "left-tilted"),  # heading before roll
        (0.0, 3.0, 0.0, "right-tilted"),
        (0.0, -3.0, 0.0, "left-tilted"),
        (None, None, None, "unknown"),
        (None, 0.0, None, "well positioned"),
    ],
)
def test_verdict_rules(heading, roll, pitch, verdict):
    assert verdict_for(heading, roll, pitch).value == verdict


def test_tolerances_change_the_verdict():
    assert verdict_for(3.0, 0, 0, Tolerances(heading_deg=5.0)) is Verdict.WELL_POSITIONED
    assert verdict_for(0, 0, 1.0, Tolerances(pitch_deg=0.5)) is Verdict.DOWN_TILTED


# --- bad input -----------------------------------------------------------------------------


def test_an_image_of_another_size():
    with pytest.raises(ImageError, match="camera model 640 x 480"):
        corridor_view(np.zeros((240, 320), np.uint8))
    small = CameraModel(300.0, 300.0, 160.0, 120.0, width_px=320, height_px=240)
    assert corridor_view(np.zeros((240, 320), np.uint8), small).verdict is Verdict.UNKNOWN


def test_an_image_of_the_wrong_type():
    with pytest.raises(ImageError, match="8-bit"):
        corridor_view(np.zeros((480, 640), np.float32))


@pytest.mark.parametrize(
    ("make", "match"),
    [
        (lambda: Tolerances(heading_deg=0.0), "positive"),
        (lambda: Tolerances(roll_deg=-1), "positive"),
        (lambda: Tolerances(pitch_deg="2"), "number"),
        (lambda: CorridorGeometry(width_m=0.0), "width_m"),
        (lambda: CorridorGeometry(door_width_m=(1.2, 0.8)), "door_width_m"),
        (lambda: PositioningParams(inlier_deg=0.0), "inlier_deg"),
        (lambda: PositioningParams(vertical_deg=60.0), "45 degrees"),
        (lambda: PositioningParams(canny_high=10.0), "both"),
        (lambda: PositioningParams(canny_high=10.0, canny_low=20.0), "T1 > T2"),
        (lambda: PositioningParams(hough_threshold=0), "vote"),
    ],
)
def test_bad_parameters(make, match):
    with pytest.raises(ParameterError, match=match):
        params = make()  # most are refused when made
        corridor_view(np.zeros((480, 640), np.uint8), params=params)  # Hough's when used
