"""Tests of texture.imagefile: the one reader of image files.

Files are made by OpenCV's encoders (real files of every format) or by hand from the formats'
specifications (headers that claim a huge size, damaged structures); the expected sizes are
the ones the files were made with.
"""

import logging
import os
import struct
import zlib

import cv2
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from texture.errors import DatasetError, ImageFileError
from texture.imagefile import (
    DEFAULT_LIMIT,
    ImageLimit,
    image_header,
    read_image_file,
    shown_name,
)

SUFFIXES = {"PNG": ".png", "JPEG": ".jpg", "BMP": ".bmp", "TIFF": ".tif"}


def encoded(image: np.ndarray, suffix: str, *params: int) -> bytes:
    ok, buffer = cv2.imencode(suffix, image, list(params))
    assert ok
    return buffer.tobytes()


def noise(shape, seed=0) -> np.ndarray:
    return np.random.default_rng(seed).integers(0, 256, shape).astype(np.uint8)


def chunk(kind: bytes, body: bytes) -> bytes:
    return struct.pack(">I", len(body)) + kind + body + struct.pack(">I", zlib.crc32(kind + body))


def png(width: int, height: int, idat: bytes = zlib.compress(b"\x00\x00")) -> bytes:
    """A PNG of a claimed size, its chunks well formed (the pixels need not be there)."""
    ihdr = struct.pack(">IIBBBBB", width, height, 8, 0, 0, 0, 0)
    signature = b"\x89PNG\r\n\x1a\n"
    return signature + chunk(b"IHDR", ihdr) + chunk(b"IDAT", idat) + chunk(b"IEND", b"")


@pytest.fixture
def no_decoding(monkeypatch):
    """Fail the test if anything is decoded."""

    def refuse(*args, **kwargs):
        pytest.fail("cv2.imdecode was called on a file the header check should have refused")

    monkeypatch.setattr(cv2, "imdecode", refuse)


# --- what the header says ---------------------------------------------------------------------


@settings(max_examples=40, deadline=None)
@given(
    width=st.integers(1, 40),
    height=st.integers(1, 40),
    channels=st.sampled_from([1, 3]),
    fmt=st.sampled_from(["PNG", "JPEG", "BMP", "TIFF", "PNM"]),
)
def test_the_header_gives_the_size_every_format_was_written_with(width, height, channels, fmt):
    shape = (height, width) if channels == 1 else (height, width, 3)
    suffix = SUFFIXES.get(fmt, ".pgm" if channels == 1 else ".ppm")
    data = encoded(noise(shape), suffix)
    header = image_header(data)
    assert (header.format, header.width_px, header.height_px) == (fmt, width, height)
    assert header.pixels == width * height


@pytest.mark.parametrize(
    ("suffix", "params"),
    [
        (".png", ()),
        (".jpg", ()),
        (".jpg", (cv2.IMWRITE_JPEG_PROGRESSIVE, 1)),
        (".jpg", (cv2.IMWRITE_JPEG_RST_INTERVAL, 1)),
        (".bmp", ()),
        (".tif", ()),
        (".ppm", ()),
        (".ppm", (cv2.IMWRITE_PXM_BINARY, 0)),
    ],
)
def test_every_cut_of_a_file_is_refused(suffix, params):
    data = encoded(noise((9, 7, 3)), suffix, *params)
    assert image_header(data).width_px == 7
    # an ASCII PPM cut inside its last number cannot be told from a whole one: cut before it
    ends = range(len(data) - 4) if params == (cv2.IMWRITE_PXM_BINARY, 0) else range(len(data))
    for n in ends:
        with pytest.raises(ImageFileError):
            image_header(data[:n])


