"""What every OCR engine is and gives: the :class:`OcrEngine` interface and its :class:`OcrResult`.

The leaf of :mod:`vision.ocr`: the engines (:mod:`vision.ocr.tesseract`,
:mod:`vision.ocr.template`) import it, and it imports none of them, so the package has no
import cycle. How the engines read is in ``docs/ocr.md``.
"""

from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np

__all__ = ["OcrEngine", "OcrResult"]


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
    """An OCR engine: reads one line of text from a grey crop.

    Attributes:
        name: the engine's name, as in :attr:`OcrResult.engine`.
    """

    name: str

    def read(self, crop: np.ndarray) -> OcrResult:
        """Read the line of text in a crop.

        Args:
            crop: grey uint8 (H, W), the rectified plate.

        Returns:
            What was read; ``text`` is "" when the crop holds no line of text.

        Raises:
            ImageError: the crop is not a grey uint8 image of at least 8 x 8 px.
        """
        ...

    def close(self) -> None:
        """Release what the engine holds; idempotent."""
        ...
