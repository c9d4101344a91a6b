"""Tests of texture.model (train, save/load, classify_blocks) and texture.dataset.build_dataset.

Image folders are written with cv2.imwrite into pytest's temporary directories; the two
textures are easy to tell apart by eye (uniform noise, a smooth ramp), so the right labels are
known without running the code under test.
"""

from __future__ import annotations

import json
import re
import tempfile
from pathlib import Path

import cv2
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from texture.dataset import TextureDataset, TextureParams, build_dataset, read_grey
from texture.errors import DatasetError, ModelError
from texture.features import FEATURE_SETS
from texture.model import TextureModel, classify_blocks, train


def noise_image(rng: np.random.Generator, shape=(128, 128)) -> np.ndarray:
    return rng.integers(0, 256, shape, dtype=np.uint8)


def ramp_image(rng: np.random.Generator, shape=(128, 128)) -> np.ndarray:
    """A left-to-right grey ramp over the full range with a little noise."""
    ramp = np.tile(np.linspace(0.0, 255.0, shape[1]), (shape[0], 1))
    return np.clip(ramp + rng.normal(0.0, 2.0, shape), 0, 255).astype(np.uint8)


def write(path: Path, image: np.ndarray) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    assert cv2.imwrite(str(path), image)
    return path


@pytest.fixture(scope="module")
def texture_dirs(tmp_path_factory) -> dict[str, Path]:
    root = tmp_path_factory.mktemp("textures")
    rng = np.random.default_rng(0)
    for i in range(2):
        write(root / "noise" / f"n{i}.png", noise_image(rng))
        write(root / "smooth" / f"s{i}.png", ramp_image(rng))
    return {"noise": root / "noise", "smooth": root / "smooth"}


@pytest.fixture(scope="module")
def dataset(texture_dirs) -> TextureDataset:
    return build_dataset(texture_dirs, TextureParams(block_px=32))


