"""Benchmark: reading doorplates. Exact reads, character error rate, name-match accuracy after
the directory, false matches of people not in it, and the time per read, per engine, with
pytesseract as the reference in the same run.

The 24 labelled plates of tests/plate_crops.py, drawn flat (200 px wide, four fonts) and
photographed by the simulated camera (1.3-2.0 m, facing the door and turned 20 degrees). The
data, the engines, the language-order section at the end and the bars (issue 5: a read <= 30 ms
in-process, names >= 98 % right with Tesseract): docs/ocr.md.

    .venv/bin/python bench/ocr.py [--show N]
"""

import os

for var in ("OMP_NUM_THREADS", "OMP_THREAD_LIMIT", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[var] = "1"

import argparse
import statistics
import sys
import time
import unicodedata
from pathlib import Path

import cv2

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from plate_crops import (  # the labelled plates the tests use too
    FONTS,
    TEXTS,
    camera_crops,
    directory_records,
    flat_plate,
)

from navigation.eval.doorplates import levenshtein
from vision.directory import Directory, MatchKind
from vision.errors import OcrUnavailable
from vision.ocr import OcrEngine, find_tessdata, make_engine

PYTESSERACT = "pytesseract spa+eng"
TESSEROCR = "tesserocr spa+eng"


class Tally:
    """Counts over one engine and one set of crops."""

    def __init__(self) -> None:
        self.n = self.exact = self.errors = self.chars = 0
        self.right = self.wrong = self.absent_matched = 0
        self.times: list[float] = []
        self.misses: list[str] = []

    def add(self, other: "Tally") -> None:
        for k in ("n", "exact", "errors", "chars", "right", "wrong", "absent_matched"):
            setattr(self, k, getattr(self, k) + getattr(other, k))
        self.times += other.times

    @property
    def cer(self) -> float:
        return self.errors / max(1, self.chars)

    @property
    def ms(self) -> float:
        return 1000 * statistics.median(self.times) if self.times else float("nan")


def evaluate(engine: OcrEngine, items, directory: Directory, without: dict) -> Tally:
    """Reads every crop; matches against the directory, and against the directory without
    the plate's own person (any match there is a false one)."""
    t = Tally()
    for text, crop in items:
        r = engine.read(crop)
        t.times.append(r.elapsed_s)
        got = unicodedata.normalize("NFC", r.text)
        t.n += 1
        t.exact += got == text
        t.errors += levenshtein(got, text)
        t.chars += len(text)
        m = directory.match(got)
        if m.kind is MatchKind.MATCH and m.person.plate_text == text:
            t.right += 1
        else:
            t.wrong += m.kind is MatchKind.MATCH
            who = m.person.name if m.person else m.kind.value
            t.misses.append(f"{text!r} read {got!r}: {who}")
        t.absent_matched += without[text].match(got).kind is MatchKind.MATCH
    return t


def language_order(flat: list[tuple[str, object]]) -> None:
    """Exact reads of the flat 200 px DejaVu plates per Tesseract build and language order,
    the crop given to Tesseract as it is ("raw") or prepared."""
    print("\nlanguage order, flat 200 px DejaVu Sans Bold plates, exact reads of 24:")
    try:
        tessdata = find_tessdata("spa+eng")
    except OcrUnavailable as err:
        print(f"  skipped: {err}")
        return
    from PIL import Image

    rows = []
    try:
        import tesserocr

        version = tesserocr.tesseract_version().split()[1]
        for lang in ("spa+eng", "eng+spa", "spa", "eng"):
            api = tesserocr.PyTessBaseAPI(path=str(tessdata) + os.sep, lang=lang, psm=7)
            raw = 0
            for text, crop in flat:
                api.SetImage(Image.fromarray(crop))
                raw += " ".join(api.GetUTF8Text().split()) == text
            api.End()
            engine = make_engine("tesserocr", lang=lang)
            prepared = sum(engine.read(crop).text == text for text, crop in flat)
            engine.close()
            rows.append((f"tesserocr (libtesseract {version})", lang, raw, prepared))
    except ImportError:
        pass
    try:
        import pytesseract

        version = str(pytesseract.get_tesseract_version())
    except (ImportError, OSError, RuntimeError):  # no pytesseract, or no tesseract program
        version = ""
    if version:
        for lang in ("spa+eng", "eng+spa"):
            raw = 0
            for text, crop in flat:
                img = Image.fromarray(crop)
                got = pytesseract.image_to_string(img, lang=lang, config="--psm 7")
                raw += " ".join(got.split()) == text
            engine = make_engine("pytesseract", lang=lang)
            prepared = sum(engine.read(crop).text == text for text, crop in flat)
            rows.append((f"pytesseract (tesseract {version})", lang, raw, prepared))
    for build, lang, raw, prepared in rows:
        n = len(flat)
        print(f"  {build:34s} {lang:8s} raw {raw:2d}/{n}   prepared {prepared:2d}/{n}")


Sets = dict[str, list[tuple[str, object]]]
Tallies = dict[tuple[str, str], Tally]


def data_sets() -> Sets:
    """The labelled crops by set name: flat plates in each font, camera crops per distance."""
    sets: Sets = {}
    for font in FONTS:
        sets[f"flat 200 px, {font}"] = [(t, flat_plate(t, 200, font)) for t in TEXTS]
    crops = camera_crops(TEXTS, (1.3, 1.6, 2.0), (0.0, 20.0), seed=5)
    for dist in (1.3, 1.6, 2.0):
        here = [c for c in crops if c.distance_m == dist]
        width = statistics.mean(c.width_px for c in here)
        sets[f"camera {dist} m, ~{width:.0f} px"] = [(c.text, c.crop) for c in here]
    return sets


def make_engines() -> dict[str, OcrEngine]:
    """The engines compared, by label; those that cannot be made here are said and left out."""
    engines: dict[str, OcrEngine] = {}
    for label, name, opts in (
        (TESSEROCR, "tesserocr", {}),
        ("tesserocr eng+spa", "tesserocr", {"lang": "eng+spa"}),
        (PYTESSERACT, "pytesseract", {}),
        ("template", "template", {}),
    ):
        try:
            engines[label] = make_engine(name, **opts)
        except OcrUnavailable as err:
            print(f"{label}: unavailable ({err})")
    return engines


def evaluate_all(
    sets: Sets, engines: dict[str, OcrEngine], directory: Directory, without: dict, show: int
) -> Tallies:
    """Every engine on every set (pytesseract on the camera sets only), a row each, with up to
    ``show`` misreads under it."""
    tallies: Tallies = {}
    print(f"\n{'set':34s} {'engine':20s}   exact    CER   names wrong absent  ms/read")
    for set_name, items in sets.items():
        for label, engine in engines.items():
            if label == PYTESSERACT and not set_name.startswith("camera"):
                continue  # the slow reference: on the camera crops only
            t = evaluate(engine, items, directory, without)
            tallies[(set_name, label)] = t
            print(
                f"{set_name:34s} {label:20s} {t.exact:3d}/{t.n:<3d} {t.cer:6.3f} "
                f"{t.right:3d}/{t.n:<3d} {t.wrong:5d} {t.absent_matched:6d} {t.ms:8.1f}"
            )
            for miss in t.misses[:show]:
                print(f"{'':57s}{miss}")
    return tallies


def pooled(tallies: Tallies, label: str, prefix: str) -> Tally:
    """One engine's tallies summed over the sets whose names start with ``prefix``."""
    total = Tally()
    for (s, lab), t in tallies.items():
        if lab == label and s.startswith(prefix):
            total.add(t)
    return total


def summarise(tallies: Tallies, engines: dict[str, OcrEngine]) -> None:
    """The legend, and each engine over all the camera crops."""
    print("\n'names': right person matched; 'wrong': another person matched; 'absent': a match")
    print("when the plate's person is taken out of the directory (a false delivery).")
    print("\nsummary, camera crops 1.3-2.0 m (facing, and turned 20 degrees):")
    for label in engines:
        t = pooled(tallies, label, "camera")
        print(
            f"  {label:20s} exact {t.exact / t.n:6.1%}  CER {t.cer:.3f}  names {t.right / t.n:6.1%}"
            f"  wrong {t.wrong}  absent {t.absent_matched}  {t.ms:6.1f} ms/read (median)"
        )


def check_bars(tallies: Tallies, engines: dict[str, OcrEngine]) -> bool:
    """The bars of issue 5 for tesserocr on the camera crops, printed; True when both pass (or
    tesserocr is not here)."""
    ok = True
    if TESSEROCR in engines:
        t = pooled(tallies, TESSEROCR, "camera")
        passed = t.ms <= 30
        ok &= passed
        verdict = "PASS" if passed else "FAIL"
        print(f"\nin-process read: {t.ms:.1f} ms median (bar <= 30: {verdict}, {30 / t.ms:4.2f}x)")
        if PYTESSERACT in engines:
            ref = pooled(tallies, PYTESSERACT, "camera")
            ratio = ref.ms / t.ms
            print(f"pytesseract read: {ref.ms:.1f} ms median; in-process {ratio:.1f}x faster")
        accuracy = t.right / t.n
        passed = accuracy >= 0.98
        ok &= passed
        verdict = "PASS" if passed else "FAIL"
        print(f"name-match accuracy, camera 1.3-2.0 m: {accuracy:.1%} (bar >= 98 %: {verdict})")
        for prefix in ("camera 1.3", "camera 1.6", "camera 2.0"):
            near = pooled(tallies, TESSEROCR, prefix)
            print(f"  {prefix} m: {near.right / near.n:.1%}")
    return ok


def time_directory(directory: Directory) -> None:
    """The time of one directory match, printed."""
    t0 = time.perf_counter()
    for text in TEXTS * 10:
        directory.match(text)
    per_ms = 1000 * (time.perf_counter() - t0) / (len(TEXTS) * 10)
    print(f"directory match: {per_ms:.2f} ms per read ({len(directory)} people)")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--show", type=int, default=2, help="misreads to show per row")
    args = parser.parse_args()
    cv2.setNumThreads(1)
    records = directory_records()
    directory = Directory(records)
    without = {r[3]: Directory([s for s in records if s is not r]) for r in records}
    t0 = time.perf_counter()
    sets = data_sets()
    n_crops = sum(map(len, sets.values()))
    print(f"data: {n_crops} crops in {time.perf_counter() - t0:.1f} s; {len(directory)} people")
    engines = make_engines()
    tallies = evaluate_all(sets, engines, directory, without, args.show)
    summarise(tallies, engines)
    ok = check_bars(tallies, engines)
    time_directory(directory)
    for e in engines.values():
        e.close()
    language_order(sets["flat 200 px, dejavu-sans-bold"])
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
