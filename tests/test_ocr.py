"""Tests of the OCR engines and their preparation of crops.

The plates are drawn with known text (tests/plate_crops.py): straight, in DejaVu Sans Bold (the
renderer's own drawing) and other fonts, and photographed by the simulated camera and rectified
from the ground-truth corners. Expected texts are the plate texts themselves. Thresholds sit a
little below what bench/ocr.py measures, so that a different FreeType or Tesseract build does
not fail them while a real regression does.
"""

import ast
import os
import subprocess
import sys
import threading
from pathlib import Path

import cv2
import numpy as np
import pytest
from plate_crops import DEFAULT_TEXTS, TEXTS, camera_crops, directory_records, flat_plate

import vision.ocr
import vision.ocr.tesseract as tess  # its look-up cache and places, which one test must patch
from vision.directory import Directory, MatchKind
from vision.errors import ImageError, OcrError, OcrUnavailable
from vision.ocr import (
    ENGINES,
    INSTALL_HINT,
    TESSERACT_LANG,
    OcrEngine,
    OcrResult,
    PytesseractEngine,
    TesserocrEngine,
    available_engines,
    find_tessdata,
    make_engine,
)
from vision.ocr.prep import check_crop, prepare_line
from vision.ocr.template import CHARSET, TemplateEngine, template_fonts

ROOT = Path(__file__).resolve().parents[1]
OCR_DIR = Path(vision.ocr.__file__).parent

# --- fixtures --------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def template() -> TemplateEngine:
    return make_engine("template")


def _tesseract(name: str, **options):
    try:
        return make_engine(name, **options)
    except OcrUnavailable as err:
        pytest.skip(f"Tesseract is not installed here ({err})")


@pytest.fixture(scope="module")
def tesseract():
    engine = _tesseract("tesseract")
    yield engine
    engine.close()


@pytest.fixture(scope="module")
def directory() -> Directory:
    return Directory(directory_records())


@pytest.fixture(scope="module")
def camera_1m3():
    """The 24 plates photographed from 1.3 m, facing the door, rectified (~155 px wide)."""
    return camera_crops(TEXTS, (1.3,), (0.0,), seed=1)


def read_all(engine, items):
    return [engine.read(crop).text for _, crop in items]


def exact(reads, texts) -> int:
    return sum(r == t for r, t in zip(reads, texts, strict=True))


def names_right(directory, reads, texts) -> int:
    n = 0
    for r, t in zip(reads, texts, strict=True):
        m = directory.match(r)
        n += m.kind is MatchKind.MATCH and m.person.plate_text == t
    return n


# --- input checks ----------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("crop", "says"),
    [
        ([[0, 1], [2, 3]], "numpy uint8 array"),
        (np.zeros((40, 100), np.float32), "give uint8"),
        (np.zeros((40, 100, 3), np.uint8), "COLOR_BGR2GRAY"),
        (np.zeros((5, 100), np.uint8), "at least 8 x 8"),
    ],
)
def test_bad_crops_are_refused_with_the_remedy(crop, says, template):
    with pytest.raises(ImageError, match=says):
        check_crop(crop)
    with pytest.raises(ImageError, match=says):
        template.read(crop)


def test_a_one_channel_crop_is_accepted():
    plate = flat_plate("DR. ÁLVARO MUÑOZ", 200)
    assert check_crop(plate[:, :, None]).shape == plate.shape


@pytest.mark.parametrize("level", [0, 128, 255])
def test_a_flat_crop_reads_as_nothing(level, template):
    crop = np.full((60, 150), level, np.uint8)
    assert prepare_line(crop).empty
    r = template.read(crop)
    assert (r.text, r.confidence, r.engine) == ("", 0.0, "template")


@pytest.mark.parametrize("seed", range(3))
def test_noise_alone_reads_as_nobody_with_low_confidence(seed, template, directory):
    crop = np.random.default_rng(seed).integers(100, 140, (60, 150)).astype(np.uint8)
    r = template.read(crop)
    assert r.confidence < 0.8  # real plates read at 0.9 and more
    assert directory.match(r.text).kind is MatchKind.UNKNOWN


# --- preparation -----------------------------------------------------------------------------


