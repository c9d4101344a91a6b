"""``mailbot eval positioning``: the thesis's positioning (Example 2, Table 5.3) measured on a
folder of corridor images.

For every image: the door edges' angles (90 = vertical), the verdict, the estimates of roll,
pitch, heading and offset with their standard deviations (:func:`vision.positioning.
corridor_view`) and, where the labels give the truth, their errors. The labels
(``labels.jsonl``, see :mod:`navigation.eval.dataset`) may carry ``heading_deg``, ``roll_deg``,
``pitch_deg``, ``offset_m`` and ``verdict``; every field is optional. The true verdict is the
label's ``verdict`` when given, else the verdict of the labelled heading, roll and pitch by the
same rules and tolerances that judge the estimates (:func:`vision.positioning.verdict_for`),
when all three are labelled; otherwise the image's verdict is not scored.

Writes to OUT:

- ``results.json``: ``{"images": [one record per image], "summary": {...}}``;
- ``report.md``: the summary (errors: median, 90th percentile and largest, the share within two
  standard deviations; the verdicts against the truth) and a table like the thesis's Table 5.3;
- ``index.html``: thumbnails of the annotated images with their verdicts;
- ``annotated/``: each image with its door edges, door candidates, the lines along the
  corridor, the corners found, the vanishing point and the verdict; ``thumbs/``: small copies.
"""

import html
import os
import time
from collections import Counter
from collections.abc import Callable, Iterable
from dataclasses import asdict, dataclass
from pathlib import Path

import cv2
import numpy as np

from navigation.eval.dataset import Field, Labelled, error_stats
from navigation.eval.recordings import read_items
from navigation.io import NewRunFolder, RunFolder, read_image
from navigation.parallel import run_all
from navigation.report.markdown import pct, table
from texture.imagefile import DEFAULT_LIMIT, ImageLimit
from vision.camera import THESIS_CAMERA, CameraModel
from vision.mount import CameraMount
from vision.positioning.corridor import (
    CorridorGeometry,
    CorridorView,
    Estimate,
    PositioningParams,
    Tolerances,
    Verdict,
    corridor_view,
    verdict_for,
)

__all__ = ["FIELDS", "annotate", "evaluate_positioning", "true_verdict"]

ESTIMATES = ("heading_deg", "offset_m", "roll_deg", "pitch_deg")
_VERDICTS = tuple(v.value for v in Verdict if v is not Verdict.UNKNOWN)
FIELDS = (
    *(Field(name, "number") for name in ESTIMATES),
    Field("verdict", "choice", _VERDICTS),
)
_THUMB_W = 320


_TOLERANCES = Tolerances()
_CORRIDOR = CorridorGeometry()
_PARAMS = PositioningParams()


def true_verdict(labels: dict, tolerances: Tolerances = _TOLERANCES) -> Verdict | None:
    """The verdict the labels give: their ``verdict``, else the rules applied to the labelled
    heading, roll and pitch (all three needed), else None."""
    if "verdict" in labels:
        return Verdict(labels["verdict"])
    if all(k in labels for k in ("heading_deg", "roll_deg", "pitch_deg")):
        h, r, p = labels["heading_deg"], labels["roll_deg"], labels["pitch_deg"]
        return verdict_for(h, r, p, tolerances)
    return None


# --- drawing ---------------------------------------------------------------------------------

_GREEN, _YELLOW, _RED, _MAGENTA, _CYAN, _WHITE = (
    (60, 220, 60),
    (0, 220, 255),
    (40, 40, 230),
    (230, 60, 230),
    (230, 200, 40),
    (255, 255, 255),
)


def _pt(x: float, y: float) -> tuple[int, int]:
    return round(x), round(y)


