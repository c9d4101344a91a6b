"""Tests of `mailbot eval positioning`: the report on a folder of images, and every bad input.

The data set is the simulator's (navigation.sim.datasets.corridor, exact labels); the expected
verdicts come from the labels by the documented rules, and the errors from the labels too.
"""

import json
import shutil
from pathlib import Path

import cv2
import numpy as np
import pytest

from navigation.cli.main import main
from navigation.errors import DatasetError, DatasetWriteError
from navigation.eval.dataset import Field, read_dataset
from navigation.eval.positioning import annotate, evaluate_positioning, true_verdict
from navigation.io import read_image
from navigation.parallel import run_all
from navigation.sim.datasets.corridor import write_render_dataset
from texture.errors import ImageFileError
from vision.errors import ImageError
from vision.positioning.corridor import Tolerances, Verdict, corridor_view


@pytest.fixture(scope="module")
def dataset(tmp_path_factory) -> Path:
    """Five simulated positioning views with labels (seed 21)."""
    out = tmp_path_factory.mktemp("positioning")
    write_render_dataset("positioning", out, 5, 21)
    return out


@pytest.fixture(scope="module")
def evaluated(dataset, tmp_path_factory) -> tuple[Path, dict]:
    out = tmp_path_factory.mktemp("report")
    return out, evaluate_positioning(dataset, out, workers=2)


def labels(folder: Path) -> list[dict]:
    return [
        json.loads(line)
        for line in (folder / "labels.jsonl").read_text(encoding="utf-8").splitlines()
    ]


def copy_images(src: Path, dst: Path, n: int = 2) -> list[str]:
    dst.mkdir(parents=True, exist_ok=True)
    names = [r["image"] for r in labels(src)[:n]]
    for name in names:
        shutil.copy(src / name, dst / name)
    return names


def write_labels(folder: Path, *lines: str) -> None:
    (folder / "labels.jsonl").write_text("".join(line + "\n" for line in lines))


# --- the report ----------------------------------------------------------------------------


def test_every_image_has_a_record_with_its_errors(dataset, evaluated):
    out, results = evaluated
    recs = labels(dataset)
    assert [r["image"] for r in results["images"]] == [r["image"] for r in recs]
    for r, lab in zip(results["images"], recs, strict=True):
        assert r["verdict_truth"] == verdict_of(lab)
        assert r["verdict_correct"] == (r["verdict"] == r["verdict_truth"])
        for key in ("heading_deg", "offset_m", "roll_deg", "pitch_deg"):
            assert r["truth"][key] == lab[key]
            assert r["errors"][key] == pytest.approx(r[key]["value"] - lab[key])
        assert abs(r["errors"]["heading_deg"]) < 0.5 and abs(r["errors"]["roll_deg"]) < 0.5
        assert r["edge_angles_deg"] and all(60 < a < 120 for a in r["edge_angles_deg"])
        assert (out / r["annotated"]).is_file() and (out / r["thumb"]).is_file()
        assert r["time_ms"] > 0


def verdict_of(label: dict) -> str:
    return true_verdict(label).value


def test_the_summary_counts_and_the_files(evaluated):
    out, results = evaluated
    s = results["summary"]
    assert s["images"] == 5 and s["verdict_scored"] == 5
    assert sum(s["verdicts"].values()) == 5
    assert s["verdict_accuracy"] == sum(r["verdict_correct"] for r in results["images"]) / 5
    assert s["errors"]["heading_deg"]["n"] == 5
    errs = sorted(abs(r["errors"]["heading_deg"]) for r in results["images"])
    assert s["errors"]["heading_deg"]["median_abs"] == pytest.approx(errs[2])
    assert s["errors"]["heading_deg"]["max_abs"] == pytest.approx(errs[-1])
    on_disk = json.loads((out / "results.json").read_text(encoding="utf-8"))
    assert on_disk["summary"] == json.loads(json.dumps(s))
    report = (out / "report.md").read_text(encoding="utf-8")
    assert "Table 5.3" in report and "| heading (deg) | 5 |" in report
    for r in results["images"]:
        assert r["image"] in report
    page = (out / "index.html").read_text(encoding="utf-8")
    assert page.count("<figure") == 5 and 'src="thumbs/' in page


def test_one_worker_and_two_give_the_same_results(dataset, evaluated, tmp_path):
    _, results = evaluated
    again = evaluate_positioning(dataset, tmp_path, workers=1)

    def strip(rs):
        return [{k: v for k, v in r.items() if k != "time_ms"} for r in rs["images"]]

    assert strip(again) == strip(results)


def test_annotation_draws_on_a_copy(dataset):
    image = cv2.imread(str(dataset / labels(dataset)[0]["image"]))
    view = corridor_view(image)
    drawn = annotate(image, view)
    assert drawn.shape == image.shape and not np.array_equal(drawn, image)
    assert np.array_equal(image, cv2.imread(str(dataset / labels(dataset)[0]["image"])))
    assert (drawn[:44] == 0).mean() > 0.5  # the verdict's black band


