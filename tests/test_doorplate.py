"""Tests of doorplate detection, rectification and glare flagging.

Expected corners are known independently of the detector: plates drawn (in OpenCV's Hershey
fonts, not the renderer's) through a homography onto chosen corners, and frames of the
simulated corridor with the renderer's exact ground truth.
"""

import math
from dataclasses import FrozenInstanceError

import cv2
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from navigation.sim.render import RenderOptions, pose_facing
from vision.camera import THESIS_CAMERA, CameraModel
from vision.errors import ImageError, ParameterError
from vision.plate import (
    Advice,
    NoPlate,
    NoPlateReason,
    PlateDetection,
    PlateParams,
    assess_glare,
    detect_plate,
    detect_plates,
    rectify_plate,
)
from vision.plate.detect import inside_quads

# --- drawn plates ------------------------------------------------------------------------------


def plate_image(
    text=("DR. ANA LI",),
    border=0.05,
    w=600,
    h=240,
    face=225,
    ink=25,
    edge=30,
    font=cv2.FONT_HERSHEY_DUPLEX,
) -> np.ndarray:
    """A plate face on, w x h px: a light face, a dark border of border * h, centred lines."""
    img = np.full((h, w), face, np.uint8)
    if border:
        b = max(1, round(border * h))
        cv2.rectangle(img, (0, 0), (w - 1, h - 1), edge, 2 * b - 1)
    for i, line in enumerate(text):
        scale = 0.32 * h / 30 / len(text)
        (tw, th), _ = cv2.getTextSize(line, font, scale, 1)
        while tw > 0.8 * w:
            scale *= 0.9
            (tw, th), _ = cv2.getTextSize(line, font, scale, 1)
        y = int(h * (i + 0.5) / len(text) + th / 2)
        cv2.putText(
            img, line, ((w - tw) // 2, y), font, scale, ink, max(1, round(2 * scale)), cv2.LINE_AA
        )
    return img


def place(plate, quad, size=(480, 640), background=110.0, noise=2.0, blur=0.7, seed=0, onto=None):
    """The plate seen through the homography that puts its outline on ``quad`` (TL, TR, BR,
    BL, pixel-centre coordinates), on a mottled wall (or on ``onto``, float32), blurred and
    noisy, as uint8 grey; with ``noise=None``, the float32 image before blur and noise."""
    h, w = plate.shape
    src = np.array([[-0.5, -0.5], [w - 0.5, -0.5], [w - 0.5, h - 0.5], [-0.5, h - 0.5]])
    H = cv2.getPerspectiveTransform(src.astype(np.float32), np.asarray(quad, np.float32))
    s = max(0.5, 0.45 * w / np.linalg.norm(np.subtract(quad[1], quad[0])))  # area sampling
    face = cv2.GaussianBlur(plate.astype(np.float32), (0, 0), s)
    alpha = cv2.GaussianBlur(np.ones_like(face), (0, 0), s)
    rng = np.random.default_rng(seed)
    if onto is None:
        mottle = rng.normal(0, 6, (size[0] // 8, size[1] // 8)).astype(np.float32)
        onto = background + cv2.resize(mottle, size[::-1], interpolation=cv2.INTER_CUBIC)
    a = cv2.warpPerspective(alpha, H, size[::-1])
    img = onto * (1 - a) + cv2.warpPerspective(face, H, size[::-1])
    if noise is None:
        return img
    if blur:
        img = cv2.GaussianBlur(img, (0, 0), blur)
    img += rng.normal(0, noise, size)
    return np.clip(np.rint(img), 0, 255).astype(np.uint8)


def corner_errors(found, quad) -> np.ndarray:
    assert found.found, found
    return np.linalg.norm(found.corners - np.asarray(quad, float), axis=1)


QUADS = {
    "face on": [[200, 150], [440, 150], [440, 246], [200, 246]],
    "turned": [[180, 140], [420, 160], [420, 240], [180, 262]],
    "rolled": [[200, 150], [437, 183], [424, 278], [187, 245]],
    "large": [[100, 100], [540, 110], [540, 290], [100, 285]],
}


@pytest.mark.parametrize("quad", QUADS.values(), ids=QUADS.keys())
@pytest.mark.parametrize("border", [0.0, 0.03, 0.08], ids=["no border", "thin", "thick"])
@pytest.mark.parametrize(
    "font", [cv2.FONT_HERSHEY_DUPLEX, cv2.FONT_HERSHEY_SCRIPT_SIMPLEX], ids=["sans", "script"]
)
def test_finds_a_drawn_plate_at_its_corners(quad, border, font):
    img = place(plate_image(border=border, font=font), quad)
    found = detect_plate(img)
    assert isinstance(found, PlateDetection) and found.readable and not found.glare
    assert corner_errors(found, quad).max() < 1.0
    assert min(found.support) >= 0.9 and found.score > 0.8 and found.ink_frac > 0.02


def test_finds_a_two_line_plate_and_a_small_one():
    two = place(
        plate_image(("PROF. J. SMITH", "ROOM 2.01"), font=cv2.FONT_HERSHEY_TRIPLEX), QUADS["turned"]
    )
    assert corner_errors(detect_plate(two), QUADS["turned"]).max() < 2.0
    small = [[300, 200], [380, 200], [380, 232], [300, 232]]  # 80 x 32 px
    assert corner_errors(detect_plate(place(plate_image(border=0.08), small)), small).max() < 1.0


def test_corners_found_on_a_shrunk_image_give_the_same_plate():
    img = place(plate_image(border=0.05), QUADS["turned"])
    full, coarse = detect_plate(img), detect_plate(img, params=PlateParams(corner_scale=0.5))
    assert corner_errors(coarse, QUADS["turned"]).max() < 1.0
    assert np.abs(coarse.corners - full.corners).max() < 0.5  # refined at full resolution


def test_colour_input_gives_the_grey_result():
    img = place(plate_image(), QUADS["turned"])
    grey, colour = detect_plate(img), detect_plate(cv2.cvtColor(img, cv2.COLOR_GRAY2BGR))
    assert np.allclose(grey.corners, colour.corners)


@settings(max_examples=20, deadline=None)
@given(
    yaw=st.floats(-30, 30),
    pitch=st.floats(-12, 12),
    roll=st.floats(-6, 6),
    width=st.floats(110, 280),
    cx=st.floats(200, 440),
    cy=st.floats(150, 330),
    border=st.sampled_from([0.0, 0.04, 0.08]),
    seed=st.integers(0, 1000),
)
def test_finds_plates_in_any_plausible_pose(yaw, pitch, roll, width, cx, cy, border, seed):
    # a 0.30 x 0.12 m plate 1.5 m in front of a 680 px camera, turned in 3-D
    f, z = 680.0, 1.5
    r = np.radians([yaw, pitch, roll])
    ry = np.array(
        [[math.cos(r[0]), 0, math.sin(r[0])], [0, 1, 0], [-math.sin(r[0]), 0, math.cos(r[0])]]
    )
    rx = np.array(
        [[1, 0, 0], [0, math.cos(r[1]), -math.sin(r[1])], [0, math.sin(r[1]), math.cos(r[1])]]
    )
    rz = np.array(
        [[math.cos(r[2]), -math.sin(r[2]), 0], [math.sin(r[2]), math.cos(r[2]), 0], [0, 0, 1]]
    )
    half = np.array([[-1, -0.4, 0], [1, -0.4, 0], [1, 0.4, 0], [-1, 0.4, 0]]) * width * z / f / 2
    p = half @ (rz @ rx @ ry).T + [0, 0, z]
    quad = (p[:, :2] / p[:, 2:] * f + [cx, cy]).tolist()
    img = place(plate_image(border=border), quad, seed=seed)
    assert corner_errors(detect_plate(img), quad).max() < 1.5


def test_two_plates_are_both_found_best_first():
    left = [[60, 100], [260, 100], [260, 180], [60, 180]]
    right = [[380, 260], [560, 250], [560, 322], [380, 330]]
    first = place(plate_image(border=0.05), left, noise=None)
    img = place(plate_image(("ING. B. ROSSI",), border=0.03), right, onto=first)
    plates = detect_plates(img)
    assert len(plates) == 2
    assert plates[0].score >= plates[1].score
    found = sorted(plates, key=lambda p: p.corners[0, 0])
    assert corner_errors(found[0], left).max() < 1.0
    assert corner_errors(found[1], right).max() < 1.0
    assert detect_plate(img).corners_px == plates[0].corners_px


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 10_000))
def test_overlap_of_hypotheses_is_cv2s_point_in_polygon(seed):
    # the search's vectorised test, against cv2.pointPolygonTest point by point, with points
    # inside, outside and on the sides (where it defers to cv2 itself)
    rng = np.random.default_rng(seed)
    quad = np.array(QUADS[list(QUADS)[seed % 4]], float) + rng.normal(0, 3, (4, 2))
    on_side = quad + rng.uniform(0, 1, (4, 1)) * (quad[[1, 2, 3, 0]] - quad)
    points = np.concatenate([rng.uniform([50, 50], [600, 350], (40, 2)), on_side])
    quads = np.broadcast_to(quad, (len(points), 4, 2))
    expected = [
        cv2.pointPolygonTest(quad.astype(np.float32), (float(x), float(y)), False) >= 0
        for x, y in points
    ]
    assert inside_quads(points, quads).tolist() == expected


def test_results_are_frozen():
    found = detect_plate(place(plate_image(), QUADS["face on"]))
    with pytest.raises(FrozenInstanceError):
        found.score = 1.0  # type: ignore[misc]
    assert found.corners.shape == (4, 2) and len(found.corners_px) == 4


# --- no plate ------------------------------------------------------------------------------------


def test_a_flat_image_has_no_corners():
    found = detect_plate(np.full((480, 640), 120, np.uint8))
    assert isinstance(found, NoPlate) and not found.found
    assert found.reason is NoPlateReason.NO_CORNERS and "0 corners" in found.detail
    assert found.reason.value.startswith("no corners")


def test_a_blank_light_panel_is_not_a_plate():
    # a door handle, a blank sign: a light rectangle of a plate's shape, nothing written on it
    img = place(plate_image(text=(), border=0.0), QUADS["turned"])
    found = detect_plate(img)
    assert isinstance(found, NoPlate) and found.reason is NoPlateReason.NOT_A_PLATE


def test_dark_rectangles_and_texture_are_not_plates():
    rng = np.random.default_rng(5)
    img = cv2.GaussianBlur(rng.uniform(0, 255, (480, 640)).astype(np.float32), (0, 0), 2)
    img = np.clip((img - 128) * 3 + 128, 0, 255).astype(np.uint8)
    cv2.rectangle(img, (100, 100), (300, 180), 20, -1)  # dark, with light writing on it
    cv2.putText(img, "EXIT", (130, 160), cv2.FONT_HERSHEY_DUPLEX, 1.5, 230, 3)
    # (the light letters E, X, I side by side outline a light rectangle, dark between the
    # strokes; but only parts of its outline are edges)
    assert not detect_plate(img).found


# --- rendered frames -------------------------------------------------------------------------


@pytest.fixture(scope="module")
def renderer(renderer_for):
    return renderer_for(3)


def frame_of(renderer, world, door_id, distance_m, along_m=0.0, turn_deg=0.0, **options):
    door = world.door(door_id)
    x, y, yaw = pose_facing(world, door, distance_m)
    pose = (x + along_m, y, yaw + math.radians(turn_deg))
    frame = renderer.render(pose, np.random.default_rng(7), RenderOptions(**options))
    plate = next(p for p in frame.truth.plates if p.door_id == door_id)
    return frame.image, plate


@pytest.mark.parametrize(
    ("door_id", "distance_m", "along_m", "turn_deg"),
    [
        ("L2", 1.5, 0.0, 0.0),
        ("R4", 1.8, 0.3, 12.0),
        ("L4", 1.3, -0.2, -10.0),
        ("R2", 2.0, 0.2, 8.0),
    ],
)
def test_finds_rendered_plates_at_the_renderers_corners(
    renderer, world, door_id, distance_m, along_m, turn_deg
):
    image, truth = frame_of(renderer, world, door_id, distance_m, along_m, turn_deg)
    assert truth.visible and not truth.glare
    found = detect_plate(image, camera=THESIS_CAMERA)
    assert found.found and found.readable
    assert corner_errors(found, truth.corners_px).max() < 1.5
    # without the lens model the sides are fitted as straight lines in the distorted image
    assert corner_errors(detect_plate(image), truth.corners_px).max() < 2.0


def test_a_glared_rendered_plate_is_found_and_flagged_move(renderer, world):
    image, truth = frame_of(renderer, world, "L2", 1.5, glare=("L2",))
    found = detect_plate(image, camera=THESIS_CAMERA)
    assert found.found and found.glare and not found.readable
    assert found.advice is Advice.MOVE and found.saturated_frac > 0.2
    assert corner_errors(found, truth.corners_px).max() < 5.0  # a washed-out border


def test_an_overexposed_rendered_plate_with_intact_writing_is_readable(renderer, world):
    image, truth = frame_of(renderer, world, "R4", 1.5, gain=1.8)
    found = detect_plate(image, camera=THESIS_CAMERA)
    assert found.found and found.readable and found.saturated_frac > 0.5
    assert corner_errors(found, truth.corners_px).max() < 1.5


def test_the_exit_door_has_no_plate(renderer, world):
    door = world.door("EXIT")
    frame = renderer.render(pose_facing(world, door, 2.0), np.random.default_rng(1))
    assert not any(p.visible or p.cut_off for p in frame.truth.plates)
    found = detect_plate(frame.image, camera=THESIS_CAMERA)
    assert isinstance(found, NoPlate) and found.reason in set(NoPlateReason)


# --- glare on crops ------------------------------------------------------------------------


def crop_of(plate) -> np.ndarray:
    return cv2.resize(plate, (300, 120), interpolation=cv2.INTER_AREA)


def test_a_saturated_face_with_its_writing_is_no_glare():
    check = assess_glare(crop_of(plate_image(face=255, ink=40)))
    assert not check.glare and check.advice is None and check.saturated_frac > 0.6


def test_a_highlight_over_part_of_the_name_is_glare_move():
    img = plate_image(("DR. ALVARO MUNOZ",), face=200).astype(np.float32)
    yy, xx = np.mgrid[0:240, 0:600]
    img += 400 * np.exp(-((xx - 330) ** 2 + (yy - 120) ** 2) / 90.0**2)
    check = assess_glare(crop_of(np.clip(img, 0, 255).astype(np.uint8)))
    assert check.glare and check.advice is Advice.MOVE and check.hidden_run > 1.5


def test_a_highlight_at_the_end_of_the_name_is_glare_too():
    img = plate_image(("DR. ALVARO MUNOZ",), face=200).astype(np.float32)
    img[:, 380:] = 255  # the end of the name washed out; its start is left of the centre
    assert assess_glare(crop_of(np.clip(img, 0, 255).astype(np.uint8))).glare


def test_empty_margins_beside_a_short_line_are_no_glare():
    assert not assess_glare(crop_of(plate_image(("LI", "ROOM 2.01"), face=255))).glare


def test_a_washed_out_plate_is_glare_change_exposure():
    img = plate_image(face=255, ink=252)  # nothing left of the writing
    check = assess_glare(crop_of(img))
    assert check.glare and check.advice is Advice.CHANGE_EXPOSURE


def test_an_unsaturated_plate_is_no_glare():
    check = assess_glare(crop_of(plate_image()))
    assert check == type(check)(False, None, 0.0, 0.0)


# --- rectification ---------------------------------------------------------------------------


def test_rectified_plate_is_the_plate_face_on():
    plate = plate_image(border=0.05)
    quad = QUADS["turned"]
    crop = rectify_plate(place(plate, quad, noise=0.0, blur=0.0), quad, (300, 120))
    assert crop.shape == (120, 300) and crop.dtype == np.uint8
    expected = cv2.resize(plate, (300, 120), interpolation=cv2.INTER_AREA).astype(float)
    assert np.abs(crop - expected)[3:-3, 3:-3].mean() < 6.0


def test_rectified_crop_of_a_distorted_frame_through_the_lens_model():
    camera = THESIS_CAMERA
    plate = plate_image(border=0.05)
    quad = [[60, 40], [300, 50], [300, 146], [60, 140]]  # ideal pixels, near a corner
    ideal = place(plate, quad, noise=0.0, blur=0.0)
    mx, my = camera.distort_maps()
    distorted = cv2.remap(ideal, mx, my, cv2.INTER_LINEAR)
    seen = camera.distort_points(np.array(quad, float))
    straight = rectify_plate(ideal, quad, (300, 120)).astype(float)
    through = rectify_plate(distorted, seen, (300, 120), camera=camera).astype(float)
    plain = rectify_plate(distorted, seen, (300, 120)).astype(float)
    assert np.abs(through - straight).mean() < 3.0
    assert np.abs(through - straight).mean() < np.abs(plain - straight).mean()
    # and the detector, given the camera, finds the outline where the lens put it
    found = detect_plate(distorted, camera=camera)
    assert corner_errors(found, seen).max() < 1.5


# --- errors --------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("image", "words"),
    [
        ("frame.png", "numpy array"),
        (np.zeros((480, 640), np.float32), "uint8"),
        (np.zeros((480, 640), np.uint16), "uint8"),
        (np.zeros((480, 640, 2), np.uint8), "BGR"),
        (np.zeros((12, 640), np.uint8), "at least 16 x 16"),
    ],
)
def test_bad_images_say_how_to_fix_them(image, words):
    with pytest.raises(ImageError, match=words):
        detect_plate(image)
    with pytest.raises(ImageError, match=words):
        rectify_plate(image, QUADS["face on"])


