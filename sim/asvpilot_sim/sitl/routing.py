"""MAVLink routing between the SITL's links, the way ArduPilot's ``MAVLink_routing`` does it.

A real autopilot forwards traffic between its ports: a companion computer on TELEM2 and a
GCS on TELEM1 see each other's messages (STATUSTEXT, NAMED_VALUE_FLOAT, HEARTBEAT, ...).
:class:`Router` makes the same decisions for the SITL's links; it is pure and synchronous
(the wall time is an argument) and never touches a socket: the vehicle sends the raw frame
(``msg.get_msgbuf()``, so a signed packet keeps its signature, as ArduPilot's
``_mavlink_resend_uart`` does) on the links :meth:`Router.route` returns.

Rules (ArduPilot ``MAVLink_routing::check_and_forward`` / ``forward`` / ``learn_route``):

- Routes ``(sysid, compid, link)`` are learned from every accepted packet, except from
  sysid 0 and from our own sysid/compid (a loopback, which is not forwarded either).
- RADIO / RADIO_STATUS are never forwarded.
- HEARTBEAT goes to every other active link except links where that sysid/compid is known.
- A message without target_system (or with 0) is a broadcast: forwarded to every other
  active link *and* handled by the vehicle.
- A message for our sysid and our compid is handled, not forwarded. For our sysid with no
  or 0 target_component it is handled and also goes to the links where another component
  of our system was seen.
- A message for another system goes to the links where that system (and, when it names
  one, that component) was seen; never back to the link it came from.

Bounds (the link is hostile, any sysid may send):

- the route table holds at most ``capacity`` routes; a new route evicts the least recently
  seen one (counted);
- at most ``budget_bytes_per_s`` forwarded bytes per second per output link and input
  link (a token bucket of one second's worth for each pair, so a flood arriving on one link
  cannot use up what the others may forward; an output link gets at most (links - 1) x the
  budget); beyond it a packet is dropped for that output link and counted;
- never forwarded: packets that are not authentic when signing is on (unsigned, another
  key, replayed: the codec has marked them), and packets the parser could not verify
  (malformed frames never get here; a message id unknown to our dialect has an unverified
  CRC, so it is dropped and counted too). ArduPilot forwards unsigned packets its
  accept-unsigned callback lets in; with a key we forward only signed ones.

Links are known by a key (:meth:`Router.add_link` returns it, never reused), not by their
position in a list: :meth:`Router.remove_link` forgets a link that went away (a TCP client
leaving) with its routes and budgets, and the others keep their keys.

"Active" links: ArduPilot forwards broadcasts to the links that have routes and heartbeats
to the links that have received MAVLink. Here both go to links that have received at least
one accepted packet, so that a full route table (strangers' sysids) cannot cut the
operator's link off the broadcasts.
"""

from __future__ import annotations

from collections import OrderedDict
from dataclasses import dataclass, field
from typing import Any

from asvpilot.link.codec import mavlink

__all__ = [
    "FORWARD_BUDGET_BYTES_PER_S",
    "ROUTE_CAPACITY",
    "Inbound",
    "Router",
    "RouterCounters",
    "inbound_from_message",
]

ROUTE_CAPACITY = 32
"""Routes kept (ArduPilot: MAVLINK_MAX_ROUTES = 20 on boards with more than 16-bit CPUs)."""

FORWARD_BUDGET_BYTES_PER_S = 10_000
"""Forwarded bytes per output link per second (a 115200 baud telemetry radio carries ~11 kB/s).
"""

NO_TARGET = -1
_NOT_FORWARDED = frozenset(
    {mavlink.MAVLINK_MSG_ID_RADIO_STATUS, mavlink.MAVLINK_MSG_ID_RADIO}
)  # ArduPilot: "don't forward RADIO packets"
_MAX_FRAME_BYTES = 280  # MAVLink 2: 10 header + 255 payload + 2 CRC + 13 signature


@dataclass(frozen=True)
class Inbound:
    """What the router needs to know about one received, parsed packet."""

    link: int
    sysid: int
    compid: int
    msgid: int
    target_system: int
    """NO_TARGET (-1) when the message has no target_system field."""
    target_component: int
    """NO_TARGET (-1) when the message has no target_component field."""
    size_bytes: int
    authentic: bool
    """Signed with our key (and not replayed), or signing is off."""
    verified: bool
    """A message of our dialect with a checked CRC and a plausible frame."""


