"""OCR engines behind one interface: ``engine.read(crop) -> OcrResult``.

Engines:

- ``"tesserocr"``: Tesseract in-process through the ``tesserocr`` bindings. One API object is made
  once and reused (loading the models takes ~0.1 s; a read of a plate a few ms), guarded by a lock
  so that threads may share an engine.
- ``"pytesseract"``: the same Tesseract through ``pytesseract``, which starts a ``tesseract``
  process and writes temporary files on every call (about 30x slower; the reference it is
  measured against in ``bench/ocr.py``).
- ``"tesseract"``: whichever of the two is installed, ``tesserocr`` first.
- ``"template"``: the thesis's own method, template matching over connected components
  (:mod:`vision.ocr_template`); needs only OpenCV and a font, so it always works.

Tesseract reads in single-line mode (page segmentation mode 7) with the Spanish and English
models, in that order: ``"spa+eng"``. The order matters: with ``"eng+spa"`` Tesseract's first
(English) model wins and drops the accents and tildes of plates about 200 px wide; with
``"spa+eng"`` they stay (see ``bench/ocr.py`` for the figures). Every engine first prepares the
crop with :func:`vision.ocr_prep.prepare_line`: contrast normalisation, the text line found and
everything else painted out, upscaling to a standard cap height, a white border.

The language data is looked up in, in turn: the ``tessdata`` argument, ``$TESSDATA_PREFIX``, the
directory the ``tesseract`` program reports, and the usual Debian, Homebrew and /usr/local
places; the wheels of ``tesserocr`` bring their own Tesseract library but no language data.

Example::

    engine = make_engine("tesseract")
    result = engine.read(grey_crop)   # OcrResult(text='DR. ÁLVARO MUÑOZ', confidence=0.93, ...)
"""

import logging
import os
import re
import shutil
import subprocess
import threading
import time
import unicodedata
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import Protocol, runtime_checkable

import numpy as np

from vision.errors import OcrError, OcrUnavailable
from vision.ocr.prep import prepare_line

__all__ = [
    "ENGINES",
    "INSTALL_HINT",
    "TESSERACT_LANG",
    "OcrEngine",
    "OcrResult",
    "PytesseractEngine",
    "TesserocrEngine",
    "available_engines",
    "find_tessdata",
    "make_engine",
]

log = logging.getLogger(__name__)

TESSERACT_LANG = "spa+eng"
INSTALL_HINT = "apt-get install tesseract-ocr tesseract-ocr-eng tesseract-ocr-spa"
ENGINES = ("tesseract", "tesserocr", "pytesseract", "template")
# cap height of the line handed to Tesseract, px (bench/ocr.py: 16-24 read best on plates
# 100-200 px wide; larger upscales of tiny text blur the accents away)
_TESS_CAP_PX = 20.0
_TESS_SHARPEN = 1.0  # unsharp mask after upscaling: accents of small plates survive more often
_PSM_SINGLE_LINE = 7
_TESSDATA_PLACES = (
    "/usr/share/tesseract-ocr/5/tessdata",
    "/usr/share/tesseract-ocr/4.00/tessdata",
    "/usr/share/tessdata",
    "/usr/local/share/tessdata",
    "/usr/local/share/tesseract-ocr/5/tessdata",
    "/opt/homebrew/share/tessdata",
)


@dataclass(frozen=True)
class OcrResult:
    """What an engine read.

    Attributes:
        text: the line, NFC-normalised, runs of white space as one space ("" for nothing).
        confidence: the engine's own confidence, 0..1 (Tesseract's mean word confidence; the
            template engine's mean correlation); not comparable across engines.
        engine: the engine's name ("tesserocr", "pytesseract" or "template").
        elapsed_s: wall time of the read, preparation included, s.
    """

    text: str
    confidence: float
    engine: str
    elapsed_s: float


@runtime_checkable
class OcrEngine(Protocol):
    """An OCR engine: reads one line of text from a grey crop."""

    name: str

    def read(self, crop: np.ndarray) -> OcrResult:
        """Read the line of text in a grey uint8 (H, W) crop.

        Raises:
            ImageError: the crop is not a grey uint8 image of at least 8 x 8 px.
        """
        ...

    def close(self) -> None:
        """Release what the engine holds; idempotent."""
        ...


def _clean(text: str) -> str:
    return " ".join(unicodedata.normalize("NFC", text).split())


def _has_langs(path: Path, lang: str) -> bool:
    return all((path / f"{code}.traineddata").is_file() for code in lang.split("+"))


@lru_cache(maxsize=4)
def _tesseract_reported_dir(prefix: str | None = None) -> str | None:
    """The tessdata directory the ``tesseract`` program reports, if it is installed. Cached per
    value of TESSDATA_PREFIX (``prefix``), which changes what the program reports."""
    exe = shutil.which("tesseract")
    if exe is None:
        return None
    try:
        out = subprocess.run(
            [exe, "--list-langs"], capture_output=True, text=True, timeout=10, check=False
        )
    except (OSError, subprocess.TimeoutExpired):
        return None
    m = re.search(r'"([^"]+)"', out.stdout + out.stderr)
    return m.group(1) if m else None


