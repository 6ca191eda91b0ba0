"""Stream negotiation and command bookkeeping: what we asked the vehicle and what it answered.

- :class:`RateMeter` measures the rate of the streams we depend on (a bounded set of types).
- :class:`Commands` sends COMMAND_LONG and matches COMMAND_ACKs: an ACK counts only when it
  is addressed to us and for a command we sent in the last :data:`ACK_WINDOW_S` (docs/security.md,
  D2); every refusal is counted under a key from a fixed set.
- :class:`StreamRequests` asks for LOCAL_POSITION_NED and ATTITUDE at ``link.stream_hz`` (and
  the feedback stream, when there is one) with SET_MESSAGE_INTERVAL and steps down to the
  highest rate the autopilot accepts and delivers (:mod:`asvpilot.service.negotiation`).
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from asvpilot.service.config import LinkConfig, ServiceConfig
from asvpilot.service.messages import command_long
from asvpilot.service.negotiation import StreamNegotiator

__all__ = [
    "ACK_WINDOW_S",
    "OUR_COMMANDS",
    "STALE_PERIODS",
    "Commands",
    "PoseRate",
    "RateMeter",
    "StreamRequests",
    "Wanted",
    "streams_for",
]

RATED_TYPES = ("LOCAL_POSITION_NED", "ATTITUDE", "HEARTBEAT", "RC_CHANNELS", "SERVO_OUTPUT_RAW")
"""Message types whose rates are measured (a bounded set)."""

OUR_COMMANDS = {
    mavlink.MAV_CMD_SET_MESSAGE_INTERVAL: "SET_MESSAGE_INTERVAL",
    mavlink.MAV_CMD_DO_SET_MODE: "DO_SET_MODE",
    mavlink.MAV_CMD_COMPONENT_ARM_DISARM: "ARM_DISARM",
}
ACK_WINDOW_S = 5.0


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

    def latest_hz(self, mtype: str) -> float:
        """The rate the last two messages of ``mtype`` imply (0 with fewer than two)."""
        q = self.times.get(mtype)
        if not q or len(q) < 2 or q[-1] <= q[-2]:
            return 0.0
        return 1.0 / (q[-1] - q[-2])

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
    """The streams we need, negotiated (:class:`~asvpilot.service.negotiation.StreamNegotiator`):
    LOCAL_POSITION_NED and ATTITUDE at ``state_hz`` (stepping down to what the autopilot
    accepts and delivers, never below ``min_hz`` without saying so), and the optional
    ``feedback`` stream. One SET_MESSAGE_INTERVAL is in flight at a time, so that its
    COMMAND_ACK (which does not name the message) answers the right request.
    """

    def __init__(self, state_hz: float, feedback: Wanted | None, *, min_hz: float = 0.0) -> None:
        self.wanted = (
            Wanted("LOCAL_POSITION_NED", mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED, state_hz),
            Wanted("ATTITUDE", mavlink.MAVLINK_MSG_ID_ATTITUDE, state_hz),
        )
        self.feedback = feedback
        streams = {w.mtype: (w.msgid, w.hz) for w in self.wanted}
        if feedback is not None:
            streams[feedback.mtype] = (feedback.msgid, feedback.hz)
        self.negotiator = StreamNegotiator(streams, min_hz=min_hz)
        self.rates = RateMeter()
        self.fast: set[str] = set()
        """Pose streams that have arrived at ``min_hz`` or faster at least once."""

    def reset(self) -> None:
        """The vehicle rebooted: its intervals are gone, ask again from scratch."""
        self.negotiator.reset()
        self.fast.clear()

    def due(self, now: float) -> tuple[Wanted | None, list[str]]:
        """The stream to request now (at most one in flight) and notices for the operator."""
        req, notices = self.negotiator.poll(now, lambda m: self.rates.rate(m, now))
        if req is None:
            return None, notices
        return Wanted(req.name, req.msgid, req.hz), notices

    def request(self, now: float, commands: Commands) -> tuple[Any, list[str]]:
        """The SET_MESSAGE_INTERVAL to send now (or None, :meth:`due`) and the notices."""
        w, notices = self.due(now)
        if w is None:
            return None, notices
        cmd = commands.send(now, mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, w.msgid, 1e6 / w.hz)
        return cmd, notices

    def on_ack(self, now: float, result: int) -> list[str]:
        """The COMMAND_ACK of our SET_MESSAGE_INTERVAL (accepted or not)."""
        return self.negotiator.on_ack(now, result)

    def planned_hz(self) -> float | None:
        """The negotiated rate of the pose streams (None until both are settled)."""
        return self.negotiator.planned_hz()

    def settled_hz(self) -> float | None:
        """The pose streams' rate once accepted and delivered (the control loop's rate)."""
        return self.negotiator.settled_hz()

    def below_minimum(self) -> str:
        """'' or why the pose streams are too slow to track, naming the stream and rate:
        once negotiated, the negotiated rate; before, the rate the last two messages of a
        stream imply (so that a ~1 Hz default stream does not start tracking that then
        falls into FAILSAFE between two poses while a faster rate is being asked for)."""
        if self.negotiator.min_hz <= 0.0:
            return ""  # no minimum (on_state: a lockstep vehicle streams as fast as we step)
        why = self.negotiator.below_minimum()
        if why:
            return why
        for name in self.negotiator.negotiating():  # every one of the pair, not the first
            if name in self.fast:
                continue
            hz = self.rates.latest_hz(name)
            if hz >= self.negotiator.min_hz:
                self.fast.add(name)  # it has come fast enough once: no longer a reason
            elif hz == 0.0:
                return f"measuring the {name} rate"
            else:
                return (
                    f"waiting for the {name} rate: {hz:.1f} Hz so far, asking "
                    f"{self.negotiator.streams[name].asking_hz:g} Hz"
                )
        return ""


STALE_PERIODS = 3.0
"""The stale timeout is at least this many periods of the negotiated pose rate."""


@dataclass(frozen=True)
class PoseRate:
    """The control loop's rate and the stale timeout, from the negotiated pose rate (pure).

    ``configured_hz`` is ``control.rate_hz``; ``follows`` is False for the on_state schedule
    (it steps on each pose pair: its rate is the vehicle's already); ``min_hz`` is the
    minimum pose rate (below it the service does not track, and the loop keeps its rate)."""

    configured_hz: float
    base_stale_s: float
    follows: bool
    min_hz: float

    def stale_timeout_s(self, planned_hz: float | None) -> float:
        """``safety.stale_timeout_s``, or 3 periods of the negotiated pose rate when that is
        longer: a pose stream the autopilot holds at a lower rate is not stale between
        two of its messages (no flapping on a rate we asked for and did not get)."""
        base = self.base_stale_s
        return (
            base if planned_hz is None or planned_hz <= 0 else max(base, STALE_PERIODS / planned_hz)
        )

    def follow(self, settled_hz: float | None, current_hz: float) -> tuple[float | None, str]:
        """(new loop rate or None, what to tell the operator). Fixed schedule: run at the rate
        the pose streams are accepted *and* delivered at when that is below
        ``control.rate_hz`` (a 40 Hz pose stepped at 50 Hz steps on the same pose twice in 4
        of 5 ticks), never above it. Only a settled rate moves it (never one asked for and
        not got)."""
        if not self.follows or settled_hz is None or settled_hz < self.min_hz:
            return None, ""
        hz = min(self.configured_hz, settled_hz)
        if abs(hz - current_hz) < 1e-9:
            return None, ""
        if hz < self.configured_hz:
            ours = f"control.rate_hz {self.configured_hz:g}"
            return hz, f"control loop at {hz:g} Hz, the pose rate ({ours})"
        return hz, f"control loop back at {hz:g} Hz (control.rate_hz)"


def streams_for(cfg: ServiceConfig, feedback: Any) -> tuple[StreamRequests, PoseRate]:
    """The streams a configuration needs (the pose pair at ``link.stream_hz``, ``feedback``'s
    message at ``link.feedback_hz``) and its :class:`PoseRate`."""
    link, on_state = cfg.link, cfg.control.schedule == "on_state"
    fb_hz = link.feedback_hz
    streams = StreamRequests(
        link.stream_hz,
        Wanted(feedback.mtype, feedback.msgid, fb_hz) if fb_hz > 0 else None,
        # on_state (lockstep): the vehicle steps when we do, its rate is ours: no minimum
        min_hz=0.0 if on_state else min(link.min_stream_hz, link.stream_hz),
    )
    rate = PoseRate(
        configured_hz=cfg.control.rate_hz,
        base_stale_s=cfg.safety.stale_timeout_s,
        follows=not on_state,
        min_hz=streams.negotiator.min_hz,
    )
    return streams, rate