def test_prepare_line_scales_to_the_cap_height_and_drops_the_border():
    plate = flat_plate("DR. ÁLVARO MUÑOZ", 150)
    line = prepare_line(plate, cap_height_px=30)
    assert abs(line.cap_height_px - 30) <= 2
    # D R . Á L V A R O M U Ñ O Z: 13 letters, a dot, and the accent and tilde on their own
    assert len(line.glyphs) == 16
    assert sum(g.h < 0.5 * line.cap_height_px for g in line.glyphs) == 3
    h = line.grey.shape[0]
    pad = 15
    assert (line.grey[:pad] == 255).all() and (line.grey[-pad:] == 255).all()
    assert (line.grey[:, :pad] == 255).all() and (line.grey[:, -pad:] == 255).all()
    assert not line.inverted
    # the plate's dark border is gone: no ink outside the text's rows
    rows = np.flatnonzero(line.ink.any(axis=1))
    assert rows.min() >= pad and rows.max() < h - pad


def test_prepare_line_keeps_the_text_and_paints_out_a_stray_mark():
    plate = flat_plate("LIC. SOFÍA PEÑA", 200)
    marked = plate.copy()
    cv2.circle(marked, (20, 14), 5, 20, -1)  # a screw head in the corner, away from the line
    a, b = prepare_line(plate, 32), prepare_line(marked, 32)
    assert len(a.glyphs) == len(b.glyphs)
    assert abs(a.grey.shape[1] - b.grey.shape[1]) <= 2


def test_light_text_on_a_dark_plate_reads_like_dark_on_light(template):
    plate = flat_plate("ING. MARÍA NÚÑEZ", 250)
    line = prepare_line(255 - plate)
    assert line.inverted
    assert template.read(255 - plate).text == template.read(plate).text


def test_dim_low_contrast_plate_reads_like_a_crisp_one(template):
    plate = flat_plate("SRA. INÉS MUÑIZ", 250)
    dim = (plate.astype(np.float32) * 0.25 + 60).astype(np.uint8)  # grey levels 64..119
    assert template.read(dim).text == template.read(plate).text


# --- the template engine (always available) --------------------------------------------------


def test_template_engine_is_an_ocr_engine(template):
    assert isinstance(template, OcrEngine)
    r = template.read(flat_plate("DR. ÁLVARO MUÑOZ", 300))
    assert isinstance(r, OcrResult)
    assert r.engine == "template"
    assert 0.5 < r.confidence <= 1.0
    assert r.elapsed_s > 0


def test_template_fonts_are_installed():
    fonts = template_fonts()
    assert any("DejaVuSans-Bold" in f for f in fonts)
    assert len(fonts) >= 2


def test_no_template_font_is_a_clear_error():
    with pytest.raises(OcrError, match="fonts-dejavu-core"):
        template_fonts((("No Such Font Family", "bold"),))


def test_template_engine_reads_every_character_of_its_set(template):
    # the whole character set on one plate, in chunks that fit
    for chunk in ("ABCDEFGHIJKLM", "NOPQRSTUVWXYZ", "ÁÉÍÓÚÑÜ", "0123456789", "A.B-C"):
        assert template.read(flat_plate(chunk, 400)).text == chunk, chunk
    assert set("ÁÉÍÓÚÑÜ.-") <= set(CHARSET)


def test_template_engine_reads_large_plates_exactly(template):
    reads = [template.read(flat_plate(t, 300)).text for t in TEXTS]
    assert exact(reads, TEXTS) >= 22, [r for r, t in zip(reads, TEXTS, strict=True) if r != t]


def test_template_engine_tells_i_from_1_and_o_from_0(template):
    assert template.read(flat_plate("I1 O0 I", 300)).text == "I1 O0 I"
    # in a word of letters a glyph between O and 0 is read as the letter
    assert template.read(flat_plate("ROCÍO", 300)).text == "ROCÍO"


def test_template_engine_at_200_px_then_the_directory(template, directory):
    reads = [template.read(flat_plate(t, 200)).text for t in TEXTS]
    assert exact(reads, TEXTS) >= 17
    assert names_right(directory, reads, TEXTS) >= 23


