"""The transport seam: what every link (UDP, TCP, serial, in-memory) offers the endpoint.

A transport owns its socket or device and hands each read to ``on_data(data, source)``;
``source`` identifies where it came from (the UDP sender's address, the TCP client, ``None``
for a serial port). It says whether it carries **datagrams** (one read is whole packets) or a
**byte stream** (packets may be split). Destinations come only from :meth:`Transport.pin`.
"""

from __future__ import annotations

from collections.abc import Callable, Hashable
from typing import Any

__all__ = ["LinkError", "OnData", "Transport"]

OnData = Callable[[bytes, Any], None]


class LinkError(OSError):
    """A link that cannot be opened (port in use, host unknown, ...)."""


class Transport:
    """Base class: ``start()``, ``send(bytes) -> bool``, ``close()``, ``pin(source)``."""

    datagram = False
    """True when one read holds whole packets (UDP); False for a byte stream."""

    def __init__(self, name: str, on_data: OnData, *, max_peers: int = 1) -> None:
        self.name = name
        self.on_data = on_data
        self.max_peers = max_peers
        self.peers: list[Any] = []
        """Pinned destinations, most recent first (at most ``max_peers``)."""
        self.tx_backpressure = 0
        """Writes skipped because the peer did not read (stream transports)."""
        self.on_lost: Callable[[str], None] | None = None
        """Called once when the link is gone for good (a serial hang-up)."""

    def __str__(self) -> str:
        return self.name

    async def start(self) -> None:
        raise NotImplementedError

    def send(self, data: bytes) -> bool:
        raise NotImplementedError

    async def close(self) -> None:
        raise NotImplementedError

    def pin(self, source: Hashable) -> None:
        """Make ``source`` (an identified peer) a destination; the oldest pin is dropped."""
        if self.peers and self.peers[0] == source:
            return
        if source in self.peers:
            self.peers.remove(source)
        self.peers.insert(0, source)
        del self.peers[self.max_peers :]

    def unpin(self, source: Hashable) -> None:
        if source in self.peers:
            self.peers.remove(source)

    @property
    def connected(self) -> bool:
        """True when there is somebody to send to."""
        return bool(self.peers)
