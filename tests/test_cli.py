"""End-to-end tests of the `mailbot` command: texture report, train, classify, sim, errors;
its start-up (which modules it imports before a handler runs), the shared argument types and
output.

The command runs in-process through navigation.cli.main (the console script calls the same
function); one test runs the installed console script itself, and the start-up tests run in a
fresh interpreter each (this one has imported everything already). The seconds are measured by
bench/cli_startup.py.
"""

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest

from navigation.cli import _common
from navigation.cli.main import build_parser, main

ROOT = Path(__file__).resolve().parents[1]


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


# --- start-up: the library is imported by the handler that needs it, not by the parser -------

# what the command must not import before a handler runs (NumPy and OpenCV alone take ~0.3 s)
HEAVY = ("cv2", "scipy", "sklearn", "matplotlib", "numpy", "skimage", "serial", "tqdm")
# the parser's imports are stdlib, navigation.cli.*, navigation.errors and the package face
LIGHT_NAVIGATION = {"navigation", "navigation._lazy", "navigation.errors"}


PROBE = """
import json, sys
heavy = sorted(m for m in HEAVY if m in sys.modules)
ours = sorted(
    m for m in sys.modules
    if m.split(".")[0] in ("navigation", "vision", "texture", "mbase_driver")
    and not m.startswith("navigation.cli")
)
print(json.dumps({"heavy": heavy, "ours": ours}))
"""


def imported_by(code: str) -> dict:
    """Run ``code`` in a fresh interpreter (this checkout first on the path); the heavy modules
    and the project's modules outside navigation.cli that it leaves in sys.modules."""
    env = {
        **os.environ,
        "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")]),
    }
    probe = f"{code}\nHEAVY = {HEAVY!r}\n{PROBE}"
    done = subprocess.run(
        [sys.executable, "-c", probe], capture_output=True, text=True, timeout=60, env=env
    )
    assert done.returncode == 0, done.stderr
    return json.loads(done.stdout.splitlines()[-1])


def test_building_the_parser_imports_no_library():
    found = imported_by("from navigation.cli.main import build_parser\nbuild_parser()")
    assert found["heavy"] == []
    assert set(found["ours"]) <= LIGHT_NAVIGATION, found["ours"]


@pytest.mark.parametrize(
    "command",
    [(), ("base",), ("eval", "positioning"), ("texture", "report"), ("simulate",), ("calibrate",)],
    ids=lambda c: " ".join(c) or "mailbot",
)
def test_help_imports_no_library_nor_the_configuration(command):
    found = imported_by(
        "import contextlib, io\n"
        "from navigation.cli.main import main\n"
        "with contextlib.redirect_stdout(io.StringIO()), contextlib.suppress(SystemExit):\n"
        f"    main({[*command, '--help']!r})"
    )
    assert found["heavy"] == []
    assert "navigation.config" not in found["ours"]


def test_the_mission_diagram_imports_no_image_library():
    found = imported_by(
        "import contextlib, io\n"
        "from navigation.cli.main import main\n"
        "with contextlib.redirect_stdout(io.StringIO()):\n"
        "    assert main(['mission', 'diagram']) == 0"
    )
    assert not set(found["heavy"]) & {"cv2", "scipy", "sklearn", "matplotlib", "skimage"}


def test_the_handled_errors_are_those_of_the_packages_imported(monkeypatch):
    from mbase_driver.errors import MBaseError
    from navigation.errors import NavigationError
    from texture.errors import TextureError
    from vision.errors import VisionError

    cli = sys.modules["navigation.cli.main"]
    assert set(cli._handled()) == {
        TextureError,
        VisionError,
        MBaseError,
        NavigationError,
        OSError,
        ValueError,
    }
    # a package not imported yet cannot have raised its error: it is not looked up (importing
    # it would import the package)
    monkeypatch.delitem(sys.modules, "vision.errors")
    assert VisionError not in cli._handled() and TextureError in cli._handled()


def test_a_package_error_is_one_line_and_exit_code_1(capsys, monkeypatch):
    from vision.errors import ImageError

    def fail(args):
        raise ImageError("bad image; use another")

    monkeypatch.setattr(sys.modules["navigation.cli.main"], "_config_show", fail)
    assert main(["config"]) == 1
    assert capsys.readouterr().err == "error: bad image; use another\n"


