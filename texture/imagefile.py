"""The one reader of image files, for every package: bytes in, checked, then decoded.

    image = read_image_file(path)                    # uint8 (H, W) or (H, W, C), as OpenCV
    image = read_image_file(path, ImageLimit(10_000_000, "[io] max_image_pixels"))
    header = image_header(data)                      # format and size; nothing decoded

It cannot crash on a file's name: the file is opened by Python (any bytes in its name) and its
bytes handed to ``cv2.imdecode``, never the name to ``cv2.imread`` (which segfaults on a name
that is not UTF-8). Before anything is decoded, the header gives the format and the size, and
the file's structure is walked to its end, so that

* a file of another format than those below is refused by name, as is an empty one;
* an image above the pixel limit is refused before its pixels take memory (a 20000 x 20000
  PNG of a few megabytes would decode to 1.2 GB);
* a truncated file (a JPEG without its end-of-image marker, a PNG without its IEND chunk, a
  BMP, TIFF or PNM shorter than its pixels) or one whose structure is damaged is refused, and
  the decoder never sees it.

What the decoders still print (libjpeg's "Corrupt JPEG data", libpng's warnings) goes to a
buffer while they run, not to the terminal: damage they report refuses the file, with their
words in the message; other remarks go to the debug log. (While a file decodes, the process's
file descriptor 2 points at that buffer: another thread's stderr output in those milliseconds
is caught there too.)

Formats: PNG, JPEG (baseline and progressive), BMP, TIFF (classic, not BigTIFF), PGM and PPM
(binary P5/P6 and ASCII P2/P3), the files of :data:`IMAGE_SUFFIXES`. The reader lives in
``texture`` because it is the lowest package that every package reading image files may
import (``navigation`` reads through it with :func:`navigation.io.read_image`; ``texture``
itself, for its data sets).
"""

import contextlib
import logging
import os
import re
import stat
import struct
import sys
import tempfile
import threading
import zlib
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from texture.errors import ImageFileError

__all__ = [
    "DEFAULT_LIMIT",
    "IMAGE_SUFFIXES",
    "ImageHeader",
    "ImageLimit",
    "image_header",
    "read_image_file",
    "shown_name",
]

log = logging.getLogger(__name__)

IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff", ".pgm", ".ppm")
"""The suffixes of the files a folder of images is made of (lower case)."""

_FORMATS = "PNG, JPEG, BMP, TIFF, PGM or PPM"
_CONVERT = "save it as PNG or JPEG (e.g. `convert in.webp out.png`), or leave it out"
_RESAVE = "save it again from the original, or leave it out"


@dataclass(frozen=True)
class ImageLimit:
    """The largest image the reader decodes.

    Attributes:
        max_pixels: width x height above which a file is refused, before decoding.
        setting: how the user raises it, for the message (a configuration key).
    """

    max_pixels: int = 50_000_000
    setting: str = "max_pixels"

    def __post_init__(self) -> None:
        if isinstance(self.max_pixels, bool) or not isinstance(self.max_pixels, int):
            raise ImageFileError(f"max_pixels = {self.max_pixels!r}: give a whole number")
        if self.max_pixels < 1:
            raise ImageFileError(f"max_pixels = {self.max_pixels}: use at least 1")

    @property
    def max_bytes(self) -> int:
        """The largest file read: the limit's pixels uncompressed at 16-bit RGBA (8 bytes a
        pixel) and 64 MiB of metadata. A larger file is not an image of the limit's size."""
        return 8 * self.max_pixels + (64 << 20)


DEFAULT_LIMIT = ImageLimit()


@dataclass(frozen=True)
class ImageHeader:
    """What a file's header says.

    Attributes:
        format: "PNG", "JPEG", "BMP", "TIFF" or "PNM".
        width_px, height_px: the image's size.
    """

    format: str
    width_px: int
    height_px: int

    @property
    def pixels(self) -> int:
        """width x height."""
        return self.width_px * self.height_px


def shown_name(path: str | bytes | os.PathLike) -> str:
    """A file's name as a message shows it: its bytes as UTF-8, those that are not as ``\\xff``
    (so that printing the message cannot fail)."""
    return os.fsencode(path).decode("utf-8", "backslashreplace")


