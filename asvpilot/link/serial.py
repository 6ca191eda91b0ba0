"""Serial-port transport (POSIX): raw termios setup and ``loop.add_reader``, no polling.

No third-party serial library is needed: the port is opened non-blocking, put in raw mode at
the configured baud rate, and its file descriptor is watched by the event loop.
"""

from __future__ import annotations

import asyncio
import contextlib
import os
import termios

from asvpilot.link.transport import LinkError, OnData, Transport
from asvpilot.link.url import LinkUrl

__all__ = ["SerialTransport"]

_BAUDS = {
    b: getattr(termios, f"B{b}")
    for b in (
        9600,
        19200,
        38400,
        57600,
        115200,
        230400,
        460800,
        500000,
        921600,
        1000000,
        1500000,
        2000000,
    )
    if hasattr(termios, f"B{b}")
}


class SerialTransport(Transport):
    """A serial device such as ``/dev/ttyUSB0:921600`` (telemetry radio, autopilot UART)."""

    def __init__(self, url: LinkUrl, on_data: OnData) -> None:
        super().__init__(url, on_data)
        self._fd: int | None = None

    async def start(self) -> None:
        u = self.url
        if u.baud not in _BAUDS:
            raise LinkError(
                0,
                f"{u}: unsupported baud rate {u.baud} (use one of "
                f"{', '.join(map(str, sorted(_BAUDS)))})",
            )
        try:
            fd = os.open(u.device, os.O_RDWR | os.O_NOCTTY | os.O_NONBLOCK)
        except OSError as exc:
            raise LinkError(
                exc.errno, f"{u.device}: cannot open serial port: {exc.strerror}"
            ) from None
        try:
            attrs = termios.tcgetattr(fd)
            attrs[0] = 0  # iflag: raw
            attrs[1] = 0  # oflag
            attrs[2] = termios.CS8 | termios.CREAD | termios.CLOCAL  # cflag
            attrs[3] = 0  # lflag: no echo, non-canonical
            attrs[4] = attrs[5] = _BAUDS[u.baud]
            attrs[6][termios.VMIN] = 0
            attrs[6][termios.VTIME] = 0
            termios.tcsetattr(fd, termios.TCSANOW, attrs)
        except termios.error:
            pass  # a pty or pipe: no line settings to apply
        self._fd = fd
        asyncio.get_running_loop().add_reader(fd, self._readable)

    def _readable(self) -> None:
        assert self._fd is not None
        try:
            data = os.read(self._fd, 4096)
        except BlockingIOError:
            return
        except OSError:
            return
        if data:
            self.on_data(data)

    def send(self, data: bytes) -> bool:
        if self._fd is None:
            return False
        try:
            n = os.write(self._fd, data)
        except (BlockingIOError, OSError):
            return False
        return n == len(data)

    async def close(self) -> None:
        if self._fd is not None:
            with contextlib.suppress(Exception):
                asyncio.get_running_loop().remove_reader(self._fd)
            os.close(self._fd)
            self._fd = None
