"""Serial ports opened by URL, with errors that say what to do.

``/dev/ttyUSB0`` or a pty path, and every URL pyserial's ``serial_for_url`` knows (``loop://``,
``socket://host:port``, ``spy://...``), are opened as they are. A few schemes are served in this
process instead, through :data:`URL_HANDLERS` (scheme -> module and opener, imported on first
use, like pyserial's ``protocol_handler_packages``): ``sim://`` starts a simulated board, whose
pty is then opened here like any device. :func:`resolve_url` applies the table;
:func:`open_port` opens what it gives. The line is 8N1, raw, without flow control.

A device (a path) is opened with non-blocking writes, written with :func:`write_all`.
pyserial's blocking write waits after every ``os.write``, until ``select`` says the port is
writable again, even when every byte was taken; on a loaded machine that wait held the writer
thread, and the STOP queued behind it, for up to 340 ms on a pty. Non-blocking, a write
returns as soon as the kernel has the bytes.
"""

import errno
import importlib
import os
import pkgutil
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import NoReturn, Protocol

import serial

from mbase_driver.clock import Clock
from mbase_driver.config import SimBoardConfig
from mbase_driver.errors import PortError

__all__ = [
    "URL_HANDLERS",
    "Endpoint",
    "PortServer",
    "known_schemes",
    "open_port",
    "port_holders",
    "resolve_url",
    "write_all",
]


class PortServer(Protocol):
    """What serves a port in this process (the simulated board behind ``sim://``)."""

    def stop(self, timeout_s: float = 2.0) -> None:
        """Stop serving and release the port (idempotent)."""


@dataclass(frozen=True)
class Endpoint:
    """What a URL resolves to.

    Attributes:
        port_url: what :func:`open_port` opens, again on every reconnect.
        server: what serves that port in this process, stopped when the driver closes; None
            for a device or a URL that pyserial opens.
    """

    port_url: str
    server: PortServer | None = None


# scheme -> (module, opener); the opener is called as opener(url, clock, sim_config) and
# returns an Endpoint. The module is imported only when its scheme is opened, so the driver
# never loads the simulator on a robot.
URL_HANDLERS: dict[str, tuple[str, str]] = {
    "sim": ("mbase_driver.sim_board", "open_sim_url"),
}

Opener = Callable[[str, Clock, SimBoardConfig | None], Endpoint]


def resolve_url(url: str, clock: Clock, sim_config: SimBoardConfig | None = None) -> Endpoint:
    """Start whatever serves ``url`` in this process, if its scheme is in :data:`URL_HANDLERS`.

    Args:
        url: a device path or a port URL (``sim://`` and anything after it selects the
            simulated board).
        clock: the clock the server runs on (virtual time for simulations).
        sim_config: the simulated board's settings, for ``sim://`` (default settings if None).

    Returns:
        The endpoint to open; for any other URL, the URL itself and no server.
    """
    scheme, sep, _ = url.partition("://")
    entry = URL_HANDLERS.get(scheme) if sep else None
    if entry is None:
        return Endpoint(url)
    module, name = entry
    opener: Opener = getattr(importlib.import_module(module), name)
    return opener(url, clock, sim_config)


def known_schemes() -> list[str]:
    """The URL schemes that can be opened: :data:`URL_HANDLERS`' and pyserial's, sorted."""
    schemes = set(URL_HANDLERS)
    for package_name in serial.protocol_handler_packages:
        package = importlib.import_module(package_name)
        for info in pkgutil.iter_modules(package.__path__):
            if info.name.startswith("protocol_"):
                schemes.add(info.name.removeprefix("protocol_"))
    return sorted(schemes)


def open_port(url: str, baud: int = 115200, read_timeout_s: float = 0.02) -> serial.SerialBase:
    """Open a port by URL or path, 8N1 raw; a path with non-blocking writes (write with
    :func:`write_all`), a URL with writes that block for at most 1 s.

    Raises:
        PortError: the port does not exist, is not permitted or cannot be opened, or its URL
            scheme is unknown; the message names the port and the remedy (for an unknown
            scheme, the known ones).
    """
    scheme, sep, _ = url.partition("://")
    if sep and scheme in URL_HANDLERS:
        raise PortError(
            f"{url}: not a serial port but a port served in this process; resolve it first "
            "with mbase_driver.link.resolve_url (MBase.open does)"
        )
    try:
        return serial.serial_for_url(
            url,
            baudrate=baud,
            bytesize=serial.EIGHTBITS,
            parity=serial.PARITY_NONE,
            stopbits=serial.STOPBITS_ONE,
            timeout=read_timeout_s,
            # 0: non-blocking; pyserial's loop:// refuses every write with it, so URLs block
            write_timeout=1.0 if sep else 0,
            xonxoff=False,
            rtscts=False,
            dsrdtr=False,
            # flock(LOCK_EX | LOCK_NB) on the device: a second mailbot on the same port is
            # refused instead of sending the board its own velocities between ours
            exclusive=True,
        )
    except (serial.SerialException, OSError, ValueError) as err:
        _raise_port_error(url, err)


