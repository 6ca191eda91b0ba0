"""Start-up commands: put the vehicle in MANUAL and arm it, when the configuration asks.

:func:`asvpilot.service.safety.decide` says *whether* a command is wanted now; this module
paces the attempts and keeps the arming rule (issues 17 and 21):

- **One arming attempt per run.** An attempt starts with the first ARM and ends when the
  vehicle is armed or when the autopilot has refused for ``safety.arm_timeout_s``. While it
  lasts, ARM is retried with backoff (1, 2, 4, 4, ... s) and the autopilot's reasons
  (STATUSTEXT "PreArm: ...", "Arm: ...") are logged, each distinct text once. Once the vehicle
  has been armed in this run (by us or by anybody) or the attempt gave up, ARM is never sent
  again: not after a failsafe, not after an inferred reboot. Only the operator's local
  action (:meth:`StartupCommands.operator_resume`: SIGUSR1, docs/operator.md) allows one more
  attempt.
- MANUAL is requested at most once a second while wanted.
"""

from __future__ import annotations

import enum
import math
from collections.abc import Callable
from typing import Any

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from asvpilot.link.modes import MANUAL
from asvpilot.service.safety import Decision
from asvpilot.service.streams import Commands

__all__ = ["ArmAttempt", "StartupCommands"]

MODE_RETRY_S = 1.0
ARM_BACKOFF_S = (1.0, 2.0, 4.0)
"""Waits between ARM retries; the last one repeats."""
REASONS_MAX = 16
ARM_TEXT_PREFIXES = ("PreArm", "Arm:", "Arm ")


class ArmAttempt(enum.Enum):
    """Where the run's arming attempt stands."""

    AVAILABLE = "available"
    TRYING = "trying"
    DONE = "done"
    """Armed once in this run, or given up: no ARM until the operator's local action."""


class StartupCommands:
    """DO_SET_MODE MANUAL, and the run's one arming attempt."""

    def __init__(
        self, commands: Commands, *, arm_timeout_s: float, log: Callable[[str], None]
    ) -> None:
        self.commands = commands
        self.arm_timeout_s = arm_timeout_s
        self.log = log
        self.next_mode = 0.0
        self.attempt = ArmAttempt.AVAILABLE
        self.arm_t0 = -math.inf
        self.next_arm = 0.0
        self.arms_sent = 0
        self.reasons: list[str] = []
        """The autopilot's distinct refusal texts in this attempt (bounded)."""

    @property
    def may_arm(self) -> bool:
        """False once the run's attempt is used up (armed, or given up)."""
        return self.attempt is not ArmAttempt.DONE

    def run(self, now: float, d: Decision) -> list[Any]:
        """The commands to send now for decision ``d``."""
        out = []
        if d.set_mode and now >= self.next_mode:
            self.next_mode = now + MODE_RETRY_S
            out.append(
                self.commands.send(
                    now,
                    mavlink.MAV_CMD_DO_SET_MODE,
                    mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
                    MANUAL,
                )
            )
        if d.arm and self.attempt is not ArmAttempt.DONE and now >= self.next_arm:
            if self.attempt is ArmAttempt.AVAILABLE:
                self.attempt = ArmAttempt.TRYING
                self.arm_t0 = now
                self.reasons = []
            elif now - self.arm_t0 > self.arm_timeout_s:
                self._give_up(now)
                return out
            wait = ARM_BACKOFF_S[min(self.arms_sent, len(ARM_BACKOFF_S) - 1)]
            self.next_arm = now + wait
            self.arms_sent += 1
            out.append(self.commands.send(now, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1))
        return out

    def _give_up(self, now: float) -> None:
        self.attempt = ArmAttempt.DONE
        why = f" (last: {self.reasons[-1]})" if self.reasons else ""
        self.log(
            f"error: the autopilot refused to arm for {now - self.arm_t0:.0f} s{why}; not "
            "trying again: arm from the GCS, then send SIGUSR1 to asvpilot (or restart it)"
        )

    def on_armed(self) -> None:
        """The vehicle is armed (seen in a HEARTBEAT or our ARM's ACK): the attempt is used."""
        if self.attempt is ArmAttempt.TRYING:
            self.log(f"vehicle armed after {self.arms_sent} ARM command(s)")
        self.attempt = ArmAttempt.DONE

    def on_statustext(self, text: str) -> None:
        """A STATUSTEXT from the vehicle: its arming refusals are shown while we try."""
        if self.attempt is not ArmAttempt.TRYING or not text.startswith(ARM_TEXT_PREFIXES):
            return
        if text in self.reasons or len(self.reasons) >= REASONS_MAX:
            return
        self.reasons.append(text)
        self.log(f"autopilot refuses to arm: {text}")

    def operator_resume(self) -> None:
        """The operator's local action: one more arming attempt (retries start again)."""
        self.attempt = ArmAttempt.AVAILABLE
        self.next_arm = 0.0
        self.arms_sent = 0
