"""Tests of the doorplates-on-photographs data set: reproducible, labelled where the plate is."""

import dataclasses
import json

import cv2
import numpy as np
import pytest
from fontTools.ttLib import TTFont
from PIL import ImageFont

from navigation.cli.main import main
from navigation.errors import UsageError
from navigation.sim.datasets.photoplates import (
    FONTS,
    PHOTOS,
    PlateStyle,
    composite_plate,
    font_path,
    load_photo,
    plate_face,
    plate_homography,
    plate_texts,
    write_photo_dataset,
)
from navigation.world import default_world

FRAMES = 10  # eight plates, two bare photographs


def records(labels):
    return [json.loads(line) for line in labels.read_text(encoding="utf-8").splitlines()]


@pytest.fixture(scope="module")
def dataset(tmp_path_factory):
    out = tmp_path_factory.mktemp("photoplates")
    summary = write_photo_dataset(out, FRAMES, 5)
    labels, n = summary.labels, summary.images
    return out, records(labels), n


def unit_to_image(corners):
    """The homography from the unit plate to the image, from the labelled corners only."""
    unit = np.float32([[0, 0], [1, 0], [1, 1], [0, 1]])
    return cv2.getPerspectiveTransform(unit, np.float32(corners))


def at(image, h, s, t):
    """The grey level at the unit plate's point (s, t), bilinearly interpolated."""
    p = h @ [s, t, 1.0]
    x, y = p[:2] / p[2]
    grey = cv2.cvtColor(image, cv2.COLOR_BGR2GRAY).astype(np.float32)
    return float(cv2.getRectSubPix(grey, (1, 1), (float(x), float(y)))[0, 0])


def test_same_seed_same_bytes(tmp_path, dataset):
    out, _, _ = dataset
    again = write_photo_dataset(tmp_path / "a", FRAMES, 5).labels
    other = write_photo_dataset(tmp_path / "b", 2, 6).labels
    assert again.read_bytes() == (out / "labels.jsonl").read_bytes() != other.read_bytes()
    for rec in records(again):
        assert (again.parent / rec["image"]).read_bytes() == (out / rec["image"]).read_bytes()


def test_views_are_640_by_480_and_every_fifth_is_a_bare_photograph(dataset):
    out, recs, n = dataset
    assert n == len(recs) == FRAMES
    for i, rec in enumerate(recs):
        assert cv2.imread(str(out / rec["image"])).shape == (480, 640, 3)
        assert rec["truth"]["photo"] == PHOTOS[i % len(PHOTOS)]
        if i % 5 == 4:
            assert rec["image"] == f"photoplates_none_{i:04d}.png"
            assert not {"text", "corners", "visible", "glare"} & rec.keys()
        else:
            assert rec["image"] == f"photoplates_{i:04d}.png"
            assert rec["text"] in plate_texts(default_world())
            assert rec["visible"] is True and rec["glare"] is False


def test_labelled_corners_are_where_the_plate_is(dataset):
    out, recs, _ = dataset
    checked = 0
    for rec in (r for r in recs if "corners" in r):
        t = rec["truth"]
        corners = np.array(rec["corners"])
        assert (corners >= 4).all() and (corners < np.array([640, 480]) - 4).all()
        image = cv2.imread(str(out / rec["image"]))
        h = unit_to_image(corners)
        side_px = np.linalg.norm(corners[1] - corners[0])
        border_s = t["border_frac"] / t["aspect"]  # the border's width, over the plate's
        if border_s * side_px < 3 or (t["margin_frac"] - border_s) * side_px < 4:
            continue  # too thin to sample without the blur mixing it with its neighbours
        face = float(cv2.cvtColor(np.uint8([[t["face_bgr"]]]), cv2.COLOR_BGR2GRAY)[0, 0])
        border = float(cv2.cvtColor(np.uint8([[t["border_bgr"]]]), cv2.COLOR_BGR2GRAY)[0, 0])
        between = (border_s + t["margin_frac"]) / 2  # face between the border and the writing
        for s in (between, 1 - between):
            assert abs(at(image, h, s, 0.5) - face) < 0.1 * face + 12
            assert (
                abs(at(image, h, border_s / 2 if s < 0.5 else 1 - border_s / 2, 0.5) - border) < 25
            )
        checked += 1
    assert checked >= 3