def test_an_image_not_of_the_cameras_size():
    small = CameraModel(500.0, 500.0, 160.0, 120.0, width_px=320, height_px=240)
    with pytest.raises(ImageError, match="calibrated for this size"):
        detect_plate(np.zeros((480, 640), np.uint8), camera=small)


@pytest.mark.parametrize(
    ("kwargs", "words"),
    [({"camera": "thesis"}, "CameraModel"), ({"params": {"harris_k": 0.05}}, "PlateParams")],
)
def test_a_camera_or_params_of_the_wrong_type(kwargs, words):
    with pytest.raises(ParameterError, match=words):
        detect_plate(np.zeros((480, 640), np.uint8), **kwargs)


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("harris_k", 0.2),
        ("harris_sigma", 0.0),
        ("harris_threshold_rel", 1.0),
        ("harris_threshold_abs", -1.0),
        ("harris_nms_px", 0),
        ("harris_stride", 3),
        ("max_corners", 3),
        ("corner_scale", 2.0),
        ("max_refine", 0),
        ("min_height_px", 0.0),
        ("max_tilt_deg", (40.0, 95.0)),
        ("edge_min", 0.0),
        ("edge_angle_deg", 90.0),
        ("min_support", 0.0),
        ("min_outline_support", 1.5),
        ("border_frac", 0.5),
        ("min_contrast", -1.0),
        ("min_score", 1.0),
        ("saturation_level", 256),
        ("glare_run_frac", 0.0),
    ],
)
def test_a_parameter_out_of_range_names_itself(field, value):
    with pytest.raises(ParameterError, match=field):
        PlateParams(**{field: value})


