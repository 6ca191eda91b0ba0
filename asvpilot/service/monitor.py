"""The shell's loop bookkeeping: the phase lock and the overload warning.

Once a second (``PHASE_CHECK_S``) the phase lock moves the scheduler's tick grid so that ticks
fall ``control.phase_margin_ms`` after the pose arrivals (docs/service.md, "Schedules"); at
most every ``OVERLOAD_WARN_S`` a line says how many ticks were missed and how many reads were
over the parse budget. Neither may ever break a tick: an error disables them with one warning.
"""

from __future__ import annotations

from collections.abc import Callable

from asvpilot.service.scheduler import DeadlineScheduler, PhaseEstimator

__all__ = ["OVERLOAD_WARN_S", "LoopMonitor"]

PHASE_CHECK_S = 1.0
PHASE_TOLERANCE_S = 0.0005
OVERLOAD_WARN_S = 10.0


class LoopMonitor:
    """Phase lock (when ``phase_locked``) and the overload warning, called after each tick."""

    def __init__(self, *, phase_locked: bool, margin_s: float, log: Callable[[str], None]) -> None:
        self.phase_locked = phase_locked
        self.margin_s = margin_s
        self.log = log
        self.next_phase_check = 0.0
        self.warn_at = 0.0
        self.warned_missed = 0
        self.warned_overloads = 0
        self.warnings = 0
        self.failed = False

    def after_tick(
        self,
        now: float,
        sched: DeadlineScheduler | None,
        phase: PhaseEstimator,
        overloads: int,
    ) -> None:
        """Bookkeeping that may never break a tick."""
        if self.failed:
            return
        try:
            self._phase(now, sched, phase)
            self._overload(now, sched, overloads)
        except Exception as exc:  # the tick itself is done; never let this stop the next
            self.failed = True
            self.log(f"warning: phase lock / overload check disabled ({exc!r})")

    def _phase(self, now: float, sched: DeadlineScheduler | None, phase: PhaseEstimator) -> None:
        if sched is None or not self.phase_locked or now < self.next_phase_check:
            return
        self.next_phase_check = now + PHASE_CHECK_S
        target = phase.target(sched.anchor, sched.period, self.margin_s)
        if target is not None and min(target, sched.period - target) > PHASE_TOLERANCE_S:
            sched.rephase(target)

    def _overload(self, now: float, sched: DeadlineScheduler | None, overloads: int) -> None:
        if now < self.warn_at:
            return
        self.warn_at = now + OVERLOAD_WARN_S
        missed = sched.missed if sched is not None else 0
        if missed > self.warned_missed or overloads > self.warned_overloads:
            self.warnings += 1
            self.log(
                f"warning: loop overloaded: {missed - self.warned_missed} missed ticks, "
                f"{overloads - self.warned_overloads} reads over the parse budget in the last "
                f"{OVERLOAD_WARN_S:g} s"
            )
        self.warned_missed, self.warned_overloads = missed, overloads
