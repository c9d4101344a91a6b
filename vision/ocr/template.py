"""The thesis's OCR: template matching over connected components (Example 3, section 3.6.2).

:class:`TemplateEngine` reads the line :func:`vision.ocr.prep.prepare_line` makes (at a cap
height of 32 px): connected components as glyphs (accents joined to their letters), each drawn
onto a 28 x 28 canvas in line coordinates and matched by normalised cross-correlation against
templates of :data:`CHARSET` rendered from installed fonts; wide glyphs cut where that reads
better, spaces at wide gaps, digits in words read as letters (and back). The steps in full:
``docs/ocr.md``. Needs only OpenCV and a font, so it always works.
"""

import time
from dataclasses import dataclass
from functools import lru_cache

import cv2
import numpy as np
from matplotlib import font_manager
from PIL import Image, ImageDraw, ImageFont

from vision.errors import OcrError
from vision.ocr.base import OcrResult
from vision.ocr.prep import Glyph, PreparedLine, prepare_line

__all__ = ["CHARSET", "DEFAULT_FONTS", "TemplateEngine", "template_fonts"]

CHARSET = "ABCDEFGHIJKLMNOPQRSTUVWXYZÁÉÍÓÚÑÜ0123456789.-"
# (family, weight) looked up through matplotlib's font manager
DEFAULT_FONTS = (
    ("DejaVu Sans", "bold"),
    ("DejaVu Sans", "normal"),
    ("DejaVu Serif", "bold"),
    ("DejaVu Sans Mono", "bold"),
)

_ROWS = _COLS = 28
_ABOVE = 1.55  # canvas top, cap heights above the baseline
_BELOW = 0.25  # canvas bottom, cap heights below the baseline
_CAP_PX = 32.0  # the line's cap height for matching
_TEMPLATE_PX = 120  # font size templates are rendered at


def template_fonts(fonts: tuple[tuple[str, str], ...] = DEFAULT_FONTS) -> tuple[str, ...]:
    """The installed fonts among ``fonts``, looked up through matplotlib's font manager.

    Args:
        fonts: (family, weight) pairs, e.g. ("DejaVu Sans", "bold").

    Returns:
        The paths of the font files of those that are installed, in the order given, without
        repeats; missing ones are left out.

    Raises:
        OcrError: none of them is installed.
    """
    paths = []
    for family, weight in fonts:
        try:
            prop = font_manager.FontProperties(family=family, weight=weight)
            path = font_manager.findfont(prop, fallback_to_default=False)
        except ValueError:
            continue
        if path not in paths:
            paths.append(path)
    if not paths:
        raise OcrError(
            f"none of the template fonts {fonts} is installed; install fonts-dejavu-core "
            "(apt-get install fonts-dejavu-core) or name installed fonts"
        )
    return tuple(paths)


def _canvas(mask: np.ndarray, x0: float, x1: float, baseline: float, cap: float) -> np.ndarray:
    """A glyph's ink (float32 0..1, line coordinates) on the normalised canvas, as a zero-mean
    unit vector (zeros for no ink)."""
    s = _ROWS / ((_ABOVE + _BELOW) * cap)
    top = baseline - _ABOVE * cap
    cx = (x0 + x1) / 2
    # cut the glyph's neighbourhood first: warping the whole line per glyph is wasteful
    half = _COLS / (2 * s) + 2
    c0, c1 = max(0, int(cx - half)), min(mask.shape[1], int(np.ceil(cx + half)))
    r0, r1 = max(0, int(top) - 2), min(mask.shape[0], int(np.ceil(baseline + _BELOW * cap)) + 2)
    sub = mask[r0:r1, c0:c1]
    if s < 0.8:  # anti-alias before shrinking
        sigma = 0.45 / s
        sub = cv2.GaussianBlur(sub, (0, 0), sigma)
    m = np.array([[s, 0.0, _COLS / 2 - s * (cx - c0)], [0.0, s, -s * (top - r0)]], np.float32)
    out = cv2.warpAffine(sub, m, (_COLS, _ROWS), flags=cv2.INTER_LINEAR, borderValue=0.0)
    out = cv2.GaussianBlur(out, (0, 0), 0.8).ravel()
    out -= out.mean()
    norm = float(np.linalg.norm(out))
    return out / norm if norm > 1e-6 else out


