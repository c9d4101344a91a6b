"""Tests of `mailbot eval doorplates` on a small simulated set with exact labels."""

import json

import pytest

from navigation.eval.doorplates import cer, evaluate_doorplates
from navigation.sim.datasets.corridor import write_render_dataset
from navigation.world import default_world


def test_character_error_rate_by_hand():
    assert cer("DR. ALVARO", "DR. ÁLVARO") == pytest.approx(1 / 10)
    assert cer("", "ABC") == 1.0 and cer("ABC", "ABC") == 0.0


@pytest.fixture(scope="module")
def results(tmp_path_factory):
    data = tmp_path_factory.mktemp("plates")
    write_render_dataset("doorplates", data, 12, 3)
    out = tmp_path_factory.mktemp("eval")
    return (
        data,
        out,
        evaluate_doorplates(data, out, default_world(), engines=("template",), workers=2),
    )


def test_summary_against_the_labels(results):
    data, out, r = results
    labels = [
        json.loads(line)
        for line in (data / "labels.jsonl").read_text(encoding="utf-8").splitlines()
    ]
    s = r["summary"]
    assert s["views"] == 13 == len(labels)  # 12 with a plate, 1 without
    assert s["plates_to_find"] == sum(1 for x in labels if "corners" in x and not x["glare"])
    assert s["recall"] >= 0.9 and s["median_corner_error_px"] < 2
    for record in r["images"]:
        if record.get("corner_error_px") is not None:
            assert record["corner_error_px"] >= 0
    assert (out / "report.md").read_text(encoding="utf-8").startswith("# Doorplate evaluation")
    assert "<table" in (out / "index.html").read_text(encoding="utf-8")
    saved = json.loads((out / "results.json").read_text(encoding="utf-8"))
    assert set(saved) == {"images", "summary"} and len(saved["images"]) == 13
    for record in saved["images"]:
        assert (out / record["annotated"]).exists()


def test_the_view_without_a_plate_is_no_false_detection(results):
    _, _, r = results
    none = [x for x in r["images"] if x["image"].startswith("doorplates_none_")]
    assert len(none) == 1 and none[0]["corners"] is None and none[0]["text"] is None
    assert r["summary"]["precision"] == 1.0


def test_malformed_corners_are_refused(tmp_path):
    import cv2
    import numpy as np

    cv2.imwrite(str(tmp_path / "a.png"), np.zeros((480, 640, 3), np.uint8))
    (tmp_path / "labels.jsonl").write_text('{"image": "a.png", "corners": [[1, 2], [3]]}\n')
    from navigation.errors import DatasetError

    with pytest.raises(DatasetError, match=r"a\.png: corners = "):
        evaluate_doorplates(
            tmp_path, tmp_path / "o", default_world(), engines=("template",), workers=1
        )


def test_the_report_is_utf8_with_the_names_as_they_are(results):
    _, out, _ = results
    text = (out / "results.json").read_bytes().decode("utf-8")
    assert "\\u00" not in text and any(c in text for c in "ÁÍÑÚ")


def test_a_picture_that_cannot_be_written_is_an_error_not_a_gap(tmp_path, monkeypatch):
    import cv2

    from navigation.errors import DatasetWriteError

    data = tmp_path / "plates"
    write_render_dataset("doorplates", data, 1, 3)
    monkeypatch.setattr(cv2, "imencode", lambda *a, **k: (False, None))
    with pytest.raises(DatasetWriteError, match=r"doorplates_0000\.\w+: OpenCV could not encode"):
        evaluate_doorplates(data, tmp_path / "o", default_world(), engines=("template",), workers=1)