def read_image_file(
    path: str | bytes | os.PathLike, limit: ImageLimit = DEFAULT_LIMIT
) -> np.ndarray:
    """An 8-bit image file as OpenCV decodes it, unchanged: uint8 (H, W), (H, W, 3) BGR or
    (H, W, 4) BGRA.

    Args:
        path: the file (a name of any bytes).
        limit: the largest image decoded.

    Raises:
        ImageFileError: naming the file: missing, not a regular file, unreadable, empty, of
            another format, truncated or damaged, above the limit, or not 8-bit.
    """
    name = shown_name(path)
    data = _file_bytes(path, name, limit)
    try:
        header = image_header(data)
    except ImageFileError as err:
        raise ImageFileError(f"{name}: not a readable image: {err}") from None
    if header.pixels > limit.max_pixels:
        raise ImageFileError(
            f"{name}: {header.width_px} x {header.height_px} px ({header.pixels:,} pixels), above "
            f"the limit of {limit.max_pixels:,} ({limit.setting}); shrink the image, or raise "
            f"{limit.setting} if this machine has the memory"
        )
    image = _decode(data, name)
    if image.dtype != np.uint8:
        raise ImageFileError(
            f"{name}: {image.dtype.itemsize * 8}-bit image; convert it to 8-bit first, e.g. "
            "`convert in.png -depth 8 out.png`"
        )
    return image


def _file_bytes(path: str | bytes | os.PathLike, name: str, limit: ImageLimit) -> bytes:
    path = Path(os.fsdecode(path))  # a name that is not UTF-8 keeps its bytes (surrogates)
    try:
        info = path.stat()
        if stat.S_ISDIR(info.st_mode):
            raise ImageFileError(f"{name}: a folder, not an image file; give an image file")
        if not stat.S_ISREG(info.st_mode):
            raise ImageFileError(
                f"{name}: not a regular file (a device, a pipe); give an image file"
            )
        if info.st_size > limit.max_bytes:
            raise ImageFileError(
                f"{name}: {info.st_size:,} bytes, more than any image within the limit of "
                f"{limit.max_pixels:,} pixels ({limit.setting}) can take; leave it out"
            )
        with path.open("rb") as file:
            return file.read(limit.max_bytes + 1)
    except FileNotFoundError:
        raise ImageFileError(f"{name}: no such file; check the path") from None
    except OSError as err:
        raise ImageFileError(
            f"{name}: cannot read it ({err.strerror or err}); check the path and its permissions"
        ) from None


# --- headers ---------------------------------------------------------------------------------


def image_header(data: bytes) -> ImageHeader:
    """The format and size of an image file's bytes, its structure checked to the end.

    Args:
        data: the whole file.

    Raises:
        ImageFileError: empty, another format, a header out of range, or a file truncated or
            damaged (the message says which, without the file's name).
    """
    if not data:
        raise ImageFileError(f"the file is empty (0 bytes); {_RESAVE}")
    for magic, parse in _PARSERS:
        if data.startswith(magic):
            return parse(data)
    for magic, what in _OTHERS:
        if data.startswith(magic) or (what == "WebP" and data[8:12] == b"WEBP"):
            raise ImageFileError(f"a {what} file; {_CONVERT}")
    raise ImageFileError(f"not a {_FORMATS} file (it begins with {data[:8].hex(' ')}); {_CONVERT}")


def _truncated(where: str) -> ImageFileError:
    return ImageFileError(f"the file is truncated ({where}); {_RESAVE}")


def _damaged(what: str) -> ImageFileError:
    return ImageFileError(f"the file is damaged ({what}); {_RESAVE}")


def _sized(fmt: str, width: int, height: int) -> ImageHeader:
    if width < 1 or height < 1:
        raise _damaged(f"its header gives a size of {width} x {height} px")
    return ImageHeader(fmt, width, height)


def _png(data: bytes) -> ImageHeader:
    # The chunks are walked to IEND (a cut file ends before it); only IHDR's CRC is checked
    # here: the decoder checks the others, and its words on a bad one refuse the file.
    pos, size = 8, None
    while True:
        if pos + 12 > len(data):
            raise _truncated("it ends before its IEND chunk")
        length, kind = struct.unpack_from(">I4s", data, pos)
        end = pos + 12 + length
        if end > len(data):
            raise _truncated(f"its {kind.decode('latin-1')} chunk is cut short")
        if size is None:
            (crc,) = struct.unpack_from(">I", data, end - 4)
            if kind != b"IHDR" or length != 13:
                raise _damaged("it does not begin with an IHDR chunk")
            if zlib.crc32(data[pos + 4 : end - 4]) != crc:
                raise _damaged("the CRC of its IHDR chunk does not match")
            size = _sized("PNG", *struct.unpack_from(">II", data, pos + 8))
        if kind == b"IEND":
            return size
        pos = end