def test_the_composite_puts_the_outline_on_the_labelled_corners():
    """A big, sharp, rectangular plate: the outline's anti-aliased edge at the label's."""
    style = PlateStyle(
        "DejaVuSerif.ttf", 2.5, (240, 240, 240), (20, 20, 20), (0, 0, 0), 0.08, 0.1, 0.35
    )
    photo = np.full((480, 640, 3), 128, np.uint8)
    h = plate_homography(250, 2.5, 0.0, 0.0, 0.0, 600.0, (320.25, 240.5))
    image = composite_plate(photo, plate_face("DR. ÁLVARO MUÑOZ", style, 1000), h)
    corners = (h @ np.array([[0, 0, 1], [1, 1, 1]]).T).T
    (left, top), (right, bottom) = corners[:, :2] / corners[:, 2:]
    assert (right - left, bottom - top) == pytest.approx((250, 100))
    row = image[240, :, 0].astype(float)
    # a pixel the outline crosses is covered in proportion: grey 128 outside, 20 inside
    x = int(np.floor(left + 0.5))
    cover = x + 0.5 - left
    assert row[x] == pytest.approx(128 * (1 - cover) + 20 * cover, abs=1.5)
    assert row[x - 1] == 128 and row[x + 2] == 20 and row[x + 14] == 240  # margin
    assert np.all(image[: int(top) - 1] == 128) and np.all(image[int(bottom) + 2 :] == 128)


def test_no_font_is_the_renderers_and_each_writes_every_name():
    letters = {ord(c) for text in plate_texts(default_world()) for c in text}
    for name in FONTS:
        family, style = ImageFont.truetype(str(font_path(name)), 12).getname()
        assert (family, style) != ("DejaVu Sans", "Bold")
        assert letters <= TTFont(font_path(name)).getBestCmap().keys()


def test_fonts_used_are_of_the_list(dataset):
    used = {r["truth"]["font"] for r in dataset[1] if "corners" in r}
    assert used <= set(FONTS) and "DejaVuSans-Bold.ttf" not in used


def test_every_photograph_loads_without_a_download():
    for name in PHOTOS:
        photo = load_photo(name)
        assert photo.dtype == np.uint8 and photo.ndim == 3 and photo.shape[2] == 3


def test_bad_frames():
    with pytest.raises(UsageError, match="frames = 0: use a whole number of at least 1"):
        write_photo_dataset("/tmp/never", 0, 1)


def test_bad_seed():
    with pytest.raises(UsageError, match="seed = -3: use a whole number of at least 0"):
        write_photo_dataset("/tmp/never", 1, -3)


def test_a_world_without_people():
    world = dataclasses.replace(default_world(), people=())
    with pytest.raises(UsageError, match="no people"):
        write_photo_dataset("/tmp/never", 1, 0, world=world)


def test_a_plate_out_of_view_or_a_bad_image():
    style = PlateStyle("DejaVuSerif.ttf", 2.5, (240,) * 3, (20,) * 3, (0,) * 3, 0.08, 0.1, 0.35)
    face = plate_face("DR. X", style, 100)
    photo = np.zeros((480, 640, 3), np.uint8)
    with pytest.raises(UsageError, match="not wholly in view"):
        composite_plate(photo, face, plate_homography(200, 2.5, 0, 0, 0, 600, (10, 10)))
    with pytest.raises(UsageError, match="BGR uint8"):
        composite_plate(photo[:, :, 0], face, plate_homography(200, 2.5, 0, 0, 0, 600, (320, 240)))
    with pytest.raises(UsageError, match=r"font 'Comic\.ttf'"):
        plate_face("DR. X", dataclasses.replace(style, font="Comic.ttf"), 100)
    with pytest.raises(UsageError, match="photo 'lena'"):
        load_photo("lena")


def test_sim_dataset_command(capsys, tmp_path):
    code = main(
        [
            "sim",
            "dataset",
            "--kind",
            "photoplates",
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
    assert json.loads(out)["images"] == {"photoplates": 2}
    assert len(records(tmp_path / "labels.jsonl")) == 2


@pytest.mark.parametrize(
    ("option", "value", "words"),
    [("--frames", "0", "0: give at least 1 image"), ("--seed", "-1", "-1: give a non-negative")],
)
def test_sim_dataset_command_bad_frames_or_seed_is_a_usage_error(
    capsys, tmp_path, option, value, words
):
    with pytest.raises(SystemExit) as stop:
        main(["sim", "dataset", "--kind", "photoplates", option, value, "--out", str(tmp_path)])
    assert stop.value.code == 2
    assert f"argument {option}: {words}" in capsys.readouterr().err
    assert not any(tmp_path.iterdir())  # nothing written
