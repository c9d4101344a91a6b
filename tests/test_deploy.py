"""The files in deploy/: the systemd unit (parsed line by line, as systemd reads it, and checked
by ``systemd-analyze verify`` where it is installed) and the udev rule that names the base's
serial adapter /dev/mbase."""

import re
import shlex
import shutil
import subprocess
from pathlib import Path

import pytest

DEPLOY = Path(__file__).resolve().parent.parent / "deploy"
UNIT = DEPLOY / "mailbot.service"
RULES = DEPLOY / "99-mbase.rules"

# keys that systemd lets a unit give more than once (each line adds to the list)
REPEATABLE = {"After", "DeviceAllow", "Environment"}


def logical_lines(text: str) -> list[tuple[int, str]]:
    """``(first line number, line)`` of each line that is not blank or a comment, with lines
    ending in a backslash joined to the next, as systemd joins them."""
    out: list[tuple[int, str]] = []
    pending: tuple[int, str] | None = None
    for number, raw in enumerate(text.splitlines(), 1):
        line = raw.strip()
        if pending is None and (not line or line[0] in "#;"):
            continue
        start, sofar = pending if pending is not None else (number, "")
        if line.endswith("\\"):
            pending = (start, sofar + line[:-1] + " ")
        else:
            pending = None
            out.append((start, sofar + line))
    assert pending is None, f"{UNIT}: the last line ends in a backslash"
    return out


def parse_unit(text: str) -> dict[str, list[tuple[str, str]]]:
    """Section name -> its ``(key, value)`` assignments in order (repeated keys kept)."""
    sections: dict[str, list[tuple[str, str]]] = {}
    current = None
    for number, line in logical_lines(text):
        if match := re.fullmatch(r"\[(\w+)\]", line):
            current = sections.setdefault(match[1], [])
            continue
        match = re.fullmatch(r"([A-Za-z]+)=(.*)", line)
        assert match, f"{UNIT}:{number}: neither a section, a Key=value nor a comment: {line!r}"
        assert current is not None, f"{UNIT}:{number}: {line!r} before any [Section]"
        current.append((match[1], match[2].strip()))
    return sections


@pytest.fixture(scope="module")
def unit() -> dict[str, list[tuple[str, str]]]:
    return parse_unit(UNIT.read_text(encoding="utf-8"))


def values(unit: dict[str, list[tuple[str, str]]], section: str, key: str) -> list[str]:
    return [v for k, v in unit.get(section, []) if k == key]


def one(unit: dict[str, list[tuple[str, str]]], section: str, key: str) -> str:
    found = values(unit, section, key)
    assert len(found) == 1, f"[{section}] {key}= given {len(found)} times: {found}"
    return found[0]


def test_sections_and_keys_given_once(unit):
    assert set(unit) == {"Unit", "Service", "Install"}
    for section, items in unit.items():
        keys = [k for k, _ in items if k not in REPEATABLE]
        assert len(keys) == len(set(keys)), f"[{section}] repeats a key: {sorted(keys)}"


@pytest.mark.parametrize(
    ("key", "value"),
    [
        ("Type", "notify"),
        ("NotifyAccess", "main"),
        ("WatchdogSec", "10"),
        ("Restart", "on-failure"),
        ("RestartSec", "2"),
        ("TimeoutStopSec", "5"),
        ("User", "mailbot"),
        ("Group", "mailbot"),
        ("StateDirectory", "mailbot"),
        ("ConfigurationDirectory", "mailbot"),
        ("LimitRTPRIO", "1"),
        ("ProtectSystem", "strict"),
        ("ProtectHome", "yes"),
        ("PrivateTmp", "yes"),
        ("NoNewPrivileges", "yes"),
        ("ProtectKernelTunables", "yes"),
        ("ProtectKernelModules", "yes"),
        ("ProtectControlGroups", "yes"),
        ("LockPersonality", "yes"),
        ("DevicePolicy", "closed"),
    ],
)
def test_service_key(unit, key, value):
    assert one(unit, "Service", key) == value


def test_groups_address_families_and_devices(unit):
    assert one(unit, "Service", "SupplementaryGroups").split() == ["dialout", "video"]
    families = one(unit, "Service", "RestrictAddressFamilies").split()
    assert sorted(families) == ["AF_INET", "AF_INET6", "AF_UNIX"]
    assert values(unit, "Service", "DeviceAllow") == [
        "/dev/mbase rw",
        "char-ttyUSB rw",
        "char-video4linux rw",
    ]
    # SCHED_RR for the driver's writer needs real-time scheduling left allowed
    assert values(unit, "Service", "RestrictRealtime") in ([], ["no"])