_SOF = {0xC0, 0xC1, 0xC2, 0xC3, 0xC5, 0xC6, 0xC7, 0xC9, 0xCA, 0xCB, 0xCD, 0xCE, 0xCF}
# the next marker after entropy-coded data: 0xFF, then neither a stuffed 0x00, a restart
# marker (0xD0-0xD7) nor a fill byte 0xFF
_NEXT_MARKER = re.compile(rb"\xff[^\x00\xd0-\xd7\xff]")


def _jpeg(data: bytes) -> ImageHeader:
    pos, size, scanned = 2, None, False
    n = len(data)
    while True:
        if pos >= n:
            raise _truncated("it ends before its end-of-image marker")
        if data[pos] != 0xFF:
            raise _damaged(f"no marker at byte {pos}")
        while pos < n and data[pos] == 0xFF:  # fill bytes
            pos += 1
        if pos >= n:
            raise _truncated("it ends before its end-of-image marker")
        marker = data[pos]
        pos += 1
        if marker == 0xD9:
            if size is None or not scanned:
                raise _damaged("it ends before its image data")
            return size
        if 0xD0 <= marker <= 0xD7 or marker == 0x01:
            continue  # markers without a segment
        if pos + 2 > n:
            raise _truncated("it ends inside a segment")
        (length,) = struct.unpack_from(">H", data, pos)
        if length < 2 or pos + length > n:
            raise _truncated("it ends inside a segment")
        if marker in _SOF:
            if length < 8:
                raise _damaged("its frame header is too short")
            height, width = struct.unpack_from(">HH", data, pos + 3)
            if height == 0:
                raise ImageFileError(
                    "a JPEG whose height is given after its data (a DNL marker), which is not "
                    f"supported; {_CONVERT}"
                )
            size = size or _sized("JPEG", width, height)
        pos += length
        if marker == 0xDA:  # start of scan: entropy-coded data up to the next marker
            if size is None:
                raise _damaged("its image data come before its frame header")
            scanned = True
            found = _NEXT_MARKER.search(data, pos)
            if found is None:
                raise _truncated("its image data end before the end-of-image marker")
            pos = found.start()


def _bmp(data: bytes) -> ImageHeader:
    if len(data) < 26:
        raise _truncated("it ends inside its header")
    offset, dib = struct.unpack_from("<II", data, 10)
    if dib == 12:
        width, height, _, bpp = struct.unpack_from("<HHHH", data, 18)
        compression, stored = 0, 0
    elif dib in (40, 52, 56, 64, 108, 124):
        if len(data) < 14 + dib:
            raise _truncated("it ends inside its header")
        width, height, _, bpp, compression, stored = struct.unpack_from("<iiHHII", data, 18)
    else:
        raise _damaged(f"its header size {dib} is not one of a BMP's")
    size = _sized("BMP", width, abs(height))
    if compression in (0, 3, 6):  # uncompressed rows (bit fields too), padded to 4 bytes
        stored = (width * bpp + 31) // 32 * 4 * size.height_px
    if offset + stored > len(data):
        raise _truncated(f"its pixels need {offset + stored:,} bytes, it has {len(data):,}")
    return size


# bytes per value of each field type (TIFF 6.0, section 2; 13 is IFD, of TIFF/EP)
_TIFF_SIZES = {1: 1, 2: 1, 3: 2, 4: 4, 5: 8, 6: 1, 7: 1, 8: 2, 9: 4, 10: 8, 11: 4, 12: 8, 13: 4}
_TIFF_TAGS = {256, 257, 273, 279, 324, 325}  # width, length, strips, tiles: SHORT or LONG


def _tiff(data: bytes) -> ImageHeader:
    order = "<" if data[:2] == b"II" else ">"
    if len(data) < 8:
        raise _truncated("it ends inside its header")
    (ifd,) = struct.unpack_from(order + "I", data, 4)
    if ifd + 2 > len(data):
        raise _truncated("its directory is beyond its end")
    (count,) = struct.unpack_from(order + "H", data, ifd)
    if ifd + 2 + 12 * count + 4 > len(data):  # the entries, then the next directory's offset
        raise _truncated("its directory is cut short")
    tags: dict[int, tuple[int, ...]] = {}
    for i in range(count):
        entry = ifd + 2 + 12 * i
        tag, kind, n = struct.unpack_from(order + "HHI", data, entry)
        size = n * _TIFF_SIZES.get(kind, 1)
        at = entry + 8 if size <= 4 else struct.unpack_from(order + "I", data, entry + 8)[0]
        if at + size > len(data):
            raise _truncated(f"the values of its tag {tag} are beyond its end")
        if tag in _TIFF_TAGS and kind in (3, 4):
            tags[tag] = struct.unpack_from(f"{order}{n}{'H' if kind == 3 else 'I'}", data, at)
    if not tags.get(256) or not tags.get(257):
        raise _damaged("its directory gives no width or height")
    size = _sized("TIFF", tags[256][0], tags[257][0])
    offsets, counts = (
        (tags.get(273), tags.get(279)) if 273 in tags else (tags.get(324), tags.get(325))
    )
    if not offsets or not counts or len(offsets) != len(counts):
        raise _damaged("its directory does not say where its pixels are")
    end = max(o + c for o, c in zip(offsets, counts, strict=True))
    if end > len(data):
        raise _truncated(f"its pixels need {end:,} bytes, it has {len(data):,}")
    return size


