"""Serial-port transport (POSIX): raw termios setup and ``loop.add_reader``, no polling.

No third-party serial library is needed: the port is opened non-blocking, put in raw mode at
the configured baud rate, and its file descriptor is watched by the event loop.

Hang-up: when the device goes away (USB radio unplugged) a read returns EOF or fails with
EIO/ENXIO. The reader is then removed (no busy loop) and ``on_lost`` is called once; the
service exits non-zero on it (docs/service.md), so that systemd's ``Restart=`` reopens it.
"""

from __future__ import annotations

import asyncio
import contextlib
import os
import termios

from asvpilot.link.base import LinkError, OnData, Transport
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
        super().__init__(str(url), on_data)
        self.url = url
        self._fd: int | None = None
        self.lost = ""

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

    @property
    def connected(self) -> bool:
        return self._fd is not None and not self.lost

    def _readable(self) -> None:
        assert self._fd is not None
        try:
            data = os.read(self._fd, 4096)
        except (BlockingIOError, InterruptedError):
            return
        except OSError as exc:
            self._hang_up(f"{self.url.device}: read failed: {exc.strerror}")
            return
        if data:
            self.on_data(data, None)
        else:
            self._hang_up(f"{self.url.device}: end of file (device gone)")

    def _hang_up(self, why: str) -> None:
        if self.lost:
            return
        self.lost = why
        with contextlib.suppress(Exception):
            asyncio.get_running_loop().remove_reader(self._fd)  # type: ignore[arg-type]
        if self.on_lost is not None:
            self.on_lost(why)

    def send(self, data: bytes) -> bool:
        if self._fd is None or self.lost:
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