def small_dataset(params: TextureParams, n: int = 12, seed: int = 0) -> TextureDataset:
    rng = np.random.default_rng(seed)
    d = len(params.features)
    return TextureDataset(
        X=rng.normal(size=(n, d)) * rng.uniform(0.1, 10.0, d),
        y=np.arange(n) % 2,
        groups=np.arange(n) // 3,
        origins_xy=np.zeros((n, 2), dtype=int),
        classes=("floor", "ceiling"),
        images=tuple(Path(f"i{g}.png") for g in range(n // 3)),
        params=params,
    )


def assert_same_model(a: TextureModel, b: TextureModel) -> None:
    assert a.params == b.params
    assert a.classes == b.classes
    assert a.columns == b.columns
    assert a.k == b.k
    assert a.feature_names == b.feature_names
    for left, right in (
        (a.X, b.X),
        (a.y, b.y),
        (a.standardiser.mean, b.standardiser.mean),
        (a.standardiser.scale, b.standardiser.scale),
    ):
        assert left.dtype == right.dtype
        np.testing.assert_array_equal(left, right)


# --- train -------------------------------------------------------------------------------------

CUSTOM = TextureParams(
    block_px=16,
    levels=16,
    distance_px=2,
    features=("asm_0", "con_45", "cor_mean", "ent_range", "idm_90"),
    equalise=False,
)


def test_train_standardises_the_chosen_columns():
    data = small_dataset(CUSTOM)
    model = train(data, k=3, columns=(4, 1, 2))
    raw = data.X[:, [4, 1, 2]]
    np.testing.assert_allclose(model.standardiser.mean, raw.mean(axis=0))
    np.testing.assert_allclose(model.standardiser.scale, raw.std(axis=0))
    np.testing.assert_allclose(model.X, (raw - raw.mean(axis=0)) / raw.std(axis=0))
    np.testing.assert_array_equal(model.y, data.y)
    assert model.columns == (4, 1, 2)
    assert model.feature_names == ("idm_90", "con_45", "cor_mean")
    assert model.k == 3
    assert train(data).columns == (0, 1, 2, 3, 4)


@pytest.mark.parametrize("k", [0, 12])
def test_train_rejects_k_outside_the_samples(k):
    with pytest.raises(ModelError, match=rf"k = {k} .* 12 samples"):
        train(small_dataset(CUSTOM), k=k)


# --- save and load -----------------------------------------------------------------------------


def test_save_load_round_trip_keeps_everything(tmp_path):
    model = train(small_dataset(CUSTOM), k=3, columns=(4, 1, 2))
    path = tmp_path / "model.npz"
    model.save(path)
    assert_same_model(TextureModel.load(path), model)


@settings(max_examples=20, deadline=None)
@given(
    block_px=st.integers(2, 128),
    levels=st.integers(2, 256),
    distance_px=st.integers(1, 5),
    equalise=st.booleans(),
    features=st.lists(st.sampled_from(FEATURE_SETS["full"]), min_size=1, max_size=6, unique=True),
    k=st.integers(1, 11),
    data=st.data(),
)
def test_save_load_round_trip_property(block_px, levels, distance_px, equalise, features, k, data):
    params = TextureParams(block_px, levels, distance_px, tuple(features), equalise)
    columns = data.draw(
        st.lists(st.integers(0, len(features) - 1), min_size=1, max_size=len(features), unique=True)
    )
    model = train(small_dataset(params, seed=block_px), k=k, columns=columns)
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "m.npz"
        model.save(path)
        assert_same_model(TextureModel.load(path), model)


def test_load_missing_file(tmp_path):
    path = tmp_path / "absent.npz"
    with pytest.raises(ModelError, match="no such model file") as info:
        TextureModel.load(path)
    assert str(path) in str(info.value)


def write_text(path: Path) -> None:
    path.write_text("this is not a model\n", encoding="utf-8")


def write_npy(path: Path) -> None:
    with path.open("wb") as fh:  # a NumPy file, but one array rather than an archive
        np.save(fh, np.arange(5.0))


def write_npz_without_meta(path: Path) -> None:
    with path.open("wb") as fh:
        np.savez(fh, X=np.zeros((2, 2)), y=np.zeros(2))


def write_npz_with_bad_json(path: Path) -> None:
    with path.open("wb") as fh:
        np.savez(
            fh,
            X=np.zeros((2, 2)),
            y=np.zeros(2),
            mean=np.zeros(2),
            scale=np.ones(2),
            meta=np.array("{not json"),
        )


def write_broken_zip(path):  # a zip's magic, then nothing a zip has: zipfile.BadZipFile
    path.write_bytes(b"PK\x03\x04 not really a zip")


@pytest.mark.parametrize(
    "writer",
    [write_text, write_npy, write_npz_without_meta, write_npz_with_bad_json, write_broken_zip],
)
def test_load_a_file_that_is_not_a_model(tmp_path, writer):
    path = tmp_path / "model.npz"
    writer(path)
    with pytest.raises(ModelError, match="not a texture model") as info:
        TextureModel.load(path)
    assert str(path) in str(info.value)


def test_load_a_model_of_another_format(tmp_path):
    good = tmp_path / "good.npz"
    train(small_dataset(CUSTOM)).save(good)
    with np.load(good) as archive:
        arrays = {name: archive[name] for name in archive.files}
    meta = json.loads(str(arrays["meta"]))
    meta["format"] = "mailbot-texture-model/0"
    arrays["meta"] = np.array(json.dumps(meta))
    old = tmp_path / "old.npz"
    with old.open("wb") as fh:
        np.savez(fh, **arrays)
    with pytest.raises(ModelError, match=r"'mailbot-texture-model/0'.*retrain") as info:
        TextureModel.load(old)
    assert str(old) in str(info.value)


# --- classify_blocks ---------------------------------------------------------------------------


def test_classify_blocks_labels_the_two_halves(dataset, tmp_path):
    assert dataset.classes == ("noise", "smooth")
    model = train(dataset, k=3)
    rng = np.random.default_rng(42)
    image = np.hstack([noise_image(rng, (256, 128)), ramp_image(rng, (256, 128))])
    result = classify_blocks(model, image)
    expected = np.zeros((8, 8), dtype=int)
    expected[:, 4:] = 1  # the right four block columns are the ramp
    np.testing.assert_array_equal(result.labels, expected)
    assert result.classes == ("noise", "smooth")
    assert result.block_px == 32
    assert result.shares == {"noise": 0.5, "smooth": 0.5}
    assert sum(result.shares.values()) == pytest.approx(1.0)
    # A saved and reloaded model classifies alike.
    model.save(tmp_path / "m.npz")
    again = classify_blocks(TextureModel.load(tmp_path / "m.npz"), image)
    np.testing.assert_array_equal(again.labels, result.labels)


def test_classify_blocks_shares_sum_to_one_on_a_cropped_grid(dataset):
    model = train(dataset, k=1)
    rng = np.random.default_rng(5)
    image = noise_image(rng, (100, 70))  # 3 x 2 blocks of 32 px, the remainder left out
    result = classify_blocks(model, image)
    assert result.labels.shape == (3, 2)
    assert (result.labels == 0).all()
    assert result.shares == {"noise": 1.0, "smooth": 0.0}


# --- build_dataset -----------------------------------------------------------------------------


def test_build_dataset_layout(tmp_path):
    rng = np.random.default_rng(1)
    write(tmp_path / "a" / "x1.png", noise_image(rng, (64, 96)))  # 2 rows x 3 columns
    write(tmp_path / "a" / "x2.png", noise_image(rng, (32, 64)))  # 1 x 2
    write(tmp_path / "b" / "y1.png", ramp_image(rng, (64, 64)))  # 2 x 2
    data = build_dataset({"a": tmp_path / "a", "b": tmp_path / "b"}, TextureParams(block_px=32))
    assert data.classes == ("a", "b")
    assert data.X.shape == (12, 20)
    assert data.X.dtype == np.float64
    np.testing.assert_array_equal(data.y, [0] * 8 + [1] * 4)
    np.testing.assert_array_equal(data.groups, [0] * 6 + [1] * 2 + [2] * 4)
    origins = [(0, 0), (32, 0), (64, 0), (0, 32), (32, 32), (64, 32)]  # x1: row by row
    origins += [(0, 0), (32, 0)]  # x2
    origins += [(0, 0), (32, 0), (0, 32), (32, 32)]  # y1
    np.testing.assert_array_equal(data.origins_xy, origins)
    assert data.images == (
        tmp_path / "a" / "x1.png",
        tmp_path / "a" / "x2.png",
        tmp_path / "b" / "y1.png",
    )


def test_build_dataset_skips_files_that_are_not_images(tmp_path):
    rng = np.random.default_rng(2)
    write(tmp_path / "a" / "one.png", noise_image(rng, (32, 64)))
    write(tmp_path / "a" / "two.BMP", noise_image(rng, (32, 64)))
    (tmp_path / "a" / "notes.txt").write_text("not an image")
    (tmp_path / "a" / "data.csv").write_text("1,2,3")
    (tmp_path / "a" / ".hidden.png").write_bytes(b"editor backup")
    (tmp_path / "a" / "folder.png").mkdir()
    write(tmp_path / "b" / "three.jpg", ramp_image(rng, (32, 64)))
    data = build_dataset({"a": tmp_path / "a", "b": tmp_path / "b"}, TextureParams(block_px=32))
    assert data.images == (
        tmp_path / "a" / "one.png",
        tmp_path / "a" / "two.BMP",
        tmp_path / "b" / "three.jpg",
    )
    np.testing.assert_array_equal(data.y, [0, 0, 0, 0, 1, 1])


@pytest.mark.parametrize(("names", "shown"), [(["a"], "(a)"), ([], "(none)")])
def test_build_dataset_needs_enough_classes(tmp_path, names, shown):
    dirs = {
        name: write(tmp_path / name / "i.png", np.zeros((32, 32), np.uint8)).parent
        for name in names
    }
    with pytest.raises(
        DatasetError, match=rf"{len(names)} class given {re.escape(shown)}.* at least 2"
    ):
        build_dataset(dirs)


def test_build_dataset_missing_folder(tmp_path, texture_dirs):
    missing = tmp_path / "nowhere"
    with pytest.raises(DatasetError, match="not a folder") as info:
        build_dataset({"noise": texture_dirs["noise"], "other": missing})
    assert str(missing) in str(info.value)


def test_build_dataset_folder_without_images(tmp_path, texture_dirs):
    empty = tmp_path / "empty"
    empty.mkdir()
    (empty / "readme.txt").write_text("no pictures here")
    with pytest.raises(DatasetError, match="no images") as info:
        build_dataset({"noise": texture_dirs["noise"], "empty": empty})
    assert str(empty) in str(info.value)


def test_build_dataset_png_that_is_not_an_image(tmp_path, texture_dirs):
    fake = tmp_path / "fake" / "photo.png"
    fake.parent.mkdir()
    fake.write_bytes(b"\x89PNG but not really")
    with pytest.raises(DatasetError, match="not a readable image") as info:
        build_dataset({"noise": texture_dirs["noise"], "fake": fake.parent})
    assert str(fake) in str(info.value)


def test_build_dataset_16_bit_png(tmp_path, texture_dirs):
    deep = write(tmp_path / "deep" / "d.png", np.full((64, 64), 40000, np.uint16))
    with pytest.raises(DatasetError, match="16-bit image; convert it to 8-bit") as info:
        build_dataset({"noise": texture_dirs["noise"], "deep": deep.parent})
    assert str(deep) in str(info.value)


def test_build_dataset_block_larger_than_an_image(tmp_path, texture_dirs):
    tiny = write(tmp_path / "tiny" / "t.png", np.zeros((16, 24), np.uint8))
    with pytest.raises(
        DatasetError, match=r"block size 32 px is larger than the image \(24 x 16"
    ) as info:
        build_dataset(
            {"noise": texture_dirs["noise"], "tiny": tiny.parent}, TextureParams(block_px=32)
        )
    assert str(tiny) in str(info.value)


def test_build_dataset_class_with_one_block(tmp_path, texture_dirs):
    single = write(tmp_path / "single" / "s.png", np.zeros((32, 40), np.uint8))
    with pytest.raises(DatasetError, match=r"class 'single' has 1 block\(s\) of 32 px"):
        build_dataset(
            {"noise": texture_dirs["noise"], "single": single.parent}, TextureParams(block_px=32)
        )


def test_read_grey_missing_file(tmp_path):
    path = tmp_path / "gone.png"
    with pytest.raises(DatasetError, match="no such file") as info:
        read_grey(path)
    assert str(path) in str(info.value)


def test_read_grey_converts_colour(tmp_path):
    bgr = np.zeros((4, 4, 3), np.uint8)
    bgr[..., 2] = 255  # pure red: grey 0.299 * 255 = 76
    grey = read_grey(write(tmp_path / "red.png", bgr))
    assert grey.shape == (4, 4)
    assert grey.dtype == np.uint8
    np.testing.assert_array_equal(grey, 76)
