"""One connection of the SITL vehicle: its codec, its stream schedule, its identity."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from asvpilot.link.codec import MavCodec

__all__ = ["SitlLink"]


@dataclass(eq=False)
class SitlLink:
    """One link of the vehicle (a UDP socket, a serial port or one TCP client).

    ``key`` is given by :meth:`SitlVehicle.add_link` and never reused: the router and the
    vehicle find a link by it, not by its position in a list, so that a link that goes away
    (a TCP client leaving) cannot shift the others.
    """

    name: str
    codec: MavCodec
    send_bytes: Callable[[bytes], bool]
    key: int = -1
    intervals: dict[int, float] = field(default_factory=dict)
    """Stream interval per message id [s]; absent or <= 0 = off."""
    due: dict[int, float] = field(default_factory=dict)
    """Sim time [s] each stream is next due."""
    param_list_wall: float | None = None
    """Wall time [s] the last full parameter list was sent on this link."""
    param_list_pending: bool = False
    """A PARAM_REQUEST_LIST arrived within the rate limit: one more list is due."""

    def send(self, msg: Any) -> None:
        """Pack and send one message (a refused write is counted, never raised)."""
        self.send_raw(self.codec.pack(msg))

    def send_many(self, msgs: list[Any]) -> None:
        """Several messages in one write (one datagram on UDP, as a firmware's UART buffer
        often gives them): the lockstep's pose and attitude of one step."""
        self.send_raw(b"".join(self.codec.pack(m) for m in msgs))

    def send_raw(self, data: bytes) -> None:
        """Send bytes as they are (forwarded frames, the boot text)."""
        if not self.send_bytes(data):
            self.codec.counters.tx_dropped += 1
