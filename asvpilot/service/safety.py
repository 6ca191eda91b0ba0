"""The service's safety state machine: explicit states, one transition function that logs.

::

    WAITING_FOR_VEHICLE --heartbeat + fresh state--> READY
    READY --armed, right mode, fresh state--> TRACKING
    TRACKING --stale pose / lost heartbeat / disarmed / mode changed / bad output--> FAILSAFE
    FAILSAFE --cause cleared--> TRACKING (fresh trajectory start if configured)
    READY / FAILSAFE --vehicle lost--> WAITING_FOR_VEHICLE
    any --signal, duration reached, fatal error--> STOPPED

In FAILSAFE the service sends neutral setpoints and the controller's learning is frozen; in
READY it sends no setpoints at all (an RC override would take the operator's sticks away
before tracking has started).
"""

from __future__ import annotations

import enum
import time
from collections.abc import Callable
from dataclasses import dataclass, field

__all__ = ["SafetyMachine", "ServiceState", "Transition"]


class ServiceState(enum.Enum):
    WAITING_FOR_VEHICLE = "waiting-for-vehicle"
    READY = "ready"
    TRACKING = "tracking"
    FAILSAFE = "failsafe"
    STOPPED = "stopped"


_ALLOWED = {
    ServiceState.WAITING_FOR_VEHICLE: {ServiceState.READY, ServiceState.STOPPED},
    ServiceState.READY: {
        ServiceState.TRACKING,
        ServiceState.WAITING_FOR_VEHICLE,
        ServiceState.STOPPED,
    },
    ServiceState.TRACKING: {ServiceState.FAILSAFE, ServiceState.STOPPED},
    ServiceState.FAILSAFE: {
        ServiceState.TRACKING,
        ServiceState.WAITING_FOR_VEHICLE,
        ServiceState.STOPPED,
    },
    ServiceState.STOPPED: set(),
}


@dataclass(frozen=True)
class Transition:
    """One logged state change."""

    t: float
    old: ServiceState
    new: ServiceState
    reason: str


@dataclass
class SafetyMachine:
    """Holds the state; :meth:`to` is the only way to change it."""

    log: Callable[[str], None] = print
    state: ServiceState = ServiceState.WAITING_FOR_VEHICLE
    reason: str = "no vehicle yet"
    history: list[Transition] = field(default_factory=list)
    entered_at: float = field(default_factory=time.monotonic)

    def to(self, new: ServiceState, reason: str, now: float | None = None) -> bool:
        """Change state (logging it); False (and no change) if the move is not allowed."""
        if new == self.state:
            return False
        if new not in _ALLOWED[self.state]:
            raise ValueError(f"transition {self.state.value} -> {new.value} is not allowed")
        t = time.monotonic() if now is None else now
        self.history.append(Transition(t, self.state, new, reason))
        self.log(f"state {self.state.value} -> {new.value}: {reason}")
        self.state = new
        self.reason = reason
        self.entered_at = t
        return True

    @property
    def tracking(self) -> bool:
        return self.state is ServiceState.TRACKING
