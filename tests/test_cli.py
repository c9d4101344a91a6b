"""End-to-end tests of the `mailbot` command: texture report, train, classify, sim, errors.

The command runs in-process through navigation.cli.main (the console script calls the same
function); one test runs the installed console script itself.
"""

import json
import shutil
import subprocess
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest

from navigation.cli.main import build_parser, main


def run(capsys, *argv: str) -> tuple[int, str, str]:
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def classes(root: Path, flag: str = "--class") -> list[str]:
    return [flag, f"floor={root / 'floor'}", flag, f"ceiling={root / 'ceiling'}"]


def test_console_script_help():
    exe = shutil.which("mailbot", path=str(Path(sys.executable).parent))
    assert exe, "the mailbot console script is not installed in this environment"
    done = subprocess.run([exe, "--help"], capture_output=True, text=True, timeout=60)
    assert done.returncode == 0
    assert "texture" in done.stdout and "sim" in done.stdout


def _all_commands(parser, prefix=()):
    for action in parser._actions:
        if action.__class__.__name__ == "_SubParsersAction":
            for name, sub in action.choices.items():
                yield (*prefix, name)
                yield from _all_commands(sub, (*prefix, name))


@pytest.mark.parametrize("command", list(_all_commands(build_parser())), ids=" ".join)
def test_every_subcommand_has_help(capsys, command):
    with pytest.raises(SystemExit) as stop:
        main([*command, "--help"])
    assert stop.value.code == 0
    assert "usage: mailbot" in capsys.readouterr().out


def test_report_writes_everything(capsys, tmp_path, texture_train, texture_test):
    out = tmp_path / "rep"
    code, stdout, err = run(
        capsys,
        "texture",
        "report",
        *classes(texture_train),
        *classes(texture_test, "--test"),
        "--out",
        str(out),
        "--folds",
        "4",
        "--json",
    )
    assert code == 0, err
    summary = json.loads(stdout)
    assert summary["classes"] == ["floor", "ceiling"]
    for name in (
        "report.md",
        "report.json",
        "bd_1d.csv",
        "bd_2d.csv",
        "loo.csv",
        "sfs.csv",
        "cv_folds.csv",
        "samples.csv",
        "bd_1d.png",
        "bd_2d.png",
        "density_best_1d.png",
        "scatter_best_2d.png",
        "blocks_floor.png",
        "blocks_ceiling.png",
        "preprocessing_floor.png",
        "preprocessing_ceiling.png",
    ):
        assert (out / name).stat().st_size > 0, name
    for png in out.glob("*.png"):
        assert cv2.imread(str(png)) is not None, png
    rep = json.loads((out / "report.json").read_text())
    # 2 images per class of 640 x 480 px in 32 px blocks: 4 x 300 samples.
    assert rep["n_samples"] == 1200
    assert rep["class_counts"] == {"floor": 600, "ceiling": 600}
    assert len(rep["features"]) == 20
    assert len(rep["bd_1d"]) == 20 and len(rep["bd_2d"]) == 190
    for key, value in (("bd_1d", "bd"), ("bd_2d", "bd")):
        values = [r[value] for r in rep[key]]
        assert values == sorted(values, reverse=True)
    errors = [r["error"] for r in rep["loo"]]
    assert errors == sorted(errors)
    assert {len(r["features"]) for r in rep["bd_2d"]} == {2}
    assert rep["test"]["n_samples"] == 600
    assert 0 <= rep["cv"]["all features"]["error"] <= 0.2
    md = (out / "report.md").read_text()
    assert "Leave-one-out" in md and "![bd_1d](bd_1d.png)" in md


def test_train_then_classify(capsys, tmp_path, texture_train, texture_test):
    model = tmp_path / "m.npz"
    code, out, err = run(
        capsys,
        "texture",
        "train",
        *classes(texture_train),
        "--model",
        str(model),
        "--select",
        "3",
        "--json",
    )
    assert code == 0, err
    assert len(json.loads(out)["features"]) == 3
    for name in ("floor", "ceiling"):
        image = texture_test / name / f"{name}_0000.png"
        png = tmp_path / f"{name}.png"
        code, out, err = run(
            capsys,
            "texture",
            "classify",
            str(image),
            "--model",
            str(model),
            "--out",
            str(png),
            "--json",
        )
        assert code == 0, err
        result = json.loads(out)
        assert result["majority"] == name
        assert result["shares"][name] > 0.8
        assert abs(sum(result["shares"].values()) - 1) < 1e-12
        assert result["blocks"] == [15, 20]
        assert cv2.imread(str(png)) is not None


def test_sim_dataset_command(capsys, tmp_path):
    code, out, err = run(
        capsys,
        "sim",
        "dataset",
        "--kind",
        "texture",
        "--frames",
        "1",
        "--seed",
        "3",
        "--out",
        str(tmp_path),
        "--json",
    )
    assert code == 0, err
    assert json.loads(out)["images"] == {"floor": 1, "ceiling": 1}
    assert (tmp_path / "labels.jsonl").exists()


