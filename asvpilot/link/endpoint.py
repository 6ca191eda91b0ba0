"""One MAVLink link endpoint, used by the service and the SITL: transport + codec + trust.

::

    bytes (transport, with source) -> parse budget -> codec (framing from the transport:
    datagram or stream) -> filter (sysid/compid, signature) -> source check (pinning)
    -> tlog (accepted traffic only) -> on_message(msg, now)

Trust rules (docs/security.md):

- A packet is accepted when its sysid/compid match the filter (``None`` = any) and, when
  ``require_signed``, its MAVLink 2 signature checked out. Everything else is counted under a
  bounded set of reasons (:data:`REJECT_REASONS`) and dropped.
- The source (UDP address, TCP client) of an accepted packet is **pinned** as the destination
  of what we send; nothing else ever becomes one. With ``single_source`` (the service: one
  vehicle), an accepted packet from another source while the pinned one was heard within
  ``repin_after_s`` is a **conflict** (two senders claim the vehicle's ids): it is dropped,
  counted and reported through ``on_conflict``; after the pinned source has been silent that
  long (a vehicle restart on a new port), the new source is pinned instead.
- Sequence numbers of the pinned source that jump by more than a loss/reorder window (64)
  ten times within a second are reported as a conflict too (two interleaved senders make
  nearly every packet jump; loss, jitter and a stall do not).
- Parse work is bounded: the bytes parsed per second are capped (a token bucket for the
  pinned source and a smaller one shared by everybody else), and a stranger's datagram is
  parsed only up to ``stranger_datagram_bytes``; what is over is dropped and counted, and
  :attr:`overloads` goes up so that the owner can warn.
"""

from __future__ import annotations

import time
from collections import deque
from collections.abc import Callable, Hashable
from dataclasses import dataclass
from typing import Any

from asvpilot.link.base import OnData, Transport
from asvpilot.link.codec import MavCodec

__all__ = ["REJECT_REASONS", "LinkEndpoint", "PeerFilter", "TokenBucket"]

FOREIGN = "foreign sysid/compid"
UNSIGNED = "unsigned or bad signature"
CONFLICT = "conflicting source"
OVER_BUDGET = "over parse budget"
REJECT_REASONS = (FOREIGN, UNSIGNED, CONFLICT, OVER_BUDGET)
"""Every key the endpoint counts under ``codec.counters.rejected``."""

_UNPINNED = object()
SEQ_WINDOW = 64
SEQ_JUMPS = 10


@dataclass(frozen=True)
class PeerFilter:
    """Whose packets are accepted: ``None`` matches any id."""

    sysid: int | None = None
    compid: int | None = None
    require_signed: bool = False

    def check(self, msg: Any) -> str:
        """'' when accepted, else one of :data:`REJECT_REASONS`."""
        if (self.sysid is not None and msg.get_srcSystem() != self.sysid) or (
            self.compid is not None and msg.get_srcComponent() != self.compid
        ):
            return FOREIGN
        if self.require_signed and not msg.get_signed():
            return UNSIGNED
        return ""


class TokenBucket:
    """``rate`` units per second, at most ``burst`` saved up."""

    def __init__(self, rate: float, burst: float) -> None:
        self.rate = rate
        self.burst = burst
        self.level = burst
        self.t: float | None = None

    def take(self, n: float, now: float) -> bool:
        if self.t is not None:
            self.level = min(self.burst, self.level + (now - self.t) * self.rate)
        self.t = now
        if n > self.level:
            return False
        self.level -= n
        return True


