"""An in-process transport pair: the link seam without sockets, for loop tests and tools.

What one end sends arrives at the other end's ``on_data(data, source)`` as one datagram per
send. With an event loop running, delivery is ``call_soon`` (or ``call_later`` with the delay
a fault model returns); without one (virtual-time tests) it is immediate. A fault model is
anything with ``apply(data, t) -> [(delay_s, data), ...]`` (``asvpilot_sim.faults.Faults``);
none means a perfect link.
"""

from __future__ import annotations

import asyncio
import time
from collections.abc import Callable
from typing import Any, Protocol

from asvpilot.link.base import OnData, Transport

__all__ = ["FaultModel", "MemoryTransport", "memory_link"]


class FaultModel(Protocol):
    def apply(self, data: bytes, t: float) -> list[tuple[float, bytes]]: ...


class MemoryTransport(Transport):
    """One end of :func:`memory_link`; ``source`` of everything it delivers is ``address``
    of the sending end."""

    datagram = True

    def __init__(
        self,
        on_data: OnData,
        *,
        address: str,
        faults: FaultModel | None = None,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        super().__init__(f"memory:{address}", on_data)
        self.address = address
        self.faults = faults
        self.peer: MemoryTransport | None = None
        self.open = False
        self.clock = clock
        self._t0 = clock()
        self.sent = 0

    async def start(self) -> None:
        self.open = True

    async def close(self) -> None:
        self.open = False

    @property
    def connected(self) -> bool:
        return self.open and self.peer is not None

    def send(self, data: bytes) -> bool:
        if not self.open or self.peer is None:
            return False
        self.sent += 1
        out = (
            [(0.0, data)]
            if self.faults is None
            else self.faults.apply(data, self.clock() - self._t0)
        )
        try:
            loop: asyncio.AbstractEventLoop | None = asyncio.get_running_loop()
        except RuntimeError:
            loop = None
        for delay, chunk in out:
            if loop is None:
                self.peer._deliver(chunk, self.address)
            elif delay > 0:
                loop.call_later(delay, self.peer._deliver, chunk, self.address)
            else:
                loop.call_soon(self.peer._deliver, chunk, self.address)
        return True  # sent; a drop happens on the way, as with UDP

    def inject(self, data: bytes, source: Any) -> None:
        """Deliver ``data`` to this end as if ``source`` had sent it (a stranger on the link)."""
        self._deliver(data, source)

    def _deliver(self, data: bytes, source: Any) -> None:
        if self.open:
            self.on_data(data, source)


def memory_link(
    on_a: OnData,
    on_b: OnData,
    *,
    a_to_b: FaultModel | None = None,
    b_to_a: FaultModel | None = None,
    clock: Callable[[], float] = time.monotonic,
) -> tuple[MemoryTransport, MemoryTransport]:
    """Two connected in-memory transports (addresses ``"a"`` and ``"b"``)."""
    a = MemoryTransport(on_a, address="a", faults=a_to_b, clock=clock)
    b = MemoryTransport(on_b, address="b", faults=b_to_a, clock=clock)
    a.peer, b.peer = b, a
    return a, b