@lru_cache(maxsize=8)
def _templates(font_paths: tuple[str, ...]) -> tuple[np.ndarray, tuple[str, ...]]:
    """(K, 784) template vectors and their characters, for every font and character."""
    vecs, chars = [], []
    size = _TEMPLATE_PX
    w, h = 3 * size, 3 * size
    base_y = 2 * size
    for path in font_paths:
        font = ImageFont.truetype(path, size)
        cap = -font.getbbox("H", anchor="ls")[1]

        def draw(ch: str, font: ImageFont.FreeTypeFont = font) -> np.ndarray:
            img = Image.new("L", (w, h), 0)
            ImageDraw.Draw(img).text((size, base_y), ch, fill=255, font=font, anchor="ls")
            return (np.asarray(img) > 127).astype(np.float32)

        missing = draw("\U0010fffd")  # what the font draws for a character it lacks
        for ch in CHARSET:
            mask = draw(ch)
            cols = np.flatnonzero(mask.any(axis=0))
            if len(cols) == 0 or np.array_equal(mask, missing):
                continue  # the font lacks the glyph
            vecs.append(_canvas(mask, cols[0], cols[-1] + 1, base_y, cap))
            chars.append(ch)
    return np.stack(vecs), tuple(chars)


@dataclass
class _Segment:
    x0: int
    x1: int
    labels: list[int]
    y0: int
    y1: int


@dataclass(frozen=True)
class _Read:
    char: str
    score: float
    kinds: dict[str, tuple[str, float]]
    width: int