def test_a_cut_file_is_refused_as_truncated_before_any_decoding(tmp_path, no_decoding, capfd):
    path = tmp_path / "half.jpg"
    data = encoded(noise((48, 64, 3)), ".jpg")
    path.write_bytes(data[: len(data) // 2])
    with pytest.raises(ImageFileError, match=r"half\.jpg: not a readable image: .* truncated"):
        read_image_file(path)
    assert capfd.readouterr().err == ""


# --- how big ---------------------------------------------------------------------------------


def test_a_huge_image_is_refused_from_its_header_naming_the_setting(tmp_path, no_decoding):
    path = tmp_path / "huge.png"
    path.write_bytes(png(20000, 20000))
    limit = ImageLimit(50_000_000, "[io] max_image_pixels")
    with pytest.raises(ImageFileError) as info:
        read_image_file(path, limit)
    message = str(info.value)
    assert message.startswith(f"{path}: 20000 x 20000 px (400,000,000 pixels)")
    assert "above the limit of 50,000,000 ([io] max_image_pixels)" in message
    assert "raise [io] max_image_pixels" in message


def test_the_limit_takes_an_image_of_its_size_and_refuses_one_pixel_more(tmp_path):
    path = tmp_path / "x.png"
    path.write_bytes(encoded(noise((5, 7)), ".png"))
    assert read_image_file(path, ImageLimit(35)).shape == (5, 7)
    with pytest.raises(ImageFileError, match=r"7 x 5 px \(35 pixels\), above the limit of 34"):
        read_image_file(path, ImageLimit(34))


def test_a_file_larger_than_any_image_of_the_limit_is_not_read(tmp_path, no_decoding):
    path = tmp_path / "big.png"
    limit = ImageLimit(10)
    with path.open("wb") as file:
        file.truncate(limit.max_bytes + 1)  # sparse: no disk is used
    with pytest.raises(ImageFileError, match=r"big\.png: 67,108,945 bytes, more than any image"):
        read_image_file(path, limit)


@pytest.mark.parametrize(
    ("value", "words"), [(0, "use at least 1"), (True, "whole"), (1.5, "whole")]
)
def test_a_limit_is_a_positive_whole_number(value, words):
    with pytest.raises(ImageFileError, match=words):
        ImageLimit(value)


def test_the_default_limit_is_the_configurations():
    from navigation.config import Config

    io = Config().io
    assert io.max_image_pixels == DEFAULT_LIMIT.max_pixels
    assert io.image_limit() == ImageLimit(DEFAULT_LIMIT.max_pixels, "[io] max_image_pixels")


# --- names and files -------------------------------------------------------------------------


def test_a_name_that_is_not_utf8_is_read_and_printed(tmp_path):
    image = noise((6, 8, 3))
    name = os.fsencode(tmp_path) + b"/bad\xff\xfe.png"
    with open(name, "wb") as file:  # noqa: PTH123 (a bytes name: pathlib takes str only)
        file.write(encoded(image, ".png"))
    assert np.array_equal(read_image_file(name), image)
    assert np.array_equal(read_image_file(os.fsdecode(name)), image)
    missing = os.fsencode(tmp_path) + b"/gone\xff.png"
    with pytest.raises(ImageFileError) as info:
        read_image_file(missing)
    assert str(info.value) == f"{tmp_path}/gone\\xff.png: no such file; check the path"
    str(info.value).encode("ascii")  # printable on any terminal
    assert shown_name(missing) == f"{tmp_path}/gone\\xff.png"


@pytest.mark.parametrize(
    ("make", "words"),
    [
        (lambda p: None, "no such file; check the path"),
        (lambda p: p.mkdir(), "a folder, not an image file"),
        (lambda p: os.mkfifo(p), "not a regular file"),
        (lambda p: p.write_bytes(b""), "the file is empty"),
        (lambda p: p.write_bytes(b"hello world"), r"not a PNG, .* \(it begins with 68 65 6c 6c"),
        (lambda p: p.write_bytes(b"RIFF\0\0\0\0WEBPVP8 "), "a WebP file; save it as PNG"),
        (lambda p: p.write_bytes(b"GIF89a" + bytes(20)), "a GIF file; save it as PNG"),
    ],
)
def test_what_is_not_an_image_file_is_named(tmp_path, make, words, no_decoding):
    path = tmp_path / "x.png"
    make(path)
    with pytest.raises(ImageFileError, match=rf"x\.png: .*{words}"):
        read_image_file(path)


def test_a_file_that_cannot_be_opened(tmp_path, monkeypatch):
    path = tmp_path / "x.png"
    path.write_bytes(encoded(noise((4, 4)), ".png"))

    def denied(self, *args, **kwargs):
        raise PermissionError(13, "Permission denied")

    monkeypatch.setattr(type(path), "open", denied)
    with pytest.raises(ImageFileError, match=r"x\.png: cannot read it \(Permission denied\)"):
        read_image_file(path)


def test_an_image_file_error_is_a_data_set_error_of_texture():
    assert issubclass(ImageFileError, DatasetError) and issubclass(ImageFileError, ValueError)


# --- damaged structures ----------------------------------------------------------------------


def _replace(data: bytes, old: bytes, new: bytes) -> bytes:
    assert old in data
    return data.replace(old, new, 1)


_SMALL_BMP = encoded(noise((4, 4, 3)), ".bmp")
_SMALL_TIFF = encoded(noise((4, 4)), ".tif")


@pytest.mark.parametrize(
    ("data", "words"),
    [
        (png(4, 4)[:29] + b"\0\0\0\0" + png(4, 4)[33:], "the CRC of its IHDR chunk"),
        (b"\x89PNG\r\n\x1a\n" + chunk(b"IDAT", b"x") + chunk(b"IEND", b""), "begin with an IHDR"),
        (png(0, 4), "a size of 0 x 4 px"),
        (b"\xff\xd8\x00\x00", "no marker at byte 2"),
        (b"\xff\xd8\xff\xd9", "it ends before its image data"),
        (b"\xff\xd8\xff\xda\x00\x02\xff\xd9", "its image data come before its frame header"),
        (b"\xff\xd8\xff\xc0\x00\x0b\x08\x00\x00\x00\x08\x01\x01\x11\x00", "DNL marker"),
        (b"\xff\xd8\xff\xc0\x00\x05\x08\x00\x08", "its frame header is too short"),
        (_SMALL_BMP[:14] + struct.pack("<I", 99) + _SMALL_BMP[18:], "header size 99"),
        (_SMALL_BMP[:18] + struct.pack("<i", 0) + _SMALL_BMP[22:], "a size of 0 x 4 px"),
        (_replace(_SMALL_TIFF, b"\x00\x01\x03\x00", b"\x99\x99\x03\x00"), "no width or height"),
        (_replace(_SMALL_TIFF, b"\x11\x01\x04\x00", b"\x99\x99\x04\x00"), "where its pixels are"),
        (b"P4\n8 8\n" + bytes(8), "a P4 portable-anymap file; only PGM and PPM"),
        (b"P5\n2 2\n0\n" + bytes(4), "its largest value 0 is not in 1 to 65535"),
        (b"P5\n2 2", "it ends inside its header"),
    ],
)
def test_a_damaged_structure_is_named(data, words):
    with pytest.raises(ImageFileError, match=words):
        image_header(data)


def test_a_jpeg_with_corrupt_data_is_refused_with_the_decoders_words_and_no_noise(tmp_path, capfd):
    data = bytearray(encoded(noise((64, 64, 3)), ".jpg"))
    sos = data.find(b"\xff\xda")
    start = sos + 2 + int.from_bytes(data[sos + 2 : sos + 4], "big")
    corrupt = bytes(data[: start + (len(data) - start) // 3]) + b"\xff\xd9"  # data lost, EOI kept
    path = tmp_path / "corrupt.jpg"
    path.write_bytes(corrupt)
    with pytest.raises(
        ImageFileError, match=r"corrupt\.jpg: .*the decoder says: Corrupt JPEG data"
    ):
        read_image_file(path)
    assert capfd.readouterr().err == ""


def test_a_png_with_a_bad_crc_is_refused_with_the_decoders_words_and_no_noise(tmp_path, capfd):
    data = bytearray(encoded(noise((16, 16)), ".png"))
    at = data.find(b"IDAT")
    length = int.from_bytes(data[at - 4 : at], "big")
    data[at + 4 + length] ^= 0xFF  # the chunk's CRC, its data intact
    path = tmp_path / "crc.png"
    path.write_bytes(bytes(data))
    with pytest.raises(ImageFileError, match=r"crc\.png: .*the decoder says: libpng error: .*CRC"):
        read_image_file(path)
    assert capfd.readouterr().err == ""


# --- what the decoder says -------------------------------------------------------------------


def _decoder_saying(monkeypatch, words: bytes, result):
    def decode(buffer, flags):
        os.write(2, words)
        return result

    monkeypatch.setattr(cv2, "imdecode", decode)


def test_a_decoders_remark_on_a_good_file_goes_to_the_debug_log(
    tmp_path, monkeypatch, capfd, caplog
):
    path = tmp_path / "x.png"
    path.write_bytes(encoded(noise((4, 4)), ".png"))
    _decoder_saying(
        monkeypatch, b"libpng warning: iCCP: known incorrect sRGB profile\n", noise((4, 4))
    )
    with caplog.at_level(logging.DEBUG, logger="texture.imagefile"):
        assert read_image_file(path).shape == (4, 4)
    assert capfd.readouterr().err == ""
    assert "the decoder says: libpng warning: iCCP" in caplog.text


def test_a_decoders_report_of_damage_refuses_the_file(tmp_path, monkeypatch, capfd):
    path = tmp_path / "x.jpg"
    path.write_bytes(encoded(noise((4, 4)), ".jpg"))
    _decoder_saying(monkeypatch, b"Premature end of JPEG file\n", noise((4, 4)))
    with pytest.raises(ImageFileError, match="the decoder says: Premature end of JPEG file"):
        read_image_file(path)
    assert capfd.readouterr().err == ""


def test_a_decoder_that_gives_nothing_and_says_nothing(tmp_path, monkeypatch):
    path = tmp_path / "x.png"
    path.write_bytes(encoded(noise((4, 4)), ".png"))
    _decoder_saying(monkeypatch, b"", None)
    with pytest.raises(
        ImageFileError, match=r"x\.png: not a readable image \(OpenCV cannot decode"
    ):
        read_image_file(path)


def test_an_opencv_error_in_decoding_is_refused_with_its_words(tmp_path, monkeypatch):
    path = tmp_path / "x.png"
    path.write_bytes(encoded(noise((4, 4)), ".png"))

    def decode(buffer, flags):  # a genuine cv2.error, as OpenCV raises it
        cv2.imencode(".nosuchformat", np.zeros((1, 1), np.uint8))

    monkeypatch.setattr(cv2, "imdecode", decode)
    with pytest.raises(ImageFileError, match=r"the decoder says: OpenCV: could not find encoder"):
        read_image_file(path)


def test_without_a_file_descriptor_2_the_file_is_read_all_the_same(tmp_path, monkeypatch):
    path = tmp_path / "x.png"
    image = noise((4, 4))
    path.write_bytes(encoded(image, ".png"))

    def no_descriptor(fd):
        raise OSError(9, "Bad file descriptor")

    monkeypatch.setattr(os, "dup", no_descriptor)
    assert np.array_equal(read_image_file(path), image)


def test_a_16_bit_image_is_refused(tmp_path):
    path = tmp_path / "deep.png"
    path.write_bytes(encoded(np.full((4, 4), 40000, np.uint16), ".png"))
    with pytest.raises(ImageFileError, match=r"deep\.png: 16-bit image; convert it to 8-bit"):
        read_image_file(path)


def test_images_come_back_as_opencv_decodes_them(tmp_path):
    for image in (noise((5, 6)), noise((5, 6, 3)), noise((5, 6, 4))):
        path = tmp_path / "x.png"
        path.write_bytes(encoded(image, ".png"))
        assert np.array_equal(read_image_file(path), image)
