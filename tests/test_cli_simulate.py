"""`mailbot simulate`: a delivery from the command line, its run folder, and bad input."""

import json

import pytest

from navigation.cli.main import main
from navigation.cli.simulate import find_person
from navigation.errors import UsageError
from navigation.record import read_recording
from navigation.world import default_world


def test_a_delivery_writes_its_run_folder_and_prints_json(tmp_path, capsys):
    out = tmp_path / "run"
    code = main(
        ["simulate", "--to", "dr. alvaro munoz", "--seed", "3", "--out", str(out), "--json"]
    )
    summary = json.loads(capsys.readouterr().out)
    assert code == 0
    assert summary["recipient"] == "Álvaro Muñoz" and summary["door_id"] == "L2"
    assert summary["success"] is True
    assert summary["transitions"][0]["source"] == "IDLE"
    for name in ("summary.json", "trajectory.png", "timeline.png"):
        assert (out / name).stat().st_size > 1000
    assert list((out / "keyframes").glob("*_plate.png"))
    recorded = read_recording(out / "run.mcap")
    assert recorded.complete and len(recorded.frames) >= 5
    reads = [e.data for e in recorded.events if e.kind == "read"]
    assert reads and reads[-1]["door"] == "L2"
    assert len(recorded.poses["/truth"]) == len(summary["track"])
    assert not list(tmp_path.glob("*.run.mcap"))  # moved in, nothing left beside


def test_names_are_found_whatever_the_accents_case_and_title():
    w = default_world()
    assert find_person(w, "MARIA NUNEZ") == "María Núñez"
    assert find_person(w, "Ing. María Núñez") == "María Núñez"
    with pytest.raises(UsageError, match=r"nobody of that name.*María Núñez"):
        find_person(w, "Nobody Here")


def test_an_unknown_recipient_is_an_error_line(capsys, tmp_path):
    assert main(["simulate", "--to", "Nobody Here", "--out", str(tmp_path)]) == 1
    err = capsys.readouterr().err
    assert err.startswith("error: --to 'Nobody Here': nobody of that name")
    assert "Traceback" not in err


def test_to_and_trials_together_are_an_error(capsys, tmp_path):
    assert main(["simulate", "--to", "María Núñez", "--trials", "2", "--out", str(tmp_path)]) == 1
    assert "--to and --trials" in capsys.readouterr().err


@pytest.mark.parametrize(
    ("argv", "words"),
    [
        (["--trials", "0"], "give at least 1"),
        (["--trials", "x"], "not a whole number"),
        (["--seed", "-1"], "non-negative seed"),
        (["--seed", "1.5"], "not a whole number"),
    ],
)
def test_bad_counts_and_seeds_are_usage_errors(argv, words, capsys):
    with pytest.raises(SystemExit) as exc:
        main(["simulate", *argv])
    assert exc.value.code == 2
    assert words in capsys.readouterr().err


def test_help_names_every_option(capsys):
    with pytest.raises(SystemExit):
        main(["simulate", "--help"])
    text = capsys.readouterr().out
    for option in ("--to", "--map", "--seed", "--trials", "--realtime", "--out", "--json"):
        assert option in text


def test_the_docs_picture_of_the_mission_is_the_table(capsys):
    from pathlib import Path

    from navigation.cli.simulate import mission_doc
    from navigation.mission.fsm import mermaid

    docs = Path(__file__).resolve().parents[1] / "docs" / "mission.md"
    assert docs.read_text() == mission_doc()  # regenerate: mailbot mission diagram --out ...
    assert main(["mission", "diagram"]) == 0
    assert capsys.readouterr().out == mission_doc()
    assert mermaid() in mission_doc()
