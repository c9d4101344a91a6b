"""Measurement: every command given bad input as a hostile operator would give it.

Each case runs one `mailbot` command line in a fresh process, in a scratch folder, with the
fixtures below (good files beside the bad ones, so that only one thing is wrong at a time). A
case passes when the command:

* exits non-zero (1 for bad input, 2 for a usage error), never killed by a signal (a crash),
  and within the time limit (no hang);
* writes exactly one ``error:`` line (argparse's usage lines may precede its own), no
  traceback and no library noise (libpng, libjpeg, OpenCV warnings, "Broken pipe");
* names what was wrong: each case lists the words its message must contain (the flag, the
  file's name, the configuration key), and the message says what to do;
* leaves nothing misleading behind: an ``--out`` it was given is as it was before.

Bar (issue 11): every case clean.

    .venv/bin/python bench/bad_input.py [--jobs 2] [--only WORD] [--list]
"""

import argparse
import dataclasses
import json
import math
import os
import shutil
import struct
import subprocess
import sys
import tempfile
import time
import zlib
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
COMMAND = (sys.executable, "-m", "navigation.cli.entry")
TIME_LIMIT_S = 60.0

# words by which a message says what to do (a remedy), one of which each error line contains
REMEDY_WORDS = (
    "use ",
    "give ",
    "check ",
    "choose ",
    "set ",
    "save ",
    "run ",
    "remove ",
    "pick ",
    "raise ",
    "lower ",
    "rename ",
    "move ",
    "write ",
    "make ",
    "delete ",
    "expected",
    "should",
    "must",
    "needs",
    "one of",
    "choose from",
    "known",
    "invalid choice",
    "required",
    "expected one argument",
    "try ",
    "see ",
    "replace",
    "leave it out",
    "train ",
    "retrain",
    "calibrate",
    "is in use",
    "point ",
    "add ",
    "fix ",
    "re-",
)
NOISE = ("Traceback", "libpng", "Premature end", "Corrupt JPEG", "[ WARN", "Broken pipe", "libjpeg")


@dataclasses.dataclass(frozen=True)
class Case:
    """One command line with one thing wrong.

    Attributes:
        name: what is wrong, for the report.
        argv: the arguments after ``mailbot`` (``{F}`` is replaced by the fixtures' folder).
        names: words the error line must contain (the flag, file or key at fault).
        out: a path the command must leave as it found it (``{F}``-relative), or None.
        head: read one line of stdout and close the pipe (a reader that went away).
        codes: the exit codes accepted.
    """

    name: str
    argv: tuple[str, ...]
    names: tuple[str, ...] = ()
    out: str | None = None
    head: bool = False
    codes: tuple[int, ...] = (1, 2)


# --- fixtures ---------------------------------------------------------------------------------


