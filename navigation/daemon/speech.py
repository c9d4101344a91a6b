"""Announcements: the robot says who the mail is for, through espeak-ng, without holding anyone up.

At a door the daemon calls :meth:`Announcer.say` ("Correo para María Núñez"); the text goes on a
queue and the thread ``mailbot-speech`` runs espeak-ng for it, to the speaker or, in simulation,
to a WAV file. ``say`` never waits and never raises, so the control loop goes on while the robot
speaks, and a robot without espeak-ng, without a sound card or with a voice espeak-ng does not
know still delivers its mail: each such fault is logged once as a warning, and the texts are
logged instead of spoken::

    with Announcer("es") as announcer:
        announcer.say("Correo para María Núñez", on_done=lambda text, wav: ...)
        announcer.say("Correo para Ana Gil", wav_path=run / "door-2.wav")

``on_done(text, wav_path)`` is called from the speech thread once a text was dealt with (spoken,
written, or only logged because espeak-ng could not say it); ``wav_path`` is the WAV file written,
or None when nothing was written. :attr:`Announcer.spoken` keeps the same pairs, in order.

The text is passed to espeak-ng as one argument, never through a shell, and as UTF-8 (``-b 1``)
whatever the locale, so names with Ñ and accents are said as written; ``--`` before it keeps a
text that starts with "-" from being read as an option.
"""

import collections
import logging
import shutil
import subprocess
import threading
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from types import TracebackType

from navigation.errors import UsageError

__all__ = ["Announcer"]

logger = logging.getLogger(__name__)

OnDone = Callable[[str, Path | None], None]

# texts waiting to be said beyond this many are dropped (with a warning): a robot that speaks
# slower than it is asked to must not pile up minutes of stale announcements
_MAX_PENDING = 32


@dataclass(frozen=True)
class _Request:
    text: str
    wav_path: Path | None
    on_done: OnDone | None


