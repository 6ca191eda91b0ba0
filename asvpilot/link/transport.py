"""Asyncio transports that own their socket and hand raw bytes to a callback.

Every transport says whether it carries **datagrams** (UDP, the in-memory pair: one read is
whole packets) or a **byte stream** (TCP, serial: packets may be split), and passes each read
on as ``on_data(data, source)``; ``source`` identifies where it came from (the UDP sender's
address, the TCP client, ``None`` for a serial port), so that the link endpoint above can
decide who is trusted. The receive path never polls.

Destinations are never taken from traffic: a listening transport (``udpin``, ``tcpin``) sends
only to the sources the endpoint has **pinned** (:meth:`Transport.pin`) after it identified
them; a stranger's datagram never makes it a destination. ``send`` never blocks: a stream
client whose write buffer is over ``max_buffer_bytes`` (it does not read) is skipped and
counted, never buffered without bound. A serial port that hangs up (EOF / EIO) is reported
through ``on_lost`` and stops being read.
"""

from __future__ import annotations

import asyncio
import contextlib
import errno
import socket
from collections.abc import Callable, Hashable
from typing import Any

from asvpilot.link.base import LinkError, OnData, Transport
from asvpilot.link.serial import SerialTransport
from asvpilot.link.url import LinkUrl

__all__ = [
    "LinkError",
    "OnData",
    "TcpClientTransport",
    "TcpServerTransport",
    "Transport",
    "UdpTransport",
    "open_transport",
]

MAX_BUFFER_BYTES = 64 * 1024


def _link_error(url: LinkUrl, action: str, exc: OSError) -> LinkError:
    """A LinkError naming the URL, what failed and why ("address already in use", ...)."""
    what = "address already in use" if exc.errno == errno.EADDRINUSE else exc.strerror
    return LinkError(exc.errno, f"{url}: {action}: {what}")


def _family(host: str) -> int:
    return socket.AF_INET6 if ":" in host else socket.AF_INET


class _Datagram(asyncio.DatagramProtocol):
    def __init__(self, owner: UdpTransport) -> None:
        self.owner = owner

    def datagram_received(self, data: bytes, addr: Any) -> None:
        self.owner.on_data(data, addr)

    def error_received(self, exc: Exception) -> None:  # ECONNREFUSED on udpout: nobody there
        self.owner.errors += 1


class UdpTransport(Transport):
    """``udpin`` (listen; reply only to pinned peers) or ``udpout`` (send to HOST:PORT)."""

    datagram = True

    def __init__(self, url: LinkUrl, on_data: OnData, *, max_peers: int = 1) -> None:
        super().__init__(str(url), on_data, max_peers=max_peers)
        self.url = url
        self._tr: asyncio.DatagramTransport | None = None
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

    def pin(self, source: Hashable) -> None:
        if self.url.kind == "udpin":
            super().pin(source)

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


async def _pump(reader: asyncio.StreamReader, on_data: OnData, source: Any) -> None:
    """Hand a stream's chunks to ``on_data`` until it closes or fails."""
    with contextlib.suppress(OSError):
        while data := await reader.read(65536):
            on_data(data, source)


def _write(w: asyncio.StreamWriter, data: bytes, limit: int) -> bool:
    """Write unless the peer's buffer is over ``limit`` (it does not read): never unbounded."""
    if w.is_closing() or w.transport.get_write_buffer_size() > limit:
        return False
    w.write(data)
    return True


class TcpClientTransport(Transport):
    """``tcp:HOST:PORT``: connect, and reconnect every second while the peer is away."""

    def __init__(self, url: LinkUrl, on_data: OnData) -> None:
        super().__init__(str(url), on_data)
        self.url = url
        self._writer: asyncio.StreamWriter | None = None
        self._task: asyncio.Task[None] | None = None
        self.max_buffer_bytes = MAX_BUFFER_BYTES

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
                await _pump(reader, self.on_data, "server")
            finally:
                self._writer = None
                writer.close()
            await asyncio.sleep(0.2)

    @property
    def connected(self) -> bool:
        return self._writer is not None

    def send(self, data: bytes) -> bool:
        w = self._writer
        if w is None:
            return False
        if not _write(w, data, self.max_buffer_bytes):
            self.tx_backpressure += 1
            return False
        return True

    async def close(self) -> None:
        if self._task is not None:
            self._task.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await self._task
        if self._writer is not None:
            self._writer.close()


class TcpServerTransport(Transport):
    """``tcpin:HOST:PORT``: accept clients; each client is a source; send to pinned ones.

    ``on_client(source, connected)`` (optional) is told when a client comes and goes, so that
    a vehicle can give each client its own link (rates, counters). :meth:`send_to` writes to
    one client; a client that does not read is skipped (``tx_backpressure``).
    """

    def __init__(self, url: LinkUrl, on_data: OnData, *, max_peers: int = 1) -> None:
        super().__init__(str(url), on_data, max_peers=max_peers)
        self.url = url
        self._server: asyncio.Server | None = None
        self._clients: dict[int, asyncio.StreamWriter] = {}
        self._next_id = 0
        self.max_buffer_bytes = MAX_BUFFER_BYTES
        self.max_clients = 16
        self.on_client: Callable[[Any, bool], None] | None = None

    async def start(self) -> None:
        try:
            self._server = await asyncio.start_server(self._client, self.url.host, self.url.port)
        except OSError as exc:
            raise _link_error(self.url, "cannot listen", exc) from None

    async def _client(self, reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
        if len(self._clients) >= self.max_clients:
            writer.close()
            return
        self._next_id += 1
        cid = self._next_id
        self._clients[cid] = writer
        if self.on_client is not None:
            self.on_client(cid, True)
        try:
            await _pump(reader, self.on_data, cid)
        finally:
            self._clients.pop(cid, None)
            self.unpin(cid)
            if self.on_client is not None:
                self.on_client(cid, False)
            writer.close()

    @property
    def clients(self) -> int:
        return len(self._clients)

    def send_to(self, source: Any, data: bytes) -> bool:
        w = self._clients.get(source)
        if w is None:
            return False
        if not _write(w, data, self.max_buffer_bytes):
            self.tx_backpressure += 1
            return False
        return True

    def send(self, data: bytes) -> bool:
        sent = False
        for p in list(self.peers):
            sent = self.send_to(p, data) or sent
        return sent

    async def close(self) -> None:
        for w in list(self._clients.values()):
            w.close()
        if self._server is not None:
            self._server.close()
            await self._server.wait_closed()


def open_transport(url: LinkUrl, on_data: OnData, *, max_peers: int = 1) -> Transport:
    """The transport for a parsed connection string (not yet started)."""
    if url.kind in ("udpin", "udpout"):
        return UdpTransport(url, on_data, max_peers=max_peers)
    if url.kind == "tcp":
        return TcpClientTransport(url, on_data)
    if url.kind == "tcpin":
        return TcpServerTransport(url, on_data, max_peers=max_peers)
    return SerialTransport(url, on_data)