def test_interrupted_is_exit_code_130(capsys, monkeypatch):
    def interrupt(args):
        raise KeyboardInterrupt

    monkeypatch.setattr(sys.modules["navigation.cli.main"], "_config_show", interrupt)
    assert main(["config"]) == 130
    assert capsys.readouterr().err == "error: interrupted\n"


def test_a_bug_is_not_hidden_behind_an_error_line(monkeypatch):
    def bug(args):
        raise RuntimeError("a bug")

    monkeypatch.setattr(sys.modules["navigation.cli.main"], "_config_show", bug)
    with pytest.raises(RuntimeError, match="a bug"):
        main(["config"])


# --- the shared argument types, through the parser: usage error, exit code 2 ----------------


@pytest.mark.parametrize(
    ("argv", "words"),
    [
        # whole(least, words) via WORKERS: not a number, below its least
        (
            ["eval", "doorplates", "d", "--out", "o", "--workers", "two"],
            "'two' is not a whole number",
        ),
        (["eval", "doorplates", "d", "--out", "o", "--workers", "0"], "0: use at least 1 worker"),
        (
            ["eval", "positioning", "d", "--out", "o", "--workers", "-1"],
            "-1: use at least 1 worker",
        ),
        (["simulate", "--trials", "2", "--workers", "0"], "0: use at least 1 worker"),
        (["simulate", "--trials", "0"], "0: give at least 1 trial"),
        # SEED
        (["simulate", "--seed", "-1"], "-1: give a non-negative seed"),
        (["simulate", "--seed", "1.5"], "'1.5' is not a whole number"),
        # positive: not a number, zero, negative, infinite, NaN
        (
            ["eval", "positioning", "d", "--out", "o", "--camera-height-m", "tall"],
            "'tall' is not a number",
        ),
        (
            ["eval", "positioning", "d", "--out", "o", "--camera-height-m", "0"],
            "0: use a positive number",
        ),
        (
            ["eval", "positioning", "d", "--out", "o", "--tolerance-deg", "-2"],
            "-2: use a positive number",
        ),
        (
            ["eval", "positioning", "d", "--out", "o", "--tolerance-deg", "inf"],
            "inf: use a positive number",
        ),
        (
            [
                "measure",
                "i.png",
                "--camera",
                "c.json",
                "--distance-m",
                "nan",
                "--points",
                "1,2",
                "3,4",
            ],
            "nan: use a positive number",
        ),
        (["calibrate", "a.png", "--out", "o", "--square-mm", "0"], "0: use a positive number"),
        # physical ranges: finite numbers that no room, board or robot has
        (
            [
                "measure",
                "i.png",
                "--camera",
                "c.json",
                "--distance-m",
                "1e308",
                "--points",
                "1,2",
                "3,4",
            ],
            "argument --distance-m: 1e308: use a positive number up to 100 m",
        ),
        (
            ["eval", "positioning", "d", "--out", "o", "--camera-height-m", "1e308"],
            "argument --camera-height-m: 1e308: use a positive number up to 5 m",
        ),
        (
            ["eval", "positioning", "d", "--out", "o", "--tolerance-deg", "91"],
            "argument --tolerance-deg: 91: use a positive number up to 90 degrees",
        ),
        (
            ["sim", "dataset", "--kind", "chessboard", "--out", "o", "--square-mm", "1e4"],
            "argument --square-mm: 1e4: use a positive number up to 1000 mm",
        ),
        (
            ["sim", "dataset", "--kind", "corridor", "--out", "o", "--frames", "1000000000"],
            "argument --frames: 1000000000: use at most 1,000,000",
        ),
        (["simulate", "--trials", "1000001"], "argument --trials: 1000001: use at most 1,000,000"),
        (["simulate", "--trials", "many"], "'many' is not a whole number; give at least 1 trial"),
        (
            ["texture", "report", "--class", "a=b", "--out", "o", "--levels", "257"],
            "use at most 256",
        ),
        (["texture", "report", "--class", "a=b", "--out", "o", "--folds", "1"], "use at least 2"),
        (
            ["texture", "train", "--class", "a=b", "--model", "m", "--k", "0"],
            "at least 1 neighbour",
        ),
        (
            ["texture", "train", "--class", "a=b", "--model", "m", "--select", "0"],
            "argument --select: 0: choose at least 1 feature",
        ),
        (["texture", "train", "--class", "a=b", "--model", "m", "--block", "1.5"], "whole number"),
        # a value that starts with a minus and a digit, or is -inf, reaches the flag's check
        (
            [
                "measure",
                "i.png",
                "--camera",
                "c.json",
                "--distance-m",
                "1",
                "--points",
                "-inf,2",
                "3,4",
            ],
            "point '-inf,2': coordinates must be finite",
        ),
        (
            [
                "measure",
                "i.png",
                "--camera",
                "c.json",
                "--distance-m",
                "-inf",
                "--points",
                "1,2",
                "3,4",
            ],
            "argument --distance-m: -inf: use a positive number up to 100 m",
        ),
    ],
)
def test_bad_values_are_usage_errors(capsys, argv, words):
    with pytest.raises(SystemExit) as stop:
        main(argv)
    assert stop.value.code == 2
    err = capsys.readouterr().err
    assert err.startswith("usage: mailbot")
    assert words in err, err