class Announcer:
    """Says texts through espeak-ng on its own thread (see the module docstring).

    Args:
        voice: the espeak-ng voice (``espeak-ng --voices`` lists them), e.g. ``es``, ``es-419``.
        program: the espeak-ng executable, a name looked up on ``PATH`` or a path.
        speaker: whether texts without a WAV path are played on the speaker; False (a robot
            without a sound card, a test) only logs them.
        timeout_s: the longest one run of espeak-ng may take before it is killed, seconds.

    Raises:
        UsageError: a voice that is empty or not one word, or a timeout that is not positive.
    """

    def __init__(
        self,
        voice: str = "es",
        *,
        program: str = "espeak-ng",
        speaker: bool = True,
        timeout_s: float = 30.0,
    ) -> None:
        if not voice or voice.startswith("-") or any(c.isspace() for c in voice):
            raise UsageError(
                f"voice {voice!r}: give an espeak-ng voice name such as es or es-419 "
                "(`espeak-ng --voices` lists them)"
            )
        if not timeout_s > 0:
            raise UsageError(f"timeout_s = {timeout_s!r}: give a positive number of seconds")
        self.voice = voice
        self.program = program
        self.speaker = speaker
        self._timeout_s = float(timeout_s)
        self._cond = threading.Condition()
        self._pending: collections.deque[_Request] = collections.deque()
        self._stopped = False
        self._thread: threading.Thread | None = None
        self._proc: subprocess.Popen[bytes] | None = None
        self._spoken: list[tuple[str, Path | None]] = []
        # the thread's own state: where the program is (None: not looked up yet), whether it is
        # missing, and the faults already warned about (each is warned about once)
        self._resolved: str | None = None
        self._missing = False
        self._warned: set[str] = set()

    # --- life cycle ----------------------------------------------------------------------

    def start(self) -> "Announcer":
        """Start the thread ``mailbot-speech`` (idempotent); texts said before are said now.

        Returns:
            This announcer.

        Raises:
            UsageError: the announcer was stopped (make a new one).
        """
        with self._cond:
            if self._stopped:
                raise UsageError("this Announcer was stopped: make a new one to speak again")
            if self._thread is None:
                thread = threading.Thread(target=self._run, name="mailbot-speech", daemon=True)
                thread.start()
                self._thread = thread
        return self

    def stop(self, timeout_s: float = 2.0) -> None:
        """Stop speaking: texts not yet said are dropped (logged at debug level), a run of
        espeak-ng under way is killed, and the thread is joined for at most ``timeout_s``.
        Idempotent; texts said afterwards are dropped too.

        Args:
            timeout_s: the longest wait for the thread, seconds.
        """
        with self._cond:
            self._stopped = True
            dropped = list(self._pending)
            self._pending.clear()
            proc, thread = self._proc, self._thread
            self._cond.notify_all()
        for request in dropped:
            logger.debug("announcement dropped at stop: %s", request.text)
        if proc is not None and proc.poll() is None:
            proc.kill()  # does nothing for a child the thread has reaped meanwhile
        if thread is not None and thread is not threading.current_thread():
            thread.join(timeout_s)
            if thread.is_alive():
                logger.warning("the speech thread did not end within %.1f s of stop()", timeout_s)

    def __enter__(self) -> "Announcer":
        return self.start()

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.stop()

    # --- speaking ------------------------------------------------------------------------

    def say(self, text: str, wav_path: Path | None = None, on_done: OnDone | None = None) -> None:
        """Queue ``text`` to be said; returns at once and never raises.

        Args:
            text: what to say, any Unicode, passed to espeak-ng as it is.
            wav_path: a WAV file to write the speech to instead of playing it (simulation).
            on_done: called from the speech thread as ``on_done(text, wav_path)`` once the text
                was dealt with; ``wav_path`` is None when no file was written (the speaker, or
                espeak-ng could not run). Not called for a text dropped by :meth:`stop`.
        """
        request = _Request(str(text), None if wav_path is None else Path(wav_path), on_done)
        with self._cond:
            if self._stopped:
                logger.debug("announcement dropped, the announcer is stopped: %s", request.text)
                return
            if len(self._pending) >= _MAX_PENDING:
                logger.warning(
                    "%d announcements wait to be said: dropped %r", _MAX_PENDING, request.text
                )
                return
            self._pending.append(request)
            self._cond.notify_all()

    @property
    def spoken(self) -> tuple[tuple[str, Path | None], ...]:
        """``(text, wav_path or None)`` of every text dealt with so far, in order (as passed to
        ``on_done``)."""
        with self._cond:
            return tuple(self._spoken)

    # --- the thread ----------------------------------------------------------------------

    def _run(self) -> None:
        while True:
            with self._cond:
                while not self._pending and not self._stopped:
                    self._cond.wait()
                if self._stopped:
                    return
                request = self._pending.popleft()
            try:
                done, wav = self._speak(request)
            except Exception:  # a bug here must not end the thread: say so, go on
                logger.exception("announcement %r failed", request.text)
                done, wav = True, None
            if done:
                self._finish(request, wav)

    def _finish(self, request: _Request, wav: Path | None) -> None:
        with self._cond:
            self._spoken.append((request.text, wav))
        if request.on_done is not None:
            try:
                request.on_done(request.text, wav)
            except Exception:
                logger.exception("on_done for the announcement %r raised", request.text)

    def _speak(self, request: _Request) -> tuple[bool, Path | None]:
        """Say one text. Returns whether it was dealt with (False: stop() cut it short) and the
        WAV file written, if any."""
        if request.wav_path is None and not self.speaker:
            logger.info("announcement (speaker off): %s", request.text)
            return True, None
        program = self._program()
        outcome = None if program is None else self._execute(program, request)
        if outcome is None:
            logger.info("announcement (not spoken): %s", request.text)
            return True, None
        returncode, stderr = outcome
        with self._cond:
            stopped = self._stopped
        if stopped:
            logger.debug("announcement cut short by stop: %s", request.text)
            self._unlink(request.wav_path)
            return False, None
        said = _first_line(stderr)
        because = f" ({said})" if said else ""
        if returncode != 0:
            self._unlink(request.wav_path)
            self._warn(
                f"{program} -v {self.voice} failed with exit code {returncode}{because}; check "
                "the voice (`espeak-ng --voices` lists them); announcements are only logged"
            )
            logger.info("announcement (not spoken): %s", request.text)
            return True, None
        if request.wav_path is not None:
            if not _written(request.wav_path):
                self._warn(
                    f"{program} wrote no WAV file to {request.wav_path}{because}; check that "
                    "its folder exists and is writable"
                )
                logger.info("announcement (not written): %s", request.text)
                return True, None
            logger.info("announcement written to %s: %s", request.wav_path, request.text)
            return True, request.wav_path
        if said:  # exit code 0 and no sound: how espeak-ng reports a missing sound card
            self._warn(f"{program} played an announcement but wrote on stderr: {said}")
        logger.info("announcement: %s", request.text)
        return True, None

    def _execute(self, program: str, request: _Request) -> tuple[int, bytes] | None:
        """Run espeak-ng for one text: its exit code and stderr, or None when it could not be
        run or took too long (warned about). A run under way when stop() comes is killed."""
        command = [program, "-v", self.voice, "-b", "1"]
        if request.wav_path is not None:
            self._unlink(request.wav_path)  # so that a stale file is never taken for this one
            command += ["-w", str(request.wav_path)]
        command += ["--", request.text.encode("utf-8", "replace")]
        try:
            proc = subprocess.Popen(
                command, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE, stderr=subprocess.PIPE
            )
        except FileNotFoundError:  # removed since it was looked up
            self._missing = True
            self._warn_missing()
            return None
        except OSError as err:
            self._warn(f"{program} cannot be run ({err.strerror}); check that it is executable")
            return None
        with self._cond:
            self._proc = proc
            stopped = self._stopped
        if stopped:  # stop() came while the process was starting, and did not see it
            proc.kill()
        try:
            _, stderr = proc.communicate(timeout=self._timeout_s)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.communicate()
            self._unlink(request.wav_path)
            self._warn(
                f"{program} took longer than {self._timeout_s:g} s to say a text and was killed"
            )
            return None
        finally:
            with self._cond:
                self._proc = None
        return proc.returncode, stderr

    def _program(self) -> str | None:
        """The program's path, or None when it is missing (warned about once)."""
        if self._missing:
            return None
        if self._resolved is None:
            self._resolved = shutil.which(self.program)
            if self._resolved is None:
                self._missing = True
                self._warn_missing()
        return self._resolved

    def _warn_missing(self) -> None:
        self._warn(
            f"{self.program} is not installed: announcements are not spoken; "
            "apt-get install espeak-ng"
        )

    def _warn(self, message: str) -> None:
        """Warn about a fault once; again only at debug level."""
        if message in self._warned:
            logger.debug("%s", message)
        else:
            self._warned.add(message)
            logger.warning("%s", message)

    @staticmethod
    def _unlink(path: Path | None) -> None:
        """Remove a WAV file a failed or killed run may have left half-written."""
        if path is not None:
            try:
                path.unlink(missing_ok=True)
            except OSError as err:
                logger.debug("cannot remove %s: %s", path, err.strerror)


def _first_line(output: bytes) -> str:
    """The first non-blank line of a program's output, decoded ("" when there is none)."""
    for line in output.decode("utf-8", "replace").splitlines():
        if line.strip():
            return line.strip()
    return ""


def _written(path: Path) -> bool:
    """Whether ``path`` is a file with something in it."""
    try:
        return path.stat().st_size > 0
    except OSError:
        return False
