"""Tesseract behind :class:`~vision.ocr.base.OcrEngine`: in-process through ``tesserocr``
(:class:`TesserocrEngine`) or a ``tesseract`` process per read through ``pytesseract``
(:class:`PytesseractEngine`, ~30x slower, the reference of ``bench/ocr.py``).

Both share :class:`_TesseractBase`: the same options, the language data found by
:func:`find_tessdata`, the crop prepared by :func:`vision.ocr.prep.prepare_line`, single-line
mode with ``"spa+eng"`` (Spanish first keeps the accents). Why, and where the data is looked
for: ``docs/ocr.md``.
"""

import importlib
import logging
import os
import re
import shutil
import subprocess
import threading
import time
import unicodedata
from abc import ABC, abstractmethod
from functools import lru_cache
from pathlib import Path
from types import ModuleType
from typing import Self

import numpy as np

from vision.errors import OcrUnavailable
from vision.ocr.base import OcrResult
from vision.ocr.prep import prepare_line

__all__ = [
    "INSTALL_HINT",
    "TESSERACT_LANG",
    "PytesseractEngine",
    "TesserocrEngine",
    "find_tessdata",
    "make_tesseract",
]

log = logging.getLogger(__name__)

TESSERACT_LANG = "spa+eng"
INSTALL_HINT = "apt-get install tesseract-ocr tesseract-ocr-eng tesseract-ocr-spa"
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


def _clean(text: str) -> str:
    return " ".join(unicodedata.normalize("NFC", text).split())


def _has_langs(path: Path, lang: str) -> bool:
    return all((path / f"{code}.traineddata").is_file() for code in lang.split("+"))


@lru_cache(maxsize=4)
def _tesseract_reported_dir(prefix: str | None = None) -> str | None:
    """The tessdata directory the ``tesseract`` program reports, if it is installed.

    Args:
        prefix: the value of TESSDATA_PREFIX, which changes what the program reports: the key
            of the cache, not read otherwise.

    Returns:
        The directory, or None when there is no program or it reports none.
    """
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

    Looks in ``tessdata`` if given, else in ``$TESSDATA_PREFIX`` (and its ``tessdata``), the
    directory the ``tesseract`` program reports, and the usual Debian, Homebrew and /usr/local
    places, in that order.

    Args:
        lang: Tesseract languages joined by "+", e.g. "spa+eng".
        tessdata: a directory to use instead of searching.

    Returns:
        The first of those directories that has every language.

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