def annotate(image: np.ndarray, view: CorridorView) -> np.ndarray:
    """A copy of a BGR image (H, W, 3) with what :func:`corridor_view` found drawn on it: the
    lines along the corridor (yellow), the corners taken for the offset (red), the door edges
    (green) with their angles, the door candidates (cyan brackets), the vanishing point
    (magenta) and the verdict with the estimates."""
    out = image.copy()
    for s in view.corridor_lines:
        cv2.line(out, _pt(s.x0, s.y0), _pt(s.x1, s.y1), _YELLOW, 1, cv2.LINE_AA)
    for c in view.corners:
        s = c.segment
        cv2.line(out, _pt(s.x0, s.y0), _pt(s.x1, s.y1), _RED, 3, cv2.LINE_AA)
    for e in view.edges:
        s = e.segment
        cv2.line(out, _pt(s.x0, s.y0), _pt(s.x1, s.y1), _GREEN, 2, cv2.LINE_AA)
        cv2.putText(
            out,
            f"{e.angle_deg:.1f}",
            _pt(s.x1 + 3, s.y1 + 12),
            cv2.FONT_HERSHEY_SIMPLEX,
            0.4,
            _GREEN,
            1,
            cv2.LINE_AA,
        )
    for d in view.doors:
        a, b = d.left.segment, d.right.segment
        y = (a.y0 + a.y1 + b.y0 + b.y1) / 4
        cv2.line(out, _pt((a.x0 + a.x1) / 2, y), _pt((b.x0 + b.x1) / 2, y), _CYAN, 2, cv2.LINE_AA)
    if view.vanishing_point_image_px is not None:
        x, y = view.vanishing_point_image_px
        cv2.circle(out, _pt(x, y), 7, _MAGENTA, 2, cv2.LINE_AA)
        cv2.drawMarker(out, _pt(x, y), _MAGENTA, cv2.MARKER_CROSS, 22, 1, cv2.LINE_AA)

    def fmt(e: Estimate | None, unit: str, scale: float = 1.0) -> str:
        return "-" if e is None else f"{e.value * scale:+.2f}{unit}"

    text = [
        view.verdict.value,
        f"heading {fmt(view.heading_deg, ' deg')}  roll {fmt(view.roll_deg, ' deg')}  "
        f"pitch {fmt(view.pitch_deg, ' deg')}  offset {fmt(view.offset_m, ' cm', 100)}",
    ]
    cv2.rectangle(out, (0, 0), (out.shape[1], 44), (0, 0, 0), -1)
    for i, line in enumerate(text):
        cv2.putText(
            out,
            line,
            (6, 17 + 20 * i),
            cv2.FONT_HERSHEY_SIMPLEX,
            0.5 if i else 0.6,
            _WHITE,
            1,
            cv2.LINE_AA,
        )
    return out


# --- one image -------------------------------------------------------------------------------


@dataclass(frozen=True)
class _Job:
    item: Labelled
    out: RunFolder
    camera: CameraModel
    mount: CameraMount
    corridor: CorridorGeometry
    params: PositioningParams
    limit: ImageLimit


def _estimate(e: Estimate | None) -> dict | None:
    return None if e is None else {"value": e.value, "sd": e.sd}


