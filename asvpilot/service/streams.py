"""Stream negotiation and command bookkeeping: what we asked the vehicle and what it answered.

- :class:`RateMeter` measures the rate of the streams we depend on (a bounded set of types).
- :class:`Commands` sends COMMAND_LONG and matches COMMAND_ACKs: an ACK counts only when it
  is addressed to us and for a command we sent in the last :data:`ACK_WINDOW_S` (docs/security.md,
  D2); every refusal is counted under a key from a fixed set.
- :class:`StreamRequests` asks for LOCAL_POSITION_NED and ATTITUDE at ``link.stream_hz`` (and
  the feedback stream, when there is one) with SET_MESSAGE_INTERVAL, again every second until
  the observed rate reaches 80 % of the request.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from asvpilot.service.config import LinkConfig
from asvpilot.service.messages import command_long

__all__ = ["ACK_WINDOW_S", "OUR_COMMANDS", "Commands", "RateMeter", "StreamRequests", "Wanted"]

RATED_TYPES = ("LOCAL_POSITION_NED", "ATTITUDE", "HEARTBEAT", "RC_CHANNELS", "SERVO_OUTPUT_RAW")
"""Message types whose rates are measured (a bounded set)."""

OUR_COMMANDS = {
    mavlink.MAV_CMD_SET_MESSAGE_INTERVAL: "SET_MESSAGE_INTERVAL",
    mavlink.MAV_CMD_DO_SET_MODE: "DO_SET_MODE",
    mavlink.MAV_CMD_COMPONENT_ARM_DISARM: "ARM_DISARM",
}
ACK_WINDOW_S = 5.0
FEEDBACK_REQUESTS_MAX = 5


class RateMeter:
    """Messages per second of each type in :data:`RATED_TYPES` over the last ``window`` s."""

    def __init__(self, window: float = 2.0) -> None:
        self.window = window
        self.times: dict[str, deque[float]] = {m: deque() for m in RATED_TYPES}
        self.last_seen: dict[str, float] = {}

    def hit(self, mtype: str, now: float) -> None:
        q = self.times.get(mtype)
        if q is None:
            return
        q.append(now)
        self.last_seen[mtype] = now
        while q and q[0] < now - self.window:
            q.popleft()

    def rate(self, mtype: str, now: float) -> float:
        q = self.times.get(mtype)
        if not q:
            return 0.0
        while q and q[0] < now - self.window:
            q.popleft()
        return len(q) / self.window


class Commands:
    """COMMAND_LONG out, COMMAND_ACK in.

    Parameters
    ----------
    link : LinkConfig
        ``sysid`` (ACKs addressed to another system are not ours) and the vehicle's
        ``vehicle_sysid`` / ``vehicle_compid`` (where commands go).
    reject : callable
        ``reject(reason)`` counts a refused ACK (bounded keys).
    """

    def __init__(self, link: LinkConfig, *, reject: Callable[[str], None]) -> None:
        self.our_sysid = link.sysid
        self.target = (link.vehicle_sysid, link.vehicle_compid)
        self.reject = reject
        self.pending: dict[int, float] = {}
        """Command id -> when we last sent it."""

    def send(self, now: float, command: int, *params: float) -> Any:
        """The COMMAND_LONG to send now (recorded as pending)."""
        self.pending[command] = now
        return command_long(self.target[0], self.target[1], command, *params)

    def expire(self, now: float) -> None:
        """Forget commands older than the ACK window."""
        for cmd, t in list(self.pending.items()):
            if now - t > ACK_WINDOW_S:
                del self.pending[cmd]

    def on_ack(self, msg: Any) -> tuple[int, int] | None:
        """(command, result) of an ACK for one of our pending commands, else None (counted)."""
        target = getattr(msg, "target_system", 0)
        if target not in (0, self.our_sysid):
            self.reject("ack addressed to another system")
            return None
        cmd = int(msg.command)
        if cmd not in self.pending:
            self.reject("ack for a command we did not send")
            return None
        result = int(msg.result)
        if result != mavlink.MAV_RESULT_ACCEPTED:
            shown = result if 0 <= result <= 9 else "other"
            self.reject(f"command {OUR_COMMANDS.get(cmd, 'other')} refused (result {shown})")
        return cmd, result


@dataclass(frozen=True)
class Wanted:
    """One stream we need: its name, message id and rate [Hz]."""

    mtype: str
    msgid: int
    hz: float


class StreamRequests:
    """Re-requests each wanted stream every second while it arrives below 80 % of its rate.

    ``feedback`` (optional) is asked at most :data:`FEEDBACK_REQUESTS_MAX` times per vehicle
    boot: a vehicle that does not have it must not be asked forever.
    """

    def __init__(self, state_hz: float, feedback: Wanted | None) -> None:
        self.wanted = (
            Wanted("LOCAL_POSITION_NED", mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED, state_hz),
            Wanted("ATTITUDE", mavlink.MAVLINK_MSG_ID_ATTITUDE, state_hz),
        )
        self.feedback = feedback
        self.rates = RateMeter()
        self.ok: set[int] = set()
        self.feedback_requests = 0
        self.next_request = 0.0

    def reset(self) -> None:
        """The vehicle rebooted: its intervals are gone, ask again from scratch."""
        self.ok.clear()
        self.feedback_requests = 0
        self.next_request = 0.0

    def due(self, now: float) -> list[Wanted]:
        """The streams to request now (none more than once a second)."""
        if now < self.next_request:
            return []
        self.next_request = now + 1.0
        wanted = list(self.wanted)
        if self.feedback is not None and self.feedback_requests < FEEDBACK_REQUESTS_MAX:
            wanted.append(self.feedback)
        out = []
        for w in wanted:
            rate = self.rates.rate(w.mtype, now)
            if rate >= 0.8 * w.hz:
                self.ok.add(w.msgid)
            elif w.msgid not in self.ok or rate < 0.5 * w.hz:
                self.ok.discard(w.msgid)
                out.append(w)
                if w is self.feedback:
                    self.feedback_requests += 1
        return out
