"""``mailbot eval doorplates``: plate detection, corner error, OCR and name matching, per engine.

Labels (``labels.jsonl``, every field optional): ``text`` (what the plate says), ``corners``
(TL, TR, BR, BL pixels, given when the whole plate is in view), ``glare`` (true when glare
spoils it), ``visible`` (false when the plate is only partly in view). A view with ``corners``
is a plate to find; one with neither ``corners`` nor ``visible: false`` and no ``text`` has no
plate, so whatever is found there is a false detection; partly visible plates count for
neither. A detection is right when its corners lie, on median, within ``match_px`` of the
labelled ones. Glared plates are not read: they count as right when flagged.

Per engine: the character error rate (edit distance over the label's length, exact and with
case and accents folded) and name-match accuracy (the directory's person for the read against
the directory's person for the label's text) over the plates to find that are not glared.
"""

import html
import math
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from navigation.errors import DatasetError
from navigation.eval.dataset import Field, Labelled
from navigation.eval.recordings import read_items
from navigation.io import NewRunFolder, RunFolder, read_image
from navigation.parallel import run_all
from navigation.perception.plates import PlateReader, Reading, ReadKind, directory_from_world
from navigation.report.markdown import num, pct, table
from navigation.world import World
from texture.imagefile import DEFAULT_LIMIT, ImageLimit, shown_name
from vision.directory import MatchKind, canonical
from vision.errors import ImageError
from vision.plate.detect import rectify_plate

__all__ = ["FIELDS", "cer", "evaluate_doorplates", "levenshtein"]

FIELDS = (
    Field("text", "text"),
    Field("corners", "any"),
    Field("glare", "bool"),
    Field("visible", "bool"),
)


def _check_corners(items: tuple[Labelled, ...]) -> None:
    for item in items:
        c = item.labels.get("corners")
        if c is None:
            continue
        arr = np.asarray(c, dtype=object)
        ok = arr.shape == (4, 2) and all(
            isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)
            for v in arr.ravel()
        )
        if not ok:
            raise DatasetError(
                f"{item.name}: corners = {c!r}; give four [x, y] pixel pairs, TL, TR, BR, BL"
            )


def levenshtein(a: str, b: str) -> int:
    """Edit distance: insertions, deletions and substitutions, each 1."""
    prev = list(range(len(b) + 1))
    for i, ca in enumerate(a, 1):
        cur = [i]
        for j, cb in enumerate(b, 1):
            cur.append(min(prev[j] + 1, cur[j - 1] + 1, prev[j - 1] + (ca != cb)))
        prev = cur
    return prev[-1]


def cer(read: str, truth: str) -> float:
    """Character error rate: edit distance over the truth's length."""
    return levenshtein(read, truth) / max(1, len(truth))


@dataclass(frozen=True)
class _Job:
    item: Labelled
    world: World
    engines: tuple[str, ...]
    out: RunFolder
    match_px: float
    limit: ImageLimit


_READERS: dict[tuple[str, str], PlateReader] = {}  # per worker process: engines stay open


def _reader(world: World, engine: str) -> PlateReader:
    key = (world.source, engine)
    if key not in _READERS:
        _READERS[key] = PlateReader(directory_from_world(world), engine)
    return _READERS[key]


def _evaluate(job: _Job) -> dict:
    item, labels = job.item, job.item.labels
    image = read_image(item.path, limit=job.limit)
    truth_text = labels.get("text")
    truth_corners = labels.get("corners")
    directory = _reader(job.world, job.engines[0]).directory
    truth_person = None
    if truth_text:
        m = directory.match(truth_text)
        truth_person = m.person.name if m.person is not None and m.kind is MatchKind.MATCH else None
    record: dict = {
        "image": item.name,
        "text": truth_text,
        "corners": truth_corners,
        "glare_label": bool(labels.get("glare", False)),
        "visible": labels.get("visible"),
        "truth_person": truth_person,
        "engines": {},
    }
    first = None
    for engine in job.engines:
        try:
            reading = _reader(job.world, engine).read(image)
        except ImageError as err:  # an image too small to hold a plate, say
            raise ImageError(f"{shown_name(item.path)}: {err}") from err
        first = first or reading
        entry = reading.to_dict()
        if truth_text and reading.text:
            entry["cer"] = cer(reading.text, truth_text)
            entry["cer_folded"] = cer(canonical(reading.text), canonical(truth_text))
        elif truth_text and reading.found and not reading.glare:
            entry["cer"] = entry["cer_folded"] = 1.0
        entry["right_person"] = (
            truth_person is not None
            and entry["person"] == truth_person
            and entry["kind"] == ReadKind.MATCH
        )
        record["engines"][engine] = entry
    record["found"] = first.found
    record["detected_corners"] = (
        None if first.corners_px is None else [list(c) for c in first.corners_px]
    )
    record["glare_flagged"] = first.glare
    if truth_corners is not None and first.found:
        err = np.linalg.norm(np.array(first.corners_px) - np.array(truth_corners), axis=1)
        record["corner_error_px"] = float(np.median(err))
        record["detection_right"] = bool(np.median(err) <= job.match_px)
    elif first.found:
        record["detection_right"] = False if labels.get("visible") is not False else None
    stem = Path(item.name).stem
    if first.found and first.corners_px is not None:
        record["crop"] = f"crops/{stem}.png"
        job.out.image(record["crop"], _crop(image, first))
    record["annotated"] = f"annotated/{stem}.jpg"
    job.out.image(record["annotated"], _annotated(image, truth_corners, first))
    return record


