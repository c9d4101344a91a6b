"""SIGINT, SIGTERM and SIGHUP end a command the same way: STOP on the wire, then exit with
128 + the signal's number. Measured at an independent board: a simulated board in this test's
process, which `mailbot base drive` in another process drives over its pty."""

import signal
import subprocess
import sys
import types

import pytest
from waiting import wait_until

from mbase_driver import SimBoardConfig, SimulatedBoard
from mbase_driver.codec import Stop
from navigation.cli.main import main
from navigation.cli.signals import Terminated

# the console script's code, run from this tree (whatever `mailbot` is installed)
MAILBOT = (sys.executable, "-m", "navigation.cli.entry")


def _drive(port: str) -> subprocess.Popen:
    return subprocess.Popen(
        [*MAILBOT, "base", "drive", "--port", port, "--speed", "0.2", "--for", "60"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM, signal.SIGHUP])
def test_a_signal_stops_the_base_before_the_command_exits(sig):
    with SimulatedBoard(SimBoardConfig()) as board:
        drive = _drive(board.port)
        try:
            wait_until(lambda: board.moving, 30.0, what="the base driven by `mailbot base drive`")
            sent_at = len(board.received())
            drive.send_signal(sig)
            _, err = drive.communicate(timeout=30)
        finally:
            drive.kill()
        after = [r.command for r in board.received()[sent_at:]]
        assert drive.returncode == 128 + sig, err
        assert Stop() in after, after
        wait_until(lambda: not board.moving, 5.0, what="the wheels at rest after the STOP")
    assert err.startswith("error: ") and "Traceback" not in err
    assert ("interrupted" if sig == signal.SIGINT else signal.Signals(sig).name) in err


def test_terminated_unwinds_as_ctrl_c_does(monkeypatch, capsys):
    def handler(args):
        raise Terminated(signal.SIGTERM)

    monkeypatch.setattr(sys.modules["navigation.cli.main"], "_config_show", handler)
    assert main(["config"]) == 128 + signal.SIGTERM
    assert capsys.readouterr().err == "error: terminated by SIGTERM\n"
    assert issubclass(Terminated, KeyboardInterrupt)


def test_main_leaves_the_signal_handlers_as_it_found_them():
    before = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)}
    with pytest.raises(SystemExit):
        main(["--help"])
    assert main(["mission", "diagram", "--out", "/dev/null"]) == 0
    assert {s: signal.getsignal(s) for s in before} == before


def test_a_signal_while_the_command_imports_ends_it_with_the_signals_exit_code(monkeypatch, capsys):
    # the console script installs the handlers first; a signal landing in the import of the
    # command's modules is raised there, as the handler raises it
    from navigation.cli import entry

    class Importing(types.ModuleType):
        def __getattr__(self, name):
            raise Terminated(signal.SIGTERM)

    monkeypatch.setitem(sys.modules, "navigation.cli.main", Importing("navigation.cli.main"))
    assert entry.main(["config"]) == 128 + signal.SIGTERM
    assert capsys.readouterr().err == "error: terminated by SIGTERM\n"


def test_the_console_script_handles_the_signals_before_it_imports_the_command():
    # what the console script runs first: entry's module level imports the handlers only
    code = (
        "import sys, navigation.cli.entry\n"
        "print(sorted(m for m in sys.modules if m.startswith('navigation')))\n"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True
    ).stdout
    ours = ["navigation", "navigation._lazy", "navigation.cli"]
    assert out.strip() == str([*ours, "navigation.cli.entry", "navigation.cli.signals"])


_SWALLOWED = """
import os, signal, sys
from navigation.cli.signals import handled, report

class Dropper:
    def __del__(self):
        os.kill(os.getpid(), signal.SIGTERM)  # lands while Python runs this finaliser
        for _ in range(100000):
            pass

with handled():
    try:
        Dropper()  # freed at once: the signal's exception is raised inside __del__
        print("past the finaliser", flush=True)
        while True:
            pass
    except KeyboardInterrupt as err:
        sys.exit(report(err))
"""


def test_a_signal_raised_where_python_ignores_exceptions_is_raised_again():
    # an exception in a finaliser or a weakref's callback is printed and dropped by Python; the
    # signal must still end the command (once it had set SIG_IGN, nothing else would)
    done = subprocess.run(
        [sys.executable, "-c", _SWALLOWED], capture_output=True, text=True, timeout=60
    )
    assert done.returncode == 128 + signal.SIGTERM, done.stderr
    assert done.stderr.endswith("error: terminated by SIGTERM\n")
    assert "Exception ignored" not in done.stderr