def find_tessdata(lang: str = TESSERACT_LANG, tessdata: str | Path | None = None) -> Path:
    """The directory holding the ``.traineddata`` files of every language in ``lang``.

    Args:
        lang: Tesseract languages joined by "+", e.g. "spa+eng".
        tessdata: a directory to use instead of searching.

    Raises:
        OcrUnavailable: no such directory; the message says where it looked and what to install.
    """
    if tessdata is not None:
        places = [Path(tessdata)]
    else:
        places = []
        if os.environ.get("TESSDATA_PREFIX"):
            prefix = Path(os.environ["TESSDATA_PREFIX"])
            places += [prefix, prefix / "tessdata"]  # Tesseract 4/5 and 3 conventions
        reported = _tesseract_reported_dir(os.environ.get("TESSDATA_PREFIX"))
        if reported:
            places.append(Path(reported))
        places += [Path(p) for p in _TESSDATA_PLACES]
    for place in places:
        if _has_langs(place, lang):
            return place
    where = ", ".join(str(p) for p in dict.fromkeys(places))
    raise OcrUnavailable(
        f"no Tesseract language data for {lang!r} in {where}; install it "
        f"({INSTALL_HINT}) or set TESSDATA_PREFIX to the directory with "
        f"{', '.join(c + '.traineddata' for c in lang.split('+'))}"
    )


class TesserocrEngine:
    """Tesseract in-process through ``tesserocr``: one API object, reused, behind a lock.

    Args:
        lang: Tesseract languages, "spa+eng" by default (keep Spanish first: see the module).
        tessdata: the language data directory (default: :func:`find_tessdata`).
        cap_height_px: the cap height the line is scaled to before Tesseract reads it.
        whitelist: if given, the only characters Tesseract may output.

    Raises:
        OcrUnavailable: ``tesserocr`` does not import, or the language data is missing.
    """

    name = "tesserocr"

    def __init__(
        self,
        lang: str = TESSERACT_LANG,
        tessdata: str | Path | None = None,
        cap_height_px: float = _TESS_CAP_PX,
        whitelist: str | None = None,
    ) -> None:
        try:
            import tesserocr  # optional: one engine of several
        except ImportError as err:
            raise OcrUnavailable(
                f"the tesserocr bindings do not import ({err}); pip install tesserocr, "
                f"and {INSTALL_HINT}"
            ) from err
        self.lang = lang
        self.cap_height_px = cap_height_px
        self.tessdata = find_tessdata(lang, tessdata)
        try:
            self._api = tesserocr.PyTessBaseAPI(
                path=str(self.tessdata) + os.sep, lang=lang, psm=_PSM_SINGLE_LINE
            )
        except RuntimeError as err:
            raise OcrUnavailable(
                f"Tesseract could not load {lang!r} from {self.tessdata} ({err}); {INSTALL_HINT}"
            ) from err
        # images come without a resolution; say one so that Tesseract does not guess and warn
        self._api.SetVariable("user_defined_dpi", "300")
        if whitelist:
            self._api.SetVariable("tessedit_char_whitelist", whitelist)
        self._lock = threading.Lock()
        self.version = tesserocr.tesseract_version().split()[1]
        log.debug("tesserocr %s, %s from %s", self.version, lang, self.tessdata)

    def read(self, crop: np.ndarray) -> OcrResult:
        """Read the line of text in a grey uint8 (H, W) crop (see :class:`OcrEngine`)."""
        t0 = time.perf_counter()
        line = prepare_line(crop, self.cap_height_px, _TESS_SHARPEN)
        if line.empty:
            return OcrResult("", 0.0, self.name, time.perf_counter() - t0)
        img = np.ascontiguousarray(line.grey)
        h, w = img.shape
        with self._lock:
            if self._api is None:
                raise OcrUnavailable("this tesserocr engine is closed; make a new one")
            self._api.SetImageBytes(img.tobytes(), w, h, 1, w)
            text = self._api.GetUTF8Text()
            conf = self._api.MeanTextConf() / 100.0
            self._api.Clear()
        return OcrResult(_clean(text), max(0.0, conf), self.name, time.perf_counter() - t0)

    def close(self) -> None:
        """Free the Tesseract API object; idempotent."""
        with self._lock:
            if self._api is not None:
                self._api.End()
                self._api = None

    def __enter__(self) -> "TesserocrEngine":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class PytesseractEngine:
    """Tesseract through ``pytesseract``: one ``tesseract`` process per read.

    Args:
        lang: Tesseract languages, "spa+eng" by default.
        tessdata: the language data directory (default: :func:`find_tessdata`).
        cap_height_px: the cap height the line is scaled to before Tesseract reads it.
        whitelist: if given, the only characters Tesseract may output.

    Raises:
        OcrUnavailable: ``pytesseract`` or the ``tesseract`` program is missing, or the language
            data.
    """

    name = "pytesseract"

    def __init__(
        self,
        lang: str = TESSERACT_LANG,
        tessdata: str | Path | None = None,
        cap_height_px: float = _TESS_CAP_PX,
        whitelist: str | None = None,
    ) -> None:
        try:
            import pytesseract  # optional: one engine of several
        except ImportError as err:
            raise OcrUnavailable(
                f"pytesseract does not import ({err}); pip install pytesseract"
            ) from err
        try:
            version = pytesseract.get_tesseract_version()
        except (pytesseract.TesseractNotFoundError, OSError) as err:
            raise OcrUnavailable(
                f"the tesseract program is not installed or not on PATH; {INSTALL_HINT}"
            ) from err
        self.lang = lang
        self.cap_height_px = cap_height_px
        self.tessdata = find_tessdata(lang, tessdata)
        self.version = str(version)
        self._pt = pytesseract
        config = f"--psm {_PSM_SINGLE_LINE} -c user_defined_dpi=300"
        config += f' --tessdata-dir "{self.tessdata}"'
        if whitelist:
            config += f" -c tessedit_char_whitelist={whitelist.replace(' ', '')}"
        self._config = config

    def read(self, crop: np.ndarray) -> OcrResult:
        """Read the line of text in a grey uint8 (H, W) crop (see :class:`OcrEngine`)."""
        from PIL import Image  # pytesseract takes PIL images

        t0 = time.perf_counter()
        line = prepare_line(crop, self.cap_height_px, _TESS_SHARPEN)
        if line.empty:
            return OcrResult("", 0.0, self.name, time.perf_counter() - t0)
        try:
            data = self._pt.image_to_data(
                Image.fromarray(line.grey),
                lang=self.lang,
                config=self._config,
                output_type=self._pt.Output.DICT,
            )
        except self._pt.TesseractError as err:
            raise OcrUnavailable(f"tesseract failed: {err}; {INSTALL_HINT}") from err
        words = [
            (str(t), float(c))
            for t, c in zip(data["text"], data["conf"], strict=True)
            if float(c) >= 0 and str(t).strip()
        ]
        text = " ".join(t for t, _ in words)
        conf = sum(c for _, c in words) / len(words) / 100.0 if words else 0.0
        return OcrResult(_clean(text), conf, self.name, time.perf_counter() - t0)

    def close(self) -> None:
        """Nothing to release: every read is its own process."""

    def __enter__(self) -> "PytesseractEngine":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _try(name: str) -> OcrEngine | str:
    """An engine, or why it cannot be made."""
    try:
        return make_engine(name)
    except OcrUnavailable as err:
        return str(err)