def test_the_cli_prints_a_summary_and_json(dataset, tmp_path, capsys):
    assert (
        main(["eval", "positioning", str(dataset), "--out", str(tmp_path / "a"), "--workers", "1"])
        == 0
    )
    text = capsys.readouterr().out
    assert "5 images; verdict right in" in text and "report:" in text
    assert (
        main(
            [
                "eval",
                "positioning",
                str(dataset),
                "--out",
                str(tmp_path / "b"),
                "--json",
                "--workers",
                "2",
                "--tolerance-deg",
                "20",
            ]
        )
        == 0
    )
    summary = json.loads(capsys.readouterr().out)
    assert summary["images"] == 5 and summary["tolerances"]["heading_deg"] == 20.0
    # with 20-degree tolerances every view of the data set is well positioned, truth too
    assert summary["verdicts"] == {"well positioned": 5} and summary["verdict_accuracy"] == 1.0


def test_unlabelled_folders_are_evaluated_without_scores(dataset, tmp_path):
    names = copy_images(dataset, tmp_path / "photos", 2)
    results = evaluate_positioning(tmp_path / "photos", tmp_path / "out", workers=1)
    assert [r["image"] for r in results["images"]] == sorted(names)
    assert all(r["verdict_truth"] is None and r["errors"] == {} for r in results["images"])
    assert results["summary"]["verdict_accuracy"] is None
    assert results["summary"]["errors"]["heading_deg"] is None
    assert "not scored" in (tmp_path / "out" / "report.md").read_text(encoding="utf-8")


def test_partial_labels(dataset, tmp_path):
    folder = tmp_path / "partial"
    a, b = copy_images(dataset, folder, 2)
    write_labels(
        folder,
        json.dumps({"image": a, "heading_deg": 1.0}),
        json.dumps({"image": b, "verdict": "down-tilted", "offset_m": None}),
    )
    results = evaluate_positioning(folder, tmp_path / "out", workers=1)
    first, second = results["images"]
    assert set(first["errors"]) == {"heading_deg"} and first["verdict_truth"] is None
    assert second["verdict_truth"] == "down-tilted" and second["errors"] == {}


def test_true_verdict_rules():
    assert true_verdict({"verdict": "left-tilted"}) is Verdict.LEFT_TILTED
    assert true_verdict({"heading_deg": 0.0, "roll_deg": 0.0, "pitch_deg": 3.0}) is (
        Verdict.DOWN_TILTED
    )
    assert true_verdict({"heading_deg": 5.0, "roll_deg": 0.0}) is None  # pitch unknown
    loose = Tolerances(10.0, 10.0, 10.0)
    assert true_verdict({"heading_deg": 5.0, "roll_deg": 0, "pitch_deg": 0}, loose) is (
        Verdict.WELL_POSITIONED
    )


def test_grey_and_bgra_images_are_read_as_bgr(dataset, tmp_path):
    src = cv2.imread(str(dataset / labels(dataset)[0]["image"]))
    cv2.imwrite(str(tmp_path / "grey.png"), cv2.cvtColor(src, cv2.COLOR_BGR2GRAY))
    cv2.imwrite(str(tmp_path / "bgra.png"), cv2.cvtColor(src, cv2.COLOR_BGR2BGRA))
    assert read_image(tmp_path / "grey.png").shape == (480, 640, 3)
    assert np.array_equal(read_image(tmp_path / "bgra.png"), src)


# --- bad input: one test per branch ----------------------------------------------------------


def test_a_missing_folder(tmp_path):
    with pytest.raises(DatasetError, match="no such folder"):
        evaluate_positioning(tmp_path / "nope", tmp_path / "out")


def test_an_empty_folder(tmp_path):
    (tmp_path / "empty").mkdir()
    (tmp_path / "empty" / "notes.txt").write_text("no images here")
    with pytest.raises(DatasetError, match="no images"):
        evaluate_positioning(tmp_path / "empty", tmp_path / "out")


def test_an_empty_labels_file(dataset, tmp_path):
    copy_images(dataset, tmp_path / "d", 1)
    write_labels(tmp_path / "d", "", "  ")
    with pytest.raises(DatasetError, match="no images are listed"):
        evaluate_positioning(tmp_path / "d", tmp_path / "out")


