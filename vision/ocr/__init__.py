"""Reading the text on a rectified doorplate: Tesseract (:mod:`vision.ocr.tesseract`) or a
template matcher over rendered glyphs (:mod:`vision.ocr.template`), behind one
:class:`OcrEngine` interface (:mod:`vision.ocr.base`); :func:`make_engine` picks one by name
from :data:`ENGINES` and imports its module on first use. How they read: ``docs/ocr.md``.

::

    text = make_engine("tesseract").read(crop).text
"""

import importlib

from vision.errors import OcrError, OcrUnavailable
from vision.ocr.base import OcrEngine, OcrResult
from vision.ocr.tesseract import (
    INSTALL_HINT,
    TESSERACT_LANG,
    PytesseractEngine,
    TesserocrEngine,
    find_tessdata,
)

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

# name -> (module, the class or function in it that makes the engine), imported on first use
# (the template engine's module loads matplotlib's font manager)
ENGINES: dict[str, tuple[str, str]] = {
    # whichever of the two below is installed, tesserocr first
    "tesseract": ("vision.ocr.tesseract", "make_tesseract"),
    "tesserocr": ("vision.ocr.tesseract", "TesserocrEngine"),
    "pytesseract": ("vision.ocr.tesseract", "PytesseractEngine"),
    "template": ("vision.ocr.template", "TemplateEngine"),
}


def make_engine(name: str = "tesseract", **options: object) -> OcrEngine:
    """Make an OCR engine by name.

    Args:
        name: "tesseract" (tesserocr if it imports, else pytesseract), "tesserocr",
            "pytesseract" or "template": a key of :data:`ENGINES`.
        options: passed to the engine's constructor (e.g. ``lang``, ``tessdata``,
            ``cap_height_px`` for Tesseract; ``fonts`` for the template engine).

    Returns:
        The engine; close it when done (or use it as a context manager).

    Raises:
        OcrError: an unknown name.
        OcrUnavailable: the engine (for "tesseract": both) cannot be made here; the message says
            what to install. The template engine works without Tesseract.
    """
    entry = ENGINES.get(name) if isinstance(name, str) else None
    if entry is None:
        raise OcrError(f"unknown OCR engine {name!r}; use one of {', '.join(ENGINES)}")
    module, factory = entry
    return getattr(importlib.import_module(module), factory)(**options)


def _try(name: str) -> OcrEngine | str:
    """An engine, or why it cannot be made."""
    try:
        return make_engine(name)
    except OcrUnavailable as err:
        return str(err)


def available_engines() -> tuple[str, ...]:
    """The names :func:`make_engine` can make on this machine, preferred first.

    Makes (and closes) each engine once to find out, which loads Tesseract's models.

    Returns:
        Of "tesseract", "tesserocr", "pytesseract", "template", those that work here, in that
        order; "tesseract" when either of the next two does.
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