def available_engines() -> tuple[str, ...]:
    """The names :func:`make_engine` can make on this machine, preferred first.

    Makes (and closes) each engine once to find out, which loads Tesseract's models.
    """
    names = []
    for name in ("tesserocr", "pytesseract", "template"):
        engine = _try(name)
        if not isinstance(engine, str):
            engine.close()
            names.append(name)
    if "tesserocr" in names or "pytesseract" in names:
        names.insert(0, "tesseract")
    return tuple(names)


def make_engine(name: str = "tesseract", **options: object) -> OcrEngine:
    """Make an OCR engine by name.

    Args:
        name: "tesseract" (tesserocr if it imports, else pytesseract), "tesserocr",
            "pytesseract" or "template".
        options: passed to the engine's constructor (e.g. ``lang``, ``tessdata``,
            ``cap_height_px`` for Tesseract; ``fonts`` for the template engine).

    Raises:
        OcrError: an unknown name.
        OcrUnavailable: the engine (for "tesseract": both) cannot be made here; the message says
            what to install. The template engine works without Tesseract.
    """
    if name == "tesserocr":
        return TesserocrEngine(**options)  # type: ignore[arg-type]
    if name == "pytesseract":
        return PytesseractEngine(**options)  # type: ignore[arg-type]
    if name == "template":
        # imported here: the template engine builds on this module's OcrResult
        from vision.ocr.template import TemplateEngine

        return TemplateEngine(**options)  # type: ignore[arg-type]
    if name == "tesseract":
        try:
            return TesserocrEngine(**options)  # type: ignore[arg-type]
        except OcrUnavailable as first:
            try:
                engine = PytesseractEngine(**options)  # type: ignore[arg-type]
            except OcrUnavailable as second:
                raise OcrUnavailable(
                    f"Tesseract is not available: {first}; and through pytesseract: {second}. "
                    f'Install it ({INSTALL_HINT}), or use the "template" engine, which '
                    "needs no Tesseract"
                ) from second
            log.info("tesserocr unavailable (%s); using pytesseract, ~30x slower", first)
            return engine
    raise OcrError(f"unknown OCR engine {name!r}; use one of {', '.join(ENGINES)}")
