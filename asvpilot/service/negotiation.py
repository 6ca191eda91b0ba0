"""Stream negotiation: get the state streams at the highest rate the autopilot accepts.

The service asks for LOCAL_POSITION_NED and ATTITUDE at ``link.stream_hz`` with
SET_MESSAGE_INTERVAL (MAV_CMD 511). An autopilot may refuse: ArduPilot answers a rate above
0.8 x ``SCHED_LOOP_RATE`` with MAV_RESULT_DENIED (Rover's default loop, 50 Hz, allows 40 Hz),
others FAILED or UNSUPPORTED; or it accepts and silently sends less. Without this the service
ran on the ~1 Hz default pose and flapped between TRACKING and FAILSAFE (issue 21).

Rules (pure, time passed in):

- One request in flight at a time: the COMMAND_ACK of SET_MESSAGE_INTERVAL does not name the
  message, so the answer is matched to the one outstanding request.
- DENIED / FAILED / UNSUPPORTED / TEMPORARILY_REJECTED: ask the next rate down the ladder
  (:data:`LADDER_HZ`, below the refused one) until one is accepted or the ladder ends.
- ACCEPTED: that is the negotiated rate. If the stream then arrives, but at less than 80 %
  of it, ask again (up to :data:`MAX_RETRIES` times, once per ``retry_s``); after that, step down
  one rung (the autopilot accepted what it cannot deliver). A stream that does not arrive
  at all is waited for, not stepped down: ArduPilot sends no LOCAL_POSITION_NED until its
  EKF has an origin, whatever the rate.
- No answer within ``ack_timeout_s``: counted as a try (unless the stream then arrives at
  the rate: taken as accepted); after :data:`MAX_RETRIES` the next rung. A stream that
  already arrives at the rate wanted is not asked for at all.
- The operator is told **once** per stream when the rate it runs at (accepted *and*
  delivered) differs from the one asked for (a notice: a log line and a STATUSTEXT), and
  once when it falls below ``min_hz`` (``below_minimum`` names it; the service does not
  track then).

The rate the control loop should plan on is :meth:`StreamNegotiator.planned_hz`: the lowest
negotiated rate of the pose streams (never more than asked for).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

__all__ = ["LADDER_HZ", "StreamNegotiator", "StreamRequest"]

#: Rates tried from the top down when the autopilot refuses one [Hz].
LADDER_HZ = (400.0, 200.0, 100.0, 50.0, 40.0, 25.0, 20.0, 10.0, 5.0, 2.0, 1.0)
#: A stream counts as delivered at this fraction of the negotiated rate.
DELIVERED_FRACTION = 0.8
MAX_RETRIES = 3

# MAV_RESULT values (common.xml)
_ACCEPTED = 0
_REFUSED = {1: "TEMPORARILY_REJECTED", 2: "DENIED", 3: "UNSUPPORTED", 4: "FAILED"}


@dataclass(frozen=True)
class StreamRequest:
    """One SET_MESSAGE_INTERVAL to send: message id and interval [us]."""

    msgid: int
    name: str
    hz: float

    @property
    def interval_us(self) -> float:
        return 1e6 / self.hz


@dataclass
class _Stream:
    name: str
    msgid: int
    wanted_hz: float
    asking_hz: float
    accepted_hz: float | None = None
    tries: int = 0
    """Requests at ``asking_hz`` not answered."""
    undelivered: int = 0
    """Re-requests of an accepted rate that did not arrive."""
    refused: list[str] = field(default_factory=list)
    """'50 Hz DENIED', ... in order (bounded by the ladder)."""
    exhausted: bool = False
    delivered: bool = False
    """The accepted rate has been seen to arrive."""
    told: float | None = None
    """The rate the operator was last told about."""
    told_minimum: bool = False


class StreamNegotiator:
    """Negotiates the rates of a few streams (see the module docstring).

    ``streams`` maps message name -> (message id, wanted rate [Hz]); ``pose`` names the
    streams the control loop depends on (their lowest rate is :meth:`planned_hz`).
    """

    def __init__(
        self,
        streams: dict[str, tuple[int, float]],
        *,
        pose: tuple[str, ...] = ("LOCAL_POSITION_NED", "ATTITUDE"),
        min_hz: float = 0.0,
        retry_s: float = 1.0,
        ack_timeout_s: float = 1.5,
    ) -> None:
        self.streams = {n: _Stream(n, msgid, hz, hz) for n, (msgid, hz) in streams.items()}
        self.pose = tuple(p for p in pose if p in self.streams)
        self.min_hz = min_hz
        self.retry_s = retry_s
        self.ack_timeout_s = ack_timeout_s
        self.in_flight: tuple[str, float, float] | None = None
        """(stream, rate, sent at) of the one request waiting for its answer."""
        self.next_check: dict[str, float] = {}
        self.requests = 0
        self.refusals = 0
        self._turn = 0

    # ------------------------------------------------------------------ decisions
    def poll(
        self, now: float, delivered_hz: Callable[[str], float]
    ) -> tuple[StreamRequest | None, list[str]]:
        """The next request to send (or None) and notices for the operator."""
        notices: list[str] = []
        if self.in_flight is not None:
            name, hz, sent = self.in_flight
            if now - sent < self.ack_timeout_s:
                return None, notices
            self.in_flight = None  # unanswered: a try that did not work, unless it arrives
            s = self.streams[name]
            if delivered_hz(name) >= DELIVERED_FRACTION * hz:
                s.accepted_hz = hz
                s.tries = 0
            elif s.tries >= MAX_RETRIES:
                s.refused.append(f"{hz:g} Hz unanswered")
                self._step_down(s)
                notices += self._notices(s)
        order = list(self.streams.values())
        order = order[self._turn :] + order[: self._turn]  # round robin: none starves
        for s in order:
            if s.exhausted or now < self.next_check.get(s.name, 0.0):
                continue
            got = delivered_hz(s.name)
            if s.accepted_hz is None and got >= DELIVERED_FRACTION * s.asking_hz:
                s.accepted_hz = s.asking_hz  # it arrives as wanted: nothing to ask
            if s.accepted_hz is not None:
                if got >= DELIVERED_FRACTION * s.accepted_hz:
                    s.undelivered = 0
                    s.delivered = True
                    notices += self._notices(s)
                    continue
                if got == 0.0:
                    # nothing arrives at all: the autopilot has nothing to send yet (no EKF
                    # origin: LOCAL_POSITION_NED), not a rate it cannot keep; wait for it
                    continue
                if s.undelivered >= MAX_RETRIES:  # accepted, never delivered: ask for less
                    s.refused.append(f"{s.accepted_hz:g} Hz accepted but {got:.1f} Hz delivered")
                    s.asking_hz = s.accepted_hz
                    s.accepted_hz = None
                    self._step_down(s)
                    notices += self._notices(s)
                    if s.exhausted:
                        continue
                else:
                    s.undelivered += 1
            s.tries += 1
            self.next_check[s.name] = now + self.retry_s
            self.in_flight = (s.name, s.asking_hz, now)
            self._turn = (list(self.streams).index(s.name) + 1) % len(self.streams)
            self.requests += 1
            return StreamRequest(s.msgid, s.name, s.asking_hz), notices
        return None, notices

    def on_ack(self, now: float, result: int) -> list[str]:
        """The answer to the request in flight (COMMAND_ACK of SET_MESSAGE_INTERVAL)."""
        if self.in_flight is None:
            return []
        name, hz, _sent = self.in_flight
        self.in_flight = None
        s = self.streams[name]
        if result == _ACCEPTED:
            if s.accepted_hz != hz:
                s.undelivered = 0
                s.delivered = False
            s.accepted_hz = hz
            s.tries = 0
            self.next_check[name] = now + self.retry_s  # give it time to arrive
            return []  # the operator hears of it once it is delivered (poll)
        self.refusals += 1
        s.refused.append(f"{hz:g} Hz {_REFUSED.get(result, f'result {result}')}")
        self._step_down(s)
        self.next_check[name] = now  # ask the next rate at once
        return self._notices(s)

    def _step_down(self, s: _Stream) -> None:
        s.tries = s.undelivered = 0
        lower = [r for r in LADDER_HZ if r < s.asking_hz - 1e-9]
        if lower:
            s.asking_hz = lower[0]
        else:
            s.exhausted = True

    def _notices(self, s: _Stream) -> list[str]:
        out: list[str] = []
        rate = s.accepted_hz
        if rate is not None and rate != s.wanted_hz and s.told != rate:
            s.told = rate
            why = ", ".join(s.refused[-3:])
            out.append(f"stream {s.name}: {rate:g} Hz (asked {s.wanted_hz:g} Hz; {why})")
        if s.exhausted and s.told != -1.0:
            s.told = -1.0
            what = "never delivered" if "delivered" in " ".join(s.refused) else "refused"
            out.append(f"stream {s.name}: {what} at any rate ({', '.join(s.refused[-3:])})")
        if not s.told_minimum and s.name in self.pose and self.min_hz > 0:
            low = s.exhausted or (rate is not None and rate < self.min_hz)
            if low:
                s.told_minimum = True
                out.append(
                    f"stream {s.name}: {'none' if s.exhausted else f'{rate:g} Hz'} is below "
                    f"the minimum {self.min_hz:g} Hz: not tracking"
                )
        return out

    # ------------------------------------------------------------------ results
    def negotiated_hz(self, name: str) -> float | None:
        s = self.streams.get(name)
        return None if s is None else s.accepted_hz

    def planned_hz(self) -> float | None:
        """The lowest accepted rate of the pose streams (None until all are accepted)."""
        rates = [self.streams[p].accepted_hz for p in self.pose]
        if not rates or any(r is None for r in rates):
            return None
        return min(r for r in rates if r is not None)

    def settled_hz(self) -> float | None:
        """The lowest rate of the pose streams once every one is accepted *and* seen to
        arrive at it (None before, and when one is refused at every rate): the rate the
        control loop can run at."""
        streams = [self.streams[p] for p in self.pose]
        if not streams or any(s.accepted_hz is None or not s.delivered for s in streams):
            return None
        return min(s.accepted_hz for s in streams if s.accepted_hz is not None)

    def below_minimum(self) -> str:
        """'' or why the negotiated pose streams are too slow to track: refused at every
        rate, or accepted below ``min_hz`` (names the stream and rate)."""
        for p in self.pose:
            s = self.streams[p]
            if s.exhausted:
                return f"stream {p} refused at every rate (minimum {self.min_hz:g} Hz)"
            if s.accepted_hz is not None and s.accepted_hz < self.min_hz:
                return f"stream {p} at {s.accepted_hz:g} Hz, below the minimum {self.min_hz:g} Hz"
        return ""

    def negotiating(self) -> list[str]:
        """The pose streams whose rate is not settled yet (accepted and seen to arrive)."""
        return [
            p
            for p in self.pose
            if not self.streams[p].exhausted
            and (self.streams[p].accepted_hz is None or not self.streams[p].delivered)
        ]

    def reset(self) -> None:
        """The vehicle rebooted: its stream settings are gone, negotiate again."""
        for s in self.streams.values():
            s.asking_hz, s.accepted_hz, s.exhausted, s.delivered = s.wanted_hz, None, False, False
            s.tries = s.undelivered = 0
            s.refused.clear()
        self.in_flight = None
        self.next_check.clear()