def inbound_from_message(msg: Any, link: int, *, signing: bool) -> Inbound:
    """Describe a message parsed by :class:`asvpilot.link.codec.MavCodec` for the router.

    Targets come from fields named target_system / target_component, as mavgen's message
    entries (which ArduPilot's ``get_targets`` reads) define them: MANUAL_CONTROL's
    ``target`` is not one, so ArduPilot forwards MANUAL_CONTROL as a broadcast, and so do we.
    """
    names = getattr(msg, "fieldnames", ())
    buf = msg.get_msgbuf()
    known = not msg.get_type().startswith("UNKNOWN")
    frame_ok = 8 <= len(buf) <= _MAX_FRAME_BYTES and buf[0] in (
        mavlink.PROTOCOL_MARKER_V1,
        mavlink.PROTOCOL_MARKER_V2,
    )
    return Inbound(
        link=link,
        sysid=msg.get_srcSystem(),
        compid=msg.get_srcComponent(),
        msgid=msg.get_msgId(),
        target_system=int(msg.target_system) if "target_system" in names else NO_TARGET,
        target_component=(int(msg.target_component) if "target_component" in names else NO_TARGET),
        size_bytes=len(buf),
        authentic=bool(msg.get_signed()) or not signing,
        verified=known and frame_ok,
    )


@dataclass
class _Bucket:
    tokens: float
    last_s: float | None = None


@dataclass
class RouterCounters:
    """Everything the router decided, under a fixed set of names (per-link entries for the
    links the router has now, keyed by link key; a removed link's go to the ``retired_*``
    totals, so the tables stay as small as the link list)."""

    routes_learned: int = 0
    routes_evicted: int = 0
    routes_dropped: int = 0
    """Routes forgotten because their link went away."""
    loopback: int = 0
    not_authentic: int = 0
    unverified: int = 0
    forwarded_packets: dict[int, int] = field(default_factory=dict)
    forwarded_bytes: dict[int, int] = field(default_factory=dict)
    over_budget: dict[int, int] = field(default_factory=dict)
    """Packets not forwarded on that link because its byte budget was spent."""
    retired_forwarded: int = 0
    retired_over_budget: int = 0

    def add(self, link: int) -> None:
        self.forwarded_packets[link] = 0
        self.forwarded_bytes[link] = 0
        self.over_budget[link] = 0

    def retire(self, link: int) -> None:
        self.retired_forwarded += self.forwarded_packets.pop(link, 0)
        self.retired_over_budget += self.over_budget.pop(link, 0)
        self.forwarded_bytes.pop(link, None)

    def summary(self) -> str:
        """One short line for the SITL log ('' while nothing was routed or refused)."""
        fwd = sum(self.forwarded_packets.values()) + self.retired_forwarded
        drop = sum(self.over_budget.values()) + self.retired_over_budget
        refused = self.not_authentic + self.unverified + self.loopback
        if not (fwd or drop or refused or self.routes_learned):
            return ""
        return (
            f"routes={self.routes_learned - self.routes_evicted - self.routes_dropped} "
            f"evicted={self.routes_evicted} fwd={fwd} fwd_budget_drop={drop} "
            f"fwd_refused={refused}"
        )