def test_exec_start_and_configuration(unit):
    argv = shlex.split(one(unit, "Service", "ExecStart"))
    assert argv[:2] == ["/opt/mailbot/.venv/bin/mailbot", "serve"]
    options = dict(zip(argv[2::2], argv[3::2], strict=True))
    state = Path("/var/lib") / one(unit, "Service", "StateDirectory")
    assert options == {
        "--port": "/dev/mbase",
        "--camera": "/dev/video0",
        "--db": str(state / "mailbot.db"),
        "--runs": str(state / "runs"),
        "--map": "/etc/mailbot/map.toml",
        "--camera-model": "/etc/mailbot/camera.json",
    }
    config = Path("/etc") / one(unit, "Service", "ConfigurationDirectory")
    assert values(unit, "Service", "Environment") == [f"MAILBOT_CONFIG={config / 'mailbot.toml'}"]


def test_unit_and_install(unit):
    # the daemon waits for the base itself: the unit is not tied to the device
    for key in ("After", "BindsTo", "Requires", "Wants"):
        assert not any("dev-mbase" in v for v in values(unit, "Unit", key)), key
    assert one(unit, "Install", "WantedBy") == "multi-user.target"


def test_systemd_analyze_verify(tmp_path):
    analyze = shutil.which("systemd-analyze")
    if analyze is None:
        pytest.skip("systemd-analyze is not installed (apt-get install systemd)")
    # ExecStart must name an executable that exists here: /bin/true, with the rest as written
    text = UNIT.read_text(encoding="utf-8")
    joined = re.sub(r"\\\n\s*", " ", text)
    copy = tmp_path / "mailbot.service"
    copy.write_text(
        re.sub(r"(?m)^ExecStart=.*$", "ExecStart=/bin/true", joined, count=1), encoding="utf-8"
    )
    done = subprocess.run(
        [analyze, "verify", "--man=no", str(copy)],
        capture_output=True,
        text=True,
        timeout=60,
        check=False,
    )
    if done.returncode != 0 and "mailbot" not in done.stderr:
        pytest.skip(f"systemd-analyze verify does not work here: {done.stderr.strip()[:200]}")
    # a key systemd does not know or a value it cannot parse is only a warning on stderr
    about_us = [line for line in done.stderr.splitlines() if "mailbot" in line]
    assert done.returncode == 0, done.stderr
    assert about_us == []


# --- the udev rule -------------------------------------------------------------------------

ITEM = re.compile(r'\s*([A-Z]+(?:\{[A-Za-z_]+\})?)\s*(==|!=|\+=|-=|:=|=)\s*"([^"]*)"\s*')


def rule_items(line: str) -> list[tuple[str, str, str]]:
    """``(key, operator, value)`` of each comma-separated item of a rule line; AssertionError
    when any part of the line is not such an item."""
    items = []
    position = 0
    while True:
        match = ITEM.match(line, position)
        assert match, f"{RULES}: malformed item at {line[position:]!r}"
        items.append((match[1], match[2], match[3]))
        position = match.end()
        if position == len(line):
            return items
        assert line[position] == ",", f"{RULES}: expected a comma at {line[position:]!r}"
        position += 1


def test_rule_parser_rejects_malformed_items():
    assert rule_items('A=="1", B{c}+="2"') == [("A", "==", "1"), ("B{c}", "+=", "2")]
    for bad in ('A=="1" B="2"', "A==1", 'A=="1",', 'A=="1", junk'):
        with pytest.raises(AssertionError):
            rule_items(bad)


def test_udev_rule():
    text = RULES.read_text(encoding="utf-8")
    rules = []
    for line in text.splitlines():
        if line.strip() and not line.lstrip().startswith("#"):
            rules.append(rule_items(line))
    assert rules == [
        [
            ("SUBSYSTEM", "==", "tty"),
            ("ATTRS{idVendor}", "==", "0403"),
            ("ATTRS{idProduct}", "==", "6001"),
            ("GROUP", "=", "dialout"),
            ("MODE", "=", "0660"),
            ("SYMLINK", "+=", "mbase"),
        ]
    ]
    assert "udevadm info -a -n /dev/ttyUSB0" in text
