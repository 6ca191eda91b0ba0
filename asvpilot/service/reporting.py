"""What the operator is told, and how often: one line per change, a summary while it lasts.

While a cause lasts (a stale pose, a lost vehicle) its reason text changes every tick
("pose stale (0.52 s)", "(0.54 s)", ...). Printed per change, that was 77 lines for a 2 s
outage and 554 in 45 s without the vehicle (issue 21), burying the transitions in the journal.
:class:`ReasonReporter` keys a reason by its words (numbers taken out): a new key is a line;
the same key again is not, except for one summary every ``summary_s`` with how long it has
lasted and how many times it was seen. The console, the journal and STATUSTEXT all take their
text from here.

:func:`statustext_chunks`: a STATUSTEXT carries 50 characters; longer text goes as MAVLink 2
chunks (same ``id``, ``chunk_seq`` 0, 1, ...), which MAVProxy and QGroundControl reassemble;
the last chunk is shorter than 50 characters (or a 0-length one follows) so that the receiver
knows the text ended.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from typing import Any

from pymavlink.dialects.v20 import ardupilotmega as mavlink

__all__ = ["STATUSTEXT_LEN", "ReasonReporter", "cause_key", "statustext_chunks"]

STATUSTEXT_LEN = 50
#: At most this many chunks per text (a 400-character reason is already too long to read).
MAX_CHUNKS = 8
SUMMARY_S = 10.0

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


class ReasonReporter:
    """Decides which reason lines are said (see the module docstring). Pure: time passed in."""

    def __init__(self, summary_s: float = SUMMARY_S) -> None:
        self.summary_s = summary_s
        self.cause: _Cause | None = None
        self.lines = 0

    def transition(self, now: float, reason: str) -> None:
        """A state change was logged with ``reason``: that cause starts now."""
        self.cause = _Cause(cause_key(reason), now, 1, now + self.summary_s)

    def update(self, now: float, state: str, reason: str) -> str | None:
        """The line to log for ``reason`` in ``state`` now, or None (nothing new to say)."""
        key = cause_key(reason)
        c = self.cause
        if c is None or c.key != key:
            self.cause = _Cause(key, now, 1, now + self.summary_s)
            self.lines += 1
            return f"{state}: {reason}"
        c.count += 1
        if now >= c.next_summary:
            c.next_summary = now + self.summary_s
            self.lines += 1
            return f"{state}: {reason} (for {now - c.since:.0f} s, seen {c.count} times)"
        return None


def statustext_chunks(severity: int, text: str, text_id: int) -> list[Any]:
    """STATUSTEXT messages for ``text``: one when it fits in 50 characters, else MAVLink 2
    chunks with ``id = text_id`` (1-65535) and ``chunk_seq`` 0, 1, ..."""
    data = text.encode("ascii", "replace")[: STATUSTEXT_LEN * MAX_CHUNKS]
    if len(data) <= STATUSTEXT_LEN:
        return [mavlink.MAVLink_statustext_message(severity, data)]
    parts = [data[i : i + STATUSTEXT_LEN] for i in range(0, len(data), STATUSTEXT_LEN)]
    if len(parts[-1]) == STATUSTEXT_LEN:
        parts.append(b"")  # a full last chunk leaves the end unknown: say it with an empty one
    return [
        mavlink.MAVLink_statustext_message(severity, p, text_id, seq) for seq, p in enumerate(parts)
    ]