def _evaluate(job: _Job) -> dict:
    """One image: analyse it, draw it, and its record for results.json."""
    item = job.item
    image = read_image(item.path, job.camera, limit=job.limit)
    started = time.perf_counter()
    view = corridor_view(image, job.camera, job.mount, job.corridor, job.params)
    elapsed_ms = 1000 * (time.perf_counter() - started)
    stem = Path(item.name).with_suffix("")
    annotated = Path("annotated") / f"{stem}.png"
    thumb = Path("thumbs") / f"{stem}.jpg"
    drawn = annotate(image, view)
    job.out.image(annotated.as_posix(), drawn)
    size = (_THUMB_W, round(_THUMB_W * drawn.shape[0] / drawn.shape[1]))
    job.out.image(thumb.as_posix(), cv2.resize(drawn, size, interpolation=cv2.INTER_AREA))
    truth = {k: item.labels[k] for k in ESTIMATES if k in item.labels}
    errors = {}
    for k in ESTIMATES:
        est = getattr(view, k)
        if k in truth and est is not None:
            errors[k] = est.value - truth[k]
    expected = true_verdict(item.labels, job.params.tolerances)
    return {
        "image": item.name,
        "verdict": view.verdict.value,
        "verdict_truth": None if expected is None else expected.value,
        "verdict_correct": None if expected is None else view.verdict is expected,
        "edge_angles_deg": list(view.edge_angles_deg),
        **{k: _estimate(getattr(view, k)) for k in ESTIMATES},
        "truth": truth,
        "errors": errors,
        "wall_distance_m": None if view.wall_distance_m is None else list(view.wall_distance_m),
        "vanishing_point_px": None
        if view.vanishing_point_px is None
        else list(view.vanishing_point_px),
        "doors": [
            {"wall": d.wall, "width_px": d.width_px, "width_m": d.width_m} for d in view.doors
        ],
        "corners": [{"name": c.name, "y_m": c.y_m, "z_m": c.z_m} for c in view.corners],
        "found": list(view.found),
        "problems": list(view.problems),
        "canny": {"high": view.canny_high, "low": view.canny_low},
        "segments": view.segments,
        "time_ms": elapsed_ms,
        "annotated": annotated.as_posix(),
        "thumb": thumb.as_posix(),
    }


# --- the data set ----------------------------------------------------------------------------


def _summary(records: list[dict], tolerances: Tolerances, workers: int) -> dict:
    stats = {}
    for k in ESTIMATES:
        rows = [r for r in records if k in r["errors"]]
        stats[k] = error_stats([r["errors"][k] for r in rows], [r[k]["sd"] for r in rows])
    scored = [r for r in records if r["verdict_correct"] is not None]
    confusion: dict[str, Counter] = {}
    for r in scored:
        confusion.setdefault(r["verdict_truth"], Counter())[r["verdict"]] += 1
    times = [r["time_ms"] for r in records]
    return {
        "images": len(records),
        "verdicts": dict(Counter(r["verdict"] for r in records)),
        "verdict_scored": len(scored),
        "verdict_accuracy": (
            sum(r["verdict_correct"] for r in scored) / len(scored) if scored else None
        ),
        "verdict_confusion": {t: dict(c) for t, c in sorted(confusion.items())},
        "errors": stats,
        "not_measured": {k: sum(r[k] is None for r in records) for k in ESTIMATES},
        "time_ms": {
            "median": float(np.median(times)),
            "p90": float(np.percentile(times, 90)),
            "workers": workers,
        },
        "tolerances": asdict(tolerances),
    }


