"""The service's safety state machine: explicit states, a pure policy, one logging transition.

::

    WAITING_FOR_VEHICLE --heartbeat + fresh state--> READY
    READY --armed, right mode, fresh state, no fault--> TRACKING
    TRACKING --any blocker (stale pose, lost heartbeat, disarmed, mode, conflicting pose
               sources, vehicle ignores setpoints, controller/encoder fault)--> FAILSAFE
    FAILSAFE --cause cleared--> TRACKING (fresh trajectory start if configured)
    READY / FAILSAFE --vehicle lost--> WAITING_FOR_VEHICLE
    any --signal, duration reached, fatal error--> STOPPED

:func:`decide` is the whole policy: ``(state, inputs) -> Decision`` (the next state, its reason,
and the actions: exit on no vehicle, fresh trajectory start, start-up commands), no clock, no
I/O. In FAILSAFE the service sends neutral setpoints and the controller's learning is
frozen; in READY it sends no setpoints at all (an RC override would take the operator's
sticks away before tracking has started).
"""

from __future__ import annotations

import contextlib
import enum
import math
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field, replace

__all__ = [
    "EXIT_NO_VEHICLE",
    "Decision",
    "PolicyInputs",
    "SafetyMachine",
    "ServiceState",
    "Transition",
    "blocker",
    "decide",
]

EXIT_NO_VEHICLE = 3
"""Exit code when no vehicle was seen within ``safety.vehicle_timeout_s``."""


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
class PolicyInputs:
    """What the policy looks at, already reduced to facts (ages in s, reasons as text)."""

    heartbeat_age_s: float | None
    """Since the last vehicle HEARTBEAT; None: never seen."""
    heartbeat_timeout_s: float
    pose_complete: bool
    pose_age_s: float
    stale_timeout_s: float
    armed: bool
    mode_reason: str = ""
    """'' when the vehicle's mode suits the encoder, else why not."""
    conflict: str = ""
    """'' or why the pose cannot be trusted (two sources, clocks back and forth)."""
    fault: str = ""
    """'' or the controller / encoder / feedback fault being held."""
    disarm_latched: bool = False
    """The operator disarmed: no tracking and no ARM until the operator's local action."""
    link_hint: str = ""
    """What to tell the operator while no heartbeat has arrived (link and sysid)."""
    since_start_s: float = 0.0
    vehicle_timeout_s: float = math.inf
    """No heartbeat at all for this long after the start: give up (exit 3)."""
    restart_on_resume: bool = True
    """FAILSAFE -> TRACKING restarts the trajectory (READY -> TRACKING always does)."""
    wants_mode: bool = False
    """The configuration asks for MANUAL and the vehicle is not in it."""
    wants_arm: bool = False
    """The configuration asks to arm, the vehicle is disarmed, and the run's one arming
    attempt is not used up."""
    vehicle_restarted: bool = False
    """The vehicle rebooted and tracking has not run since."""
    streams: str = ""
    """'' or why the negotiated pose streams are too slow to track (names stream and rate)."""
    disarmed_hint: str = ""
    """Appended to "vehicle disarmed" when the evidence explains it (signing)."""
    pose_missing: str = ""
    """Which of LOCAL_POSITION_NED / ATTITUDE has not arrived yet ('' when both have, or
    neither: the generic message then)."""


@dataclass(frozen=True)
class Decision:
    """What :func:`decide` concluded: the next state, why, and what to do about it."""

    state: ServiceState
    reason: str
    exit_code: int | None = None
    """Stop the service with this exit code (None: go on)."""
    fresh_start: bool = False
    """Entering TRACKING with a fresh trajectory start (new clock, relative start)."""
    set_mode: bool = False
    """Send DO_SET_MODE MANUAL (the executor paces the retries)."""
    arm: bool = False
    """Send ARM (the executor paces the retries and keeps the one-attempt rule)."""


def blocker(i: PolicyInputs) -> str:
    """'' when tracking may run, else the first reason it may not."""
    if i.heartbeat_age_s is None:
        return f"waiting for the vehicle: {i.link_hint}" if i.link_hint else "no heartbeat yet"
    if i.heartbeat_age_s > i.heartbeat_timeout_s:
        return f"vehicle heartbeat lost ({i.heartbeat_age_s:.1f} s)"
    if not i.pose_complete:
        if i.pose_missing == "LOCAL_POSITION_NED":
            return (
                "waiting for the autopilot's position estimate: ATTITUDE arrives, "
                "LOCAL_POSITION_NED does not (no EKF origin yet: GPS fix or SET_GPS_GLOBAL_ORIGIN)"
            )
        if i.pose_missing == "ATTITUDE":
            return "waiting for ATTITUDE: LOCAL_POSITION_NED arrives, ATTITUDE does not"
        return "no pose yet (waiting for LOCAL_POSITION_NED and ATTITUDE)"
    if i.pose_age_s > i.stale_timeout_s:
        return f"pose stale ({i.pose_age_s:.2f} s)"
    if i.conflict:
        return i.conflict
    if i.fault:
        return i.fault
    if i.streams:
        return i.streams
    if i.disarm_latched:
        return (
            "vehicle disarmed by the operator: latched (no tracking, no ARM; resume: SIGUSR1 "
            "or restart)"
        )
    if not i.armed:
        return "vehicle disarmed" + i.disarmed_hint
    if i.mode_reason:
        return i.mode_reason
    return ""