@pytest.mark.parametrize(
    ("line", "match"),
    [
        ("{not json", "not JSON"),
        ("[1, 2]", "JSON object"),
        ('{"heading_deg": 1}', '"image"'),
        ('{"image": ""}', '"image"'),
        ('{"image": "missing.png"}', "not in"),
        ('{"image": "IMG", "heading_deg": "left"}', "heading_deg = 'left'"),
        ('{"image": "IMG", "roll_deg": true}', "roll_deg = True"),
        ('{"image": "IMG", "offset_m": NaN}', "finite"),
        ('{"image": "IMG", "verdict": "tilted"}', "verdict = 'tilted'; use one of"),
    ],
)
def test_malformed_labels(dataset, tmp_path, line, match):
    folder = tmp_path / "d"
    (name,) = copy_images(dataset, folder, 1)
    write_labels(folder, line.replace("IMG", name))
    with pytest.raises(DatasetError, match=match) as err:
        evaluate_positioning(folder, tmp_path / "out")
    assert "labels.jsonl:1" in str(err.value)


def test_an_image_labelled_twice(dataset, tmp_path):
    folder = tmp_path / "d"
    (name,) = copy_images(dataset, folder, 1)
    write_labels(folder, json.dumps({"image": name}), json.dumps({"image": name}))
    with pytest.raises(DatasetError, match="already labelled on line 1"):
        evaluate_positioning(folder, tmp_path / "out")


def test_an_unreadable_image(tmp_path):
    (tmp_path / "d").mkdir()
    (tmp_path / "d" / "broken.png").write_bytes(b"\x89PNG not really")
    with pytest.raises(ImageFileError, match=r"broken\.png: not a readable image"):
        evaluate_positioning(tmp_path / "d", tmp_path / "out", workers=1)


def test_a_16_bit_image(tmp_path):
    (tmp_path / "d").mkdir()
    cv2.imwrite(str(tmp_path / "d" / "deep.png"), np.zeros((480, 640), np.uint16))
    with pytest.raises(ImageFileError, match="16-bit image; convert it to 8-bit"):
        evaluate_positioning(tmp_path / "d", tmp_path / "out", workers=1)


def test_an_image_of_another_size(tmp_path):
    (tmp_path / "d").mkdir()
    cv2.imwrite(str(tmp_path / "d" / "small.png"), np.zeros((240, 320, 3), np.uint8))
    with pytest.raises(ImageError, match="320 x 240 px, but the camera model is 640 x 480"):
        evaluate_positioning(tmp_path / "d", tmp_path / "out", workers=2)


def test_an_output_folder_that_cannot_be_made(dataset, tmp_path):
    (tmp_path / "file").write_text("in the way")
    with pytest.raises(DatasetWriteError, match="cannot create the folder"):
        evaluate_positioning(dataset, tmp_path / "file" / "out")


def test_workers_must_be_positive():
    with pytest.raises(DatasetError, match="workers = 0"):
        run_all(abs, [1, 2], workers=0)


def test_a_field_kind_is_checked():
    with pytest.raises(DatasetError, match="should be a string"):
        Field("text", "text").check(3, "here")
    assert Field("n", "number").check(3, "here") == 3.0 and Field("b", "bool").check(True, "x")


def test_read_dataset_ignores_fields_it_was_not_asked_for(dataset):
    items = read_dataset(dataset, [Field("heading_deg", "number")])
    assert len(items) == 5 and set(items[0].labels) == {"heading_deg"}


def test_cli_errors_are_one_line(tmp_path, capsys):
    assert main(["eval", "positioning", str(tmp_path / "nope"), "--out", str(tmp_path)]) == 1
    err = capsys.readouterr().err
    assert err.startswith("error: ") and "no such folder" in err and err.count("\n") == 1


def test_cli_rejects_bad_flags(tmp_path, capsys):
    for flags in (["--workers", "0"], ["--tolerance-deg", "-1"], ["--camera-height-m", "x"]):
        with pytest.raises(SystemExit) as exit_:
            main(["eval", "positioning", str(tmp_path), "--out", str(tmp_path), *flags])
        assert exit_.value.code == 2
    assert "use at least 1 worker" in capsys.readouterr().err


def test_cli_reports_a_missing_camera_file(dataset, tmp_path, capsys):
    code = main(
        [
            "eval",
            "positioning",
            str(dataset),
            "--out",
            str(tmp_path),
            "--camera",
            str(tmp_path / "camera.json"),
        ]
    )
    assert code == 1 and "cannot read the camera file" in capsys.readouterr().err


def test_cli_takes_a_camera_file_and_a_map(dataset, tmp_path, capsys):
    from importlib import resources

    from vision.camera import THESIS_CAMERA

    THESIS_CAMERA.save_json(tmp_path / "camera.json")
    world = resources.files("navigation").joinpath("data/corridor.toml")
    code = main(
        [
            "eval",
            "positioning",
            str(dataset),
            "--out",
            str(tmp_path / "o"),
            "--json",
            "--workers",
            "1",
            "--camera",
            str(tmp_path / "camera.json"),
            "--map",
            str(world),
            "--camera-height-m",
            "1.2",
        ]
    )
    assert code == 0 and json.loads(capsys.readouterr().out)["images"] == 5