def _png_header_only(path: Path, width: int, height: int) -> None:
    """A valid PNG of width x height grey pixels, written in strips (never held in memory)."""

    def chunk(kind: bytes, data: bytes) -> bytes:
        return (
            struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))
        )

    packer = zlib.compressobj(9)
    row = b"\x00" + b"\x80" * width
    body = bytearray()
    for _ in range(height // 100):
        body += packer.compress(row * 100)
    body += packer.flush()
    ihdr = struct.pack(">IIBBBBB", width, height, 8, 0, 0, 0, 0)
    path.write_bytes(
        b"\x89PNG\r\n\x1a\n"
        + chunk(b"IHDR", ihdr)
        + chunk(b"IDAT", bytes(body))
        + chunk(b"IEND", b"")
    )


def _run_ok(fixtures: Path, *argv: str) -> None:
    subprocess.run([*COMMAND, *argv], cwd=fixtures, check=True, capture_output=True)


def make_fixtures(fixtures: Path) -> None:
    """Good inputs (made by the project's own commands) and bad ones, in one folder."""
    import cv2
    import numpy as np

    rng = np.random.default_rng(0)
    grey = rng.integers(0, 256, (480, 640), dtype=np.uint8)
    cv2.imwrite(str(fixtures / "good.png"), grey)
    cv2.imwrite(str(fixtures / "good.jpg"), cv2.cvtColor(grey, cv2.COLOR_GRAY2BGR))
    jpeg = (fixtures / "good.jpg").read_bytes()
    (fixtures / "half.jpg").write_bytes(jpeg[: len(jpeg) // 2])
    png = (fixtures / "good.png").read_bytes()
    (fixtures / "half.png").write_bytes(png[: len(png) // 2])
    (fixtures / "empty.png").write_bytes(b"")
    (fixtures / "text.png").write_text("this is not an image\n", encoding="utf-8")
    cv2.imwrite(str(fixtures / "tiny.png"), np.zeros((1, 1), np.uint8))
    _png_header_only(fixtures / "huge.png", 20000, 20000)
    Path(fixtures / "adir").mkdir()
    (fixtures / "afile").write_text("x\n", encoding="utf-8")
    # a name that is not UTF-8: str paths carry its bytes as surrogates (os.fsdecode)
    (fixtures / os.fsdecode(b"bad\xff\xfe.png")).write_bytes(png)

    # folders of images for texture and calibrate
    _run_ok(fixtures, "sim", "dataset", "--kind", "texture", "--frames", "3", "--out", "tex")
    _run_ok(fixtures, "sim", "dataset", "--kind", "chessboard", "--frames", "6", "--out", "chess")
    _run_ok(fixtures, "sim", "dataset", "--kind", "doorplates", "--frames", "2", "--out", "plates")
    _run_ok(fixtures, "sim", "dataset", "--kind", "positioning", "--frames", "2", "--out", "pos")
    _run_ok(
        fixtures,
        "calibrate",
        *sorted(str(p) for p in (fixtures / "chess").glob("*.png")),
        "--out",
        "cam",
    )
    classes = sorted(p.name for p in (fixtures / "tex").iterdir() if p.is_dir())
    class_args = [a for c in classes for a in ("--class", f"{c}={fixtures}/tex/{c}")]
    _run_ok(fixtures, "texture", "train", *class_args, "--model", "model.npz")
    (fixtures / "classes.json").write_text(json.dumps(class_args), encoding="utf-8")
    _run_ok(fixtures, "base", "drive", "--port", "sim://", "--for", "0.2", "--capture", "run.cap")

    # folders with one bad image each
    for name in ("half.jpg", "text.png", "tiny.png", "huge.png", "empty.png"):
        folder = fixtures / f"tex_{name.replace('.', '_')}"
        shutil.copytree(fixtures / "tex" / classes[0], folder)
        shutil.copy(fixtures / name, folder / name)
    bad_folder = fixtures / "tex_badname"
    shutil.copytree(fixtures / "tex" / classes[0], bad_folder)
    (bad_folder / os.fsdecode(b"bad\xff\xfe.png")).write_bytes(png)

    # data sets with bad labels
    labels = (fixtures / "plates" / "labels.jsonl").read_text(encoding="utf-8").splitlines()
    first = json.loads(labels[0])
    key = next(k for k in ("image", "file", "path") if k in first)

    def dataset(name: str, lines: list[str], *extra: tuple[str, bytes]) -> None:
        shutil.copytree(fixtures / "plates", fixtures / name)
        (fixtures / name / "labels.jsonl").write_text("\n".join(lines) + "\n", encoding="utf-8")
        for file, data in extra:
            (fixtures / name / file).write_bytes(data)

    def relabel(**change: object) -> str:
        return json.dumps({**first, **change})

    dataset("ds_abs", [relabel(**{key: "/etc/passwd"})])
    dataset("ds_up", [relabel(**{key: "../../etc/passwd"})])
    dataset("ds_missing", [relabel(**{key: "nowhere.png"})])
    dataset("ds_json", ["{not json"])
    dataset("ds_nokey", [json.dumps({k: v for k, v in first.items() if k != key})])
    dataset("ds_half", [relabel(**{key: "half.jpg"})], ("half.jpg", jpeg[: len(jpeg) // 2]))
    dataset("ds_empty", [])
    Path(fixtures / "ds_nolabels").mkdir()
    shutil.copy(fixtures / "good.png", fixtures / "ds_nolabels" / "good.png")

    # maps, cameras, models, captures, configurations
    world = (ROOT / "navigation" / "data" / "corridor.toml").read_text(encoding="utf-8")
    (fixtures / "map_bad.toml").write_text("[corridor\nlength_m = 6\n", encoding="utf-8")
    (fixtures / "map_unknown.toml").write_text(world + "\n[nonsense]\nx = 1\n", encoding="utf-8")
    (fixtures / "map_empty.toml").write_text("", encoding="utf-8")
    (fixtures / "map_latin1.toml").write_bytes(
        world.encode("utf-8") + "# Núñez\n".encode("latin-1")
    )
    camera = json.loads((fixtures / "cam" / "camera.json").read_text(encoding="utf-8"))
    (fixtures / "cam_bad.json").write_text("{", encoding="utf-8")
    (fixtures / "cam_empty.json").write_text("{}", encoding="utf-8")
    (fixtures / "cam_nan.json").write_text(json.dumps({**camera, "fx": math.nan}), "utf-8")
    (fixtures / "model_bad.npz").write_bytes(b"PK\x03\x04 not really a zip")
    (fixtures / "model_text.npz").write_text("hello\n", encoding="utf-8")
    (fixtures / "capture_bad.cap").write_bytes(os.urandom(4096))
    (fixtures / "capture_empty.cap").write_bytes(b"")
    configs = {
        "cfg_latin1.toml": "[texture]\n# Núñez\n".encode("latin-1"),
        "cfg_toml.toml": b"[texture\n",
        "cfg_section.toml": b"[nonsense]\nx = 1\n",
        "cfg_key.toml": b"[texture]\nbogus = 1\n",
        "cfg_type.toml": b'[texture]\nlevels = "eight"\n',
        "cfg_features.toml": b'[texture]\nfeatures = "bogus"\n',
        "cfg_levels.toml": b"[texture]\nlevels = 100000\n",
        "cfg_physics.toml": b"[sim_board]\nphysics_rate_hz = 1e308\n",
        "cfg_report_inf.toml": b"[sim_board]\nreport_rate_hz = inf\n",
        "cfg_report_nan.toml": b"[sim_board]\nreport_rate_hz = nan\n",
        "cfg_not_table.toml": b"texture = 3\n",
    }
    for name, data in configs.items():
        (fixtures / name).write_bytes(data)
    # every float key of every section, set to nan, inf and 1e308: found from the defaults
    from navigation.config import Config, _keys

    for section in dataclasses.fields(Config):
        for f in _keys(section.default_factory):
            default = getattr(section.default_factory(), f.name)
            if isinstance(default, float):
                for label, value in (
                    ("nan", "nan"),
                    ("inf", "inf"),
                    ("neg", "-1e308"),
                    ("huge", "1e308"),
                ):
                    if f.name == "gate_sigma" and label == "inf":
                        continue  # infinity: the gate that never rejects
                    (fixtures / f"cfgf_{section.name}.{f.name}.{label}.toml").write_text(
                        f"[{section.name}]\n{f.name} = {value}\n", encoding="utf-8"
                    )
            elif isinstance(default, int) and not isinstance(default, bool):
                if f.name.endswith("seed"):
                    continue  # any whole number seeds
                (fixtures / f"cfgi_{section.name}.{f.name}.huge.toml").write_text(
                    f"[{section.name}]\n{f.name} = 9223372036854775807\n", encoding="utf-8"
                )


# --- the cases --------------------------------------------------------------------------------

NUMBERS = {
    "nan": "nan",
    "inf": "inf",
    "-inf": "-inf",
    "neg": "-1",
    "zero": "0",
    "huge": "1e308",
    "word": "abc",
}
WHOLE = {"neg": "-1", "word": "abc", "float": "1.5", "huge": "1000000000000"}


def cases(fixtures: Path) -> list[Case]:
    """Every case, built from the fixtures (the config cases from the files made)."""
    F = str(fixtures)
    classes = json.loads((fixtures / "classes.json").read_text(encoding="utf-8"))
    bad_name = os.fsdecode(os.fsencode(F) + b"/bad\xff\xfe.png")
    out: list[Case] = []

    def add(name: str, argv: list[str], names: tuple[str, ...] = (), **kw: object) -> None:
        out.append(Case(name, tuple(argv), names, **kw))

    # images given to commands that read one image
    images = {
        "missing": (f"{F}/nowhere.png", ("nowhere.png",)),
        "directory": (f"{F}/adir", ("adir",)),
        "empty": (f"{F}/empty.png", ("empty.png",)),
        "text": (f"{F}/text.png", ("text.png",)),
        "half-jpeg": (f"{F}/half.jpg", ("half.jpg",)),
        "half-png": (f"{F}/half.png", ("half.png",)),
        "huge": (f"{F}/huge.png", ("huge.png",)),
        "non-utf8-name": (bad_name, ("bad",)),
    }
    one_image = {
        "read": lambda img: ["read", img],
        "texture classify": lambda img: ["texture", "classify", img, "--model", f"{F}/model.npz"],
        "measure": lambda img: [
            "measure",
            img,
            "--camera",
            f"{F}/cam/camera.json",
            "--distance-m",
            "1",
            "--points",
            "100,100",
            "200,200",
        ],
    }
    # a good image under a name that is not UTF-8 is read (it crashed cv2.imread)
    works = {"non-utf8-name": (0, 1)}
    for cmd, argv in one_image.items():
        for what, (path, names) in images.items():
            add(f"{cmd}: image {what}", argv(path), names, codes=works.get(what, (1, 2)))
    add("read: tiny image", ["read", f"{F}/tiny.png"], ("tiny.png",), codes=(0, 1))
    # images inside folders
    for folder in ("half_jpg", "text_png", "tiny_png", "huge_png", "empty_png", "badname"):
        what = folder.replace("_", ".")
        names = ("bad",) if folder == "badname" else (what,)
        add(
            f"texture report: folder with {what}",
            [
                "texture",
                "report",
                "--class",
                f"x={F}/tex_{folder}",
                *classes[2:],
                "--out",
                f"{F}/out_rep_{folder}",
            ],
            names,
            out=f"out_rep_{folder}",
            codes=works.get(what, (1, 2)) if folder != "badname" else (0, 1),
        )
        add(
            f"texture train: folder with {what}",
            [
                "texture",
                "train",
                "--class",
                f"x={F}/tex_{folder}",
                *classes[2:],
                "--model",
                f"{F}/out_model_{folder}.npz",
            ],
            names,
            out=f"out_model_{folder}.npz",
            codes=(0, 1) if folder == "badname" else (1, 2),
        )
    chess = sorted(str(p) for p in (fixtures / "chess").glob("*.png"))
    for what, (path, names) in images.items():
        add(
            f"calibrate: image {what}",
            ["calibrate", *chess, path, "--out", f"{F}/out_cal"],
            names,
            out="out_cal",
            codes=works.get(what, (1, 2)),
        )
    # folders of labelled images
    for ds, names in {
        "ds_abs": ("passwd",),
        "ds_up": ("..",),
        "ds_missing": ("nowhere.png",),
        "ds_json": ("labels.jsonl",),
        "ds_nokey": ("labels.jsonl",),
        "ds_half": ("half.jpg",),
        "ds_empty": ("labels.jsonl",),
        "ds_nolabels": ("labels.jsonl",),
        "nowhere": ("nowhere",),
        "afile": ("afile",),
    }.items():
        for kind in ("doorplates", "positioning"):
            add(
                f"eval {kind}: {ds}",
                ["eval", kind, f"{F}/{ds}", "--out", f"{F}/out_ev_{kind}_{ds}"],
                names,
                out=f"out_ev_{kind}_{ds}",
                # a folder of images without labels is evaluated unlabelled
                codes=(0, 1) if ds == "ds_nolabels" else (1, 2),
            )
    # maps, cameras, models, captures
    maps = {
        "map_bad": "map_bad.toml",
        "map_unknown": "map_unknown.toml",
        "map_empty": "map_empty.toml",
        "map_latin1": "map_latin1.toml",
        "map_missing": "nowhere.toml",
        "map_dir": "adir",
    }
    for what, file in maps.items():
        names = (file,)
        add(f"simulate: {what}", ["simulate", "--map", f"{F}/{file}"], names)
        add(
            f"sim dataset: {what}",
            [
                "sim",
                "dataset",
                "--kind",
                "corridor",
                "--frames",
                "1",
                "--map",
                f"{F}/{file}",
                "--out",
                f"{F}/out_ds",
            ],
            names,
            out="out_ds",
        )
        add(
            f"eval doorplates: {what}",
            ["eval", "doorplates", f"{F}/plates", "--map", f"{F}/{file}", "--out", f"{F}/out_ev"],
            names,
            out="out_ev",
        )
        add(f"read: {what}", ["read", f"{F}/good.png", "--directory", f"{F}/{file}"], names)
    for what in ("cam_bad.json", "cam_empty.json", "cam_nan.json", "nowhere.json", "adir"):
        add(
            f"measure: camera {what}",
            [
                "measure",
                f"{F}/good.png",
                "--camera",
                f"{F}/{what}",
                "--distance-m",
                "1",
                "--points",
                "1,1",
                "2,2",
            ],
            (what,),
        )
        add(
            f"eval positioning: camera {what}",
            ["eval", "positioning", f"{F}/pos", "--camera", f"{F}/{what}", "--out", f"{F}/out_evp"],
            (what,),
            out="out_evp",
        )
    for what in ("model_bad.npz", "model_text.npz", "nowhere.npz", "adir"):
        add(
            f"texture classify: model {what}",
            ["texture", "classify", f"{F}/good.png", "--model", f"{F}/{what}"],
            (what,),
        )
    for what in ("capture_bad.cap", "capture_empty.cap", "nowhere.cap", "adir"):
        add(
            f"base replay: {what}",
            ["base", "replay", f"{F}/{what}"],
            (what,),
            codes=(0, 1) if what.startswith("capture") else (1,),
        )
    # numbers on the command line
    floats = {
        "base drive --for": (["base", "drive", "--port", "sim://", "--for"], "--for"),
        "base drive --speed": (
            ["base", "drive", "--port", "sim://", "--for", "0.1", "--speed"],
            "--speed",
        ),
        "base drive --turn": (
            ["base", "drive", "--port", "sim://", "--for", "0.1", "--turn"],
            "--turn",
        ),
        "base status --for": (["base", "status", "--port", "sim://", "--for"], "--for"),
        "base status --interval": (
            ["base", "status", "--port", "sim://", "--for", "0.2", "--interval"],
            "--interval",
        ),
        "base sim --for": (["base", "sim", "--for"], "--for"),
        "measure --distance-m": (
            [
                "measure",
                f"{F}/good.png",
                "--camera",
                f"{F}/cam/camera.json",
                "--points",
                "1,1",
                "2,2",
                "--distance-m",
            ],
            "--distance-m",
        ),
        "sim dataset --square-mm": (
            [
                "sim",
                "dataset",
                "--kind",
                "chessboard",
                "--frames",
                "1",
                "--out",
                f"{F}/out_ds",
                "--square-mm",
            ],
            "--square-mm",
        ),
        "calibrate --square-mm": (
            ["calibrate", *chess, "--out", f"{F}/out_cal", "--square-mm"],
            "--square-mm",
        ),
        "eval positioning --camera-height-m": (
            ["eval", "positioning", f"{F}/pos", "--out", f"{F}/out_evp", "--camera-height-m"],
            "--camera-height-m",
        ),
        "eval positioning --tolerance-deg": (
            ["eval", "positioning", f"{F}/pos", "--out", f"{F}/out_evp", "--tolerance-deg"],
            "--tolerance-deg",
        ),
    }
    allowed_zero = {"base drive --speed", "base drive --turn"}
    for cmd, (argv, flag) in floats.items():
        for what, value in NUMBERS.items():
            if what == "zero" and cmd in allowed_zero:
                continue
            if what == "neg" and cmd in allowed_zero:
                continue  # a negative speed or turn is a direction
            add(
                f"{cmd} {what}",
                [*argv[:-1], f"{argv[-1]}={value}"],
                (flag,),
                out="out_ds" if "out_ds" in " ".join(argv) else None,
            )
    wholes = {
        "sim dataset --frames": (
            ["sim", "dataset", "--kind", "corridor", "--out", f"{F}/out_ds", "--frames"],
            "--frames",
        ),
        "sim dataset --seed": (
            [
                "sim",
                "dataset",
                "--kind",
                "corridor",
                "--frames",
                "1",
                "--out",
                f"{F}/out_ds",
                "--seed",
            ],
            "--seed",
        ),
        "simulate --trials": (["simulate", "--trials"], "--trials"),
        "simulate --seed": (["simulate", "--seed"], "--seed"),
        "simulate --workers": (["simulate", "--trials", "2", "--workers"], "--workers"),
        "eval doorplates --workers": (
            ["eval", "doorplates", f"{F}/plates", "--out", f"{F}/out_ev", "--workers"],
            "--workers",
        ),
        "texture report --folds": (
            ["texture", "report", *classes, "--out", f"{F}/out_rep", "--folds"],
            "--folds",
        ),
        "texture report --block": (
            ["texture", "report", *classes, "--out", f"{F}/out_rep", "--block"],
            "--block",
        ),
        "texture report --levels": (
            ["texture", "report", *classes, "--out", f"{F}/out_rep", "--levels"],
            "--levels",
        ),
        "texture report --distance": (
            ["texture", "report", *classes, "--out", f"{F}/out_rep", "--distance"],
            "--distance",
        ),
        "texture report --k": (
            ["texture", "report", *classes, "--out", f"{F}/out_rep", "--k"],
            "--k",
        ),
        "texture train --select": (
            ["texture", "train", *classes, "--model", f"{F}/out_model.npz", "--select"],
            "--select",
        ),
    }
    for cmd, (argv, flag) in wholes.items():
        for what, value in WHOLE.items():
            if what == "huge" and cmd.endswith("--seed"):
                continue  # any whole seed is a seed
            out_path = next((a.removeprefix(F + "/") for a in argv if "/out_" in a), None)
            add(f"{cmd} {what}", [*argv[:-1], f"{argv[-1]}={value}"], (flag,), out=out_path)
    add(
        "sim dataset --frames 1e9",
        ["sim", "dataset", "--kind", "corridor", "--frames", "1000000000", "--out", f"{F}/out_ds"],
        ("--frames",),
        out="out_ds",
    )
    add("simulate --trials 1e9", ["simulate", "--trials", "1000000000"], ("--trials",))
    for what, value in {
        "word": "a,b,c,d",
        "short": "1,2,3",
        "nan": "nan,1,2,3",
        "outside": "-5000,-5000,1,1",
        "inf": "inf,1,2,3",
    }.items():
        add(
            f"measure --points {what}",
            [
                "measure",
                f"{F}/good.png",
                "--camera",
                f"{F}/cam/camera.json",
                "--distance-m",
                "1",
                f"--points={value}",
            ],
            ("--points",),
        )
    for what, value in {
        "word": "axb",
        "zero": "0x6",
        "one": "1x1",
        "huge": "100000x100000",
    }.items():
        add(
            f"sim dataset --pattern {what}",
            [
                "sim",
                "dataset",
                "--kind",
                "chessboard",
                "--frames",
                "1",
                "--pattern",
                value,
                "--out",
                f"{F}/out_ds",
            ],
            ("--pattern",),
            out="out_ds",
        )
        add(
            f"calibrate --pattern {what}",
            ["calibrate", *chess, "--pattern", value, "--out", f"{F}/out_cal"],
            ("--pattern",),
            out="out_cal",
        )
    # names and choices
    add("simulate --to nobody", ["simulate", "--to", "Nobody Atall"], ("Nobody",))
    add("simulate --engine bogus", ["simulate", "--engine", "bogus"], ("--engine",))
    add("read --engine bogus", ["read", f"{F}/good.png", "--engine", "bogus"], ("--engine",))
    add(
        "eval doorplates --engine bogus",
        ["eval", "doorplates", f"{F}/plates", "--engine", "bogus", "--out", f"{F}/out_ev"],
        ("--engine",),
        out="out_ev",
    )
    add(
        "texture report --features bogus",
        ["texture", "report", *classes, "--features", "bogus", "--out", f"{F}/out_rep"],
        ("bogus",),
        out="out_rep",
    )
    add(
        "texture train --features bogus",
        ["texture", "train", *classes, "--features", "bogus", "--model", f"{F}/out_model.npz"],
        ("bogus",),
        out="out_model.npz",
    )
    add(
        "texture report one class",
        ["texture", "report", *classes[:2], "--out", f"{F}/out_rep"],
        ("--class",),
        out="out_rep",
    )
    add(
        "texture report missing class folder",
        ["texture", "report", *classes[:2], "--class", f"x={F}/nowhere", "--out", f"{F}/out_rep"],
        ("nowhere",),
        out="out_rep",
    )
    add(
        "texture report class is a file",
        ["texture", "report", *classes[:2], "--class", f"x={F}/afile", "--out", f"{F}/out_rep"],
        ("afile",),
        out="out_rep",
    )
    add(
        "sim dataset --kind bogus",
        ["sim", "dataset", "--kind", "bogus", "--out", f"{F}/out_ds"],
        ("--kind",),
        out="out_ds",
    )
    add("unknown command", ["fly"], ("fly",))
    add("base no command", ["base"], ("COMMAND",))
    # ports
    for what, port in {
        "missing": "/dev/nowhere",
        "file": f"{F}/afile",
        "dir": f"{F}/adir",
        "bad url": "bogus://x",
        "refused": "socket://127.0.0.1:9",
    }.items():
        add(
            f"base drive --port {what}",
            ["base", "drive", "--port", port, "--for", "0.1"],
            (port.split("/")[-1] or port,),
        )
        add(
            f"base status --port {what}",
            ["base", "status", "--port", port],
            (port.split("/")[-1] or port,),
        )
    # outputs
    outs = {
        "sim dataset": (["sim", "dataset", "--kind", "corridor", "--frames", "1", "--out"], ""),
        "texture report": (["texture", "report", *classes, "--out"], ""),
        "texture train": (["texture", "train", *classes, "--model"], ".npz"),
        "texture classify": (
            ["texture", "classify", f"{F}/good.png", "--model", f"{F}/model.npz", "--out"],
            ".png",
        ),
        "calibrate": (["calibrate", *chess, "--out"], ""),
        "eval doorplates": (["eval", "doorplates", f"{F}/plates", "--out"], ""),
        "eval positioning": (["eval", "positioning", f"{F}/pos", "--out"], ""),
        "simulate": (["simulate", "--out"], ""),
        "mission diagram": (["mission", "diagram", "--out"], ".svg"),
        "base drive --capture": (
            ["base", "drive", "--port", "sim://", "--for", "0.1", "--capture"],
            ".cap",
        ),
    }
    for cmd, (argv, suffix) in outs.items():
        add(f"{cmd}: out under a file", [*argv, f"{F}/afile/sub{suffix}"], ("afile",))
        add(f"{cmd}: out unwritable", [*argv, f"/proc/mailbot{suffix}"], ("/proc",))
        if not suffix:
            add(f"{cmd}: out is a file", [*argv, f"{F}/afile"], ("afile",), out="afile")
        else:
            add(f"{cmd}: out is a folder", [*argv, f"{F}/adir"], ("adir",), out="adir")
    # configurations
    config_cases = {
        "cfg_latin1.toml": ("cfg_latin1.toml",),
        "cfg_toml.toml": ("cfg_toml.toml",),
        "cfg_section.toml": ("nonsense",),
        "cfg_key.toml": ("bogus",),
        "cfg_type.toml": ("levels",),
        "cfg_features.toml": ("features",),
        "cfg_levels.toml": ("levels",),
        "cfg_physics.toml": ("physics_rate_hz",),
        "cfg_report_inf.toml": ("report_rate_hz",),
        "cfg_report_nan.toml": ("report_rate_hz",),
        "cfg_not_table.toml": ("texture",),
        "nowhere.toml": ("nowhere.toml",),
        "adir": ("adir",),
    }
    for file, names in config_cases.items():
        add(f"config {file}: simulate", ["--config", f"{F}/{file}", "simulate"], names)
        add(
            f"config {file}: base drive",
            ["--config", f"{F}/{file}", "base", "drive", "--port", "sim://", "--for", "0.1"],
            names,
        )
    for path in sorted(fixtures.glob("cfg[fi]_*.toml")):
        key = path.name.split("_", 1)[1].rsplit(".", 2)[0]
        section, name = key.split(".", 1)
        add(
            f"config {section}.{name} {path.name.rsplit('.', 2)[1]}",
            ["--config", str(path), "simulate"],
            (name,),
        )
    # a reader that goes away: no "Broken pipe", exit quietly (0 or 1 allowed, never a traceback)
    add("config | head -1", ["config"], head=True, codes=(0, 1, 141))
    add("base replay | head -1", ["base", "replay", f"{F}/run.cap"], head=True, codes=(0, 1, 141))
    add("mission diagram | head -1", ["mission", "diagram"], head=True, codes=(0, 1, 141))
    add(
        "texture classify --json | head -1",
        ["texture", "classify", f"{F}/good.png", "--model", f"{F}/model.npz", "--json"],
        head=True,
        codes=(0, 1, 141),
    )
    return out


# --- running them -----------------------------------------------------------------------------


@dataclasses.dataclass(frozen=True)
class Outcome:
    case: Case
    code: int | None
    stderr: str
    seconds: float
    problems: tuple[str, ...]


def _snapshot(path: Path) -> object:
    if not path.exists():
        return None
    if path.is_file():
        return ("file", path.read_bytes())
    return ("dir", sorted(str(p.relative_to(path)) for p in path.rglob("*")))


def run_case(case: Case, fixtures: Path) -> Outcome:
    out_path = fixtures / case.out if case.out else None
    before = _snapshot(out_path) if out_path else None
    env = {k: v for k, v in os.environ.items() if k != "MAILBOT_CONFIG"}
    env["PYTHONPATH"] = str(ROOT)
    start = time.monotonic()
    with tempfile.TemporaryDirectory() as scratch:
        proc = subprocess.Popen(
            [*COMMAND, *case.argv],
            cwd=scratch,
            env=env,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            stdin=subprocess.DEVNULL,
        )
        if case.head:
            proc.stdout.readline()
            proc.stdout.close()
            proc.stdout = None  # communicate() reads stderr only
        try:
            _, err_bytes = proc.communicate(timeout=TIME_LIMIT_S)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
            return Outcome(case, None, "", TIME_LIMIT_S, ("hang: past the time limit",))
    seconds = time.monotonic() - start
    stderr = err_bytes.decode("utf-8", "replace")
    problems = []
    code = proc.returncode
    if code < 0 or (code >= 128 and code != 141):
        problems.append(f"crash: exit {code}")
    elif code not in case.codes:
        problems.append(f"exit {code}, expected one of {case.codes}")
    lines = [ln for ln in stderr.splitlines() if ln.strip()]
    for noise in NOISE:
        if noise in stderr:
            problems.append(f"noise: {noise!r} on stderr")
    errors = [ln for ln in lines if ln.startswith("error:") or ": error:" in ln]
    if code != 0 and not case.head:
        if len(errors) != 1:
            problems.append(f"{len(errors)} error lines")
        others = [ln for ln in lines if ln not in errors and not ln.startswith(("usage:", " "))]
        if others:
            problems.append(f"other stderr lines: {others[:2]}")
        message = errors[0] if errors else ""
        for name in case.names:
            if name.lower() not in message.lower():
                problems.append(f"message does not name {name!r}")
        if errors and not any(w in message.lower() for w in REMEDY_WORDS):
            problems.append("message says nothing to do")
    if code != 0 and out_path is not None and _snapshot(out_path) != before:
        problems.append(f"{case.out} changed")
    return Outcome(case, code, stderr, seconds, tuple(problems))


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--jobs", type=int, default=2, help="cases run at once")
    parser.add_argument("--only", help="run the cases whose name contains this")
    parser.add_argument("--list", action="store_true", help="list the cases and exit")
    parser.add_argument("--keep", type=Path, help="make the fixtures here and keep them")
    parser.add_argument("--report", type=Path, help="write every case's message as JSON lines")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        fixtures = args.keep or Path(tmp)
        if not (fixtures / "model.npz").exists():
            fixtures.mkdir(parents=True, exist_ok=True)
            print(f"making fixtures in {fixtures} ...", file=sys.stderr)
            make_fixtures(fixtures)
        todo = [c for c in cases(fixtures) if not args.only or args.only in c.name]
        if args.list:
            for c in todo:
                print(c.name)
            print(f"{len(todo)} cases")
            return 0
        with ThreadPoolExecutor(args.jobs) as pool:
            outcomes = list(pool.map(lambda c: run_case(c, fixtures), todo))
    failed = [o for o in outcomes if o.problems]
    for o in failed:
        last = [ln for ln in o.stderr.splitlines() if ln.strip()][-1:] or [""]
        print(f"FAIL {o.case.name}: {'; '.join(o.problems)}\n     {last[0][:300]}")
    if args.report:
        with args.report.open("w", encoding="utf-8") as file:
            for o in outcomes:
                file.write(
                    json.dumps(
                        {
                            "case": o.case.name,
                            "code": o.code,
                            "seconds": o.seconds,
                            "problems": o.problems,
                            "stderr": o.stderr,
                        }
                    )
                    + "\n"
                )
    slowest = max(outcomes, key=lambda o: o.seconds)
    print(
        f"{len(outcomes)} cases, {len(outcomes) - len(failed)} clean, {len(failed)} not; "
        f"slowest {slowest.seconds:.1f} s ({slowest.case.name})"
    )
    print("bar: every case clean:", "FAIL" if failed else "PASS")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
