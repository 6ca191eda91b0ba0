"""An in-memory transport pair with seeded loss, delay, duplication and corruption.

For fast loop tests without sockets: what one end sends arrives at the other end's
``on_data`` on the same event loop (``call_soon``, or ``call_later`` with a delay), one
datagram per send, unless the fault model drops it. ``drop_if(index, data)`` drops by pattern
(e.g. every 5th datagram, or all of one message id).
"""

from __future__ import annotations

import asyncio
import random
from collections.abc import Callable
from dataclasses import dataclass

from asvpilot.link.transport import OnData, Transport
from asvpilot.link.url import LinkUrl

__all__ = ["MemoryFaults", "MemoryTransport", "memory_pair"]


@dataclass(frozen=True)
class MemoryFaults:
    loss: float = 0.0
    delay_s: float = 0.0
    jitter_s: float = 0.0
    duplicate: float = 0.0
    corrupt: float = 0.0
    drop_if: Callable[[int, bytes], bool] | None = None


class MemoryTransport(Transport):
    """One end of a :func:`memory_pair`."""

    def __init__(self, on_data: OnData, faults: MemoryFaults, seed: int) -> None:
        super().__init__(LinkUrl("udpin", "memory", 1), on_data)
        self.faults = faults
        self.rng = random.Random(seed)
        self.peer: MemoryTransport | None = None
        self.sent = 0
        self.dropped = 0
        self.open = False

    async def start(self) -> None:
        self.open = True

    async def close(self) -> None:
        self.open = False

    def send(self, data: bytes) -> bool:
        if not self.open or self.peer is None:
            return False
        f, r = self.faults, self.rng
        index = self.sent
        self.sent += 1
        if (f.drop_if is not None and f.drop_if(index, data)) or r.random() < f.loss:
            self.dropped += 1
            return True  # sent, then lost on the way (like UDP)
        copies = 2 if f.duplicate and r.random() < f.duplicate else 1
        for _ in range(copies):
            out = data
            if f.corrupt and r.random() < f.corrupt:
                b = bytearray(data)
                b[r.randrange(len(b))] ^= 1 << r.randrange(8)
                out = bytes(b)
            delay = f.delay_s + (r.uniform(0, f.jitter_s) if f.jitter_s else 0.0)
            loop = asyncio.get_running_loop()
            if delay > 0:
                loop.call_later(delay, self.peer._deliver, out)
            else:
                loop.call_soon(self.peer._deliver, out)
        return True

    def _deliver(self, data: bytes) -> None:
        if self.open:
            self.on_data(data)


def memory_pair(
    on_a: OnData,
    on_b: OnData,
    *,
    a_to_b: MemoryFaults | None = None,
    b_to_a: MemoryFaults | None = None,
    seed: int = 0,
) -> tuple[MemoryTransport, MemoryTransport]:
    """Two connected transports; faults per direction."""
    a = MemoryTransport(on_a, a_to_b or MemoryFaults(), seed)
    b = MemoryTransport(on_b, b_to_a or MemoryFaults(), seed + 1)
    a.peer, b.peer = b, a
    return a, b
