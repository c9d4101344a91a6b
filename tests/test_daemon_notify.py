"""Notifier: real AF_UNIX datagram sockets standing in for systemd, bound in tmp_path (and one in
the abstract namespace); the watchdog's rate limit driven by a clock the test sets."""

import logging
import os
import socket
from collections.abc import Iterator
from pathlib import Path

import pytest

from navigation.daemon.notify import Notifier
from navigation.errors import DaemonError

LOGGER = "navigation.daemon.notify"


def bound(address: str) -> socket.socket:
    listener = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
    listener.bind(address)
    listener.settimeout(10)
    return listener


@pytest.fixture
def systemd(tmp_path: Path) -> Iterator[tuple[str, socket.socket]]:
    """``(NOTIFY_SOCKET, the socket systemd would read)``, a path in tmp_path."""
    path = str(tmp_path / "n.sock")
    listener = bound(path)
    yield path, listener
    listener.close()


def drain(listener: socket.socket) -> list[bytes]:
    """Every datagram waiting (a local datagram is queued before ``sendto`` returns)."""
    got = []
    listener.setblocking(False)
    try:
        while True:
            got.append(listener.recv(4096))
    except BlockingIOError:
        return got
    finally:
        listener.settimeout(10)


def test_ready_status_stopping_datagrams(systemd):
    address, listener = systemd
    with Notifier.from_environment({"NOTIFY_SOCKET": address}) as notifier:
        assert notifier.enabled
        assert notifier.watchdog_s is None
        notifier.ready("base and camera up")
        notifier.ready()
        notifier.status("trip 3: to María Núñez\nthen home")
        notifier.stopping()
        notifier.watchdog()  # no watchdog: nothing sent
    pid = os.getpid()
    assert drain(listener) == [
        f"READY=1\nSTATUS=base and camera up\nMAINPID={pid}".encode(),
        f"READY=1\nMAINPID={pid}".encode(),
        "STATUS=trip 3: to María Núñez then home".encode(),
        b"STOPPING=1",
    ]


def test_abstract_socket():
    name = f"mailbot-test-{os.getpid()}"
    listener = bound("\0" + name)
    try:
        with Notifier.from_environment({"NOTIFY_SOCKET": "@" + name}) as notifier:
            notifier.ready("up")
        assert listener.recv(4096) == f"READY=1\nSTATUS=up\nMAINPID={os.getpid()}".encode()
    finally:
        listener.close()


def test_watchdog_is_rate_limited(systemd):
    address, listener = systemd
    now = [0.0]
    sent_at = []
    with Notifier(address, watchdog_s=10.0, clock=lambda: now[0]) as notifier:
        # one datagram per 2.5 s (a quarter of the period) however often it is called
        for t in (0.0, 0.1, 1.0, 2.49, 2.5, 2.6, 4.99, 5.0, 100.0, 100.01):
            now[0] = t
            notifier.watchdog()
            sent_at += [t for d in drain(listener) if d == b"WATCHDOG=1"]
    assert sent_at == [0.0, 2.5, 5.0, 100.0]


@pytest.mark.parametrize(
    ("pid", "expected_s"), [(None, 10.0), ("own", 10.0), ("other", None)], ids=str
)
def test_watchdog_from_environment(systemd, pid, expected_s):
    address, listener = systemd
    environ = {"NOTIFY_SOCKET": address, "WATCHDOG_USEC": "10000000"}
    if pid is not None:
        environ["WATCHDOG_PID"] = str(os.getpid() if pid == "own" else os.getpid() + 1)
    with Notifier.from_environment(environ) as notifier:
        assert notifier.watchdog_s == expected_s
        notifier.watchdog()
    assert drain(listener) == ([b"WATCHDOG=1"] if expected_s else [])


def test_disabled_is_a_no_op(caplog):
    with caplog.at_level(logging.DEBUG, logger=LOGGER):
        notifier = Notifier.from_environment({"WATCHDOG_USEC": "10000000"})
        assert not notifier.enabled
        assert notifier.watchdog_s is None  # nobody to feed
        notifier.ready("up")
        notifier.status("x")
        notifier.watchdog()
        notifier.stopping()
        notifier.close()
        notifier.close()
    assert caplog.records == []


def test_nobody_listening_warns_once(tmp_path, caplog):
    address = str(tmp_path / "gone.sock")
    with caplog.at_level(logging.WARNING, logger=LOGGER), Notifier(address) as notifier:
        notifier.ready("up")
        notifier.status("still up")
        notifier.stopping()
    [record] = caplog.records
    assert record.levelno == logging.WARNING
    assert record.getMessage().startswith(f"cannot notify systemd at {address} (")


def test_full_queue_does_not_block_and_warns_once(systemd, caplog):
    address, listener = systemd  # never read: its queue fills up
    with caplog.at_level(logging.WARNING, logger=LOGGER), Notifier(address) as notifier:
        for i in range(5000):
            notifier.status(f"tick {i}")
    assert len(caplog.records) == 1
    assert "cannot notify systemd" in caplog.records[0].getMessage()
    assert 0 < len(drain(listener)) < 5000


def test_close_is_idempotent_and_silences(systemd):
    address, listener = systemd
    notifier = Notifier(address, watchdog_s=1.0)
    notifier.close()
    notifier.close()
    notifier.ready("up")
    notifier.watchdog()
    assert drain(listener) == []


@pytest.mark.parametrize(
    ("environ", "named"),
    [
        ({"NOTIFY_SOCKET": "relative/n.sock"}, "NOTIFY_SOCKET='relative/n.sock'"),
        ({"NOTIFY_SOCKET": "@"}, "NOTIFY_SOCKET='@'"),
        ({"NOTIFY_SOCKET": "vsock:2:1234"}, "NOTIFY_SOCKET='vsock:2:1234'"),
        ({"NOTIFY_SOCKET": "/run/n", "WATCHDOG_USEC": "ten"}, "WATCHDOG_USEC='ten'"),
        ({"NOTIFY_SOCKET": "/run/n", "WATCHDOG_USEC": "0"}, "WATCHDOG_USEC='0'"),
        ({"NOTIFY_SOCKET": "/run/n", "WATCHDOG_USEC": "-5"}, "WATCHDOG_USEC='-5'"),
        (
            {"NOTIFY_SOCKET": "/run/n", "WATCHDOG_USEC": "1000", "WATCHDOG_PID": "me"},
            "WATCHDOG_PID='me'",
        ),
    ],
)
def test_malformed_environment(environ, named):
    with pytest.raises(DaemonError) as caught:
        Notifier.from_environment(environ)
    assert str(caught.value).startswith(named)


@pytest.mark.parametrize("watchdog_s", [0.0, -1.0, float("nan")])
def test_bad_watchdog_period(watchdog_s):
    with pytest.raises(DaemonError, match="positive number of seconds"):
        Notifier("/run/n", watchdog_s=watchdog_s)