def test_config_command_prints_defaults(capsys):
    code, out, _ = run(capsys, "config")
    assert code == 0 and "[texture]" in out and "block_px = 32" in out


# --- bad input: one clear line on stderr, exit code 1, no traceback --------------------------


def assert_error(capsys, argv, *fragments):
    code, _, err = run(capsys, *argv)
    assert code == 1
    assert err.startswith("error: "), err
    assert "Traceback" not in err
    for fragment in fragments:
        assert fragment in err, (fragment, err)


def folder_with(tmp_path: Path, name: str, images: dict[str, np.ndarray]) -> Path:
    folder = tmp_path / name
    folder.mkdir()
    for file, image in images.items():
        cv2.imwrite(str(folder / file), image)
    return folder


def noise(shape, seed=0, dtype=np.uint8):
    return np.random.default_rng(seed).integers(0, 200, shape).astype(dtype)


def test_error_unreadable_file(capsys, tmp_path, texture_train):
    bad = tmp_path / "floor"
    bad.mkdir()
    (bad / "broken.png").write_bytes(b"this is not a png")
    assert_error(
        capsys,
        [
            "texture",
            "report",
            "--class",
            f"floor={bad}",
            "--class",
            f"ceiling={texture_train / 'ceiling'}",
            "--out",
            str(tmp_path / "o"),
        ],
        "broken.png",
        "not a readable image",
    )


def test_error_empty_folder(capsys, tmp_path, texture_train):
    empty = tmp_path / "empty"
    empty.mkdir()
    assert_error(
        capsys,
        [
            "texture",
            "report",
            "--class",
            f"floor={empty}",
            "--class",
            f"ceiling={texture_train / 'ceiling'}",
            "--out",
            str(tmp_path / "o"),
        ],
        "empty",
        "no images",
    )


def test_error_one_class_only(capsys, tmp_path, texture_train):
    assert_error(
        capsys,
        [
            "texture",
            "report",
            "--class",
            f"floor={texture_train / 'floor'}",
            "--out",
            str(tmp_path / "o"),
        ],
        "at least 2",
        "--class NAME=DIR",
    )


def test_error_class_with_fewer_than_two_blocks(capsys, tmp_path):
    one = folder_with(tmp_path, "one", {"a.png": noise((32, 32))})
    two = folder_with(tmp_path, "two", {"b.png": noise((64, 64), 1)})
    assert_error(
        capsys,
        [
            "texture",
            "report",
            "--class",
            f"one={one}",
            "--class",
            f"two={two}",
            "--out",
            str(tmp_path / "o"),
        ],
        "'one' has 1 block",
        "at least 2",
    )


def test_error_sixteen_bit_image(capsys, tmp_path, texture_train):
    deep = folder_with(tmp_path, "deep", {"d.png": noise((64, 64), dtype=np.uint16) * 300})
    assert_error(
        capsys,
        [
            "texture",
            "report",
            "--class",
            f"deep={deep}",
            "--class",
            f"ceiling={texture_train / 'ceiling'}",
            "--out",
            str(tmp_path / "o"),
        ],
        "d.png",
        "16-bit",
        "convert it to 8-bit",
    )


def test_colour_image_is_converted_to_grey(capsys, tmp_path):
    a = folder_with(tmp_path, "a", {"a.png": noise((64, 96, 3))})
    b = folder_with(tmp_path, "b", {"b.png": np.full((64, 96, 3), 90, np.uint8)})
    code, _, err = run(
        capsys,
        "texture",
        "report",
        "--class",
        f"a={a}",
        "--class",
        f"b={b}",
        "--out",
        str(tmp_path / "o"),
        "--folds",
        "2",
    )
    assert code == 0, err


def test_error_block_larger_than_image(capsys, tmp_path, texture_train):
    assert_error(
        capsys,
        [
            "texture",
            "report",
            *classes(texture_train),
            "--block",
            "1000",
            "--out",
            str(tmp_path / "o"),
        ],
        "block size 1000 px is larger",
    )


def test_error_unknown_feature(capsys, tmp_path, texture_train):
    assert_error(
        capsys,
        [
            "texture",
            "report",
            *classes(texture_train),
            "--features",
            "cor_0,cor_30",
            "--out",
            str(tmp_path / "o"),
        ],
        "unknown feature 'cor_30'",
    )


def test_error_class_flag_without_folder(capsys, tmp_path):
    assert_error(
        capsys,
        ["texture", "report", "--class", "floor", "--class", "b=x", "--out", str(tmp_path / "o")],
        "--class 'floor'",
        "NAME=DIR",
    )


def test_error_class_given_twice(capsys, tmp_path, texture_train):
    f = str(texture_train / "floor")
    assert_error(
        capsys,
        [
            "texture",
            "report",
            "--class",
            f"floor={f}",
            "--class",
            f"floor={f}",
            "--out",
            str(tmp_path / "o"),
        ],
        "given twice",
    )