_PNM_TOKEN = re.compile(rb"(?:\s|#[^\n]*\n)*(\d+)")


def _pnm(data: bytes) -> ImageHeader:
    kind = data[:2]
    if kind not in (b"P2", b"P3", b"P5", b"P6"):
        raise ImageFileError(
            f"a {kind.decode('latin-1')} portable-anymap file; only PGM and PPM (P2, P3, P5, P6) "
            f"are read: {_CONVERT}"
        )
    pos, values = 2, []
    for _ in range(3):
        found = _PNM_TOKEN.match(data, pos)
        if found is None:
            raise _truncated("it ends inside its header")
        values.append(int(found.group(1)))
        pos = found.end()
    width, height, maxval = values
    size = _sized("PNM", width, height)
    if not 1 <= maxval <= 65535:
        raise _damaged(f"its largest value {maxval} is not in 1 to 65535")
    samples = width * height * (1 if kind in (b"P2", b"P5") else 3)
    if kind in (b"P5", b"P6"):
        need = pos + 1 + samples * (1 if maxval < 256 else 2)  # one whitespace, then the pixels
        if need > len(data):
            raise _truncated(f"its pixels need {need:,} bytes, it has {len(data):,}")
    elif len(data[pos:].split()) < samples:
        raise _truncated(f"it has fewer than its {samples:,} values")
    return size


_PARSERS = (
    (b"\x89PNG\r\n\x1a\n", _png),
    (b"\xff\xd8", _jpeg),
    (b"BM", _bmp),
    (b"II*\x00", _tiff),
    (b"MM\x00*", _tiff),
    (b"P", _pnm),
)
# formats OpenCV might read that this reader does not: named, so that the message says what
_OTHERS = (
    (b"RIFF", "WebP"),
    (b"GIF8", "GIF"),
    (b"II+\x00", "BigTIFF"),
    (b"MM\x00+", "BigTIFF"),
    (b"\x00\x00\x00\x0cjP  ", "JPEG 2000"),
    (b"\xff\x4f\xff\x51", "JPEG 2000"),
    (b"v/1\x01", "OpenEXR"),
    (b"#?RADIANCE", "Radiance HDR"),
    (b"\x59\xa6\x6a\x95", "Sun raster"),
)


# --- decoding --------------------------------------------------------------------------------

_DECODING = threading.Lock()  # one decode at a time owns file descriptor 2
# what a decoder says when the data are damaged, rather than a remark on a good file
_DAMAGE = re.compile(r"corrupt|premature|truncat|error|invalid|bad ", re.IGNORECASE)


def _decode(data: bytes, name: str) -> np.ndarray:
    buffer = np.frombuffer(data, np.uint8)
    failure = ""
    with _DECODING, _stderr_caught() as said:
        try:
            image = cv2.imdecode(buffer, cv2.IMREAD_UNCHANGED)
        except cv2.error as err:  # OpenCV's own checks (its pixel limit, a bad header)
            image, failure = None, f"OpenCV: {getattr(err, 'err', None) or err}"
    words = " ".join(" ".join([*said, failure]).split())
    if image is None or _DAMAGE.search(words):
        because = f"the decoder says: {words}" if words else "OpenCV cannot decode it"
        raise ImageFileError(f"{name}: not a readable image ({because}); {_RESAVE}")
    if words:
        log.debug("%s: the decoder says: %s", name, words)
    return image


@contextlib.contextmanager
def _stderr_caught() -> Iterator[list[str]]:
    """File descriptor 2 into a temporary file for the block; what was written there is in
    the list yielded, once the block has ended. Without a usable descriptor 2 (a daemon that
    closed it), nothing is caught."""
    said: list[str] = []
    try:
        saved = os.dup(2)
    except OSError:
        yield said
        return
    try:
        with tempfile.TemporaryFile() as caught:
            sys.stderr.flush()
            os.dup2(caught.fileno(), 2)
            try:
                yield said
            finally:
                os.dup2(saved, 2)
                caught.seek(0)
                said.append(caught.read(4096).decode("utf-8", "replace"))
    finally:
        os.close(saved)