def evaluate_positioning(
    folder: Path,
    out: Path,
    *,
    camera: CameraModel = THESIS_CAMERA,
    mount: CameraMount = CameraMount(),
    corridor: CorridorGeometry = _CORRIDOR,
    params: PositioningParams = _PARAMS,
    workers: int | None = None,
    progress: Callable[[Iterable, int], Iterable] | None = None,
    scheduler: str | None = None,
    limit: ImageLimit = DEFAULT_LIMIT,
) -> dict:
    """Evaluate the positioning on every image of ``folder`` and write the report to ``out``.

    Args:
        folder: the images, with or without ``labels.jsonl``; or a recording, or a folder of
            recordings, their frames labelled (:mod:`navigation.eval.recordings`).
        out: the report's folder, written whole or not at all (:class:`~navigation.io.
            NewRunFolder`); an earlier ``eval positioning`` report there is replaced.
        camera: the camera model the images were taken with.
        mount: where the camera sits on the robot.
        corridor: the corridor's width and height.
        params: the positioning's parameters and tolerances.
        workers: processes (default: one per core).
        progress: wraps the images' iterable, given their count (a progress bar).
        scheduler: a Dask scheduler's address, to run on its workers instead of local
            processes (they read the images and write into ``out`` by their paths: the same
            on every machine); see :func:`navigation.parallel.run_all`.
        limit: the largest image read.

    Returns:
        The content of ``results.json``: ``{"images": [...], "summary": {...}}``.

    Raises:
        DatasetError: an unusable folder or labels file (:func:`navigation.eval.dataset.
            read_dataset`), workers < 1, a recording of another camera.
        RecordError: a recording that cannot be read or has no frames.
        UsageError: a scheduler that cannot be used (:func:`navigation.parallel.run_all`).
        ImageFileError: an image that cannot be read (missing, damaged, not 8-bit, too large).
        ImageError: an image of another size than the camera's.
        DatasetWriteError: OUT cannot take the report (a file, a folder that is not an earlier
            report, one that holds ``folder``), or a file in it cannot be written.
    """
    items = read_items(folder, FIELDS, camera=camera)
    new = NewRunFolder(out, "eval positioning", inputs=[folder])
    with new as run:
        jobs = [_Job(item, run, camera, mount, corridor, params, limit) for item in items]
        camera.distort_maps()  # built once here, inherited by forked workers
        used = min(len(jobs), workers if workers is not None else os.cpu_count() or 1)
        records = run_all(_evaluate, jobs, workers, progress, scheduler=scheduler)
        results = {"images": records, "summary": _summary(records, params.tolerances, used)}
        run.json("results.json", results, indent=1, allow_nan=True)
        run.text("report.md", _report_md(results, folder))
        run.text("index.html", _index_html(results, folder))
    return results


# --- report and page -------------------------------------------------------------------------

_NAMES = {
    "heading_deg": ("heading", "deg", 1.0),
    "offset_m": ("offset", "cm", 100.0),
    "roll_deg": ("roll", "deg", 1.0),
    "pitch_deg": ("pitch", "deg", 1.0),
}


def _estimate_text(record: dict, key: str) -> str:
    est = record[key]
    if est is None:
        return "-"
    scale = _NAMES[key][2]
    text = f"{est['value'] * scale:+.2f} ± {est['sd'] * scale:.2f}"
    if key in record["errors"]:
        text += f" ({record['errors'][key] * scale:+.2f})"
    return text


def _report_md(results: dict, folder: Path) -> str:
    s = results["summary"]
    lines = [
        "# Positioning: door edges, verdict, heading and offset",
        "",
        f"{s['images']} images from `{folder}`; per frame (Canny, Hough and the estimates) "
        f"{s['time_ms']['median']:.1f} ms median, {s['time_ms']['p90']:.1f} ms at the 90th "
        f"percentile, on {s['time_ms']['workers']} worker process(es).",
        "",
        "## Errors of the estimates",
        "",
        _errors_table(s),
        "",
        "## Verdicts",
        "",
    ]
    tol = s["tolerances"]
    lines.append(
        f"Tolerances: heading {tol['heading_deg']} deg, roll {tol['roll_deg']} deg, pitch "
        f"{tol['pitch_deg']} deg (the rules: `vision.positioning`)."
    )
    if s["verdict_accuracy"] is None:
        lines += [
            "",
            "No image has a true verdict (labels with heading, roll and pitch, or a "
            "verdict), so the verdicts are not scored.",
        ]
    else:
        right = round(s["verdict_accuracy"] * s["verdict_scored"])
        found = [v.value for v in Verdict]
        confusion = [
            (truth, *(row.get(v, 0) for v in found))
            for truth, row in s["verdict_confusion"].items()
        ]
        lines += [
            "",
            f"Right in **{pct(s['verdict_accuracy'])}** ({right} of {s['verdict_scored']}).",
            "",
            table(("true \\ found", *found), confusion),
        ]
    lines += [
        "",
        "## The images, as the thesis's Table 5.3",
        "",
        "Angles of the door edges in the undistorted image (90 = vertical); estimates ± one "
        "standard deviation, (error) where labelled; offset in cm, left positive.",
        "",
        _images_table(results["images"]),
    ]
    return "\n".join(lines) + "\n"


