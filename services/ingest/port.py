"""The hub's byte source: a pyserial URL opened, read without busy-waiting, reopened with back-off.

``/dev/ttyUSB0``, a pty path, ``socket://host:port``, ``rfc2217://host:port`` and ``loop://`` all go
through ``serial.serial_for_url``. The port is used non-blocking (timeout 0); waiting for data is a
``select`` on its file descriptor where it has one (posix ports, sockets), a short sleep otherwise.
"""

from __future__ import annotations

import errno
import select
import time

PORT_HELP = "a pyserial URL: /dev/ttyUSB0, socket://host:port, rfc2217://host:port, or a pty path from 'imocap hub-sim'"


class PortError(OSError):
    """The port cannot be opened or read; ``permanent`` when retrying cannot help (bad URL, not a tty)."""

    def __init__(self, message: str, permanent: bool = False) -> None:
        super().__init__(message)
        self.permanent = permanent


#: A port that keeps reporting "ready" with nothing to read for this long is taken as unplugged.
EMPTY_READY_LOST_S = 0.5


class SerialPort:
    def __init__(self, url: str, baudrate: int = 3_000_000) -> None:
        self.url = url
        self.baudrate = baudrate
        self._ser = None
        self._fd: int | None = None
        self._empty_since: float | None = None  # first of a run of "ready but no data" reads

    @property
    def is_open(self) -> bool:
        return self._ser is not None

    def open(self) -> None:
        import serial

        try:
            ser = serial.serial_for_url(self.url, baudrate=self.baudrate, timeout=0, write_timeout=1.0)
        except ValueError as e:  # unknown URL scheme, bad parameters
            raise PortError(f"cannot open hub port {self.url!r}: {e}; give {PORT_HELP}", permanent=True) from None
        except serial.SerialException as e:
            cause = e.__cause__ or e.__context__
            err = getattr(cause, "errno", None) or getattr(e, "errno", None)
            permanent = err in (errno.EACCES, errno.EPERM, errno.ENOTTY, errno.EISDIR)
            hint = (
                "check the permissions (e.g. add the user to group 'dialout')"
                if err in (errno.EACCES, errno.EPERM)
                else f"is it {PORT_HELP}?"
                if permanent
                else "is the hub plugged in (or hub-sim running)?"
            )
            raise PortError(f"cannot open hub port {self.url!r}: {e}; {hint}", permanent=permanent) from None
        try:
            self._fd = ser.fileno()
        except Exception:  # noqa: BLE001 - ports without a descriptor are polled
            self._fd = None
        self._ser = ser

    def read(self, max_bytes: int, wait_s: float) -> bytes:
        """Up to ``max_bytes`` now available, waiting at most ``wait_s`` for the first. Raises PortError when lost."""
        import serial

        ser = self._ser
        if ser is None:
            raise PortError(f"hub port {self.url} is not open")
        try:
            if self._fd is not None:
                r, _, _ = select.select([self._fd], [], [], wait_s)
                if not r:
                    return b""
                data = ser.read(max_bytes)
                self._empty_since = None
                return data
            data = ser.read(max_bytes)
            if not data:
                time.sleep(min(wait_s, 0.002))
            return data
        except serial.SerialException as e:
            if "returned no data" in str(e) and not self._unplugged():
                return b""  # a busy machine can wake select() on a pty with nothing to read yet: not a loss
            raise PortError(f"hub port {self.url} lost: {e}") from None
        except OSError as e:
            raise PortError(f"hub port {self.url} lost: {e}") from None

    def _unplugged(self) -> bool:
        """After a "ready but no data" read: True once such reads have gone on for EMPTY_READY_LOST_S (a
        disconnected device reads empty for ever) or the device path is gone; a single one is a spurious
        wake-up (seen on ptys under load) and closing the port for it would lose what the hub writes meanwhile."""
        import os

        now = time.monotonic()
        if self._empty_since is None:
            self._empty_since = now
        if "://" not in self.url and not os.path.exists(self.url):
            return True
        if now - self._empty_since >= EMPTY_READY_LOST_S:
            return True
        time.sleep(0.001)  # do not spin while select() keeps saying ready
        return False

    def write(self, data: bytes) -> None:
        import serial

        if self._ser is None:
            return
        try:
            self._ser.write(data)
        except (serial.SerialException, OSError) as e:
            raise PortError(f"hub port {self.url}: write failed: {e}") from None

    def close(self) -> None:
        if self._ser is not None:
            try:
                self._ser.close()
            except Exception:  # noqa: BLE001
                pass
        self._ser = None
        self._fd = None


_SCHEMES = ("socket", "rfc2217", "loop", "spy", "alt", "hwgrep", "cp2110")


def check_port_url(url: str) -> str | None:
    """A message saying what is wrong with ``url`` before anything is opened, or None if it may work.

    A device path must exist and be readable and writable; a URL must use a pyserial scheme.
    """
    import os

    if "://" in url:
        scheme = url.split("://", 1)[0]
        if scheme not in _SCHEMES:
            return f"hub port {url!r} has an unknown scheme '{scheme}://'; give {PORT_HELP}"
        return None
    if not os.path.exists(url):
        return f"hub port {url} does not exist; is the hub plugged in (or hub-sim running)? Give {PORT_HELP}"
    if os.path.isdir(url):
        return f"hub port {url} is a folder; give {PORT_HELP}"
    if not os.access(url, os.R_OK | os.W_OK):
        return f"hub port {url} is not readable and writable by this user; add the user to group 'dialout'"
    return None