def test_error_missing_model(capsys, tmp_path, texture_test):
    assert_error(
        capsys,
        [
            "texture",
            "classify",
            str(texture_test / "floor" / "floor_0000.png"),
            "--model",
            str(tmp_path / "none.npz"),
        ],
        "none.npz",
        "no such model",
    )


def test_error_missing_image(capsys, tmp_path, texture_train):
    model = tmp_path / "m.npz"
    assert run(capsys, "texture", "train", *classes(texture_train), "--model", str(model))[0] == 0
    assert_error(
        capsys,
        ["texture", "classify", str(tmp_path / "gone.png"), "--model", str(model)],
        "gone.png",
        "no such file",
    )


def test_error_bad_select(capsys, tmp_path, texture_train):
    assert_error(
        capsys,
        [
            "texture",
            "train",
            *classes(texture_train),
            "--model",
            str(tmp_path / "m.npz"),
            "--select",
            "0",
        ],
        "select = 0: choose 1 to 20",
    )


def test_error_bad_config_key(capsys, tmp_path):
    cfg = tmp_path / "m.toml"
    cfg.write_text("[texture]\nblok = 3\n")
    assert_error(capsys, ["--config", str(cfg), "config"], "m.toml", "unknown key 'blok'")


def test_error_unwritable_dataset_folder(capsys, tmp_path):
    (tmp_path / "file").write_text("in the way")
    out = str(tmp_path / "file" / "out")
    assert_error(
        capsys,
        ["sim", "dataset", "--kind", "texture", "--frames", "1", "--out", out],
        "cannot create the folder",
    )


def test_debug_shows_the_traceback(tmp_path):
    (tmp_path / "file").write_text("in the way")
    with pytest.raises(Exception, match="cannot create the folder"):
        main(
            [
                "--debug",
                "sim",
                "dataset",
                "--kind",
                "texture",
                "--frames",
                "1",
                "--out",
                str(tmp_path / "file" / "out"),
            ]
        )


def test_usage_error_exits_2(capsys):
    with pytest.raises(SystemExit) as stop:
        main(["texture", "report"])
    assert stop.value.code == 2
    assert "--class" in capsys.readouterr().err


def test_error_class_name_that_cannot_name_a_file(capsys, tmp_path, texture_train):
    assert_error(
        capsys,
        [
            "texture",
            "report",
            "--class",
            f"floor/x={texture_train / 'floor'}",
            "--class",
            f"ceiling={texture_train / 'ceiling'}",
            "--out",
            str(tmp_path / "o"),
        ],
        "floor/x",
        "a class name is letters",
    )


def test_error_model_folder_missing_is_found_before_training(capsys, tmp_path, texture_train):
    assert_error(
        capsys,
        ["texture", "train", *classes(texture_train), "--model", str(tmp_path / "no" / "m.npz")],
        "the folder",
        "does not exist",
    )


def test_classify_writes_its_map_beside_the_caller(capsys, tmp_path, texture_train, monkeypatch):
    model = tmp_path / "m.npz"
    assert run(capsys, "texture", "train", *classes(texture_train), "--model", str(model))[0] == 0
    work = tmp_path / "work"
    work.mkdir()
    monkeypatch.chdir(work)
    image = texture_train / "floor" / "floor_0000.png"
    code, _, err = run(capsys, "texture", "classify", str(image), "--model", str(model))
    assert code == 0, err
    assert (work / "floor_0000_classes.png").exists()
    assert not (texture_train / "floor" / "floor_0000_classes.png").exists()


def test_report_says_whether_folds_kept_photographs_whole(capsys, tmp_path, texture_train):
    out = tmp_path / "rep"
    code, _, err = run(capsys, "texture", "report", *classes(texture_train), "--out", str(out))
    assert code == 0, err
    rep = json.loads((out / "report.json").read_text())
    # two photographs per class: two folds, each keeping photographs whole
    assert {cv["folds"] for cv in rep["cv"].values()} == {2}
    assert all(cv["grouped_by_image"] and len(cv["image_ci"]) == 2 for cv in rep["cv"].values())
    assert "keep every photograph whole" in (out / "report.md").read_text()


def test_report_warns_when_a_class_has_one_photograph(capsys, tmp_path, texture_train):
    one = tmp_path / "one"
    one.mkdir()
    (one / "a.png").write_bytes((texture_train / "floor" / "floor_0000.png").read_bytes())
    out = tmp_path / "rep"
    code, _, err = run(
        capsys,
        "texture",
        "report",
        "--class",
        f"floor={one}",
        "--class",
        f"ceiling={texture_train / 'ceiling'}",
        "--out",
        str(out),
    )
    assert code == 0, err
    md = (out / "report.md").read_text()
    assert "A class has a single photograph" in md
    assert not json.loads((out / "report.json").read_text())["cv"]["all features"][
        "grouped_by_image"
    ]