def write_all(port: serial.SerialBase, data: bytes, timeout_s: float = 1.0) -> None:
    """Write ``data`` whole: the rest of a partial (non-blocking) write follows at once, and
    again every millisecond while the line takes nothing, for at most ``timeout_s``.

    Raises:
        serial.SerialTimeoutException: the line took not all of it within ``timeout_s``.
        serial.SerialException, OSError: as ``port.write``.
    """
    deadline = time.monotonic() + timeout_s
    while True:
        data = data[port.write(data) or 0 :]
        if not data:
            return
        if time.monotonic() > deadline:
            raise serial.SerialTimeoutException(
                f"write timeout: {len(data)} bytes not taken by the line in {timeout_s:g} s"
            )
        time.sleep(0.001)


def port_holders(path: str) -> list[str]:
    """The processes that have ``path`` open, as ``"PID (NAME)"``, as far as /proc tells (a
    process of another user is not listed unless we may read its descriptors)."""
    try:
        target = Path(path).resolve()
        procs = [p for p in Path("/proc").iterdir() if p.name.isdigit()]
    except OSError:
        return []
    found = []
    for proc in procs:
        if int(proc.name) == os.getpid():
            continue
        try:
            if any(fd.resolve() == target for fd in (proc / "fd").iterdir()):
                name = (proc / "comm").read_text(encoding="utf-8").strip()
                found.append(f"{proc.name} ({name})")
        except OSError:
            continue
    return found


def _raise_port_error(url: str, err: Exception) -> NoReturn:
    """Raise the PortError that says what to do about ``err``, from opening ``url``."""
    code = getattr(err, "errno", None)
    if code == errno.ENOENT or "No such file" in str(err):
        raise PortError(
            f"{url}: no such port; check the cable and the device name (ls /dev/ttyUSB* "
            "/dev/ttyS*), or use sim:// for the simulated base"
        ) from err
    if code == errno.EACCES or "Permission denied" in str(err):
        raise PortError(
            f"{url}: permission denied; add your user to the dialout group "
            "(sudo usermod -aG dialout $USER, then log in again)"
        ) from err
    if code in (errno.EAGAIN, errno.EWOULDBLOCK) or "exclusively lock" in str(err):
        holders = port_holders(url)
        held = f" (held by {', '.join(holders)})" if holders else ""
        raise PortError(
            f"{url}: in use by another program{held}; stop it first: one program at a time "
            "drives the base"
        ) from err
    scheme, sep, _ = url.partition("://")
    if sep and scheme not in known_schemes():
        known = ", ".join(f"{s}://" for s in known_schemes())
        raise PortError(
            f"{url}: cannot open the port ({err}); use a device path such as /dev/ttyUSB0 "
            f"or a URL of a known scheme: {known}"
        ) from err
    for codes, words, remedy in _OTHER_OPEN_ERRORS:
        if code in codes or words in str(err):
            raise PortError(f"{url}: {remedy}") from err
    raise PortError(
        f"{url}: cannot open the port ({err}); check the name, and that it is a serial device"
    ) from err


_DEVICE_REMEDY = "use a serial device such as /dev/ttyUSB0, a pty path, or sim://"
# (errno values, words of pyserial's message, what to say); pyserial drops the errno of some
_OTHER_OPEN_ERRORS = (
    (
        (errno.ENOTTY,),
        "Inappropriate ioctl",
        f"not a serial port (a plain file?); {_DEVICE_REMEDY}",
    ),
    ((errno.EISDIR,), "Is a directory", f"a directory, not a serial port; {_DEVICE_REMEDY}"),
    (
        (errno.ECONNREFUSED,),
        "Connection refused",
        "connection refused: nothing listens there; check the host and the port, and that "
        "the serial bridge runs",
    ),
)
