"""Reading the text on a rectified doorplate: Tesseract (in-process through tesserocr, else
pytesseract) or a template matcher over rendered glyphs, behind one :class:`OcrEngine`
interface; :func:`make_engine` picks one by name.

::

    text = make_engine("tesseract").read(crop).text
"""

from vision.ocr.engines import (
    INSTALL_HINT,
    OcrEngine,
    OcrResult,
    available_engines,
    make_engine,
)

__all__ = ["INSTALL_HINT", "OcrEngine", "OcrResult", "available_engines", "make_engine"]