@pytest.mark.parametrize("field", ["aspect_range", "width_range_px", "ink_range"])
def test_a_range_upside_down(field):
    with pytest.raises(ParameterError, match="min < max"):
        PlateParams(**{field: (5.0, 1.0)})


def test_a_parameter_of_the_wrong_type():
    with pytest.raises(ParameterError, match="give numbers"):
        PlateParams(harris_k="0.05")  # type: ignore[arg-type]


@pytest.mark.parametrize(
    ("corners", "words"),
    [
        ([[0, 0], [1, 0], [1, 1]], "shape"),
        ([[0, 0], [1, 0], [1, 1], [0, np.nan]], "finite"),
        ([["a", 0], [1, 0], [1, 1], [0, 1]], "TL, TR, BR, BL"),
    ],
)
def test_rectify_wants_four_finite_corners(corners, words):
    with pytest.raises(ParameterError, match=words):
        rectify_plate(np.zeros((480, 640), np.uint8), corners)


@pytest.mark.parametrize("size", [(300,), (300.0, 120.0), (4, 120), (300, 5000), (True, 120)])
def test_rectify_wants_a_sensible_size(size):
    with pytest.raises(ParameterError, match="size"):
        rectify_plate(np.zeros((480, 640), np.uint8), QUADS["face on"], size)


@pytest.mark.parametrize(
    ("plate", "words"),
    [
        (np.zeros((120, 300), np.float32), "uint8 grey crop"),
        (np.zeros((120, 300, 3), np.uint8), "uint8 grey crop"),
        ([[0]], "uint8 grey crop"),
        (np.zeros((6, 300), np.uint8), "at least 16 x 8"),
    ],
)
def test_assess_glare_wants_a_grey_crop(plate, words):
    with pytest.raises(ImageError, match=words):
        assess_glare(plate)