class LinkEndpoint:
    """Owns a transport and a codec; delivers accepted messages, sends ours.

    Parameters
    ----------
    make_transport : callable
        ``make_transport(on_data) -> Transport`` (a socket, a serial port, a memory link).
    codec : MavCodec
        Our identity and signing.
    accept : PeerFilter
        Who may talk to us.
    on_message : callable
        ``on_message(msg, now)`` for every accepted message.
    clock : callable
        Monotonic seconds (virtual time in tests).
    tlog : callable or None
        ``tlog(packet_bytes)`` for every accepted and every sent packet.
    single_source : bool
        One trusted peer (the service's vehicle): other sources with its ids are conflicts.
        Otherwise (the SITL) every accepted source becomes a destination (up to the
        transport's ``max_peers``, most recent first).
    pin_signed_only : bool
        Only a signed packet makes its source a destination (signing on).
    """

    def __init__(
        self,
        make_transport: Callable[[OnData], Transport],
        codec: MavCodec,
        *,
        accept: PeerFilter,
        on_message: Callable[[Any, float], None],
        clock: Callable[[], float] = time.monotonic,
        tlog: Callable[[bytes], None] | None = None,
        single_source: bool = True,
        repin_after_s: float = 0.5,
        on_conflict: Callable[[float, str], None] | None = None,
        parse_bytes_per_s: float = 2_000_000.0,
        stranger_bytes_per_s: float = 200_000.0,
        stranger_datagram_bytes: int = 4096,
        pin_signed_only: bool = False,
    ) -> None:
        self.codec = codec
        self.accept = accept
        self.on_message = on_message
        self.clock = clock
        self.tlog = tlog
        self.single_source = single_source
        self.pin_signed_only = pin_signed_only
        self.repin_after_s = repin_after_s
        self.on_conflict = on_conflict
        self.transport = make_transport(self._on_data)
        self.pinned: Hashable | None = _UNPINNED
        self.pinned_rx = -float("inf")
        self.repins = 0
        self.overloads = 0
        self._trusted_budget = TokenBucket(parse_bytes_per_s, parse_bytes_per_s / 4)
        self._stranger_budget = TokenBucket(stranger_bytes_per_s, stranger_bytes_per_s / 4)
        self.stranger_datagram_bytes = stranger_datagram_bytes
        self._last_seq: int | None = None
        self._seq_jumps: deque[float] = deque(maxlen=SEQ_JUMPS)

    @property
    def counters(self) -> Any:
        return self.codec.counters

    # ---------------------------------------------------------------- sending
    def send(self, msg: Any) -> bool:
        data = self.codec.pack(msg)
        if not self.transport.send(data):
            self.codec.counters.tx_dropped += 1
            return False
        if self.tlog is not None:
            self.tlog(data)
        return True

    # ---------------------------------------------------------------- receiving
    def _on_data(self, data: bytes, source: Any) -> None:
        now = self.clock()
        trusted = source == self.pinned
        if not trusted and self.transport.datagram and len(data) > self.stranger_datagram_bytes:
            data = data[: self.stranger_datagram_bytes]
        bucket = self._trusted_budget if trusted else self._stranger_budget
        if not bucket.take(len(data), now):
            self.codec.counters.reject(OVER_BUDGET)
            self.overloads += 1
            return
        for msg in self.codec.feed(data, datagram=self.transport.datagram):
            why = self.accept.check(msg)
            if why:
                self.codec.counters.reject(why)
                continue
            if not self._source_ok(source, msg, now):
                continue
            if self.tlog is not None:
                self.tlog(bytes(msg.get_msgbuf()))
            self.on_message(msg, now)

    def _source_ok(self, source: Any, msg: Any, now: float) -> bool:
        if not self.single_source:
            if source is not None and (not self.pin_signed_only or msg.get_signed()):
                self.transport.pin(source)
            return True
        if self.pinned is _UNPINNED or (
            source != self.pinned and now - self.pinned_rx > self.repin_after_s
        ):
            if self.pinned is not _UNPINNED:
                self.repins += 1
            self.pinned = source
            self._last_seq = None
            if source is not None:
                for old in list(self.transport.peers):
                    self.transport.unpin(old)
                self.transport.pin(source)
        elif source != self.pinned:
            self.codec.counters.reject(CONFLICT)
            self._conflict(now, "a second source sends with the vehicle's ids")
            return False
        self.pinned_rx = now
        seq = msg.get_seq()
        if self._last_seq is not None:
            d = (seq - self._last_seq) % 256
            if SEQ_WINDOW < d < 256 - SEQ_WINDOW:
                self._seq_jumps.append(now)
                if len(self._seq_jumps) == SEQ_JUMPS and now - self._seq_jumps[0] <= 1.0:
                    self._conflict(now, "sequence numbers jump (two senders interleaved?)")
        self._last_seq = seq
        return True

    def _conflict(self, now: float, why: str) -> None:
        if self.on_conflict is not None:
            self.on_conflict(now, why)

    @property
    def peer(self) -> Any:
        """The pinned source (None before the vehicle was identified)."""
        return None if self.pinned is _UNPINNED else self.pinned

    # ---------------------------------------------------------------- lifecycle
    async def start(self) -> None:
        await self.transport.start()

    async def close(self) -> None:
        await self.transport.close()