def test_the_types_return_the_value():
    assert _common.whole(2, "give at least 2")("2") == 2
    assert _common.WORKERS("3") == 3
    assert _common.SEED("0") == 0
    assert _common.positive("1e-3") == 0.001
    assert _common.up_to(100.0, "m")("100") == 100.0  # the range includes its end
    assert _common.whole(1, "at least 1", most=5)("5") == 5


def test_a_negative_value_after_a_flag_is_the_flags_value():
    # argparse alone takes -5000,-5000 and -inf for options and reports "expected one argument"
    parser = build_parser()
    args = parser.parse_args(
        ["measure", "i.png", "--camera", "c.json", "--distance-m", "1", "--points", "-5,-6", "7,8"]
    )
    assert args.points == [(-5.0, -6.0), (7.0, 8.0)]
    assert parser.parse_args(["base", "drive", "--for", "1", "--turn", "-0.5"]).turn == -0.5
    with pytest.raises(SystemExit):  # a real unknown option is still one
        parser.parse_args(["base", "drive", "--for", "1", "-x"])


def test_a_reader_that_goes_away_ends_the_command_quietly():
    # `mailbot config | head -1`: the pipe closes before the output is written
    read, write = os.pipe()
    os.close(read)
    done = subprocess.run(
        [sys.executable, "-m", "navigation.cli.entry", "config"],
        stdout=write,
        stderr=subprocess.PIPE,
        text=True,
        timeout=60,
    )
    os.close(write)
    assert done.returncode == 128 + 13  # as a process killed by SIGPIPE reports in a shell
    assert done.stderr == ""


def test_eval_positioning_help_states_the_library_defaults(capsys):
    from vision.mount import CameraMount
    from vision.positioning.corridor import Tolerances

    with pytest.raises(SystemExit):
        main(["eval", "positioning", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert f"m (default {CameraMount().z_m:g})" in text
    assert f"degrees (default {Tolerances().heading_deg:g})" in text


# --- emit: JSON or a line ---------------------------------------------------------------------


def test_emit_prints_json_or_the_line(capsys):
    _common.emit({"a": 1, "b": "ñ"}, json=True, line="unused")
    assert json.loads(capsys.readouterr().out) == {"a": 1, "b": "ñ"}
    _common.emit({"a": 1}, json=False, line="one line\nand another")
    assert capsys.readouterr().out == "one line\nand another\n"


def test_emit_calls_only_the_side_it_prints(capsys):
    def never():
        raise AssertionError("made for nobody")

    _common.emit(lambda: [1, 2], json=True, line=never)
    assert json.loads(capsys.readouterr().out) == [1, 2]
    _common.emit(never, json=False, line=lambda: "text")
    assert capsys.readouterr().out == "text\n"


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
            "21",
        ],
        "--select 21: choose 1 to 20 of the features",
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


def test_debug_shows_the_traceback(tmp_path, texture_test):
    from texture.errors import TextureError

    image = texture_test / "floor" / "floor_0000.png"
    with pytest.raises(TextureError, match="no such model"):
        main(["--debug", "texture", "classify", str(image), "--model", str(tmp_path / "no.npz")])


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