class _TesseractBase(ABC):
    """What the two Tesseract engines share: their options, the optional import of their
    bindings, the language data, and the preparation of the crop before Tesseract reads it.

    A subclass names its bindings (``_binding``, and ``_missing``: the message when they do not
    import, with ``{err}``) and says how it checks them (:meth:`_version`), starts
    (:meth:`_start`), reads a prepared line (:meth:`_recognise`) and closes.

    Args:
        lang: Tesseract languages, "spa+eng" by default (keep Spanish first: see docs/ocr.md).
        tessdata: the language data directory (default: :func:`find_tessdata`).
        cap_height_px: the cap height the line is scaled to before Tesseract reads it.
        whitelist: if given, the only characters Tesseract may output.

    Raises:
        OcrUnavailable: the bindings do not import, Tesseract is not installed, or the language
            data is missing or does not load.
    """

    name: str
    _binding: str
    _missing: str

    def __init__(
        self,
        lang: str = TESSERACT_LANG,
        tessdata: str | Path | None = None,
        cap_height_px: float = _TESS_CAP_PX,
        whitelist: str | None = None,
    ) -> None:
        try:
            binding = importlib.import_module(self._binding)  # optional: one engine of several
        except ImportError as err:
            raise OcrUnavailable(self._missing.format(err=err)) from err
        self.version = self._version(binding)
        self.lang = lang
        self.cap_height_px = cap_height_px
        self.tessdata = find_tessdata(lang, tessdata)
        self._start(binding, whitelist)

    @abstractmethod
    def _version(self, binding: ModuleType) -> str:
        """The Tesseract version the bindings reach.

        Raises:
            OcrUnavailable: they reach none.
        """

    @abstractmethod
    def _start(self, binding: ModuleType, whitelist: str | None) -> None:
        """Get ready to read ``self.lang`` from ``self.tessdata``.

        Raises:
            OcrUnavailable: Tesseract cannot load the language data.
        """

    @abstractmethod
    def _recognise(self, grey: np.ndarray) -> tuple[str, float]:
        """Tesseract's raw text and confidence (0..1) for a prepared line, uint8 (H, W).

        Raises:
            OcrUnavailable: the engine is closed, or Tesseract failed.
        """

    def read(self, crop: np.ndarray) -> OcrResult:
        """Read the line of text in a crop (see :meth:`vision.ocr.base.OcrEngine.read`).

        Args:
            crop: grey uint8 (H, W), the rectified plate.

        Returns:
            The text, NFC-normalised with single spaces ("" when there is no line of text),
            Tesseract's mean word confidence, the engine's name and the time taken.

        Raises:
            ImageError: the crop is not a grey uint8 image of at least 8 x 8 px.
            OcrUnavailable: the engine is closed, or Tesseract failed.
        """
        t0 = time.perf_counter()
        line = prepare_line(crop, self.cap_height_px, _TESS_SHARPEN)
        if line.empty:
            return OcrResult("", 0.0, self.name, time.perf_counter() - t0)
        text, conf = self._recognise(line.grey)
        return OcrResult(_clean(text), conf, self.name, time.perf_counter() - t0)

    @abstractmethod
    def close(self) -> None:
        """Release what the engine holds; idempotent."""

    def __enter__(self) -> Self:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class TesserocrEngine(_TesseractBase):
    """Tesseract in-process through ``tesserocr``: one API object, made once (loading the
    models takes ~0.1 s, a read a few ms) and reused behind a lock, so threads may share it.

    Args and Raises: as :class:`_TesseractBase`.
    """

    name = "tesserocr"
    _binding = "tesserocr"
    _missing = (
        "the tesserocr bindings do not import ({err}); pip install tesserocr, and " + INSTALL_HINT
    )

    def _version(self, binding: ModuleType) -> str:
        return binding.tesseract_version().split()[1]

    def _start(self, binding: ModuleType, whitelist: str | None) -> None:
        try:
            self._api = binding.PyTessBaseAPI(
                path=str(self.tessdata) + os.sep, lang=self.lang, psm=_PSM_SINGLE_LINE
            )
        except RuntimeError as err:
            raise OcrUnavailable(
                f"Tesseract could not load {self.lang!r} from {self.tessdata} ({err}); "
                f"{INSTALL_HINT}"
            ) from err
        # images come without a resolution; say one so that Tesseract does not guess and warn
        self._api.SetVariable("user_defined_dpi", "300")
        if whitelist:
            self._api.SetVariable("tessedit_char_whitelist", whitelist)
        self._lock = threading.Lock()
        log.debug("tesserocr %s, %s from %s", self.version, self.lang, self.tessdata)

    def _recognise(self, grey: np.ndarray) -> tuple[str, float]:
        img = np.ascontiguousarray(grey)
        h, w = img.shape
        with self._lock:
            if self._api is None:
                raise OcrUnavailable("this tesserocr engine is closed; make a new one")
            self._api.SetImageBytes(img.tobytes(), w, h, 1, w)
            text = self._api.GetUTF8Text()
            conf = self._api.MeanTextConf() / 100.0
            self._api.Clear()
        return text, max(0.0, conf)

    def close(self) -> None:
        """Free the Tesseract API object; idempotent."""
        with self._lock:
            if self._api is not None:
                self._api.End()
                self._api = None


class PytesseractEngine(_TesseractBase):
    """Tesseract through ``pytesseract``: a ``tesseract`` process, and temporary files, per read.

    Args and Raises: as :class:`_TesseractBase` (also when the ``tesseract`` program is
    missing).
    """

    name = "pytesseract"
    _binding = "pytesseract"
    _missing = "pytesseract does not import ({err}); pip install pytesseract"

    def _version(self, binding: ModuleType) -> str:
        try:
            return str(binding.get_tesseract_version())
        except (binding.TesseractNotFoundError, OSError) as err:
            raise OcrUnavailable(
                f"the tesseract program is not installed or not on PATH; {INSTALL_HINT}"
            ) from err

    def _start(self, binding: ModuleType, whitelist: str | None) -> None:
        self._pt = binding
        config = f"--psm {_PSM_SINGLE_LINE} -c user_defined_dpi=300"
        config += f' --tessdata-dir "{self.tessdata}"'
        if whitelist:
            config += f" -c tessedit_char_whitelist={whitelist.replace(' ', '')}"
        self._config = config

    def _recognise(self, grey: np.ndarray) -> tuple[str, float]:
        # pytesseract takes PIL images; imported here so that importing vision costs no PIL
        from PIL import Image

        try:
            data = self._pt.image_to_data(
                Image.fromarray(grey),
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
        return text, conf

    def close(self) -> None:
        """Nothing to release: every read is its own process."""


def make_tesseract(**options: object) -> TesserocrEngine | PytesseractEngine:
    """Tesseract through whichever bindings work here, ``tesserocr`` first.

    Args:
        options: passed to the engine's constructor (see :class:`_TesseractBase`).

    Returns:
        A :class:`TesserocrEngine`, else a :class:`PytesseractEngine` (logged: ~30x slower).

    Raises:
        OcrUnavailable: neither can be made; the message gives both reasons and what to install.
    """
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
