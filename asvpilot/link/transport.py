"""Asyncio transports that own their socket and hand raw bytes to a callback.

The receive path never polls: datagrams and stream chunks arrive through asyncio protocol
callbacks and are passed on as they come. ``send`` never blocks; a datagram that cannot be
sent (no peer yet, network error) is dropped and counted by the caller via the return value.
"""

from __future__ import annotations

import asyncio
import contextlib
import errno
import socket
from collections.abc import Callable
from typing import Any

from asvpilot.link.url import LinkUrl

__all__ = ["LinkError", "Transport", "open_transport"]

OnData = Callable[[bytes], None]


class LinkError(OSError):
    """A link that cannot be opened (port in use, host unknown, ...)."""


def _link_error(url: LinkUrl, action: str, exc: OSError) -> LinkError:
    """A LinkError naming the URL, what failed and why ("address already in use", ...)."""
    what = "address already in use" if exc.errno == errno.EADDRINUSE else exc.strerror
    return LinkError(exc.errno, f"{url}: {action}: {what}")


def _family(host: str) -> int:
    return socket.AF_INET6 if ":" in host else socket.AF_INET


class Transport:
    """Base class: ``start()``, ``send(bytes) -> bool``, ``close()``."""

    def __init__(self, url: LinkUrl, on_data: OnData) -> None:
        self.url = url
        self.on_data = on_data

    async def start(self) -> None:
        raise NotImplementedError

    def send(self, data: bytes) -> bool:
        raise NotImplementedError

    async def close(self) -> None:
        raise NotImplementedError

    @property
    def connected(self) -> bool:
        """True when there is somebody to send to."""
        return True


class _Datagram(asyncio.DatagramProtocol):
    def __init__(self, owner: UdpTransport) -> None:
        self.owner = owner

    def datagram_received(self, data: bytes, addr: Any) -> None:
        self.owner._received(data, addr)

    def error_received(self, exc: Exception) -> None:  # ECONNREFUSED on udpout: nobody there
        self.owner.errors += 1


class UdpTransport(Transport):
    """``udpin`` (listen, reply to the peers that wrote to us) or ``udpout`` (send to)."""

    MAX_PEERS = 8

    def __init__(self, url: LinkUrl, on_data: OnData) -> None:
        super().__init__(url, on_data)
        self._tr: asyncio.DatagramTransport | None = None
        self.peers: list[Any] = []
        self.errors = 0

    async def start(self) -> None:
        loop = asyncio.get_running_loop()
        u = self.url
        try:
            if u.kind == "udpin":
                tr, _ = await loop.create_datagram_endpoint(
                    lambda: _Datagram(self), local_addr=(u.host, u.port), family=_family(u.host)
                )
            else:
                tr, _ = await loop.create_datagram_endpoint(
                    lambda: _Datagram(self), remote_addr=(u.host, u.port), family=_family(u.host)
                )
        except OSError as exc:
            raise _link_error(u, "cannot open UDP socket", exc) from None
        self._tr = tr
        sock = tr.get_extra_info("socket")
        if sock is not None:
            with contextlib.suppress(OSError):
                sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 20)

    def _received(self, data: bytes, addr: Any) -> None:
        if self.url.kind == "udpin" and (not self.peers or self.peers[0] != addr):
            if addr in self.peers:
                self.peers.remove(addr)
            self.peers.insert(0, addr)
            del self.peers[self.MAX_PEERS :]
        self.on_data(data)

    @property
    def connected(self) -> bool:
        return self.url.kind == "udpout" or bool(self.peers)

    @property
    def local_port(self) -> int:
        assert self._tr is not None
        return int(self._tr.get_extra_info("sockname")[1])

    def send(self, data: bytes) -> bool:
        tr = self._tr
        if tr is None or tr.is_closing():
            return False
        try:
            if self.url.kind == "udpout":
                tr.sendto(data)
            elif self.peers:
                for p in self.peers:
                    tr.sendto(data, p)
            else:
                return False
        except OSError:
            self.errors += 1
            return False
        return True

    async def close(self) -> None:
        if self._tr is not None:
            self._tr.close()
            self._tr = None


async def _pump(reader: asyncio.StreamReader, on_data: OnData) -> None:
    """Hand a stream's chunks to ``on_data`` until it closes or fails."""
    with contextlib.suppress(OSError):
        while data := await reader.read(65536):
            on_data(data)


class TcpClientTransport(Transport):
    """``tcp:HOST:PORT``: connect, and reconnect every second while the peer is away."""

    def __init__(self, url: LinkUrl, on_data: OnData) -> None:
        super().__init__(url, on_data)
        self._writer: asyncio.StreamWriter | None = None
        self._task: asyncio.Task[None] | None = None
        self._first = asyncio.Event()

    async def start(self) -> None:
        self._task = asyncio.create_task(self._run())

    async def _run(self) -> None:
        while True:
            try:
                reader, writer = await asyncio.open_connection(self.url.host, self.url.port)
            except OSError:
                await asyncio.sleep(1.0)
                continue
            self._writer = writer
            try:
                await _pump(reader, self.on_data)
            finally:
                self._writer = None
                writer.close()
            await asyncio.sleep(0.2)

    @property
    def connected(self) -> bool:
        return self._writer is not None

    def send(self, data: bytes) -> bool:
        w = self._writer
        if w is None or w.is_closing():
            return False
        w.write(data)
        return True

    async def close(self) -> None:
        if self._task is not None:
            self._task.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await self._task
        if self._writer is not None:
            self._writer.close()


class TcpServerTransport(Transport):
    """``tcpin:HOST:PORT``: accept clients; send to all of them."""

    def __init__(self, url: LinkUrl, on_data: OnData) -> None:
        super().__init__(url, on_data)
        self._server: asyncio.Server | None = None
        self._clients: set[asyncio.StreamWriter] = set()

    async def start(self) -> None:
        try:
            self._server = await asyncio.start_server(self._client, self.url.host, self.url.port)
        except OSError as exc:
            raise _link_error(self.url, "cannot listen", exc) from None

    async def _client(self, reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
        self._clients.add(writer)
        try:
            await _pump(reader, self.on_data)
        finally:
            self._clients.discard(writer)
            writer.close()

    @property
    def connected(self) -> bool:
        return bool(self._clients)

    def send(self, data: bytes) -> bool:
        sent = False
        for w in list(self._clients):
            if not w.is_closing():
                w.write(data)
                sent = True
        return sent

    async def close(self) -> None:
        for w in list(self._clients):
            w.close()
        if self._server is not None:
            self._server.close()
            await self._server.wait_closed()


def open_transport(url: LinkUrl, on_data: OnData) -> Transport:
    """The transport for a parsed connection string (not yet started)."""
    if url.kind in ("udpin", "udpout"):
        return UdpTransport(url, on_data)
    if url.kind == "tcp":
        return TcpClientTransport(url, on_data)
    if url.kind == "tcpin":
        return TcpServerTransport(url, on_data)
    from asvpilot.link.serial import SerialTransport

    return SerialTransport(url, on_data)