def test_template_engine_in_another_font(template, directory):
    reads = [template.read(flat_plate(t, 200, "dejavu-serif-bold")).text for t in TEXTS]
    assert names_right(directory, reads, TEXTS) >= 22


def test_template_engine_on_camera_crops(template, directory, camera_1m3):
    texts = [c.text for c in camera_1m3]
    reads = [template.read(c.crop).text for c in camera_1m3]
    assert len(reads) == 24
    assert names_right(directory, reads, texts) >= 21


# --- Tesseract (skipped where it is not installed) -------------------------------------------


def test_tesseract_engine_is_an_ocr_engine(tesseract):
    assert isinstance(tesseract, OcrEngine)
    r = tesseract.read(flat_plate("DR. ÁLVARO MUÑOZ", 300))
    assert r.text == "DR. ÁLVARO MUÑOZ"
    assert r.engine in ("tesserocr", "pytesseract")
    assert 0.5 < r.confidence <= 1.0


def test_tesseract_reads_noise_as_nobody(tesseract, directory):
    crop = np.random.default_rng(0).integers(100, 140, (60, 150)).astype(np.uint8)
    r = tesseract.read(crop)
    assert r.confidence < 0.8
    assert directory.match(r.text).kind is MatchKind.UNKNOWN


def test_tesseract_reads_the_default_plates_exactly(tesseract):
    reads = [tesseract.read(flat_plate(t, 250)).text for t in DEFAULT_TEXTS]
    assert reads == list(DEFAULT_TEXTS)


def test_tesseract_at_200_px_then_the_directory(tesseract, directory):
    reads = [tesseract.read(flat_plate(t, 200)).text for t in TEXTS]
    assert exact(reads, TEXTS) >= 17
    assert names_right(directory, reads, TEXTS) == 24


@pytest.mark.parametrize("font", ["dejavu-serif-bold", "dejavu-sans-mono-bold", "stix-bold"])
def test_tesseract_in_other_fonts(tesseract, directory, font):
    reads = [tesseract.read(flat_plate(t, 200, font)).text for t in TEXTS]
    assert exact(reads, TEXTS) >= 14
    assert names_right(directory, reads, TEXTS) == 24


def test_tesseract_on_camera_crops(tesseract, directory, camera_1m3):
    texts = [c.text for c in camera_1m3]
    reads = [tesseract.read(c.crop).text for c in camera_1m3]
    assert exact(reads, texts) >= 12
    assert names_right(directory, reads, texts) == 24


def test_spanish_first_keeps_the_accents():
    """With "eng+spa" Tesseract drops accents and tildes that "spa+eng" keeps."""
    spa_eng = _tesseract("tesserocr", lang="spa+eng")
    eng_spa = _tesseract("tesserocr", lang="eng+spa")
    plates = [flat_plate(t, 200) for t in TEXTS]
    good = exact([spa_eng.read(p).text for p in plates], TEXTS)
    bad = exact([eng_spa.read(p).text for p in plates], TEXTS)
    assert good >= 17
    assert bad <= 4
    assert TESSERACT_LANG == "spa+eng"


def test_pytesseract_reads_what_tesserocr_reads():
    ref = _tesseract("pytesseract")
    fast = _tesseract("tesserocr")
    plate = flat_plate("PROF. IÑIGO IBÁÑEZ", 300)
    a, b = ref.read(plate), fast.read(plate)
    assert a.text == b.text == "PROF. IÑIGO IBÁÑEZ"
    assert a.engine == "pytesseract"
    assert 0 < a.confidence <= 1


