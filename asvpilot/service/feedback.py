"""Does the vehicle apply what we send? The setpoint-feedback check.

RC_CHANNELS shows the RC inputs an ArduPilot autopilot uses (our overrides when it accepts
them). When the channels that carry our axes disagree with every override sent in the last
:data:`RECENT_S` for longer than ``safety.ignored_timeout_s``, the vehicle ignores us (a
SYSID_MYGCS / MAV_GCS_SYSID that moved, signing on one side only): a fault, and FAILSAFE.
"""

from __future__ import annotations

from collections import deque
from typing import Any

from asvpilot.link.setpoint import RcChannels

__all__ = ["RECENT_S", "RcFeedback"]

RECENT_S = 0.5
PWM_TOLERANCE_US = 2


class RcFeedback:
    """Compares RC_CHANNELS with the RC overrides we sent."""

    def __init__(self, channels: RcChannels, ignored_timeout_s: float) -> None:
        self.channels = (channels.surge, channels.sway, channels.yaw)
        self.ignored_timeout_s = ignored_timeout_s
        self.sent: deque[tuple[float, tuple[int, ...]]] = deque(maxlen=64)
        self.mismatch_since: float | None = None

    def reset(self) -> None:
        self.mismatch_since = None

    def record(self, now: float, pwm: tuple[int, int, int]) -> None:
        """An override with these (surge, sway, yaw) PWMs went out at ``now``."""
        self.sent.append((now, pwm))

    def on_rc_channels(self, msg: Any, now: float, *, tracking: bool) -> str:
        """'' or the reason the vehicle ignores our setpoints (checked only while tracking)."""
        if not tracking:
            self.mismatch_since = None
            return ""
        got = tuple(int(getattr(msg, f"chan{c}_raw")) for c in self.channels)
        recent = [p for t, p in self.sent if now - t <= RECENT_S]
        if not recent or any(
            all(abs(a - b) <= PWM_TOLERANCE_US for a, b in zip(got, p, strict=True)) for p in recent
        ):
            self.mismatch_since = None
            return ""
        if self.mismatch_since is None:
            self.mismatch_since = now
            return ""
        held = now - self.mismatch_since
        if held > self.ignored_timeout_s:
            self.mismatch_since = None
            return f"vehicle ignores setpoints (RC_CHANNELS {got} for {held:.1f} s)"
        return ""
