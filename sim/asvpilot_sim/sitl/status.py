"""What every part of the SITL vehicle reads: its identity, arming and mode, and the
counters of what it refused."""

from __future__ import annotations

from dataclasses import dataclass, field

from asvpilot.link.modes import GUIDED, HOLD, MANUAL, ROVER_MODES

__all__ = [
    "MAX_OTHER_REASONS",
    "MODE_GUIDED",
    "MODE_HOLD",
    "MODE_MANUAL",
    "MODE_NAMES",
    "OTHER_REASON",
    "REJECT_REASONS",
    "VehicleCounters",
    "VehicleStatus",
]

# the modes this SITL implements; numbers and names from asvpilot/link/modes.py
MODE_MANUAL, MODE_HOLD, MODE_GUIDED = MANUAL, HOLD, GUIDED
MODE_NAMES = {m: ROVER_MODES[m] for m in (MODE_MANUAL, MODE_HOLD, MODE_GUIDED)}

# Every rejection reason the vehicle counts; anything else (e.g. the runner's handler
# errors) is counted under its own name while fewer than MAX_OTHER_REASONS such names exist,
# then as "other": the table cannot grow with what strangers send.
REJECT_REASONS = frozenset(
    {
        "unsigned or bad signature",
        *(
            f"{kind}: {why}"
            for kind in ("rc_override", "manual_control", "actuator_control")
            for why in ("not addressed to us", "not from MAV_GCS_SYSID", "disarmed")
        ),
        "rc_override: not in MANUAL",
        "actuator_control: group not 0",
        "set_mode: unknown mode",
        "command: bad parameters",
        "stream: faster than the loop rate allows",
        "command: unsupported",
        "arm: param1 not 0 or 1",
        "arm: pre-arm checks failing",
        "param_request_list: rate limited",
        "param_set: unknown parameter",
        "param_set: refused",
    }
)
MAX_OTHER_REASONS = 16
OTHER_REASON = "other"


@dataclass
class VehicleStatus:
    """Identity, arming and mode."""

    sysid: int
    armed: bool = False
    mode: int = MODE_MANUAL


@dataclass
class VehicleCounters:
    """Vehicle-level counters (the links count bytes, packets, malformed and loss)."""

    setpoints: int = 0
    failsafes: int = 0
    lockstep_timeouts: int = 0
    rejected: dict[str, int] = field(default_factory=dict)

    def reject(self, reason: str) -> None:
        """Count one rejection; the key set stays bounded (see REJECT_REASONS)."""
        if reason not in REJECT_REASONS and reason not in self.rejected:
            others = sum(1 for k in self.rejected if k not in REJECT_REASONS)
            if others >= MAX_OTHER_REASONS:
                reason = OTHER_REASON
        self.rejected[reason] = self.rejected.get(reason, 0) + 1