def test_one_tesserocr_engine_serves_many_threads():
    engine = _tesseract("tesserocr")
    plates = [flat_plate(t, 250) for t in DEFAULT_TEXTS]
    alone = [engine.read(p).text for p in plates]
    got: dict[int, list[str]] = {}

    def work(k: int) -> None:
        got[k] = [engine.read(p).text for p in plates]

    threads = [threading.Thread(target=work, args=(k,), name=f"ocr-{k}") for k in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join(timeout=60)
    assert all(got[k] == alone for k in range(4))
    engine.close()
    engine.close()  # idempotent
    with pytest.raises(OcrUnavailable, match="closed"):
        engine.read(plates[0])


# --- availability and the clear error ---------------------------------------------------------


def test_unknown_engine_is_an_error_naming_the_known_ones():
    with pytest.raises(OcrError) as err:
        make_engine("tesseract5")
    assert str(err.value) == (
        "unknown OCR engine 'tesseract5'; use one of tesseract, tesserocr, pytesseract, template"
    )


def test_available_engines_always_has_the_template_engine():
    names = available_engines()
    assert names[-1] == "template"
    assert ("tesseract" in names) == ("tesserocr" in names or "pytesseract" in names)


def test_without_tesseract_a_clear_error_and_the_template_engine(monkeypatch, tmp_path):
    """No tesserocr, no tesseract program, no language data: make_engine says what to install,
    and the template engine still reads."""
    import pytesseract

    monkeypatch.setitem(__import__("sys").modules, "tesserocr", None)  # import fails
    monkeypatch.setattr(pytesseract.pytesseract, "tesseract_cmd", str(tmp_path / "tesseract"))
    monkeypatch.setenv("PATH", str(tmp_path))
    monkeypatch.setenv("TESSDATA_PREFIX", str(tmp_path))
    monkeypatch.setattr(tess, "_TESSDATA_PLACES", ())
    tess._tesseract_reported_dir.cache_clear()
    try:
        with pytest.raises(OcrUnavailable) as err:
            make_engine("tesseract")
        assert INSTALL_HINT in str(err.value)
        assert "apt-get install tesseract-ocr" in str(err.value)
        with pytest.raises(OcrUnavailable, match="pip install tesserocr"):
            make_engine("tesserocr")
        with pytest.raises(OcrUnavailable, match="tesseract program is not installed"):
            make_engine("pytesseract")
        assert available_engines() == ("template",)
        assert make_engine("template").read(flat_plate("DR. ÁLVARO MUÑOZ", 300)).text == (
            "DR. ÁLVARO MUÑOZ"
        )
    finally:
        tess._tesseract_reported_dir.cache_clear()


def test_missing_language_data_names_the_place_and_the_package(tmp_path):
    (tmp_path / "eng.traineddata").write_bytes(b"")
    with pytest.raises(OcrUnavailable, match=r"'spa\+eng'.*tesseract-ocr-spa"):
        find_tessdata("spa+eng", tmp_path)
    assert find_tessdata("eng", tmp_path) == tmp_path


def test_tessdata_prefix_is_honoured(monkeypatch, tmp_path):
    for code in ("spa", "eng"):
        (tmp_path / f"{code}.traineddata").write_bytes(b"")
    monkeypatch.setenv("TESSDATA_PREFIX", str(tmp_path))
    assert find_tessdata("spa+eng") == tmp_path
    nested = tmp_path / "old"
    (nested / "tessdata").mkdir(parents=True)
    for code in ("spa", "eng"):
        (nested / "tessdata" / f"{code}.traineddata").write_bytes(b"")
    monkeypatch.setenv("TESSDATA_PREFIX", str(nested))  # Tesseract 3's convention
    assert find_tessdata("spa+eng") == nested / "tessdata"


def test_unloadable_language_data_is_a_clear_error(tmp_path):
    pytest.importorskip("tesserocr", reason="the tesserocr bindings are not installed")
    for code in ("spa", "eng"):
        (tmp_path / f"{code}.traineddata").write_bytes(b"not a model")
    with pytest.raises(OcrUnavailable, match="could not load"):
        make_engine("tesserocr", tessdata=tmp_path)


def test_both_tesseract_engines_take_the_same_options_and_honour_a_whitelist():
    """The construction the two share: lang, tessdata, cap height and whitelist."""
    allowed = "ABCDEFGHIJKLMNOPQRSTUVWXYZ "
    tessdata = find_tessdata("spa")
    plate = flat_plate("DR. ÁLVARO MUÑOZ", 300)
    for name in ("tesserocr", "pytesseract"):
        opts = {"lang": "spa", "tessdata": tessdata, "cap_height_px": 24.0, "whitelist": allowed}
        with _tesseract(name, **opts) as engine:
            assert (engine.lang, engine.tessdata, engine.cap_height_px) == ("spa", tessdata, 24.0)
            assert engine.version.startswith(("4.", "5."))
            text = engine.read(plate).text
            assert text and set(text) <= set(allowed), (engine.name, text)
        if name == "tesserocr":  # the with block closed it
            with pytest.raises(OcrUnavailable, match="closed"):
                engine.read(plate)


# --- the package: the table of engines, imports on first use, no cycle ------------------------


def test_the_table_makes_the_engines_users_name():
    assert list(ENGINES) == ["tesseract", "tesserocr", "pytesseract", "template"]
    assert isinstance(make_engine("template"), TemplateEngine)
    for name, cls in (("tesserocr", TesserocrEngine), ("pytesseract", PytesseractEngine)):
        with _tesseract(name) as engine:
            assert (type(engine), engine.name) == (cls, name)
    with _tesseract("tesseract") as engine:  # tesserocr, which imports here
        assert type(engine) is TesserocrEngine


def test_the_template_module_is_imported_on_first_use():
    """Importing vision.ocr loads neither the template engine nor matplotlib; make_engine does."""
    code = (
        "import sys, vision.ocr\n"
        "before = 'vision.ocr.template' in sys.modules or 'matplotlib' in sys.modules\n"
        "vision.ocr.make_engine('template')\n"
        "print(before, 'vision.ocr.template' in sys.modules)\n"
    )
    path = os.pathsep.join([str(ROOT), *filter(None, [os.environ.get("PYTHONPATH")])])
    env = {**os.environ, "PYTHONPATH": path}
    run = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=120, env=env
    )
    assert (run.returncode, run.stdout.split()) == (0, ["False", "True"]), run.stderr