def _crop(image: np.ndarray, reading: Reading) -> np.ndarray:
    """The plate rectified, with what was read (or the glare advice) written below it."""
    crop = rectify_plate(image, np.array(reading.corners_px), (300, 120))
    crop = cv2.cvtColor(crop, cv2.COLOR_GRAY2BGR) if crop.ndim == 2 else crop
    band = np.full((26, crop.shape[1], 3), 255, np.uint8)
    shown = reading.text if not reading.glare else f"glare: {reading.advice}"
    cv2.putText(
        band,
        shown.encode("ascii", "replace").decode()[:40],
        (4, 19),
        cv2.FONT_HERSHEY_SIMPLEX,
        0.5,
        (0, 0, 0),
        1,
        cv2.LINE_AA,
    )
    return np.vstack([crop, band])


def _annotated(image: np.ndarray, truth_corners, reading: Reading) -> np.ndarray:
    """A copy of the view with the labelled plate in green and the one found in blue (red
    when flagged for glare)."""
    annotated = image.copy()
    if truth_corners is not None:
        cv2.polylines(
            annotated,
            [np.round(np.array(truth_corners)).astype(np.int32)],
            True,
            (0, 200, 0),
            1,
            cv2.LINE_AA,
        )
    if reading.corners_px is not None:
        cv2.polylines(
            annotated,
            [np.round(np.array(reading.corners_px)).astype(np.int32)],
            True,
            (0, 0, 255) if reading.glare else (255, 0, 0),
            2,
            cv2.LINE_AA,
        )
    return annotated


def _rate(n: int, d: int) -> float | None:
    return n / d if d else None


def _summary(records: list[dict], engines: tuple[str, ...], match_px: float) -> dict:
    positives = [r for r in records if r["corners"] is not None]
    clean = [r for r in positives if not r["glare_label"]]
    glared = [r for r in positives if r["glare_label"]]
    found_right = [r for r in clean if r.get("detection_right")]
    detections = [r for r in records if r["found"] and r.get("detection_right") is not None]
    errors = [r["corner_error_px"] for r in found_right]
    out = {
        "views": len(records),
        "plates_to_find": len(clean),
        "glared_plates": len(glared),
        "recall": _rate(len(found_right), len(clean)),
        "precision": _rate(sum(1 for r in detections if r["detection_right"]), len(detections)),
        "median_corner_error_px": float(np.median(errors)) if errors else None,
        "glare_flagged": _rate(sum(r["glare_flagged"] for r in glared), len(glared)),
        "match_px": match_px,
        "engines": {},
    }
    for e in engines:
        cers = [r["engines"][e]["cer"] for r in clean if "cer" in r["engines"][e]]
        folded = [r["engines"][e]["cer_folded"] for r in clean if "cer_folded" in r["engines"][e]]
        named = [r for r in clean if r["truth_person"]]
        right = sum(r["engines"][e]["right_person"] for r in named)
        wrong = sum(
            1
            for r in named
            if r["engines"][e]["kind"] == ReadKind.MATCH and not r["engines"][e]["right_person"]
        )
        ms = [1000 * r["engines"][e]["elapsed_s"] for r in clean if r["found"]]
        out["engines"][e] = {
            "cer": float(np.mean(cers)) if cers else None,
            "cer_folded": float(np.mean(folded)) if folded else None,
            "exact_reads": _rate(sum(1 for c in cers if c == 0), len(cers)),
            "name_match_accuracy": _rate(right, len(named)),
            "wrong_person": wrong,
            "median_ms": float(np.median(ms)) if ms else None,
        }
    return out


