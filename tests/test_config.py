"""Tests of navigation.config: defaults, the shipped mailbot.toml, and every rejection."""

import math
import subprocess
import sys
import tomllib
from dataclasses import fields
from pathlib import Path

import pytest

from navigation.config import (
    Config,
    DaemonConfig,
    RecordConfig,
    TextureConfig,
    default_toml,
    load_config,
    override,
)
from navigation.errors import ConfigError
from navigation.mission.control import ControlParams
from navigation.mission.params import FusionParams, MissionParams

ROOT = Path(__file__).resolve().parents[1]


def test_shipped_file_is_the_documented_defaults():
    assert (ROOT / "mailbot.toml").read_text() == default_toml()


def test_default_toml_parses_back_to_the_defaults(tmp_path):
    path = tmp_path / "m.toml"
    path.write_text(default_toml())
    assert load_config(path) == Config()
    data = tomllib.loads(default_toml())
    # The thesis's settings: 32 px blocks, Ng = 8, d = 1, 1-NN, the 20-feature vector.
    assert data["texture"] == {
        "block_px": 32,
        "levels": 8,
        "distance_px": 1,
        "features": "thesis",
        "equalise": True,
        "k": 1,
        "top_1d": 3,
        "top_2d": 4,
        "sfs_max": 5,
        "select_features": 2,
        "folds": 10,
        "seed": 0,
        "confidence": 0.95,
    }


def test_every_key_is_documented():
    for line in default_toml().splitlines():
        if "=" in line and not line.startswith("#"):
            assert "  # " in line, line


def test_partial_file_keeps_other_defaults(tmp_path):
    path = tmp_path / "m.toml"
    path.write_text("[texture]\nblock_px = 16\nconfidence = 0.9\n")
    cfg = load_config(path)
    assert cfg.texture.block_px == 16
    assert cfg.texture.confidence == 0.9
    assert cfg.texture.levels == 8


def test_none_gives_defaults():
    assert load_config(None) == Config()


def test_missing_file(tmp_path):
    with pytest.raises(ConfigError, match=r"nope\.toml: cannot read"):
        load_config(tmp_path / "nope.toml")


def test_bad_toml(tmp_path):
    path = tmp_path / "bad.toml"
    path.write_text("[texture\n")
    with pytest.raises(ConfigError, match=r"bad\.toml: not valid TOML"):
        load_config(path)


def test_the_file_is_read_as_utf_8_whatever_the_locale(tmp_path):
    path = tmp_path / "m.toml"
    path.write_bytes('[base]\nport = "/dev/serie-energía"\n'.encode())
    assert load_config(path).base.port == "/dev/serie-energía"
    path.write_bytes(b'[base]\nport = "/dev/serie-energ\xeda"\n')  # Latin-1
    with pytest.raises(ConfigError, match=r"m\.toml: not UTF-8.*save the file as UTF-8"):
        load_config(path)


def test_the_configuration_loads_without_the_image_libraries():
    # `mailbot config` and the other commands that need no image must start fast
    code = (
        "import navigation.config, sys; "
        "print(sorted(m for m in ('cv2', 'scipy', 'sklearn', 'matplotlib', 'numpy', 'serial')"
        " if m in sys.modules))"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True, timeout=60
    )
    assert out.stdout.strip() == "[]", out.stderr


def test_unknown_section(tmp_path):
    path = tmp_path / "m.toml"
    path.write_text("[textures]\n")
    with pytest.raises(ConfigError, match=r"unknown section \[textures\]"):
        load_config(path)


def test_section_that_is_not_a_table(tmp_path):
    path = tmp_path / "m.toml"
    path.write_text("texture = 3\n")
    with pytest.raises(ConfigError, match=r"must be a \[texture\] table"):
        load_config(path)


def test_unknown_key_lists_the_known_ones(tmp_path):
    path = tmp_path / "m.toml"
    path.write_text("[texture]\nblok_px = 16\n")
    with pytest.raises(ConfigError, match=r"\[texture\]: unknown key 'blok_px'.*block_px"):
        load_config(path)


@pytest.mark.parametrize(
    "line", ["block_px = 1.5", "block_px = true", "features = 3", "equalise = 1"]
)
def test_wrong_type(tmp_path, line):
    path = tmp_path / "m.toml"
    path.write_text(f"[texture]\n{line}\n")
    with pytest.raises(ConfigError, match="should be of type"):
        load_config(path)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"k": 0}, r"\[texture\] k = 0: use a whole number of at least 1"),
        ({"block_px": 1}, "block_px = 1: use at least 2"),
        ({"levels": 300}, "levels = 300: use at most 256"),
        ({"levels": 1}, "levels = 1: use 2 to 256"),
        ({"top_2d": 10**9}, "top_2d = 1000000000: use at most 3486"),
        ({"block_px": 2.5}, "block_px = 2.5: use a whole number"),
        ({"folds": 1}, "folds = 1: use at least 2"),
        ({"confidence": 1.5}, r"confidence = 1.5: use a value in \(0, 1\)"),
    ],
)
def test_out_of_range(kwargs, message):
    with pytest.raises(ConfigError, match=message):
        TextureConfig(**kwargs)


def test_an_unknown_feature_is_refused_when_the_file_is_read(tmp_path):
    path = tmp_path / "m.toml"
    path.write_text('[texture]\nfeatures = "con_0,bogus"\n')
    with pytest.raises(ConfigError, match=r"m.toml: \[texture\] features = 'con_0,bogus': "):
        load_config(path)
    assert TextureConfig(features="con_0,ent_90").features == "con_0,ent_90"