class TemplateEngine:
    """Template matching over connected components: the thesis's own OCR method.

    Args:
        fonts: font files for the templates (default: :func:`template_fonts`).
        space_gap: a gap wider than this many cap heights is a space.
        split_gain: how much better (width-weighted mean correlation) cutting a wide glyph must
            read to be preferred.
        context_slack: how much lower a letter may score than a digit (or the other way round)
            and still be read in a word of letters (of digits).

    Raises:
        OcrError: no template font is installed.
    """

    name = "template"

    def __init__(
        self,
        fonts: tuple[str, ...] | None = None,
        space_gap: float = 0.38,
        split_gain: float = 0.04,
        context_slack: float = 0.1,
    ) -> None:
        self.fonts = tuple(fonts) if fonts else template_fonts()
        self.space_gap = space_gap
        self.split_gain = split_gain
        self.context_slack = context_slack
        self._t, self._chars = _templates(self.fonts)
        self._letter = np.array([c.isalpha() for c in self._chars])
        self._digit = np.array([c.isdigit() for c in self._chars])
        self._alnum = self._letter | self._digit

    def close(self) -> None:
        """Nothing to release (for symmetry with the Tesseract engines)."""

    def __enter__(self) -> "TemplateEngine":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def read(self, crop: np.ndarray) -> OcrResult:
        """Read one line of text.

        Args:
            crop: grey uint8 (H, W), the rectified plate.

        Returns:
            The text (upper case, "" when no text was found), the width-weighted mean
            correlation of its glyphs as confidence (0..1), the engine and the time taken.

        Raises:
            ImageError: the crop is not a grey uint8 image of at least 8 x 8 px.
        """
        t0 = time.perf_counter()
        line = prepare_line(crop, _CAP_PX)
        text, conf = self._read_line(line) if not line.empty else ("", 0.0)
        return OcrResult(text, conf, self.name, time.perf_counter() - t0)

    # --- the steps ------------------------------------------------------------------------

    def _segments(self, line: PreparedLine) -> list[_Segment]:
        cap, base = line.cap_height_px, line.baseline_px
        top = base - cap

        def seg(g: Glyph) -> _Segment:
            return _Segment(g.x, g.x + g.w, [g.label], g.y, g.y + g.h)

        above = [g for g in line.glyphs if g.y + g.h <= top + 0.2 * cap and g.h < 0.6 * cap]
        segs = [seg(g) for g in line.glyphs if g not in above]
        if not segs:
            return []
        for a in above:  # diacritics join the letter below them
            ac = a.x + a.w / 2

            def overlap(s: _Segment, a: Glyph = a) -> float:
                return min(s.x1, a.x + a.w) - max(s.x0, a.x)

            def distance(s: _Segment, ac: float = ac) -> float:
                return abs((s.x0 + s.x1) / 2 - ac)

            best = max(segs, key=overlap)
            if overlap(best) <= 0:
                best = min(segs, key=distance)
                if distance(best) > 0.6 * cap:
                    continue
            best.labels.append(a.label)
            best.x0, best.x1 = min(best.x0, a.x), max(best.x1, a.x + a.w)
            best.y0 = min(best.y0, a.y)
        segs.sort(key=lambda s: s.x0)
        merged = [segs[0]]
        for s in segs[1:]:  # a letter broken in two
            p = merged[-1]
            ov = min(p.x1, s.x1) - max(p.x0, s.x0)
            if ov > 0.5 * min(p.x1 - p.x0, s.x1 - s.x0):
                p.labels += s.labels
                p.x0, p.x1 = min(p.x0, s.x0), max(p.x1, s.x1)
                p.y0, p.y1 = min(p.y0, s.y0), max(p.y1, s.y1)
            else:
                merged.append(s)
        return merged

    def _classify(
        self, mask: np.ndarray, x0: int, x1: int, line: PreparedLine, letters_only: bool = False
    ) -> tuple[str, float, dict[str, tuple[str, float]]]:
        """The best character for a glyph, its correlation, and the best score of each kind
        ("letter", "digit") for context."""
        v = _canvas(mask, x0, x1, line.baseline_px, line.cap_height_px)
        scores = self._t @ v
        if letters_only:
            scores = np.where(self._alnum, scores, -1.0)
        k = int(np.argmax(scores))
        kinds = {}
        for kind, sel in (("letter", self._letter), ("digit", self._digit)):
            j = int(np.argmax(np.where(sel, scores, -1.0)))
            kinds[kind] = (self._chars[j], float(scores[j]))
        return self._chars[k], float(scores[k]), kinds

    def _read_segment(self, seg: _Segment, line: PreparedLine) -> list[_Read]:
        """The glyph's reading, cut into letters where that reads better."""
        lut = np.zeros(int(line.labels.max()) + 1, bool)
        lut[seg.labels] = True
        mask = lut[line.labels].astype(np.float32)
        cap = line.cap_height_px
        width = seg.x1 - seg.x0
        whole = _Read(*self._classify(mask, seg.x0, seg.x1, line), width)
        if width <= 0.9 * cap:
            return [whole]
        profile = mask[:, seg.x0 : seg.x1].sum(axis=0)
        cuts = [0]
        margin = max(2, int(0.2 * cap))
        run: list[int] = []
        for c in range(margin, width - margin + 1):
            if profile[c] <= 0.3 * cap:
                run.append(c)
            elif run:
                cuts.append(min(run, key=lambda i: profile[i]))
                run = []
        if run:
            cuts.append(min(run, key=lambda i: profile[i]))
        cuts.append(width)
        n = len(cuts)
        if n == 2:
            return [whole]
        single: dict[tuple[int, int], _Read | None] = {}

        def one(i: int, j: int) -> _Read | None:
            """The piece between two cuts, read as a letter or digit (dots and hyphens are
            never joined to letters)."""
            if (i, j) not in single:
                a, b = seg.x0 + cuts[i], seg.x0 + cuts[j]
                sub = np.zeros_like(mask)
                sub[:, a:b] = mask[:, a:b]
                cols = np.flatnonzero(sub[:, a:b].any(axis=0))
                single[(i, j)] = (
                    _Read(*self._classify(sub, a + cols[0], a + cols[-1] + 1, line, True), b - a)
                    if len(cols)
                    else None
                )
            return single[(i, j)]

        # best[j]: the best reading of columns cuts[0]..cuts[j]: (width-weighted sum, reads)
        best: list[tuple[float, list[_Read]] | None] = [None] * n
        best[0] = (0.0, [])
        for j in range(1, n):
            for i in range(j):
                prev = best[i]
                if prev is None or cuts[j] - cuts[i] > 1.6 * cap or (i, j) == (0, n - 1):
                    continue
                r = one(i, j)
                if r is None:
                    continue
                cand = (prev[0] + r.score * r.width, [*prev[1], r])
                if best[j] is None or cand[0] > best[j][0]:
                    best[j] = cand
        split = best[-1]
        if split is None or split[0] / width <= whole.score + self.split_gain:
            return [whole]
        return split[1]

    def _read_line(self, line: PreparedLine) -> tuple[str, float]:
        words: list[list[_Read]] = [[]]
        prev_x1 = None
        for s in self._segments(line):
            if prev_x1 is not None and s.x0 - prev_x1 > self.space_gap * line.cap_height_px:
                words.append([])
            words[-1].extend(self._read_segment(s, line))
            prev_x1 = s.x1
        total = weight = 0.0
        out = []
        for word in words:
            out.append("".join(self._in_context(word)))
            for r in word:
                total += max(0.0, r.score) * r.width
                weight += r.width
        return " ".join(out), (total / weight if weight else 0.0)

    def _in_context(self, word: list[_Read]) -> list[str]:
        """The word's characters, with digits in a word of letters read as their best letter
        (and letters in a number as digits) when that letter scored within
        ``context_slack``: the thesis's I/1 and O/0."""
        letters = sum(r.char.isalpha() for r in word)
        digits = sum(r.char.isdigit() for r in word)
        want = "letter" if letters > digits else "digit" if digits > letters else None
        out = []
        for r in word:
            ch = r.char
            if want and ch.isalnum() and not (ch.isalpha() if want == "letter" else ch.isdigit()):
                alt, alt_score = r.kinds[want]
                if alt_score >= r.score - self.context_slack:
                    ch = alt
            out.append(ch)
        return out
