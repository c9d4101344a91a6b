"""Serial ports opened by URL, with errors that say what to do.

``/dev/ttyUSB0`` or a pty path, and every URL pyserial's ``serial_for_url`` knows (``loop://``,
``socket://host:port``, ``spy://...``). ``sim://`` is resolved by :class:`mbase_driver.MBase`,
which starts an in-process simulated board and opens its pty here like any device.
The line is 8N1, raw, without flow control.
"""

import errno

import serial

from mbase_driver.errors import PortError

__all__ = ["open_port"]


def open_port(url: str, baud: int = 115200, read_timeout_s: float = 0.02) -> serial.SerialBase:
    """Open a port by URL or path, 8N1 raw.

    Raises:
        PortError: the port does not exist, is not permitted or cannot be opened; the message
            names the port and the remedy.
    """
    try:
        return serial.serial_for_url(
            url,
            baudrate=baud,
            bytesize=serial.EIGHTBITS,
            parity=serial.PARITY_NONE,
            stopbits=serial.STOPBITS_ONE,
            timeout=read_timeout_s,
            write_timeout=1.0,
            xonxoff=False,
            rtscts=False,
            dsrdtr=False,
        )
    except (serial.SerialException, OSError, ValueError) as err:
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
        raise PortError(f"{url}: cannot open the port ({err})") from err