def test_the_feature_sets_taken_without_the_texture_package_are_its_sets():
    from navigation import config
    from texture.features import FEATURE_SETS

    assert set(config._FEATURE_SET_NAMES) == set(FEATURE_SETS)


def test_out_of_range_in_a_file_names_the_file(tmp_path):
    path = tmp_path / "m.toml"
    path.write_text("[texture]\nlevels = 1\n")
    with pytest.raises(ConfigError, match=r"m.toml: \[texture\] levels = 1"):
        load_config(path)


def test_override_replaces_only_given_values():
    base = TextureConfig()
    new = override(base, block_px=16, levels=None)
    assert (new.block_px, new.levels) == (16, 8)
    assert base.block_px == 32


def test_every_key_has_words_after_its_hash():
    for line in default_toml().splitlines():
        if "=" in line and not line.startswith("#"):
            assert len(line.split("  # ", 1)[1]) > 5, line


def test_mission_control_and_fusion_come_from_the_file(tmp_path):
    path = tmp_path / "m.toml"
    path.write_text(
        "[mission]\nreading_frames = 5\n[control]\ncruise_speed_m_s = 0.25\n"
        "[fusion]\ngate_sigma = 3.0\n"
    )
    p = load_config(path).mission_params()
    assert p.reading_frames == 5
    assert p.control.cruise_speed_m_s == 0.25 and p.fusion.gate_sigma == 3.0
    assert p.control.max_speed_m_s == 0.5  # the rest keeps its defaults


def test_a_nested_section_is_not_a_key_of_mission(tmp_path):
    path = tmp_path / "m.toml"
    path.write_text("[mission]\ncontrol = 1\n")
    with pytest.raises(ConfigError, match=r"\[mission\]: unknown key 'control'"):
        load_config(path)


def test_a_bad_mission_value_names_the_file_and_key(tmp_path):
    path = tmp_path / "m.toml"
    path.write_text("[control]\ncruise_speed_m_s = 0.9\n")
    with pytest.raises(ConfigError, match=r"m\.toml: \[control\] cruise_speed_m_s = 0\.9"):
        load_config(path)


def _numbers(cls):
    return [
        f.name
        for f in fields(cls)
        if isinstance(getattr(cls(), f.name), int | float)
        and not isinstance(getattr(cls(), f.name), bool)
    ]


@pytest.mark.parametrize(
    ("cls", "section"),
    [(ControlParams, "control"), (FusionParams, "fusion"), (MissionParams, "mission")],
)
def test_every_number_of_a_section_has_a_physical_range(cls, section):
    # 1e308 is finite: it passed the finite check, then overflowed a wire field or hung a loop
    for name in _numbers(cls):
        with pytest.raises(ConfigError, match=rf"\[{section}\] {name} = .*: use "):
            cls(**{name: 10**12 if isinstance(getattr(cls(), name), int) else 1e308})


def test_the_fusion_gate_may_be_infinite_meaning_never():
    assert FusionParams(gate_sigma=math.inf).gate_sigma == math.inf


def test_a_number_beyond_its_range_in_a_file_names_the_file_and_key(tmp_path):
    path = tmp_path / "m.toml"
    path.write_text("[control]\nmin_speed_m_s = 1e308\n")  # overflowed round() before
    with pytest.raises(ConfigError, match=r"m.toml: \[control\] min_speed_m_s = 1e\+308: use at"):
        load_config(path)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"tray_slots": 0}, r"\[daemon\] tray_slots = 0: use a whole number of at least 1"),
        ({"tray_slots": 17}, r"\[daemon\] tray_slots = 17: use at most 16"),
        ({"min_battery_v": math.nan}, r"\[daemon\] min_battery_v = nan: use a positive"),
        ({"min_battery_v": 1e308}, r"\[daemon\] min_battery_v = 1e\+308: use at most 30"),
        ({"confirm_timeout_s": 0.0}, r"\[daemon\] confirm_timeout_s = 0.0: use a positive"),
        ({"confirm_timeout_s": 1e4}, r"confirm_timeout_s = 10000.0: use at most 3600"),
        ({"confirm_input": 2}, r"\[daemon\] confirm_input = 2: use 0 or 1"),
        ({"voice": ""}, r"\[daemon\] voice = '': use an espeak-ng voice name"),
        ({"voice": "es; rm -rf /"}, r"voice = 'es; rm -rf /': use an espeak-ng voice name"),
    ],
)
def test_a_bad_daemon_value_names_its_key(kwargs, message):
    with pytest.raises(ConfigError, match=message):
        DaemonConfig(**kwargs)


def test_the_daemon_section_comes_from_the_file(tmp_path):
    path = tmp_path / "m.toml"
    path.write_text('[daemon]\ntray_slots = 2\nvoice = "es-419"\n', encoding="utf-8")
    daemon = load_config(path).daemon
    assert (daemon.tray_slots, daemon.voice, daemon.confirm_input) == (2, "es-419", 0)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"frames": "gif"}, r"\[record\] frames = 'gif': use png or jpeg"),
        ({"jpeg_quality": 0}, r"\[record\] jpeg_quality = 0: use a whole number of at least 1"),
        ({"jpeg_quality": 101}, r"\[record\] jpeg_quality = 101: use at most 100"),
    ],
)
def test_a_bad_record_value_names_its_key(kwargs, message):
    with pytest.raises(ConfigError, match=message):
        RecordConfig(**kwargs)


def test_the_record_section_comes_from_the_file_and_reaches_the_recording(tmp_path):
    path = tmp_path / "m.toml"
    path.write_text('[record]\nframes = "jpeg"\njpeg_quality = 75\n', encoding="utf-8")
    assert load_config(path).record.options() == {"frames": "jpeg", "jpeg_quality": 75}
