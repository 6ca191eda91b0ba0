"""Start-up commands: put the vehicle in MANUAL and arm it, when the configuration asks.

:func:`asvpilot.service.safety.decide` says *whether* a command is wanted now; this module
paces the attempts (at most one of each per second).
"""

from __future__ import annotations

from typing import Any

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from asvpilot.link.modes import MANUAL
from asvpilot.service.safety import Decision
from asvpilot.service.streams import Commands

__all__ = ["StartupCommands"]

RETRY_S = 1.0


class StartupCommands:
    """DO_SET_MODE MANUAL and ARM, each at most once per :data:`RETRY_S`."""

    def __init__(self, commands: Commands) -> None:
        self.commands = commands
        self.next_mode = 0.0
        self.next_arm = 0.0

    def run(self, now: float, d: Decision) -> list[Any]:
        """The commands to send now for decision ``d``."""
        out = []
        if d.set_mode and now >= self.next_mode:
            self.next_mode = now + RETRY_S
            out.append(
                self.commands.send(
                    now,
                    mavlink.MAV_CMD_DO_SET_MODE,
                    mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
                    MANUAL,
                )
            )
        if d.arm and now >= self.next_arm:
            self.next_arm = now + RETRY_S
            out.append(self.commands.send(now, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1))
        return out
