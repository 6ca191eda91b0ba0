"""The vehicle as the service sees it through HEARTBEAT: presence, arming, mode, reboots, and
the disarm latch.

Only heartbeats that describe a vehicle count (not a GCS, an onboard controller, a gimbal, a
camera or an ADS-B receiver, and not autopilot INVALID: docs/security.md, D1).

**Disarm latch** (:class:`Latch`). A disarm the service did not command, seen while the link
was up (heartbeat and pose fresh), is the operator's: ``LATCHED``, and the service never arms
again in this run (docs/security.md, docs/operator.md). A disarm seen after a gap is
``PROVISIONAL`` (it may have been the operator, or the vehicle rebooting).
"""

from __future__ import annotations

import enum
import math
from collections.abc import Callable
from typing import Any

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from asvpilot.link.modes import MANUAL
from asvpilot.service.config import SafetyConfig

__all__ = ["NOT_A_VEHICLE", "REBOOT_GRACE_S", "Latch", "VehicleLink"]

NOT_A_VEHICLE = frozenset(
    {
        mavlink.MAV_TYPE_GCS,
        mavlink.MAV_TYPE_ONBOARD_CONTROLLER,
        mavlink.MAV_TYPE_GIMBAL,
        mavlink.MAV_TYPE_ADSB,
        mavlink.MAV_TYPE_CAMERA,
    }
)
REBOOT_GRACE_S = 10.0


class Latch(enum.Enum):
    """Whether the service may arm the vehicle."""

    NONE = "none"
    """Nothing holds arming back."""
    PROVISIONAL = "provisional"
    """Disarmed after a gap: the operator, or a reboot (a reboot clears it)."""
    LATCHED = "latched"
    """The operator disarmed while the link was up: never re-arm."""


class VehicleLink:
    """Heartbeat presence, armed flag, mode and the disarm latch.

    Parameters
    ----------
    safety : SafetyConfig
        ``heartbeat_timeout_s`` and ``stale_timeout_s``: the link counts as up when the last
        heartbeat and the pose are younger than these.
    log : callable
        Where the latch line goes.
    reject : callable
        ``reject(reason)`` counts a heartbeat that does not describe a vehicle.
    """

    def __init__(
        self,
        safety: SafetyConfig,
        *,
        log: Callable[[str], None],
        reject: Callable[[str], None],
    ) -> None:
        self.heartbeat_timeout_s = safety.heartbeat_timeout_s
        self.stale_timeout_s = safety.stale_timeout_s
        self.log = log
        self.reject = reject
        self.heartbeat_t: float | None = None
        """When the last vehicle HEARTBEAT arrived (None: never)."""
        self.armed = False
        self.mode: int | None = None
        self.latch = Latch.NONE
        self.reboot_t = -math.inf
        self.restarted = False
        """The vehicle rebooted and tracking has not started since."""
        self.we_disarmed = False

    @property
    def seen(self) -> bool:
        return self.heartbeat_t is not None

    def heartbeat_age(self, now: float) -> float | None:
        return None if self.heartbeat_t is None else now - self.heartbeat_t

    def present(self, now: float) -> bool:
        age = self.heartbeat_age(now)
        return age is not None and age <= self.heartbeat_timeout_s

    def on_heartbeat(self, msg: Any, now: float, pose_age_s: float) -> bool:
        """Take one HEARTBEAT with the vehicle's ids; False if it does not describe a vehicle."""
        if msg.type in NOT_A_VEHICLE or msg.autopilot == mavlink.MAV_AUTOPILOT_INVALID:
            self.reject("heartbeat not from a vehicle")
            return False
        gap = math.inf if self.heartbeat_t is None else now - self.heartbeat_t
        armed = bool(msg.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED)
        if self.armed and not armed and not self.we_disarmed:
            if now - self.reboot_t < REBOOT_GRACE_S:
                pass  # it rebooted: a reboot disarms, the operator did not
            elif gap <= self.heartbeat_timeout_s and pose_age_s <= self.stale_timeout_s:
                self.latch = Latch.LATCHED
                self.log("vehicle disarmed while the link was up: arming latched off")
            else:
                self.latch = Latch.PROVISIONAL
        if armed:
            self.latch = Latch.NONE  # armed by somebody (the operator): nothing to hold
        self.heartbeat_t = now
        self.armed = armed
        self.mode = int(msg.custom_mode)
        return True

    def on_reboot(self, now: float) -> None:
        """The vehicle's clock restarted after silence."""
        self.reboot_t = now
        if self.latch is Latch.PROVISIONAL:
            self.latch = Latch.NONE
        self.armed = False
        self.restarted = True

    def on_accepted(self, command: int) -> None:
        """Our ARM or DO_SET_MODE (MANUAL) was accepted: take it now (the next HEARTBEAT
        confirms it)."""
        if command == mavlink.MAV_CMD_COMPONENT_ARM_DISARM and not self.we_disarmed:
            self.armed = True
        elif command == mavlink.MAV_CMD_DO_SET_MODE:
            self.mode = MANUAL