class Router:
    """Routing decisions for one vehicle (sysid, compid) over a changing set of links.

    Parameters
    ----------
    sysid, compid : int
        The vehicle's own identity.
    capacity : int
        Route table size; the least recently seen route is evicted for a new one.
    budget_bytes_per_s : float
        Forwarded bytes per second per (input link, output link); bursts of one second's
        worth.
    """

    def __init__(
        self,
        sysid: int,
        compid: int,
        *,
        capacity: int = ROUTE_CAPACITY,
        budget_bytes_per_s: float = FORWARD_BUDGET_BYTES_PER_S,
    ) -> None:
        if capacity < 1 or budget_bytes_per_s <= 0:
            raise ValueError("capacity must be >= 1 and the byte budget > 0")
        self.sysid = sysid
        self.compid = compid
        self.capacity = capacity
        self.budget_bytes_per_s = float(budget_bytes_per_s)
        self.routes: OrderedDict[tuple[int, int, int], None] = OrderedDict()
        """(sysid, compid, link), least recently seen first."""
        self.active: dict[int, bool] = {}
        """Link key -> has received an accepted packet (insertion order = added order)."""
        self._next_key = 0
        self._buckets: dict[tuple[int, int], _Bucket] = {}
        """(input link, output link) -> its byte budget; at most links^2 entries."""
        self.counters = RouterCounters()

    def add_link(self) -> int:
        """Register one more link; returns its key (0, 1, 2, ... in order, never reused)."""
        key = self._next_key
        self._next_key += 1
        self.active[key] = False
        self.counters.add(key)
        return key

    def remove_link(self, key: int) -> None:
        """Forget a link that went away: its routes, its budgets, its counters (folded into
        the totals). Unknown keys are ignored."""
        if self.active.pop(key, None) is None:
            return
        gone = [r for r in self.routes if r[2] == key]
        for r in gone:
            del self.routes[r]
        self.counters.routes_dropped += len(gone)
        for pair in [p for p in self._buckets if key in p]:
            del self._buckets[pair]
        self.counters.retire(key)

    # ------------------------------------------------------------------ decisions
    def route(self, pkt: Inbound, now_s: float) -> list[int]:
        """Learn from ``pkt`` and return the links to forward it to (within their budgets).

        ``now_s``: a monotonic wall clock [s] for the byte budgets.
        """
        c = self.counters
        if pkt.link not in self.active:
            raise ValueError(f"unknown link {pkt.link}")
        if pkt.sysid == self.sysid and pkt.compid == self.compid:
            c.loopback += 1  # our own packet came back (ArduPilot: neither learned nor sent)
            return []
        if not pkt.authentic:
            c.not_authentic += 1
            return []
        if not pkt.verified:
            c.unverified += 1
            return []
        self.active[pkt.link] = True
        self._learn(pkt)
        if pkt.msgid in _NOT_FORWARDED:
            return []
        if pkt.msgid == mavlink.MAVLINK_MSG_ID_HEARTBEAT:
            known = {link for (s, cid, link) in self.routes if s == pkt.sysid and cid == pkt.compid}
            out = [i for i, on in self.active.items() if on and i != pkt.link and i not in known]
        else:
            out = self._targets(pkt)
        return [i for i in out if self._spend(pkt.link, i, pkt.size_bytes, now_s)]

    def for_us(self, pkt: Inbound) -> bool:
        """Whether the vehicle itself is addressed (ArduPilot's ``process_locally``)."""
        ts, tc = pkt.target_system, pkt.target_component
        broadcast_system = ts in (0, NO_TARGET)
        match_system = broadcast_system or ts == self.sysid
        return match_system and (tc in (0, NO_TARGET) or tc == self.compid)

    def _targets(self, pkt: Inbound) -> list[int]:
        ts, tc = pkt.target_system, pkt.target_component
        broadcast_system = ts in (0, NO_TARGET)
        broadcast_component = tc in (0, NO_TARGET)
        match_system = broadcast_system or ts == self.sysid
        if self.for_us(pkt) and not broadcast_system and not broadcast_component:
            return []  # it can only be for us
        if broadcast_system:
            return [i for i, on in self.active.items() if on and i != pkt.link]
        out: list[int] = []
        for s, cid, link in self.routes:
            if (
                link != pkt.link
                and link not in out
                and s == ts
                and (broadcast_component or cid == tc or not match_system)
            ):
                out.append(link)
        return out

    def _learn(self, pkt: Inbound) -> None:
        if pkt.sysid == 0:
            return
        key = (pkt.sysid, pkt.compid, pkt.link)
        if key in self.routes:
            self.routes.move_to_end(key)
            return
        if len(self.routes) >= self.capacity:
            self.routes.popitem(last=False)
            self.counters.routes_evicted += 1
        self.routes[key] = None
        self.counters.routes_learned += 1

    def _spend(self, src: int, link: int, size: int, now_s: float) -> bool:
        cap = self.budget_bytes_per_s
        b = self._buckets.get((src, link))
        if b is None:
            b = self._buckets[(src, link)] = _Bucket(tokens=cap)
        if b.last_s is not None and now_s > b.last_s:
            b.tokens = min(cap, b.tokens + (now_s - b.last_s) * cap)
        if b.last_s is None or now_s > b.last_s:
            b.last_s = now_s
        c = self.counters
        if size > b.tokens:
            c.over_budget[link] += 1
            return False
        b.tokens -= size
        c.forwarded_packets[link] += 1
        c.forwarded_bytes[link] += size
        return True