def _report(results: dict, folder: Path) -> str:
    s = results["summary"]
    detection = [
        ("recall", pct(s["recall"])),
        ("precision", pct(s["precision"])),
        ("median corner error", num(s["median_corner_error_px"], ".2f", " px")),
        ("glared plates flagged", pct(s["glare_flagged"])),
    ]
    engines = [
        (
            e,
            num(m["cer"], ".3f"),
            num(m["cer_folded"], ".3f"),
            pct(m["exact_reads"]),
            pct(m["name_match_accuracy"]),
            m["wrong_person"],
            num(m["median_ms"], ".0f"),
        )
        for e, m in s["engines"].items()
    ]
    header = ("engine", "CER", "CER (case, accents folded)", "exact reads", "name match")
    lines = [
        "# Doorplate evaluation",
        "",
        f"{s['views']} views from `{folder}`; {s['plates_to_find']} plates fully in view and "
        f"not glared, {s['glared_plates']} glared.",
        "",
        table(("detection", "value"), detection, align="lr"),
        "",
        table((*header, "wrong person", "median ms per plate"), engines, align="lrrrrrr"),
        "",
        "Per image: results.json; pictures: index.html.",
    ]
    return "\n".join(lines) + "\n"


def _html(results: dict) -> str:
    rows = []
    for r in results["images"]:
        reads = "<br>".join(
            f"{html.escape(e)}: {html.escape(v['text'] or v['kind'])} ({html.escape(v['kind'])})"
            for e, v in r["engines"].items()
        )
        crop = f'<img src="{r["crop"]}" height="60">' if r.get("crop") else ""
        rows.append(
            f'<tr><td><a href="{r["annotated"]}"><img src="{r["annotated"]}" width="200"></a></td>'
            f"<td>{crop}</td><td>{html.escape(r['text'] or '')}</td><td>{reads}</td></tr>"
        )
    return (
        "<!doctype html><meta charset='utf-8'><title>Doorplates</title>"
        "<table border=1 cellpadding=4><tr><th>view</th><th>crop</th><th>label</th>"
        "<th>read</th></tr>" + "".join(rows) + "</table>\n"
    )


def evaluate_doorplates(
    folder: Path,
    out_dir: Path,
    world: World,
    *,
    engines: tuple[str, ...] = ("tesseract", "template"),
    workers: int | None = None,
    progress: Callable[[Iterable, int], Iterable] | None = None,
    scheduler: str | None = None,
    match_px: float = 10.0,
    limit: ImageLimit = DEFAULT_LIMIT,
) -> dict:
    """Evaluate every view of a folder; write results.json, report.md, index.html, pictures.

    Args:
        folder: the views, with or without ``labels.jsonl``; or a recording, or a folder of
            recordings, their frames labelled from ``world`` (:mod:`navigation.eval.
            recordings`).
        out_dir: the report's folder, written whole or not at all (:class:`~navigation.io.
            NewRunFolder`); an earlier ``eval doorplates`` report there is replaced.
        world: whose directory the plates are matched against.
        engines: the OCR engines to compare.
        workers: processes (default: one per core).
        progress: wraps the views' iterable, given their count (a progress bar).
        scheduler: a Dask scheduler's address, to run on its workers instead of local
            processes (they read the images and write into ``out_dir`` by their paths: the same
            on every machine); see :func:`navigation.parallel.run_all`.
        match_px: a detection is right when its corners lie, on median, this close to the
            labelled ones.
        limit: the largest image read.

    Returns:
        The content of ``results.json``: ``{"images": [...], "summary": {...}}``.

    Raises:
        DatasetError: a missing or empty folder, or labels that are malformed or name missing
            files (from :func:`navigation.eval.dataset.read_dataset`), workers < 1.
        RecordError: a recording that cannot be read or has no frames.
        WorldError: a recording that does not fit ``world``.
        UsageError: a scheduler that cannot be used (:func:`navigation.parallel.run_all`).
        ImageFileError: an image that cannot be read.
        DatasetWriteError: ``out_dir`` cannot take the report (a file, a folder that is not
            an earlier report, one that holds ``folder``), or a file in it cannot be written.
    """
    items = read_items(folder, FIELDS, world)
    new = NewRunFolder(out_dir, "eval doorplates", inputs=[folder])
    _check_corners(items)
    with new as out:
        jobs = [_Job(i, world, engines, out, match_px, limit) for i in items]
        records = run_all(_evaluate, jobs, workers, progress, scheduler=scheduler)
        results = {"images": records, "summary": _summary(records, engines, match_px)}
        out.json("results.json", results, allow_nan=True)
        out.text("report.md", _report(results, Path(folder)))
        out.text("index.html", _html(results))
    return results
