"""What the operator is told, and how often: one line per change, a summary while it lasts.

While a cause lasts (a stale pose, a lost vehicle) its reason text changes every tick
("pose stale (0.52 s)", "(0.54 s)", ...). Printed per change, that was 77 lines for a 2 s
outage and 554 in 45 s without the vehicle (issue 21), burying the transitions in the journal.
:class:`ReasonReporter` keys a reason by its words (numbers taken out): a new key is a line;
the same key again is not, except for a summary with how long it has lasted and how many
times it was seen: ``summary_s`` (10 s) after it began, then at doubling intervals up to
:data:`SUMMARY_MAX_S` (a cause that lasts an hour is not a line every 10 s either). A state
change whose reason is the same cause (``vehicle lost: vehicle heartbeat lost (30 s)``
after ``vehicle heartbeat lost (3 s)``) continues it rather than starting a new one. The
console, the journal and STATUSTEXT all take their text from here (STATUSTEXT longer than
50 characters: :func:`asvpilot.service.messages.statustext`).
"""

from __future__ import annotations

import re
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from asvpilot.service.messages import statustext

__all__ = ["Announcer", "ReasonReporter", "cause_key"]

SUMMARY_S = 10.0
SUMMARY_MAX_S = 60.0

_NUMBER = re.compile(r"[-+]?\d+(?:\.\d+)?(?:e[-+]?\d+)?")


def cause_key(reason: str) -> str:
    """The reason without its numbers: "pose stale (0.52 s)" -> "pose stale (# s)"."""
    return _NUMBER.sub("#", reason)


@dataclass
class _Cause:
    key: str
    since: float
    count: int
    next_summary: float
    interval: float

    def same(self, key: str) -> bool:
        """``key`` names this cause (a reason may carry a prefix: "vehicle lost: ...")."""
        return key == self.key or self.key.endswith(": " + key) or key.endswith(": " + self.key)


class ReasonReporter:
    """Decides which reason lines are said (see the module docstring). Pure: time passed in."""

    def __init__(self, summary_s: float = SUMMARY_S) -> None:
        self.summary_s = summary_s
        self.cause: _Cause | None = None
        self.lines = 0

    def _new(self, key: str, now: float) -> _Cause:
        return _Cause(key, now, 1, now + self.summary_s, self.summary_s)

    def transition(self, now: float, reason: str) -> None:
        """A state change was logged with ``reason``: a new cause, or the current one goes on
        (its next summary no sooner than one interval after this line)."""
        key = cause_key(reason)
        c = self.cause
        if c is not None and c.same(key):
            c.key = key
            c.next_summary = max(c.next_summary, now + c.interval)
        else:
            self.cause = self._new(key, now)

    def update(self, now: float, state: str, reason: str) -> str | None:
        """The line to log for ``reason`` in ``state`` now, or None (nothing new to say)."""
        key = cause_key(reason)
        c = self.cause
        if c is None or not c.same(key):
            self.cause = self._new(key, now)
            self.lines += 1
            return f"{state}: {reason}"
        c.count += 1
        if now >= c.next_summary:
            c.interval = min(2.0 * c.interval, SUMMARY_MAX_S)
            c.next_summary = now + c.interval
            self.lines += 1
            return f"{state}: {reason} (for {now - c.since:.0f} s, seen {c.count} times)"
        return None


class Announcer:
    """The operator's channel: every line is logged and sent as a STATUSTEXT (WARNING in
    FAILSAFE, INFO otherwise; long text in MAVLink 2 chunks, each text its own ``id``), and
    the waiting reasons go through a :class:`ReasonReporter`. ``log(text)`` and
    ``send(messages)`` are the core's; ``failsafe()`` says whether it is in FAILSAFE."""

    def __init__(
        self,
        log: Callable[[str], None],
        send: Callable[[list[Any]], None],
        failsafe: Callable[[], bool],
    ) -> None:
        self.log = log
        self.send = send
        self.failsafe = failsafe
        self.reporter = ReasonReporter()
        self.statustext_id = 0

    def statustext(self, text: str) -> None:
        sev = mavlink.MAV_SEVERITY_WARNING if self.failsafe() else mavlink.MAV_SEVERITY_INFO
        self.statustext_id += 1
        self.send(statustext(sev, text, self.statustext_id))

    def notice(self, text: str) -> None:
        """Something the operator should hear of once: log line and STATUSTEXT."""
        self.log(text)
        self.statustext(f"asvpilot: {text}")

    def transition(self, text: str, now: float, state: str, reason: str) -> None:
        """A state change (``text``: the machine's line): logged, and to the GCS."""
        self.log(text)
        self.reporter.transition(now, reason)
        self.statustext(f"asvpilot {state}: {reason}")

    def waiting(self, now: float, state: str, reason: str) -> None:
        """READY / WAITING / FAILSAFE say what they wait for: once per cause (its numbers
        change every tick), then a summary while it lasts."""
        line = self.reporter.update(now, state, reason)
        if line is not None:
            self.log(line)
            self.statustext(f"asvpilot {line}")