def _errors_table(s: dict) -> str:
    """Per estimate: how many labelled, the errors' median, 90 % and largest, mean, within 2 sd
    and how many not measured."""
    rows = []
    for key, (name, unit, scale) in _NAMES.items():
        st = s["errors"][key]
        miss = s["not_measured"][key]
        if st is None:
            rows.append((f"{name} ({unit})", 0, "-", "-", "-", "-", "-", miss))
            continue
        rows.append(
            (
                f"{name} ({unit})",
                st["n"],
                f"{st['median_abs'] * scale:.3f}",
                f"{st['p90_abs'] * scale:.3f}",
                f"{st['max_abs'] * scale:.3f}",
                f"{st['mean'] * scale:+.3f}",
                pct(st["within_2sd"], 0),
                miss,
            )
        )
    header = ("estimate", "labelled", "median abs", "90 % abs", "largest abs", "mean")
    return table((*header, "within 2 sd", "not measured"), rows)


def _images_table(records: list[dict]) -> str:
    """One row per image: its edges' angles, the verdicts and the estimates."""
    rows = []
    for r in records:
        angles = ", ".join(f"{a:.0f}" for a in r["edge_angles_deg"][:8])
        more = ", ..." if len(r["edge_angles_deg"]) > 8 else ""
        rows.append(
            (
                f"[{r['image']}]({r['annotated']})",
                f"[{angles}{more}]",
                r["verdict"],
                r["verdict_truth"] or "-",
                *(
                    _estimate_text(r, k)
                    for k in ("heading_deg", "offset_m", "roll_deg", "pitch_deg")
                ),
            )
        )
    header = ("image", "angles of the detected edges", "verdict", "true verdict")
    return table((*header, "heading (deg)", "offset (cm)", "roll (deg)", "pitch (deg)"), rows)


def _index_html(results: dict, folder: Path) -> str:
    s = results["summary"]
    acc = s["verdict_accuracy"]
    head = f"{s['images']} images from {html.escape(str(folder))}"
    if acc is not None:
        head += f"; verdict right in {100 * acc:.1f} %"
    cards = []
    for r in results["images"]:
        ok = r["verdict_correct"]
        colour = "#888" if ok is None else ("#2a2" if ok else "#d22")
        truth = f" (truth: {html.escape(r['verdict_truth'])})" if r["verdict_truth"] else ""
        cards.append(
            f'<figure style="border-color:{colour}"><a href="{html.escape(r["annotated"])}">'
            f'<img src="{html.escape(r["thumb"])}" width="{_THUMB_W}" loading="lazy" '
            f'alt="{html.escape(r["image"])}"></a><figcaption>{html.escape(r["image"])}<br>'
            f"<b>{html.escape(r['verdict'])}</b>{truth}<br>heading "
            f"{html.escape(_estimate_text(r, 'heading_deg'))} deg, offset "
            f"{html.escape(_estimate_text(r, 'offset_m'))} cm</figcaption></figure>"
        )
    style = (
        "body{font-family:sans-serif;margin:1em}figure{display:inline-block;margin:4px;"
        "padding:4px;border:3px solid;width:" + str(_THUMB_W) + "px;vertical-align:top}"
        "figcaption{font-size:12px}"
    )
    return (
        '<!doctype html>\n<html><head><meta charset="utf-8"><title>mailbot eval positioning'
        f"</title><style>{style}</style></head><body><h1>Positioning</h1><p>{head}; "
        'details in <a href="report.md">report.md</a> and <a href="results.json">'
        "results.json</a>. Frame colour: green right, red wrong, grey not scored.</p>\n"
        + "\n".join(cards)
        + "\n</body></html>\n"
    )
