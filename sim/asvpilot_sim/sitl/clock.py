"""The one clock of the SITL vehicle's wall-time behaviour.

Sim time ``t`` is an argument of every vehicle call (the runner owns it). Wall time is what
the real firmware would measure with its own clock even in lockstep: the 1 Hz HEARTBEAT,
the parameter-list rate limit, the GCS-heartbeat failsafe, the routing byte budgets,
SYSTEM_TIME's Unix time and TIMESYNC. All of them read :class:`Clock`, injected at
construction, so that tests drive them in virtual time (:class:`ManualClock`).
"""

from __future__ import annotations

import time
from typing import Protocol

__all__ = ["Clock", "ManualClock", "SystemClock"]


class Clock(Protocol):
    """Wall time for the vehicle."""

    def monotonic(self) -> float:
        """Seconds on a monotonic clock."""
        ...

    def unix_us(self) -> int:
        """Microseconds since the Unix epoch (SYSTEM_TIME)."""
        ...


class SystemClock:
    """The process's clocks."""

    def monotonic(self) -> float:
        return time.monotonic()

    def unix_us(self) -> int:
        return time.time_ns() // 1000


class ManualClock:
    """A clock that moves only when told (tests); ``now`` [s] is monotonic time."""

    UNIX_EPOCH_S = 1_750_000_000.0

    def __init__(self, now: float = 100.0) -> None:
        self.now = now

    def monotonic(self) -> float:
        return self.now

    def unix_us(self) -> int:
        return round((self.UNIX_EPOCH_S + self.now) * 1e6)
