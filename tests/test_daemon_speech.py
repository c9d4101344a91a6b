"""Announcer: real espeak-ng writing WAV files, and stand-in programs (real processes, small
Python scripts) for what espeak-ng does not do on demand: record its argument list, hang, write
on stderr and exit 0."""

import json
import logging
import shutil
import sys
import threading
import time
import wave
from pathlib import Path

import pytest

from navigation.daemon.speech import Announcer
from navigation.errors import UsageError
from tests.waiting import wait_until

LOGGER = "navigation.daemon.speech"
NAME = "Correo para María Núñez"

needs_espeak = pytest.mark.skipif(
    shutil.which("espeak-ng") is None,
    reason="espeak-ng is not installed (apt-get install espeak-ng; make setup as root does)",
)


class Heard:
    """An ``on_done`` that keeps what it was called with, safe to read from the test."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self.calls: list[tuple[str, Path | None, str]] = []

    def __call__(self, text: str, wav: Path | None) -> None:
        with self._lock:
            self.calls.append((text, wav, threading.current_thread().name))

    def count(self) -> int:
        with self._lock:
            return len(self.calls)


def program(tmp_path: Path, body: str) -> Path:
    """An executable Python script standing in for espeak-ng."""
    path = tmp_path / "fake-espeak"
    path.write_text(f"#!{sys.executable}\nimport json, os, sys, time\n{body}\n", encoding="utf-8")
    path.chmod(0o755)
    return path


def warnings_of(caplog: pytest.LogCaptureFixture) -> list[str]:
    return [r.getMessage() for r in caplog.records if r.levelno == logging.WARNING]


@needs_espeak
def test_writes_a_spanish_wav_file(tmp_path):
    wav = tmp_path / "door.wav"
    heard = Heard()
    with Announcer("es") as announcer:
        announcer.say(NAME, wav_path=wav, on_done=heard)
        wait_until(lambda: heard.count() == 1, 30, what="on_done for the WAV")
        assert announcer.spoken == ((NAME, wav),)
    assert heard.calls == [(NAME, wav, "mailbot-speech")]
    header = wav.read_bytes()[:12]
    assert header[:4] == b"RIFF"
    assert header[8:12] == b"WAVE"
    with wave.open(str(wav), "rb") as w:
        assert w.getframerate() > 8000
        assert w.getnframes() / w.getframerate() > 0.3


@needs_espeak
def test_unknown_voice_warns_and_goes_on(tmp_path, caplog):
    heard = Heard()
    with caplog.at_level(logging.WARNING, logger=LOGGER), Announcer("xx-nonexistent") as a:
        a.say(NAME, wav_path=tmp_path / "x.wav", on_done=heard)
        a.say(NAME, wav_path=tmp_path / "y.wav", on_done=heard)
        wait_until(lambda: heard.count() == 2, 30, what="on_done after the failing runs")
    assert [c[:2] for c in heard.calls] == [(NAME, None), (NAME, None)]
    [message] = warnings_of(caplog)  # the same fault twice: one warning
    assert "-v xx-nonexistent" in message
    assert "exit code 1" in message
    assert "voice does not exist" in message  # the first line of espeak-ng's stderr
    assert not (tmp_path / "x.wav").exists()


@needs_espeak
def test_wav_in_a_missing_folder_warns(tmp_path, caplog):
    heard = Heard()
    wav = tmp_path / "no-such-folder" / "door.wav"
    with caplog.at_level(logging.WARNING, logger=LOGGER), Announcer("es") as a:
        a.say(NAME, wav_path=wav, on_done=heard)
        wait_until(lambda: heard.count() == 1, 30, what="on_done")
    assert heard.calls[0][:2] == (NAME, None)
    [message] = warnings_of(caplog)
    assert f"wrote no WAV file to {wav}" in message


def test_missing_program_warns_once(caplog):
    heard = Heard()
    with (
        caplog.at_level(logging.INFO, logger=LOGGER),
        Announcer("es", program="espeak-ng-missing-x") as announcer,
    ):
        announcer.say("uno", on_done=heard)
        announcer.say("dos", on_done=heard)
        wait_until(lambda: heard.count() == 2, 10, what="on_done without the program")
        assert announcer.spoken == (("uno", None), ("dos", None))
    assert [c[:2] for c in heard.calls] == [("uno", None), ("dos", None)]
    assert warnings_of(caplog) == [
        "espeak-ng-missing-x is not installed: announcements are not spoken; "
        "apt-get install espeak-ng"
    ]
    infos = [r.getMessage() for r in caplog.records if r.levelno == logging.INFO]
    assert infos == ["announcement (not spoken): uno", "announcement (not spoken): dos"]


def test_arguments_are_passed_as_they_are(tmp_path):
    record = tmp_path / "argv.json"
    fake = program(
        tmp_path,
        f"args = [os.fsencode(a).decode('utf-8') for a in sys.argv[1:]]\n"
        f"open({str(record)!r}, 'w', encoding='utf-8').write(json.dumps(args))\n"
        "open(args[args.index('-w') + 1], 'wb').write(b'RIFF')",
    )
    text = "-w /etc/x ÑÁÉ ‘María’ 中文"  # an option lookalike first, then letters beyond Latin-1
    wav = tmp_path / "out.wav"
    heard = Heard()
    with Announcer("es-419", program=str(fake)) as announcer:
        announcer.say(text, wav_path=wav, on_done=heard)
        wait_until(lambda: heard.count() == 1, 20, what="on_done from the stand-in")
    assert heard.calls[0][:2] == (text, wav)
    argv = ["-v", "es-419", "-b", "1", "-w", str(wav), "--", text]
    assert json.loads(record.read_text(encoding="utf-8")) == argv


def test_speaker_arguments_and_stderr_warning(tmp_path, caplog):
    record = tmp_path / "argv.json"
    fake = program(
        tmp_path,
        f"open({str(record)!r}, 'w', encoding='utf-8').write(json.dumps("
        "sys.argv[1:]))\nsys.stderr.write('\\nALSA lib pcm.c: Unknown PCM default\\nmore\\n')",
    )
    heard = Heard()
    with caplog.at_level(logging.WARNING, logger=LOGGER), Announcer(program=str(fake)) as a:
        a.say("hola", on_done=heard)
        wait_until(lambda: heard.count() == 1, 20, what="on_done from the speaker")
    assert heard.calls[0][:2] == ("hola", None)
    assert json.loads(record.read_text(encoding="utf-8")) == ["-v", "es", "-b", "1", "--", "hola"]
    assert warnings_of(caplog) == [
        f"{fake} played an announcement but wrote on stderr: ALSA lib pcm.c: Unknown PCM default"
    ]


def test_speaker_off_runs_nothing(caplog):
    heard = Heard()
    with (
        caplog.at_level(logging.INFO, logger=LOGGER),
        Announcer(program="espeak-ng-missing-x", speaker=False) as announcer,
    ):
        announcer.say(NAME, on_done=heard)
        wait_until(lambda: heard.count() == 1, 10, what="on_done with the speaker off")
    assert heard.calls[0][:2] == (NAME, None)
    assert warnings_of(caplog) == []  # the program was not even looked for
    assert f"announcement (speaker off): {NAME}" in caplog.text


def test_a_run_that_hangs_is_killed(tmp_path, caplog):
    fake = program(tmp_path, "time.sleep(60)")
    heard = Heard()
    with (
        caplog.at_level(logging.WARNING, logger=LOGGER),
        Announcer(program=str(fake), timeout_s=0.5) as announcer,
    ):
        announcer.say("hola", wav_path=tmp_path / "x.wav", on_done=heard)
        wait_until(lambda: heard.count() == 1, 20, what="on_done after the timeout")
    assert heard.calls[0][:2] == ("hola", None)
    assert warnings_of(caplog) == [f"{fake} took longer than 0.5 s to say a text and was killed"]


def test_program_that_cannot_be_run_warns(tmp_path, caplog):
    fake = tmp_path / "not-a-program"
    fake.write_bytes(b"\x00\x01 not an executable format")
    fake.chmod(0o755)
    heard = Heard()
    with caplog.at_level(logging.WARNING, logger=LOGGER), Announcer(program=str(fake)) as a:
        a.say("hola", on_done=heard)
        wait_until(lambda: heard.count() == 1, 10, what="on_done")
    assert heard.calls[0][:2] == ("hola", None)
    [message] = warnings_of(caplog)
    assert message.startswith(f"{fake} cannot be run (")


def test_stop_kills_the_run_and_drops_pending_texts(tmp_path, caplog):
    started = tmp_path / "started"
    fake = program(tmp_path, f"open({str(started)!r}, 'w').close()\ntime.sleep(60)")
    heard = Heard()
    announcer = Announcer(program=str(fake)).start()
    announcer.say("primero", on_done=heard)
    wait_until(started.exists, 20, what="the stand-in to start")
    with caplog.at_level(logging.DEBUG, logger=LOGGER):
        announcer.say("segundo", on_done=heard)
        before = time.monotonic()
        announcer.stop(timeout_s=10)
        took_s = time.monotonic() - before
        announcer.stop()  # again: nothing more happens
        announcer.say("tercero", on_done=heard)
    assert took_s < 10  # the 60 s run was killed, not waited for
    assert not any(t.name == "mailbot-speech" and t.is_alive() for t in threading.enumerate())
    assert heard.calls == []
    assert announcer.spoken == ()
    assert "announcement dropped at stop: segundo" in caplog.text
    assert "announcement cut short by stop: primero" in caplog.text
    assert "announcement dropped, the announcer is stopped: tercero" in caplog.text
    assert warnings_of(caplog) == []


def test_too_many_pending_texts_are_dropped(tmp_path, caplog):
    started = tmp_path / "started"
    fake = program(tmp_path, f"open({str(started)!r}, 'w').close()\ntime.sleep(60)")
    with Announcer(program=str(fake)) as announcer:
        announcer.say("en curso")
        wait_until(started.exists, 20, what="the stand-in to start")
        with caplog.at_level(logging.WARNING, logger=LOGGER):
            for i in range(33):
                announcer.say(f"texto {i}")
    assert warnings_of(caplog) == ["32 announcements wait to be said: dropped 'texto 32'"]


def test_thread_name_and_texts_said_before_start(tmp_path):
    heard = Heard()
    announcer = Announcer(program="espeak-ng-missing-x")
    announcer.say("antes", on_done=heard)  # queued: said once started
    assert announcer.start() is announcer
    assert announcer.start() is announcer  # idempotent: one thread
    try:
        wait_until(lambda: heard.count() == 1, 10, what="on_done after start")
        names = [t.name for t in threading.enumerate()]
        assert names.count("mailbot-speech") == 1
    finally:
        announcer.stop()
    assert heard.calls == [("antes", None, "mailbot-speech")]
    with pytest.raises(UsageError, match="make a new one"):
        announcer.start()


def test_on_done_that_raises_is_logged_and_speech_goes_on(caplog):
    heard = Heard()

    def broken(text: str, wav: Path | None) -> None:
        raise RuntimeError("the listener is broken")

    with (
        caplog.at_level(logging.ERROR, logger=LOGGER),
        Announcer(program="espeak-ng-missing-x") as announcer,
    ):
        announcer.say("uno", on_done=broken)
        announcer.say("dos", on_done=heard)
        wait_until(lambda: heard.count() == 1, 10, what="the next on_done")
    [record] = [r for r in caplog.records if r.levelno == logging.ERROR]
    assert record.getMessage() == "on_done for the announcement 'uno' raised"
    assert record.exc_info is not None
    assert announcer.spoken == (("uno", None), ("dos", None))


@pytest.mark.parametrize("voice", ["", "-w", "es es"])
def test_bad_voice(voice):
    with pytest.raises(UsageError, match="espeak-ng --voices"):
        Announcer(voice)


@pytest.mark.parametrize("timeout_s", [0, -1.0, float("nan")])
def test_bad_timeout(timeout_s):
    with pytest.raises(UsageError, match="positive number of seconds"):
        Announcer(timeout_s=timeout_s)