def decide(state: ServiceState, i: PolicyInputs) -> Decision:
    """The next state, the reason for being in it, and the actions it calls for (pure).

    - WAITING with no heartbeat at all for ``vehicle_timeout_s`` since the start: exit 3.
    - Entering TRACKING from READY is a fresh start; from FAILSAFE only with
      ``restart_on_resume``.
    - Start-up commands: MANUAL (as configured) in READY, and in FAILSAFE after a reboot while
      the vehicle is present; ARM (as configured, and while the run's one attempt is not used
      up) in READY or FAILSAFE when arming is all that tracking waits for. An inferred reboot
      never re-runs ARM: the vehicle was armed in this run, so the attempt is used.
    """
    new, why = _next(state, i)
    if state is ServiceState.STOPPED:
        return Decision(new, why)
    if (
        state is ServiceState.WAITING_FOR_VEHICLE
        and new is state
        and i.heartbeat_age_s is None
        and i.since_start_s > i.vehicle_timeout_s
    ):
        return Decision(new, why, exit_code=EXIT_NO_VEHICLE)
    if new is ServiceState.TRACKING:
        if state is ServiceState.TRACKING:
            return Decision(new, why)
        fresh = state is ServiceState.READY or i.restart_on_resume
        return Decision(new, why, fresh_start=fresh)
    present = i.heartbeat_age_s is not None and i.heartbeat_age_s <= i.heartbeat_timeout_s
    ready = new is ServiceState.READY
    failsafe = new is ServiceState.FAILSAFE and present
    # ARM only while arming is all that is missing for tracking (in FAILSAFE that happens
    # only after the operator's local action: the run's one attempt is used once armed)
    only_disarmed = not blocker(replace(i, armed=True, mode_reason=""))
    return Decision(
        new,
        why,
        set_mode=(ready or (failsafe and i.vehicle_restarted)) and i.wants_mode,
        arm=(ready or failsafe) and only_disarmed and i.wants_arm and not i.disarm_latched,
    )


def _next(state: ServiceState, i: PolicyInputs) -> tuple[ServiceState, str]:
    why = blocker(i)
    present = i.heartbeat_age_s is not None and i.heartbeat_age_s <= i.heartbeat_timeout_s
    if state is ServiceState.STOPPED:
        return state, "stopped"
    if state is ServiceState.WAITING_FOR_VEHICLE:
        if present and i.pose_complete:
            return ServiceState.READY, f"vehicle heartbeat and pose received; {why or 'ready'}"
        return state, why
    if state is ServiceState.READY:
        if not present:
            return ServiceState.WAITING_FOR_VEHICLE, f"vehicle lost: {why}"
        if not why:
            return ServiceState.TRACKING, "vehicle armed and ready"
        return state, f"waiting: {why}"
    if state is ServiceState.TRACKING:
        if why:
            return ServiceState.FAILSAFE, why
        return state, ""
    # FAILSAFE
    if not why:
        return ServiceState.TRACKING, "cause cleared"
    if i.heartbeat_age_s is not None and i.heartbeat_age_s > 10 * i.heartbeat_timeout_s:
        return ServiceState.WAITING_FOR_VEHICLE, f"vehicle lost: {why}"
    return state, why


@dataclass(frozen=True)
class Transition:
    """One logged state change."""

    t: float
    old: ServiceState
    new: ServiceState
    reason: str


def _quiet(_text: str) -> None:
    pass


@dataclass
class SafetyMachine:
    """Holds the state; :meth:`to` is the only way to change it.

    The transition is recorded before it is logged, and a log that raises (a closed pipe)
    cannot undo or stop it. The history keeps the last ``history_max`` transitions.
    """

    log: Callable[[str], None] = _quiet
    state: ServiceState = ServiceState.WAITING_FOR_VEHICLE
    reason: str = "no vehicle yet"
    history_max: int = 1000
    history: deque[Transition] = field(default_factory=deque)
    transitions: int = 0
    entered_at: float = 0.0

    def to(self, new: ServiceState, reason: str, now: float | None = None) -> bool:
        """Change state (logging it); False (and no change) if already there.

        ``now`` stamps the transition (None: the time of the previous one; the machine never
        reads a clock)."""
        if new == self.state:
            self.reason = reason or self.reason
            return False
        if new not in _ALLOWED[self.state]:
            raise ValueError(f"transition {self.state.value} -> {new.value} is not allowed")
        t = self.entered_at if now is None else now
        old = self.state
        self.history.append(Transition(t, old, new, reason))
        while len(self.history) > self.history_max:
            self.history.popleft()
        self.transitions += 1
        self.state = new
        self.reason = reason
        self.entered_at = t
        with contextlib.suppress(Exception):  # logging is best-effort
            self.log(f"state {old.value} -> {new.value}: {reason}")
        return True

    @property
    def tracking(self) -> bool:
        return self.state is ServiceState.TRACKING