def _ocr_imports() -> tuple[dict[str, set[str]], set[tuple[str, str]]]:
    """The graph (module -> the modules of vision/ocr/ it imports) from their source: import
    statements at module level and inside functions, and the table's imports on first use; and
    the (module, imported) pairs inside functions."""
    modules = {
        "vision.ocr" if p.name == "__init__.py" else f"vision.ocr.{p.stem}": p
        for p in OCR_DIR.glob("*.py")
    }
    graph: dict[str, set[str]] = {m: set() for m in modules}
    in_functions: set[tuple[str, str]] = set()

    def inside(name: str) -> str | None:
        """The innermost module of the package that an imported name lies in."""
        while name and name not in modules:
            name = name.rpartition(".")[0]
        return name or None

    for module, path in modules.items():
        tree = ast.parse(path.read_text(encoding="utf-8"))
        functions = [
            n for n in ast.walk(tree) if isinstance(n, ast.FunctionDef | ast.AsyncFunctionDef)
        ]
        nested = {id(n) for f in functions for n in ast.walk(f)}
        for node in ast.walk(tree):
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                base = node.module or ""
                if node.level:  # relative to vision.ocr
                    up = ["vision", "ocr"][: 3 - node.level]
                    base = ".".join([*up, *([base] if base else [])])
                names = [base, *(f"{base}.{a.name}" for a in node.names)]
            else:
                continue
            for target in filter(None, map(inside, names)):
                if target != module:
                    graph[module].add(target)
                    if id(node) in nested:
                        in_functions.add((module, target))
    graph["vision.ocr"] |= {m for m, _ in ENGINES.values()}
    return graph, in_functions


def test_no_import_cycle_among_the_ocr_modules():
    graph, in_functions = _ocr_imports()

    def cycle_from(start: str, path: tuple[str, ...]) -> tuple[str, ...] | None:
        for nxt in sorted(graph[path[-1]]):
            if nxt == start:
                return (*path, nxt)
            if nxt not in path and (found := cycle_from(start, (*path, nxt))):
                return found
        return None

    cycles = [c for m in sorted(graph) if (c := cycle_from(m, (m,)))]
    assert cycles == [], " -> ".join(cycles[0])
    assert in_functions == set(), "an import inside a function hides a cycle; import at the top"
    assert "vision.ocr.template" in graph["vision.ocr"]  # the table's lazy import is counted
    # the leaves, and the engines on nothing but them
    assert graph["vision.ocr.base"] == graph["vision.ocr.prep"] == set()
    assert graph["vision.ocr.template"] == {"vision.ocr.base", "vision.ocr.prep"}
    assert graph["vision.ocr.tesseract"] == {"vision.ocr.base", "vision.ocr.prep"}
